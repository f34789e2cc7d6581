"""The CPU rehearsal of the other GPU calls (issue 21), run as a GPU call runs them with
only their size knobs changed: `benchmarks/fig2_throughput.sh` (Figure 2's rows) and
`benchmarks/gpu_campaign.sh` in a copy of the repository, whose archive is then imported
into a clean copy where a figure is rebuilt with train=false. A path, flag or output mistake
fails here instead of on a GPU lease.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import tarfile

import pytest

from helpers import REPO, copy_workflow, snakemake

from repro.runs import done_rule

# Every test here compiles or trains for minutes on 2 cores: outside `pytest -m "not slow"`.
pytestmark = pytest.mark.slow


def _repository_copy(dest):
    """What a GPU call gets: the workflow, the benchmarks and the committed results."""
    copy_workflow(dest)
    shutil.copytree(REPO / "benchmarks", dest / "benchmarks")
    shutil.copytree(REPO / "results", dest / "results",
                    ignore=shutil.ignore_patterns(".lock", ".staging", ".campaign"))
    return dest


def _import(archive, root) -> None:
    """Bring a campaign archive's runs into the tree at `root` the supported way."""
    done = subprocess.run([sys.executable, "-m", "repro", "import", str(archive),
                           "--root", str(root / "results")], cwd=root, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr


def test_fig2_call_writes_every_row(tmp_path):
    out = tmp_path / "out"
    env = {**os.environ, "OUT": str(out), "SCALE": "smoke", "BATCH": "64", "DECISIONS": "10",
           "ENV_CUBES": "1,2", "PPO_CUBES": "1", "CRL_CUBES": "2", "TIME_FACTOR": "12"}
    done = subprocess.run(["bash", "benchmarks/fig2_throughput.sh"], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=3600)
    assert done.returncode == 0, (done.stdout + done.stderr)[-4000:]
    with open(out / "env_sps_gpu.csv", newline="") as f:
        physics = list(csv.DictReader(f))
    assert {int(r["num_cubes"]) for r in physics} == {1, 2}
    with open(out / "sps_gpu.csv", newline="") as f:
        training = list(csv.DictReader(f))
    got = {(r["agent"], int(r["num_cubes"]), r["backend"]) for r in training
           if float(r["decisions_per_s"] or 0) > 0}
    assert got == {("ppo", 1, "mjx"), ("ppo", 1, "host"), ("crl", 2, "mjx"), ("crl", 2, "host")}
    for r in physics + training:
        assert r["device"].startswith("cpu") and len(r["commit"]) == 40


REHEARSED = "cpu_controls"
"""The campaign rehearsal's figure: the three one-cube agents (the GPU call's default is
fig6's four-cube arms; one-cube programs compile in a fraction of the time, so the six-minute
budget trains every job rather than one or two)."""


def test_campaign_archive_imports_into_a_clean_copy_and_rebuilds_a_figure(tmp_path):
    gpu = _repository_copy(tmp_path / "gpu")
    out = tmp_path / "out"
    env = {**os.environ, "OUT": str(out), "SCALE": "smoke", "FIGURES": REHEARSED, "BUDGET_MIN": "6",
           "SEEDS": "1", "SLOTS": "1"}
    done = subprocess.run(["bash", "benchmarks/gpu_campaign.sh"], cwd=gpu, env=env,
                          capture_output=True, text=True, timeout=1800)
    # Exit 1 means a job was killed at the deadline or failed; killed is the budget doing
    # its work (this CPU's speed decides how many fit), failed is a mistake.
    assert done.returncode in (0, 1), (done.stdout + done.stderr)[-4000:]
    archive = out / "campaign.tar.gz"
    with tarfile.open(archive) as tar:
        summary = json.load(tar.extractfile("campaign.json"))
    states = {j["experiment"]: j["state"] for j in summary["jobs"]}
    assert "failed" not in states.values(), (summary, done.stdout[-3000:])
    trained = sorted(e for e, state in states.items() if state == "done")
    assert trained, summary  # at least the calibration job fits six minutes

    clone = _repository_copy(tmp_path / "clone")
    _import(archive, clone)
    for experiment in trained:
        status = done_rule.inspect_run(clone / "results" / "smoke" / "runs" / experiment / "seed0")
        assert status.done, status.describe()
    built = snakemake(clone, f"results/smoke/{REHEARSED}.csv", "--cores", "2", "--config",
                      "scale=smoke", "train=false", "seeds=1", f"figures=[{REHEARSED}]", timeout=900)
    assert built.returncode == 0, built.stderr[-4000:]
    with open(clone / "results" / "smoke" / f"{REHEARSED}.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert {r["experiment"] for r in rows} == set(trained)
    assert all(r["n_seeds"] == "1" for r in rows)
