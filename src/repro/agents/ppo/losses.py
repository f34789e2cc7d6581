"""PPO's pure losses: generalised advantage estimation and the clipped surrogate objective.

- GAE: Schulman et al. (2016), "High-dimensional continuous control using generalized
  advantage estimation", with the time limit treated as truncation (the value of the last
  observation is bootstrapped, Pardo et al. 2018) and a terminal event (non-finite physics,
  or a cube leaving the workspace under early termination) as a true termination.
- The policy's advantage is r_t + gamma G_{t+1} - V(s_t) with G the lambda-return (the
  authors' ppo.py and Brax: `compute_gae` returns it), not the GAE A_t itself; the value
  target is G_t. Advantages are standardised over the whole batch of an iteration, once.
- Loss: Schulman et al. (2017) clipped surrogate + value_cost * squared value error -
  entropy_cost * entropy (BuilderBench's PPO defaults).

Hyperparameters are keyword arguments; nothing here reads a config.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from repro.agents.ppo import networks as ppo_networks


class Advantages(NamedTuple):
    advantages: jax.Array
    """(T, ...) GAE advantages A_t (Schulman et al. 2016)."""
    value_targets: jax.Array
    """(T, ...) lambda-returns G_t = A_t + V(s_t), the value function's regression target."""
    return_advantages: jax.Array
    """(T, ...) r_t + discount G_{t+1} - V(s_t) = delta_t + discount A_{t+1} (no lambda on
    the first step; G_{t+1} the next decision's lambda-return, V(s'_t) past the segment or an
    episode's end, nothing past a terminal step): the policy's advantage of the authors'
    ppo.py `compute_gae` (Brax's), which the agent trains on."""


def gae(
    rewards: jax.Array,
    values: jax.Array,
    next_values: jax.Array,
    terminations: jax.Array,
    episode_ends: jax.Array,
    *,
    discount: float,
    gae_lambda: float,
) -> Advantages:
    """Generalised advantage estimates of a time-major rollout segment.

    All inputs are (T, ...) with time first.
      rewards       r_t
      values        V(s_t)
      next_values   V(s'_t), the value of the observation the step led to (before any
                    reset), so a truncated episode still bootstraps its last step
      terminations  1 where s'_t is terminal (V(s'_t) counts as 0)
      episode_ends  1 where the episode ended at t (terminated or truncated): the
                    advantage recursion does not cross into the next episode
    delta_t = r_t + discount (1 - term_t) V(s'_t) - V(s_t)
    A_t     = delta_t + discount gae_lambda (1 - end_t) A_{t+1},  A_T = 0
    return_advantages_t = delta_t + discount (1 - end_t) A_{t+1}
    """
    # where, not a product: V(s') of a terminal step is never read, even if it is not finite.
    bootstrap = jnp.where(terminations > 0, 0.0, next_values)
    deltas = rewards + discount * bootstrap - values
    carry_on = discount * gae_lambda * (1.0 - episode_ends)

    def backward_step(next_advantage, step):
        delta, keep = step
        advantage = delta + keep * next_advantage
        return advantage, advantage

    _, advantages = jax.lax.scan(
        backward_step, jnp.zeros_like(deltas[0]), (deltas, carry_on), reverse=True
    )
    next_advantages = jnp.concatenate([advantages[1:], jnp.zeros_like(advantages[:1])], axis=0)
    return_advantages = deltas + discount * (1.0 - episode_ends) * next_advantages
    return Advantages(advantages=advantages, value_targets=advantages + values,
                      return_advantages=return_advantages)


def normalize_advantages(advantages: jax.Array) -> jax.Array:
    """(A - mean(A)) / (std(A) + 1e-8) over every element (the whole iteration's batch)."""
    return (advantages - advantages.mean()) / (advantages.std() + 1e-8)


class Minibatch(NamedTuple):
    """Transitions of one SGD step; B is any batch shape (the agent's is (steps, envs))."""

    inputs: jax.Array
    """(B, obs + goal) normalised network input."""
    pre_tanh_actions: jax.Array
    """(B, action_size) u, with the action tanh(u) taken in the rollout."""
    old_log_probs: jax.Array
    """(B,) log pi_old(tanh(u) | s) under the rollout policy."""
    advantages: jax.Array
    """(B,) GAE advantages."""
    value_targets: jax.Array
    """(B,) lambda-returns."""


class LossMetrics(NamedTuple):
    """The loss's parts and diagnostics; names are metrics.csv columns."""

    total_loss: jax.Array
    policy_loss: jax.Array
    value_loss: jax.Array
    entropy: jax.Array
    approx_kl: jax.Array
    clip_fraction: jax.Array
    max_abs_log_ratio: jax.Array
    """max |log pi(a|s) - log pi_old(a|s)| over the minibatch: the tail that (ratio - 1) -
    log ratio, the KL estimator, grows with (exponentially for ratio >> 1, linearly for
    ratio << 1)."""


def ppo_loss(
    params: ppo_networks.PPOParams,
    batch: Minibatch,
    key: jax.Array,
    *,
    networks: ppo_networks.PPONetworks,
    clip_epsilon: float,
    value_cost: float,
    entropy_cost: float,
) -> tuple[jax.Array, LossMetrics]:
    """Clipped-surrogate PPO loss of one minibatch; `key` draws the entropy estimate's sample.

    ratio       = exp(log pi(a|s) - log pi_old(a|s))
    policy_loss = -mean(min(ratio A, clip(ratio, 1 - eps, 1 + eps) A))
    value_loss  = mean((V(s) - target)^2)
    loss        = policy_loss + value_cost value_loss - entropy_cost mean(entropy)
    with A as given (the agent standardises it over the whole batch beforehand).
    """
    dist = networks.policy_dist(params, batch.inputs)
    log_probs = ppo_networks.log_prob(dist, batch.pre_tanh_actions)
    log_ratio = log_probs - batch.old_log_probs
    ratio = jnp.exp(log_ratio)

    advantages = batch.advantages
    unclipped = ratio * advantages
    clipped = jnp.clip(ratio, 1.0 - clip_epsilon, 1.0 + clip_epsilon) * advantages
    policy_loss = -jnp.mean(jnp.minimum(unclipped, clipped))

    values = networks.value_fn(params, batch.inputs)
    value_loss = jnp.mean((values - batch.value_targets) ** 2)

    mean_entropy = jnp.mean(ppo_networks.entropy(dist, key))
    total = policy_loss + value_cost * value_loss - entropy_cost * mean_entropy

    metrics = LossMetrics(
        total_loss=total,
        policy_loss=policy_loss,
        value_loss=value_loss,
        entropy=mean_entropy,
        # (ratio - 1) - log ratio: the low-variance KL(old || new) estimator (Schulman 2020).
        approx_kl=jnp.mean((ratio - 1.0) - log_ratio),
        clip_fraction=jnp.mean((jnp.abs(ratio - 1.0) > clip_epsilon).astype(jnp.float32)),
        max_abs_log_ratio=jnp.max(jnp.abs(log_ratio)),
    )
    return total, metrics
