"""The Warp backend (`Task(backend="mjx_warp")`, repro.stacking.warp) on the CPU: the
option's validation before anything compiles, its config round trip, the `Data.where`
merges of the env, and the batching that sizes Warp's shared buffers per world.

Where warp-lang is installed (the `warp` extra), the slow tests also step the Warp
physics (Warp runs on the CPU too) against MJX's JAX implementation and overflow a buffer
on purpose; the GPU checks are benchmarks/warp_checks.py."""

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from repro import contracts, stacking
from repro.registry import config as run_config
from repro.stacking import warp as warp_backend
from repro.task import Task

HAS_WARP = warp_backend.warp_version() is not None


# ---------------------------------------------------------------- the option


def test_the_backend_names_both_mjx_implementations_and_the_host():
    assert contracts.BACKENDS == ("mjx", "mjx_warp", "host")
    assert stacking.BACKENDS == contracts.BACKENDS


def test_a_bad_backend_is_refused_naming_the_allowed_ones():
    with pytest.raises(ValueError) as err:
        Task(num_cubes=3, backend="warp")
    for name in ("mjx", "mjx_warp", "host"):
        assert repr(name) in str(err.value) or name in str(err.value)
    with pytest.raises(ValueError, match="mjx_warp"):
        run_config.resolve("ppo_3c_pd5", "smoke", ["backend=gpu"])


def test_warp_without_warp_lang_is_refused_before_anything_is_built(monkeypatch):
    monkeypatch.setattr(warp_backend, "warp_version", lambda: None)
    built = []
    monkeypatch.setattr(warp_backend.WarpStackingEnv, "_device_model",
                        lambda self: built.append(1) or (None, None))
    with pytest.raises(ValueError) as err:
        stacking.make(3, backend="mjx_warp")
    message = str(err.value)
    assert "warp-lang is not installed" in message and warp_backend.WARP_REQUIREMENT in message
    assert "mjx" in message and "host" in message
    assert not built  # refused before the model was put on a device


def test_buffer_sizes_must_be_positive_integers(monkeypatch):
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="contacts_per_world"):
            warp_backend.WarpStackingEnv(Task(num_cubes=1), contacts_per_world=bad)


def test_the_backend_round_trips_through_the_run_config():
    cfg = run_config.resolve("ppo_3c_pd5", "gpu", ["backend=mjx_warp"])
    assert cfg.agent.task.backend == "mjx_warp"
    record = json.loads(json.dumps(cfg.to_dict()))
    assert record["agent"]["task"]["backend"] == "mjx_warp"
    back = run_config.RunConfig.from_dict(record)
    assert back.agent.task == cfg.agent.task
    assert back.agent == cfg.agent
    assert Task.from_dict(json.loads(json.dumps(cfg.agent.task.to_dict()))).backend == "mjx_warp"
    # the default stays MJX's JAX implementation
    assert run_config.resolve("ppo_3c_pd5", "gpu").agent.task.backend == "mjx"


# ---------------------------------------------------------------- the merges


def _reference_where(cond, a, b):
    return jax.tree.map(lambda x, y: np.where(np.asarray(cond), np.asarray(x), np.asarray(y)), a, b)


@pytest.fixture(scope="module")
def env1():
    return stacking.make(1, "pd", 5)


def test_merge_data_is_a_leafwise_where_under_the_jax_implementation(env1):
    a = env1.reset(jax.random.PRNGKey(0)).data
    b = env1.reset(jax.random.PRNGKey(1)).data
    for cond in (True, False):
        got = env1.merge_data(jnp.array(cond), a, b)
        want = _reference_where(cond, a, b)
        for g, w in zip(jax.tree.leaves(got), jax.tree.leaves(want)):
            np.testing.assert_array_equal(np.asarray(g), w)
    # per world under vmap: world 0 takes a, world 1 takes b
    both = jax.tree.map(lambda x, y: jnp.stack([x, y]), a, b)
    swapped = jax.tree.map(lambda x, y: jnp.stack([y, x]), a, b)
    got = jax.vmap(env1.merge_data)(jnp.array([True, False]), both, swapped)
    np.testing.assert_array_equal(np.asarray(got.qpos), np.stack([a.qpos, a.qpos]))


def test_both_merges_of_the_env_go_through_data_where(env1, monkeypatch):
    calls = []
    original = type(a := env1.reset(jax.random.PRNGKey(0)).data).where

    def spy(self, done, other):
        calls.append(type(self).__name__)
        return original(self, done, other)

    monkeypatch.setattr(type(a), "where", spy)
    env = stacking.AutoReset(env1)
    state = env.reset(jax.random.PRNGKey(0))
    jax.eval_shape(env.step, state, jnp.zeros(5))
    # one non-finite keep per raw step of the scan (traced once) and one auto-reset merge
    assert len(calls) >= 2


# ---------------------------------------------------------------- worlds per physics call


def _toy(seen):
    """A one-world physics on a dict of a per-world leaf and a shared one: the shared leaf
    must arrive without a world axis, the per-world one with the explicit batch."""

    def step_worlds(data, ctrl):
        seen.append(int(data["q"].shape[0]))
        assert data["shared"].shape == (3,)
        return {"q": data["q"] * 2.0 + ctrl + data["shared"].sum(), "shared": data["shared"]}

    return warp_backend.worlds_batched(step_worlds, lambda path: "shared" in jax.tree_util.keystr(path))


def _reference(data, ctrl):
    return data["q"] * 2.0 + ctrl + data["shared"].sum()


def test_one_physics_call_sees_every_world_of_nested_vmaps():
    seen = []
    one = _toy(seen)
    q = jnp.arange(2 * 5 * 4, dtype=jnp.float32).reshape(2, 5, 4)
    ctrl = jnp.ones((2, 5, 4))
    shared = jnp.array([1.0, 2.0, 3.0])
    f = jax.jit(jax.vmap(jax.vmap(lambda q, c: one({"q": q, "shared": shared}, c))))
    out = f(q, ctrl)
    assert max(seen) == 10  # seeds x envs worlds, stepped as one batch
    want = jax.vmap(jax.vmap(lambda q, c: _reference({"q": q, "shared": shared}, c)))(q, ctrl)
    np.testing.assert_allclose(np.asarray(out["q"]), np.asarray(want))
    assert out["shared"].shape == (2, 5, 3)  # handed back unchanged to every world


def test_one_world_and_unbatched_arguments_are_stepped_too():
    seen = []
    one = _toy(seen)
    shared = jnp.array([0.5, 0.0, 0.0])
    out = jax.jit(lambda q: one({"q": q, "shared": shared}, jnp.zeros(4)))(jnp.ones(4))
    np.testing.assert_allclose(np.asarray(out["q"]), 2.5)
    assert seen[-1] == 1
    # a control shared by every world (in_axes None) is broadcast to them
    out = jax.vmap(lambda q: one({"q": q, "shared": shared}, jnp.ones(4)))(jnp.zeros((3, 4)))
    np.testing.assert_allclose(np.asarray(out["q"]), 1.5)
    assert max(seen) == 3


# ---------------------------------------------------------------- Warp itself (warp-lang installed)


@pytest.mark.slow
@pytest.mark.skipif(not HAS_WARP, reason="warp-lang is not installed (the `warp` extra)")
def test_warp_physics_agrees_with_the_jax_implementation_for_the_first_decisions():
    ej = stacking.make(2, "pd", 5, backend="mjx")
    ew = stacking.make(2, "pd", 5, backend="mjx_warp")
    keys = jax.random.split(jax.random.PRNGKey(0), 6).reshape(2, 3, 2)
    acts = jax.random.uniform(jax.random.PRNGKey(1), (2, 3, 5), minval=-1, maxval=1)

    def roll(env):
        def f(k, a):
            s = env.reset(k)
            for _ in range(2):
                s = env.step(s, a)
            return s.obs
        return jax.jit(jax.vmap(jax.vmap(f)))

    oj, ow = roll(ej)(keys, acts), roll(ew)(keys, acts)
    assert 6 in ew.worlds_stepped  # a seed group's 2 x 3 worlds in one buffer of 6 x 64
    np.testing.assert_allclose(np.asarray(ow[..., :6]), np.asarray(oj[..., :6]), atol=1e-4)


@pytest.mark.slow
@pytest.mark.skipif(not HAS_WARP, reason="warp-lang is not installed (the `warp` extra)")
def test_a_contact_buffer_too_small_stops_the_run():
    env = warp_backend.WarpStackingEnv(Task(num_cubes=2), contacts_per_world=1)
    keys = jax.random.split(jax.random.PRNGKey(0), 4)

    def f(k):
        s = env.reset(k)
        return env.step(s, jnp.zeros(5)).obs

    with pytest.raises(Exception, match="overflowed"):
        jax.block_until_ready(jax.jit(jax.vmap(f))(keys))


def test_every_backend_names_its_physics_in_the_benchmark_rows():
    assert set(contracts.BENCH_IMPLS) == set(contracts.BACKENDS)
    assert len(set(contracts.BENCH_IMPLS.values())) == len(contracts.BACKENDS)
    for columns in (contracts.BENCH_COLUMNS, contracts.BENCH_ENV_COLUMNS):
        assert columns.index("impl") == columns.index("backend") + 1
        assert {"device", "commit", "warp"} <= set(columns)


def test_a_warp_run_records_that_it_is_not_bit_reproducible():
    """run.json of an mjx_warp run says its reruns differ (repro.driver.training), and names
    the warp-lang version among the packages."""
    import typing

    from repro import contracts
    from repro.driver import training

    assert set(training.NOT_BIT_REPRODUCIBLE) == {"mjx_warp"}
    assert set(training.NOT_BIT_REPRODUCIBLE) <= set(typing.get_args(contracts.Backend))
    assert "warp-lang" in training.VERSIONED_PACKAGES
    assert "warp-lang" in training.package_versions()
