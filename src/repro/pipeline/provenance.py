"""The provenance table of the report: one row per run the figures need, whatever its state.

`provenance` turns the run.json of every run into one table (experiment, seed, commit,
device, wall time, versions): `status` is the run folder's state under repro.runs.done_rule's done
rule (`done`, `incomplete`, `invalid` or `missing`), `problem` says why a run is not done,
and `diverged` names where a seed's metrics went non-finite, so the report says what it
was built from and what it was not.

    python -m repro.pipeline.provenance --scale smoke --out results/smoke/provenance.csv \
        --figures fig6 [--seeds N]
"""

from __future__ import annotations

import argparse

import pandas as pd

from repro import contracts
from repro.runs.folder import RunFolder
from repro.pipeline import run_plan
from repro.atomic import atomic_write_text
from repro.registry.experiments import ALL_FIGURES

PROVENANCE_COLUMNS = list(contracts.PROVENANCE_COLUMNS)
PROVENANCE_STATUS = {"complete": "done", "incomplete": "incomplete", "invalid": "invalid",
                     "absent": "missing"}
"""Run state (contracts.RUN_STATES) -> the provenance table's `status`."""


def _first(record: dict, *keys, default=""):
    for key in keys:
        value = record
        for part in key.split("."):
            value = value.get(part) if isinstance(value, dict) else None
        if value not in (None, ""):
            return value
    return default


def provenance_row(scale: str, experiment: str, seed: int, root: str = contracts.RESULTS) -> dict:
    """One row of the provenance table from a run folder (its state: RunFolder.inspect)."""
    folder = contracts.run_dir(scale, experiment, seed, root)
    status = RunFolder(folder, contracts.Identity(scale, experiment, seed)).inspect()
    row = dict.fromkeys(PROVENANCE_COLUMNS, "")
    row.update(experiment=experiment, seed=seed, path=folder,
               status=PROVENANCE_STATUS[status.state], problem="; ".join(status.reasons),
               diverged=status.diverged.describe() if status.diverged else "")
    record = status.record or {}
    versions = _first(record, "versions", "package_versions")
    if isinstance(versions, dict):
        versions = " ".join(f"{k}={v}" for k, v in sorted(versions.items()))
    device = _first(record, "device", "devices")
    if isinstance(device, dict):
        kind = device.get("device_kind") or device.get("platform", "")
        device = f"{kind} x{device['count']}" if device.get("count", 1) != 1 else kind
    row.update(
        git_commit=str(_first(record, "git.commit", "git_commit", "commit"))[:12],
        device=device,
        wall_time_s=_first(record, "wall_s", "wall_time_s", "wall_time"),
        compile_s=_first(record, "compile_s"),
        versions=versions,
    )
    if status.metrics is not None:
        last = status.metrics.rows[-1]
        row.update(env_steps=last["env_steps"],
                   final_success="" if last.get("success") is None else last["success"])
    return row


def provenance(figures, scale: str, seeds: int | None = None,
               root: str = contracts.RESULTS) -> pd.DataFrame:
    """Provenance of every run the figures need, whatever its state."""
    rows = [provenance_row(scale, e, s, root) for e, s in run_plan.planned_runs(figures, scale, seeds)]
    return pd.DataFrame(rows, columns=PROVENANCE_COLUMNS)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m repro.pipeline.provenance",
                                     description="table of the runs behind the figures")
    parser.add_argument("--scale", required=True)
    parser.add_argument("--figures", nargs="+", required=True, choices=ALL_FIGURES)
    parser.add_argument("--seeds", type=int, default=None)
    parser.add_argument("--root", default=contracts.RESULTS)
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)

    table = provenance(args.figures, args.scale, args.seeds, args.root)
    atomic_write_text(args.out, table.to_csv(index=False))
    counts = table["status"].value_counts()
    print(f"{args.out}: " + ", ".join(f"{int(counts.get(v, 0))} {v}" for v in PROVENANCE_STATUS.values()))
    for _, row in table[table["status"].isin(["incomplete", "invalid"])].iterrows():
        print(f"  {row['status']}: {row['path']}: {row['problem']}")
    for _, row in table[table["diverged"] != ""].iterrows():
        print(f"  DIVERGED: {row['experiment']} seed {row['seed']} {row['diverged']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
