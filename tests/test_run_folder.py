"""repro.runs.folder.RunFolder: one run folder as one object. Its paths are the layout's,
its state is the done rule's (`done_rule.inspect_run`, on folders of known states), and
locking, staging and publishing through it make a complete folder."""

import json
import os
from pathlib import Path

import pytest

from helpers import write_smoke_run
from repro import contracts
from repro.contracts import Identity
from repro.registry.experiments import SCALES
from repro.runs import done_rule, formats
from repro.runs.folder import RunFolder

BUDGET = SCALES["smoke"].env_steps


def test_paths_are_the_layouts(tmp_path):
    root = tmp_path / "results"
    run = RunFolder.of("smoke", "crl_4c_pd5", 3, root)
    folder = Path(contracts.run_dir("smoke", "crl_4c_pd5", 3, root))
    assert run.path == folder and os.fspath(run) == os.fspath(folder)
    assert run.metrics_path == folder / contracts.METRICS == folder / "metrics.csv"
    assert run.record_path == folder / contracts.MANIFEST == folder / "run.json"
    assert run.policy_path == folder / contracts.POLICY
    assert run.episode_path == folder / contracts.EPISODE
    assert run.checkpoint_path == folder / formats.CHECKPOINT_NAME
    assert run.staging_dir == formats.staging_dir(folder) == folder / ".staging"
    assert run.lock_path == folder / formats.LOCK
    assert run.identity == Identity("smoke", "crl_4c_pd5", 3) == contracts.identity_of(folder)
    # the identity comes from the path, or from `expect` outside the layout
    assert RunFolder(folder).identity == Identity("smoke", "crl_4c_pd5", 3)
    assert RunFolder(tmp_path / "anywhere").identity is None
    assert RunFolder(tmp_path / "anywhere", Identity("smoke", "x", 1)).identity == Identity("smoke", "x", 1)
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        RunFolder.of("smoke", "crl_4c_pd5", -1, root)


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    root = tmp_path_factory.mktemp("world") / "results"  # the layout is a folder named results
    return {
        "complete": write_smoke_run(root, "crl_4c_pd5", 0),
        "incomplete": write_smoke_run(root, "crl_4c_pd5", 1, steps=(0, BUDGET // 2)),  # short of the budget
        "invalid": write_smoke_run(root, "crl_4c_pd5", 2, named_seed=0),  # run.json of another seed
        "absent": contracts.run_dir("smoke", "crl_4c_pd5", 3, root),
    }


@pytest.mark.parametrize("state", ["complete", "incomplete", "invalid", "absent"])
def test_inspect_is_the_done_rule(world, state):
    folder = world[state]
    run = RunFolder(folder)
    expected = done_rule.inspect_run(folder)
    found = run.inspect()
    assert found.state == expected.state == run.state == state
    assert found.reasons == expected.reasons and found.folder == expected.folder
    assert found.record == expected.record and found.published == expected.published
    assert run.done == (state == "complete") == done_rule.is_done(folder)
    if state == "incomplete":
        assert any(f"{BUDGET:,} steps" in r for r in found.reasons), found.reasons
    if state == "invalid":
        assert found.reasons == ["seed 0 != 2 (run.json != folder)"]
    # RunFolder.of expects the run its arguments name, as the planners' inspect_run(dir, identity)
    identity = contracts.identity_of(folder)
    assert RunFolder.of(identity.scale, identity.experiment, identity.seed,
                        Path(folder).parents[3]).inspect().state == state


def test_record_and_metrics_are_the_files(world):
    run = RunFolder(world["complete"])
    assert run.record() == json.loads(Path(world["complete"], "run.json").read_text())
    assert run.record()["status"] == "complete"
    assert run.metrics() == formats.read_metrics(Path(world["complete"], "metrics.csv"))
    assert [r["env_steps"] for r in run.metrics().rows] == [0, BUDGET // 2, BUDGET]
    missing = RunFolder(world["absent"])
    with pytest.raises(formats.RunError, match="unreadable"):
        missing.record()
    with pytest.raises(formats.MetricsError, match="cannot be read"):
        missing.metrics()


def test_outside_the_layout_the_run_is_expect(tmp_path):
    folder = tmp_path / "anywhere"
    write_smoke_run(tmp_path / "results", "crl_4c_pd5", 5)
    published = Path(contracts.run_dir("smoke", "crl_4c_pd5", 5, tmp_path / "results"))
    os.rename(published, folder)
    assert RunFolder(folder, Identity("smoke", "crl_4c_pd5", 5)).done
    mismatched = RunFolder(folder, Identity("smoke", "crl_4c_pd5", 6))
    assert mismatched.state == "invalid" == done_rule.inspect_run(folder, mismatched.identity).state
    with pytest.raises(ValueError, match="outside the results layout"):
        RunFolder(folder).claim(None)


ROWS = [{"env_steps": s, "raw_steps": 5 * s, "reward": 0.1, "success": 0.0, "easy_success": 0.0,
         "sps": None if s == 0 else 100.0} for s in (0, BUDGET // 2, BUDGET)]


def _record(run: RunFolder, evals: int) -> dict:
    identity = run.identity
    return {"experiment": identity.experiment, "seed": identity.seed, "scale": identity.scale,
            "num_evals": evals, "columns": list(contracts.SHARED_COLUMNS)}


def test_publishing_through_it_makes_a_complete_folder(tmp_path):
    run = RunFolder.of("smoke", "crl_4c_pd5", 0, tmp_path / "results")
    columns = list(contracts.SHARED_COLUMNS)
    with run.locked() as held:
        assert held is run and run.lock_path.is_file()
        with pytest.raises(formats.RunLocked, match="being written by another process"):
            with RunFolder(run.path).locked():
                pass
        assert run.claim(None).state == "absent"
        run.stage({contracts.METRICS: formats.metrics_csv(ROWS[:2], columns)}, _record(run, 3))
        assert run.state == "incomplete" and run.staged_record()["status"] == "running"
        stale = run.path / ".metrics.csv.abc123.tmp"  # a killed writer's temporary file
        stale.write_text("partial")
        assert run.remove_stale_temporaries() == [stale.name] and not stale.exists()
        assert not run.finish_publish()  # a running run is staged, not a complete one
        run.publish({contracts.METRICS: formats.metrics_csv(ROWS, columns)}, _record(run, 3))
        assert run.done and not run.staging_dir.exists()
        with pytest.raises(formats.RunError, match="holds a complete run"):
            run.claim(formats.record_fingerprint(run.record()))
    assert not run.lock_path.exists()
    status = done_rule.inspect_run(run.path, run.identity)
    assert status.state == "complete" and status.record == run.record()
    assert run.metrics().rows == status.metrics.rows


def test_its_checkpoint_is_the_checkpoint_format(tmp_path):
    """The folder keeps its checkpoint at `checkpoint_path`, in repro.runs.checkpoint's
    format: what it saves, checkpoint.load reads back; a checkpoint of another config is
    refused by its resume rule, naming the field, and removed under force."""
    import jax.numpy as jnp
    import numpy as np

    from repro.runs import checkpoint

    run = RunFolder(tmp_path / "run", Identity("smoke", "x", 0))
    state = {"w": jnp.arange(6, dtype=jnp.float32).reshape(2, 3), "step": jnp.int32(4)}
    assert run.load_checkpoint(state, "h") is None  # none yet
    wanted = {"seed": 0, "agent": {"width": 32}}
    run.save_checkpoint(state, {"config_hash": "h", "fingerprint": wanted, "chunks": 4})
    loaded, meta = checkpoint.load(run.checkpoint_path, state, config_hash="h")
    assert meta["chunks"] == 4 and np.array_equal(loaded["w"], state["w"])
    again, _ = run.load_checkpoint(state, "h")
    assert int(again["step"]) == 4 and np.array_equal(again["w"], state["w"])
    code = {"commit": None, "source": "sha256:x"}
    with pytest.raises(formats.RunError, match=r"checkpoint of another config \(.*agent.width 32 != 64\)"):
        run.resume_history({"seed": 0, "agent": {"width": 64}}, "h", code, force=False)
    assert run.resume_history({"seed": 0, "agent": {"width": 64}}, "h", code, force=True) is None
    assert not run.checkpoint_path.exists()
