"""Reading final performance from the pipeline's outputs.

Two sources, in this order of preference:

1. Run folders `results/<scale>/runs/<experiment>/seed<k>/metrics.csv` of the seeds the
   scale plans (the figures' seeds: `Results.planned_seeds`): each complete seed
   gives its own final value (the mean of its final window, `stats.final_window`), and the
   arm is the mean, sample std and count of those values. This is the rule exactly. Every
   seed left out (incomplete, invalid, no finite value, a ratio <= 0) is named.
2. The figure CSV `results/<scale>/figN.csv` (long format: experiment, env_steps, metric,
   mean, std, n_seeds), used only when the experiment has no run folders at all: folders
   that are not all complete are never replaced by an older table. Its mean over the
   final window's steps is exactly the mean of the seeds' final values. The per-seed spread of those values is not in the file; it is taken as
   the mean of the per-step stds over the window, which is the exact value when the seeds
   keep their order over the window and an upper bound otherwise (Minkowski). That makes
   the fallback conservative for "A beats B" claims and lenient for "A is not better than
   B" claims; every row says which source it used. For a ratio (`stats.LOG_METRICS`) the
   log's mean and spread are the log-normal ones of that mean and std.

Whether a seed's run counts is `repro.runs.done_rule`'s rule (the one definition every stage uses):
only a **complete** run folder is read (`seed_problem` says why another is not). A seed
that diverged keeps its last finite values in place of its later non-finite ones, and from
a numeric fault on every value carries its last one from before the fault
(`repro.runs.done_rule.RunStatus.carried_metrics`, as the figure CSVs do); the verdict's
reason names it.

Besides final performance, `Results.arm(..., at="start")` gives the arm at its first
evaluation (before training): a positive control "learns" when its final value is
significantly above that.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from repro import contracts
from repro.runs import done_rule
from repro.pipeline import run_plan
from repro.registry.experiments import SCALES, Scale, figures_of

from .stats import LOG_METRICS, RULE, Arm, Rule, final_window, on_scale, safe_mean, summarise

AT = ("final", "start")
FIGURE_NEEDED = set(contracts.FIGURE_COLUMNS) - {"diverged"}
"""Columns of a figure CSV an arm is read from (`diverged` is read where present)."""


def seed_problem(status: done_rule.RunStatus, metric: str) -> str:
    """Why one seed's run folder cannot be used for `metric` ("" when it can).

    The single place paper_checks decides "is this run done and usable": the folder must
    be complete under `repro.runs.done_rule.inspect_run`, record the metric, and have a value of it
    (finite, or carried forward from a finite one) throughout its final window.
    """
    if not status.done:
        return f"is {status.state}" + (f" ({'; '.join(status.reasons)})" if status.reasons else "")
    if metric not in status.metrics.columns:
        return f"does not record {metric}"
    return ""


@dataclass
class Lookup:
    """An arm, or the reason there is none."""

    arm: Arm | None
    problem: str = ""
    note: str = ""
    """What the reader should know about a found arm (diverged seeds carried forward)."""


@dataclass
class Results:
    """Final performance of experiments at one scale, read from `results_dir/<scale>/`."""

    results_dir: Path
    scale: Scale
    rule: Rule = RULE
    seeds: int | None = None
    """The pipeline's `seeds` knob (None: the scale's own plan): only the seeds it plans are
    read, the ones the figures plot (`planned_seeds`)."""
    _runs: dict = field(default_factory=dict, repr=False)
    _figures: dict = field(default_factory=dict, repr=False)

    @property
    def scale_dir(self) -> Path:
        return Path(contracts.scale_dir(self.scale.name, self.results_dir))

    def planned_seeds(self, experiment: str) -> list[int] | None:
        """The seeds of `experiment` this scale plans, as its figures and provenance plan them
        (`repro.pipeline.run_plan.planned_seeds` with the `seeds` knob); a seed folder beyond
        them is not read. None for a scale built by hand (tests), which plans none: every
        seed on disk is read."""
        if SCALES.get(self.scale.name) != self.scale:
            return None
        return run_plan.planned_seeds(experiment, self.scale.name, self.seeds)

    def arm(self, experiment: str, metric: str, figure: str | None = None, at: str = "final") -> Lookup:
        """Performance of `experiment` on `metric`; runs first, then figure CSVs.

        `at="final"`: final performance (the rule); `at="start"`: the first evaluation.
        A figure CSV is read only when the experiment has no run folders at all: where
        folders exist but are not all complete, an older figure CSV would stand in for
        runs that are not finished, so the arm is NOT TESTABLE with the folders' reasons.
        """
        if at not in AT:
            raise ValueError(f"unknown at={at!r}; allowed: {AT}")
        runs = self._from_runs(experiment, metric, at)
        if runs.arm is not None or self._seed_runs(experiment):
            return runs
        figures = ([figure] if figure else []) + [f for f in figures_of(experiment) if f != figure]
        problems = [runs.problem]
        for fig in figures:
            found = self._from_figure(fig, experiment, metric, at)
            if found.arm is not None:
                return found
            if found.problem:
                problems.append(found.problem)
        if len(problems) == 1:
            return Lookup(None, f"no results for {experiment} (no run folders, no figure CSV rows)")
        return Lookup(None, "; ".join(p for p in problems if p))

    # -- run folders -------------------------------------------------------------------

    def _seed_runs(self, experiment: str) -> dict[int, done_rule.RunStatus] | None:
        if experiment not in self._runs:
            folder = Path(contracts.runs_root(self.scale.name, self.results_dir)) / experiment
            found, planned = None, self.planned_seeds(experiment)
            if folder.is_dir():
                found = {}
                for sub in sorted(folder.iterdir()):
                    seed = contracts.seed_of_dir(sub.name)
                    if seed is not None and (planned is None or seed in planned):
                        # The run this folder must hold, wherever the results folder lies.
                        status = done_rule.inspect_run(sub, contracts.Identity(self.scale.name, experiment, seed))
                        if status.state != "absent":
                            found[seed] = status
            self._runs[experiment] = found
        return self._runs[experiment]

    def _from_runs(self, experiment: str, metric: str, at: str = "final") -> Lookup:
        seeds = self._seed_runs(experiment)
        if not seeds:
            return Lookup(None, f"no run folders for {experiment}")
        finals, used, evals, skipped, carried = [], [], [], [], []
        for seed, status in sorted(seeds.items()):
            why = seed_problem(status, metric)
            if not why:
                metrics, flags = status.carried_metrics()
                pairs = [(r["env_steps"], r[metric], f) for r, f in
                         zip(metrics.rows, flags.get(metric, [False] * len(metrics.rows)))]
                pairs = [p for p in pairs if p[1] is not None]
                if not pairs:
                    why = f"has no finite {metric}"
            if not why:
                window = ([pairs[0][1]] if at == "start" else
                          final_window([p[0] for p in pairs], [p[1] for p in pairs], self.rule))
                value = safe_mean(window)
                if not math.isfinite(on_scale(metric, [value])[0]):
                    why = f"has a non-positive {metric} ({value:g}: no logarithm)"
            if why:
                skipped.append(f"seed{seed} {why}")
                continue
            finals.append(value)
            used.append(seed)
            evals.append(len(window))
            if at == "final" and status.diverged and any(f for s, _, f in pairs[-len(window):]):
                carried.append(f"seed{seed} {status.diverged.describe()}")
        if len(finals) < self.rule.min_seeds:
            detail = f" ({'; '.join(skipped)})" if skipped else ""
            return Lookup(
                None,
                f"{experiment}: {len(finals)} usable seed(s) in run folders, "
                f"need {self.rule.min_seeds}{detail}",
            )
        notes = []
        if skipped:
            notes.append(f"{experiment} left out {'; '.join(skipped)}")
        if carried:
            notes.append(f"{experiment} {'; '.join(carried)}: its last {metric} before that is carried "
                         "into its final window")
        arm = summarise(experiment, metric, finals, "runs", evals=min(evals), seeds=used)
        return Lookup(arm, note="; ".join(notes))

    # -- figure CSVs -------------------------------------------------------------------

    def _figure_table(self, figure: str) -> pd.DataFrame | None:
        if figure not in self._figures:
            path = Path(contracts.figure_csv(self.scale.name, figure, self.results_dir))
            table = None
            if path.is_file():
                try:
                    table = pd.read_csv(path)
                except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError):
                    table = None
            self._figures[figure] = table
        return self._figures[figure]

    def _from_figure(self, figure: str, experiment: str, metric: str, at: str = "final") -> Lookup:
        table = self._figure_table(figure)
        name = f"{figure}.csv"
        if table is None:
            return Lookup(None, "")
        if not FIGURE_NEEDED <= set(table.columns):
            return Lookup(None, f"{name} lacks columns {sorted(FIGURE_NEEDED - set(table.columns))}")
        rows = table[(table["experiment"] == experiment) & (table["metric"] == metric)]
        if rows.empty:
            return Lookup(None, f"{name} has no {metric} for {experiment}")
        rows = rows.sort_values("env_steps")
        last = float(rows["env_steps"].max())
        if last < self.scale.env_steps:  # aggregate reads complete runs only: a stale table
            return Lookup(
                None, f"{name}: {experiment} is incomplete ({last:.3g} of {self.scale.env_steps:.3g} steps)"
            )
        if at == "start":
            window = rows.head(1)
        else:
            start = (1.0 - self.rule.final_fraction) * last
            window = rows[rows["env_steps"] >= start].tail(self.rule.final_evals)
        n = int(window["n_seeds"].min())
        if n < self.rule.min_seeds:
            return Lookup(None, f"{name}: {experiment} has {n} seed(s), need {self.rule.min_seeds}")
        mean = float(window["mean"].mean())
        std = float(window["std"].mean())
        if not (math.isfinite(mean) and math.isfinite(std)):
            return Lookup(None, f"{name}: {experiment} has non-finite {metric} in its final evaluations")
        if metric in LOG_METRICS:  # log-normal moments: the log's mean and spread
            if mean <= 0:
                return Lookup(None, f"{name}: {experiment} has a non-positive mean {metric}")
            var = math.log1p((std / mean) ** 2)
            mean, std = math.log(mean) - var / 2, math.sqrt(var)
        note = ""
        if "diverged" in window.columns:
            seeds = sorted({s for cell in window["diverged"].dropna().astype(str) for s in cell.split()})
            if seeds:
                note = (f"{name}: {experiment} seed(s) {' '.join(seeds)} diverged; their last finite "
                        f"{metric} is carried into the final window")
        return Lookup(Arm(experiment, metric, mean, std, n, name, evals=len(window)), note=note)
