"""Train a queue of runs on this machine, a few at a time, and commit each run folder as
soon as it is complete: how the committed CPU-scale runs are trained (docs/cpu.md).

    python benchmarks/cpu_train_queue.py --source /tmp/train-tree --repo . --scale cpu3 \
        stablecrl_3c_pd5:0 crl_3c_pd5:0 crl_3c_pd5:1 ...
    python benchmarks/cpu_train_queue.py --source ... --repo . --scale cpu crl_2c_pd5:0-2

A job is `NAME:SEED` (one single-seed process: on a CPU a vmapped seed group is no faster,
docs/pipeline.md) or `NAME:A-B` (one vmapped group, how the `cpu` scale's first runs were
trained). `--source` is a clean checkout of the commit to train (a `git worktree`), so that
run.json names a commit without uncommitted changes and the code under training does not
change while the working tree does; the run folders are written into `--repo`'s
results/<scale>/runs/ and committed there, the results alone (`--no-commit`: not at all).
Processes run under `nice`, each pinned to a core of its own (`taskset`; `--no-pin` leaves
them free): two unpinned runs on the 2-core machine trained at 520-660 decisions per second
each, pinned at 1,000-1,300 (December 2026, StableCRL 3 cubes). `--latest-start HH:MM`
starts no job after that time, so the queue ends inside a session.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path


def log(text: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {text}", flush=True)


def parse_job(text: str) -> tuple[str, str]:
    """`NAME:SEED` or `NAME:A-B` -> (name, seeds); a clear error otherwise."""
    name, sep, seeds = text.partition(":")
    if not sep or not name or not seeds or not all(p.isdigit() for p in seeds.split("-", 1)):
        raise argparse.ArgumentTypeError(f"job {text!r} must be NAME:SEED or NAME:A-B (e.g. crl_3c_pd5:0)")
    return name, seeds


def command(name: str, seeds: str, scale: str, out_root: Path) -> list[str]:
    base = [sys.executable, "-m", "repro", "train", "--experiment", name, "--scale", scale]
    if "-" in seeds:
        return base + ["--seeds", seeds, "--out-root", str(out_root)]
    return base + ["--seed", seeds, "--out", str(out_root / name / f"seed{seeds}")]


def commit(repo: Path, scale: str, name: str, seeds: str) -> None:
    paths = [f"results/{scale}/runs/{name}"]
    message = f"{scale}-scale run of {name}, seed(s) {seeds} (benchmarks/cpu_train_queue.py)"
    for attempt in range(30):
        add = subprocess.run(["git", "add", *paths], cwd=repo, capture_output=True, text=True)
        done = add.returncode == 0 and subprocess.run(
            ["git", "commit", "-q", "-m", message, "--", *paths], cwd=repo, capture_output=True, text=True)
        if add.returncode == 0 and done.returncode == 0:
            log(f"committed {name}:{seeds}")
            return
        log(f"commit of {name}:{seeds} failed (attempt {attempt + 1}): {(add.stderr or done.stderr).strip()}")
        time.sleep(5)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", required=True, type=Path)
    parser.add_argument("--repo", required=True, type=Path)
    parser.add_argument("--scale", required=True)
    parser.add_argument("--parallel", type=int, default=2)
    parser.add_argument("--no-commit", action="store_true")
    parser.add_argument("--no-pin", action="store_true", help="do not pin each job to a core")
    parser.add_argument("--latest-start", metavar="HH:MM",
                        help="start no job after this local time (the rest are listed as skipped)")
    parser.add_argument("jobs", nargs="+", type=parse_job)
    args = parser.parse_args()
    repo, source = args.repo.resolve(), args.source.resolve()
    queue = list(args.jobs)
    out_root = repo / "results" / args.scale / "runs"
    logs = repo / "logs" / args.scale / "queue"
    logs.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PYTHONPATH": str(source / "src"),
           "REPRO_JAX_CACHE": str(repo / ".jax_cache" / args.scale)}
    running: dict[tuple[str, str], subprocess.Popen] = {}
    cores: dict[tuple[str, str], int] = {}
    ncpu = os.cpu_count() or 1
    started, job_started = time.time(), {}
    while queue or running:
        while queue and len(running) < args.parallel:
            if args.latest_start and time.strftime("%H:%M") > args.latest_start:
                log(f"past {args.latest_start}: skipped {', '.join(f'{n}:{s}' for n, s in queue)}")
                queue = []
                break
            name, seeds = queue.pop(0)
            cmd = ["nice", "-n", "5", *command(name, seeds, args.scale, out_root)]
            if not args.no_pin:
                core = min(set(range(ncpu)) - set(cores.values()), default=0)
                cores[(name, seeds)] = core
                cmd = ["taskset", "-c", str(core), *cmd]
            log(f"start {name}:{seeds}: {' '.join(cmd)}")
            job_started[(name, seeds)] = time.time()
            running[(name, seeds)] = subprocess.Popen(
                cmd, cwd=source, env=env, stdout=open(logs / f"{name}_{seeds}.log", "w"),
                stderr=subprocess.STDOUT)
        time.sleep(5)
        for (name, seeds), proc in list(running.items()):
            if proc.poll() is None:
                continue
            del running[(name, seeds)]
            cores.pop((name, seeds), None)
            minutes = (time.time() - job_started.pop((name, seeds))) / 60
            log(f"{name}:{seeds} exited {proc.returncode} after {minutes:.1f} min")
            if proc.returncode == 0 and not args.no_commit:
                commit(repo, args.scale, name, seeds)
    log(f"all done in {(time.time() - started) / 60:.1f} min")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
