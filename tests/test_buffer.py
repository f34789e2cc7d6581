"""Tests of the CRL ring trajectory buffer and its future-goal sampling (issue 4, item 8).

Observations are synthetic codes so that every sampled row can be decoded and checked
against a brute-force history: obs = (global step, env, episode id, 0).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from repro.agents.crl import buffer as rb

OBS_SIZE, ACTION_SIZE, GOAL_SIZE = 4, 2, 3


def _episode_ids(rng: np.random.Generator, steps: int, num_envs: int, lo: int, hi: int):
    """(steps, num_envs) non-decreasing episode counters with random episode lengths."""
    ids = np.zeros((steps, num_envs), np.int32)
    for e in range(num_envs):
        t, ep = 0, int(rng.integers(0, 3))
        while t < steps:
            length = int(rng.integers(lo, hi + 1))
            ids[t:t + length, e] = ep
            t, ep = t + length, ep + 1
    return ids


def _fill(capacity: int, num_envs: int, chunks: list[int], seed: int, lo: int, hi: int):
    """Insert rollouts of the given lengths; return the buffer and the full history."""
    rng = np.random.default_rng(seed)
    total = sum(chunks)
    episode = _episode_ids(rng, total, num_envs, lo, hi)
    step = np.broadcast_to(np.arange(total)[:, None], (total, num_envs))
    env = np.broadcast_to(np.arange(num_envs)[None, :], (total, num_envs))
    obs = np.stack([step, env, episode, np.zeros_like(step)], -1).astype(np.float32)
    action = rng.normal(size=(total, num_envs, ACTION_SIZE)).astype(np.float32)
    buf = rb.init(capacity, num_envs, OBS_SIZE, ACTION_SIZE)
    insert = jax.jit(rb.insert)
    t = 0
    for n in chunks:
        buf = insert(buf, jnp.asarray(obs[t:t + n]), jnp.asarray(action[t:t + n]),
                     jnp.asarray(episode[t:t + n]))
        t += n
    return buf, dict(obs=obs, action=action, episode=episode, total=total)


@functools.partial(jax.jit, static_argnames=("num_trajectories", "repetition_factor", "discount"))
def _sample(buf, key, num_trajectories, repetition_factor, discount):
    return rb.sample_goal_batch(buf, key, num_trajectories=num_trajectories,
                                repetition_factor=repetition_factor, discount=discount,
                                goal_size=GOAL_SIZE)


def _np(batch):
    return jax.tree.map(np.asarray, batch)


@pytest.fixture(scope="module")
def wrapped():
    """Capacity 50, 6 envs, 7 rollouts of uneven lengths (ring wraps several times)."""
    return _fill(capacity=50, num_envs=6, chunks=[13, 20, 9, 31, 17, 25, 11], seed=0, lo=1, hi=15)


def test_insert_wraps_and_keeps_the_newest(wrapped):
    buf, hist = wrapped
    assert int(buf.size) == 50
    assert int(buf.insert_position) == hist["total"] % 50
    newest = np.asarray(buf.obs)[np.asarray(rb.physical_slot(buf, jnp.arange(50)))]
    np.testing.assert_array_equal(newest, hist["obs"][-50:])


def test_no_goal_crosses_episode_or_trajectory_boundary(wrapped):
    buf, hist = wrapped
    b = _np(_sample(buf, jax.random.key(1), 400, 5, 0.9))
    assert b.valid.all()
    step, env, episode = (b.obs[:, i].astype(int) for i in range(3))
    g_step, g_env, g_episode = (b.goal[:, i].astype(int) for i in range(3))
    oldest = hist["total"] - 50
    assert (step >= oldest).all() and (g_step >= oldest).all(), "read an overwritten slot"
    assert (g_env == env).all(), "goal from another environment"
    assert (g_episode == episode).all(), "goal from another episode"
    assert (g_step > step).all(), "goal not strictly in the future"
    assert (b.offset == g_step - step).all()
    np.testing.assert_array_equal(b.action, hist["action"][step, env])
    # The horizon K is the distance to the episode's last stored state (brute force).
    ids = hist["episode"]
    last = np.array([np.max(np.nonzero(ids[oldest:, e] == ep)[0]) + oldest
                     for e, ep in zip(env, episode)])
    np.testing.assert_array_equal(b.horizon, last - step)
    assert (g_step <= last).all()
    # Episodes cut by the ring's wrap (begun before `oldest`) are sampled too.
    first_kept = ids[oldest]
    assert np.any(episode == first_kept[env]), "the wrapped episodes were never sampled"


def test_every_trajectory_contributes_exactly_r_rows(wrapped):
    buf, _ = wrapped
    r, n = 12, 37
    b = _np(_sample(buf, jax.random.key(2), n, r, 0.99))
    assert b.obs.shape[0] == n * r
    counts = np.bincount(b.trajectory, minlength=n)
    np.testing.assert_array_equal(counts, np.full(n, r))
    for j in range(n):
        rows = b.trajectory == j
        assert len(set(b.obs[rows, 1].astype(int))) == 1, "one trajectory, one environment"
        assert len(set(b.obs[rows, 2].astype(int))) == 1, "one trajectory, one episode"
    # The r pairs are drawn independently, not copies of one pair.
    distinct = [len(set(b.anchor_time[b.trajectory == j])) for j in range(n)]
    assert np.mean(distinct) > 2


def test_r1_batch_takes_every_column_once(law_buffer):
    """At r = 1 with B = num_envs every row comes from a different env column (the authors'
    buffer takes one window from each column, without replacement), so no row has a
    negative from its own environment. With replacement, 16 rows from 16 columns are all
    distinct with probability 16! / 16^16 (about 1e-6)."""
    for seed in range(5):
        b = _np(_sample(law_buffer, jax.random.key(40 + seed), 16, 1, 0.99))
        assert b.valid.all()
        np.testing.assert_array_equal(np.sort(b.env), np.arange(16))
        np.testing.assert_array_equal(b.obs[:, 1].astype(int), b.env)  # decoded from the obs


def test_trajectories_take_distinct_columns_until_all_are_used(law_buffer):
    """r > 1: the B / r trajectories sit in distinct columns (the authors' first B / r
    windows of a permutation); more trajectories than columns use each column floor or
    ceil(n / num_envs) times."""
    b = _np(_sample(law_buffer, jax.random.key(50), 5, 12, 0.99))
    assert len(set(b.env[::12])) == 5
    b = _np(_sample(law_buffer, jax.random.key(51), 40, 2, 0.99))
    counts = np.bincount(b.env[::2], minlength=16)
    assert counts.min() == 2 and counts.max() == 3 and counts.sum() == 40


def test_distinct_columns_is_a_permutation_prefix():
    cols = np.asarray(rb.distinct_columns(jax.random.key(9), 20, 8))
    assert len(cols) == 20
    for lo in (0, 8):
        np.testing.assert_array_equal(np.sort(cols[lo:lo + 8]), np.arange(8))
    assert len(set(cols[16:])) == 4


def test_batch_rows_when_not_divisible():
    assert rb.trajectories_per_batch(1024, 1) == 1024
    assert rb.trajectories_per_batch(1024, 12) == 85  # 1020 rows: the 4 left over are dropped
    assert rb.trajectories_per_batch(1024, 48) == 21
    with pytest.raises(ValueError):
        rb.trajectories_per_batch(8, 12)


def _chi_square_p(offsets, horizons, discount, max_bin=15):
    """p-value of observed offsets against the truncated geometric law, row by row."""
    k = np.arange(1, horizons.max() + 1)
    probs = np.where(k[None] <= horizons[:, None], discount ** k[None], 0.0)
    probs /= probs.sum(1, keepdims=True)
    expected = probs.sum(0)
    observed = np.bincount(offsets, minlength=k.max() + 1)[1:]
    edges = min(max_bin, len(k))
    exp_binned = np.append(expected[:edges - 1], expected[edges - 1:].sum())
    obs_binned = np.append(observed[:edges - 1], observed[edges - 1:].sum())
    assert exp_binned.min() >= 5, exp_binned
    return stats.chisquare(obs_binned, exp_binned).pvalue


@pytest.fixture(scope="module")
def law_buffer():
    """Long and short episodes, so that truncation matters for many anchors."""
    return _fill(capacity=120, num_envs=16, chunks=[60, 60, 40], seed=3, lo=2, hi=40)[0]


@pytest.mark.parametrize("discount", [0.9, 0.99])
def test_offsets_follow_truncated_geometric_law(law_buffer, discount):
    b = _np(_sample(law_buffer, jax.random.key(4), 2000, 10, discount))
    assert _chi_square_p(b.offset, b.horizon, discount) > 1e-3


def test_law_test_detects_a_wrong_discount(law_buffer):
    """The chi-square test above has power: offsets drawn with 0.8 fail the 0.9 law."""
    b = _np(_sample(law_buffer, jax.random.key(5), 2000, 10, 0.8))
    assert _chi_square_p(b.offset, b.horizon, 0.9) < 1e-6


def test_truncated_geometric_offsets_exact_small_horizon():
    """Direct frequencies for a fixed horizon K = 4 against (0.5^k) / sum(0.5^j)."""
    k = rb.truncated_geometric_offset(jax.random.key(6), jnp.full((40000,), 4), 0.5)
    freq = np.bincount(np.asarray(k), minlength=5)[1:] / 40000
    law = 0.5 ** np.arange(1, 5)
    np.testing.assert_allclose(freq, law / law.sum(), atol=0.01)


def test_unfilled_buffer_is_marked_invalid():
    buf = rb.init(10, 2, OBS_SIZE, ACTION_SIZE)
    b = _np(_sample(buf, jax.random.key(7), 4, 2, 0.99))
    assert not b.valid.any()
    one = rb.insert(buf, jnp.zeros((1, 2, OBS_SIZE)), jnp.zeros((1, 2, ACTION_SIZE)),
                    jnp.zeros((1, 2), jnp.int32))
    assert not _np(_sample(one, jax.random.key(8), 4, 2, 0.99)).valid.any()


def test_insert_updates_a_donated_buffer_in_place():
    buf = rb.init(8, 2, OBS_SIZE, ACTION_SIZE)
    insert = jax.jit(rb.insert, donate_argnums=0)
    old = buf.obs
    new = insert(buf, jnp.ones((3, 2, OBS_SIZE)), jnp.ones((3, 2, ACTION_SIZE)),
                 jnp.ones((3, 2), jnp.int32))
    assert int(new.size) == 3
    if jax.default_backend() != "cpu":  # CPU ignores donation (with a warning)
        assert old.is_deleted()
