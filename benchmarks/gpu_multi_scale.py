"""Size Figure 6 at 4 cubes for one session of an 8-GPU machine (issue 43), from committed
measurements only, and write the table behind the proposed scale:

    python benchmarks/gpu_multi_scale.py [--out results/bench/gpu_multi_scale.csv] \\
        [--shared ../shared/gpu]

Measurements read (each row of the output names its sources):
- CRL 4 cubes PD-5, MJX's JAX implementation, a vmapped group of 2 seeds on one H200:
  results/gpu/runs/crl_4c_pd5{,_r12}/seed0/run.json (decisions of the last row, train_s,
  compile_s, eval_s, num_evals);
- PPO 3 cubes PD-5 (no 4-cube PPO run finished on a GPU), a group of 3 seeds on one H200:
  results/gpu/runs/ppo_3c_pd5/seed0/run.json; the 4-cube scene's physics is no slower at
  PPO's 2,048 worlds (<shared>/prototype_warp_env_jax_h200_2026-12-24.csv: 39,982 against
  33,497 decisions/s), so PPO at 4 cubes is taken at its 3-cube rate;
- one seed alone, JAX and Warp, one H100: results/bench/gpu_calls/2026-12-25_warp/
  callB_sps_warp.csv (CRL 4 cubes 22,342 -> 44,531) and results/bench/gpu_calls/2026-12-21/
  call1_gpu_throughput.csv (21,850); the same on one H200: <shared>/prototype_warp_sps_*.

A group's total rate is the best measured total of a group of at most its size (the
campaign's own conservative rule: a larger group is assumed no faster in all), so a Warp group
of 3 is taken at one Warp seed's rate.

The session (docs/gpu.md, "Figure 6 at 4 cubes on several GPUs"): 30 device-minutes, of
which START_S start the machine; CALLS back-to-back calls of BUDGET_S of training each plus
CALL_OVERHEAD_S (prologue, imports, packing, transfers). Each call compiles every job again
(the first from nothing, later ones from /tmp's compilation cache) and each job loses at most
one chunk at every call boundary (it stops when its next chunk would end past the budget)
plus one checkpoint write. Jobs are placed as the campaign places them: in priority order (PPO, the longest job,
first: `EXPERIMENTS=ppo_4c_pd5,crl_4c_pd5,...`), each on the GPU that frees first (a paused
job resumes on any GPU of the next call).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
GPUS = 8
DEVICE_S = 30 * 60
START_S = 120.0
"""Seconds to start a bare 8-GPU machine (assumed: the device README says 'a minute or more')."""
CALLS = 3
BUDGET_S = 8 * 60.0
CALL_OVERHEAD_S = 45.0
PROCESS_START_S = 15.0
"""Imports and the environment build of a training process, before its compile."""
CHECKPOINT_S_PER_GB = 4.0
"""Writing a checkpoint: two SHA-256 passes, one copy and the write of the state (assumed
~0.25 GB/s end to end; CRL 4 cubes: 1.39 GB a seed, run.json's state_bytes)."""
ITERATION = 1024 * 64
"""Decisions of one CRL iteration at the paper's batch (1,024 envs x 64)."""
PPO_ITERATION = 2048 * 160


def decisions_of(env_steps: int, iteration: int, chunks: int) -> int:
    """What a scale's `env_steps` trains: whole iterations in every chunk, rounded up
    (repro.agents.agent_config: iterations_per_chunk = ceil(env_steps / (iteration x chunks)))."""
    return math.ceil(env_steps / (iteration * chunks)) * iteration * chunks
SEEDS = 3
CRL_ARMS = 5


def group_rate(measured: dict[int, float], seeds: int) -> float:
    """Total decisions/s of a group of `seeds`: the best measured total of a group of at most
    that size (a larger group assumed no faster in all)."""
    usable = [rate for size, rate in measured.items() if size <= seeds]
    if not usable:
        raise ValueError(f"no measured group of at most {seeds} seeds among {sorted(measured)}")
    return max(usable)


def job_seconds(decisions: int, seeds: int, rate: float, chunks: int, eval_s_per_seed: float,
                calls_spanned: int, checkpoint_s: float) -> float:
    """A job's device seconds, compiles aside: training, its chunks + 1 evaluations, and at each
    call boundary it spans one chunk lost at most and one checkpoint."""
    train = seeds * decisions / rate
    boundaries = max(calls_spanned - 1, 0)
    return (train + (chunks + 1) * eval_s_per_seed * seeds
            + boundaries * (train / chunks + checkpoint_s))


def makespan(durations: list[float], gpus: int) -> float:
    """Jobs placed in the given order, each on the GPU that frees first; the last to end."""
    free = [0.0] * gpus
    for d in durations:
        i = min(range(gpus), key=lambda k: free[k])
        free[i] += d
    return max(free) if durations else 0.0


def training_s_per_gpu(compile_first: float, compile_cached: float, calls: int = CALLS,
                       budget_s: float = BUDGET_S) -> float:
    """Seconds a GPU trains in a session: each call's budget less its process start and compile."""
    return calls * budget_s - calls * PROCESS_START_S - compile_first - (calls - 1) * compile_cached


def session_s(calls: int = CALLS, budget_s: float = BUDGET_S) -> float:
    """Device seconds the session spends: the start and every call."""
    return START_S + calls * (budget_s + CALL_OVERHEAD_S)


def _record(path: Path) -> dict:
    return json.loads(path.read_text())


def _last_decisions(folder: Path) -> int:
    with open(folder / "metrics.csv", newline="") as f:
        return int(list(csv.DictReader(f))[-1]["env_steps"])


def _rows(path: Path, **match) -> list[dict]:
    with open(path, newline="") as f:
        return [r for r in csv.DictReader(f) if all(r.get(k) == v for k, v in match.items())]


def measurements(shared: Path) -> dict:
    runs = REPO / "results" / "gpu" / "runs"
    crl = []
    for experiment in ("crl_4c_pd5", "crl_4c_pd5_r12"):
        folder = runs / experiment / "seed0"
        r = _record(folder / "run.json")
        group = len(r["seed_group"])
        crl.append({"source": str(folder.relative_to(REPO)), "seeds": group,
                    "rate": group * _last_decisions(folder) / r["train_s"],
                    "compile_s": r["compile_s"], "eval_s_per_seed": r["eval_s"] / r["num_evals"] / group,
                    "state_gb": r["state_bytes"]["total"] / 1e9, "device": r["device"]["device_kind"]})
    ppo_folder = runs / "ppo_3c_pd5" / "seed0"
    p = _record(ppo_folder / "run.json")
    ppo = {"source": str(ppo_folder.relative_to(REPO)), "seeds": len(p["seed_group"]),
           "rate": len(p["seed_group"]) * _last_decisions(ppo_folder) / p["train_s"],
           "compile_s": p["compile_s"], "eval_s_per_seed": p["eval_s"] / p["num_evals"] / len(p["seed_group"]),
           "state_gb": p["state_bytes"]["total"] / 1e9}
    warp_csv = REPO / "results/bench/gpu_calls/2026-12-25_warp/callB_sps_warp.csv"
    warp_h100 = float(_rows(warp_csv, agent="crl", num_cubes="4", backend="mjx_warp")[0]["decisions_per_s"])
    jax_h100 = float(_rows(warp_csv, agent="crl", num_cubes="4", backend="mjx")[0]["decisions_per_s"])
    physics = shared / "prototype_warp_env_jax_h200_2026-12-24.csv"
    phys = {c: float(_rows(physics, num_cubes=c, num_envs="2048")[0]["decisions_per_s"]) for c in ("3", "4")}
    return {"crl": crl, "ppo": ppo, "crl_warp_1seed_h100": warp_h100, "crl_jax_1seed_h100": jax_h100,
            "physics_4c_over_3c_2048": phys["4"] / phys["3"], "sources": [str(warp_csv.relative_to(REPO)), str(physics)]}


# Compile seconds: JAX's from the runs (first) and from a warm machine's cache (StableCRL seed
# group of 2026-12-21, 6 s); Warp's kernels 123 s on a fresh H100, then 21-36 s (docs/gpu.md).
COMPILE = {"mjx": (None, 6.2), "mjx_warp": (123.0, 36.0)}


def plan_row(m: dict, backend: str, group: int, env_steps: int, chunks: int,
             rate: float | None = None, calls: int = CALLS, budget_s: float = BUDGET_S,
             device_s: float = DEVICE_S) -> dict:
    """One layout: the five CRL arms in jobs of `group` seeds (3 seeds each) and PPO's 3 seeds
    as one job, on GPUS GPUs for `calls` calls; `rate` replaces the CRL job's measured rate."""
    measured = {c["seeds"]: c["rate"] for c in m["crl"]} if backend == "mjx" else {1: m["crl_warp_1seed_h100"]}
    if backend == "mjx":
        measured.setdefault(1, m["crl_jax_1seed_h100"])
    crl = max(m["crl"], key=lambda c: c["compile_s"])  # the slower compile: conservative
    first = crl["compile_s"] if COMPILE[backend][0] is None else COMPILE[backend][0]
    available = training_s_per_gpu(first, COMPILE[backend][1], calls, budget_s)
    rate = group_rate(measured, group) if rate is None else rate
    ppo_decisions = decisions_of(env_steps, PPO_ITERATION, chunks)
    decisions = decisions_of(env_steps, ITERATION, chunks)
    crl_job = job_seconds(decisions, group, rate, chunks, crl["eval_s_per_seed"], calls,
                          CHECKPOINT_S_PER_GB * crl["state_gb"] * group)
    ppo_job = job_seconds(ppo_decisions, SEEDS, m["ppo"]["rate"], chunks, m["ppo"]["eval_s_per_seed"],
                          calls, CHECKPOINT_S_PER_GB * m["ppo"]["state_gb"] * SEEDS)
    jobs = [ppo_job] + [crl_job] * (CRL_ARMS * SEEDS // group)  # PPO first: the longest job first
    span = makespan(jobs, GPUS)
    spent = session_s(calls, budget_s)
    return {"backend": backend, "crl_seeds_per_job": group, "env_steps": env_steps,
            "decisions_per_run": decisions, "ppo_decisions_per_run": ppo_decisions,
            "paper_fraction": round(decisions / 2e8, 4), "chunks": chunks, "calls": calls,
            "crl_rate_per_job": round(rate), "crl_job_s": round(crl_job),
            "ppo_rate_per_job": round(m["ppo"]["rate"]), "ppo_job_s": round(ppo_job),
            "jobs": len(jobs), "makespan_s": round(span), "training_s_per_gpu": round(available),
            "session_s": round(spent), "device_s": round(device_s),
            "fits": span <= available and spent <= device_s,
            "margin": round(available / span - 1, 3)}


def rate_needed(m: dict, backend: str, group: int, decisions: int, chunks: int, **kw) -> float:
    """The smallest CRL job rate (decisions/s in all) at which the layout fits (inf: none)."""
    lo, hi = 1.0, 1e7
    if not plan_row(m, backend, group, decisions, chunks, rate=hi, **kw)["fits"]:
        return math.inf
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if plan_row(m, backend, group, decisions, chunks, rate=mid, **kw)["fits"] else (mid, hi)
    return hi


def largest_fit(m: dict, backend: str, group: int, chunks: int, step: int, **kw) -> int:
    """The most decisions per run (a multiple of `step`) whose layout fits at the measured rates."""
    best = 0
    while plan_row(m, backend, group, best + step, chunks, **kw)["fits"]:
        best += step
    return best


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default=str(REPO / "results" / "bench" / "gpu_multi_scale.csv"))
    p.add_argument("--shared", default=str(REPO.parent / "shared" / "gpu"),
                   help="folder of the shared H200 CSVs (prototype_warp_env_jax_h200_2026-12-24.csv)")
    p.add_argument("--chunks", type=int, default=10, help="chunks per run (evaluations - 1)")
    p.add_argument("--target", type=int, default=20_000_000, help="decisions per run wanted")
    args = p.parse_args(argv)
    if args.chunks < 1 or args.target < 1:
        p.error(f"--chunks and --target must be >= 1, got {args.chunks} and {args.target}")
    m = measurements(Path(args.shared))
    step = ITERATION * args.chunks  # whole iterations in every chunk
    target = args.target
    rows = []
    for backend in ("mjx", "mjx_warp"):
        for group in (1, 3):
            # a developer's session (30 device-minutes, 3 calls) and a CEO's (45, 4 calls)
            for calls, device_s in ((CALLS, DEVICE_S), (4, 45 * 60)):
                kw = {"calls": calls, "device_s": device_s}
                at_target = plan_row(m, backend, group, target, args.chunks, **kw)
                needed = rate_needed(m, backend, group, target, args.chunks, **kw)
                at_target["crl_rate_needed"] = round(needed) if math.isfinite(needed) else ""
                best = largest_fit(m, backend, group, args.chunks, step, **kw)
                largest = plan_row(m, backend, group, best, args.chunks, **kw) if best else None
                rows += [at_target] + ([{**largest, "crl_rate_needed": largest["crl_rate_per_job"]}] if largest else [])
    with open(args.out, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(json.dumps({k: v for k, v in m.items() if k != "sources"}, indent=1, default=str))
    for r in rows:
        print(",".join(f"{k}={v}" for k, v in r.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
