"""Runs -> per-figure CSV: mean and standard deviation over seeds, in long format.

A run folder is `results/<scale>/runs/<experiment>/seed<k>/` with the `metrics.csv` that
`python -m repro train` writes (one row per evaluation). A figure's CSV,
`results/<scale>/figN.csv`, has one row per (experiment, env_steps, metric) with the
columns `experiment, env_steps, metric, mean, std, n_seeds`: `std` is the sample standard
deviation over seeds (ddof = 1; 0 where a point has a single seed) and `n_seeds` counts
the seeds with a finite value at that point, so a metric that an agent does not log
(PPO has no `critic_accuracy`) has no rows rather than empty ones.

The path helpers here are what the Snakemake rules call to plan the training jobs of a
figure and to find the runs that are already done.

    python -m repro.aggregate --figure fig6 --out results/smoke/fig6.csv \
        results/smoke/runs/*/seed*/metrics.csv
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from repro.experiments import ALL_FIGURES, experiments_for, get_scale, seeds_for

COLUMNS = ["experiment", "env_steps", "metric", "mean", "std", "n_seeds"]
"""Columns of a figure CSV (the contract with plots and paper_checks)."""

RESULTS = "results"


# ---------------------------------------------------------------- run folders


def run_dir(scale: str, experiment: str, seed: int, root: str = RESULTS) -> str:
    """The run folder of one training job (the path is the contract)."""
    return f"{root}/{scale}/runs/{experiment}/seed{seed}"


def run_seeds(experiment: str, scale: str, seeds: int | None = None) -> list[int]:
    """Seeds of an experiment at a scale; `seeds` (the config knob) overrides the registry."""
    if seeds is None:
        return seeds_for(experiment, scale)
    if seeds < 1:
        raise ValueError(f"seeds must be >= 1 or None, got {seeds}")
    return list(range(seeds))


def planned_runs(figures, scale: str, seeds: int | None = None) -> list[tuple[str, int]]:
    """(experiment, seed) of every run the figures need, each once, in figure order."""
    get_scale(scale)
    runs: dict[tuple[str, int], None] = {}
    for figure in figures:
        for experiment in experiments_for(figure):
            for seed in run_seeds(experiment, scale, seeds):
                runs[(experiment, seed)] = None
    return list(runs)


def is_done(scale: str, experiment: str, seed: int, root: str = RESULTS) -> bool:
    """A run counts as done when its folder holds both metrics.csv and run.json."""
    folder = Path(run_dir(scale, experiment, seed, root))
    return (folder / "metrics.csv").is_file() and (folder / "run.json").is_file()


def run_files(figures, scale: str, seeds: int | None = None, *, name: str = "metrics.csv",
              present_only: bool = False, root: str = RESULTS) -> list[str]:
    """Paths of `name` in the run folders of the figures (only done runs if present_only)."""
    return [
        f"{run_dir(scale, e, s, root)}/{name}"
        for e, s in planned_runs(figures, scale, seeds)
        if not present_only or is_done(scale, e, s, root)
    ]


def missing_runs(figures, scale: str, seeds: int | None = None,
                 root: str = RESULTS) -> list[tuple[str, int]]:
    """Runs the figures need that are not done yet."""
    return [(e, s) for e, s in planned_runs(figures, scale, seeds)
            if not is_done(scale, e, s, root)]


def describe_missing(missing: list[tuple[str, int]]) -> str:
    """One line per experiment: `crl_4c_pd5 (seeds 0, 1)`."""
    by_experiment: dict[str, list[int]] = {}
    for experiment, seed in missing:
        by_experiment.setdefault(experiment, []).append(seed)
    return "\n".join(f"  {e} (seeds {', '.join(map(str, s))})" for e, s in by_experiment.items())


def parse_run_path(path: str | Path) -> tuple[str, int]:
    """(experiment, seed) from `.../runs/<experiment>/seed<k>/<file>`."""
    path = Path(path)
    seed_dir, experiment = path.parent.name, path.parent.parent.name
    if not seed_dir.startswith("seed") or not seed_dir[4:].isdigit():
        raise ValueError(f"{path}: expected .../runs/<experiment>/seed<k>/{path.name}")
    return experiment, int(seed_dir[4:])


# ---------------------------------------------------------------- aggregation


def load_runs(paths) -> pd.DataFrame:
    """Per-seed long table (experiment, seed, env_steps, metric, value) of metrics.csv files."""
    frames = []
    for path in paths:
        experiment, seed = parse_run_path(path)
        table = pd.read_csv(path)
        if "env_steps" not in table.columns:
            raise ValueError(f"{path}: no env_steps column (columns: {list(table.columns)})")
        values = table.drop(columns="env_steps").apply(pd.to_numeric, errors="coerce")
        values = values.dropna(axis=1, how="all")
        values["env_steps"] = table["env_steps"].astype(np.int64)
        long = values.melt(id_vars="env_steps", var_name="metric", value_name="value")
        long.insert(0, "seed", seed)
        long.insert(0, "experiment", experiment)
        frames.append(long)
    if not frames:
        return pd.DataFrame(columns=["experiment", "seed", "env_steps", "metric", "value"])
    out = pd.concat(frames, ignore_index=True)
    return out[np.isfinite(out["value"].astype(float))]


def aggregate(per_seed: pd.DataFrame, order: list[str] | None = None) -> pd.DataFrame:
    """Mean, std (ddof 1, 0 for one seed) and seed count per (experiment, env_steps, metric)."""
    if per_seed.empty:
        return pd.DataFrame(columns=COLUMNS)
    grouped = per_seed.groupby(["experiment", "env_steps", "metric"], sort=False)["value"]
    out = grouped.agg(mean="mean", std="std", n_seeds="count").reset_index()
    out["std"] = out["std"].fillna(0.0)
    order = order or list(dict.fromkeys(out["experiment"]))
    out["experiment"] = pd.Categorical(out["experiment"], categories=order, ordered=True)
    out = out.sort_values(["experiment", "metric", "env_steps"]).reset_index(drop=True)
    out["experiment"] = out["experiment"].astype(str)
    return out[COLUMNS]


def figure_table(figure: str, paths) -> pd.DataFrame:
    """The figure CSV of `figure` from metrics.csv paths (runs of other experiments are ignored)."""
    experiments = experiments_for(figure)
    per_seed = load_runs(paths)
    per_seed = per_seed[per_seed["experiment"].isin(experiments)]
    return aggregate(per_seed, order=experiments)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m repro.aggregate", description=__doc__.split("\n")[0])
    parser.add_argument("--figure", required=True, choices=[f for f in ALL_FIGURES if f != "fig2"])
    parser.add_argument("--out", required=True, help="figure CSV to write")
    parser.add_argument("metrics", nargs="*", help="metrics.csv files of the figure's runs")
    args = parser.parse_args(argv)

    table = figure_table(args.figure, args.metrics)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    from repro.io import atomic_write_text

    atomic_write_text(args.out, table.to_csv(index=False))
    found = sorted({parse_run_path(p)[0] for p in args.metrics})
    lacking = [e for e in experiments_for(args.figure) if e not in found]
    print(f"{args.out}: {len(args.metrics)} runs of {len(found)} experiments, {len(table)} rows",
          file=sys.stderr)
    if lacking:
        print(f"{args.figure}: no runs yet for {', '.join(lacking)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
