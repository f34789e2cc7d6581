"""The GPU checks of the Warp backend (`backend=mjx_warp`) against MJX's JAX implementation.

Contact dynamics are chaotic, so both implementations drift apart however right each is;
the checks are short-horizon and statistical, and one CSV row each (`--out`):

1. **agreement**: the same resets and the same fixed random actions under both, cube
   positions compared after every decision. Decisions 1..AGREE_DECISIONS must agree within
   AGREE_TOL_M; later ones are reported (the drift), and so are a second Warp run of the
   same program (Warp is not bit-deterministic), the reward summed over the rollout and, as a
   yardstick, how far the JAX implementation moves from itself at the solver of the
   authors' reference (YARDSTICK_SOLVER, the solver-only difference tests/test_golden.py
   scales its tolerances by).
2. **golden**: the authors' recorded trajectories (tests/data/golden_reference.npz, the
   fixture of tests/test_golden.py) replayed under each implementation; `horizon` is how
   many leading decisions stay within the fixture's per-episode position tolerance (the
   one tests/test_golden.py holds MJX's JAX replay to: 3 x the solver-only difference, at
   least 5e-5 m).
3. **policy**: one kept policy evaluated under both over `--episodes` episodes (BLOCKS
   blocks of fresh episodes, the same keys for both); reward, success and easy success must agree
   within twice the standard error of their difference.

    python benchmarks/warp_checks.py --out warp_checks.csv \
        --golden tests/data/golden_reference.npz --policy results/gpu/runs/ppo_3c_pd5/seed0

Every row names the device, the commit and the versions. Exit 1 when a check fails.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from repro import stacking
from repro.bench.throughput import device_name, versions
from repro.stacking import warp as warp_backend

AGREE_DECISIONS = 3
AGREE_TOL_M = 1e-3
"""Cube-position agreement (m) the first AGREE_DECISIONS decisions must hold (the prototype
measured 2.4e-6 after one decision and 1.9 mm after ten)."""
YARDSTICK_SOLVER = stacking.SolverOptions(iterations=100, ls_iterations=50)
"""MuJoCo's default solver, which the authors' recorded trajectories ran (ours: 4 / 8)."""
GOLDEN_FACTOR, GOLDEN_FLOOR_M = 3.0, 5e-5
BLOCKS = 8
"""A policy's episodes are evaluated in this many blocks of fresh episodes: the spread of
the block means gives the reward's standard error."""
IMPLS = {"mjx": "mjx-jax", "mjx_warp": "mjx-warp"}
COLUMNS = ("check", "setting", "impl", "metric", "value", "se", "tolerance", "passed", "n",
           "device", "jax", "mujoco", "warp", "commit")


def _row(check, setting, impl, metric, value, se=None, tolerance=None, passed=None, n=None):
    return {"check": check, "setting": setting, "impl": impl, "metric": metric,
            "value": None if value is None else float(value), "se": se, "tolerance": tolerance,
            "passed": passed, "n": n}


def rollout_positions(env, keys, actions):
    """(B, T, N, 3) cube positions and (B,) summed reward of fixed actions from resets."""
    def one(key, acts):
        def body(s, a):
            s = env.step(s, a)
            return s, (env.cube_pos(s.data), s.reward)
        _, (pos, reward) = jax.lax.scan(body, env.reset(key), acts)
        return pos, reward.sum()
    return jax.jit(jax.vmap(one))(keys, actions)


def max_distance(a, b) -> np.ndarray:
    """(T,) largest cube-position distance between two (B, T, N, 3) rollouts, per decision."""
    return np.linalg.norm(np.asarray(a) - np.asarray(b), axis=-1).max(axis=(0, 2))


def check_agreement(cubes, envs, decisions) -> list[dict]:
    rows = []
    for n in cubes:
        setting = f"{n} cubes PD-5, {envs} envs"
        keys = jax.random.split(jax.random.PRNGKey(n), envs)
        actions = jax.random.uniform(jax.random.PRNGKey(100 + n), (envs, decisions, 5), minval=-1, maxval=1)
        pj, rj = rollout_positions(stacking.make(n, "pd", 5, backend="mjx"), keys, actions)
        pref, _ = rollout_positions(stacking.make(n, "pd", 5, backend="mjx", solver=YARDSTICK_SOLVER),
                                    keys, actions)
        solver_only = max_distance(pref, pj)  # (T,)
        ew = stacking.make(n, "pd", 5, backend="mjx_warp")
        t = time.perf_counter()
        pw, rw = jax.block_until_ready(rollout_positions(ew, keys, actions))
        first = time.perf_counter() - t
        t = time.perf_counter()
        pw2, _ = jax.block_until_ready(rollout_positions(ew, keys, actions))
        print(f"warp {n} cubes: first rollout (Warp kernels and XLA compiled) {first:.1f} s, "
              f"the same program again {time.perf_counter() - t:.1f} s", flush=True)
        rows.append(_row("agreement", setting, "mjx-warp", "first_rollout_s", first, n=envs))
        diff, rerun = max_distance(pw, pj), max_distance(pw2, pw)  # (T,)
        solver_impl = f"mjx-jax {YARDSTICK_SOLVER.iterations}/{YARDSTICK_SOLVER.ls_iterations} vs mjx-jax"
        for t in range(decisions):
            early = t < AGREE_DECISIONS
            rows.append(_row("agreement", setting, "mjx-warp vs mjx-jax", f"max_pos_diff_m@{t + 1}",
                             diff[t], tolerance=AGREE_TOL_M if early else None,
                             passed=bool(diff[t] <= AGREE_TOL_M) if early else None, n=envs))
            rows.append(_row("agreement", setting, solver_impl, f"max_pos_diff_m@{t + 1}",
                             solver_only[t], n=envs))
        # A rerun of the same program: judged after the first decision (the chaotic contacts
        # amplify Warp's rounding differences like any other: 2.5 mm after 12 decisions at
        # 8 cubes on 2026-12-25), reported over the whole rollout.
        rows.append(_row("agreement", setting, "mjx-warp rerun", "max_pos_diff_m@1",
                         rerun[0], tolerance=warp_backend.RERUN_TOLERANCE,
                         passed=bool(rerun[0] <= warp_backend.RERUN_TOLERANCE), n=envs))
        rows.append(_row("agreement", setting, "mjx-warp rerun", f"max_pos_diff_m@{decisions}",
                         rerun.max(), n=envs))
        rel = float((np.sum(rw) - np.sum(rj)) / np.sum(rj))
        rows.append(_row("agreement", setting, "mjx-warp vs mjx-jax", f"reward_sum_rel_diff@{decisions}", rel, n=envs))
        print(f"agreement {setting}: {diff[:5]} ... max {diff.max():.3g}; rerun {rerun.max():.3g}; "
              f"reward {rel:+.4%}; JAX at the reference solver: {solver_only[:5]}", flush=True)
    return rows


def check_golden(path, settings=("3-raw", "3-pd5", "8-raw", "8-pd5")) -> list[dict]:
    with np.load(path) as f:
        fixture = {k: f[k] for k in f.files}
    meta = json.loads(str(fixture["meta"]))
    rows = []
    for setting in settings:
        n, mode = setting.split("-")
        n, control = int(n), ("raw" if mode == "raw" else "pd")
        rec = {k[len(setting) + 1:]: v for k, v in fixture.items() if k.startswith(setting + "/")}
        tol = np.maximum(GOLDEN_FACTOR * np.asarray(meta["comparisons"]["ref_4_8"][setting]["per_episode"]),
                         GOLDEN_FLOOR_M)
        for backend, impl in IMPLS.items():
            env = stacking.make(n, control, 5, backend=backend)
            qpos0 = jnp.asarray(rec["qpos0"])
            states = jax.vmap(env.state_from)(qpos0, jnp.zeros((qpos0.shape[0], 6 * n)),
                                              jnp.asarray(rec["goal"]), jnp.asarray(rec["select0"]))
            step = jax.jit(jax.vmap(env.step))
            errs = []
            for t in range(rec["actions"].shape[1]):
                states = step(states, jnp.asarray(rec["actions"][:, t]))
                pos = np.asarray(jax.vmap(env.cube_pos)(states.data))
                errs.append(np.linalg.norm(pos - rec["cube_pos"][:, t], axis=-1).max(axis=-1))
            errs = np.stack(errs, axis=1)  # (B, T)
            within = np.all(errs <= tol[:, None], axis=0)
            horizon = int(np.argmin(within)) if not within.all() else len(within)
            rows.append(_row("golden", setting, impl, "horizon_decisions", horizon,
                             tolerance=float(tol.max()), n=len(within)))
            rows.append(_row("golden", setting, impl, "max_pos_err_m", errs.max(), n=len(within)))
            print(f"golden {setting} {impl}: within tolerance for {horizon} of {len(within)} decisions "
                  f"(max err {errs.max():.3g} m, tolerance {tol.max():.3g})", flush=True)
    return rows


def check_policy(run_dir, episodes, seed=7) -> list[dict]:
    from repro.driver import policy as kept_policy
    from repro.task import Task
    import dataclasses

    blocks = BLOCKS
    size = max(1, episodes // blocks)
    results = {}
    for backend, impl in IMPLS.items():
        probe = kept_policy.load(run_dir)
        task = dataclasses.replace(probe.agent_config.task, backend=backend)
        assert isinstance(task, Task)
        kept = kept_policy.load(run_dir, env=stacking.make(task))
        keys = [jax.random.fold_in(kept_policy.fresh_key(seed), b) for b in range(blocks)]
        results[impl] = [kept_policy.evaluate(kept, k, size) for k in keys]
    rows = []
    n = blocks * size
    setting = f"{run_dir} ({n} episodes)"
    for metric in ("reward", "success", "easy_success"):
        per = {impl: np.array([r[metric] for r in res]) for impl, res in results.items()}
        ses = {}
        for impl, values in per.items():
            mean = float(values.mean())
            if metric == "reward":
                se = float(values.std(ddof=1) / math.sqrt(blocks))
            else:
                se = kept_policy.binomial_se(mean, n)
            ses[impl] = se
            rows.append(_row("policy", setting, impl, metric, mean, se=se, n=n))
        a, b = (per[i].mean() for i in IMPLS.values())
        se_diff = math.sqrt(sum(s * s for s in ses.values()))
        ok = bool(abs(a - b) <= 2 * se_diff) if se_diff > 0 else bool(a == b)
        rows.append(_row("policy", setting, "mjx-warp minus mjx-jax", metric, b - a, se=se_diff,
                         tolerance=2 * se_diff, passed=ok, n=n))
        print(f"policy {metric}: jax {a:.4f} warp {b:.4f} (diff {b - a:+.4f}, 2 SE {2 * se_diff:.4f})", flush=True)
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", required=True)
    p.add_argument("--cubes", default="3,4,8")
    p.add_argument("--envs", type=int, default=64)
    p.add_argument("--decisions", type=int, default=20)
    p.add_argument("--golden", default=None, help="golden_reference.npz (skipped when not given)")
    p.add_argument("--golden-settings", default="3-raw,3-pd5,8-raw,8-pd5")
    p.add_argument("--policy", default=None, help="a complete run folder with policy.msgpack")
    p.add_argument("--episodes", type=int, default=256)
    p.add_argument("--only", default="agreement,golden,policy")
    args = p.parse_args(argv)
    only = set(args.only.split(","))
    warp_backend.require_warp()
    rows = []
    common = {"device": device_name(), **{k: v for k, v in versions().items() if k in COLUMNS}}

    def flush():
        with open(args.out, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
            w.writeheader()
            w.writerows({**r, **common} for r in rows)

    for name, run in (("agreement", lambda: check_agreement([int(c) for c in args.cubes.split(",")],
                                                            args.envs, args.decisions)),
                      ("golden", lambda: check_golden(args.golden, tuple(args.golden_settings.split(",")))
                       if args.golden else []),
                      ("policy", lambda: check_policy(args.policy, args.episodes) if args.policy else [])):
        if name not in only:
            continue
        t = time.perf_counter()
        rows += run()
        flush()
        print(f"{name}: {time.perf_counter() - t:.0f} s", flush=True)
    failed = [r for r in rows if r["passed"] is False]
    for r in failed:
        print(f"FAILED: {r['check']} {r['setting']} {r['impl']} {r['metric']} = {r['value']:.4g} "
              f"(tolerance {r['tolerance']})", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
