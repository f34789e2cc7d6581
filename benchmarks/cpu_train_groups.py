"""How the committed cpu-scale runs were trained: each experiment of the scale's figures as
one vmapped seed group (`python -m repro train --experiment NAME --seeds 0-2 --scale cpu`),
two groups at a time on the shared 2-core machine, each group committed as soon as it
finishes (its three run folders under results/cpu/runs/NAME/).

    python benchmarks/cpu_train_groups.py --source /tmp/cpu-tree --repo . [NAME ...]

`--source` is a clean checkout of the commit to train (a `git worktree`), so that run.json
names a commit without uncommitted changes; the run folders are written into `--repo`'s
results/cpu/runs/ and committed there. With `--no-commit` nothing is committed.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ORDER = [
    # the positive controls early (the pipeline's proof that the agents learn), the longest
    # groups (2 cubes, PD-5) before the short ones (raw and PD-1 step 4 physics steps a
    # decision, PD-5 20), PPO's raw and PD-1 arms last
    "ppo_1c_pd5", "crl_2c_pd5", "crl_1c_pd5", "stablecrl_2c_pd5", "stablecrl_1c_pd5",
    "crl_2c_pd5_r12", "crl_2c_pd5_r2", "ppo_2c_pd5", "crl_2c_pd1", "crl_2c_raw",
    "ppo_2c_pd1", "ppo_2c_raw",
]
PARALLEL = 2


def log(text: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {text}", flush=True)


def commit(repo: Path, name: str) -> None:
    paths = [f"results/cpu/runs/{name}"]
    for attempt in range(30):
        add = subprocess.run(["git", "add", *paths], cwd=repo, capture_output=True, text=True)
        done = add.returncode == 0 and subprocess.run(
            ["git", "commit", "-q", "-m", f"#25: cpu-scale runs of {name}, seeds 0-2 (one vmapped "
             "group, backend=host)", "--", *paths], cwd=repo, capture_output=True, text=True)
        if add.returncode == 0 and done.returncode == 0:
            log(f"committed {name}")
            return
        log(f"commit of {name} failed (attempt {attempt + 1}): {(add.stderr or done.stderr).strip()}")
        time.sleep(5)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", required=True, type=Path)
    parser.add_argument("--repo", required=True, type=Path)
    parser.add_argument("--no-commit", action="store_true")
    parser.add_argument("--latest-start", metavar="HH:MM",
                        help="start no group after this local time (the rest are listed as skipped)")
    parser.add_argument("names", nargs="*")
    args = parser.parse_args()
    repo, source = args.repo.resolve(), args.source.resolve()
    queue = list(args.names or ORDER)
    out_root = repo / "results" / "cpu" / "runs"
    logs = repo / "logs" / "cpu" / "groups"
    logs.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PYTHONPATH": str(source / "src"),
           "REPRO_JAX_CACHE": str(repo / ".jax_cache" / "cpu")}
    running: dict[str, subprocess.Popen] = {}
    started = time.time()
    while queue or running:
        while queue and len(running) < PARALLEL:
            if args.latest_start and time.strftime("%H:%M") > args.latest_start:
                log(f"past {args.latest_start}: skipped {', '.join(queue)}")
                queue = []
                break
            name = queue.pop(0)
            cmd = [sys.executable, "-m", "repro", "train", "--experiment", name, "--seeds", "0-2",
                   "--scale", "cpu", "--out-root", str(out_root)]
            log(f"start {name}: {' '.join(cmd[1:])}")
            running[name] = subprocess.Popen(cmd, cwd=source, env=env,
                                             stdout=open(logs / f"{name}.log", "w"),
                                             stderr=subprocess.STDOUT)
        time.sleep(5)
        for name, proc in list(running.items()):
            if proc.poll() is None:
                continue
            del running[name]
            log(f"{name} exited {proc.returncode} after {(time.time() - started) / 60:.1f} min")
            if proc.returncode == 0 and not args.no_commit:
                commit(repo, name)
    log(f"all done in {(time.time() - started) / 60:.1f} min")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
