"""PPO's batch on a CPU (issue 31): which rollout and minibatch sizes keep PPO from
collapsing, measured at 2 cubes PD-5 with the cpu scale's networks and native MuJoCo.

    python benchmarks/ppo_cpu_batch_sweep.py run --source /tmp/train-tree [VARIANT ...]
    python benchmarks/ppo_cpu_batch_sweep.py summarize      # table + results/bench/ppo_cpu_batch_sweep.csv

A variant changes only what a CPU scale may change (envs, unroll length, minibatches,
epochs; never a loss or a coefficient); the hard-reset interval follows the unroll length so
every variant keeps the authors' 1,920 decisions per environment between hard resets. Each
(variant, seed) is one `repro train --set ...` run folder under
results/bench/ppo_batch_sweep/<variant>/seed<k>/ (its run.json names commit, config and
device; the policy file is not kept). `summarize` reads their metrics.csv: a seed is
*stable* when its last evaluation's reward and easy success are both within 20% of that
seed's peak (issue 31's rule), judged at the cpu scale's budget (102,400 decisions) and at
the sweep's end; the chosen batch is the cheapest (least training time) at which every
seed is stable at both.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parents[1]
ROOT = REPO / "results" / "bench" / "ppo_batch_sweep"
CSV = REPO / "results" / "bench" / "ppo_cpu_batch_sweep.csv"
EXPERIMENT, SCALE = "ppo_2c_pd5", "cpu"
ENV_STEPS = 409_600
"""Four times the cpu scale's budget: a collapse that comes later than 102,400 decisions
(the cpu3 scale trains 2.56M) shows within it."""
NUM_EVALS = 21
"""An evaluation every 20,480 decisions: a whole number of iterations for every variant, and
the cpu budget is the fifth."""
SEEDS = (0, 1, 2)
CPU_BUDGET = 102_400
TOLERANCE = 0.2
HARD_RESET_DECISIONS = 1920

VARIANTS: dict[str, dict[str, int]] = {
    # name: num_envs, unroll_length, num_minibatches, num_epochs
    "e256_u40_m4_x4": dict(num_envs=256, unroll_length=40, num_minibatches=4, num_epochs=4),
    "e64_u40_m4_x2": dict(num_envs=64, unroll_length=40, num_minibatches=4, num_epochs=2),
    "e256_u40_m4_x2": dict(num_envs=256, unroll_length=40, num_minibatches=4, num_epochs=2),
    "e64_u40_m4_x1": dict(num_envs=64, unroll_length=40, num_minibatches=4, num_epochs=1),
    "e256_u40_m4_x1": dict(num_envs=256, unroll_length=40, num_minibatches=4, num_epochs=1),
}
BASELINE = dict(num_envs=64, unroll_length=40, num_minibatches=4, num_epochs=8)
"""BASELINE is the cpu scale's batch before issue 31 (BuilderBench: 2048 x 160, 32 minibatches,
8 epochs); its row is read from the committed cpu runs of ppo_2c_pd5 (102,400 decisions)."""


def sets(variant: str) -> list[str]:
    v = VARIANTS[variant]
    fields = dict(v, env_steps=ENV_STEPS, num_evals=NUM_EVALS,
                  hard_reset_interval=max(1, round(HARD_RESET_DECISIONS / v["unroll_length"])))
    return [item for k, val in fields.items() for item in ("--set", f"{k}={val}")]


def folder(variant: str, seed: int) -> Path:
    return ROOT / variant / f"seed{seed}"


def complete(path: Path) -> bool:
    try:
        return json.loads((path / "run.json").read_text()).get("status") == "complete"
    except (OSError, ValueError):
        return False


def run(source: Path, variants: list[str], seeds: list[int]) -> None:
    """Seed by seed over the variants: a variant whose first seed collapses is out early."""
    env = {**os.environ, "PYTHONPATH": str(source / "src"),
           "REPRO_JAX_CACHE": str(REPO / ".jax_cache" / SCALE)}
    for seed in seeds:
        for variant in variants:
            out = folder(variant, seed)
            if complete(out):
                continue
            cmd = ["nice", "-n", "5", sys.executable, "-m", "repro", "train", "--experiment",
                   EXPERIMENT, "--scale", SCALE, "--seed", str(seed), "--out", str(out),
                   "--quiet", *sets(variant)]
            print(f"[{time.strftime('%H:%M:%S')}] {' '.join(cmd)}", flush=True)
            done = subprocess.run(cmd, cwd=source, env=env)
            (out / "policy.msgpack").unlink(missing_ok=True)
            print(f"[{time.strftime('%H:%M:%S')}] {variant} seed {seed} exited {done.returncode}",
                  flush=True)


def _within(series: pd.Series) -> tuple[float, float, bool]:
    peak, last = float(series.max()), float(series.iloc[-1])
    return peak, last, last >= (1 - TOLERANCE) * peak


def rows() -> pd.DataFrame:
    out = []
    committed = REPO / "results" / SCALE / "runs" / EXPERIMENT
    for variant, v in [("baseline_e64_u40_m4_x8", BASELINE), *VARIANTS.items()]:
        for seed in SEEDS:
            path = committed / f"seed{seed}" if variant.startswith("baseline") else folder(variant, seed)
            if not complete(path):
                continue
            record = json.loads((path / "run.json").read_text())
            m = pd.read_csv(path / "metrics.csv")
            row = dict(variant=variant, seed=seed, **v,
                       decisions_per_update=v["num_envs"] * v["unroll_length"] // v["num_minibatches"],
                       updates_per_iteration=v["num_minibatches"] * v["num_epochs"],
                       train_s=round(record["train_s"], 1), wall_s=round(record["wall_s"], 1),
                       device=f"{record['device']['platform']} ({record['device']['host']})",
                       commit=record["git"]["commit"][:12])
            for tag, cut in (("cpu", m[m.env_steps <= CPU_BUDGET]), ("end", m)):
                for metric in ("reward", "easy_success"):
                    peak, last, ok = _within(cut[metric])
                    row[f"{metric}_peak_{tag}"], row[f"{metric}_last_{tag}"] = round(peak, 3), round(last, 3)
                    row[f"{metric}_stable_{tag}"] = ok
            row["max_approx_kl"] = round(float(m["approx_kl"].max()), 3)
            row["last_entropy"] = round(float(m["entropy"].iloc[-1]), 3)
            row["stable"] = all(row[f"{k}_stable_{t}"] for k in ("reward", "easy_success")
                                for t in ("cpu", "end"))
            out.append(row)
    return pd.DataFrame(out)


def summarize() -> None:
    table = rows()
    if table.empty:
        raise SystemExit(f"no complete sweep runs under {ROOT}")
    table.to_csv(CSV, index=False)
    per = table.groupby("variant", sort=False).agg(
        seeds=("seed", "count"), stable=("stable", "all"), train_s=("train_s", "mean"),
        reward_last=("reward_last_end", "mean"), easy_last=("easy_success_last_end", "mean"),
        easy_peak=("easy_success_peak_end", "mean"), max_kl=("max_approx_kl", "max"))
    print(per.round(3).to_markdown())
    print(f"wrote {CSV.relative_to(REPO)}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--source", required=True, type=Path)
    r.add_argument("--seeds", default="0,1,2", help="comma-separated seeds (default 0,1,2)")
    r.add_argument("variants", nargs="*", help=f"default all: {', '.join(VARIANTS)}")
    sub.add_parser("summarize")
    args = parser.parse_args()
    if args.cmd == "run":
        unknown = sorted(set(args.variants) - set(VARIANTS))
        if unknown:
            parser.error(f"unknown variant(s) {', '.join(unknown)}; allowed: {', '.join(VARIANTS)}")
        run(args.source.resolve(), args.variants or list(VARIANTS),
            [int(x) for x in args.seeds.split(",")])
    else:
        summarize()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
