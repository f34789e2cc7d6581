"""What a run folder is, and when it counts: the one definition every stage uses.

A run folder is `<root>/<scale>/runs/<experiment>/seed<k>/` (`repro.contracts.run_dir`); the path names the
run, and its `run.json` must name the same one. The folder is in one of four states
(`inspect_run`):

- **complete** (done): `run.json` says `status: complete`; its experiment, seed and scale
  equal the folder's; `metrics.csv` is the file `run.json` lists (same SHA-256, where
  run.json has a manifest); and metrics.csv is well formed and reached the scale's budget
  (its last `env_steps` >= `SCALES[scale].env_steps`, with every planned evaluation).
  Only complete runs are aggregated, plotted, judged or listed as done.
- **incomplete**: a run that was started and can be finished: a staged run, a checkpoint,
  a `run.json` that says `running`, one of the pair missing, a budget not reached, a
  metrics.csv that is not the one run.json lists. `repro train` (and the pipeline's train
  rule) resumes it; nothing reads it as a result.
- **invalid**: something that must not be trained over or read: a run.json of another
  experiment, seed or scale than its folder, an unreadable run.json, or a metrics.csv
  that is empty, has duplicated evaluations, lacks the shared columns or holds text where
  numbers belong. Every consumer refuses it with the folder and the mismatch.
- **absent**: nothing there (an empty folder, or one holding only a stale lock).

Writing a run folder is `repro.runs.folder`; metrics.csv and run.json are
`repro.runs.formats`. `python -m repro.runs.done_rule FOLDER...` prints the state of folders.

A complete run can have **diverged**: a non-finite measured value (`repro.runs.formats.divergence`)
or a **numeric fault** (`numeric_fault`): an evaluation whose chunk held a PPO update with a
non-finite loss or approx_kl, or one far outside PPO's range (`repro.agents.ppo.config.FAULT_LIMITS`:
approx_kl or |policy_loss| above 10; metrics.csv's `numeric_fault` column counts such updates,
and for runs that predate the column the logged approx_kl and policy_loss are held to the
same limits). `RunStatus.diverged` is the earlier of the two; figures and claims carry the
seed's last good values from there (`repro.pipeline.aggregate`).

This module imports no JAX and no pandas: the Snakefile reads it at every start.
"""

from __future__ import annotations

import argparse
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

from repro.agents.ppo.config import FAULT_LIMITS
from repro.registry import experiments
from repro.contracts import MANIFEST, METRICS, Identity, folder_of, identity_of
from repro.runs.formats import (CHECKPOINT_NAME, Divergence, Metrics, MetricsError, RunError,
                                 STAGING, as_mapping, carry_forward, divergence, identity_mismatch,
                                 read_metrics, read_record, record_identity, record_problems,
                                 sha256_file)


def overrides_problem(folder: str | os.PathLike, config: Mapping | None) -> str | None:
    """Why a run of `config` (a run.json "config") must not be in `folder`, or None: a run
    trained with `--set` overrides is not the registry's experiment, so it may not sit in
    the results layout the pipeline reads. The one rule: `repro train` refuses to write such
    a folder and `inspect_run` calls one found there invalid."""
    overrides = config.get("overrides") if isinstance(config, Mapping) else None
    if not overrides or identity_of(folder) is None:
        return None
    experiment = as_mapping(config.get("experiment")).get("name")
    if not isinstance(overrides, Mapping):
        return f"run.json's config.overrides {overrides!r} is not a mapping"
    sets = ", ".join(f"{k}={v}" for k, v in overrides.items())
    return (f"--set {sets}: a run with overrides is not the registry's {experiment}, so it "
            f"cannot be {folder} (the results/<scale>/runs layout the pipeline reads); "
            "give --out (or --out-root) outside it")


FAULT_COLUMN = "numeric_fault"
"""metrics.csv column (PPO) counting the chunk's updates that broke FAULT_LIMITS."""


@dataclass(frozen=True)
class NumericFault(Divergence):
    """Where a seed first logged a numeric fault (module docstring), and why."""

    reason: str = ""

    def describe(self) -> str:
        return f"numeric fault at env_steps {self.env_steps:,} ({self.reason})"


def numeric_fault(metrics: Metrics) -> NumericFault | None:
    """The first evaluation whose row reports a numeric fault, or None: `numeric_fault` > 0,
    or a FAULT_LIMITS metric (approx_kl, policy_loss) beyond its limit in absolute value.
    Non-finite values are `repro.runs.formats.divergence`'s."""
    for row in metrics.rows:
        found, reasons = [], []
        count = row.get(FAULT_COLUMN)
        if count is not None and math.isfinite(count) and count > 0:
            found.append(FAULT_COLUMN)
            reasons.append(f"{count:g} faulty update{'s' if count != 1 else ''}")
        for column, limit in FAULT_LIMITS.items():
            value = row.get(column)
            if value is not None and math.isfinite(value) and abs(value) > limit:
                found.append(column)
                reasons.append(f"{column} {value:.3g}, limit {limit:g}")
        if found:
            return NumericFault(row["env_steps"], tuple(found), "; ".join(reasons))
    return None


def first_divergence(metrics: Metrics) -> Divergence | None:
    """The earlier of the run's first non-finite value and its first numeric fault."""
    found = [d for d in (divergence(metrics), numeric_fault(metrics)) if d is not None]
    return min(found, key=lambda d: d.env_steps) if found else None


def carry_from(metrics: Metrics, carried: dict[str, list[bool]], env_steps: int
               ) -> tuple[Metrics, dict[str, list[bool]]]:
    """From the first evaluation at or after `env_steps` (a numeric fault), every metric
    column holds its last value of an earlier evaluation (missing where there is none) and
    is marked carried; earlier rows and the timing columns are left as they are."""
    carried = {c: list(flags) for c, flags in carried.items()}
    last: dict[str, float | None] = dict.fromkeys(metrics.metric_columns)
    rows = []
    for i, row in enumerate(metrics.rows):
        new = dict(row)
        for c in metrics.metric_columns:
            if row["env_steps"] < env_steps:
                if row[c] is not None:
                    last[c] = row[c]
            else:
                new[c] = last[c]
                carried[c][i] = True
        rows.append(new)
    return Metrics(metrics.path, metrics.columns, tuple(rows)), carried


@dataclass
class RunStatus:
    """What `inspect_run` found in a run folder."""

    folder: str
    state: str
    reasons: list[str] = field(default_factory=list)
    record: dict | None = None
    metrics: Metrics | None = None
    diverged: Divergence | None = None
    published: bool = False
    """Both metrics.csv and run.json are in the folder (whatever they say)."""
    staged: bool = False
    """A staged run (a publish that did not finish, or an unfinished run) is in .staging/."""
    checkpoint: bool = False

    @property
    def done(self) -> bool:
        return self.state == "complete"

    def carried_metrics(self) -> tuple[Metrics, dict[str, list[bool]]]:
        """The run's metrics as every figure and claim reads them, with per metric column
        which rows are carried: non-finite values carry the last finite ones
        (`repro.runs.formats.carry_forward`), and from a numeric fault on every metric
        carries its last value from before it (`carry_from`)."""
        metrics, carried = carry_forward(self.metrics)
        if isinstance(self.diverged, NumericFault):
            metrics, carried = carry_from(metrics, carried, self.diverged.env_steps)
        return metrics, carried

    def describe(self) -> str:
        text = f"{self.folder}: {self.state}"
        if self.reasons:
            text += " (" + "; ".join(self.reasons) + ")"
        if self.diverged:
            text += f"; {self.diverged.describe()}"
        return text


def inspect_run(folder: str | os.PathLike, expect: Identity | None = None) -> RunStatus:
    """The state of a run folder under the done rule (module docstring).

    The run is the one the folder's path names (`identity_of`), or `expect` for a folder
    outside the path contract; with neither, run.json is only checked for consistency."""
    folder = Path(folder)
    expected = expect or identity_of(folder)
    status = RunStatus(str(folder), "absent")
    if not folder.is_dir():
        if folder.exists():
            status.state, status.reasons = "invalid", [f"{folder} is not a folder"]
        return status
    manifest, metrics_path = folder / MANIFEST, folder / METRICS
    status.checkpoint = (folder / CHECKPOINT_NAME).exists()
    status.staged = (folder / STAGING / MANIFEST).exists()
    status.published = manifest.is_file() and metrics_path.is_file()
    resumable = [text for flag, text in ((status.staged, "a staged run in .staging/"),
                                         (status.checkpoint, f"a checkpoint ({CHECKPOINT_NAME})")) if flag]

    def incomplete(reason: str) -> RunStatus:
        status.state = "incomplete"
        status.reasons = [reason] + ([f"resumable from {' and '.join(resumable)}"] if resumable else [])
        return status

    if not manifest.is_file():
        if metrics_path.is_file():
            return incomplete("metrics.csv without run.json (an interrupted publish)")
        if resumable:
            return incomplete("not published yet")
        return status  # absent: nothing, or a stale lock / empty staging folder
    try:
        record = read_record(manifest)
    except RunError as err:
        status.state, status.reasons = "invalid", [str(err)]
        return status
    status.record = record
    found, problems = record_identity(record)
    problems += record_problems(record) if record.get("status") == "complete" else []
    if found is not None and expected is not None:
        problems += [f"{m} (run.json != folder)" for m in identity_mismatch(found, expected)]
    config = as_mapping(record.get("config"))
    overrides = as_mapping(config.get("overrides"))
    misplaced = overrides_problem(folder, config)
    if misplaced:
        problems.append(misplaced)
    if problems:
        status.state, status.reasons = "invalid", problems
        return status
    if record.get("status") != "complete":
        return incomplete(f"run.json status {record.get('status')!r}")
    if not metrics_path.is_file():
        return incomplete("run.json without metrics.csv")
    listed = record["files"][METRICS]
    if sha256_file(metrics_path) != listed:
        return incomplete("metrics.csv is not the file run.json lists (an interrupted publish, "
                          "or an edit)")
    try:
        metrics = read_metrics(metrics_path)
    except MetricsError as err:
        status.state, status.reasons = "invalid", [str(err)]
        return status
    named = record.get("columns") or []
    lacking = [c for c in named if c not in metrics.columns]
    if lacking:
        status.state = "invalid"
        status.reasons = [f"{metrics_path}: lacks the columns {lacking} that run.json's columns name"]
        return status
    status.metrics, status.diverged = metrics, first_divergence(metrics)
    scale_name = (found or expected).scale if (found or expected) else None
    scale = experiments.SCALES.get(scale_name) if scale_name else None
    if scale is None:
        status.state = "invalid"
        status.reasons = [f"unknown scale {scale_name!r}; allowed: {', '.join(experiments.SCALES)}"]
        return status
    last = metrics.rows[-1]["env_steps"]
    budget = scale.env_steps
    if "env_steps" in overrides:  # a run outside the layout, with its own budget
        budget = overrides["env_steps"]
        if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
            status.state = "invalid"
            status.reasons = [f"{manifest}: config.overrides.env_steps {budget!r} is not a whole "
                              "number >= 1"]
            return status
    if last < budget:
        return incomplete(f"metrics.csv reached {last:,} of the {scale.name} scale's "
                          f"{budget:,} steps")
    planned = record["num_evals"]
    if len(metrics.rows) < planned:
        return incomplete(f"{len(metrics.rows)} of {planned} evaluations")
    status.state = "complete"
    return status


def run_state(folder: str | os.PathLike, expect: Identity | None = None) -> str:
    """The state (one of repro.contracts.RUN_STATES) of a run folder under the done rule."""
    return inspect_run(folder, expect).state


def is_done(folder: str | os.PathLike, expect: Identity | None = None) -> bool:
    """Whether a run folder holds a complete run, the only kind any stage reads as a result.

    The rule: run.json says `status: complete`; its experiment, seed and scale are the
    ones the folder's path names (or `expect`, for a folder outside the layout); its
    metrics.csv is the file run.json lists (same SHA-256); and metrics.csv is a well-formed
    table that reached the scale's budget with every planned evaluation. `inspect_run`
    applies it and says why a folder fails it.
    """
    return run_state(folder, expect) == "complete"


def main(argv=None) -> int:
    """`python -m repro.runs.done_rule FOLDER...`: the state of run folders under the done rule;
    exit status 1 when any is not complete."""
    parser = argparse.ArgumentParser(prog="python -m repro.runs.done_rule", description=main.__doc__.split(";")[0])
    parser.add_argument("folders", nargs="+", help="run folders (or their metrics.csv / run.json)")
    args = parser.parse_args(argv)
    worst = 0
    for path in args.folders:
        status = inspect_run(folder_of(path))
        print(status.describe())
        worst = max(worst, 0 if status.done else 1)
    return worst


if __name__ == "__main__":
    raise SystemExit(main())
