"""The training driver and `python -m repro`: files, columns, determinism, atomicity,
resume after a kill, and the command line's errors (exit status 2).

The runs use tiny_ppo_config (conftest.py: one cube, PD-5, a short episode); they share
its compiled functions with test_ppo.py's learning test, so they cost training time only.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import run_cli
from repro import cli, contracts
from repro.runs import done_rule, formats
from repro.registry import experiments
from repro.driver import training
from repro.registry import config as run_config

# Every test here compiles or trains for minutes on 2 cores: outside `pytest -m "not slow"`.
pytestmark = pytest.mark.slow

TIMING = set(contracts.TIMING_COLUMNS)
PPO_COLUMNS = ["approx_kl", "clip_fraction", "entropy", "max_abs_input", "max_abs_log_ratio",
               "nonfinite_episodes", "numeric_fault", "policy_loss", "start_approx_kl",
               "start_clip_fraction", "terminated_episodes", "total_loss", "train_reward",
               "value_loss"]
"""#42's diagnostics (max_abs_input, max_abs_log_ratio, numeric_fault, start_*) beside the
losses: docs/agents_reference.md says what each one measures."""


def read_csv(path) -> tuple[list[str], list[dict]]:
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        return list(reader.fieldnames), list(reader)


def without_timing(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in TIMING} for row in rows]


def leftovers(folder: Path) -> list[str]:
    """Temporary files a write left behind (repro.atomic writes .<name>.*.tmp), staging included."""
    return [p.name for p in folder.rglob("*") if p.name.endswith(".tmp")]


def published(folder: Path) -> list[str]:
    """What a complete run folder holds: metrics.csv, run.json and any kept files."""
    return sorted(p.name for p in folder.iterdir())


# ---------------------------------------------------------------- command-line errors


@pytest.mark.parametrize(
    "argv, must_name",
    [
        (["--experiment", "nope", "--seed", "0", "--scale", "smoke"], ["ppo_4c_pd5", "stablecrl_4c_pd5"]),
        (["--experiment", "ppo_4c_pd5", "--seed", "0", "--scale", "huge"], ["smoke", "gpu", "paper"]),
        (["--experiment", "ppo_4c_pd5", "--seed", "-1", "--scale", "smoke"], ["0 <= seed < 2**32"]),
        (["--experiment", "ppo_4c_pd5", "--seed", "one", "--scale", "smoke"], ["0 <= seed < 2**32"]),
        (["--experiment", "ppo_4c_pd5", "--seed", str(2**32), "--scale", "smoke"], ["0 <= seed < 2**32"]),
        (["--experiment", "ppo_4c_pd5", "--scale", "smoke"], ["--seed"]),
    ],
    ids=["experiment", "scale", "negative-seed", "text-seed", "seed-2^32", "missing-seed"],
)
def test_bad_arguments_exit_2_naming_allowed_values(capsys, argv, must_name):
    code, err = run_cli(capsys, "train", *argv)
    assert code == 2
    for text in must_name:
        assert text in err


def test_unknown_command_and_missing_bench(capsys):
    assert run_cli(capsys, "fly")[0] == 2
    code, err = run_cli(capsys)
    assert code == 2


def test_module_entry_point_list_and_error(tmp_path):
    """`python -m repro` as a user types it: list, and an error's exit status."""
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    listing = subprocess.run([sys.executable, "-m", "repro", "list"], capture_output=True,
                             text=True, env=env, timeout=120)
    assert listing.returncode == 0, listing.stderr
    for name in experiments.EXPERIMENTS:
        assert name in listing.stdout
    for fig in experiments.FIGURES:
        line = next(l for l in listing.stdout.splitlines() if l.strip().startswith(f"{fig}:"))
        assert line.split(":", 1)[1].split() == experiments.FIGURES[fig]
    bad = subprocess.run([sys.executable, "-m", "repro", "train", "--experiment", "ppo_9c_pd5",
                          "--seed", "0", "--scale", "smoke", "--out", str(tmp_path / "x")],
                         capture_output=True, text=True, env=env, timeout=120)
    assert bad.returncode == 2 and "allowed:" in bad.stderr
    assert not (tmp_path / "x").exists()


def test_train_command_resolves_and_uses_the_path_contract(monkeypatch, tmp_path):
    calls = []
    monkeypatch.setattr(training, "train", lambda *a, **k: calls.append((a, k)))
    monkeypatch.chdir(tmp_path)
    assert cli.main(["train", "--experiment", "ppo_5c_raw", "--seed", "3", "--scale", "gpu",
                     "--quiet"]) == 0
    (request, _), kwargs = calls[0]
    assert request.config == run_config.resolve("ppo_5c_raw", "gpu").to_dict()
    assert request.folders == {3: Path("results/gpu/runs/ppo_5c_raw/seed3")} and not request.batched
    assert kwargs["checkpoint_every"] == 1 and kwargs["force"] is False


# ---------------------------------------------------------------- real runs


def test_cli_round_trip_files_columns_and_determinism(tiny_ppo_config, tiny_ppo_run, monkeypatch,
                                                      tmp_path, capsys):
    """`repro train` end to end (the registry lookup returns the tiny config): the files,
    their columns, run.json's provenance, and the same metrics.csv as the fixture's run of
    the same seed, every column but `sps` (the only timing column) equal as text."""
    def tiny_resolve(name, scale, sets=()):
        assert (name, scale, tuple(sets)) == ("ppo_3c_pd5", "smoke", ())
        return run_config.RunConfig.from_dict(tiny_ppo_config)

    monkeypatch.setattr(run_config, "resolve", tiny_resolve)
    out = tmp_path / "run"
    assert cli.main(["train", "--experiment", "ppo_3c_pd5", "--seed", "0", "--scale", "smoke",
                     "--out", str(out)]) == 0
    # No checkpoint, staging area or lock left; the kept policy where repro.driver.policy exists.
    assert set(published(out)) - {"policy.msgpack"} == {"metrics.csv", "run.json"}
    assert done_rule.inspect_run(out, contracts.Identity("smoke", "ppo_1c_pd5_tiny", 0)).done
    columns, rows = read_csv(out / "metrics.csv")
    assert columns == list(contracts.SHARED_COLUMNS) + PPO_COLUMNS
    assert len(rows) == tiny_ppo_config["scale"]["num_evals"]
    steps = [int(r["env_steps"]) for r in rows]
    assert steps[0] == 0 and len(set(b - a for a, b in zip(steps, steps[1:]))) == 1
    assert [int(r["raw_steps"]) for r in rows] == [5 * s for s in steps]  # PD-5
    assert rows[0]["sps"] == "" and all(float(r["sps"]) > 0 for r in rows[1:])
    assert all(rows[0][c] == "" for c in PPO_COLUMNS) and all(rows[-1][c] != "" for c in PPO_COLUMNS)

    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "complete" and meta["seed"] == 0 and meta["scale"] == "smoke"
    assert meta["config"]["experiment"]["task"]["num_cubes"] == 1 == meta["config"]["agent"]["task"]["num_cubes"]
    assert meta["config"]["agent"]["num_envs"] == 64 and meta["config"]["agent"]["clip_epsilon"] == 0.3
    assert meta["git"]["commit"] is None or len(meta["git"]["commit"]) == 40
    assert meta["versions"]["jax"] and meta["versions"]["mujoco-mjx"]
    assert meta["device"]["platform"] == "cpu"
    assert meta["wall_s"] > meta["train_s"] > 0 and meta["compile_s"] >= 0
    err = capsys.readouterr().err
    assert err.count("[ppo_1c_pd5_tiny seed 0] eval") == len(rows) and "eta" in err and "sps" in err

    reference_dir, _ = tiny_ppo_run
    _, reference_rows = read_csv(reference_dir / "metrics.csv")
    assert without_timing(rows) == without_timing(reference_rows)


class Killed(Exception):
    """Stands in for SIGKILL between two evaluations."""


def test_kill_leaves_whole_files_and_resume_finishes_the_same_run(tiny_ppo_config, tiny_ppo_run,
                                                                  tmp_path, monkeypatch):
    out = tmp_path / "run"
    lines = []

    def killer(line):
        lines.append(line)
        if len(lines) == 2:  # after the evaluation that follows the first chunk
            raise Killed

    with pytest.raises(Killed):
        training.run(tiny_ppo_config, 0, out, progress=killer)
    # Nothing is published before the run is complete: the rows so far are staged.
    assert not (out / "metrics.csv").exists() and not (out / "run.json").exists()
    staged = formats.staging_dir(out)
    columns, rows = read_csv(staged / "metrics.csv")
    assert len(rows) == 2 and columns[: len(contracts.SHARED_COLUMNS)] == list(contracts.SHARED_COLUMNS)
    assert json.loads((staged / "run.json").read_text())["status"] == "running"
    assert done_rule.inspect_run(out).state == "incomplete"
    assert not leftovers(out) and not (out / formats.LOCK).exists()

    # The checkpoint of the first chunk was written before the progress line.
    assert (out / formats.CHECKPOINT_NAME).exists()

    # A kill inside a write (the rename never happens) leaves the previous file whole.
    import repro.atomic

    before = (staged / "metrics.csv").read_text()
    real_replace = os.replace

    def failing_replace(src, dst):
        raise Killed

    monkeypatch.setattr(repro.atomic.os, "replace", failing_replace)
    with pytest.raises(Killed):
        training.run(tiny_ppo_config, 0, out, progress=None)
    assert (staged / "metrics.csv").read_text() == before and not leftovers(out)
    monkeypatch.setattr(repro.atomic.os, "replace", real_replace)

    # Resuming under other code (a changed package source) is refused, naming both; with
    # allow_code_change it goes on and run.json records both codes and where they changed.
    wrote = training.code_identity()
    monkeypatch.setattr(training, "source_hash", lambda: "sha256:" + "cd" * 32)
    with pytest.raises(formats.RunError, match="was written by commit .*; this is commit .*sha256:cdcd"):
        training.run(tiny_ppo_config, 0, out, progress=None)

    resumed = []
    agent, _ = training.make_agent(tiny_ppo_config)  # the cached agent every run here uses
    compiled_before = agent.train_chunk._cache_size()
    training.run(tiny_ppo_config, 0, out, progress=resumed.append, allow_code_change=True)
    assert agent.train_chunk._cache_size() == compiled_before  # a restored state compiles nothing new
    assert "resumed after chunk 1" in resumed[0]
    assert not (out / formats.CHECKPOINT_NAME).exists()
    record = json.loads((out / "run.json").read_text())
    assert record["code_history"] == [{"chunk": 0, **wrote}, {"chunk": 1, **training.code_identity()}]
    assert record["code"]["source"] == "sha256:" + "cd" * 32
    reference_dir, _ = tiny_ppo_run
    assert without_timing(read_csv(out / "metrics.csv")[1]) == without_timing(
        read_csv(reference_dir / "metrics.csv")[1])


def test_bad_seed_is_refused_by_the_driver(tiny_ppo_config, tmp_path):
    for seed in (-1, 1.5, "0", True, 2**32, 2**64):
        with pytest.raises(ValueError, match=r"0 <= seed < 2\*\*32"):
            training.run(tiny_ppo_config, seed, tmp_path / "never")
    assert not (tmp_path / "never").exists()
