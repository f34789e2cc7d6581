"""Synthetic results for the claim checker's tests, written as the pipeline writes them.

Run folders `results/<scale>/runs/<experiment>/seed<k>/` are published with
`repro.runs.folder.RunFolder.publish` (metrics.csv and run.json, complete), so the checker reads them
through the one done rule; figure CSVs and the Figure 2 benchmark table as `repro`
writes them. Worlds are `paper_checks.power`'s: a world maps experiment -> metric ->
final value, a spread maps experiment -> relative seed spread.
"""

from __future__ import annotations

import os
import statistics
from pathlib import Path
from unittest import mock

import numpy as np
import pandas as pd

from paper_checks import RULE, final_window, power
from paper_checks.stats import ACCURACY_METRICS, RATE_METRICS, floor_sd
from repro import contracts
from repro.runs import formats
from repro.runs.folder import RunFolder
from repro.registry.experiments import FIGURES, SCALES, seeds_for

PAPER = SCALES["paper"]
GPU = SCALES["gpu"]
N_EVALS = 6  # evaluations written per synthetic run: enough for a final window, cheap to read
BOUNDED = set(RATE_METRICS) | set(ACCURACY_METRICS)


def steps_of(scale, n=N_EVALS):
    return [round(scale.env_steps * i / (n - 1)) for i in range(n)]


def window_evals(scale, n=N_EVALS) -> int:
    """Evaluations in the final window of `steps_of(scale, n)`."""
    steps = steps_of(scale, n)
    return len(final_window(steps, steps))


def paper_world():
    return power.paper_world()


def paper_spread() -> dict[str, float]:
    """Relative seed spread per experiment: 8% (above the binomial floor of 256 episodes at
    every rate the world holds, so seeds are resolved), 60% for StableCRL-Scaled, 3% for
    CRL 4-cube raw (its shortcut accuracy of 0.99 stays below 1), and for the StableCRL arms
    Figure 8 compares variances with, 1.2 x the floor: resolved, and narrow enough for the
    F-test with 3 seeds against 10."""
    out = {**power.spreads(0.08), "crl_4c_raw": 0.03}
    world, episodes = power.paper_world(), PAPER.eval_episodes * window_evals(PAPER)
    for name in ("stablecrl_4c_pd5", "stablecrl_4c_raw", "stablecrl_5c_pd5"):
        mean = world[name]["success"]
        out[name] = 1.2 * float(floor_sd("success", mean, episodes, 1)) / mean
    return out


def seed_factors(n: int, spread: float) -> list[float]:
    """n fixed multiplicative factors with mean 1 and sample standard deviation `spread`."""
    z = np.linspace(-1.0, 1.0, n) if n > 1 else np.zeros(1)
    if n > 1:
        z = z / z.std(ddof=1)
    return list(1.0 + spread * z)


def curve(final: float, steps) -> list[float]:
    """A learning curve from 0 that holds `final` over (at least) the final window."""
    ramp = max(len(steps) - RULE.final_evals, 1)
    return [final * min(i / ramp, 1.0) for i in range(len(steps))]


def n_seeds(name, scale):
    return len(seeds_for(name, scale.name))


def publish(root: Path, scale, name: str, seed: int, columns: dict[str, list[float]], steps) -> None:
    """One complete run folder holding `columns` (metric -> value per evaluation)."""
    metrics = list(columns)
    order = [*contracts.SHARED_COLUMNS, *(m for m in metrics if m not in contracts.SHARED_COLUMNS)]
    rows = [{"env_steps": step, "raw_steps": step, "sps": 1e5,
             **{m: float(columns[m][i]) for m in metrics}} for i, step in enumerate(steps)]
    # Synthetic files need no durability: skipping fsync makes a world ~10x faster to write.
    with mock.patch.object(os, "fsync", lambda fd: None):
        RunFolder(contracts.run_dir(scale.name, name, seed, root)).publish({contracts.METRICS: formats.metrics_csv(rows, order)}, {"scale": scale.name, "experiment": name, "seed": seed, "num_evals": len(steps)})


def write_runs(root: Path, world, experiments=None, scale=PAPER, steps=None, curves=None, spread=None,
               seeds=None, flat=False):
    """Complete run folders results/<scale>/runs/<exp>/seed<k>/, published as `repro train` does.

    Each seed's final value is the world's value times a fixed factor (`seed_factors`),
    rates and accuracies kept in [0, 1]; `curves` replaces single series."""
    steps = steps or steps_of(scale)
    spread = spread or paper_spread()
    for name in experiments or world:
        n = seeds or n_seeds(name, scale)
        factors = seed_factors(n, spread[name])
        for seed in range(n):
            columns = {}
            for m in world[name]:
                final = world[name][m] * factors[seed]
                if m in BOUNDED:
                    final = min(max(final, 0.0), 1.0)
                columns[m] = ((curves or {}).get((name, m, seed))
                              or ([final] * len(steps) if flat else curve(final, steps)))
            publish(root, scale, name, seed, columns, steps)


def write_draws(root: Path, final, scale=PAPER, steps=None, world: int = 0, flat=False, experiments=None):
    """Run folders whose seeds' final values are draw `world` of `power.draw_world`'s
    arrays (the same numbers `power.judge_draws` judges): a curve from 0 (or flat) that
    holds each value over the final window."""
    steps = steps or steps_of(scale)
    names = sorted({e for e, _ in final} if experiments is None else set(experiments))
    for name in names:
        metrics = [m for e, m in final if e == name]
        n = final[name, metrics[0]].shape[1]
        for seed in range(n):
            columns = {}
            for m in metrics:
                value = float(final[name, m][world, seed])
                columns[m] = [value] * len(steps) if flat else curve(value, steps)
            publish(root, scale, name, seed, columns, steps)


def write_figures(root: Path, world, figures=None, scale=PAPER, experiments=None, seeds=None):
    """results/<scale>/figN.csv only (no run folders), aggregated as the pipeline does."""
    steps = steps_of(scale)
    spread = paper_spread()
    (root / scale.name).mkdir(parents=True, exist_ok=True)
    for fig in figures or FIGURES:
        lines = ["experiment,env_steps,metric,mean,std,n_seeds"]
        for name in FIGURES[fig]:
            if experiments is not None and name not in experiments:
                continue
            n = seeds or n_seeds(name, scale)
            for metric, final in world[name].items():
                per_seed = [curve(final * f, steps) for f in seed_factors(n, spread[name])]
                for i, step in enumerate(steps):
                    vals = [c[i] for c in per_seed]
                    std = statistics.stdev(vals) if n > 1 else float("nan")
                    lines.append(f"{name},{step},{metric},{statistics.fmean(vals)!r},{std!r},{n}")
        (root / scale.name / f"{fig}.csv").write_text("\n".join(lines) + "\n")


def write_bench(root: Path, ppo=(900_000.0, 60_000.0), crl=(170_000.0, 18_000.0),
                device="gpu:NVIDIA H100 80GB HBM3"):
    rows = []
    for agent, cubes, (mjx, host) in (("ppo", 3, ppo), ("crl", 8, crl)):
        for backend, sps in (("mjx", mjx), ("host", host)):
            rows.append(dict(device=device, backend=backend, agent=agent, num_cubes=cubes, control="pd",
                             pd_steps=5, num_envs=2048, decisions_per_s=sps / 5, raw_steps_per_s=sps,
                             peak_mem_mb=1000))
    rows.append(dict(device=device, backend="mjx", agent="physics", num_cubes=3, control="raw", pd_steps=1,
                     num_envs=16384, decisions_per_s=5e6, raw_steps_per_s=5e6, peak_mem_mb=500))
    path = root / "bench" / "sps.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(path, index=False)
    return path


def reverse(claim, world, spread):
    """The same world with one claim turned around."""
    world = {k: dict(v) for k, v in world.items()}
    spread = dict(spread)
    a, b, m = claim.a, claim.b, claim.metric
    if claim.kind in ("greater", "less"):
        world[a][m], world[b][m] = world[b][m], world[a][m]
        spread[a] = spread[b] = 0.08  # turned around with an ordinary spread
    elif claim.kind == "not_greater":
        world[a][m] = min(world[b][m] + 0.3, 1.0) if m in BOUNDED else world[b][m] * 1.5 + 0.3
    elif claim.kind == "comparable":
        world[a][m] = world[b][m] + 0.5
    elif claim.kind == "above":
        world[a][m] = 0.0
    elif claim.kind == "below":
        world[a][m] = 0.5
    elif claim.kind == "magnitude":
        world[a][m] = claim.target * 10
    elif claim.kind == "more_variable":
        spread[a], spread[b] = 0.2, 0.6  # both resolved above their floors, b far wider
    else:
        raise AssertionError(claim.kind)
    return world, spread


def needed(claim):
    """Experiments a claim reads: its arms and its control's."""
    return claim.reads


def verdicts_by_id(verdicts):
    return {v.claim.id: v for v in verdicts}
