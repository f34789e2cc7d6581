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


# ---------------------------------------------------------------- bad input at the door


# FAULT: `--set` learning_rate=nan / inf / -1, num_minibatches=0 / -4, discount=5, clip_epsilon=-1, num_epochs=0, width=1e9, env_steps=1e30, pd_steps=0, num_cubes=0, episode_steps=0, goal=../../etc, experiment=x | exit 2 naming the field and its range (docs/interfaces.md, "--set ranges"), nothing created or compiled
@pytest.mark.parametrize("item, says", [
    ("learning_rate=nan", "learning_rate=nan must be finite, (0, 1]"),
    ("learning_rate=inf", "must be finite"),
    ("learning_rate=-1", "learning_rate=-1.0 must be (0, 1]"),
    ("num_minibatches=0", "num_minibatches=0 must be [1,"),
    ("num_minibatches=-4", "num_minibatches=-4 must be [1,"),
    ("num_minibatches=3", "must be divisible by num_minibatches"),
    ("discount=5", "discount=5.0 must be (0, 1]"),
    ("clip_epsilon=-1", "clip_epsilon=-1.0 must be (0, 10]"),
    ("num_epochs=0", "num_epochs=0 must be [1, 1000]"),
    ("width=1e9", "width=1000000000 must be [1, 16384]"),
    ("env_steps=1e30", "must be [1, 1000000000000]"),
    ("pd_steps=0", "pd_steps=0 must be [1, 100]"),
    ("num_cubes=0", "num_cubes=0 must be [1, 9]"),
    ("episode_steps=0", "episode_steps=0 must be [1, 100000] or none"),
    ("goal=../../etc", "goal='../../etc' must be one of tower"),
    ("experiment=x", "not settable"),
])
def test_set_values_outside_their_range_stop_at_the_door(tmp_path, capsys, monkeypatch, item, says):
    from repro import training

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(training, "make_agent", lambda *a, **k: pytest.fail("an agent was built"))
    with pytest.raises(SystemExit) as exit_:
        cli.main(["train", "--experiment", EXPERIMENT, "--seed", "0", "--scale", SCALE,
                  "--out", "variant", "--set", item])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and says in err, err
    assert list(tmp_path.iterdir()) == []


def test_every_registry_config_is_inside_the_set_ranges():
    from repro import config, experiments
    from repro.agents import registry

    for name in registry.AGENTS:
        fields = {f.name for f in __import__("dataclasses").fields(registry.get(name).config_class)}
        assert fields <= set(config.RANGES), f"fields of {name} without a range: {fields - set(config.RANGES)}"
    for experiment in experiments.EXPERIMENTS:
        for scale in experiments.SCALES:
            assert config.set_problems(config.resolve(experiment, scale).agent) == [], (experiment, scale)


# FAULT: `--seeds 0-4294967296` (MemoryError), `--seeds 0-30000000` (hung at 3 GB) | exit 2 at once: bounds and the group size (multiseed.MAX_GROUP) are checked before the range is expanded
@pytest.mark.parametrize("seeds, says", [
    ("0-4294967296", "below 2**32"), ("0-30000000", "30,000,001 seeds, more than the 1024"),
    ("0-99999999999999999999999", "use a range"), ("5-1", "below the start"), ("0-2,1", "twice"),
])
def test_seed_ranges_are_checked_before_expansion(tmp_path, capsys, monkeypatch, seeds, says):
    import time

    monkeypatch.chdir(tmp_path)
    start = time.perf_counter()
    with pytest.raises(SystemExit) as exit_:
        cli.main(["train", "--experiment", EXPERIMENT, "--seeds", seeds, "--scale", SCALE])
    assert exit_.value.code == 2 and says in capsys.readouterr().err
    assert time.perf_counter() - start < 5 and list(tmp_path.iterdir()) == []
