"""Training throughput on one GPU: seeds alone, vmapped, or side by side; against the
physics-only ceiling; and where an iteration's time goes.

    python benchmarks/gpu_throughput.py [--tiny] [--agents crl,ppo] [--num-cubes 4]
        [--modes alone,vmap,procs,physics,breakdown] [--seeds 3] [--out results/bench/gpu_throughput.csv]

For each agent (4-cube PD-5 at the gpu scale's batch sizes; `--tiny`: the smoke scale's, a
CPU smoke test), every mode runs in a fresh process so that its peak memory is its own:

- alone:     one seed's train_chunk; decisions/s of that seed.
- vmap:      `--seeds` seeds as one vmapped program (repro.driver.multiseed); decisions/s of all.
- procs:     `--seeds` processes side by side on the card (XLA_PYTHON_CLIENT_PREALLOCATE
             =false), started together after each has compiled; decisions/s summed.
- physics:   the ceiling: random actions through the same scene and batch (auto-reset
             included, no networks), at the agent's num_envs and at `--seeds` x num_envs.
- breakdown: per iteration: the rollout's physics (auto-resetting env steps, matching
             included), the Hungarian matching alone (every raw step's reward, the
             decision's metrics and the reset's), the rollout's policy forward passes, the
             CRL buffer (insert + the iteration's batch draws); `learning` is the rest of the
             measured iteration (gradient steps or PPO epochs, GAE).

Times are the median of `--repeats` chunks after a warm-up chunk (compilation excluded).
CRL learns from its second iteration (min_replay_size is set to two rollouts; the buffer
keeps its full capacity), so every timed chunk is a learning chunk. One CSV row per
measurement, with the device and peak memory (jax memory_stats; empty on a CPU).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

MODES = ("alone", "vmap", "procs", "physics", "breakdown")
AGENTS = {"crl": "crl_4c_pd5", "ppo": "ppo_4c_pd5"}
FIELDS = ["device", "agent", "experiment", "num_cubes", "mode", "seeds", "processes", "num_envs",
          "unroll_length", "iterations_timed", "decisions_per_s", "decisions_per_s_per_seed",
          "fraction_of_ceiling", "part", "seconds_per_iteration", "share_of_iteration",
          "peak_mem_mb", "compile_s", "scale", "jax", "commit"]
ITERATIONS_PER_CHUNK = {"crl": 4, "ppo": 2}
"""Iterations per timed chunk (PPO's iteration is 2048 x 160 decisions, CRL's 1024 x 64)."""


# ---------------------------------------------------------------- configs


def bench_config(agent: str, num_cubes: int, tiny: bool) -> dict:
    """The resolved config measured: the experiment at the gpu (or smoke) scale, with
    ITERATIONS_PER_CHUNK iterations per chunk and (CRL) learning from the second iteration."""
    from repro.registry import config as run_config
    from repro.registry.experiments import EXPERIMENTS

    base = AGENTS[agent]
    name = base.replace("_4c_", f"_{num_cubes}c_")
    if name not in EXPERIMENTS:
        raise SystemExit(f"no experiment {name!r} for {num_cubes} cubes")
    scale = "smoke" if tiny else "gpu"
    config = run_config.resolve(name, scale).to_dict()
    a = dict(config["agent"])
    per_iteration = a["num_envs"] * a["unroll_length"]
    a["num_evals"] = 2
    a["env_steps"] = per_iteration * ITERATIONS_PER_CHUNK[agent]
    if agent == "crl":
        a["min_replay_size"] = min(2 * a["unroll_length"], a["buffer_capacity"])
    config["agent"] = a
    return config


def device_name() -> str:
    import jax

    d = jax.devices()[0]
    return f"{d.platform}:{getattr(d, 'device_kind', d.platform)}"


def peak_mb() -> float | None:
    import jax

    try:
        stats = jax.devices()[0].memory_stats() or {}
    except Exception:
        return None
    peak = stats.get("peak_bytes_in_use")
    return None if peak is None else round(peak / 2**20, 1)


def _timed(fn, state, repeats: int):
    """(state, median seconds) of `repeats` calls state -> (state, metrics) after a warm-up."""
    import jax

    state, m = fn(state)
    jax.block_until_ready(m)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        state, m = fn(state)
        jax.block_until_ready((state, m))
        times.append(time.perf_counter() - t)
    return state, statistics.median(times)


# ---------------------------------------------------------------- workers (one process each)


def worker(mode: str, agent_name: str, num_cubes: int, tiny: bool, seeds: int, repeats: int,
           barrier: str | None = None, barrier_count: int = 0) -> list[dict]:
    import jax

    from repro.driver import multiseed, training

    config = bench_config(agent_name, num_cubes, tiny)
    agent, cfg = training.make_agent(config)
    base = {"agent": agent_name, "experiment": config["experiment"]["name"], "num_cubes": num_cubes,
            "mode": mode, "num_envs": cfg.num_envs, "unroll_length": cfg.unroll_length,
            "scale": config["scale"]["name"], "device": device_name()}
    iterations = cfg.iterations_per_chunk
    if mode in ("alone", "procs"):
        t = time.perf_counter()
        state = agent.init(jax.random.PRNGKey(0))
        agent.train_chunk.lower(state).compile()
        compile_s = time.perf_counter() - t
        if barrier:  # start timing together with the other processes
            Path(barrier, f"ready{os.getpid()}").touch()
            while len(list(Path(barrier).glob("ready*"))) < barrier_count:
                time.sleep(0.05)
        state, secs = _timed(agent.train_chunk, state, repeats)
        rate = agent.steps_per_chunk / secs
        return [{**base, "seeds": 1, "processes": barrier_count or 1, "iterations_timed": iterations,
                 "decisions_per_s": rate, "decisions_per_s_per_seed": rate,
                 "seconds_per_iteration": secs / iterations, "peak_mem_mb": peak_mb(),
                 "compile_s": compile_s}]
    if mode == "vmap":
        keys = jax.numpy.stack([jax.random.PRNGKey(s) for s in range(seeds)])
        init, chunk, _, _ = multiseed.vmapped(agent, keys)
        t = time.perf_counter()
        state = init(keys)
        chunk.lower(state).compile()
        compile_s = time.perf_counter() - t
        state, secs = _timed(chunk, state, repeats)
        rate = seeds * agent.steps_per_chunk / secs
        return [{**base, "seeds": seeds, "processes": 1, "iterations_timed": iterations,
                 "decisions_per_s": rate, "decisions_per_s_per_seed": rate / seeds,
                 "seconds_per_iteration": secs / iterations, "peak_mem_mb": peak_mb(),
                 "compile_s": compile_s}]
    if mode == "physics":
        rows = []
        for batch_seeds in sorted({1, seeds}):
            secs, compile_s = physics_seconds(cfg, cfg.num_envs * batch_seeds, repeats)
            rate = cfg.num_envs * batch_seeds * cfg.unroll_length / secs
            rows.append({**base, "seeds": batch_seeds, "processes": 1, "num_envs": cfg.num_envs * batch_seeds,
                         "iterations_timed": 1, "decisions_per_s": rate,
                         "decisions_per_s_per_seed": rate / batch_seeds,
                         "seconds_per_iteration": secs, "peak_mem_mb": peak_mb(), "compile_s": compile_s})
        return rows
    if mode == "breakdown":
        return breakdown(agent, cfg, agent_name, base, repeats)
    raise ValueError(f"unknown mode {mode!r}; allowed: {', '.join(MODES)}")


def _scan_timer(body, init, length: int, repeats: int):
    """(median seconds, compile seconds) of a jitted scan of `body` for `length` steps."""
    import jax

    @jax.jit
    def run(carry):
        carry, _ = jax.lax.scan(lambda c, _: (body(c), None), carry, None, length=length)
        return carry

    t = time.perf_counter()
    carry = jax.block_until_ready(run(init))
    compile_s = time.perf_counter() - t
    # The returned carry may differ from `init` in weak types: a second call compiles that
    # variant before anything is timed.
    carry = jax.block_until_ready(run(carry))
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        carry = jax.block_until_ready(run(carry))
        times.append(time.perf_counter() - t)
    return statistics.median(times), compile_s


def physics_seconds(cfg, num_envs: int, repeats: int):
    """Seconds of one rollout (unroll_length decisions) of random actions through the
    agent's own rollout envs (its task, auto-reset mode included) at this batch, and its
    compile time."""
    import jax

    from repro.agents.base import task_env, training_envs

    env = task_env(cfg)
    reset, step = training_envs(cfg, env)
    state = reset(jax.random.split(jax.random.PRNGKey(0), num_envs))

    def body(carry):
        state, key = carry
        key, k = jax.random.split(key)
        action = jax.random.uniform(k, (num_envs, env.action_size), minval=-1.0, maxval=1.0)
        return step(state, action), key

    return _scan_timer(body, (state, jax.random.PRNGKey(1)), cfg.unroll_length, repeats)


def breakdown(agent, cfg, agent_name: str, base: dict, repeats: int) -> list[dict]:
    from repro.agents import registry

    import jax
    import jax.numpy as jnp

    from repro.driver import training
    from repro.agents.base import task_env
    from repro.stacking import matching

    env = task_env(cfg)
    n, batch, T = cfg.task.num_cubes, cfg.num_envs, cfg.unroll_length
    parts: dict[str, float] = {}
    state = agent.init(jax.random.PRNGKey(0))
    state, chunk_s = _timed(agent.train_chunk, state, repeats)
    iteration_s = chunk_s / cfg.iterations_per_chunk
    parts["physics (env steps incl. matching and resets)"], _ = physics_seconds(cfg, batch, repeats)

    # Matching: each raw step's reward, the decision's metrics and the reset's metrics.
    calls = env.raw_steps_per_decision + 2
    pos = jax.random.uniform(jax.random.PRNGKey(2), (batch, n, 3))
    goal = jax.random.uniform(jax.random.PRNGKey(3), (batch, n, 3))
    matched = jax.vmap(matching.matched_distances)

    def match_body(carry):
        p, acc = carry
        for _ in range(calls):
            d = matched(p, goal)
            p = p + 1e-6 * d[..., None]
            acc = acc + jnp.sum(d)
        return p, acc

    parts["of which matching"], _ = _scan_timer(match_body, (pos, jnp.zeros(())), T, repeats)

    # The rollout's policy forward passes (deterministic actions, same network and batch).
    module = registry.get(agent_name).module
    _, act = module.make_policy(cfg)
    params = module.policy_params(state)
    batched_act = jax.vmap(act, in_axes=(None, 0, 0))
    obs = jax.random.normal(jax.random.PRNGKey(4), (batch, env.observation_size))
    g = jax.random.normal(jax.random.PRNGKey(5), (batch, env.goal_size))

    def act_body(o):
        a = batched_act(params, o, g)
        return o + 1e-6 * jnp.sum(a, axis=-1, keepdims=True)

    parts["policy forward (rollout)"], _ = _scan_timer(act_body, obs, T, repeats)

    if agent_name == "crl":
        from repro.agents.crl import buffer as replay

        buf = state.buffer
        steps = (jnp.zeros((T, batch, env.observation_size)), jnp.zeros((T, batch, env.action_size)),
                 jnp.zeros((T, batch), jnp.int32))

        def buffer_body(carry):
            b, key, acc = carry
            b = replay.insert(b, *steps)
            keys = jax.random.split(key, cfg.gradient_steps_per_iteration + 1)

            def draw(acc, k):
                batch_rows = replay.sample_goal_batch(
                    b, k, num_trajectories=cfg.num_trajectories, repetition_factor=cfg.repetition_factor,
                    discount=cfg.discount, goal_size=env.goal_size)
                return acc + jnp.sum(batch_rows.goal), None

            acc, _ = jax.lax.scan(draw, acc, keys[1:])
            return b, keys[0], acc

        buffer_s, _ = _scan_timer(buffer_body, (buf, jax.random.PRNGKey(6), jnp.zeros(())), 1, repeats)
        parts["buffer (insert + batch draws)"] = buffer_s
    known = (parts["physics (env steps incl. matching and resets)"] + parts["policy forward (rollout)"]
             + parts.get("buffer (insert + batch draws)", 0.0))
    parts["learning (rest of the iteration)"] = max(iteration_s - known, 0.0)
    parts["iteration (measured)"] = iteration_s
    return [{**base, "seeds": 1, "processes": 1, "iterations_timed": cfg.iterations_per_chunk,
             "part": part, "seconds_per_iteration": secs, "share_of_iteration": secs / iteration_s,
             "peak_mem_mb": peak_mb()} for part, secs in parts.items()]


# ---------------------------------------------------------------- the driver


def spawn(args, mode: str, agent: str, extra_env=None, barrier=None, count=0) -> subprocess.Popen:
    cmd = [sys.executable, __file__, "--worker", mode, "--agents", agent,
           "--num-cubes", str(args.num_cubes), "--seeds", str(args.seeds),
           "--repeats", str(args.repeats)] + (["--tiny"] if args.tiny else [])
    if barrier:
        cmd += ["--barrier", barrier, "--barrier-count", str(count)]
    env = {**os.environ, **(extra_env or {})}
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def collect(proc: subprocess.Popen, timeout: float) -> list[dict]:
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        raise RuntimeError(f"worker timed out after {timeout:.0f} s: {err[-2000:]}")
    if proc.returncode != 0:
        raise RuntimeError(f"worker failed ({proc.returncode}): {err[-3000:]}")
    lines = [line for line in out.splitlines() if line.startswith("ROWS ")]
    return json.loads(lines[-1][5:])


def _procs_row(parts: list[dict], seeds: int) -> dict:
    """`seeds` processes side by side, summed into one row."""
    total = sum(r["decisions_per_s"] for r in parts)
    peaks = [r["peak_mem_mb"] for r in parts if r["peak_mem_mb"] is not None]
    return {**parts[0], "seeds": seeds, "processes": seeds,
            "decisions_per_s": total, "decisions_per_s_per_seed": total / seeds,
            "seconds_per_iteration": max(r["seconds_per_iteration"] for r in parts),
            "peak_mem_mb": sum(peaks) if peaks else None,
            "compile_s": max(r["compile_s"] for r in parts)}


def with_fractions(rows: list[dict]) -> list[dict]:
    """Fractions of the ceiling of the same batch (1 seed: num_envs; vmap/procs: seeds x num_envs)."""
    out = []
    for r in rows:
        r = dict(r)
        if r["mode"] in ("alone", "vmap", "procs") and r.get("decisions_per_s"):
            ceiling = [c for c in rows if c["mode"] == "physics" and c["agent"] == r["agent"]
                       and c["seeds"] == r["seeds"]]
            if ceiling:
                r["fraction_of_ceiling"] = r["decisions_per_s"] / ceiling[0]["decisions_per_s"]
        out.append(r)
    return out


def run_all(args, on_rows=None) -> tuple[list[dict], list[str]]:
    """(rows, failures). `on_rows(rows)` is called after every mode with all rows so far, so
    a call cut short by its time limit still leaves every finished measurement behind; a
    worker that fails or times out is reported and the next mode runs."""
    rows: list[dict] = []
    failures: list[str] = []
    # Peak memory is what is used; the workers of one program (alone, procs, breakdown)
    # share their compilation through a persistent cache.
    memory = {"XLA_PYTHON_CLIENT_PREALLOCATE": "false",
              "JAX_COMPILATION_CACHE_DIR": os.environ.get("JAX_COMPILATION_CACHE_DIR", args.cache)}
    for agent in args.agents:
        for mode in args.modes:
            print(f"[gpu_throughput] {agent} {mode} ...", file=sys.stderr, flush=True)
            try:
                if mode == "procs":
                    with tempfile.TemporaryDirectory() as barrier:
                        procs = [spawn(args, mode, agent, memory, barrier, args.seeds)
                                 for _ in range(args.seeds)]
                        got = [collect(p, args.timeout) for p in procs]
                    rows.append(_procs_row([r for g in got for r in g], args.seeds))
                else:
                    rows += collect(spawn(args, mode, agent, memory), args.timeout)
            except RuntimeError as err:
                failures.append(f"{agent} {mode}: {err}")
                print(f"[gpu_throughput] {agent} {mode} FAILED: {err}", file=sys.stderr, flush=True)
                continue
            if on_rows is not None:
                on_rows(with_fractions(rows))
    return with_fractions(rows), failures


def provenance() -> dict:
    import jax

    from repro.driver.training import git_commit

    return {"jax": jax.__version__, "commit": git_commit()["commit"]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--tiny", action="store_true", help="smoke-scale batches: a CPU smoke test")
    p.add_argument("--agents", default="crl,ppo")
    p.add_argument("--modes", default=",".join(MODES))
    p.add_argument("--num-cubes", type=int, default=4)
    p.add_argument("--seeds", type=int, default=3, help="seeds of the vmap and procs modes")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--timeout", type=float, default=900.0, help="seconds per worker")
    p.add_argument("--out", default="results/bench/gpu_throughput.csv")
    p.add_argument("--cache", default=".jax_cache/bench", help="persistent compilation cache of the workers")
    p.add_argument("--worker", choices=MODES, help=argparse.SUPPRESS)
    p.add_argument("--barrier", help=argparse.SUPPRESS)
    p.add_argument("--barrier-count", type=int, default=0, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    args.agents = [a for a in args.agents.split(",") if a]
    args.modes = [m for m in args.modes.split(",") if m]
    bad = [a for a in args.agents if a not in AGENTS] + [m for m in args.modes if m not in MODES]
    if bad:
        p.error(f"unknown {bad}; agents: {', '.join(AGENTS)}; modes: {', '.join(MODES)}")
    if args.seeds < 1 or args.repeats < 1:
        p.error("--seeds and --repeats must be >= 1")
    if args.worker:
        if os.environ.get("JAX_COMPILATION_CACHE_DIR"):
            import jax

            jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
        rows = worker(args.worker, args.agents[0], args.num_cubes, args.tiny, args.seeds,
                      args.repeats, args.barrier, args.barrier_count)
        print("ROWS " + json.dumps(rows), flush=True)
        return 0
    extra = provenance()

    def write(rows: list[dict]) -> None:
        from repro.atomic import atomic_write_text

        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=FIELDS, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in {**r, **extra}.items()})
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.out, buf.getvalue())

    rows, failures = run_all(args, on_rows=write)
    write(rows)
    cols = ["agent", "mode", "seeds", "processes", "part", "decisions_per_s", "fraction_of_ceiling",
            "seconds_per_iteration", "share_of_iteration", "peak_mem_mb"]
    widths = {c: max(len(c), *(len(_fmt(r.get(c))) for r in rows)) for c in cols}
    print("  ".join(c.rjust(widths[c]) for c in cols))
    for r in rows:
        print("  ".join(_fmt(r.get(c)).rjust(widths[c]) for c in cols))
    print(f"wrote {args.out} ({rows[0]['device'] if rows else '?'})")
    for f in failures:
        print(f"FAILED {f[:300]}")
    return 1 if failures else 0


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:,.0f}" if abs(v) >= 100 else f"{v:.3g}"
    return str(v)


if __name__ == "__main__":
    raise SystemExit(main())
