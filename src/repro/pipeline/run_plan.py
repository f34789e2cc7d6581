"""The runs a set of figures needs at a scale, and their states (the done rule).

This module imports no JAX: the Snakefile reads it at every start.
"""

from __future__ import annotations

import os
from typing import Iterable

from repro.registry import experiments
from repro.contracts import RESULTS
from repro.runs.folder import RunFolder, RunStatus

MAX_SEEDS = 1000
"""The most seeds per experiment a plan may ask for (`planned_seeds`; the paper uses 3 or 10)."""


def planned_seeds(experiment: str, scale: str, seeds: int | None = None) -> list[int]:
    """Seeds of an experiment at a scale; `seeds` (the config knob) overrides the registry."""
    if seeds is None:
        return experiments.seeds_for(experiment, scale)
    if seeds < 1 or seeds > MAX_SEEDS:
        raise ValueError(f"seeds must be 1 <= seeds <= {MAX_SEEDS} or None, got {seeds}")
    return list(range(seeds))


def planned_runs(figures, scale: str, seeds: int | None = None) -> list[tuple[str, int]]:
    """(experiment, seed) of every run the figures need, each once, in figure order."""
    experiments.get_scale(scale)
    planned: dict[tuple[str, int], None] = {}
    for figure in figures:
        for experiment in experiments.experiments_for(figure):
            for seed in planned_seeds(experiment, scale, seeds):
                planned[(experiment, seed)] = None
    return list(planned)


def survey(figures, scale: str, seeds: int | None = None,
           root: str | os.PathLike = RESULTS) -> dict[tuple[str, int], "RunStatus"]:
    """The state of every run the figures need."""
    return {(e, s): RunFolder.of(scale, e, s, root).inspect()
            for e, s in planned_runs(figures, scale, seeds)}


def describe_runs(runs: Iterable[tuple[str, int]]) -> str:
    """One line per experiment: `  crl_4c_pd5 (seeds 0, 1)`."""
    by_experiment: dict[str, list[int]] = {}
    for experiment, seed in runs:
        by_experiment.setdefault(experiment, []).append(seed)
    return "\n".join(f"  {e} (seeds {', '.join(map(str, s))})" for e, s in by_experiment.items())
