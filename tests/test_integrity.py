"""Runs that survive the workflow engine, code changes and untrusted files (issue 23).

Each test is one fault a careful or hostile user found; `docs/interfaces.md`'s fault table
is generated from the FAULT lines of this file (`python -m repro.faults_table`, checked by
`test_the_fault_table_is_generated_from_the_tests`). Cheap by design: synthetic run
folders, refusals that stop before anything compiles, one Snakemake run of a job that fails.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from repro import cli, multiseed, runs
from repro.contracts import Identity

SCALE = "smoke"
EXPERIMENT = "ppo_1c_pd5"


@pytest.fixture
def no_training(monkeypatch):
    """The drivers go as far as locking and claiming the folders, then stop: what they
    would train is recorded instead."""
    trained = []

    def group(resolved, seeds, dirs, say):
        trained.append(sorted(map(str, dirs.values())))
        return {s: [] for s in seeds}

    monkeypatch.setattr(multiseed, "_train_group", group)
    return trained


# FAULT: `--out-root elsewhere/runs` with --seeds | trains there: only folders under a results root are the layout
def test_out_root_anywhere_trains(tmp_path, no_training, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for root in ("elsewhere/runs", str(tmp_path / "out" / "runs"), "gpu/runs"):
        assert cli.main(["train", "--experiment", EXPERIMENT, "--seeds", "0-1", "--scale", SCALE,
                         "--out-root", root, "--quiet"]) == 0
        assert no_training[-1] == [str(Path(root) / EXPERIMENT / f"seed{s}") for s in (0, 1)]
    assert runs.identity_of(tmp_path / "elsewhere/runs" / EXPERIMENT / "seed0") is None
    assert runs.identity_of(tmp_path / "results/smoke/runs" / EXPERIMENT / "seed0") == \
        Identity(SCALE, EXPERIMENT, 0)


# FAULT: `--out-root` with `--seed` | exit 2 naming --seeds (was silently ignored)
def test_out_root_with_one_seed_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        cli.main(["train", "--experiment", EXPERIMENT, "--seed", "0", "--scale", SCALE,
                  "--out-root", "elsewhere"])
    assert exit_.value.code == 2 and "--seeds" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
