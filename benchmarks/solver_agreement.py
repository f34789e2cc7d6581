"""Does the cheap contact solver change the task? Cheap (4 / 8) against MuJoCo's default (100 / 50).

Both arms are `repro.stacking.make(N, "pd", 5, solver=...)` started from the same reset
states and fed the same PD-5 action arrays. The actions are agent-like and open-loop
(computed from each episode's start state and goal only, so both arms get identical ones):

- "tumble" episodes: a random cube is sent, for 1-4 decisions at a time, onto another
  cube's start position (a collision or a drop on it), over the goal base at a random
  height, or to a random point of the workspace box, with a random yaw; cubes collide,
  are lifted, dropped and tumble.
- "stack" episodes: a scripted stacker with 5 mm waypoint noise carries the cubes, in a
  random order, onto the goal tower's slots (lift, carry, lower: 16 decisions a cube), so
  the success flags are exercised, not only trivially zero.

Per decision it records the cube positions, the success and easy-success flags (reached at
any raw sub-step), the number of cubes within 2 cm of their matched goal slot, and the
reward, and reports the distribution of cube-position differences (the largest over cubes,
per decision) and the rates of flag disagreement. The cheap setting is kept only when the
success flag agrees on at least 99 % of decisions. Throughput of both arms is measured on
the same rollout after compilation.

The reference arm runs on the `host` backend (native MuJoCo, float64 inside each raw step)
by default: MJX at 100 / 50 iterations is too slow on a small CPU for 64 episodes. That
arm then differs from MJX 4 / 8 in implementation and precision as well as in iterations,
which can only add to the measured differences. `--arms` adds more arms (e.g. `host:4/8`,
which separates the iteration count from the implementation); on a GPU, pass
`--reference mjx:100/50`.

    python benchmarks/solver_agreement.py                 # 3 and 8 cubes, 64 episodes, 50 decisions
    python benchmarks/solver_agreement.py --cubes 3 --episodes 8 --decisions 10   # smoke
"""

from __future__ import annotations

import argparse
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from repro import contracts, stacking
from repro.bench.throughput import device_name, print_table, versions, write_csv
from repro.stacking import SolverOptions, scene

FIELDS = [
    "device", "num_cubes", "episodes", "decisions", "arm", "reference",
    "pos_diff_median_m", "pos_diff_p95_m", "pos_diff_max_m", "final_pos_diff_median_m",
    "final_pos_diff_max_m", "success_agree", "success_decisions", "easy_success_agree",
    "easy_success_decisions", "cubes_at_goal_agree", "reward_diff_p95", "arm_raw_steps_per_s",
    "reference_raw_steps_per_s", "arm_compile_s", "reference_compile_s", "keep_cheap",
    *contracts.BENCH_VERSION_COLUMNS,
]
PD_STEPS = 5
SUCCESS_AGREEMENT_RULE = 0.99
BACKEND_NAMES = contracts.BACKENDS


def parse_arm(text: str) -> tuple[str, int, int]:
    """'mjx:4/8' -> ("mjx", 4, 8)."""
    try:
        backend, iters = text.split(":")
        it, ls = (int(x) for x in iters.split("/"))
    except ValueError:
        raise SystemExit(f"bad arm {text!r}: expected BACKEND:ITERATIONS/LS_ITERATIONS, e.g. mjx:4/8")
    if backend not in BACKEND_NAMES or it < 1 or ls < 1:
        raise SystemExit(f"bad arm {text!r}: backend one of {BACKEND_NAMES}, iterations >= 1")
    return backend, it, ls


def to_action(waypoint: np.ndarray) -> np.ndarray:
    """World waypoint (..., 3) -> action entries in [-1, 1] (inverse of control.waypoint)."""
    lo, hi = np.array(scene.WORKSPACE_LO), np.array(scene.WORKSPACE_HI)
    return np.clip((waypoint - (hi + lo) / 2) / ((hi - lo) / 2), -1.0, 1.0)


def select_value(cube: int, n: int) -> float:
    """The centre of cube `cube`'s select bin."""
    return (2 * cube + 1) / n - 1.0


def tumble_actions(rng: np.random.Generator, start: np.ndarray, goal: np.ndarray, T: int) -> np.ndarray:
    n = start.shape[0]
    acts = np.zeros((T, 5), np.float32)
    t = 0
    while t < T:
        hold = int(rng.integers(1, 5))
        k = int(rng.integers(n))
        kind = rng.random()
        if kind < 0.4 and n > 1:
            j = int(rng.choice([c for c in range(n) if c != k]))
            wp = np.r_[start[j, :2], rng.uniform(0.02, 0.12)]
        elif kind < 0.7:
            wp = np.r_[goal[0, :2], rng.uniform(0.02, 0.2)]
        else:
            wp = rng.uniform(scene.WORKSPACE_LO, scene.WORKSPACE_HI)
        yaw = rng.uniform(-1.0, 1.0)
        for _ in range(min(hold, T - t)):
            acts[t] = np.r_[to_action(wp), yaw, select_value(k, n)]
            t += 1
    return acts


def stack_actions(rng: np.random.Generator, start: np.ndarray, goal: np.ndarray, T: int) -> np.ndarray:
    n = start.shape[0]
    plan = []
    for slot, k in enumerate(rng.permutation(n)):
        above = goal[slot, 2] + 0.05
        plan += [(k, np.r_[start[k, :2], above])] * 3 + [(k, np.r_[goal[slot, :2], above])] * 8
        plan += [(k, goal[slot])] * 5
    plan += [plan[-1]] * max(0, T - len(plan))
    acts = np.zeros((T, 5), np.float32)
    for t, (k, wp) in enumerate(plan[:T]):
        acts[t] = np.r_[to_action(wp + rng.normal(0.0, 0.005, 3)), 0.0, select_value(int(k), n)]
    return acts


def episode_actions(seed: int, qpos0: np.ndarray, goal: np.ndarray, n: int, T: int) -> np.ndarray:
    """(B, T, 5): even episodes tumble, odd ones stack."""
    rng = np.random.default_rng(seed)
    out = []
    for e in range(qpos0.shape[0]):
        start = qpos0[e].reshape(n, 7)[:, :3]
        g = goal[e].reshape(n, 3)
        out.append((tumble_actions if e % 2 == 0 else stack_actions)(rng, start, g, T))
    return np.stack(out)


def rollout_fn(env):
    """Jitted (states, actions (T, B, 5)) -> per-decision cube positions, flags, rewards."""
    step = jax.vmap(env.step)

    def run(states, actions):
        def body(s, a):
            s = step(s, a)
            pos = jax.vmap(env.cube_pos)(s.data)
            return s, (pos, s.metrics["success"], s.metrics["easy_success"], s.reward)

        return jax.lax.scan(body, states, actions)[1]

    return jax.jit(run)


def run_arm(n: int, arm: tuple[str, int, int], keys, actions):
    backend, it, ls = arm
    env = stacking.make(n, "pd", PD_STEPS, backend=backend,
                        solver=SolverOptions(iterations=it, ls_iterations=ls))
    states = jax.jit(jax.vmap(env.reset))(keys)
    fn = rollout_fn(env)
    t0 = time.perf_counter()
    compiled = fn.lower(states, actions).compile()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = jax.block_until_ready(compiled(states, actions))
    run_s = time.perf_counter() - t0
    pos, success, easy, reward = (np.asarray(x) for x in out)
    raw_steps = actions.shape[0] * actions.shape[1] * PD_STEPS
    return {"pos": pos, "success": success, "easy": easy, "reward": reward,
            "raw_steps_per_s": raw_steps / run_s, "compile_s": compile_s}


def cubes_at_goal(pos: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """(T, B) number of cubes within the success distance of their matched slot."""
    T, B, n, _ = pos.shape
    g = jnp.asarray(goal.reshape(B, n, 3))
    d = jax.vmap(jax.vmap(stacking.matched_distances), in_axes=(0, None))(jnp.asarray(pos), g)
    return np.asarray((d < stacking.SUCCESS_THRESHOLD).sum(-1))


def compare(a: dict, ref: dict, goal: np.ndarray) -> dict:
    diff = np.linalg.norm(a["pos"] - ref["pos"], axis=-1).max(-1)  # (T, B): worst cube
    flag = lambda x: x > 0  # noqa: E731
    s_a, s_r = flag(a["success"]), flag(ref["success"])
    e_a, e_r = flag(a["easy"]), flag(ref["easy"])
    return {
        "pos_diff_median_m": float(np.median(diff)), "pos_diff_p95_m": float(np.percentile(diff, 95)),
        "pos_diff_max_m": float(diff.max()), "final_pos_diff_median_m": float(np.median(diff[-1])),
        "final_pos_diff_max_m": float(diff[-1].max()),
        "success_agree": float(np.mean(s_a == s_r)), "success_decisions": f"{int(s_a.sum())}/{int(s_r.sum())}",
        "easy_success_agree": float(np.mean(e_a == e_r)),
        "easy_success_decisions": f"{int(e_a.sum())}/{int(e_r.sum())}",
        "cubes_at_goal_agree": float(np.mean(cubes_at_goal(a["pos"], goal) == cubes_at_goal(ref["pos"], goal))),
        "reward_diff_p95": float(np.percentile(np.abs(a["reward"] - ref["reward"]), 95)),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--cubes", type=int, nargs="+", default=[3, 8])
    p.add_argument("--episodes", type=int, default=64)
    p.add_argument("--decisions", type=int, default=50)
    p.add_argument("--arms", default="mjx:4/8", help="comma-separated BACKEND:IT/LS arms to test")
    p.add_argument("--reference", default="host:100/50")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="results/bench/solver_agreement.csv")
    args = p.parse_args(argv)
    if args.episodes < 2 or args.decisions < 1:
        raise SystemExit("--episodes must be >= 2 (tumble and stack kinds) and --decisions >= 1")
    for n in args.cubes:
        scene.check_num_cubes(n)
    arms = [parse_arm(a) for a in args.arms.split(",") if a]
    reference = parse_arm(args.reference)
    meta = {"device": device_name(), **versions()}
    rows = []
    for n in args.cubes:
        keys = jax.random.split(jax.random.PRNGKey(args.seed + n), args.episodes)
        probe = stacking.make(n, "pd", PD_STEPS)
        s0 = jax.jit(jax.vmap(probe.reset))(keys)
        qpos0, goal = np.asarray(s0.data.qpos), np.asarray(s0.goal)
        actions = jnp.asarray(episode_actions(args.seed + 1000 * n, qpos0, goal, n, args.decisions)
                              .transpose(1, 0, 2))
        ref = run_arm(n, reference, keys, actions)
        print(f"N={n} reference {args.reference}: {ref['raw_steps_per_s']:.0f} raw steps/s, "
              f"compile {ref['compile_s']:.0f} s", flush=True)
        for arm_text, arm in zip(args.arms.split(","), arms):
            out = run_arm(n, arm, keys, actions)
            row = {**meta, "num_cubes": n, "episodes": args.episodes, "decisions": args.decisions,
                   "arm": arm_text, "reference": args.reference, **compare(out, ref, goal),
                   "arm_raw_steps_per_s": round(out["raw_steps_per_s"], 1),
                   "reference_raw_steps_per_s": round(ref["raw_steps_per_s"], 1),
                   "arm_compile_s": round(out["compile_s"], 1), "reference_compile_s": round(ref["compile_s"], 1)}
            row["keep_cheap"] = row["success_agree"] >= SUCCESS_AGREEMENT_RULE
            rows.append(row)
            print(f"N={n} {arm_text}: {out['raw_steps_per_s']:.0f} raw steps/s, success agree "
                  f"{row['success_agree']:.4f}", flush=True)
            write_csv(args.out, rows, FIELDS)
    print_table(rows, ["device", "num_cubes", "arm", "reference", "pos_diff_median_m", "pos_diff_p95_m",
                       "pos_diff_max_m", "success_agree", "success_decisions", "easy_success_agree",
                       "easy_success_decisions", "cubes_at_goal_agree", "arm_raw_steps_per_s",
                       "reference_raw_steps_per_s", "keep_cheap"])
    print(f"wrote {args.out}")
    return 0 if all(r["keep_cheap"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
