"""Our env replays trajectories recorded from the authors' own env (tests/data/README.md).

The fixture holds, for 3 and 8 cubes under raw and PD-5 control, two episodes of 50 agent
steps each that the authors' `CreativeCube` (with its `PDWrapper`) produced from its own
resets: the start pose of every cube, the goal tower, the initial select value, the
actions, and after every step the cube positions, the reward and the success flags. It also
holds probes of the reward function alone (cube positions near the goal tower, with the
reward and flags the authors' code gave them). Our env starts from the recorded state,
replays the actions, and must stay within the tolerances below.

Tolerances. The reference ran MuJoCo's default solver (100 iterations, 50 line search),
ours runs 4 / 8, so the replay can only match up to what the iteration count changes. The
same reference code run at 4 / 8 (stored in the fixture's meta) moved cubes by at most
`solver_only_m(setting)` from its own 100 / 50 run; each position tolerance is
`SOLVER_FACTOR` times that, per episode, with a floor of `FLOOR_M`. Where the iteration
count hardly matters (raw control, the scripted stacking episodes) this holds the replay
to micrometres, below the 8 to 25 mm by which this env drifted from the reference before
its floor contact, matching and action maps were the authors'; where it does (random PD-5
waypoints that tumble cubes: 4 mm with 3 cubes, 6 cm with 8) the tolerance is as loose as
the solver difference itself, and the scripted episodes carry the test. Rewards are held
to the Lipschitz bound of sum_i 1 - tanh(5 d_i) (5 per metre per cube) plus the spread
between tied assignments (`tie_interval`). Success flags must agree at every step whose reference
distances are farther than the position tolerance from a threshold.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from repro import stacking

# Every test here compiles or trains for minutes on 2 cores: outside `pytest -m "not slow"`.
pytestmark = pytest.mark.slow

FIXTURE = Path(__file__).parent / "data" / "golden_reference.npz"
SETTINGS = ("3-raw", "3-pd5", "8-raw", "8-pd5")
PD_STEPS = 5

# Position tolerance: SOLVER_FACTOR times the largest cube-position difference that the
# iteration count alone makes in the reference code (its 4 / 8 run against its 100 / 50
# run, stored in the fixture's meta), and never below FLOOR_M: float32 rounding and the
# different order of contacts in the two scenes (the reference interleaves its goal
# markers with the cubes) move raw trajectories by micrometres even at equal iterations.
SOLVER_FACTOR = 3.0
FLOOR_M = 5e-5


@functools.lru_cache(maxsize=1)
def fixture() -> dict:
    with np.load(FIXTURE) as f:
        return {k: f[k] for k in f.files}


def meta() -> dict:
    return json.loads(str(fixture()["meta"]))


def solver_only_m(setting: str) -> np.ndarray:
    """(B,) per episode: the largest cube-position change that 4 / 8 iterations make in the reference."""
    return np.asarray(meta()["comparisons"]["ref_4_8"][setting]["per_episode"])


def pos_tol(setting: str) -> np.ndarray:
    """(B,) position tolerance (m) of each episode's replay."""
    return np.maximum(SOLVER_FACTOR * solver_only_m(setting), FLOOR_M)


def record(setting: str) -> dict:
    prefix = setting + "/"
    return {k[len(prefix):]: v for k, v in fixture().items() if k.startswith(prefix)}


def parse(setting: str) -> tuple[int, str]:
    n, mode = setting.split("-")
    return int(n), ("raw" if mode == "raw" else "pd")


@functools.lru_cache(maxsize=None)
def replay(setting: str) -> dict:
    """Our env's cube positions, rewards and flags along the recorded actions (cached)."""
    n, control = parse(setting)
    rec = record(setting)
    env = stacking.make(n, control, PD_STEPS)
    qpos0 = jnp.asarray(rec["qpos0"])
    batch = qpos0.shape[0]
    states = jax.vmap(env.state_from)(qpos0, jnp.zeros((batch, 6 * n)), jnp.asarray(rec["goal"]),
                                      jnp.asarray(rec["select0"]))
    step = jax.jit(jax.vmap(env.step))
    out = {"pos": [], "reward": [], "success": [], "easy_success": []}
    actions = jnp.asarray(rec["actions"])
    for t in range(actions.shape[1]):
        states = step(states, actions[:, t])
        out["pos"].append(np.asarray(jax.vmap(env.cube_pos)(states.data)))
        out["reward"].append(np.asarray(states.reward))
        out["success"].append(np.asarray(states.metrics["success"]))
        out["easy_success"].append(np.asarray(states.metrics["easy_success"]))
    return {k: np.stack(v, axis=1) for k, v in out.items()}


def reference_distances(rec: dict, n: int) -> np.ndarray:
    """(B, T, N) matched distances of the reference's recorded positions."""
    pos = jnp.asarray(rec["cube_pos"])
    goal = jnp.asarray(rec["goal"]).reshape(-1, 1, n, 3)
    goal = jnp.broadcast_to(goal, pos.shape)
    return np.asarray(jax.vmap(jax.vmap(stacking.matched_distances))(pos, goal))


# --- the fixture itself ----------------------------------------------------------------

def test_fixture_shapes_and_provenance():
    m = meta()
    assert m["iters"] == 100 and m["ls"] == 50 and m["reference_commit"]
    assert set(m["comparisons"]["ref_4_8"]) == set(SETTINGS)
    for setting in SETTINGS:
        n, _ = parse(setting)
        rec = record(setting)
        b, t = rec["actions"].shape[:2]
        assert rec["qpos0"].shape == (b, 7 * n) and rec["goal"].shape == (b, 3 * n)
        assert rec["cube_pos"].shape == (b, t, n, 3)
        assert rec["reward"].shape == rec["success"].shape == (b, t)
        assert np.all(np.isfinite(rec["cube_pos"]))


def test_fixture_exercises_success():
    """The scripted 3-cube PD-5 episode reaches success, some decisions only in part."""
    s = record("3-pd5")["success"]
    assert s.max() == PD_STEPS and np.any((s > 0) & (s < PD_STEPS))


# --- reward function alone ----------------------------------------------------------------

@pytest.mark.parametrize("setting", ["3-raw", "8-raw"])
def test_reward_probes(setting):
    """Our matching, reward and flags on the positions the reference scored: same numbers."""
    rec = record(setting)
    pos, goal = jnp.asarray(rec["probe_pos"]), jnp.asarray(rec["probe_goal"])
    d = jax.vmap(stacking.matched_distances, in_axes=(0, None))(pos, goal)
    np.testing.assert_allclose(np.asarray(stacking.dense_reward(d)), rec["probe_reward"], atol=2e-5)
    m = stacking.success_metrics(d)
    np.testing.assert_array_equal(np.asarray(m["success"]), rec["probe_success"])
    np.testing.assert_array_equal(np.asarray(m["easy_success"]), rec["probe_easy_success"])
    assert 0 < rec["probe_success"].sum() < len(rec["probe_success"])


# --- replay -------------------------------------------------------------------------------

@pytest.mark.parametrize("setting", SETTINGS)
def test_replay_positions(setting):
    rec, ours = record(setting), replay(setting)
    err = np.linalg.norm(ours["pos"] - rec["cube_pos"], axis=-1).max(axis=-1)  # (B, T)
    tol = pos_tol(setting)
    assert np.all(err <= tol[:, None]), (setting, err.max(axis=1), tol)


def tie_interval(pos: np.ndarray, goal: np.ndarray, eps: float) -> tuple[float, float]:
    """Least and largest reward over the assignments that a position error of `eps` can make optimal.

    The goal slots of a tower share their x, y, so the squared-distance optimal assignment
    sends the k-th lowest cube to the k-th lowest slot (rearrangement inequality); cubes
    whose heights lie within `eps` of each other (two cubes on the floor) are tied, and the
    reward differs between the tied assignments (by up to 0.4 with 8 cubes on the floor).
    scipy's linear_sum_assignment finds the extremes over the assignments that respect
    every height order wider than `eps`.
    """
    from scipy.optimize import linear_sum_assignment

    n, z = len(pos), pos[:, 2]
    rank = np.argsort(np.argsort(goal[:, 2]))
    lower = (z[None, :] < z[:, None] - eps).sum(axis=1)
    upper = n - 1 - (z[None, :] > z[:, None] + eps).sum(axis=1)
    allowed = (rank[None, :] >= lower[:, None]) & (rank[None, :] <= upper[:, None])
    f = 1.0 - np.tanh(5.0 * np.linalg.norm(pos[:, None] - goal[None], axis=-1))
    out = []
    for sign in (1.0, -1.0):
        r, c = linear_sum_assignment(np.where(allowed, sign * f, 1e6))
        out.append(float(f[r, c].sum()))
    return out[0], out[1]


@pytest.mark.parametrize("setting", SETTINGS)
def test_replay_rewards(setting):
    """Rewards agree up to the Lipschitz bound plus the spread of tied assignments.

    The reward sum_i 1 - tanh(5 d_i) moves by at most 5 per metre per cube; where heights
    are tied the assignment (and with it the reward) may differ. Under PD-5 the reward sums
    five sub-steps whose positions the fixture does not hold: each sub-step is allowed the
    larger tie spread of the decision's start and end.
    """
    n, control = parse(setting)
    rec, ours = record(setting), replay(setting)
    tol = pos_tol(setting)
    goal = rec["goal"].reshape(-1, n, 3)
    assert np.allclose(goal[:, :, :2], goal[:, :1, :2]), "tie_interval assumes a tower goal"
    lo = np.zeros(rec["reward"].shape)
    hi = np.zeros(rec["reward"].shape)
    for b in range(lo.shape[0]):
        for t in range(lo.shape[1]):
            lo[b, t], hi[b, t] = tie_interval(rec["cube_pos"][b, t], goal[b], tol[b])
    lip = 5.0 * n * tol[:, None] + 1e-5
    if control == "raw":
        assert np.all((rec["reward"] >= lo - 1e-5) & (rec["reward"] <= hi + 1e-5))  # the bound holds
        ok = (ours["reward"] >= lo - lip) & (ours["reward"] <= hi + lip)
    else:
        spread = hi - lo
        spread = np.maximum(spread, np.pad(spread, ((0, 0), (1, 0)))[:, :-1])
        ok = np.abs(ours["reward"] - rec["reward"]) <= PD_STEPS * (spread + lip)
    assert ok.all(), (setting, np.argwhere(~ok)[:5], ours["reward"][~ok][:5], rec["reward"][~ok][:5])


@pytest.mark.parametrize("setting", SETTINGS)
def test_replay_success_flags(setting):
    n, control = parse(setting)
    rec, ours = record(setting), replay(setting)
    d = reference_distances(rec, n)
    tol = pos_tol(setting)
    for key, threshold in (("success", stacking.SUCCESS_THRESHOLD),
                           ("easy_success", stacking.EASY_SUCCESS_THRESHOLD)):
        # The reference sums the flag over PD sub-steps; ours says whether any sub-step had it.
        ref_flag = rec[key] > 0
        near = np.any(np.abs(d - threshold) <= tol[:, None, None], axis=-1)
        if control == "pd":  # sub-steps lie between the previous decision's end and this one's
            near = near | np.pad(near, ((0, 0), (1, 0)))[:, :-1]
        clear = ~near
        np.testing.assert_array_equal((ours[key] > 0)[clear], ref_flag[clear], err_msg=f"{setting} {key}")
