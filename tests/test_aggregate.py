"""repro.pipeline.aggregate: mean/std over seeds (hand-computed), complete runs only, the registry's
grid (repro.pipeline.run_plan), and the divergence rule in the figure CSV."""

import numpy as np
import pandas as pd
import pytest

from repro.pipeline import aggregate, run_plan
from repro import contracts
from repro.runs import formats
from repro.runs.folder import RunFolder
from repro.registry.experiments import EXPERIMENTS, FIGURES, SCALES, experiments_for, seeds_for

SMOKE = SCALES["smoke"]
STEPS = [0, SMOKE.env_steps // 2, SMOKE.env_steps]
CRL_EXTRA = ("critic_accuracy", "shortcut_accuracy", "distance_ratio")


def write_run(root, scale, experiment, seed, offset=0.0, steps=STEPS, override=None, done=True):
    """A synthetic complete run folder (metrics.csv with CRL columns only for CRL, run.json)
    published as a trained run is; `override` sets cells: {(row, column): value}."""
    crl = EXPERIMENTS[experiment].agent == "crl"
    columns = list(contracts.SHARED_COLUMNS) + (list(CRL_EXTRA) if crl else [])
    rows = []
    for i, step in enumerate(steps):
        frac = i / (len(steps) - 1)
        row = {"env_steps": step, "raw_steps": 5 * step, "reward": frac + offset,
               "success": 0.5 * frac + offset, "easy_success": min(1.0, 0.8 * frac + offset),
               "sps": None if i == 0 else 1000.0 + offset}
        if crl:
            row.update(critic_accuracy=0.5 + offset, shortcut_accuracy=0.9, distance_ratio=2.0 + offset)
        rows.append(row)
    for (i, column), value in (override or {}).items():
        rows[i][column] = value
    folder = contracts.run_dir(scale, experiment, seed, root)
    status = RunFolder(folder, contracts.Identity(scale, experiment, seed)).write_run(rows, columns, device="cpu", git={"commit": "abc123def4567890"}, wall_s=1.5)
    assert status.done == done, status.describe()
    return folder


def test_planned_runs_are_the_registry_grid():
    for scale in SCALES:
        for figure in FIGURES:
            planned = run_plan.planned_runs([figure], scale)
            assert planned == [(e, s) for e in experiments_for(figure) for s in seeds_for(e, scale)]


def test_runs_shared_by_figures_are_planned_once():
    planned = run_plan.planned_runs(list(FIGURES), "paper")
    assert len(planned) == len(set(planned))
    expected = {(e, s) for f in FIGURES for e in FIGURES[f] for s in seeds_for(e, "paper")}
    assert set(planned) == expected
    assert run_plan.planned_seeds("stablecrl_scaled_5c_raw", "paper") == list(range(10))
    assert run_plan.planned_seeds("crl_5c_raw", "paper") == [0, 1, 2]
    assert run_plan.planned_seeds("crl_4c_pd5", "smoke", 4) == [0, 1, 2, 3]
    with pytest.raises(ValueError):
        run_plan.planned_seeds("crl_4c_pd5", "smoke", 0)


def test_survey_sees_done_and_missing_runs(tmp_path):
    write_run(tmp_path, "smoke", "crl_4c_pd5", 0)
    (tmp_path / "smoke/runs/crl_4c_pd5_r2/seed0").mkdir(parents=True)  # empty: absent
    found = run_plan.survey(["fig6"], "smoke", root=tmp_path)
    assert found[("crl_4c_pd5", 0)].done
    assert found[("crl_4c_pd5", 1)].state == found[("crl_4c_pd5_r2", 0)].state == "absent"
    assert sum(s.done for s in found.values()) == 1
    assert "crl_4c_pd5_r2 (seeds 0, 1)" in run_plan.describe_runs(
        [k for k, s in found.items() if not s.done])


def test_mean_std_over_seeds_by_hand(tmp_path):
    folders = [write_run(tmp_path, "smoke", "crl_4c_pd5", s, offset=off)
               for s, off in ((0, 0.0), (1, 0.2), (2, 0.4))]
    folders.append(write_run(tmp_path, "smoke", "ppo_4c_pd5", 0))
    table = aggregate.figure_table("fig6", folders)
    assert list(table.columns) == aggregate.COLUMNS

    last = STEPS[-1]
    row = table[(table.experiment == "crl_4c_pd5") & (table.metric == "reward") & (table.env_steps == last)]
    values = np.array([1.0, 1.2, 1.4])
    assert row["mean"].item() == pytest.approx(values.mean())
    assert row["std"].item() == pytest.approx(values.std(ddof=1))
    assert row["n_seeds"].item() == 3 and row["diverged"].item() == ""

    # One seed has no spread: std is empty (no band), never a zero-width band.
    ppo = table[table.experiment == "ppo_4c_pd5"]
    assert (ppo["n_seeds"] == 1).all() and ppo["std"].isna().all()
    assert "critic_accuracy" not in set(ppo.metric)
    assert set(CRL_EXTRA) <= set(table.metric)

    # sps is not measured before training (an empty cell): no row, not a zero.
    sps = table[(table.experiment == "crl_4c_pd5") & (table.metric == "sps")]
    assert list(sps.env_steps) == STEPS[1:]


def test_diverged_seed_keeps_its_last_finite_value_and_is_named(tmp_path, capsys):
    """Seed 1's reward is NaN from the middle evaluation on and inf at the end: it still
    counts (n_seeds 3), with its last finite reward (0.2 at step 0) in both later points."""
    folders = [write_run(tmp_path, "smoke", "crl_4c_pd5", 0),
               write_run(tmp_path, "smoke", "crl_4c_pd5", 1, offset=0.2,
                         override={(1, "reward"): float("nan"), (2, "reward"): float("inf")}),
               write_run(tmp_path, "smoke", "crl_4c_pd5", 2, offset=0.4)]
    assert "nan" in (tmp_path / "smoke/runs/crl_4c_pd5/seed1/metrics.csv").read_text()
    out = tmp_path / "fig6.csv"
    assert aggregate.main(["--figure", "fig6", "--scale", "smoke", "--out", str(out), *folders]) == 0
    log = capsys.readouterr().err
    assert "DIVERGED crl_4c_pd5 seed 1 diverged at env_steps 2,000 (non-finite reward)" in log
    table = pd.read_csv(out, dtype={"diverged": str})
    table["diverged"] = table["diverged"].fillna("")
    reward = table[(table.experiment == "crl_4c_pd5") & (table.metric == "reward")].set_index("env_steps")
    for step, own in ((STEPS[1], 0.5), (STEPS[2], 1.0)):
        expected = np.array([own, 0.2, own + 0.4])  # seed 1 carries its step-0 reward
        assert reward.loc[step, "mean"] == pytest.approx(expected.mean())
        assert reward.loc[step, "std"] == pytest.approx(expected.std(ddof=1))
        assert reward.loc[step, "n_seeds"] == 3 and reward.loc[step, "diverged"] == "1"
    assert reward.loc[0, "diverged"] == ""
    # the seed is named diverged in every metric from that evaluation on, not only in reward
    success = table[(table.experiment == "crl_4c_pd5") & (table.metric == "success")].set_index("env_steps")
    assert list(success["diverged"]) == ["", "1", "1"]


def test_only_complete_runs_of_one_scale_each_once(tmp_path):
    good = write_run(tmp_path, "smoke", "crl_4c_pd5", 0)
    with pytest.raises(formats.RunError, match="given twice"):
        aggregate.figure_table("fig6", [good, f"{good}/metrics.csv"])
    other = write_run(tmp_path, "gpu", "crl_4c_pd5", 1, steps=[0, 1000, SCALES["gpu"].env_steps])
    with pytest.raises(formats.RunError, match="several scales"):
        aggregate.figure_table("fig6", [good, other])
    with pytest.raises(formats.RunError, match="of scale gpu, not smoke"):
        aggregate.figure_table("fig6", [other], scale="smoke")
    short = write_run(tmp_path, "smoke", "crl_4c_pd5", 2, steps=[0, 1000], done=False)  # budget
    with pytest.raises(formats.RunError, match=r"incomplete.*reached 1,000 of the smoke scale's 4,000"):
        aggregate.figure_table("fig6", [good, short])


def test_experiments_outside_the_figure_are_ignored_and_order_follows_registry(tmp_path):
    folders = [write_run(tmp_path, "smoke", e, 0) for e in ("ppo_4c_pd5", "crl_3c_raw", "crl_4c_pd5_r2")]
    table = aggregate.figure_table("fig6", folders)
    assert list(dict.fromkeys(table.experiment)) == ["crl_4c_pd5_r2", "ppo_4c_pd5"]


def test_cli_writes_the_csv(tmp_path, capsys):
    folders = [write_run(tmp_path, "smoke", "crl_4c_pd5", s) for s in (0, 1)]
    out = tmp_path / "fig6.csv"
    assert aggregate.main(["--figure", "fig6", "--out", str(out), *folders]) == 0
    table = pd.read_csv(out)
    assert list(table.columns) == aggregate.COLUMNS and (table.n_seeds == 2).all()
    assert "no runs yet for crl_4c_pd5_r2" in capsys.readouterr().err
    # No runs at all (train=false on a fresh clone): a header-only CSV.
    assert aggregate.main(["--figure", "fig6", "--out", str(out)]) == 0
    assert list(pd.read_csv(out).columns) == aggregate.COLUMNS
