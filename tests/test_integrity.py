"""Runs that survive the workflow engine, code changes and untrusted files (issue 23).

Each test is one fault a careful or hostile user found; `docs/interfaces.md`'s fault table
is generated from the FAULT lines of this file (`python -m repro.faults_table`, checked by
`test_the_fault_table_is_generated_from_the_tests`). Cheap by design: synthetic run
folders, refusals that stop before anything compiles, one Snakemake run of a job that fails.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from repro.gpu import calibration
from repro import cli, contracts
from repro.runs import done_rule, formats
from repro.runs.folder import RunFolder
from repro.registry import experiments
from repro.pipeline import run_plan
from repro.driver import training
from repro.contracts import Identity

SCALE = "smoke"
EXPERIMENT = "ppo_1c_pd5"


@pytest.fixture
def no_training(monkeypatch):
    """The drivers go as far as locking and claiming the folders, then stop: what they
    would train is recorded instead."""
    trained = []

    def group(request, *args):
        trained.append(sorted(map(str, request.folders.values())))
        return {s: [] for s in request.seeds}

    monkeypatch.setattr(training, "_train", group)
    return trained


# FAULT: `--out-root elsewhere/runs` with --seeds | trains there: only folders under a results root are the layout
def test_out_root_anywhere_trains(tmp_path, no_training, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for root in ("elsewhere/runs", str(tmp_path / "out" / "runs"), "gpu/runs"):
        assert cli.main(["train", "--experiment", EXPERIMENT, "--seeds", "0-1", "--scale", SCALE,
                         "--out-root", root, "--quiet"]) == 0
        assert no_training[-1] == [str(Path(root) / EXPERIMENT / f"seed{s}") for s in (0, 1)]
    assert contracts.identity_of(tmp_path / "elsewhere/runs" / EXPERIMENT / "seed0") is None
    assert contracts.identity_of(tmp_path / "results/smoke/runs" / EXPERIMENT / "seed0") == \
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
    budget = experiments.SCALES[SCALE].env_steps
    steps = steps or (0, budget // 2, budget)
    return [{"env_steps": s, "raw_steps": 5 * s, "reward": 0.1 * i, "success": r,
             "easy_success": r, "sps": None if i == 0 else 900.0}
            for i, (s, r) in enumerate(zip(steps, success))]


def complete_run(root: Path, seed: int = 0, experiment: str = EXPERIMENT, **record) -> Path:
    folder = Path(contracts.run_dir(SCALE, experiment, seed, root / "results"))
    status = RunFolder(folder, Identity(SCALE, experiment, seed)).write_run(rows(), **record)
    assert status.done, status.reasons
    return folder


def rewrite_record(folder: Path, **fields) -> None:
    import json

    record = json.loads((folder / contracts.MANIFEST).read_text())
    record.update(fields)
    for key in [k for k, v in fields.items() if v is DROP]:
        del record[key]
    (folder / contracts.MANIFEST).write_text(json.dumps(record))


DROP = object()


# FAULT: run.json with `files` "abc" or a list, `config` [1, 2], `config.experiment` not a mapping, no `files` nor `num_evals`, `num_evals` "3", `seed` "0", a `columns` entry metrics.csv lacks | `invalid` naming run.json's field; `repro status`, `python -m repro.runs.done_rule` and the dry run keep going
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
    ({"columns": [*contracts.SHARED_COLUMNS, "policy_loss"]}, "lacks the columns ['policy_loss']"),
], ids=["files-str", "files-list", "digest", "files-path", "config-list", "experiment-str",
        "no-manifest", "num-evals-str", "seed-str", "scale-list", "columns"])
def test_malformed_run_json_is_invalid_never_a_crash(tmp_path, fields, says, capsys):
    folder = complete_run(tmp_path)
    rewrite_record(folder, **fields)
    status = done_rule.inspect_run(folder)
    assert status.state == "invalid" and says in "; ".join(status.reasons), status.reasons
    assert done_rule.main([str(folder)]) == 1 and "invalid" in capsys.readouterr().out
    from repro.pipeline import status as status_table

    assert "| smoke |" in status_table.table(tmp_path / "results")


# FAULT: metrics.csv with `success` 7.0 or `easy_success` -0.5 | `invalid` naming the file, line and column
@pytest.mark.parametrize("column, value", [("success", 7.0), ("easy_success", -0.5)])
def test_rates_outside_0_1_are_invalid(tmp_path, column, value):
    folder = complete_run(tmp_path)
    table = rows()
    table[-1][column] = value
    (folder / contracts.METRICS).write_text(formats.metrics_csv(table, list(contracts.SHARED_COLUMNS)))
    rewrite_record(folder, files={contracts.METRICS: formats.sha256_file(folder / contracts.METRICS)})
    status = done_rule.inspect_run(folder)
    assert status.state == "invalid"
    assert f"line 4, column {column}" in status.reasons[0] and "[0, 1]" in status.reasons[0]


# FAULT: a complete seed whose last evaluation has an empty `reward` cell (what pandas writes for NaN; manifest hash kept true) was read as "missing": the figure's last point fell from 3 seeds to 2, nothing said | `invalid` naming the file, line and column; no figure, status or aggregate reads it as complete
@pytest.mark.parametrize("column", ["reward", "success", "easy_success", "raw_steps"])
def test_an_empty_shared_metric_cell_is_invalid(tmp_path, column):
    from repro.pipeline import aggregate

    folder = complete_run(tmp_path)
    text = formats.metrics_csv(rows(), list(contracts.SHARED_COLUMNS)).splitlines()
    header = text[0].split(",")
    last = text[-1].split(",")
    last[header.index(column)] = ""
    (folder / contracts.METRICS).write_text("\n".join(text[:-1] + [",".join(last)]) + "\n")
    rewrite_record(folder, files={contracts.METRICS: formats.sha256_file(folder / contracts.METRICS)})
    status = done_rule.inspect_run(folder)
    assert status.state == "invalid", status.reasons
    assert f"metrics.csv: line 4, column {column}: empty" in status.reasons[0]
    with pytest.raises(Exception, match=f"line 4, column {column}"):
        aggregate.figure_table_and_notes("fig4", [folder])
    # the row before training may leave sps empty: that is "not measured", not broken
    table = rows()
    assert table[0]["sps"] is None and formats.parse_metrics(
        formats.metrics_csv(table, list(contracts.SHARED_COLUMNS))).rows[0]["sps"] is None


# FAULT: a complete seed whose last evaluation has `reward` NaN (manifest updated) | named diverged in every metric of the figure CSV, the log, and provenance
def test_a_nan_in_any_column_marks_the_seed_diverged_everywhere(tmp_path):
    import math

    from repro.pipeline import aggregate, provenance

    budget = experiments.SCALES[SCALE].env_steps
    folders = []
    for seed in (0, 1):
        table = rows()
        if seed == 0:
            table[-1]["reward"] = math.nan
        folder = Path(contracts.run_dir(SCALE, "crl_4c_pd5", seed, tmp_path / "results"))
        assert RunFolder(folder, Identity(SCALE, "crl_4c_pd5", seed)).write_run(table).done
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
    from repro.driver import training

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(training, "make_agent", lambda *a, **k: pytest.fail("an agent was built"))
    with pytest.raises(SystemExit) as exit_:
        cli.main(["train", "--experiment", EXPERIMENT, "--seed", "0", "--scale", SCALE,
                  "--out", "variant", "--set", item])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and says in err, err
    assert list(tmp_path.iterdir()) == []


# FAULT: `--out results/smoke/runs/ppo_1c_pd5/seed0/variant` (an override run inside a run folder of the layout), or inside any folder holding a run.json | exit 2 naming the enclosing run folder, nothing created
def test_a_run_folder_inside_a_run_folder_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    outside = complete_run(tmp_path / "copy")  # copy/results/...: a run folder with run.json
    for out in (f"results/{SCALE}/runs/{EXPERIMENT}/seed0/variant", str(outside / "variant" / "deeper")):
        with pytest.raises(SystemExit) as exit_:
            cli.main(["train", "--experiment", EXPERIMENT, "--seed", "0", "--scale", SCALE,
                      "--out", out, "--set", "learning_rate=3e-4"])
        err = capsys.readouterr().err
        assert exit_.value.code == 2 and "is inside the run folder" in err, err
    assert not (tmp_path / "results").exists() and not (outside / "variant").exists()


def test_every_registry_config_is_inside_the_set_ranges():
    from repro.registry import config, experiments
    from repro.agents import registry

    for name in registry.AGENTS:
        fields = set(config.settable_names(registry.get(name).config_class))  # the task's too
        assert {"num_cubes", "auto_reset", "width"} <= fields
        ranged = set(config.RANGES) | set(getattr(registry.get(name).config_class, "field_ranges", {}))
        assert fields <= ranged, f"fields of {name} without a range: {fields - ranged}"
    for experiment in experiments.EXPERIMENTS:
        for scale in experiments.SCALES:
            assert config.set_problems(config.resolve(experiment, scale).agent) == [], (experiment, scale)


# FAULT: `--seeds 0-4294967296` (MemoryError), `--seeds 0-30000000` (hung at 3 GB) | exit 2 at once: bounds and the group size (run_request.MAX_GROUP) are checked before the range is expanded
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


def test_a_campaign_seed_count_is_capped(capsys):
    from repro.gpu import campaign

    with pytest.raises(SystemExit) as exit_:
        campaign.main(["--scale", SCALE, "--experiments", EXPERIMENT, "--seeds", "30000000",
                       "--budget-minutes", "1", "--dry-run"])
    assert exit_.value.code == 2 and f"--seeds must be <= {run_plan.MAX_SEEDS}" in capsys.readouterr().err
    with pytest.raises(ValueError, match="seeds must be 1 <= seeds <= 1000"):
        run_plan.planned_seeds(EXPERIMENT, SCALE, 1001)


# ---------------------------------------------------------------- eval and render read only what run.json lists


def run_with_policy(root: Path, policy: bytes = b"the kept policy") -> Path:
    folder = Path(contracts.run_dir(SCALE, EXPERIMENT, 0, root / "results"))
    body = {"experiment": EXPERIMENT, "seed": 0, "scale": SCALE, "num_evals": 3,
            "columns": list(contracts.SHARED_COLUMNS)}
    with RunFolder(folder).locked():
        RunFolder(folder).publish({contracts.METRICS: formats.metrics_csv(rows(), list(contracts.SHARED_COLUMNS)),
                              "policy.msgpack": policy}, body)
    assert done_rule.inspect_run(folder).done
    return folder


# FAULT: `repro eval`/`render` of a folder whose policy.msgpack is not the one run.json lists (an archive extracted over an older run), or of a folder that is not complete | exit 2 naming both hashes or the folder's state; nothing evaluated
@pytest.mark.parametrize("command", ["eval", "render"])
def test_eval_and_render_refuse_a_policy_run_json_does_not_list(tmp_path, capsys, command):
    folder = run_with_policy(tmp_path)
    extra = ["--out", str(tmp_path / "e.gif")] if command == "render" else []
    (folder / "policy.msgpack").write_bytes(b"an older run's policy")
    with pytest.raises(SystemExit) as exit_:
        cli.main([command, "--run", str(folder), *extra])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "is not the policy run.json lists" in err and "sha256:" in err
    (folder / "policy.msgpack").unlink()
    with pytest.raises(SystemExit):
        cli.main([command, "--run", str(folder), *extra])
    assert "missing; run.json lists it" in capsys.readouterr().err
    (folder / contracts.METRICS).write_text("env_steps\n")
    with pytest.raises(SystemExit):
        cli.main([command, "--run", str(folder), *extra])
    assert "only a complete run's policy is evaluated" in capsys.readouterr().err


# FAULT: a policy file without config or with unknown config fields | exit 2 "malformed policy file", no traceback
def test_a_malformed_policy_file_is_a_usage_error(tmp_path, capsys):
    import flax.serialization

    folder = run_with_policy(tmp_path, flax.serialization.msgpack_serialize({"format": 1, "seed": 0}))
    with pytest.raises(SystemExit) as exit_:
        cli.main(["eval", "--run", str(folder)])
    assert exit_.value.code == 2 and "malformed policy file" in capsys.readouterr().err


# FAULT: `repro eval --run A --json B/run.json` (another complete run's manifest) | exit 2 before evaluating: --json may not name a file inside a run folder
def test_eval_json_refuses_paths_inside_run_folders(tmp_path, capsys):
    folder = run_with_policy(tmp_path)
    before = (folder / contracts.MANIFEST).read_bytes()
    for target in (folder / contracts.MANIFEST, folder / "sub" / "report.json"):
        with pytest.raises(SystemExit) as exit_:
            cli.main(["eval", "--run", str(folder), "--json", str(target)])
        assert exit_.value.code == 2 and "is inside the run folder" in capsys.readouterr().err
    assert (folder / contracts.MANIFEST).read_bytes() == before


# ---------------------------------------------------------------- repro import


def tar_of(path: Path, members: dict, links: dict | None = None) -> Path:
    """A tar.gz with `members` (name -> bytes) and symbolic `links` (name -> target)."""
    import io
    import tarfile

    with tarfile.open(path, "w:gz") as tar:
        for name, data in members.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
        for name, target in (links or {}).items():
            info = tarfile.TarInfo(name)
            info.type, info.linkname = tarfile.SYMTYPE, target
            tar.addfile(info)
    return path


def run_members(folder: Path, root: Path, names=("metrics.csv", "run.json", "policy.msgpack")) -> dict:
    rel = folder.relative_to(root).as_posix()
    return {f"{rel}/{n}": (folder / n).read_bytes() for n in names}


# FAULT: a crafted archive with `../`, absolute, symlink, hard-link or device members, or files outside a run folder | `repro import` refuses the whole archive (exit 2) naming each member; nothing is written
@pytest.mark.parametrize("members, links, says", [
    ({"../evil": b"x"}, None, "'../evil': a name with '..'"),
    ({"smoke/runs/ppo_1c_pd5/seed0/../../../../x": b"x"}, None, "a name with '..'"),
    ({"/etc/evil": b"x"}, None, "'/etc/evil': an absolute name"),
    ({}, {"smoke/runs/ppo_1c_pd5/seed0/metrics.csv": "/etc/passwd"}, "a link (to '/etc/passwd')"),
    ({"README.md": b"x"}, None, "a file outside a run folder"),
    ({"smoke/runs/ppo_1c_pd5/seed0/.lock": b"x"}, None, "a file a run folder does not hold"),
    ({"smoke/runs/ppo_1c_pd5/seed0/checkpoint.ckpt": b"x"}, None, "a file a run folder does not hold"),
    ({"smoke/runs/not_an_experiment/seed0/metrics.csv": b"x"}, None, "a file outside a run folder"),
    ({"results/smoke/runs/ppo_1c_pd5/seed0/metrics.csv": b"x"}, None, "a file outside a run folder"),
], ids=["dotdot", "deep-dotdot", "absolute", "symlink", "outside", "lock", "checkpoint",
        "experiment", "prefixed"])
def test_import_refuses_a_crafted_archive_whole(tmp_path, capsys, members, links, says):
    good = complete_run(tmp_path / "src")
    archive = tar_of(tmp_path / "crafted.tar.gz",
                     {**run_members(good, tmp_path / "src" / "results", ("metrics.csv", "run.json")),
                      **members}, links)
    root = tmp_path / "dst" / "results"
    with pytest.raises(SystemExit) as exit_:
        cli.main(["import", str(archive), "--root", str(root)])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and says in err and "nothing was written" in err, err
    assert not (tmp_path / "dst").exists()
    assert not (tmp_path / "evil").exists() and not Path("/etc/evil").exists()


# FAULT: an archive whose policy.msgpack is not the one its run.json lists, or whose run is not complete | that run is refused (exit 1) naming the file and both hashes; the others are imported
def test_import_verifies_every_listed_hash(tmp_path, capsys):
    src = tmp_path / "src" / "results"
    good = run_with_policy(tmp_path / "src")
    members = run_members(good, src)
    members[f"{good.relative_to(src).as_posix()}/policy.msgpack"] = b"another run's policy"
    other = Path(contracts.run_dir(SCALE, "crl_4c_pd5", 1, src))
    assert RunFolder(other, Identity(SCALE, "crl_4c_pd5", 1)).write_run(rows()).done
    members.update(run_members(other, src, ("metrics.csv", "run.json")))
    archive = tar_of(tmp_path / "a.tar.gz", members)
    root = tmp_path / "dst" / "results"
    assert cli.main(["import", str(archive), "--root", str(root)]) == 1
    out = capsys.readouterr().out
    assert "refused" in out and "policy.msgpack is not the file its run.json lists" in out
    assert done_rule.inspect_run(root / "smoke/runs/crl_4c_pd5/seed1").done
    assert done_rule.inspect_run(root / "smoke/runs" / EXPERIMENT / "seed0").state == "absent"
    assert not list(root.glob(".import-*"))


# FAULT: importing over an existing complete run whose policy the archive left out (tar extraction left metrics/run.json new and policy.msgpack old) | a different complete run is kept unless --force; with --force every old file goes, so no stale policy stays beside the new run.json; an identical run is `unchanged`
def test_import_replaces_a_complete_run_only_if_identical_or_forced(tmp_path, capsys):
    root = tmp_path / "results"
    old = run_with_policy(tmp_path, policy=b"the old policy")
    before = {p.name: p.read_bytes() for p in old.iterdir() if p.is_file()}
    src = tmp_path / "other" / "results"
    new = Path(contracts.run_dir(SCALE, EXPERIMENT, 0, src))
    with RunFolder(new).locked():
        RunFolder(new).publish({contracts.METRICS: formats.metrics_csv(rows(success=(0.0, 0.5, 0.9)),
                                                          list(contracts.SHARED_COLUMNS)),
                           "policy.msgpack": b"the new policy"}, {"experiment": EXPERIMENT, "seed": 0, "scale": SCALE, "num_evals": 3})
    archive = tar_of(tmp_path / "a.tar.gz", run_members(new, src, ("metrics.csv", "run.json")))
    assert cli.main(["import", str(archive), "--root", str(root)]) == 1
    assert "pass --force" in capsys.readouterr().out
    assert {p.name: p.read_bytes() for p in old.iterdir() if p.is_file()} == before
    assert cli.main(["import", str(archive), "--root", str(root), "--force"]) == 0
    assert "replaced" in capsys.readouterr().out
    assert not (old / "policy.msgpack").exists() and done_rule.inspect_run(old).done
    assert (old / contracts.MANIFEST).read_bytes() == (new / contracts.MANIFEST).read_bytes()
    assert cli.main(["import", str(archive), "--root", str(root)]) == 0
    assert "unchanged" in capsys.readouterr().out


# FAULT: `repro import` into a run folder another process is writing | that run is refused naming the lock's holder; the folder is untouched
def test_import_never_touches_a_locked_folder(tmp_path, capsys):
    src = tmp_path / "src" / "results"
    good = complete_run(tmp_path / "src")
    archive = tar_of(tmp_path / "a.tar.gz", run_members(good, src, ("metrics.csv", "run.json")))
    root = tmp_path / "results"
    dst = Path(contracts.run_dir(SCALE, EXPERIMENT, 0, root))
    with RunFolder(dst).locked():
        code = _import_in_child(archive, root)
    assert code == 1 and done_rule.inspect_run(dst).state == "absent"


def _import_in_child(archive: Path, root: Path) -> int:
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "repro", "import", str(archive), "--root", str(root)],
                          capture_output=True, text=True, timeout=300).returncode


# ---------------------------------------------------------------- the campaign owns nothing it has not locked


# FAULT: the campaign adopting a finished job into a run folder whose lock a live `repro train` holds (it renamed and deleted the folder, checkpoint included) | the folder is kept as it is, the job reports it; adoption writes under the same lock as `repro train`
def test_adopt_never_touches_a_locked_folder(tmp_path):
    from repro.gpu import campaign

    root = tmp_path / "results"
    staging = root / SCALE / ".campaign" / "job"
    src = Path(contracts.run_dir_in(staging, EXPERIMENT, 0))
    assert RunFolder(src, Identity(SCALE, EXPERIMENT, 0)).write_run(rows()).done
    dst = Path(contracts.run_dir(SCALE, EXPERIMENT, 0, root))
    with RunFolder(dst).locked():
        (dst / formats.CHECKPOINT_NAME).write_bytes(b"a live run's state")
        problems = campaign.adopt(campaign.Job(EXPERIMENT, [0], 0), SCALE, staging, root)
        assert problems and "being written by another process" in problems[0]
        assert (dst / formats.CHECKPOINT_NAME).read_bytes() == b"a live run's state"
        assert not (dst / contracts.MANIFEST).exists()
    assert campaign.adopt(campaign.Job(EXPERIMENT, [0], 0), SCALE, staging, root) == []
    assert done_rule.inspect_run(dst).done and not (dst / formats.CHECKPOINT_NAME).exists()


FAKE_JOB = """
import json, os, sys, time
from pathlib import Path
from repro import contracts
from repro.runs.folder import RunFolder
out, experiment, pid_file, config = sys.argv[1], sys.argv[2], sys.argv[3], json.loads(sys.argv[4])
Path(pid_file).write_text(str(os.getpid()))
if experiment == "crl_1c_pd5":
    time.sleep(600)  # the job still running when the campaign is stopped
budget = config["scale"]["env_steps"]
rows = [{"env_steps": s, "raw_steps": 5 * s, "reward": 0.1, "success": 0.1, "easy_success": 0.1,
         "sps": 9.0} for s in (0, budget // 2, budget)]
RunFolder(contracts.run_dir_in(out, experiment, 0), contracts.Identity("smoke", experiment, 0)).write_run(
    rows, config=config, compile_s=1.0, wall_s=2.0, train_s=1.0, eval_s=0.3)
"""


# FAULT: SIGTERM or SIGINT to `repro campaign` (children ran past the budget, a finished run was stranded in .campaign/, no archive) | running children are stopped with their process group, finished jobs are adopted, the archive is still written (campaign.json names the signal), exit 128 + signal
def test_sigterm_stops_the_children_adopts_and_packs(tmp_path, monkeypatch):
    import json
    import os
    import signal
    import sys
    import tarfile
    import threading
    import time

    from repro.gpu import campaign
    from repro.registry import config as run_config

    root = tmp_path / "results"
    pids = tmp_path / "pids"
    pids.mkdir()

    def command(job, scale, staging, slots_per_gpu, *_resume):  # stop_at, resume chunks
        config = run_config.resolve(job.experiment, scale).to_dict()
        return [sys.executable, "-c", FAKE_JOB, str(staging), job.experiment,
                str(pids / job.experiment), json.dumps(config)]

    monkeypatch.setattr(campaign, "job_command", command)
    monkeypatch.setattr(campaign, "slots", lambda k: ["cpu"])

    def stop_when_the_second_job_runs():
        deadline = time.monotonic() + 240
        while not (pids / "crl_1c_pd5").exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=stop_when_the_second_job_runs, daemon=True).start()
    archive = tmp_path / "out.tar.gz"
    code = campaign.main(["--scale", SCALE, "--experiments", "ppo_1c_pd5,crl_1c_pd5", "--seeds", "1",
                          "--root", str(root), "--archive", str(archive), "--budget-minutes", "5"])
    assert code == 128 + signal.SIGTERM
    sleeper = int((pids / "crl_1c_pd5").read_text())
    with pytest.raises(ProcessLookupError):
        os.kill(sleeper, 0)
    assert done_rule.inspect_run(root / SCALE / "runs/ppo_1c_pd5/seed0").done
    assert not (root / SCALE / ".campaign").exists()
    with tarfile.open(archive) as tar:
        names = tar.getnames()
        summary = json.load(tar.extractfile("campaign.json"))
    assert "smoke/runs/ppo_1c_pd5/seed0/metrics.csv" in names and summary["stopped_by"] == ["SIGTERM"]
    assert [j["state"] for j in summary["jobs"]] == ["done", "killed"]


# FAULT: a malformed `campaign_calibration.json` (an object, an entry with seeds 0, sps_per_seed "x" or NaN, no shape) raised TypeError / ZeroDivisionError | each bad entry is ignored with a warning naming the file and field; the good ones are used
def test_a_malformed_calibration_is_ignored_with_a_warning(tmp_path):
    import json

    from repro.gpu import campaign

    good = {"shape": campaign._shape(EXPERIMENT, SCALE), "seeds": 1, "compile_s": 1.0,
            "eval_s_per_eval": 0.1, "sps_per_seed": 100.0, "overhead_s": 0.0}
    path = tmp_path / calibration.CALIBRATION
    warnings = []
    path.write_text(json.dumps({"not": "a list"}))
    assert calibration.load_calibration(path, warnings.append) == [] and "not a list" in warnings[-1]
    path.write_text("{")
    assert calibration.load_calibration(path, warnings.append) == [] and "unreadable" in warnings[-1]
    bad = [{**good, "seeds": 0}, {**good, "sps_per_seed": "x"}, {**good, "sps_per_seed": float("nan")},
           {k: v for k, v in good.items() if k != "shape"}, 7, good]
    path.write_text(json.dumps(bad))
    warnings.clear()
    assert calibration.load_calibration(path, warnings.append) == [good]
    assert len(warnings) == 5 and all(str(path) in w for w in warnings)
    assert "entry 0: seeds 0" in warnings[0] and "sps_per_seed 'x'" in warnings[1]
    assert campaign.estimate(campaign.Job(EXPERIMENT, [0], 0), SCALE, [good]) > 0


# ---------------------------------------------------------------- Snakemake never deletes a complete run


def _mark_incomplete(workdir: Path, path: str) -> None:
    """What a killed Snakemake controller leaves for a job that was running: an `incomplete`
    record of its output (.snakemake/incomplete/<urlsafe base64 of the path>)."""
    import base64
    import json

    folder = workdir / ".snakemake" / "incomplete"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / base64.urlsafe_b64encode(path.encode()).decode()).write_text(json.dumps({"external_jobid": None}))


def _snapshot(root: Path) -> dict:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


# FAULT: `snakemake <run>/metrics.csv --forcerun train` with a job that then fails; `--unlock` + `--rerun-incomplete` after the controller was killed while a job finished on its own (both deleted the complete run) | the train job's only output is a stamp outside the run folder (logs/<scale>/train/<experiment>/seed<k>.trained): the job fails (`repro train` refuses a complete run) or is never planned, and the run stays byte-identical
@pytest.mark.slow
def test_snakemake_never_deletes_a_complete_run(tmp_path):
    import helpers

    work = helpers.copy_workflow(tmp_path / "w")
    for experiment in experiments.experiments_for("fig4"):
        for seed in (0, 1):
            complete_run(work, seed, experiment)
    runs_tree = work / "results" / SCALE / "runs"
    before = _snapshot(runs_tree)
    config = ["--config", f"scale={SCALE}", "figures=[fig4]", "check=false", "seeds=null", "train=true"]
    stamp = f"logs/{SCALE}/train/crl_4c_pd5/seed0.trained"
    metrics = f"results/{SCALE}/runs/crl_4c_pd5/seed0/metrics.csv"

    # 1. --forcerun: no rule makes a file of a run folder, so the issue's own command plans
    #    nothing; forcing the job itself runs it, and it fails without touching the run
    asked = helpers.snakemake(work, "--cores", "1", metrics, "--forcerun", "train", *config)
    assert "No rule to produce" in asked.stderr and "rule train:" not in asked.stdout, asked.stderr[-2000:]
    forced = helpers.snakemake(work, "--cores", "1", stamp, "--forcerun", "train", *config)
    assert forced.returncode != 0 and "Error in rule train" in forced.stdout + forced.stderr
    log = (work / f"logs/{SCALE}/train/crl_4c_pd5/seed0.log").read_text()
    assert "holds a complete run" in log, log[-2000:]
    assert _snapshot(runs_tree) == before

    # 2. a controller killed while the job finished on its own, then --unlock and
    #    --rerun-incomplete (what slurm/config.yaml sets)
    _mark_incomplete(work, stamp)
    _mark_incomplete(work, metrics)
    assert helpers.snakemake(work, "--unlock", *config).returncode == 0
    rerun = helpers.snakemake(work, "--cores", "1", "--rerun-incomplete", f"results/{SCALE}/fig4.csv", *config)
    assert rerun.returncode == 0 and "rule train:" not in rerun.stdout, rerun.stderr[-2000:]
    forced = helpers.snakemake(work, "--cores", "1", "--rerun-incomplete", stamp, *config)
    assert forced.returncode != 0 and (work / f"results/{SCALE}/fig4.csv").is_file()
    assert _snapshot(runs_tree) == before


# ---------------------------------------------------------------- code identity


class Built(Exception):
    """Raised instead of building the agent: the driver got past its checks."""


# FAULT: SIGTERM after the first checkpoint, a commit that changes a loss, resume (the folder became complete, run.json named only the new commit, its rows came from two programs) | a checkpoint records its code (commit and package source hash); resuming under another source is refused naming both, unless --allow-code-change (run.json's code_history names each code and the chunk it took over); --force starts over
def test_resume_under_other_code_is_refused_unless_allowed(tmp_path, monkeypatch):
    import numpy as np

    from repro.runs import checkpoint
    from repro.driver import training
    from repro.registry import config as run_config

    def build(*args, **kwargs):
        raise Built

    monkeypatch.setattr(training, "make_agent", build)
    config = run_config.resolve(EXPERIMENT, SCALE).to_dict()
    out = tmp_path / "variant"
    path = out / formats.CHECKPOINT_NAME
    other = {"commit": "0123456789abcdef", "source": "sha256:" + "ab" * 32}

    def write_checkpoint():
        out.mkdir(exist_ok=True)
        checkpoint.save(path, {"x": np.zeros(1)}, {
            "config_hash": checkpoint.config_hash({"config": config, "seed": 0}),
            "fingerprint": formats.fingerprint(config, 0), "seed": 0, "chunks": 1, "rows": [],
            "wall_s": 1.0, "code": other, "code_history": [{"chunk": 0, **other}]})

    write_checkpoint()
    with pytest.raises(formats.RunError) as err:
        training.run(config, 0, out, progress=None)
    now = training.code_identity()
    assert "written by commit 0123456789ab, source sha256:ababababab" in str(err.value)
    assert f"this is commit {str(now['commit'])[:12]}, source {now['source'][:19]}" in str(err.value)
    assert "--allow-code-change" in str(err.value) and path.exists()
    with pytest.raises(Built):
        training.run(config, 0, out, progress=None, allow_code_change=True)
    history = checkpoint.resume_history(path, formats.fingerprint(config, 0), "", now, False, True)
    assert history == [{"chunk": 0, **other}, {"chunk": 1, **now}]
    with pytest.raises(Built):
        training.run(config, 0, out, progress=None, force=True)
    assert not path.exists()  # --force: started over under this code
    write_checkpoint()
    with pytest.raises(SystemExit) as exit_:
        cli.main(["train", "--experiment", EXPERIMENT, "--seed", "0", "--scale", SCALE,
                  "--out", str(out), "--quiet"])
    assert exit_.value.code == 2


def test_the_source_hash_counts_an_uncommitted_change(tmp_path, monkeypatch):
    from repro.driver import training

    before = training.source_hash()
    assert before.startswith("sha256:") and len(before) == 71
    package = tmp_path / "repro"
    (package / "driver").mkdir(parents=True)
    (package / "training.py").write_text("a = 1\n")
    monkeypatch.setattr(training, "__file__", str(package / "driver" / "training.py"))
    training.source_hash.cache_clear()
    try:
        first = training.source_hash()
        (package / "training.py").write_text("a = 2\n")
        training.source_hash.cache_clear()
        assert training.source_hash() != first
    finally:
        training.source_hash.cache_clear()


def test_a_copy_of_the_source_inside_another_checkout_names_the_launchers_commit(tmp_path, monkeypatch):
    """A GPU call runs `git archive` of a commit inside an ignored folder of a checkout: the
    git found above it is the checkout's (another commit), so REPRO_GIT_COMMIT names the code."""
    import subprocess

    from repro.driver import training

    def git(*args):
        return subprocess.run(["git", "-C", str(tmp_path), *args], check=True, capture_output=True,
                              text=True).stdout.strip()

    git("init", "-q")
    (tmp_path / ".gitignore").write_text(".snap/\n")
    tracked = tmp_path / "src/repro/driver/training.py"
    copied = tmp_path / ".snap/src/repro/driver/training.py"
    for path in (tracked, copied):
        path.parent.mkdir(parents=True)
        path.write_text("a = 1\n")
    git("add", ".gitignore", "src")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "x")
    monkeypatch.setenv("REPRO_GIT_COMMIT", "0123456789ab")
    monkeypatch.setenv("REPRO_GIT_DIRTY", "0")
    monkeypatch.setattr(training, "__file__", str(tracked))
    assert training.git_commit() == {"commit": git("rev-parse", "HEAD"), "dirty": False}
    monkeypatch.setattr(training, "__file__", str(copied))
    assert training.git_commit() == {"commit": "0123456789ab", "dirty": False, "source": "REPRO_GIT_COMMIT"}


# FAULT: a full disk while a run folder is written (a raw OSError traceback) | exit 2 "no space left on the device", the run left resumable
def test_a_full_disk_is_a_clear_message(tmp_path, capsys, monkeypatch):
    import errno

    from repro.driver import training

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "variant/.staging/metrics.csv"))

    monkeypatch.setattr(training, "_train", full)
    with pytest.raises(SystemExit) as exit_:
        cli.main(["train", "--experiment", EXPERIMENT, "--seed", "0", "--scale", SCALE,
                  "--out", str(tmp_path / "variant"), "--quiet"])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "no space left on the device" in err and "resumable" in err
    assert "Traceback" not in err and done_rule.inspect_run(tmp_path / "variant").state == "absent"


# ---------------------------------------------------------------- the tables of docs/interfaces.md

INTERFACES = Path(__file__).resolve().parents[1] / "docs" / "interfaces.md"
BLOCKS = {"faults": "<!-- fault table: generated by `python tests/test_integrity.py` -->",
          "ranges": "<!-- --set ranges: generated by `python tests/test_integrity.py` -->"}
END = "<!-- end of generated table -->"


def fault_table() -> str:
    """The fault table: each `# FAULT: fault | what happens` comment of this file and the
    test that follows it."""
    import re

    text = Path(__file__).read_text()
    found = re.findall(r"^# FAULT: (.+?) \| (.+?)\n(?:.*\n)*?def (test_\w+)", text, re.M)
    lines = ["| fault | what happens | test |", "|---|---|---|"]
    lines += [f"| {fault} | {outcome} | `tests/test_integrity.py::{test}` |" for fault, outcome, test in found]
    return "\n".join(lines)


def ranges_table() -> str:
    from repro.registry import config

    lines = ["| field | allowed |", "|---|---|"]
    for name, rule in config.RANGES.items():
        allowed = "a goal of `repro.stacking.goals.GOALS`" if name == "goal" else rule.describe()
        lines.append(f"| `{name}` | {allowed} |")
    return "\n".join(lines)


def _generated(text: str, marker: str) -> str:
    start = text.index(marker) + len(marker)
    return text[start:text.index(END, start)].strip()


def write_tables() -> None:
    text = INTERFACES.read_text()
    for key, table in (("faults", fault_table()), ("ranges", ranges_table())):
        marker = BLOCKS[key]
        start = text.index(marker) + len(marker)
        text = text[:start] + "\n" + table + "\n" + text[text.index(END, start):]
    INTERFACES.write_text(text)


def test_the_fault_table_is_generated_from_the_tests():
    table = fault_table()
    tests = {name for name in globals() if name.startswith("test_")}
    named = [line.rsplit("::", 1)[1].strip(" `|") for line in table.splitlines()[2:]]
    assert len(named) >= 20 and set(named) <= tests and len(named) == len(set(named))
    assert _generated(INTERFACES.read_text(), BLOCKS["faults"]) == table, \
        "docs/interfaces.md's fault table is stale: run `python tests/test_integrity.py`"
    assert _generated(INTERFACES.read_text(), BLOCKS["ranges"]) == ranges_table(), \
        "docs/interfaces.md's --set ranges are stale: run `python tests/test_integrity.py`"


if __name__ == "__main__":
    write_tables()
