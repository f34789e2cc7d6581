"""The MJX stacking environment against the physical facts of DESIGN.md and issue 2."""

import itertools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx
from scipy.optimize import linear_sum_assignment

from repro import stacking
from repro.stacking import control, scene


@pytest.fixture(scope="module")
def env1():
    return stacking.make(1, "pd", 5)


@pytest.fixture(scope="module")
def env1_fns(env1):
    return jax.jit(env1.reset), jax.jit(env1.step)


# --- scene ---------------------------------------------------------------------------

@pytest.mark.parametrize("n", range(1, 10))
def test_scene_constants(n):
    m = scene.build_model(n)
    assert m.nbody == n + 1 and m.nu == 4 * n and m.njnt == n
    np.testing.assert_allclose(m.body_mass[1:], 1240 * 0.04**3, rtol=1e-6)
    np.testing.assert_allclose(m.dof_damping, 0.1)
    np.testing.assert_allclose(m.dof_armature, 0.001)
    assert m.opt.timestep == 0.005
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    ranges = m.actuator_ctrlrange.reshape(n, 4, 2)
    np.testing.assert_allclose(ranges[:, 0], [[-0.1, 0.1]] * n)
    np.testing.assert_allclose(ranges[:, 2], [[0.0, 1.0]] * n)
    np.testing.assert_allclose(ranges[:, 3], [[-0.1, 0.1]] * n)


def test_tower_holds_without_force():
    """A 6-cube tower at rest stays put for 2 s of simulation with no force (< 5 mm)."""
    env = stacking.make(6, "raw")
    tower = env.goal_tower(jax.random.PRNGKey(1))
    quat = jnp.tile(jnp.array([1.0, 0, 0, 0]), (6, 1))
    qpos = jnp.concatenate([tower, quat], axis=-1).reshape(-1)
    data = env._template.replace(qpos=qpos)
    physics = jax.jit(env._physics)
    zero = jnp.zeros(4 * 6)
    for _ in range(int(2.0 / scene.CONTROL_DT)):
        data = physics(data, zero)
    moved = np.linalg.norm(np.asarray(env.cube_pos(data)) - np.asarray(tower), axis=-1)
    assert moved.max() < 0.005, moved


# --- action spaces -------------------------------------------------------------------

def test_select_bins():
    for n in range(1, 10):
        s = jnp.linspace(-1, 1, 1001)
        idx = np.asarray(jax.vmap(lambda x: control.selected_cube(x, n))(s))
        assert idx.min() == 0 and idx.max() == n - 1
        # equal bins: each cube owns about 1/n of the interval
        counts = np.bincount(idx, minlength=n)
        assert np.all(np.abs(counts - 1001 / n) <= 2)


def test_pd5_reaches_random_waypoints(env1, env1_fns):
    """A lone cube driven by PD-5 ends within 1 cm and 0.05 rad of each reachable waypoint."""
    reset, step = env1_fns
    rng = np.random.default_rng(0)
    state = reset(jax.random.PRNGKey(3))
    for _ in range(4):
        action = jnp.asarray(np.r_[rng.uniform(-0.9, 0.9, 4), 0.0], jnp.float32)
        target_pos, target_yaw = control.waypoint(action, 1)
        for _ in range(30):  # bounded: 30 decisions = 3 s
            state = step(state, action)
        q = np.asarray(state.data.qpos)
        assert np.linalg.norm(q[:3] - np.asarray(target_pos)) < 0.01
        assert abs(float(control.wrap_angle(control.yaw_of(q[3:7]) - target_yaw))) < 0.05


def test_raw_moves_only_selected_cube():
    env = stacking.make(3, "raw")
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    before = np.asarray(env.cube_pos(state.data))
    step = jax.jit(env.step)
    action = jnp.array([1.0, 0.0, 1.0, 0.0, 0.0])  # push +x and lift: cube 0 (select -> bin 1 of 3)
    for _ in range(10):
        state = step(state, action)
    after = np.asarray(env.cube_pos(state.data))
    moved = np.linalg.norm(after - before, axis=-1)
    assert moved[1] > 0.02
    assert moved[0] < 1e-3 and moved[2] < 1e-3


# --- reset and goals -----------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 4, 9])
def test_reset_no_interpenetration(n):
    env = stacking.make(n)
    pos = np.asarray(jax.vmap(env.initial_positions)(jax.random.split(jax.random.PRNGKey(n), 2000)))
    assert np.all(np.abs(pos[..., :2]) <= scene.WORKSPACE_XY)
    np.testing.assert_allclose(pos[..., 2], scene.HALF_SIZE)
    if n > 1:
        d = np.linalg.norm(pos[:, :, None, :2] - pos[:, None, :, :2], axis=-1)
        d[:, np.arange(n), np.arange(n)] = np.inf
        # cubes of any yaw touch only if their centres are closer than 4 cm * sqrt(2)
        assert d.min() > 2 * scene.HALF_SIZE * np.sqrt(2)
    if n != 9:
        return
    # and the simulator agrees: no contacts between cubes right after reset
    state = jax.jit(env.reset)(jax.random.PRNGKey(7))
    d = jax.jit(mjx.forward)(env.mjx_model, state.data)
    geoms = np.asarray(d._impl.contact.geom) if hasattr(d, "_impl") else np.asarray(d.contact.geom)
    dist = np.asarray(d._impl.contact.dist) if hasattr(d, "_impl") else np.asarray(d.contact.dist)
    cube_cube = (geoms[:, 0] > 0) & (geoms[:, 1] > 0)
    assert np.all(dist[cube_cube] > 0)


@pytest.mark.parametrize("n", [1, 3, 9])
def test_goal_tower_geometry(n):
    env = stacking.make(n)
    goals = np.asarray(jax.vmap(env.goal_tower)(jax.random.split(jax.random.PRNGKey(0), 500)))
    np.testing.assert_allclose(goals[:, :, 0], goals[:, :1, 0].repeat(n, 1))
    np.testing.assert_allclose(goals[:, :, 1], goals[:, :1, 1].repeat(n, 1))
    np.testing.assert_allclose(goals[0, :, 2], 0.02 + 0.04 * np.arange(n), atol=1e-7)
    assert np.all(np.abs(goals[..., :2]) <= scene.WORKSPACE_XY)
    # the base is spread over the workspace, not stuck in one place
    assert goals[:, 0, 0].std() > 0.05


# --- reward and matching -------------------------------------------------------------

@pytest.mark.parametrize("n", range(1, 10))
def test_matching_equals_scipy(n):
    rng = np.random.default_rng(n)
    cases = 1000
    cubes = rng.uniform(-0.3, 0.3, (cases, n, 3)).astype(np.float32)
    goals = rng.uniform(-0.3, 0.3, (cases, n, 3)).astype(np.float32)
    # duplicated goal slots in a quarter of the cases
    dup = rng.random(cases) < 0.25
    if n > 1:
        goals[dup, 1] = goals[dup, 0]
    got = np.asarray(jax.jit(jax.vmap(stacking.matched_distances))(cubes, goals))
    for c in range(cases):
        cost = np.linalg.norm(cubes[c, :, None] - goals[c, None], axis=-1)
        r, k = linear_sum_assignment(cost)
        np.testing.assert_allclose(got[c].sum(), cost[r, k].sum(), rtol=1e-5, atol=1e-6)
        # every entry is the distance of its cube to some slot, slots used once
        assert np.all(np.min(np.abs(cost - got[c][:, None]), axis=1) < 1e-5)


def test_reward_and_success_thresholds():
    d = jnp.array([[0.0, 0.0], [0.01, 0.019], [0.03, 0.01], [0.06, 0.0]])
    np.testing.assert_allclose(stacking.dense_reward(d), np.sum(1 - np.tanh(5 * np.asarray(d)), -1), rtol=1e-6)
    m = stacking.success_metrics(d)
    np.testing.assert_array_equal(m["success"], [1, 1, 0, 0])
    np.testing.assert_array_equal(m["easy_success"], [1, 1, 1, 0])


# --- episodes ------------------------------------------------------------------------

def test_episode_length():
    for n, k in itertools.product((1, 4), (1, 5, 7)):
        env = stacking.make(n, "pd", k)
        assert env.episode_length == -(-(100 + 50 * n) // k)
    assert stacking.make(3, "raw").episode_length == 250
    assert stacking.make(1, "pd", 5, episode_steps=15).episode_length == 3


def test_done_and_auto_reset_under_vmap():
    """Episodes end after episode_length decisions; AutoReset starts the next one in place."""
    env = stacking.AutoReset(stacking.make(1, "pd", 5, episode_steps=10))
    keys = jax.random.split(jax.random.PRNGKey(0), 64)
    state = jax.jit(jax.vmap(env.reset))(keys)
    step = jax.jit(jax.vmap(env.step))
    first_goal = np.asarray(state.goal)
    state = step(state, jnp.zeros((64, 5)))
    assert np.all(np.asarray(state.done) == 0) and np.all(np.asarray(state.info["steps"]) == 1)
    state = step(state, jnp.zeros((64, 5)))
    assert np.all(np.asarray(state.done) == 1) and np.all(np.asarray(state.info["truncation"]) == 1)
    assert np.all(np.asarray(state.info["episode"]) == 1)
    assert np.all(np.asarray(state.info["steps"]) == 0)
    assert not np.allclose(np.asarray(state.goal), first_goal)  # new goals were drawn
    state = step(state, jnp.zeros((64, 5)))
    assert np.all(np.asarray(state.done) == 0)


def test_nonfinite_state_is_caught(env1_fns):
    reset, step = env1_fns
    state = reset(jax.random.PRNGKey(0))
    # a NaN action drives the physics non-finite inside the step
    out = step(state, jnp.array([jnp.nan, 0.0, 0.0, 0.0, 0.0]))
    assert float(out.done) == 1.0 and float(out.info["nonfinite"]) == 1.0
    # the poisoned state is not propagated: the last finite state is kept, reward is 0
    assert np.all(np.isfinite(np.asarray(out.obs))) and float(out.reward) == 0.0


# --- determinism, batching, errors ---------------------------------------------------

def test_same_key_bitwise_identical_trajectory():
    env = stacking.make(2, "pd", 5)
    step = jax.jit(jax.vmap(env.step))
    reset = jax.jit(jax.vmap(env.reset))

    def rollout():
        s = reset(jax.random.split(jax.random.PRNGKey(5), 4))
        acts = jax.random.uniform(jax.random.PRNGKey(6), (5, 4, 5), minval=-1, maxval=1)
        obs = []
        for a in acts:
            s = step(s, a)
            obs.append(np.asarray(s.obs))
        return np.stack(obs)

    np.testing.assert_array_equal(rollout(), rollout())


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(num_cubes=0), "1..9"),
        (dict(num_cubes=10), "1..9"),
        (dict(num_cubes=3, control="joint"), "allowed: \\('raw', 'pd'\\)"),
        (dict(num_cubes=3, pd_steps=0), ">= 1"),
        (dict(num_cubes=3, gravity=0), "allowed"),
    ],
)
def test_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        stacking.make(**kwargs)


def test_sizes():
    env = stacking.make(4, "raw")
    s = jax.jit(env.reset)(jax.random.PRNGKey(0))
    assert s.obs.shape == (env.observation_size,) == (53,)
    assert s.goal.shape == (env.goal_size,) == (12,)
    assert env.action_size == 5
    np.testing.assert_array_equal(env.achieved_goal(s.obs), s.obs[:12])
