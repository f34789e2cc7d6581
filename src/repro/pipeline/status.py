"""How far the results tree is: per scale and figure, the planned runs by state.

For every scale with run folders under `results/<scale>/runs/`, one row per figure that the
scale builds (`repro.registry.experiments.figures_for`): its
experiments, seeds per experiment, the runs planned (experiments x seeds), and how many of
them are complete, incomplete, invalid or absent under the done rule
(`repro.runs.done_rule.is_done`, applied by `repro.runs.done_rule.inspect_run`), and how many complete ones
diverged (a non-finite metric, carried forward in figures and claims). "all figures"
counts each run once; "not planned" counts run folders no figure plans (a sanity run, an
extra seed). The table is what the README shows between `<!-- status:begin -->` and
`<!-- status:end -->`, so it is never typed by hand:

    python -m repro.pipeline.status                    # print the table
    python -m repro.pipeline.status --check README.md  # exit 1 when the README's table differs
    python -m repro.pipeline.status --write README.md  # replace the README's table

The README's table is of the committed results: where the results tree is in a git work
tree, only run folders git tracks count (`tracked_folders`), so a user's own runs (the
smoke scale of the README's main command, a run not committed yet) leave it unchanged.
"""

from __future__ import annotations

import os
import subprocess
from dataclasses import dataclass
from pathlib import Path

from repro import contracts, generated
from repro.runs.done_rule import RunStatus as _Status
from repro.runs.folder import RunFolder, RunStatus
from repro.registry import experiments
from repro.pipeline import run_plan

BLOCK = generated.Block("status")
ALL = "all figures"
NOT_PLANNED = "not planned"
HEADER = ("scale", "figure", "experiments", "seeds", "planned", "complete", "incomplete",
          "invalid", "absent", "diverged")


@dataclass(frozen=True)
class Row:
    """The runs of one figure at one scale, by state."""

    scale: str
    figure: str
    experiments: int
    seeds: str
    planned: int | None
    complete: int
    incomplete: int
    invalid: int
    absent: int | None
    diverged: int

    def cells(self) -> list[str]:
        blank = lambda v: "" if v is None else str(v)  # noqa: E731
        return [self.scale, self.figure, str(self.experiments), self.seeds, blank(self.planned),
                str(self.complete), str(self.incomplete), str(self.invalid), blank(self.absent),
                str(self.diverged)]


def run_folders(scale: str, root: str | os.PathLike = contracts.RESULTS) -> list[Path]:
    """The folders of the layout `<root>/<scale>/runs/<experiment>/seed<k>` that exist."""
    top = Path(contracts.runs_root(scale, root))
    if not top.is_dir():
        return []
    return sorted(sub for exp in top.iterdir() if exp.is_dir() for sub in exp.iterdir()
                  if sub.is_dir() and contracts.seed_of_dir(sub.name) is not None)


def tracked_folders(root: str | os.PathLike = contracts.RESULTS) -> set[Path] | None:
    """The run folders under `root` that hold a file git tracks (resolved paths), or None
    where `root` is not in a git work tree (then every folder counts)."""
    root = Path(root)
    if not root.is_dir():
        return None
    try:
        listed = subprocess.run(["git", "-C", str(root), "ls-files", "-z", "--", "."],
                                capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    folders = set()
    for name in filter(None, listed.split("\0")):
        path = root / name
        if contracts.seed_of_dir(path.parent.name) is not None:
            folders.add(path.parent.resolve())
    return folders


def _seeds(counts: list[int]) -> str:
    lo, hi = min(counts), max(counts)
    return str(lo) if lo == hi else f"{lo}-{hi}"


def _row(scale: str, figure: str, statuses: dict[tuple[str, int], RunStatus],
         planned: bool = True) -> Row:
    states = [s.state for s in statuses.values()]
    per_experiment: dict[str, int] = {}
    for experiment, _ in statuses:
        per_experiment[experiment] = per_experiment.get(experiment, 0) + 1
    return Row(
        scale=scale, figure=figure, experiments=len(per_experiment),
        seeds=_seeds(list(per_experiment.values())) if planned and per_experiment else "",
        planned=len(statuses) if planned else None,
        complete=states.count("complete"), incomplete=states.count("incomplete"),
        invalid=states.count("invalid"), absent=states.count("absent") if planned else None,
        diverged=sum(1 for s in statuses.values() if s.done and s.diverged is not None),
    )


def rows(root: str | os.PathLike = contracts.RESULTS, tracked: bool = True) -> list[Row]:
    """The table's rows: every scale (registry order) with run folders under `root`; with
    `tracked` (and `root` in a git work tree) only the folders git tracks count, the others
    as absent."""
    kept = tracked_folders(root) if tracked else None
    out = []
    for scale in experiments.SCALES:
        found = [f for f in run_folders(scale, root) if kept is None or f.resolve() in kept]
        if not found:
            continue
        figures = [f for f in experiments.figures_for(scale) if f in experiments.FIGURES]
        statuses = run_plan.survey(figures, scale, root=root)
        if kept is not None:
            statuses = {k: (v if Path(v.folder).resolve() in kept else _Status(v.folder, "absent"))
                        for k, v in statuses.items()}
        for figure in figures:
            keys = run_plan.planned_runs([figure], scale)
            out.append(_row(scale, figure, {k: statuses[k] for k in keys}))
        out.append(_row(scale, ALL, statuses))
        extra = {}
        for folder in found:
            identity = contracts.Identity(scale, folder.parent.name, contracts.seed_of_dir(folder.name))
            key = (identity.experiment, identity.seed)
            if key not in statuses:
                status = RunFolder(folder, identity).inspect()
                if status.state != "absent":
                    extra[key] = status
        if extra:
            out.append(_row(scale, NOT_PLANNED, extra, planned=False))
    return out


def table(root: str | os.PathLike = contracts.RESULTS) -> str:
    """The status block's text: a markdown table, or a line saying there are no runs."""
    found = rows(root)
    lead = ("Runs under `results/<scale>/runs/` by state (only complete runs enter figures "
            "and claims); `python -m repro.pipeline.status --write README.md` regenerates this table.")
    if not found:
        return f"{lead}\n\nNo run folders yet."
    lines = ["| " + " | ".join(HEADER) + " |",
             "|" + "|".join(["---"] * 2 + ["---:"] * (len(HEADER) - 2)) + "|"]
    lines += ["| " + " | ".join(r.cells()) + " |" for r in found]
    return lead + "\n\n" + "\n".join(lines)


def main(argv=None) -> int:
    return generated.main(BLOCK, table, "python -m repro.pipeline.status", __doc__.split("\n")[0],
                          contracts.RESULTS, argv)


if __name__ == "__main__":
    raise SystemExit(main())
