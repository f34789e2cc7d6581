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


# ---------------------------------------------------------------- malformed files

BUDGET = 4000


def rows(success=(0.0, 0.1, 0.2), steps=None):
    budget = runs.experiments.SCALES[SCALE].env_steps
    steps = steps or (0, budget // 2, budget)
    return [{"env_steps": s, "raw_steps": 5 * s, "reward": 0.1 * i, "success": r,
             "easy_success": r, "sps": None if i == 0 else 900.0}
            for i, (s, r) in enumerate(zip(steps, success))]


def complete_run(root: Path, seed: int = 0, experiment: str = EXPERIMENT, **record) -> Path:
    folder = Path(runs.run_dir(SCALE, experiment, seed, root / "results"))
    status = runs.write_run(folder, Identity(SCALE, experiment, seed), rows(), **record)
    assert status.done, status.reasons
    return folder


def rewrite_record(folder: Path, **fields) -> None:
    import json

    record = json.loads((folder / runs.MANIFEST).read_text())
    record.update(fields)
    for key in [k for k, v in fields.items() if v is DROP]:
        del record[key]
    (folder / runs.MANIFEST).write_text(json.dumps(record))


DROP = object()


# FAULT: run.json with `files` "abc" or a list, `config` [1, 2], `config.experiment` not a mapping, no `files` nor `num_evals`, `num_evals` "3", `seed` "0", a `columns` entry metrics.csv lacks | `invalid` naming run.json's field; `repro status`, `python -m repro.runs` and the dry run keep going
@pytest.mark.parametrize("fields, says", [
    ({"files": "abc"}, "files 'abc' is not a mapping"),
    ({"files": ["metrics.csv"]}, "is not a mapping"),
    ({"files": {"metrics.csv": "md5:0"}}, "is not a sha256"),
    ({"files": {"../metrics.csv": "sha256:" + "0" * 64}}, "not a file name"),
    ({"config": [1, 2]}, "config [1, 2] is not a mapping"),
    ({"config": {"experiment": "x"}}, "config.experiment 'x' is not a mapping"),
    ({"files": DROP, "num_evals": DROP}, "files None is not a mapping"),
    ({"num_evals": "3"}, "num_evals '3' is not a whole number"),
    ({"seed": "0"}, "seed '0' is not an integer"),
    ({"scale": ["smoke"]}, "is not a name"),
    ({"columns": [*runs.SHARED_COLUMNS, "policy_loss"]}, "lacks the columns ['policy_loss']"),
], ids=["files-str", "files-list", "digest", "files-path", "config-list", "experiment-str",
        "no-manifest", "num-evals-str", "seed-str", "scale-list", "columns"])
def test_malformed_run_json_is_invalid_never_a_crash(tmp_path, fields, says, capsys):
    folder = complete_run(tmp_path)
    rewrite_record(folder, **fields)
    status = runs.inspect(folder)
    assert status.state == "invalid" and says in "; ".join(status.reasons), status.reasons
    assert runs.main([str(folder)]) == 1 and "invalid" in capsys.readouterr().out
    from repro import status as status_table

    assert "| smoke |" in status_table.table(tmp_path / "results")


# FAULT: metrics.csv with `success` 7.0 or `easy_success` -0.5 | `invalid` naming the file, line and column
@pytest.mark.parametrize("column, value", [("success", 7.0), ("easy_success", -0.5)])
def test_rates_outside_0_1_are_invalid(tmp_path, column, value):
    folder = complete_run(tmp_path)
    table = rows()
    table[-1][column] = value
    (folder / runs.METRICS).write_text(runs.metrics_csv(table, list(runs.SHARED_COLUMNS)))
    rewrite_record(folder, files={runs.METRICS: runs.sha256_file(folder / runs.METRICS)})
    status = runs.inspect(folder)
    assert status.state == "invalid"
    assert f"line 4, column {column}" in status.reasons[0] and "[0, 1]" in status.reasons[0]


# FAULT: a complete seed whose last evaluation has `reward` NaN (manifest updated) | named diverged in every metric of the figure CSV, the log, and provenance
def test_a_nan_in_any_column_marks_the_seed_diverged_everywhere(tmp_path):
    import math

    from repro import aggregate, provenance

    budget = runs.experiments.SCALES[SCALE].env_steps
    folders = []
    for seed in (0, 1):
        table = rows()
        if seed == 0:
            table[-1]["reward"] = math.nan
        folder = Path(runs.run_dir(SCALE, "crl_4c_pd5", seed, tmp_path / "results"))
        assert runs.write_run(folder, Identity(SCALE, "crl_4c_pd5", seed), table).done
        folders.append(folder)
    figure, notes = aggregate.figure_table_and_notes("fig4", folders)
    last = figure[figure.env_steps == budget]
    assert set(last["diverged"]) == {"0"} and set(last["n_seeds"]) == {2}
    assert "crl_4c_pd5 seed 0 diverged at env_steps 4,000 (non-finite reward)" in notes[0]
    row = provenance.provenance_row(SCALE, "crl_4c_pd5", 0, root=str(tmp_path / "results"))
    assert row["status"] == "done" and "diverged at env_steps 4,000" in row["diverged"]
