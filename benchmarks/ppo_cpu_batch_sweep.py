"""PPO's batch on a CPU (issue 31): which rollout and minibatch sizes keep PPO from
collapsing, measured at 2 cubes PD-5 with the cpu scale's networks and native MuJoCo.

    python benchmarks/ppo_cpu_batch_sweep.py run --source /tmp/train-tree [--seeds 0,1,2] [VARIANT ...]
    python benchmarks/ppo_cpu_batch_sweep.py summarize                     # print the table
    python benchmarks/ppo_cpu_batch_sweep.py summarize --write docs/cpu.md  # + the CSV, the page's block
    python benchmarks/ppo_cpu_batch_sweep.py summarize --check docs/cpu.md  # exit 1 when stale

A variant changes only what a CPU scale may change (envs, unroll length, minibatches,
epochs; never a loss or a coefficient); the hard-reset interval follows the unroll length so
every variant keeps the authors' 1,920 decisions per environment between hard resets. Each
(variant, seed) is one `repro train --set ...` run folder under
results/bench/ppo_batch_sweep/<variant>/seed<k>/ (its run.json names commit, config and
device; the policy file is not kept). `summarize` reads their metrics.csv (and, for the
old batch, the cpu scale's ppo_2c_pd5 runs of that batch), writes results/bench/ppo_cpu_batch_sweep.csv
(one row per run) and docs/cpu.md's `ppo-sweep` block (one row per variant). A seed is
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

from repro import generated
from repro.agents.agent_config import hard_reset_iterations, reference_hard_reset_decisions
from repro.agents.ppo.config import PPOConfig
from repro.registry.experiments import PEAK_TOLERANCE, holds_peak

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

VARIANTS: dict[str, dict[str, int]] = {
    # name: num_envs, unroll_length, num_minibatches, num_epochs
    "e256_u40_m4_x4": dict(num_envs=256, unroll_length=40, num_minibatches=4, num_epochs=4),
    "e64_u40_m4_x2": dict(num_envs=64, unroll_length=40, num_minibatches=4, num_epochs=2),
    "e256_u40_m4_x2": dict(num_envs=256, unroll_length=40, num_minibatches=4, num_epochs=2),
    "e64_u40_m4_x1": dict(num_envs=64, unroll_length=40, num_minibatches=4, num_epochs=1),
    "e256_u40_m4_x1": dict(num_envs=256, unroll_length=40, num_minibatches=4, num_epochs=1),
    # BuilderBench's minibatch size (10,240 transitions)
    "e1024_u40_m4_x2": dict(num_envs=1024, unroll_length=40, num_minibatches=4, num_epochs=2),
    "e1024_u40_m4_x8": dict(num_envs=1024, unroll_length=40, num_minibatches=4, num_epochs=8),
}
BASELINE = dict(num_envs=64, unroll_length=40, num_minibatches=4, num_epochs=8)
BASELINE_NAME = "baseline_e64_u40_m4_x8"
"""BASELINE is the cpu scale's batch before issue 31 (BuilderBench: 2048 x 160, 32 minibatches,
8 epochs); its folders under ROOT are the cpu scale's ppo_2c_pd5 runs of that batch (102,400
decisions, one vmapped group of 3 seeds, commit 625bf31), copied there when the cpu scale's
PPO runs were retrained with the new batch."""


def sets(variant: str) -> list[str]:
    v = VARIANTS[variant]
    # at most one evaluation per iteration (1024 envs: 40,960 decisions, 11 evaluations)
    chunks = min(NUM_EVALS - 1, ENV_STEPS // (v["num_envs"] * v["unroll_length"]))
    fields = dict(v, env_steps=ENV_STEPS, num_evals=chunks + 1,
                  hard_reset_interval=hard_reset_iterations(
                      reference_hard_reset_decisions(PPOConfig.num_envs, PPOConfig.unroll_length),
                      v["unroll_length"]))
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
    return peak, last, holds_peak(last, peak)


def rows() -> pd.DataFrame:
    out = []
    for variant, v in [(BASELINE_NAME, BASELINE), *VARIANTS.items()]:
        for seed in SEEDS:
            path = folder(variant, seed)
            if not complete(path):
                continue
            record = json.loads((path / "run.json").read_text())
            m = pd.read_csv(path / "metrics.csv")
            row = dict(variant=variant, seed=seed, **v, decisions=int(m.env_steps.iloc[-1]),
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


BLOCK = generated.Block("ppo-sweep")


def table(frame: pd.DataFrame) -> str:
    """The ppo-sweep block: one row per variant, means over its seeds."""
    if frame.empty:
        return f"No complete sweep run under {ROOT.relative_to(REPO)} yet."
    lines = [f"PPO, 2 cubes PD-5, cpu networks; per variant the mean over its seeds; 'stable': "
             f"every seed's last reward and easy success within {PEAK_TOLERANCE:.0%} of its peak, at "
             f"{CPU_BUDGET:,} decisions (the cpu budget) and at the run's end. The baseline row "
             "is the cpu scale's batch before issue 31: its committed runs (102,400 decisions, "
             "one vmapped group of 3 seeds, so its train time is the group's). Source: "
             f"{CSV.relative_to(REPO)}.", "",
             "| variant | envs x unroll | minibatches x epochs | updates per iteration | seeds "
             "| decisions | updates in all | peak easy success | last easy success | "
             "last / peak reward | stable at 102k | stable at end | train time | device |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---|---|---:|---|"]
    for variant, rows in frame.groupby("variant", sort=False):
        first = rows.iloc[0]
        decisions = int(rows["decisions"].max())
        updates = decisions // (first.num_envs * first.unroll_length) * first.updates_per_iteration
        ratio = (rows["reward_last_end"] / rows["reward_peak_end"]).mean()
        stable_cpu = all(rows.reward_stable_cpu & rows.easy_success_stable_cpu)
        lines.append(
            f"| {variant} | {first.num_envs} x {first.unroll_length} | {first.num_minibatches} x "
            f"{first.num_epochs} | {first.updates_per_iteration} | {len(rows)} | {decisions:,} | "
            f"{updates:,} | {rows.easy_success_peak_end.mean():.2f} | "
            f"{rows.easy_success_last_end.mean():.2f} | {ratio:.2f} | "
            f"{'yes' if stable_cpu else 'no'} | {'yes' if rows.stable.all() else 'no'} | "
            f"{rows.train_s.mean() / 60:.1f} min | {first.device} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["summarize"]:
        frame = rows()
        if "--check" not in argv[1:]:
            frame.to_csv(CSV, index=False)
        return generated.main(BLOCK, lambda _root: table(frame),
                              "python benchmarks/ppo_cpu_batch_sweep.py summarize",
                              __doc__.splitlines()[0], None, argv[1:])
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--source", required=True, type=Path)
    r.add_argument("--seeds", default="0,1,2", help="comma-separated seeds (default 0,1,2)")
    r.add_argument("variants", nargs="*", help=f"default all: {', '.join(VARIANTS)}")
    sub.add_parser("summarize", help="the table (--check FILE / --write FILE: docs/cpu.md's block)")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.variants) - set(VARIANTS))
    if unknown:
        parser.error(f"unknown variant(s) {', '.join(unknown)}; allowed: {', '.join(VARIANTS)}")
    run(args.source.resolve(), args.variants or list(VARIANTS), [int(x) for x in args.seeds.split(",")])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
