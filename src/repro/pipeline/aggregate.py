"""Runs -> per-figure CSV: mean and standard deviation over seeds, in long format.

The inputs are run folders (`repro.runs.done_rule`: `results/<scale>/runs/<experiment>/seed<k>/`, or
their metrics.csv); only **complete** runs are read, and anything else is an error naming
the folder and the reason, as are a run given twice and runs of several scales. A figure's
CSV, `results/<scale>/figN.csv`, has one row per (experiment, env_steps, metric) with the
columns `COLUMNS`:

- `mean`, `std`: over seeds; `std` is the sample standard deviation (ddof = 1) and is
  empty where fewer than 2 seeds have a value (one seed has no spread to show: the
  figure draws no band there and says how many seeds it has);
- `n_seeds`: the seeds with a value at that point, so a metric an agent does not log (PPO
  has no `critic_accuracy`) has no rows rather than empty ones;
- `diverged`: the seeds (space-separated) that had diverged by that point: from the first
  evaluation with a non-finite value in any column (`repro.runs.formats.divergence`) the seed is
  named in every metric's rows, and its non-finite values carry its last finite ones
  (docs/statistics.md, "Diverged seeds": `repro.runs.formats.carry_forward`). A seed with a
  **numeric fault** (`repro.runs.done_rule.numeric_fault`: a PPO update whose approx_kl or
  losses were non-finite or far outside PPO's range) is diverged from that evaluation on
  too, and there *every* metric carries its last value from before the fault (a faulty
  update's policy is not averaged in, even where its numbers are finite:
  `repro.runs.done_rule.RunStatus.carried_metrics`, which paper_checks reads too).
  Each such seed is also named in the log.

    python -m repro.pipeline.aggregate --figure fig6 --scale smoke --out results/smoke/fig6.csv \
        results/smoke/runs/*/seed*
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import pandas as pd

from repro import contracts
from repro.runs import done_rule, formats
from repro.runs.folder import RunFolder
from repro.atomic import atomic_write_text
from repro.registry.experiments import ALL_FIGURES, experiments_for

COLUMNS = list(contracts.FIGURE_COLUMNS)
"""Columns of a figure CSV (the contract with plots and paper_checks), as pandas wants them."""
PER_SEED_COLUMNS = list(contracts.PER_SEED_COLUMNS)


def load_runs(paths, scale: str | None = None) -> tuple[pd.DataFrame, list[str]]:
    """Per-seed long table (PER_SEED_COLUMNS) of complete run folders, with the divergence
    rule applied, and one note per diverged seed.

    `paths` are run folders or their metrics.csv. A folder that is not complete, a run
    given twice, or a run of another scale than `scale` (or than the first run) raises a
    repro.runs.formats.RunError naming the folder."""
    frames, notes, seen, scales = [], [], {}, set()
    for path in paths:
        folder = contracts.folder_of(path)
        status = RunFolder(folder).inspect()
        if not status.done:
            raise formats.RunError(f"not a complete run: {status.describe()}")
        found, _ = formats.record_identity(status.record)
        key = (found.experiment, found.seed)
        if key in seen:
            raise formats.RunError(f"{found} is given twice ({seen[key]} and {folder}): "
                                "each seed counts once")
        seen[key] = folder
        scales.add(found.scale)
        if scale is not None and found.scale != scale:
            raise formats.RunError(f"{folder}: a run of scale {found.scale}, not {scale}")
        if len(scales) > 1:
            raise formats.RunError(f"runs of several scales ({', '.join(sorted(scales))}) in one figure")
        metrics, carried = status.carried_metrics()
        if isinstance(status.diverged, done_rule.NumericFault):
            notes.append(f"{found.experiment} seed {found.seed} {status.diverged.describe()}: "
                         "from there every metric carries its last value before the fault")
        elif status.diverged:
            notes.append(f"{found.experiment} seed {found.seed} {status.diverged.describe()}: "
                         "its later non-finite values carry its last finite ones")
        steps = [row["env_steps"] for row in metrics.rows]
        for metric in metrics.columns:
            if metric == "env_steps":
                continue
            flags = carried.get(metric, [False] * len(steps))
            if status.diverged:  # the seed is diverged in every metric, whichever column holds it
                flags = [f or step >= status.diverged.env_steps for f, step in zip(flags, steps)]
            values = [row[metric] for row in metrics.rows]
            keep = [i for i, v in enumerate(values) if v is not None]
            if not keep:
                continue
            frames.append(pd.DataFrame({
                "experiment": found.experiment, "seed": found.seed,
                "env_steps": np.asarray([steps[i] for i in keep], dtype=np.int64),
                "metric": metric, "value": [float(values[i]) for i in keep],
                "carried": [flags[i] for i in keep],
            }))
    if not frames:
        return pd.DataFrame(columns=PER_SEED_COLUMNS), notes
    return pd.concat(frames, ignore_index=True)[PER_SEED_COLUMNS], notes


def _seed_list(group: pd.DataFrame) -> str:
    return " ".join(str(s) for s in sorted(group.loc[group["carried"], "seed"]))


def aggregate(per_seed: pd.DataFrame, order: list[str] | None = None) -> pd.DataFrame:
    """Mean, std (ddof 1; empty for one seed), seed count and diverged seeds per
    (experiment, env_steps, metric)."""
    if per_seed.empty:
        return pd.DataFrame(columns=COLUMNS)
    keys = ["experiment", "env_steps", "metric"]
    grouped = per_seed.groupby(keys, sort=False)
    out = grouped["value"].agg(mean="mean", std="std", n_seeds="count").reset_index()
    diverged = grouped[["seed", "carried"]].apply(_seed_list).rename("diverged").reset_index()
    out = out.merge(diverged, on=keys, how="left")
    out.loc[out["n_seeds"] < 2, "std"] = np.nan
    order = order or list(dict.fromkeys(out["experiment"]))
    out["experiment"] = pd.Categorical(out["experiment"], categories=order, ordered=True)
    out = out.sort_values(["experiment", "metric", "env_steps"]).reset_index(drop=True)
    out["experiment"] = out["experiment"].astype(str)
    return out[COLUMNS]


def figure_table(figure: str, paths, scale: str | None = None) -> pd.DataFrame:
    """The figure CSV of `figure` from run folders (runs of other experiments are ignored)."""
    return figure_table_and_notes(figure, paths, scale)[0]


def figure_table_and_notes(figure: str, paths, scale: str | None = None) -> tuple[pd.DataFrame, list[str]]:
    experiments = experiments_for(figure)
    per_seed, notes = load_runs(paths, scale)
    per_seed = per_seed[per_seed["experiment"].isin(experiments)]
    notes = [n for n in notes if n.split(" ", 1)[0] in experiments]
    return aggregate(per_seed, order=experiments), notes


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m repro.pipeline.aggregate", description=__doc__.split("\n")[0])
    parser.add_argument("--figure", required=True, choices=[f for f in ALL_FIGURES if f != "fig2"])
    parser.add_argument("--scale", help="the scale every run must have (default: the runs' own)")
    parser.add_argument("--out", required=True, help="figure CSV to write")
    parser.add_argument("runs", nargs="*", help="run folders (or their metrics.csv) of complete runs")
    args = parser.parse_args(argv)

    try:
        table, notes = figure_table_and_notes(args.figure, args.runs, args.scale)
    except formats.RunError as err:
        parser.exit(2, f"{parser.prog}: error: {err}\n")
    atomic_write_text(args.out, table.to_csv(index=False))
    found = sorted(set(table["experiment"]))
    lacking = [e for e in experiments_for(args.figure) if e not in found]
    print(f"{args.out}: {len(args.runs)} runs of {len(found)} experiments, {len(table)} rows",
          file=sys.stderr)
    for note in notes:
        print(f"{args.figure}: DIVERGED {note}", file=sys.stderr)
    if lacking:
        print(f"{args.figure}: no runs yet for {', '.join(lacking)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
