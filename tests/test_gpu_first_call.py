"""The CPU rehearsal of the first GPU call (issue 21): `benchmarks/gpu_first_call.sh` run
exactly as a GPU call runs it, with only its size knobs changed (SCALE=smoke, CUBES=1,
SEEDS=2, REPEATS=1, the one-cube controls, longer time limits for a CPU that compiles slowly). A path, flag or output
mistake in the script (a run folder whose path names the wrong scale, a throughput mode
that fails, an archive without the runs) fails here instead of on a rare GPU lease.
"""

from __future__ import annotations

import csv
import os
import subprocess
import tarfile

import pytest

from helpers import REPO

from repro.runs import done_rule

# Every test here compiles or trains for minutes on 2 cores: outside `pytest -m "not slow"`.
pytestmark = pytest.mark.slow

CONTROLS = ("ppo_1c_pd5", "stablecrl_1c_pd5")  # the GPU call's: 3 cubes


def test_first_call_trains_controls_and_measures_throughput(tmp_path):
    out = tmp_path / "out"
    env = {**os.environ, "OUT": str(out), "SCALE": "smoke", "CUBES": "1", "REPEATS": "1",
           "SEEDS": "2", "CONTROLS": " ".join(CONTROLS), "CONTROL_S": "2400", "THROUGHPUT_S": "3000", "WORKER_S": "900",
           "PART_SIZE": "32K"}  # the smoke runs' archive comes back in parts, as a GPU call's does
    done = subprocess.run(["bash", "benchmarks/gpu_first_call.sh"], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=3600)
    assert done.returncode == 0, (done.stdout + done.stderr)[-4000:]

    # Controls: three complete seed folders each, in the results layout of the smoke scale.
    for experiment in CONTROLS:
        for seed in range(3):
            folder = out / "results" / "smoke" / "runs" / experiment / f"seed{seed}"
            status = done_rule.inspect_run(folder)
            assert status.done, status.describe()
    parts = sorted(out.glob("runs.tgz.part.*"))
    assert len(parts) > 1 and not (out / "runs.tgz").exists(), parts
    assert all(p.stat().st_size <= 32 * 1024 for p in parts)
    (out / "runs.tgz").write_bytes(b"".join(p.read_bytes() for p in parts))
    with tarfile.open(out / "runs.tgz") as tar:
        names = set(tar.getnames())
    for experiment in CONTROLS:
        assert f"results/smoke/runs/{experiment}/seed2/metrics.csv" in names
        assert f"results/smoke/runs/{experiment}/seed2/policy.msgpack" in names

    # Throughput: every mode of both agents, at the smoke scale, naming device and commit.
    with open(out / "gpu_throughput.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    for agent in ("crl", "ppo"):
        modes = {(r["mode"], r["seeds"]) for r in rows if r["agent"] == agent}
        assert {("alone", "1"), ("vmap", "2"), ("procs", "2"), ("physics", "1"), ("physics", "2"),
                ("breakdown", "1")} <= modes, (agent, modes)
    for r in rows:
        assert r["scale"] == "smoke" and r["device"].startswith("cpu") and len(r["commit"]) == 40
        if r["mode"] in ("alone", "vmap", "procs"):
            assert float(r["decisions_per_s"]) > 0 and float(r["fraction_of_ceiling"]) > 0
    parts = {r["part"]: float(r["share_of_iteration"]) for r in rows
             if r["mode"] == "breakdown" and r["agent"] == "ppo"}
    assert abs(parts["iteration (measured)"] - 1.0) < 1e-6
    assert {"of which matching", "policy forward (rollout)", "learning (rest of the iteration)"} <= set(parts)


def test_first_call_refuses_an_unknown_stage_or_scale(tmp_path):
    for extra_env, args in (({"SCALE": "smoke"}, ["control"]), ({"SCALE": "tpu"}, [])):
        env = {**os.environ, "OUT": str(tmp_path / "out"), **extra_env}
        done = subprocess.run(["bash", "benchmarks/gpu_first_call.sh", *args], cwd=REPO, env=env,
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 2, done.stderr
        assert "allowed" in done.stderr
    assert not (tmp_path / "out" / "results").exists()


def test_a_python_without_the_package_gets_one_clear_line(tmp_path):
    """A shell whose python3 is not the package's (no venv on PATH) stops in the prologue
    with exit 2 and the interpreter named, before any stage runs or pip tries the cp312 wheels."""
    fake = tmp_path / "bin" / "python3"
    fake.parent.mkdir()
    fake.write_text('#!/bin/sh\n[ "$1" = -V ] && echo "Python 3.0.0" && exit 0\nexit 1\n')
    fake.chmod(0o755)
    env = {**os.environ, "OUT": str(tmp_path / "out"), "SCALE": "smoke",
           "PATH": f"{fake.parent}:{os.environ['PATH']}"}
    done = subprocess.run(["bash", "benchmarks/gpu_first_call.sh", "throughput"], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stdout + done.stderr
    assert f"python3 ({fake}, Python 3.0.0) cannot import" in done.stderr
    assert "activate the environment" in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "out" / "gpu_throughput.csv").exists()
