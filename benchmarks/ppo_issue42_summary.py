"""Issue 42's summary CSVs, from run folders only (no number typed by hand): one row per
PPO run, with what the issue asks of each (approx_kl at every evaluation, the first
iteration's clip fraction, the peak rule) and the diagnostics that explain it.

    python benchmarks/ppo_issue42_summary.py                 # all three tables
    python benchmarks/ppo_issue42_summary.py --only sweep    # results/bench/ppo_cpu3_sweep.csv
    python benchmarks/ppo_issue42_summary.py table --write docs/cpu.md   # its ppo-cpu3-sweep block

Tables: results/bench/ppo_kl_anatomy.csv (cpu ppo_1c_pd5 seed 2 and ppo_2c_pd1 seed 1
under the authors' update order and unclipped input, each change alone and both: today's
defaults), results/bench/ppo_cpu_rerun.csv (the committed cpu PPO arms, rerun with today's
defaults, beside the runs they replaced, now in results/bench/ppo_cpu_before42), results/bench/ppo_cpu3_sweep.csv
(the cpu3 sweep beside the committed cpu3 arm), results/bench/ppo_cap_check.csv (issue 31's
cpu batch of 1,280 gradient steps, which collapsed, with today's defaults beside its
issue-31 runs). Folders that are not complete are skipped
and listed on stderr.
"""

from __future__ import annotations

import argparse
import csv
import glob
import math
import re
import sys
from pathlib import Path

from paper_checks.stats import seed_final
from repro import generated
from repro.registry.experiments import holds_peak
from repro.runs import done_rule

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "results/bench"
BEFORE = BENCH / "ppo_cpu_before42"
"""The cpu PPO runs committed before issue 42 (numeric faults), moved here when their reruns
at today's defaults became the cpu scale's runs (results/cpu/runs/ppo_*)."""

TABLES = {
    "anatomy": (BENCH / "ppo_kl_anatomy.csv",
                [BENCH / "ppo_kl_anatomy" / "*", BEFORE / "ppo_1c_pd5/seed2", BEFORE / "ppo_2c_pd1/seed1"]),
    "rerun": (BENCH / "ppo_cpu_rerun.csv",
              [BEFORE / "*/seed*", ROOT / "results/cpu/runs/ppo_*/seed*"]),
    "cap": (BENCH / "ppo_cap_check.csv",
            [BENCH / "ppo_cap_check/*", BENCH / "ppo_batch_sweep/baseline_e64_u40_m4_x8/seed*"]),
    "sweep": (BENCH / "ppo_cpu3_sweep.csv",
              [BENCH / "ppo_cpu3_sweep/*", BEFORE / "cpu3/ppo_3c_pd5/seed*",
               ROOT / "results/cpu3/runs/ppo_3c_pd5/seed*"]),
}
SWEEP_BLOCK = generated.Block("ppo-cpu3-sweep")


def _values(metrics, column):
    return [r[column] for r in metrics.rows if r.get(column) is not None] if column in metrics.columns else []


def _max(values):
    finite = [v for v in values if math.isfinite(v)]
    return max(finite) if finite else None


def variant_of(name: str) -> str:
    """The configuration a bench run folder belongs to: a configuration's further seeds sit
    beside its first as <configuration>_seed<k>."""
    return re.sub(r"_seed\d+$", "", name)


def row_of(folder: Path) -> dict | None:
    status = done_rule.inspect_run(folder)
    if not status.done:
        print(f"skipped: {status.describe()}", file=sys.stderr)
        return None
    record, metrics = status.record, status.metrics
    agent = record["config"]["agent"]
    overrides = record["config"].get("overrides") or {}
    trained = metrics.rows[1:]
    reward = [r["reward"] for r in metrics.rows]
    easy = [r["easy_success"] for r in metrics.rows]
    steps = [r["env_steps"] for r in metrics.rows]
    kl = _values(metrics, "approx_kl")
    first = trained[0]
    variant = variant_of(folder.name) if folder.is_relative_to(BENCH) else "committed"
    if folder.is_relative_to(BEFORE):
        variant = "before_issue42"
    elif folder.is_relative_to(BENCH / "ppo_batch_sweep"):
        variant = f"issue31_{folder.parent.name}"
    return {
        "variant": variant, "folder": str(folder.relative_to(ROOT)),
        "experiment": record["experiment"], "scale": record["scale"], "seed": record["seed"],
        "overrides": " ".join(f"{k}={v}" for k, v in overrides.items()),
        "loss_normalizer": agent.get("loss_normalizer", "updated (before issue 42)"),
        "input_clip": ("none" if agent["input_clip"] is None else agent["input_clip"])
        if "input_clip" in agent else "none (before issue 42)",
        "backend": agent.get("task", agent).get("backend"), "num_envs": agent["num_envs"],
        "unroll_length": agent["unroll_length"], "num_minibatches": agent["num_minibatches"],
        "num_epochs": agent["num_epochs"], "learning_rate": agent["learning_rate"],
        "gradient_steps": agent["num_minibatches"] * agent["num_epochs"]
        * math.ceil(agent["env_steps"] / (agent["num_envs"] * agent["unroll_length"])),
        "decisions": metrics.rows[-1]["env_steps"],
        "reward_untrained": reward[0], "reward_peak": max(reward), "reward_last": reward[-1],
        "holds_peak_reward": holds_peak(reward[-1], max(reward)),
        "easy_success_peak": max(easy), "easy_success_last": easy[-1],
        # the final window the claims average (paper_checks.stats.final_window)
        "reward_final": seed_final(steps, reward), "easy_success_final": seed_final(steps, easy),
        "max_approx_kl": _max(kl), "evals_kl_over_10": sum(1 for v in kl if not v <= 10),
        "first_clip_fraction": first.get("clip_fraction"),
        "first_start_clip_fraction": first.get("start_clip_fraction"),
        "max_start_approx_kl": _max(_values(metrics, "start_approx_kl")),
        "max_abs_input": _max(_values(metrics, "max_abs_input")),
        "numeric_fault_updates": sum(_values(metrics, "numeric_fault")) if "numeric_fault" in metrics.columns else None,
        "diverged": status.diverged.describe() if status.diverged else "",
        "value_loss_first": first.get("value_loss"), "value_loss_last": trained[-1].get("value_loss"),
        "entropy_first": first.get("entropy"), "entropy_last": trained[-1].get("entropy"),
        "last_clip_fraction": trained[-1].get("clip_fraction"),
        "last_approx_kl": trained[-1].get("approx_kl"),
        "train_s": record.get("train_s"), "wall_s": record.get("wall_s"),
        "commit": record["code"]["commit"][:12], "device": record["device"].get("device_kind"),
        "host": record["device"].get("host"),
    }


def sweep_table(path: Path = TABLES["sweep"][0]) -> str:
    """docs/cpu.md's ppo-cpu3-sweep block: one row per configuration of the cpu3 sweep and
    per cpu3 arm (the mean over its seeds), from the sweep CSV."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(r["variant"], []).append(r)
    names = {"committed": "cpu3 arm today", "before_issue42": "cpu3 arm before (authors' order, unclipped)"}

    def mean(rs, key):
        return sum(float(r[key]) for r in rs) / len(rs)

    lines = ["PPO, 3 cubes PD-5, 2.56M decisions, cpu3 networks (native MuJoCo, 2-core VM); a sweep "
             "configuration is run at today's defaults on seed 0 (the best also on seeds 1-4), an "
             "arm over its 5 seeds; each row is the mean over its seeds. "
             "'final': the mean of the final window the claims average; 'holds': every seed's last "
             f"reward within 20% of its peak. Source: {path.relative_to(ROOT)} "
             "(`python benchmarks/ppo_issue42_summary.py --only sweep`).", "",
             "| configuration | envs x unroll | minibatches x epochs | learning rate | gradient steps "
             "| seeds | reward untrained / peak / final | holds | easy success peak / final "
             "| max approx_kl |",
             "|---|---|---|---:|---:|---:|---|---|---|---:|"]
    for variant, rs in groups.items():
        first = rs[0]
        holds = all(r["holds_peak_reward"] == "True" for r in rs)
        lines.append(
            f"| {names.get(variant, variant)} | {first['num_envs']} x {first['unroll_length']} | "
            f"{first['num_minibatches']} x {first['num_epochs']} | {float(first['learning_rate']):g} | "
            f"{first['gradient_steps']} | {len(rs)} | {mean(rs, 'reward_untrained'):.0f} / "
            f"{mean(rs, 'reward_peak'):.0f} / {mean(rs, 'reward_final'):.0f} | {'yes' if holds else 'no'} | "
            f"{mean(rs, 'easy_success_peak'):.3f} / {mean(rs, 'easy_success_final'):.3f} | "
            f"{max(float(r['max_approx_kl']) for r in rs):.3g} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["table"]:
        return generated.main(SWEEP_BLOCK, lambda _root: sweep_table(),
                              "python benchmarks/ppo_issue42_summary.py table",
                              sweep_table.__doc__.split("\n")[0], None, argv[1:])
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--only", choices=list(TABLES), action="append")
    args = parser.parse_args(argv)
    for name in args.only or list(TABLES):
        out, patterns = TABLES[name]
        folders = []
        for pattern in patterns:
            folders += sorted(Path(p) for p in glob.glob(str(pattern)) if Path(p).is_dir())
        rows = [r for r in (row_of(f) for f in folders) if r is not None]
        if not rows:
            print(f"{out}: no complete runs", file=sys.stderr)
            continue
        with open(out, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
        print(f"wrote {out.relative_to(ROOT)} ({len(rows)} runs)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
