"""The CPU rehearsal of benchmarks/warp_call.sh, run as the GPU call runs it with only its
size knobs changed (as tests/test_gpu_rehearsal.py does for the other calls): the JAX and
host rows everywhere; the Warp stages (join, checks, kernel cache, Warp rows) where
warp-lang is installed (Warp runs on the CPU too, slowly)."""

from __future__ import annotations

import csv
import json
import os
import subprocess

import pytest

from helpers import REPO

from repro.stacking import warp as warp_backend

pytestmark = pytest.mark.slow  # compiles and trains for minutes on 2 cores

SMALL = {"SCALE": "smoke", "BATCH": "8", "DECISIONS": "2", "ENV_CUBES": "1", "PPO_CUBES": "1",
         "CRL_CUBES": "1", "TIME_FACTOR": "12", "REPO_ROOT": str(REPO)}


def _call(tmp_path, **knobs):
    out = tmp_path / "out"
    env = {**os.environ, "OUT": str(out), **SMALL, **knobs}
    done = subprocess.run(["bash", "benchmarks/warp_call.sh"], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=3600)
    return out, done


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_the_jax_and_host_rows_of_the_call(tmp_path):
    out, done = _call(tmp_path, STAGES="physics,train", BACKENDS="mjx,host")
    assert done.returncode == 0, (done.stdout + done.stderr)[-4000:]
    physics = _rows(out / "env_sps_warp.csv")
    assert {(r["backend"], r["impl"]) for r in physics} == {("mjx", "mjx-jax")}  # host has no ceiling row
    training = _rows(out / "sps_warp.csv")
    got = {(r["agent"], r["impl"]) for r in training if float(r["decisions_per_s"] or 0) > 0}
    assert got == {("ppo", "mjx-jax"), ("crl", "mjx-jax"), ("ppo", "native-mujoco"), ("crl", "native-mujoco")}
    for r in physics + training:
        assert r["device"] and r["commit"]


@pytest.mark.skipif(warp_backend.warp_version() is None, reason="warp-lang is not installed (the `warp` extra)")
def test_the_warp_stages_of_the_call(tmp_path):
    out, done = _call(tmp_path, STAGES="join,checks,cache,physics", BACKENDS="mjx_warp",
                      CHECK_ARGS="--cubes 1 --envs 4 --decisions 4 --golden-settings 3-pd5 --episodes 32",
                      WARP_CACHE_PATH=str(tmp_path / "warpcache"))
    assert done.returncode == 0, (done.stdout + done.stderr)[-4000:]
    checks = _rows(out / "warp_checks.csv")
    assert {r["check"] for r in checks} == {"agreement", "golden", "policy"}
    assert all(r["passed"] != "False" for r in checks)
    assert (out / "warp_kernel_cache.tgz").exists()
    assert "cache restored from the returned archive" in done.stdout
    assert {r["impl"] for r in _rows(out / "env_sps_warp.csv")} == {"mjx-warp"}


def test_the_runs_stage_leaves_its_run_folder_where_a_call_returns_it(tmp_path):
    """The runs stage's folder is one level under $OUT (a call returns files at most two
    folders down: on 2026-12-25 a folder three down did not come back), complete, with the
    backend it was asked for in its run.json."""
    out, done = _call(tmp_path, STAGES="runs", RUN_BACKEND="mjx", RUN_EXPERIMENT="crl_1c_pd5", RUN_S="300")
    assert done.returncode == 0, (done.stdout + done.stderr)[-4000:]
    folder = out / "warp_train_crl_1c_pd5_seed0_mjx"
    record = json.loads((folder / "run.json").read_text())
    assert record["status"] == "complete" and record["scale"] == "smoke"
    assert record["config"]["agent"]["task"]["backend"] == "mjx"
    assert (folder / "metrics.csv").exists() and not (folder / "checkpoint.ckpt").exists()
