"""The MJX stacking environment against the physical facts of the authors' task (docs/reference.md)."""

import itertools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx
from scipy import stats
from scipy.optimize import linear_sum_assignment

from repro import contracts, stacking
from repro.stacking import control, scene

# Every test here compiles or trains for minutes on 2 cores: outside `pytest -m "not slow"`.
pytestmark = pytest.mark.slow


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
    tower = env.goal_positions(jax.random.PRNGKey(1))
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
        target_pos, target_yaw = control.waypoint(action)
        for _ in range(30):  # bounded: 30 decisions = 3 s
            state = step(state, action)
        q = np.asarray(state.data.qpos)
        assert np.linalg.norm(q[:3] - np.asarray(target_pos)) < 0.01
        assert abs(float(control.wrap_angle(control.yaw_of(q[3:7]) - target_yaw))) < 0.05


def test_waypoint_map_spans_the_workspace_box():
    lo, hi = np.array(scene.WORKSPACE_LO), np.array(scene.WORKSPACE_HI)
    for a, want in ((-1.0, lo), (1.0, hi), (0.0, (lo + hi) / 2), (0.5, lo + 0.75 * (hi - lo))):
        pos, yaw = control.waypoint(jnp.full(5, a))
        np.testing.assert_allclose(pos, want, atol=1e-6)
        np.testing.assert_allclose(yaw, a * np.pi / 2, atol=1e-6)
    np.testing.assert_allclose(control.waypoint(jnp.full(5, 3.0))[0], hi, atol=1e-6)  # clipped


def _with_select(state, value):
    return state.replace(info={**state.info, "select": jnp.float32(value)})


def test_raw_moves_the_cube_selected_one_step_earlier():
    """Raw control: step t moves the cube that step t-1's select value picked (authors' env)."""
    env = stacking.make(3, "raw")
    state = _with_select(jax.jit(env.reset)(jax.random.PRNGKey(0)), 0.0)  # previous select: cube 1
    before = np.asarray(env.cube_pos(state.data))
    step = jax.jit(env.step)
    # this action selects cube 2 (select 0.9), but its forces go to cube 1 this step
    state = step(state, jnp.array([1.0, 0.0, 1.0, 0.0, 0.9]))
    first = np.asarray(env.cube_pos(state.data))
    # horizontal displacement: every cube settles a fraction of a mm into the floor at first
    moved = np.linalg.norm((first - before)[:, :2], axis=-1)
    assert moved[1] > 1e-4 and moved[0] < 1e-6 and moved[2] < 1e-6, moved
    assert float(state.obs[-1]) == pytest.approx(0.9)  # the obs holds the new raw select value
    for _ in range(10):
        state = step(state, jnp.array([1.0, 0.0, 1.0, 0.0, 0.9]))
    moved = np.linalg.norm((np.asarray(env.cube_pos(state.data)) - first)[:, :2], axis=-1)
    assert moved[2] > 0.02 and moved[0] < 1e-6
    state = step(state, jnp.array([0.0, 0.0, 0.0, 0.0, 7.0]))
    assert float(state.obs[-1]) == 1.0  # clipped


def test_pd_selects_with_its_own_action():
    env = stacking.make(3, "pd", 5)
    state = _with_select(jax.jit(env.reset)(jax.random.PRNGKey(0)), -1.0)
    before = np.asarray(env.cube_pos(state.data))
    state = jax.jit(env.step)(state, jnp.array([0.0, 0.0, 0.5, 0.0, 0.9]))
    moved = np.linalg.norm((np.asarray(env.cube_pos(state.data)) - before)[:, :2], axis=-1)
    assert moved[2] > 1e-3 and moved[0] < 1e-6 and moved[1] < 1e-6, moved


@pytest.mark.parametrize("n", [2, 3])  # two bin layouts; the rule holds for any N (1..9)
def test_pd_observation_holds_the_bin_centre(n):
    """Under PD-n the observation's last entry is the centre (2 k + 1) / N - 1 of the chosen
    cube's bin (the authors' PDWrapper steps the raw env with it; up to 1 / N away from the
    action's own value); select = 1 lies past the last bin in their digitize, whose centre
    is clipped to 1. Raw control keeps the action's own (clipped) value."""
    pd, raw = stacking.make(n, "pd", 5), stacking.make(n, "raw")
    state = jax.jit(pd.reset)(jax.random.PRNGKey(1))
    values = np.array([-1.0, -0.999, -0.3, 0.0, 0.123, 0.5, 0.77, 0.999, 1.0], np.float32)
    step = jax.jit(jax.vmap(pd.step, in_axes=(None, 0)))
    actions = jnp.asarray(np.c_[np.zeros((len(values), 4)), values], jnp.float32)
    out = step(state, actions)
    k = np.floor((values.astype(np.float64) + 1) / 2 * n)  # a plain re-computation
    want = np.minimum((2 * k + 1) / n - 1, 1.0)
    np.testing.assert_allclose(np.asarray(out.obs[:, -1]), want, atol=1e-6)
    np.testing.assert_allclose(np.asarray(out.info["select"]), want, atol=1e-6)
    assert np.abs(np.asarray(out.obs[:, -1]) - values).max() > 0.5 / n - 1e-3  # not the raw value
    raw_out = jax.jit(jax.vmap(raw.step, in_axes=(None, 0)))(jax.jit(raw.reset)(jax.random.PRNGKey(1)),
                                                              actions)
    np.testing.assert_allclose(np.asarray(raw_out.obs[:, -1]), values, atol=1e-7)


# --- reset and goals -----------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 4, 9])
def test_reset_distribution_is_the_authors(n):
    """Starts: x U[0.05, 0.10], y on the permuted 8 cm slots, z 0.02, identity; select U(-1, 1)."""
    env = stacking.make(n)
    keys = jax.random.split(jax.random.PRNGKey(n), 2000)
    states = jax.jit(jax.vmap(env.reset))(keys)
    q = np.asarray(states.data.qpos).reshape(-1, n, 7)
    pos, quat = q[..., :3], q[..., 3:]
    np.testing.assert_allclose(quat, np.tile([1.0, 0, 0, 0], (2000, n, 1)))
    np.testing.assert_allclose(pos[..., 2], 0.02, atol=1e-7)
    assert stats.kstest(pos[..., 0].ravel(), stats.uniform(0.05, 0.05).cdf).pvalue > 1e-3
    slots = (np.arange(n) - (n - 1) / 2) * 0.08
    np.testing.assert_allclose(np.sort(pos[..., 1], axis=1), np.tile(slots, (2000, 1)), atol=1e-6)
    if n > 1:  # every slot equally likely for cube 0 (a permutation, not a fixed order)
        counts = np.bincount(np.argmin(np.abs(pos[:, :1, 1] - slots), axis=1), minlength=n)
        assert stats.chisquare(counts).pvalue > 1e-3, counts
    sel = np.asarray(states.info["select"])
    assert stats.kstest(sel, stats.uniform(-1, 2).cdf).pvalue > 1e-3
    np.testing.assert_allclose(np.asarray(states.obs)[:, -1], sel)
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
    goals = np.asarray(jax.vmap(env.goal_positions)(jax.random.split(jax.random.PRNGKey(0), 2000)))
    np.testing.assert_allclose(goals[:, :, 0], goals[:, :1, 0].repeat(n, 1))
    np.testing.assert_allclose(goals[:, :, 1], goals[:, :1, 1].repeat(n, 1))
    np.testing.assert_allclose(goals[0, :, 2], 0.02 + 0.04 * np.arange(n), atol=1e-7)
    assert stats.kstest(goals[:, 0, 0], stats.uniform(0.22, 0.10).cdf).pvalue > 1e-3
    assert stats.kstest(goals[:, 0, 1], stats.uniform(-0.1, 0.2).cdf).pvalue > 1e-3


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
    got = np.asarray(jax.jit(jax.vmap(stacking.matched_distances))(cubes, goals)).astype(np.float64)
    differs = 0
    for c in range(cases):
        sq = np.sum((cubes[c, :, None].astype(np.float64) - goals[c, None]) ** 2, axis=-1)
        r, k = linear_sum_assignment(sq)  # the authors' cost: squared distances
        np.testing.assert_allclose(np.sum(got[c] ** 2), sq[r, k].sum(), rtol=1e-4, atol=1e-7)
        # every entry is the distance of its cube to some slot
        assert np.all(np.min(np.abs(np.sqrt(sq) - got[c][:, None]), axis=1) < 1e-5)
        r2, k2 = linear_sum_assignment(np.sqrt(sq))
        differs += not np.array_equal(k, k2)
    if n >= 3:  # the squared cost is not the plain one: some cases pick another assignment
        assert differs > 0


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


@pytest.mark.parametrize("mode", contracts.AUTO_RESETS)
def test_done_and_auto_reset_under_vmap(mode):
    """Episodes end after episode_length decisions; AutoReset starts the next one in place:
    from the environment's own first state ("first_state", the authors') or a new draw."""
    env = stacking.AutoReset(stacking.make(2, "pd", 5, episode_steps=10), mode=mode)
    keys = jax.random.split(jax.random.PRNGKey(0), 16)
    state = jax.jit(jax.vmap(env.reset))(keys)
    step = jax.jit(jax.vmap(env.step))
    first = jax.device_get(state)
    action = jnp.tile(jnp.array([0.5, 0.5, 0.2, 0.0, 0.0]), (16, 1))
    state = step(state, action)
    assert np.all(np.asarray(state.done) == 0) and np.all(np.asarray(state.info["steps"]) == 1)
    moved_obs = np.asarray(state.obs)
    state = step(state, action)
    assert np.all(np.asarray(state.done) == 1) and np.all(np.asarray(state.info["truncation"]) == 1)
    assert np.all(np.asarray(state.info["episode"]) == 1)
    assert np.all(np.asarray(state.info["steps"]) == 0)
    # the finished step's observation is kept for bootstrapping
    assert not np.allclose(np.asarray(state.info["final_obs"]), moved_obs)
    assert not np.allclose(np.asarray(state.info["final_obs"]), np.asarray(state.obs))
    if mode == "first_state":
        np.testing.assert_array_equal(np.asarray(state.goal), first.goal)
        np.testing.assert_array_equal(np.asarray(state.obs), first.obs)
        np.testing.assert_array_equal(np.asarray(state.data.qpos), first.data.qpos)
    else:
        assert not np.allclose(np.asarray(state.goal), first.goal)  # new goals were drawn
        assert not np.allclose(np.asarray(state.data.qpos), first.data.qpos)
    state = step(state, action)
    assert np.all(np.asarray(state.done) == 0)


def test_bad_auto_reset_mode():
    with pytest.raises(ValueError, match="allowed: \\('first_state', 'fresh'\\)"):
        stacking.AutoReset(stacking.make(1), mode="random")


def _one_cube_state(env, pos, goal):
    qpos = jnp.concatenate([jnp.asarray(pos, jnp.float32), jnp.array([1.0, 0, 0, 0])])
    return env.state_from(qpos, jnp.zeros(6), jnp.asarray(goal, jnp.float32), jnp.float32(0.0))


def test_pd_success_counts_at_any_substep():
    """A cube that starts on its goal and is driven away within one PD-20 decision counts as
    successful for that decision (the authors sum the sub-steps' metrics), though its final
    distance is far above the threshold."""
    env = stacking.make(1, "pd", 20)
    state = _one_cube_state(env, [0.25, 0.0, 0.02], [0.25, 0.0, 0.02])
    out = jax.jit(env.step)(state, jnp.array([0.0, 0.0, 1.0, 0.0, 0.0]))  # waypoint 0.5 m up
    assert float(out.metrics["distance"]) > 0.05
    assert float(out.metrics["success"]) == 1.0 and float(out.metrics["easy_success"]) == 1.0


@pytest.mark.parametrize("early", [True, False])
def test_early_termination_outside_the_workspace(early):
    """A cube outside the workspace box ends the episode (terminal, not truncated) when early
    termination is on; rewards of the decision's later sub-steps are then not added, so the
    PD-5 reward equals PD-1's from the same state and action."""
    env5 = stacking.make(1, "pd", 5, early_termination=early)
    env1 = stacking.make(1, "pd", 1, early_termination=early)
    action = jnp.array([-1.0, 0.0, -1.0, 0.0, 0.0])  # waypoint back inside the box
    state = _one_cube_state(env5, [0.47, 0.0, 0.02], [0.25, 0.0, 0.02])
    out5 = jax.jit(env5.step)(state, action)
    out1 = jax.jit(env1.step)(_one_cube_state(env1, [0.47, 0.0, 0.02], [0.25, 0.0, 0.02]), action)
    assert float(out5.metrics["out_of_bounds"]) == 1.0
    if early:
        assert float(out5.done) == 1.0 and float(out5.info["termination"]) == 1.0
        assert float(out5.info["truncation"]) == 0.0
        np.testing.assert_allclose(float(out5.reward), float(out1.reward), rtol=1e-6)
    else:
        assert float(out5.done) == 0.0 and float(out5.info["termination"]) == 0.0
        assert float(out5.reward) > 1.5 * float(out1.reward)


def test_nonfinite_state_is_caught(env1_fns):
    reset, step = env1_fns
    state = reset(jax.random.PRNGKey(0))
    # a NaN action drives the physics non-finite inside the step
    out = step(state, jnp.array([jnp.nan, 0.0, 0.0, 0.0, 0.0]))
    assert float(out.done) == 1.0 and float(out.info["nonfinite"]) == 1.0
    assert float(out.info["termination"]) == 1.0 and float(out.info["truncation"]) == 0.0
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
        (dict(num_cubes=3, control="joint"), "unknown control 'joint'; allowed: raw, pd"),
        (dict(num_cubes=3, pd_steps=0), ">= 1"),
        (dict(num_cubes=3, episode_steps=0), "positive integer or None"),
        (dict(num_cubes=3, auto_reset="never"), "unknown auto-reset mode .never.; allowed: first_state, fresh"),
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
