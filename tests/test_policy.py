"""Kept policies (repro.driver.policy): a finished run keeps policy.msgpack, `repro eval` rebuilds
it from the file alone and reproduces the run's last metrics.csv row, `repro render`
writes a video of one episode.

One smoke-scale run per agent on the one-cube task (seconds of training; the compile
dominates; shared with test_multiseed.py through smoke_runs.py). The reference of the evaluation is the driver's own last row, computed from
the live training state: the kept policy must give the same episodes the same numbers.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys

import pytest

import smoke_runs
from repro import cli, contracts
from repro.registry import experiments
from repro.driver import policy
from repro.runs import formats, preflight

# Every test here compiles or trains for minutes on 2 cores: outside `pytest -m "not slow"`.
pytestmark = pytest.mark.slow

AGENTS = list(smoke_runs.NAMES)


@pytest.fixture(scope="module")
def finished_runs():
    """agent -> run folder of a complete smoke run (seed 0) of its one-cube experiment."""
    return {agent: smoke_runs.single_run(agent, 0) for agent in AGENTS}


def last_row(folder) -> dict:
    with open(folder / "metrics.csv", newline="") as f:
        return list(csv.DictReader(f))[-1]


@pytest.mark.parametrize("agent", list(AGENTS))
def test_complete_run_keeps_a_small_rebuildable_policy(finished_runs, agent):
    folder = finished_runs[agent]
    path = folder / contracts.POLICY
    assert path.is_file()
    assert path.stat().st_size < 2**20  # smoke towers: kilobytes, far from a buffer's size
    kept = policy.load(folder)
    run_json = json.loads((folder / "run.json").read_text())
    assert kept.config == run_json["config"]
    assert kept.seed == run_json["seed"] == 0
    assert kept.chunks == run_json["num_evals"] - 1
    assert kept.env_steps == int(last_row(folder)["env_steps"])
    assert not (folder / formats.CHECKPOINT_NAME).exists()


@pytest.mark.parametrize("agent", list(AGENTS))
def test_eval_reproduces_the_last_row(finished_runs, agent):
    folder = finished_runs[agent]
    report = policy.eval_report(folder, None, None)
    row = last_row(folder)
    assert report["episodes"] == experiments.SCALES["smoke"].eval_episodes
    for name in ("reward", "success", "easy_success"):
        assert report[name] == pytest.approx(float(row[name]), rel=1e-5, abs=1e-6), name


def test_eval_with_fresh_episodes_is_within_sampling_error(finished_runs):
    folder = finished_runs["ppo"]
    report = policy.eval_report(folder, 32, 7)
    assert report["episodes"] == 32 and report["key"] == "fresh (seed 7)"
    assert abs(report["success_difference"]) <= 4 * report["success_difference_se"]
    # Fresh episodes are other episodes: the return differs from the recorded one.
    assert report["reward"] != pytest.approx(report["recorded_reward"], rel=1e-6)


def test_binomial_standard_error_matches_scipy():
    from scipy import stats

    for p, n in ((0.25, 128), (0.5, 8), (0.9, 64)):
        assert policy.binomial_se(p, n) == pytest.approx(stats.binom(n, p).std() / n)


def test_broken_or_mismatched_policy_files_are_refused(finished_runs, tmp_path):
    with pytest.raises(formats.PolicyError, match="no kept policy"):
        policy.load(tmp_path)
    (tmp_path / contracts.POLICY).write_bytes(b"\x00garbage")
    with pytest.raises(formats.PolicyError, match="not a policy file|unknown policy format"):
        policy.load(tmp_path)
    # A config that builds other shapes than the stored parameters: refused by name.
    import flax.serialization

    raw = flax.serialization.msgpack_restore((finished_runs["ppo"] / contracts.POLICY).read_bytes())
    config = json.loads(raw["config"])
    config["agent"]["width"] = 2 * config["agent"]["width"]
    raw["config"] = json.dumps(config)
    (tmp_path / contracts.POLICY).write_bytes(flax.serialization.msgpack_serialize(raw))
    with pytest.raises(formats.PolicyError, match="has shape"):
        policy.load(tmp_path)


def test_cli_eval_errors(tmp_path, capsys):
    for argv, needle in ((["eval", "--run", str(tmp_path)], "only a complete run's policy"),
                         (["eval", "--run", str(tmp_path), "--episodes", "0"], "--episodes"),
                         (["render", "--run", str(tmp_path), "--out", "x.avi"], ".gif")):
        with pytest.raises(SystemExit) as exit_:
            cli.main(argv)
        assert exit_.value.code == 2
        assert needle in capsys.readouterr().err


def test_render_writes_one_episode(finished_runs, tmp_path):
    backend = preflight.gl_backend()
    if backend is None:
        pytest.skip("no MuJoCo GL backend renders here (tried MUJOCO_GL="
                    f"{os.environ.get('MUJOCO_GL') or ', '.join(preflight.GL_BACKENDS)})")
    out = tmp_path / "episode.gif"
    env = {**os.environ, "MUJOCO_GL": backend}
    done = subprocess.run(
        [sys.executable, "-m", "repro", "render", "--run", str(finished_runs["ppo"]),
         "--out", str(out), "--width", "64", "--height", "48"],
        env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    from PIL import Image

    kept = policy.load(finished_runs["ppo"])
    with Image.open(out) as gif:
        assert gif.size == (64, 48)
        # Every decision of the episode plus the initial state (the smoke episode runs to
        # its time limit; a non-finite physics state would end it earlier).
        assert 2 <= gif.n_frames <= kept.env.episode_length + 1
        assert gif.info["duration"] == 100  # PD-5: a decision is 5 x 0.02 s
