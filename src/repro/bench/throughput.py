"""Throughput benchmarks: the physics ceiling (`bench-env`) and training SPS (`bench`).

Every number is measured after a warm-up call (compilation excluded) and synchronised with
`block_until_ready`. Decisions (agent steps) and raw 0.02 s control steps are counted
separately: under PD-n one decision is n raw steps. The device is named in every row.

On a shared machine a wall-clock rate is a lower bound: every row carries the 1-minute load
average when it was measured (`load1`) and `cpu_share`, the process's CPU seconds per wall
second during the timed calls (at most the core count; well below it means other processes
took the cores).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import math
import os
import platform
import sys
import time

import jax
import mujoco
import numpy as np
from matplotlib import image

from repro import contracts, stacking
from repro.registry import experiments
from repro.agents import registry
from repro.agents.registry import make_agent
from repro.atomic import atomic_write_bytes, atomic_write_text
from repro.driver.training import git_commit
from repro.stacking import warp as stacking_warp

ENV_FIELDS = list(contracts.BENCH_ENV_COLUMNS)


def device_name() -> str:
    d = jax.devices()[0]
    return f"{d.platform}:{getattr(d, 'device_kind', d.platform)}"


def peak_memory_mb() -> float | None:
    try:
        stats = jax.devices()[0].memory_stats() or {}
    except Exception:  # CPU backends have no memory stats
        return None
    peak = stats.get("peak_bytes_in_use")
    return None if peak is None else peak / 2**20


def versions() -> dict:
    return {"jax": jax.__version__, "mujoco": mujoco.__version__,
            "warp": stacking_warp.warp_version(), "platform": platform.platform(),
            "commit": git_commit()["commit"]}


def physics_rollout(env, num_envs: int, num_decisions: int):
    """A jitted (key) -> final state: `num_decisions` random decisions of `num_envs` envs."""
    step = jax.vmap(env.step)

    @jax.jit
    def run(key):
        k_reset, k_act = jax.random.split(key)
        state = jax.vmap(env.reset)(jax.random.split(k_reset, num_envs))

        def body(s, k):
            a = jax.random.uniform(k, (num_envs, env.action_size), minval=-1.0, maxval=1.0)
            return step(s, a), None

        state, _ = jax.lax.scan(body, state, jax.random.split(k_act, num_decisions))
        return state.obs

    return run


def machine_load() -> dict:
    """The 1-minute load average and core count, for reading a rate measured on a shared host."""
    return {"load1": round(os.getloadavg()[0], 2), "cpu_count": os.cpu_count()}


def time_call(fn, *args, repeats: int = 3) -> tuple[float, float, float]:
    """(compile + first call seconds, best steady-state seconds over `repeats`, cpu_share).

    cpu_share: process CPU seconds per wall second over the timed calls (all threads).
    """
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    best = float("inf")
    wall = cpu = 0.0
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        jax.block_until_ready(fn(*args))
        dt = time.perf_counter() - t0
        wall, cpu = wall + dt, cpu + time.process_time() - c0
        best = min(best, dt)
    return first, best, round(cpu / wall, 2)


def bench_env_row(num_cubes, control, num_envs, num_decisions, solver, backend="mjx") -> dict:
    env = stacking.make(num_cubes, control, 5, solver=solver, backend=backend)
    run = physics_rollout(env, num_envs, num_decisions)
    compile_s, secs, cpu_share = time_call(run, jax.random.PRNGKey(0))
    decisions = num_envs * num_decisions / secs
    raw = decisions * env.raw_steps_per_decision
    return {
        "device": device_name(), "backend": backend, "impl": contracts.BENCH_IMPLS[backend],
        "agent": "physics", "num_cubes": num_cubes,
        "control": control, "pd_steps": env.pd_steps if control == "pd" else 1,
        "num_envs": num_envs, "solver_iterations": solver.iterations,
        "ls_iterations": solver.ls_iterations, "decisions_per_s": round(decisions),
        "raw_steps_per_s": round(raw), "physics_steps_per_s": round(raw * 4),
        "compile_s": round(compile_s, 1), "peak_mem_mb": peak_memory_mb(), "cpu_share": cpu_share,
        **machine_load(), **versions(),
    }


def write_csv(path: str, rows: list[dict], fields: list[str]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields, extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(path, buf.getvalue())


def read_rows(path: str) -> list[dict]:
    """The rows of an existing benchmark CSV (none where it does not exist yet)."""
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return list(csv.DictReader(f))


def print_table(rows: list[dict], cols: list[str]) -> None:
    widths = [max(len(c), *(len(str(r.get(c))) for r in rows)) for c in cols]
    print("  ".join(c.rjust(w) for c, w in zip(cols, widths)))
    for r in rows:
        print("  ".join(str(r.get(c)).rjust(w) for c, w in zip(cols, widths)))


def _choices(text: str, what: str, allowed) -> list[str]:
    """Comma-separated values, each one of `allowed`; else exit naming the allowed ones."""
    values = [v for v in text.split(",") if v]
    try:
        for value in values:
            contracts.check_choice(what, value, allowed)
    except ValueError as err:
        raise SystemExit(str(err)) from None
    return values


def _ints(text: str) -> list[int]:
    return [int(x) for x in text.split(",") if x]


def add_env_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cubes", type=_ints, default=[1, 3, 5, 8, 9], help="comma-separated N")
    p.add_argument("--batch", type=_ints, default=None,
                   help="comma-separated batch sizes (default: 256,1024 on CPU; 4096,16384 on GPU)")
    p.add_argument("--decisions", type=int, default=None,
                   help="decisions per timed rollout (default 20 on CPU, 100 on GPU)")
    p.add_argument("--controls", default="raw,pd", help="comma-separated: raw, pd (PD-5)")
    p.add_argument("--solver", default="4/8",
                   help="comma-separated solver iterations/line-search iterations, e.g. 4/8,1/4")
    p.add_argument("--backends", default="mjx",
                   help="comma-separated: mjx (MJX's JAX implementation), mjx_warp (its Warp "
                        "implementation), host (native MuJoCo on the CPU threads)")
    p.add_argument("--out", default=contracts.bench_env_csv())
    p.add_argument("--append", action="store_true", help="add rows to an existing CSV")


def env_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m repro bench-env",
                                description="physics-only throughput of the stacking env")
    add_env_args(p)
    return p


def main_env(args) -> int:
    """`python -m repro bench-env`: the physics-only ceiling, a table and a CSV.

    `args` is the CLI's namespace (its `forwarded` arguments are parsed here) or a list of strings.
    """
    if isinstance(args, list):
        args = env_parser().parse_args(args)
    elif hasattr(args, "forwarded"):
        args = env_parser().parse_args(args.forwarded)
    gpu = jax.devices()[0].platform != "cpu"
    batches = args.batch or ([4096, 16384] if gpu else [256, 1024])
    decisions = args.decisions or (100 if gpu else 20)
    controls = _choices(args.controls, "control", contracts.CONTROLS)
    backends = _choices(args.backends, "backend", contracts.BACKENDS)
    solvers = []
    for s in args.solver.split(","):
        it, ls = (int(x) for x in s.split("/"))
        solvers.append(stacking.SolverOptions(iterations=it, ls_iterations=ls))
    rows = read_rows(args.out) if args.append else []
    for solver in solvers:
        for n in args.cubes:
            for control in controls:
                for b in batches:
                    for backend in backends:
                        row = bench_env_row(n, control, b, decisions, solver, backend)
                        rows.append(row)
                        print(f"N={n} {control} batch={b} {backend} solver={solver.iterations}/"
                              f"{solver.ls_iterations}: {row['raw_steps_per_s']:,} raw steps/s",
                              file=sys.stderr, flush=True)
                        write_csv(args.out, rows, ENV_FIELDS)
    print_table(rows, ["device", "backend", "num_cubes", "control", "num_envs",
                       "solver_iterations", "decisions_per_s", "raw_steps_per_s", "compile_s",
                       "load1", "cpu_share"])
    print(f"wrote {args.out}")
    return 0




# --------------------------------------------------------------------------- training SPS

TRAIN_FIELDS = list(contracts.BENCH_COLUMNS)


def bench_train_row(agent_name: str, num_cubes: int, backend: str, unroll: int | None,
                    iterations: int = 1, num_envs: int | None = None,
                    scale: str = "paper") -> dict:
    """Steady-state training SPS of one agent with the hyperparameters of `scale`.

    One chunk of `iterations` training iterations is compiled and run once (warm-up), then
    timed once more; evaluation is never run. `unroll` overrides the unroll length (the
    batch of one iteration) where the paper's is too long to time on a short lease, and
    `num_envs` the number of parallel environments (CPU-sized batches). `scale` "paper" is
    the paper's networks and batches; "smoke" is what a CPU run trains (tiny networks, a
    few gradient steps), where the physics backend decides the rate. The row does not
    name the scale: keep one CSV per scale.
    """
    exp = experiments.experiment(name=f"bench_{agent_name}_{num_cubes}c", agent=agent_name,
                                 num_cubes=num_cubes, control="pd", pd_steps=5)
    cfg = registry.config_for(exp, experiments.SCALES[scale])
    if unroll is not None:
        extra = {}
        if hasattr(cfg, "num_minibatches") and unroll % cfg.num_minibatches:
            # PPO minibatches are whole time steps (issue 24): as many as the unroll allows.
            extra["num_minibatches"] = math.gcd(cfg.num_minibatches, unroll)
        cfg = dataclasses.replace(cfg, unroll_length=unroll, **extra)
    if num_envs is not None:
        cfg = dataclasses.replace(cfg, num_envs=num_envs)
    if hasattr(cfg, "min_replay_size"):
        # CRL waits for min_replay_size stored steps before its first gradient step; the
        # benchmark times steady state, so gradient steps start at once.
        cfg = dataclasses.replace(cfg, min_replay_size=2)
    cfg = dataclasses.replace(cfg, env_steps=cfg.steps_per_iteration * iterations, num_evals=2)
    env = stacking.make(num_cubes, "pd", 5, backend=backend)
    row = {
        "device": device_name(), "backend": backend, "impl": contracts.BENCH_IMPLS[backend],
        "agent": agent_name, "num_cubes": num_cubes, "control": "pd", "pd_steps": 5, "num_envs": cfg.num_envs,
        "unroll_length": cfg.unroll_length, "batch_size": getattr(cfg, "batch_size", None),
        "iterations_timed": cfg.iterations_per_chunk, **machine_load(), **versions(),
    }
    try:
        agent = make_agent(cfg, env)
        state = jax.jit(agent.init)(jax.random.PRNGKey(0))
        t0 = time.perf_counter()
        state, _ = agent.train_chunk(state)
        jax.block_until_ready(state)
        row["compile_s"] = round(time.perf_counter() - t0, 1)
        t0, c0 = time.perf_counter(), time.process_time()
        state, _ = agent.train_chunk(state)
        jax.block_until_ready(state)
        secs = time.perf_counter() - t0
        row["cpu_share"] = round((time.process_time() - c0) / secs, 2)
        row.update(machine_load())
    except Exception as err:  # out of memory is a result (the paper's CRL at 9 cubes)
        row.update(status=f"failed: {type(err).__name__}: {str(err).splitlines()[0][:120]}")
        return row
    row.update(
        decisions_per_s=round(agent.steps_per_chunk / secs),
        raw_steps_per_s=round(agent.raw_steps_per_chunk / secs),
        peak_mem_mb=peak_memory_mb(), status="ok",
    )
    return row


def train_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m repro bench",
                                description="training throughput of PPO and CRL (Figure 2)")
    p.add_argument("--agents", default="ppo,crl", help="comma-separated: ppo, crl")
    p.add_argument("--cubes", type=_ints, default=[1, 2, 3, 4, 5, 6, 7, 8, 9])
    p.add_argument("--backends", default="mjx,host", help="comma-separated: mjx, mjx_warp, host")
    p.add_argument("--unroll", type=int, default=None,
                   help="override the unroll length (default: the paper's)")
    p.add_argument("--iterations", type=int, default=1, help="timed iterations per row")
    p.add_argument("--scale", default="paper",
                   help="agent hyperparameters of this scale (paper: the paper's networks; "
                        "smoke: the CPU-sized ones); write each scale to its own CSV")
    p.add_argument("--num-envs", type=_ints, default=None,
                   help="comma-separated numbers of environments (default: the paper's)")
    p.add_argument("--out", default=contracts.BENCH_CSV)
    p.add_argument("--append", action="store_true", help="add rows to an existing CSV")
    return p


def main(args) -> int:
    """`python -m repro bench`: training SPS per agent, cube count and backend; a CSV."""
    if isinstance(args, list):
        args = train_parser().parse_args(args)
    elif hasattr(args, "forwarded"):
        args = train_parser().parse_args(args.forwarded)
    agents = _choices(args.agents, "agent", contracts.AGENTS)
    backends = _choices(args.backends, "backend", contracts.BACKENDS)
    scale = _choices(args.scale, "scale", tuple(experiments.SCALES))
    if len(scale) != 1:
        raise SystemExit(f"--scale takes one scale; allowed: {tuple(experiments.SCALES)}")
    rows = read_rows(args.out) if args.append else []
    for backend in backends:
        for agent in agents:
            for n in args.cubes:
                for num_envs in args.num_envs or [None]:
                    row = bench_train_row(agent, n, backend, args.unroll, args.iterations,
                                          num_envs, scale[0])
                    rows.append(row)
                    print(f"{agent} N={n} {backend} envs={row['num_envs']}: "
                          f"{row.get('raw_steps_per_s')} raw steps/s ({row['status']})",
                          file=sys.stderr, flush=True)
                    write_csv(args.out, rows, TRAIN_FIELDS)
    print_table(rows, ["device", "backend", "agent", "num_cubes", "num_envs", "unroll_length",
                       "decisions_per_s", "raw_steps_per_s", "peak_mem_mb", "status", "load1",
                       "cpu_share"])
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))


# --------------------------------------------------------------------------- scene images

def render_scene(num_cubes: int, path: str, seed: int = 0, size=(480, 360)) -> None:
    """Render a reset scene of `num_cubes` cubes (Figure 2, left) to a PNG with MuJoCo's
    offscreen renderer (set MUJOCO_GL=egl on a GPU, osmesa on a CPU)."""
    env = stacking.make(num_cubes)
    state = env.reset(jax.random.PRNGKey(seed))
    data = mujoco.MjData(env.mj_model)
    data.qpos[:] = np.asarray(state.data.qpos)
    mujoco.mj_forward(env.mj_model, data)
    with mujoco.Renderer(env.mj_model, height=size[1], width=size[0]) as renderer:
        renderer.update_scene(data, camera="overview")
        pixels = renderer.render()
    buf = io.BytesIO()
    image.imsave(buf, pixels, format="png")
    atomic_write_bytes(path, buf.getvalue())


def main_render(args) -> int:
    """`python -m repro bench-render`: PNGs of the 3- and 8-cube scenes for Figure 2."""
    p = argparse.ArgumentParser(prog="python -m repro bench-render")
    p.add_argument("--cubes", type=_ints, default=[3, 8])
    p.add_argument("--out-dir", default=f"{contracts.RESULTS}/{contracts.BENCH}")
    if hasattr(args, "forwarded"):
        args = args.forwarded
    opts = p.parse_args(args)
    for n in opts.cubes:
        path = os.path.join(opts.out_dir, f"render_{n}cubes.png")
        render_scene(n, path)
        print(f"wrote {path}")
    return 0
