"""repro.aggregate: run paths, the registry's grid, and mean/std over seeds (hand-computed)."""

import json

import numpy as np
import pandas as pd
import pytest

from repro import aggregate
from repro.experiments import EXPERIMENTS, FIGURES, SCALES, experiments_for, seeds_for

STEPS = [0, 1000, 2000]


def write_run(root, scale, experiment, seed, offset=0.0, steps=STEPS):
    """A synthetic run folder: metrics.csv (CRL columns only for CRL) and run.json."""
    folder = root / scale / "runs" / experiment / f"seed{seed}"
    folder.mkdir(parents=True)
    n = len(steps)
    table = pd.DataFrame({
        "env_steps": steps,
        "raw_steps": [5 * s for s in steps],
        "reward": np.linspace(0, 1, n) + offset,
        "success": np.linspace(0, 0.5, n) + offset,
        "easy_success": np.linspace(0, 0.8, n) + offset,
        "sps": [np.nan] + [1000.0 + offset] * (n - 1),
    })
    if EXPERIMENTS[experiment].agent == "crl":
        table["critic_accuracy"] = 0.5 + offset
        table["shortcut_accuracy"] = 0.9
        table["distance_ratio"] = 2.0 + offset
    table.to_csv(folder / "metrics.csv", index=False)
    (folder / "run.json").write_text(json.dumps({"seed": seed, "git_commit": "abc123def4567890",
                                                 "device": "cpu", "wall_time_s": 1.5}))
    return folder / "metrics.csv"


def test_run_dir_is_the_path_contract():
    assert aggregate.run_dir("smoke", "crl_4c_pd5", 1) == "results/smoke/runs/crl_4c_pd5/seed1"
    assert aggregate.parse_run_path("results/smoke/runs/crl_4c_pd5/seed12/metrics.csv") == ("crl_4c_pd5", 12)
    with pytest.raises(ValueError, match="seed<k>"):
        aggregate.parse_run_path("results/smoke/runs/crl_4c_pd5/metrics.csv")


@pytest.mark.parametrize("scale", list(SCALES))
@pytest.mark.parametrize("figure", list(FIGURES))
def test_planned_runs_are_the_registry_grid(figure, scale):
    planned = aggregate.planned_runs([figure], scale)
    grid = [(e, s) for e in experiments_for(figure) for s in seeds_for(e, scale)]
    assert planned == grid


def test_runs_shared_by_figures_are_planned_once():
    planned = aggregate.planned_runs(list(FIGURES), "paper")
    assert len(planned) == len(set(planned))
    assert ("crl_4c_pd5", 0) in planned
    expected = {(e, s) for f in FIGURES for e in FIGURES[f] for s in seeds_for(e, "paper")}
    assert set(planned) == expected
    # StableCRL-Scaled has 10 seeds at paper scale, everything else 3.
    assert aggregate.run_seeds("stablecrl_scaled_5c_raw", "paper") == list(range(10))
    assert aggregate.run_seeds("crl_5c_raw", "paper") == [0, 1, 2]


def test_seeds_override():
    assert aggregate.run_seeds("crl_4c_pd5", "smoke", 4) == [0, 1, 2, 3]
    assert len(aggregate.planned_runs(["fig6"], "smoke", 1)) == len(FIGURES["fig6"])
    with pytest.raises(ValueError):
        aggregate.run_seeds("crl_4c_pd5", "smoke", 0)


def test_missing_and_present_runs(tmp_path):
    write_run(tmp_path, "smoke", "crl_4c_pd5", 0)
    (tmp_path / "smoke/runs/crl_4c_pd5_r2/seed0").mkdir(parents=True)  # no files: not done
    missing = aggregate.missing_runs(["fig6"], "smoke", root=str(tmp_path))
    assert ("crl_4c_pd5", 0) not in missing and ("crl_4c_pd5", 1) in missing
    assert ("crl_4c_pd5_r2", 0) in missing
    assert len(missing) == len(aggregate.planned_runs(["fig6"], "smoke")) - 1
    present = aggregate.run_files(["fig6"], "smoke", present_only=True, root=str(tmp_path))
    assert present == [f"{tmp_path}/smoke/runs/crl_4c_pd5/seed0/metrics.csv"]
    assert "crl_4c_pd5_r2 (seeds 0, 1)" in aggregate.describe_missing(missing)


def test_mean_std_over_seeds_by_hand(tmp_path):
    paths = [write_run(tmp_path, "smoke", "crl_4c_pd5", s, offset=off)
             for s, off in ((0, 0.0), (1, 0.2), (2, 0.4))]
    paths.append(write_run(tmp_path, "smoke", "ppo_4c_pd5", 0))
    table = aggregate.figure_table("fig6", paths)
    assert list(table.columns) == aggregate.COLUMNS

    row = table[(table.experiment == "crl_4c_pd5") & (table.metric == "reward") & (table.env_steps == 2000)]
    values = np.array([1.0, 1.2, 1.4])
    assert row["mean"].item() == pytest.approx(values.mean())
    assert row["std"].item() == pytest.approx(values.std(ddof=1))
    assert row["n_seeds"].item() == 3

    # One seed: std is 0, not NaN. PPO has no critic diagnostics: no rows, not empty ones.
    ppo = table[table.experiment == "ppo_4c_pd5"]
    assert (ppo["n_seeds"] == 1).all() and (ppo["std"] == 0).all()
    assert "critic_accuracy" not in set(ppo.metric)
    assert {"critic_accuracy", "shortcut_accuracy", "distance_ratio"} <= set(table.metric)

    # A NaN (sps before training) is dropped, not averaged.
    sps = table[(table.experiment == "crl_4c_pd5") & (table.metric == "sps")]
    assert list(sps.env_steps) == [1000, 2000]
    assert table[["mean", "std"]].notna().all().all()


def test_experiments_outside_the_figure_are_ignored_and_order_follows_registry(tmp_path):
    paths = [write_run(tmp_path, "smoke", e, 0) for e in ("ppo_4c_pd5", "crl_3c_raw", "crl_4c_pd5_r2")]
    table = aggregate.figure_table("fig6", paths)
    assert list(dict.fromkeys(table.experiment)) == ["crl_4c_pd5_r2", "ppo_4c_pd5"]


def test_cli_writes_the_csv(tmp_path, capsys):
    paths = [str(write_run(tmp_path, "smoke", "crl_4c_pd5", s)) for s in (0, 1)]
    out = tmp_path / "fig6.csv"
    assert aggregate.main(["--figure", "fig6", "--out", str(out), *paths]) == 0
    table = pd.read_csv(out)
    assert list(table.columns) == aggregate.COLUMNS and (table.n_seeds == 2).all()
    assert "no runs yet for crl_4c_pd5_r2" in capsys.readouterr().err
    # No runs at all (train=false on a fresh clone): a header-only CSV.
    assert aggregate.main(["--figure", "fig6", "--out", str(out)]) == 0
    assert list(pd.read_csv(out).columns) == aggregate.COLUMNS
