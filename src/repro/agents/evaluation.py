"""The evaluation protocol every agent shares (paper Section 4; docs/agents_reference.md, "Evaluation").

Each evaluation runs `num_episodes` (the paper: 128) full episodes of the deterministic
policy on the plain, non-resetting environment and reports

- reward: the mean episode return (the dense reward summed over the episode's decisions),
- success: the fraction of episodes successful at any step (every cube within 0.02 m),
- easy_success: the same with the 0.05 m threshold.

Steps after an episode has ended (a non-finite physics state ends it early) are masked, so
they add neither reward nor success. Everything is pure JAX, so an agent's `evaluate` can
jit it: one `lax.scan` over `env.episode_length` decisions of a vmapped batch.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp

METRICS = ("reward", "success", "easy_success")
"""Keys of `evaluate`'s result, in metrics.csv column order."""


class _EpisodeCarry(NamedTuple):
    state: object
    """Batched env State."""
    alive: jax.Array
    """(E,) 1 while the episode has not ended before this step."""
    episode_return: jax.Array
    success: jax.Array
    """(E,) 1 once the episode has been successful at some step."""
    easy_success: jax.Array


def evaluate(
    env,
    act_fn: Callable[[jax.Array, jax.Array], jax.Array],
    key: jax.Array,
    num_episodes: int,
) -> dict[str, jax.Array]:
    """Mean episode reward, success and easy-success rates of a deterministic policy.

    env:          a plain (non-auto-resetting) env of the repro.stacking interface.
    act_fn:       (obs (observation_size,), goal (goal_size,)) -> action (action_size,),
                  one environment at a time; `evaluate` vmaps it over the episodes (a
                  batch-polymorphic network closure works as it is).
    key:          drives the episodes' initial states and goals.
    num_episodes: episodes, all run in parallel.
    Returns a dict of scalar float32 arrays with the keys of METRICS.
    """
    reset_keys = jax.random.split(key, num_episodes)
    state = jax.vmap(env.reset)(reset_keys)
    zeros = jnp.zeros((num_episodes,), jnp.float32)
    carry = _EpisodeCarry(
        state=state, alive=jnp.ones((num_episodes,), jnp.float32), episode_return=zeros,
        success=zeros, easy_success=zeros,
    )
    batched_act = jax.vmap(act_fn)
    batched_step = jax.vmap(env.step)

    def decision(carry: _EpisodeCarry, _):
        action = batched_act(carry.state.obs, carry.state.goal)
        state = batched_step(carry.state, action)
        alive = carry.alive > 0
        reward = jnp.where(alive, state.reward, 0.0)
        hit = jnp.where(alive, state.metrics["success"], 0.0)
        easy_hit = jnp.where(alive, state.metrics["easy_success"], 0.0)
        new = _EpisodeCarry(
            state=state,
            alive=carry.alive * (1.0 - state.done),
            episode_return=carry.episode_return + reward,
            success=jnp.maximum(carry.success, hit),
            easy_success=jnp.maximum(carry.easy_success, easy_hit),
        )
        return new, None

    carry, _ = jax.lax.scan(decision, carry, None, length=env.episode_length)
    return {
        "reward": jnp.mean(carry.episode_return),
        "success": jnp.mean(carry.success),
        "easy_success": jnp.mean(carry.easy_success),
    }


def run_keys(key: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(init key, evaluation root) of a run's key `PRNGKey(seed)`: evaluation i (0 before
    training, i after chunk i) uses fold_in(root, i), so a resumed run, a seed of a vmapped
    group and a kept policy's re-evaluation draw the episodes the run drew."""
    return jax.random.fold_in(key, 0), jax.random.fold_in(key, 1)
