"""One rendered episode per arm for the report: the kept policy of an arm's best seed at a
3-cube figure, as a GIF with its episode's reward and success beside it (issue 40: look,
not only read).

    python -m repro.pipeline.episode_render --scale cpu3 --experiment stablecrl_3c_pd5 \
        --out figures/cpu3/episodes/stablecrl_3c_pd5.gif

The arms are those of the configured figures of the 3-cube task alone (`three_cube_figure`:
cpu3's figures) with a complete run whose policy.msgpack is on disk (`episode_arms`);
the best seed is the one whose last evaluation (metrics.csv's last row) has the highest
success, then easy success, then reward (`best_seed`). The episode is the first of that
evaluation's keys: `repro.driver.policy.render` draws it and `repro.driver.policy.evaluate`
of one episode on the same key gives its reward and success (evaluate splits its key into
one per episode; the render uses that split), written beside the GIF as JSON.

This module selects (no JAX: the Snakefile reads it); `repro.pipeline.episode_render`
renders.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

from repro import contracts
from repro.pipeline import run_plan
from repro.registry import experiments as registry
from repro.runs.folder import RunFolder

CUBES = 3
"""The figures' task size whose arms get an episode (the paper's smallest task)."""

SIZE = (320, 240)
"""Width and height of the GIF (80 KB for a 3-cube PD-5 episode)."""

ORDER = ("success", "easy_success", "reward")
"""What makes a seed the best: its last evaluation's values, compared in this order."""


def episode_path(scale: str, experiment: str, suffix: str = ".gif") -> str:
    """figures/<scale>/episodes/<experiment>.gif (its JSON: the same name, .json)."""
    return f"figures/{scale}/episodes/{experiment}{suffix}"


def _last_row(folder: Path) -> dict[str, float] | None:
    try:
        with open(folder / contracts.METRICS, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError:
        return None
    if not rows:
        return None
    out = {}
    for name in ORDER:
        try:
            out[name] = float(rows[-1].get(name, "nan"))
        except ValueError:
            out[name] = float("nan")
    return out


def kept_seeds(scale: str, experiment: str, seeds: int | None = None,
               root: str | os.PathLike = contracts.RESULTS) -> dict[int, dict[str, float]]:
    """Seed -> last evaluation, of the planned seeds whose run is complete and keeps its policy."""
    out = {}
    for seed in run_plan.planned_seeds(experiment, scale, seeds):
        folder = RunFolder.of(scale, experiment, seed, root)
        status = folder.inspect()
        path = Path(status.folder)
        if status.done and (path / contracts.POLICY).is_file():
            row = _last_row(path)
            if row is not None:
                out[seed] = row
    return out


def best_seed(scale: str, experiment: str, seeds: int | None = None,
              root: str | os.PathLike = contracts.RESULTS) -> int | None:
    """The kept seed whose last evaluation is best (`ORDER`; NaN counts lowest; ties: the
    lowest seed), or None when no seed keeps its policy."""
    kept = kept_seeds(scale, experiment, seeds, root)
    if not kept:
        return None

    def rank(seed):
        row = kept[seed]
        return tuple(-1e300 if row[m] != row[m] else row[m] for m in ORDER) + (-seed,)

    return max(kept, key=rank)


def three_cube_figure(figure: str) -> bool:
    """Whether a figure drawn from runs is of the 3-cube task alone (cpu3's figures and
    gpu_controls; not Figure 1, whose panels run 3 to 5 cubes)."""
    arms = registry.FIGURES.get(figure, [])
    return bool(arms) and all(registry.EXPERIMENTS[e].task.num_cubes == CUBES for e in arms)


def episode_arms(figures, scale: str, seeds: int | None = None,
                 root: str | os.PathLike = contracts.RESULTS) -> list[str]:
    """The arms of the 3-cube figures among `figures` (`three_cube_figure`) with a kept
    policy, each once, in figure order."""
    arms: dict[str, None] = {}
    for figure in figures:
        if not three_cube_figure(figure):
            continue
        for experiment in registry.FIGURES[figure]:
            if experiment not in arms and best_seed(scale, experiment, seeds, root) is not None:
                arms[experiment] = None
    return list(arms)


def episode_targets(figures, scale: str, seeds: int | None = None,
                    root: str | os.PathLike = contracts.RESULTS) -> list[str]:
    """The GIFs the pipeline builds for the report at `scale` (`episode_arms`)."""
    return [episode_path(scale, e) for e in episode_arms(figures, scale, seeds, root)]


def policy_input(scale: str, experiment: str, seeds: int | None = None,
                 root: str | os.PathLike = contracts.RESULTS) -> str:
    """The policy file the episode rule reads (`best_seed`'s); a ValueError naming the arms
    that have one where this experiment has none."""
    seed = best_seed(scale, experiment, seeds, root)
    if seed is None:
        arms = episode_arms(registry.figures_for(scale), scale, seeds, root)
        raise ValueError(f"{experiment} at scale {scale}: no complete run keeps its policy; arms "
                         f"with one: {', '.join(arms) or 'none'}")
    return str(Path(contracts.run_dir(scale, experiment, seed, root)) / contracts.POLICY)


def labels(json_path: str | os.PathLike) -> dict[str, str]:
    """The report's labels of an episode GIF, from its JSON."""
    try:
        info = json.loads(Path(json_path).read_text())
    except (OSError, ValueError):
        return {"arm": Path(json_path).stem}
    return {"arm": info["experiment"], "seed": str(info["seed"]),
            "reward": f"{info['reward']:.1f}", "success": "yes" if info["success"] else "no",
            "easy success": "yes" if info["easy_success"] else "no"}


