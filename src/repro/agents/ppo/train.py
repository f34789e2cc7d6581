"""PPO on the stacking task as pure, jitted chunks of iterations (paper Section 4: the
reward-based reference; BuilderBench defaults in docs/agents_reference.md).

One iteration:
1. roll out `num_envs` auto-resetting environments (`repro.stacking.AutoReset`, by default
   restarting from their own first state) for `unroll_length` decisions with the stochastic
   tanh-Gaussian policy, keeping each action's log-probability (no host round-trip);
2. fold the rollout's inputs concat(obs, goal) into the running normaliser;
3. with the new normaliser, compute the values and the GAE advantages (a time-limit end
   bootstraps from the value of the episode's last observation, `info["final_obs"]`; a
   terminal step, `info["termination"]`: non-finite physics or, with early termination, a
   cube out of the workspace, is not bootstrapped); the policy's advantage is
   r_t + gamma G_{t+1} - V(s_t) with G the lambda-return (the authors' compute_gae), and it is
   standardised over the whole batch;
4. `num_epochs` passes of `num_minibatches` minibatches of Adam steps on the
   clipped-surrogate loss (losses.ppo_loss), the ratio taken against the rollout's own
   log-probabilities; each epoch permutes the time axis only, so a minibatch is
   unroll_length / num_minibatches whole time steps across all environments (the authors'
   `shuffle_and_reshape`; 5 steps x 2048 envs at the paper's 160 / 32);
5. every `hard_reset_interval` iterations, a hard reset of every environment
   (`repro.agents.resets`).

`make_agent(cfg)` returns a `repro.agents.base.Agent`: `train_chunk` scans
`iterations_per_chunk` iterations; `init`, `train_chunk` and `evaluate` are pure, so seeds
can be vmapped; the seed (the key given to `init`) is the only randomness.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import flax.struct
import jax
import jax.numpy as jnp
import optax

from repro.agents import resets
from repro.agents.base import Agent, jitted_agent, task_env, training_envs
from repro.agents.ppo import losses
from repro.agents.ppo import networks as ppo_networks
from repro.agents.ppo.config import FAULT_LIMITS, PPOConfig
from repro.stacking.protocol import Env

METRIC_NAMES = (
    "total_loss", "policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction",
    "max_abs_log_ratio", "start_approx_kl", "start_clip_fraction", "max_abs_input",
    "train_reward", "nonfinite_episodes", "terminated_episodes", "numeric_fault",
)
"""Chunk metrics (metrics.csv columns after the shared ones): the LossMetrics averaged over
the chunk's SGD steps (`max_abs_log_ratio`: the largest over them); `start_approx_kl` and
`start_clip_fraction`, those of each iteration's first minibatch, before any gradient step
(what the normaliser's change alone does to the ratio; averaged over the chunk's
iterations); `max_abs_input`, the largest |normalised input| of the rollout under the
statistics it acted with, before any `input_clip`;
the mean rollout reward per decision; the numbers of episodes in the chunk ended by a
non-finite physics state and by any terminal event (non-finite or, with early termination,
out of the workspace); and `numeric_fault`, the chunk's iterations whose update broke
`config.FAULT_LIMITS` (`update_fault`)."""

_CHUNK_MAX = ("max_abs_log_ratio", "max_abs_input")
_CHUNK_SUM = ("nonfinite_episodes", "terminated_episodes", "numeric_fault")


def update_fault(loss_metrics) -> jax.Array:
    """1.0 when one iteration's update is a numeric fault (`config.FAULT_LIMITS`): a loss or
    approx_kl of any of its minibatch steps non-finite, or the iteration mean of a limited
    metric beyond its limit in absolute value; else 0.0. `loss_metrics` holds per-step
    arrays (epochs x minibatches)."""
    checked = ("total_loss", "policy_loss", "value_loss", "entropy", "approx_kl")
    values = loss_metrics._asdict()
    bad = jnp.zeros((), bool)
    for name in checked:
        bad |= ~jnp.all(jnp.isfinite(values[name]))
    for name, limit in FAULT_LIMITS.items():
        bad |= jnp.abs(jnp.mean(values[name])) > limit
    return bad.astype(jnp.float32)


@flax.struct.dataclass
class TrainState:
    """Everything a PPO run carries from one iteration to the next."""

    params: ppo_networks.PPOParams
    opt_state: optax.OptState
    normalizer: ppo_networks.RunningStatistics
    env_state: object
    """Batched repro.stacking AutoReset State of the num_envs rollout environments."""
    key: jax.Array
    iteration: jax.Array
    """Iterations done (int32 scalar)."""


class Transition(NamedTuple):
    """One decision of the rollout, batched over environments (time-major once stacked)."""

    obs: jax.Array
    goal: jax.Array
    pre_tanh_action: jax.Array
    log_prob: jax.Array
    """log pi_old(tanh(u) | s) under the rollout's policy and normaliser (the PPO ratio's
    denominator, as in the authors' ppo.py and Brax)."""
    reward: jax.Array
    next_obs: jax.Array
    """Observation the decision led to, before any reset (bootstraps a truncated episode)."""
    termination: jax.Array
    """1 when the episode ended in a terminal event (no bootstrap)."""
    nonfinite: jax.Array
    """1 when that terminal event was a non-finite physics state."""
    episode_end: jax.Array
    """1 when the episode ended at this decision (time limit or terminal event)."""


class _RolloutCarry(NamedTuple):
    env_state: object
    key: jax.Array


def time_step_minibatches(batch, key: jax.Array, num_minibatches: int):
    """A time-major batch (T, N, ...) -> (num_minibatches, T / num_minibatches, N, ...):
    the time axis permuted, each minibatch whole time steps across all N environments (the
    authors' ppo.py `shuffle_and_reshape`), not transitions shuffled one by one."""
    def split(x):
        steps = x.shape[0]
        x = jax.random.permutation(key, x, axis=0)
        return x.reshape((num_minibatches, steps // num_minibatches) + x.shape[1:])

    return jax.tree.map(split, batch)


def _policy(cfg: PPOConfig, nets: ppo_networks.PPONetworks):
    def act(params: dict, obs: jax.Array, goal: jax.Array) -> jax.Array:
        x = ppo_networks.normalize(params["normalizer"], ppo_networks.network_input(obs, goal),
                                   cfg.normalize_observations, cfg.input_clip)
        dist = nets.policy_dist(ppo_networks.PPOParams(policy=params["policy"], value=None), x)
        return ppo_networks.deterministic_action(dist)

    return act


def policy_params(state: TrainState) -> dict:
    """What the evaluation policy needs (a kept policy stores it): the policy tower and the
    observation normaliser; not the value tower, optimiser or environments."""
    return {"policy": state.params.policy, "normalizer": state.normalizer}


def make_policy(cfg: PPOConfig, env=None):
    """(env, act): the plain env of cfg's task and the deterministic policy
    act(policy_params, obs, goal) -> action that `make_agent(cfg).evaluate` runs."""
    env = task_env(cfg, env)
    return env, _policy(cfg, ppo_networks.make_networks(cfg, env.action_size))


def _optimizer(cfg: PPOConfig) -> optax.GradientTransformation:
    adam = optax.adam(cfg.learning_rate)
    if cfg.max_grad_norm is None:
        return adam
    return optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), adam)


@functools.lru_cache(maxsize=8)
def make_agent(cfg: PPOConfig, env: Env | None = None) -> Agent:
    """The PPO agent of `cfg` on `env` (or cfg's task), cached per (cfg, env) to share compiles."""
    env = task_env(cfg, env)
    batched_reset, batched_step = training_envs(cfg, env)
    nets = ppo_networks.make_networks(cfg, env.action_size)
    optimizer = _optimizer(cfg)
    input_size = env.observation_size + env.goal_size
    loss_fn = functools.partial(
        losses.ppo_loss,
        networks=nets,
        clip_epsilon=cfg.clip_epsilon,
        value_cost=cfg.value_cost,
        entropy_cost=cfg.entropy_cost,
    )
    grad_fn = jax.grad(loss_fn, has_aux=True)

    def inputs_of(normalizer, obs, goal):
        x = ppo_networks.network_input(obs, goal)
        return ppo_networks.normalize(normalizer, x, cfg.normalize_observations, cfg.input_clip)

    def init(key: jax.Array) -> TrainState:
        params_key, env_key, train_key = jax.random.split(key, 3)
        params = nets.init(params_key, input_size)
        return TrainState(
            params=params,
            opt_state=optimizer.init(params),
            normalizer=ppo_networks.init_statistics(input_size),
            env_state=batched_reset(jax.random.split(env_key, cfg.num_envs)),
            key=train_key,
            iteration=jnp.zeros((), jnp.int32),
        )

    # ------------------------------------------------------------ COLLECT TRAJECTORIES
    def rollout(params, normalizer, env_state, key):
        def env_step(carry: _RolloutCarry, _):
            key, action_key = jax.random.split(carry.key)
            state = carry.env_state
            dist = nets.policy_dist(params, inputs_of(normalizer, state.obs, state.goal))
            u = ppo_networks.sample_pre_tanh(dist, action_key)
            stepped = batched_step(state, jnp.tanh(u))
            transition = Transition(
                obs=state.obs,
                goal=state.goal,
                pre_tanh_action=u,
                log_prob=ppo_networks.log_prob(dist, u),
                reward=stepped.reward * cfg.reward_scaling,
                next_obs=stepped.info["final_obs"],
                termination=stepped.info["termination"],
                nonfinite=stepped.info["nonfinite"] * stepped.done,
                episode_end=stepped.done,
            )
            return _RolloutCarry(env_state=stepped, key=key), transition

        carry, transitions = jax.lax.scan(
            env_step, _RolloutCarry(env_state=env_state, key=key), None, length=cfg.unroll_length
        )
        return carry.env_state, transitions

    # ------------------------------------------------------------ ADVANTAGES
    def prepare_batch(params, normalizer, tr: Transition) -> losses.Minibatch:
        inputs = inputs_of(normalizer, tr.obs, tr.goal)
        next_inputs = inputs_of(normalizer, tr.next_obs, tr.goal)
        values = nets.value_fn(params, inputs)
        next_values = nets.value_fn(params, next_inputs)
        adv = losses.gae(
            tr.reward, values, next_values, tr.termination, tr.episode_end,
            discount=cfg.discount, gae_lambda=cfg.gae_lambda,
        )
        advantages = adv.return_advantages  # the authors' (Brax's) policy advantage
        if cfg.normalize_advantage:
            advantages = losses.normalize_advantages(advantages)
        batch = losses.Minibatch(
            inputs=inputs,
            pre_tanh_actions=tr.pre_tanh_action,
            old_log_probs=tr.log_prob,
            advantages=advantages,
            value_targets=adv.value_targets,
        )
        return jax.tree.map(jax.lax.stop_gradient, batch)  # time-major (T, N, ...)

    # ------------------------------------------------------------ UPDATE NETWORKS
    def sgd_step(carry, step):
        params, opt_state = carry
        minibatch, key = step
        grads, metrics = grad_fn(params, minibatch, key)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        return (optax.apply_updates(params, updates), opt_state), metrics

    def sgd_epoch(carry, key):
        params, opt_state, batch = carry
        perm_key, loss_key = jax.random.split(key)
        shuffled = time_step_minibatches(batch, perm_key, cfg.num_minibatches)
        step_keys = jax.random.split(loss_key, cfg.num_minibatches)
        (params, opt_state), metrics = jax.lax.scan(sgd_step, (params, opt_state), (shuffled, step_keys))
        return (params, opt_state, batch), metrics

    def train_iteration(state: TrainState, _):
        key, rollout_key, sgd_key, reset_key = jax.random.split(state.key, 4)
        env_state, tr = rollout(state.params, state.normalizer, state.env_state, rollout_key)
        normalizer = state.normalizer
        if cfg.normalize_observations:
            normalizer = ppo_networks.update_statistics(
                normalizer, ppo_networks.network_input(tr.obs, tr.goal)
            )
        # "updated": the authors' (Brax's) order, the update sees the statistics with this
        # rollout folded in; "rollout": the statistics the rollout acted with.
        loss_stats = normalizer if cfg.loss_normalizer == "updated" else state.normalizer
        batch = prepare_batch(state.params, loss_stats, tr)
        (params, opt_state, _), loss_metrics = jax.lax.scan(
            sgd_epoch, (state.params, state.opt_state, batch), jax.random.split(sgd_key, cfg.num_epochs)
        )
        metrics = {name: jnp.mean(value) for name, value in loss_metrics._asdict().items()}
        metrics["max_abs_log_ratio"] = jnp.max(loss_metrics.max_abs_log_ratio)
        metrics["start_approx_kl"] = loss_metrics.approx_kl[0, 0]
        metrics["start_clip_fraction"] = loss_metrics.clip_fraction[0, 0]
        unclipped = ppo_networks.normalize(state.normalizer, ppo_networks.network_input(tr.obs, tr.goal),
                                           cfg.normalize_observations)
        metrics["max_abs_input"] = jnp.max(jnp.abs(unclipped))
        metrics["train_reward"] = jnp.mean(tr.reward) / cfg.reward_scaling
        metrics["nonfinite_episodes"] = jnp.sum(tr.nonfinite)
        metrics["terminated_episodes"] = jnp.sum(tr.termination)
        metrics["numeric_fault"] = update_fault(loss_metrics)
        env_state = resets.maybe_hard_reset(batched_reset, env_state, reset_key, state.iteration,
                                            cfg.hard_reset_interval, cfg.num_envs)
        new_state = TrainState(
            params=params, opt_state=opt_state, normalizer=normalizer, env_state=env_state,
            key=key, iteration=state.iteration + 1,
        )
        return new_state, metrics

    def train_chunk(state: TrainState) -> tuple[TrainState, dict]:
        state, metrics = jax.lax.scan(train_iteration, state, None, length=cfg.iterations_per_chunk)
        summary = {name: jnp.mean(v) for name, v in metrics.items()}
        for name in _CHUNK_MAX:
            summary[name] = jnp.max(metrics[name])
        for name in _CHUNK_SUM:
            summary[name] = jnp.sum(metrics[name])
        return state, summary

    return jitted_agent(cfg, env, init, train_chunk, _policy(cfg, nets), policy_params)
