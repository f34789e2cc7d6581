"""Ring trajectory buffer with future-goal sampling for CRL (paper Sections 3 and 4.2).

Storage is time-major, one column per environment: `obs[t, e]`, `action[t, e]` and
`episode[t, e]` (the per-environment episode counter of `repro.stacking.AutoReset`, which
is the trajectory id of CRL). Each insert scatters a rollout of T steps at the moving write
index (modulo the capacity), so no insert copies or rolls the whole buffer; with the train
state donated to the jitted chunk, XLA updates the arrays in place.

Sampling a batch (`sample_goal_batch`) follows CRL's hindsight relabelling with the
in-trajectory negatives of Ziarko et al. (2025), paper Section 4.2:

1. draw `num_trajectories` trajectories, each from its own environment column: the columns
   are a random permutation of the `num_envs` columns, drawn without replacement as the
   authors' `utils/buffer.py` (`sample`) takes one window from each column, so at r = 1
   with B = num_envs no two rows share a column and no row has a negative from its own
   environment (a batch of more trajectories than columns takes further independent
   permutations: each column then gives floor or ceil(num_trajectories / num_envs));
   within its column, a uniformly random stored time slot names the episode it belongs to
   (so an episode is drawn in proportion to how much of it is stored), redrawn in the same
   column if that episode has fewer than two stored states;
2. draw `repetition_factor` = r anchors independently and uniformly among the episode's
   stored states that have a strictly later stored state in the same episode (every state
   but its last);
3. for an anchor at time t whose episode's last stored state is at time t + K, draw the
   offset k in 1..K with P(k) proportional to discount^k (a geometric law truncated at the
   episode end), by inverting its CDF, and take the achieved goal of the state at t + k.

Episode bounds come from a binary search over the episode ids of the anchor's column (ids
never decrease in time within a column), so a batch costs O(batch * log capacity) time and
O(batch) memory: no T x T probability matrix as in JaxGCRL.

Rows are trajectory-major: rows j*r .. j*r + r - 1 come from trajectory j, so every
trajectory contributes exactly r rows and the batch has num_trajectories * r rows.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import flax
import jax
import jax.numpy as jnp


@flax.struct.dataclass
class TrajectoryBuffer:
    """A ring of `capacity` time slots for each of `num_envs` environment columns."""

    obs: jax.Array
    """(capacity, num_envs, obs_size) observation at each stored step."""
    action: jax.Array
    """(capacity, num_envs, action_size) action taken from that observation."""
    episode: jax.Array
    """(capacity, num_envs) int32 episode id (never decreasing in time within a column)."""
    insert_position: jax.Array
    """() int32 physical slot of the next write."""
    size: jax.Array
    """() int32 number of filled time slots (at most capacity)."""

    @property
    def capacity(self) -> int:
        return self.obs.shape[0]

    @property
    def num_envs(self) -> int:
        return self.obs.shape[1]


class GoalBatch(NamedTuple):
    """A CRL training batch of (state, action, future goal) rows, plus where each came from."""

    obs: jax.Array
    """(rows, obs_size) anchor observation s_t."""
    action: jax.Array
    """(rows, action_size) action a_t taken at the anchor."""
    achieved_goal: jax.Array
    """(rows, goal_size) the anchor's own goal coordinates (cube positions): the shortcut's input."""
    goal: jax.Array
    """(rows, goal_size) achieved goal of the future state s_{t+k}: the positive."""
    trajectory: jax.Array
    """(rows,) index 0 .. num_trajectories - 1 of the row's trajectory within the batch."""
    env: jax.Array
    """(rows,) environment column of the row."""
    anchor_time: jax.Array
    """(rows,) logical time of the anchor (0 = oldest stored slot)."""
    goal_time: jax.Array
    """(rows,) logical time of the future state (anchor_time + offset)."""
    offset: jax.Array
    """(rows,) k >= 1."""
    horizon: jax.Array
    """(rows,) K: the largest offset the anchor's episode allows (its last stored state)."""
    valid: jax.Array
    """(rows,) bool: False only if no stored episode had two states (an unfilled buffer)."""


def init(capacity: int, num_envs: int, obs_size: int, action_size: int,
         dtype=jnp.float32) -> TrajectoryBuffer:
    """An empty buffer (zeros; `size` 0)."""
    return TrajectoryBuffer(
        obs=jnp.zeros((capacity, num_envs, obs_size), dtype),
        action=jnp.zeros((capacity, num_envs, action_size), dtype),
        episode=jnp.zeros((capacity, num_envs), jnp.int32),
        insert_position=jnp.zeros((), jnp.int32),
        size=jnp.zeros((), jnp.int32),
    )


def insert(buffer: TrajectoryBuffer, obs: jax.Array, action: jax.Array,
           episode: jax.Array) -> TrajectoryBuffer:
    """Write a rollout of T steps, shapes (T, num_envs, ...), at the moving write index.

    T may be anything up to the capacity; a rollout that passes the end of the ring wraps to
    its start, overwriting the oldest slots.
    """
    steps = obs.shape[0]
    if steps > buffer.capacity:
        raise ValueError(f"rollout of {steps} steps exceeds the buffer capacity {buffer.capacity}")
    slots = (buffer.insert_position + jnp.arange(steps)) % buffer.capacity
    return buffer.replace(
        obs=buffer.obs.at[slots].set(obs.astype(buffer.obs.dtype), unique_indices=True),
        action=buffer.action.at[slots].set(action.astype(buffer.action.dtype),
                                           unique_indices=True),
        episode=buffer.episode.at[slots].set(episode.astype(jnp.int32), unique_indices=True),
        insert_position=(buffer.insert_position + steps) % buffer.capacity,
        size=jnp.minimum(buffer.size + steps, buffer.capacity),
    )


def physical_slot(buffer: TrajectoryBuffer, logical_time: jax.Array) -> jax.Array:
    """Physical slot of a logical time (0 = oldest stored step, size - 1 = newest)."""
    return (buffer.insert_position - buffer.size + logical_time) % buffer.capacity


def _episode_at(buffer: TrajectoryBuffer, env: jax.Array, logical_time: jax.Array) -> jax.Array:
    return buffer.episode[physical_slot(buffer, logical_time), env]


def episode_bounds(buffer: TrajectoryBuffer, env: jax.Array,
                   logical_time: jax.Array) -> tuple[jax.Array, jax.Array]:
    """First and last logical time of the stored part of the episode through (env, time).

    Vectorised binary searches with a fixed number of halvings (ceil(log2(capacity + 1))),
    relying on episode ids never decreasing in time within a column.
    """
    own = _episode_at(buffer, env, logical_time)
    iterations = max(1, math.ceil(math.log2(buffer.capacity + 1)))

    def halve_towards_end(_, bounds):
        lo, hi = bounds  # invariant: lo in the episode, hi past it (or == size)
        mid = (lo + hi) // 2
        inside = _episode_at(buffer, env, mid) == own
        active = hi - lo > 1
        return (jnp.where(active & inside, mid, lo), jnp.where(active & ~inside, mid, hi))

    def halve_towards_start(_, bounds):
        lo, hi = bounds  # invariant: hi in the episode, lo before it (or == -1)
        mid = (lo + hi) // 2
        inside = _episode_at(buffer, env, mid) == own
        active = hi - lo > 1
        return (jnp.where(active & ~inside, mid, lo), jnp.where(active & inside, mid, hi))

    end, _ = jax.lax.fori_loop(0, iterations, halve_towards_end,
                               (logical_time, jnp.broadcast_to(buffer.size, logical_time.shape)))
    _, start = jax.lax.fori_loop(0, iterations, halve_towards_start,
                                 (jnp.full_like(logical_time, -1), logical_time))
    return start, end


def truncated_geometric_offset(key: jax.Array, horizon: jax.Array, discount: float) -> jax.Array:
    """k in 1..horizon with P(k) proportional to discount^k, by inverting the CDF.

    P(k <= m) = (1 - discount^m) / (1 - discount^horizon), so k = ceil(log(1 - u (1 -
    discount^horizon)) / log discount) for u ~ U[0, 1); discount = 1 gives the uniform law.
    """
    u = jax.random.uniform(key, horizon.shape)
    horizon_f = horizon.astype(jnp.float32)
    if discount >= 1.0:
        k = jnp.floor(u * horizon_f) + 1.0
    else:
        log_discount = math.log(discount)
        mass = -jnp.expm1(horizon_f * log_discount)  # 1 - discount^horizon
        k = jnp.ceil(jnp.log1p(-u * mass) / log_discount)
    return jnp.clip(k.astype(jnp.int32), 1, horizon)


def distinct_columns(key: jax.Array, count: int, num_envs: int) -> jax.Array:
    """(count,) environment columns without replacement: the first `count` entries of
    ceil(count / num_envs) concatenated independent random permutations of 0 .. num_envs - 1
    (all distinct when count <= num_envs)."""
    copies = -(-count // num_envs)
    keys = jax.random.split(key, copies)
    perms = jax.vmap(lambda k: jax.random.permutation(k, num_envs))(keys)
    return perms.reshape(-1)[:count].astype(jnp.int32)


def sample_goal_batch(
    buffer: TrajectoryBuffer,
    key: jax.Array,
    *,
    num_trajectories: int,
    repetition_factor: int,
    discount: float,
    goal_size: int,
    max_tries: int = 8,
) -> GoalBatch:
    """num_trajectories * repetition_factor (state, action, future goal) rows (see module doc).

    The goal is `obs[..., :goal_size]` of the future state (the cube positions, as
    `StackingEnv.achieved_goal`). `max_tries` candidate time slots are drawn per trajectory, in
    its own column, and the first whose episode holds two or more stored states is kept; all
    tries fail only when (almost) no stored episode of that column has two states, and such
    rows are marked invalid.
    """
    r = repetition_factor
    key_env, key_time, key_anchor, key_offset = jax.random.split(key, 4)
    shape = (num_trajectories, max_tries)
    columns = distinct_columns(key_env, num_trajectories, buffer.num_envs)
    cand_env = jnp.broadcast_to(columns[:, None], shape)
    cand_time = jax.random.randint(key_time, shape, 0, jnp.maximum(buffer.size, 1))
    own = _episode_at(buffer, cand_env, cand_time)
    has_next = (cand_time + 1 < buffer.size) & (
        _episode_at(buffer, cand_env, jnp.minimum(cand_time + 1, buffer.size - 1)) == own)
    has_prev = (cand_time >= 1) & (
        _episode_at(buffer, cand_env, jnp.maximum(cand_time - 1, 0)) == own)
    usable = has_next | has_prev
    pick = jnp.argmax(usable, axis=1)
    rows = jnp.arange(num_trajectories)
    env = cand_env[rows, pick]
    time = cand_time[rows, pick]
    valid = usable[rows, pick]

    start, end = episode_bounds(buffer, env, time)
    # r anchors per trajectory, uniform on start .. end - 1 (states with a strictly later one).
    env = jnp.repeat(env, r)
    start, end, valid = jnp.repeat(start, r), jnp.repeat(end, r), jnp.repeat(valid, r)
    span = jnp.maximum(end - start, 1)
    u = jax.random.uniform(key_anchor, span.shape)
    anchor = start + jnp.minimum(jnp.floor(u * span).astype(jnp.int32), span - 1)
    horizon = jnp.maximum(end - anchor, 1)
    offset = truncated_geometric_offset(key_offset, horizon, discount)
    goal_time = anchor + offset

    anchor_slot = physical_slot(buffer, anchor)
    goal_slot = physical_slot(buffer, goal_time)
    anchor_obs = buffer.obs[anchor_slot, env]
    return GoalBatch(
        obs=anchor_obs,
        action=buffer.action[anchor_slot, env],
        achieved_goal=anchor_obs[:, :goal_size],
        goal=buffer.obs[goal_slot, env, :goal_size],
        trajectory=jnp.repeat(rows, r),
        env=env,
        anchor_time=anchor,
        goal_time=goal_time,
        offset=offset,
        horizon=horizon,
        valid=valid & (end > start),
    )


def trajectories_per_batch(batch_size: int, repetition_factor: int) -> int:
    """Trajectories in a batch of `batch_size` pairs with r pairs each: floor(B / r).

    When r does not divide B the batch has r * floor(B / r) rows (the remainder, fewer than
    r rows, is dropped), so that every trajectory contributes exactly r pairs; this is also
    what the StableCRL code does (1024 -> 1020 rows at r = 12).
    """
    if repetition_factor < 1:
        raise ValueError(f"repetition_factor must be >= 1, got {repetition_factor}")
    if batch_size < repetition_factor:
        raise ValueError(
            f"batch_size {batch_size} is smaller than repetition_factor {repetition_factor}: "
            "a batch must hold at least one trajectory's r pairs")
    return batch_size // repetition_factor
