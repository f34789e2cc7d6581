"""The CRL buffer is sized per run: no more time slots than the run ever stores, with the
same batches as the full-capacity ring (which would never wrap either)."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from repro.registry import experiments
from repro.agents import registry
from repro.agents.crl import buffer as replay
from repro.agents.crl.config import CRLConfig


def test_buffer_slots_are_what_the_run_stores():
    cfg = CRLConfig(env_steps=8 * 4 * 3 * 2, num_evals=3, num_envs=8, unroll_length=4,
                    buffer_capacity=1000, min_replay_size=8, batch_size=16)
    assert cfg.iterations_per_chunk == 3
    assert cfg.buffer_slots == 2 * 3 * 4  # chunks x iterations x unroll
    assert dataclasses.replace(cfg, buffer_capacity=10).buffer_slots == 10
    # The gpu scale's runs store 80 iterations x 64 decisions per environment: 5,120 of
    # BuilderBench's 10,000 slots, half the memory.
    gpu = registry.config_for(experiments.EXPERIMENTS["crl_4c_pd5"], experiments.SCALES["gpu"])
    assert gpu.buffer_slots == gpu.num_chunks * gpu.iterations_per_chunk * gpu.unroll_length
    assert gpu.buffer_slots < gpu.buffer_capacity


def test_a_ring_sized_to_the_run_draws_the_same_batches():
    envs, obs_size, action_size, steps, rollouts = 5, 7, 5, 6, 4
    stored = steps * rollouts
    key = jax.random.PRNGKey(0)
    big = replay.init(1000, envs, obs_size, action_size)
    exact = replay.init(stored, envs, obs_size, action_size)
    episode = jnp.zeros((envs,), jnp.int32)
    for r in range(rollouts):
        key, k_obs, k_act, k_end = jax.random.split(key, 4)
        obs = jax.random.normal(k_obs, (steps, envs, obs_size))
        action = jax.random.normal(k_act, (steps, envs, action_size))
        ends = jax.random.bernoulli(k_end, 0.2, (steps, envs)).astype(jnp.int32)
        ids = episode + jnp.cumsum(ends, axis=0)
        episode = ids[-1]
        big = replay.insert(big, obs, action, ids)
        exact = replay.insert(exact, obs, action, ids)
    assert int(big.size) == int(exact.size) == stored
    for i in range(3):
        kwargs = dict(num_trajectories=6, repetition_factor=3, discount=0.9, goal_size=3)
        a = replay.sample_goal_batch(big, jax.random.PRNGKey(10 + i), **kwargs)
        b = replay.sample_goal_batch(exact, jax.random.PRNGKey(10 + i), **kwargs)
        for name, x, y in zip(a._fields, a, b):
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=name)
