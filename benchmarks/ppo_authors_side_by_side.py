"""Issue 42: the authors' PPO-PD beside ours at the cpu scale's `ppo_2c_pd5` settings, per
iteration (approx_kl, clip fraction, value loss, entropy, evaluation reward), from CSVs the
runs wrote (no number typed by hand).

    python benchmarks/ppo_authors_side_by_side.py                      # CSV + plain table
    python benchmarks/ppo_authors_side_by_side.py --markdown           # the docs' table
    python benchmarks/ppo_authors_side_by_side.py --authors-csv PATH   # another authors' CSV

Inputs:
- the authors' per-iteration CSV (default
  results/bench/ppo_authors_side_by_side/authors_ppo_pd_seed0/per_iteration.csv), written by
  their `ppo_pd.py` rebuilt locally from the mirror with logging added (that folder's README.md
  is the provenance; their code is not in this repository). Its `value_loss` is their value
  error's mean square, unscaled (their logged `v_loss` is 0.25 of it), as ours;
- our run folders: results/bench/ppo_authors_side_by_side/ours_authors_settings_seed0 (the
  authors' order: loss_normalizer=updated, input_clip=none) and the committed cpu run
  results/cpu/runs/ppo_2c_pd5/seed0 (today's defaults: rollout, clip 10). Our metrics.csv
  has one row per evaluation; the row at env_steps = k x 12,800 is iteration k's training
  metrics and the evaluation after it (the row at 0 is the untrained policy's evaluation).

Writes results/bench/ppo_authors_side_by_side.csv: one row per (implementation, settings,
iteration).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from repro.runs import done_rule

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "results/bench"
FOLDER = BENCH / "ppo_authors_side_by_side"
OUT = BENCH / "ppo_authors_side_by_side.csv"
AUTHORS_CSV = FOLDER / "authors_ppo_pd_seed0" / "per_iteration.csv"
MIRROR_REPO = "Okyumi/builderbench-stablecrl-dcc"
MIRROR_COMMIT = "9b18a4df13e9615e518178ad2dc4b2f63ead8a76"
"""The stored version of the mirror's `ppo_pd.py` that was rebuilt (its README lists the other
files and their versions)."""
DEVICE = "cpu: 2-core VM"
OURS = (
    ("ours", "authors' order (updated, no clip)", FOLDER / "ours_authors_settings_seed0"),
    ("ours", "today's defaults (rollout, clip 10)", ROOT / "results/cpu/runs/ppo_2c_pd5/seed0"),
)
THEIRS_SETTINGS = "authors' ppo_pd.py"
METRICS = ("approx_kl", "clip_fraction", "start_approx_kl", "start_clip_fraction",
           "value_loss", "entropy", "reward")
COLUMNS = ("implementation", "settings", "iteration", "env_steps", *METRICS,
           "source", "source_commit", "device")


def _float(text):
    return None if text is None or text == "" else float(text)


def authors_rows(path: Path) -> list[dict]:
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            rows.append({
                "implementation": "authors",
                "settings": THEIRS_SETTINGS,
                "iteration": int(r["iteration"]),
                "env_steps": int(float(r["env_steps"])),
                **{m: _float(r.get(m)) for m in METRICS if m != "reward"},
                "reward": _float(r.get("eval_reward")),
                "source": f"{MIRROR_REPO} ppo_pd.py (rebuilt locally, logging added): "
                          f"{path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}",
                "source_commit": MIRROR_COMMIT,
                "device": DEVICE,
            })
    return rows


def our_rows(implementation: str, settings: str, folder: Path) -> list[dict]:
    status = done_rule.inspect_run(folder)  # the package's reading of a run folder
    if not status.done:
        sys.exit(f"not a complete run: {status.describe()}")
    agent = status.record["config"]["agent"]
    per_iteration = agent["num_envs"] * agent["unroll_length"]
    rows = []
    for r in status.metrics.rows:
        steps = int(r["env_steps"])
        if steps == 0:
            continue  # the untrained policy's evaluation: no update yet
        if steps % per_iteration:
            sys.exit(f"{folder}: env_steps {steps} is not a whole iteration of {per_iteration}")
        rows.append({
            "implementation": implementation,
            "settings": settings,
            "iteration": steps // per_iteration,
            "env_steps": steps,
            **{m: r.get(m) for m in METRICS},
            "source": str(folder.relative_to(ROOT)),
            "source_commit": status.record["code"]["commit"],
            "device": DEVICE,
        })
    return rows


def _fmt(value) -> str:
    if value is None:
        return "-"
    if value == 0:
        return "0"
    magnitude = abs(value)
    if magnitude >= 1e4 or magnitude < 1e-3:
        return f"{value:.2g}"
    if magnitude >= 100:
        return f"{value:.0f}"
    return f"{value:.3g}"


def markdown(rows: list[dict]) -> str:
    """Per iteration: theirs / ours at the authors' order / ours at today's defaults ("-": that
    run has no such iteration, e.g. the authors' run stopped early)."""
    keys = [("authors", THEIRS_SETTINGS), *((i, s) for i, s, _ in OURS)]
    by = {(r["implementation"], r["settings"], r["iteration"]): r for r in rows}
    iterations = sorted({r["iteration"] for r in rows})
    shown = ("approx_kl", "clip_fraction", "start_clip_fraction", "value_loss", "entropy", "reward")
    names = ("approx_kl", "clip fraction", "first-minibatch clip fraction", "value loss", "entropy",
             "eval reward")
    lines = ["| iteration | " + " | ".join(names) + " |", "| --- |" + " --- |" * len(shown)]
    for it in iterations:
        cells = []
        for m in shown:
            cells.append(" / ".join(_fmt(by.get((i, s, it), {}).get(m)) for i, s in keys))
        lines.append(f"| {it} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--authors-csv", type=Path, default=AUTHORS_CSV)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--markdown", action="store_true", help="print the docs' markdown table")
    args = parser.parse_args(argv)

    rows = authors_rows(args.authors_csv.resolve())
    for implementation, settings, folder in OURS:
        rows.extend(our_rows(implementation, settings, folder))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS, lineterminator="\n")
        writer.writeheader()
        for r in rows:
            writer.writerow({k: ("" if r.get(k) is None else r[k]) for k in COLUMNS})
    if args.markdown:
        print(markdown(rows))
        return
    print(f"{args.out.relative_to(ROOT) if args.out.is_relative_to(ROOT) else args.out}")
    header = ("implementation", "settings", "iteration", *METRICS)
    print("  ".join(f"{h:>14}" for h in header))
    for r in rows:
        print("  ".join(f"{(_fmt(r[h]) if h in METRICS else str(r[h]))[:14]:>14}" for h in header))


if __name__ == "__main__":
    main()
