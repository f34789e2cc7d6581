"""CRL and StableCRL on the stacking task as pure, jitted chunks of iterations (paper
Sections 3 and 4.2; BuilderBench defaults in config.py).

One iteration:
1. roll out `num_envs` auto-resetting environments (`repro.stacking.AutoReset`, by default
   restarting from their own first state) for `unroll_length` decisions with the stochastic
   tanh-Gaussian policy pi(a | s, psi(g)) (no host round-trip);
2. write the rollout's (obs, action, episode id) into the ring buffer at its write index;
3. once every column holds `min_replay_size` decisions, `gradient_steps_per_iteration`
   gradient steps, each on a fresh batch of floor(B / r) trajectories x r (state, action,
   future goal) rows: one Adam step of the actor on mean(alpha log pi - Q) with the critic
   fixed, then one of both encoders on InfoNCE + logsumexp_cost * mean(logsumexp^2). The
   critic diagnostics of Figure 4 come from the same batch's logits;
4. every `hard_reset_interval` iterations, a hard reset of every environment (fresh starts
   and goals; `repro.agents.resets`), as the authors' scripts do.

CRL sees only goals (future achieved goals in training, the task's goal when acting), never
the reward. `make_agent(cfg)` returns a `repro.agents.base.Agent`; the seed (the key given
to `init`) is the only randomness, so seeds can be vmapped; `train_chunk` donates its state,
so the buffer is updated in place.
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
from repro.agents.crl import buffer as replay
from repro.agents.crl import losses
from repro.agents.crl import networks as crl_networks
from repro.agents.crl.config import CRLConfig
from repro.stacking.protocol import Env

METRIC_NAMES = (
    "critic_loss", "actor_loss", "entropy", "logsumexp",
    "critic_accuracy", "shortcut_accuracy", "distance_ratio", "raw_distance_ratio",
)
"""Chunk metrics (metrics.csv columns after the shared ones), each the mean over the
chunk's gradient steps (NaN for a chunk spent entirely filling the buffer). `entropy` is
the mean of -log pi of the actions sampled in the actor loss."""


@flax.struct.dataclass
class TrainState:
    """Everything a CRL run carries from one iteration to the next."""

    params: crl_networks.CRLParams
    actor_opt_state: optax.OptState
    critic_opt_state: optax.OptState
    env_state: object
    """Batched AutoReset State of the num_envs rollout environments."""
    buffer: replay.TrajectoryBuffer
    key: jax.Array
    iteration: jax.Array
    """Iterations done (int32 scalar)."""
    gradient_steps: jax.Array
    """Gradient steps done (int32 scalar)."""


class _Learner(NamedTuple):
    params: crl_networks.CRLParams
    actor_opt_state: optax.OptState
    critic_opt_state: optax.OptState


class _RolloutCarry(NamedTuple):
    env_state: object
    key: jax.Array


class _Step(NamedTuple):
    obs: jax.Array
    action: jax.Array
    episode: jax.Array


def _networks(cfg: CRLConfig, env) -> crl_networks.CRLNetworks:
    return crl_networks.make_networks(
        architecture=cfg.architecture, width=cfg.width, depth=cfg.depth,
        rep_size=cfg.rep_size, obs_size=env.observation_size, goal_size=env.goal_size,
        action_size=env.action_size, scale_actor_branches=cfg.scale_actor_branches,
        scale_critic_branches=cfg.scale_critic_branches,
    )


def actor_q(nets: crl_networks.CRLNetworks, critic: dict, obs: jax.Array, action: jax.Array,
            goal_repr: jax.Array) -> jax.Array:
    """(B,) Q(s_i, a_i, g_i) of the actor's objective: the critic's energy of each row."""
    sa_repr = nets.sa_encoder.apply(critic["sa_encoder"], obs, action)
    return losses.energy(sa_repr, goal_repr)


def critic_logits(nets: crl_networks.CRLNetworks, critic: dict, obs: jax.Array,
                  action: jax.Array, goal: jax.Array) -> jax.Array:
    """(B, B) InfoNCE logits of the critic's loss; the diagonal is `actor_q` of the same rows."""
    sa_repr = nets.sa_encoder.apply(critic["sa_encoder"], obs, action)
    goal_repr = nets.goal_encoder.apply(critic["goal_encoder"], goal)
    return losses.energy_logits(sa_repr, goal_repr)


def _policy(nets: crl_networks.CRLNetworks):
    def act(params: dict, obs: jax.Array, goal: jax.Array) -> jax.Array:
        goal_repr = nets.goal_encoder.apply(params["goal_encoder"], goal)
        mean, _ = nets.actor.apply(params["actor"], obs, goal_repr)
        return crl_networks.deterministic_action(mean)

    return act


def policy_params(state: TrainState) -> dict:
    """What the evaluation policy needs (a kept policy stores it): the actor and the goal
    encoder psi, since the actor sees psi(g); not the sa encoder, optimisers or buffer."""
    return {"actor": state.params.actor, "goal_encoder": state.params.goal_encoder}


def make_policy(cfg: CRLConfig, env=None):
    """(env, act): the plain env of cfg's task and the deterministic policy
    act(policy_params, obs, goal) -> action that `make_agent(cfg).evaluate` runs."""
    env = task_env(cfg, env)
    return env, _policy(_networks(cfg, env))


@functools.lru_cache(maxsize=8)
def make_agent(cfg: CRLConfig, env: Env | None = None) -> Agent:
    """The CRL (or StableCRL: cfg decides) agent of `cfg` on `env`, a plain env of the
    stacking interface (tests pass a tiny stand-in), or else on cfg's task (`task_env`).

    Cached per (cfg, env), so repeated runs of one config in a process share compilations.
    """
    env = task_env(cfg, env)
    batched_reset, batched_step = training_envs(cfg, env)
    nets = _networks(cfg, env)
    act = _policy(nets)
    actor_optimizer = optax.adam(cfg.actor_learning_rate)
    critic_optimizer = optax.adam(cfg.critic_learning_rate)
    sample_batch = functools.partial(
        replay.sample_goal_batch, num_trajectories=cfg.num_trajectories,
        repetition_factor=cfg.repetition_factor, discount=cfg.discount,
        goal_size=env.goal_size,
    )

    def init(key: jax.Array) -> TrainState:
        params_key, env_key, train_key = jax.random.split(key, 3)
        params = nets.init(params_key)
        return TrainState(
            params=params,
            actor_opt_state=actor_optimizer.init(params.actor),
            critic_opt_state=critic_optimizer.init(params.critic),
            env_state=batched_reset(jax.random.split(env_key, cfg.num_envs)),
            buffer=replay.init(cfg.buffer_slots, cfg.num_envs, env.observation_size,
                               env.action_size),
            key=train_key,
            iteration=jnp.zeros((), jnp.int32),
            gradient_steps=jnp.zeros((), jnp.int32),
        )

    # ------------------------------------------------------------ COLLECT TRAJECTORIES
    def rollout(params, env_state, key):
        def env_step(carry: _RolloutCarry, _):
            key, action_key = jax.random.split(carry.key)
            state = carry.env_state
            mean, log_std = nets.policy(params, state.obs, state.goal)
            action, _ = crl_networks.sample_tanh_gaussian(action_key, mean, log_std)
            step = _Step(obs=state.obs, action=action, episode=state.info["episode"])
            return _RolloutCarry(batched_step(state, action), key), step

        carry, steps = jax.lax.scan(env_step, _RolloutCarry(env_state, key), None,
                                    length=cfg.unroll_length)
        return carry.env_state, steps

    # ------------------------------------------------------------ UPDATE NETWORKS
    def actor_objective(actor_params, params, batch: replay.GoalBatch, key):
        critic = jax.lax.stop_gradient(params.critic)  # psi is not trained through the actor
        goal_repr = nets.goal_encoder.apply(critic["goal_encoder"], batch.goal)
        mean, log_std = nets.actor.apply(actor_params, batch.obs, goal_repr)
        action, log_prob = crl_networks.sample_tanh_gaussian(key, mean, log_std)
        q = actor_q(nets, critic, batch.obs, action, goal_repr)
        loss = losses.actor_loss(log_prob, q, entropy_cost=cfg.entropy_cost)
        return loss, log_prob

    def critic_objective(critic_params, batch: replay.GoalBatch):
        logits = critic_logits(nets, critic_params, batch.obs, batch.action, batch.goal)
        loss, aux = losses.critic_loss(logits, logsumexp_cost=cfg.logsumexp_cost)
        return loss, (logits, aux)

    def gradient_step(learner: _Learner, buffer: replay.TrajectoryBuffer, key: jax.Array):
        batch_key, actor_key = jax.random.split(key)
        batch = sample_batch(buffer, batch_key)
        params = learner.params

        (actor_loss, log_prob), actor_grads = jax.value_and_grad(actor_objective, has_aux=True)(
            params.actor, params, batch, actor_key)
        updates, actor_opt_state = actor_optimizer.update(actor_grads, learner.actor_opt_state)
        actor_params = optax.apply_updates(params.actor, updates)

        (critic_loss, (logits, aux)), critic_grads = jax.value_and_grad(
            critic_objective, has_aux=True)(params.critic, batch)
        updates, critic_opt_state = critic_optimizer.update(critic_grads,
                                                            learner.critic_opt_state)
        critic = optax.apply_updates(params.critic, updates)

        metrics = {
            "critic_loss": critic_loss,
            "actor_loss": actor_loss,
            "entropy": -jnp.mean(log_prob),
            "logsumexp": aux["logsumexp"],
            **losses.critic_diagnostics(logits, batch.achieved_goal, batch.goal),
        }
        new_params = crl_networks.CRLParams(actor=actor_params, sa_encoder=critic["sa_encoder"],
                                            goal_encoder=critic["goal_encoder"])
        return _Learner(new_params, actor_opt_state, critic_opt_state), metrics

    def learn(learner: _Learner, buffer, key):
        keys = jax.random.split(key, cfg.gradient_steps_per_iteration)
        learner, metrics = jax.lax.scan(
            lambda learner, k: gradient_step(learner, buffer, k), learner, keys)
        return learner, {name: jnp.mean(v) for name, v in metrics.items()}

    def skip(learner: _Learner, buffer, key):
        del buffer, key
        return learner, {name: jnp.zeros((), jnp.float32) for name in METRIC_NAMES}

    def train_iteration(state: TrainState, _):
        key, rollout_key, learn_key, reset_key = jax.random.split(state.key, 4)
        env_state, steps = rollout(state.params, state.env_state, rollout_key)
        buffer = replay.insert(state.buffer, steps.obs, steps.action, steps.episode)
        learner = _Learner(state.params, state.actor_opt_state, state.critic_opt_state)
        ready = buffer.size >= cfg.min_replay_size
        learner, metrics = jax.lax.cond(ready, learn, skip, learner, buffer, learn_key)
        env_state = resets.maybe_hard_reset(batched_reset, env_state, reset_key, state.iteration,
                                            cfg.hard_reset_interval, cfg.num_envs)
        new_state = TrainState(
            params=learner.params,
            actor_opt_state=learner.actor_opt_state,
            critic_opt_state=learner.critic_opt_state,
            env_state=env_state,
            buffer=buffer,
            key=key,
            iteration=state.iteration + 1,
            gradient_steps=state.gradient_steps
            + ready.astype(jnp.int32) * cfg.gradient_steps_per_iteration,
        )
        return new_state, (metrics, ready)

    def train_chunk(state: TrainState) -> tuple[TrainState, dict]:
        state, (metrics, ready) = jax.lax.scan(train_iteration, state, None,
                                               length=cfg.iterations_per_chunk)
        weight = ready.astype(jnp.float32)
        count = jnp.sum(weight)
        summary = {name: jnp.where(count > 0, jnp.sum(v * weight) / jnp.maximum(count, 1.0),
                                   jnp.nan)
                   for name, v in metrics.items()}
        return state, summary

    return jitted_agent(cfg, env, init, train_chunk, act, policy_params)
