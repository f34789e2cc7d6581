"""`repro campaign`: missing runs in priority order inside a budget, only finished runs
count, and one small archive of them.

One end-to-end campaign trains a smoke run of the one-cube PPO experiment in a child
process; the budget logic is tested with synthetic calibrations (no training).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tarfile

import pytest

from repro.gpu import campaign
from repro.runs import done_rule
from repro.gpu.calibration import CALIBRATION

SCALE = "smoke"


def test_plan_follows_figure_order_and_groups_seeds(tmp_path):
    jobs, notes = campaign.plan(["fig6", "fig3"], SCALE, tmp_path)
    names = [j.experiment for j in jobs]
    assert names[:6] == ["crl_4c_pd5", "crl_4c_pd5_r2", "crl_4c_pd5_r6", "crl_4c_pd5_r12",
                         "crl_4c_pd5_r48", "ppo_4c_pd5"]
    assert len(names) == len(set(names))  # fig3's crl_4c_pd5 and ppo_4c_pd5 are not repeated
    assert all(j.seeds == [0, 1] for j in jobs) and not notes
    small, _ = campaign.plan(["fig6"], SCALE, tmp_path, group_size=1)
    assert [(j.experiment, j.seeds) for j in small[:2]] == [("crl_4c_pd5", [0]), ("crl_4c_pd5", [1])]


def _entry(experiment: str, seeds: int, sps_per_seed: float, compile_s: float = 10.0) -> dict:
    return {"shape": campaign._shape(experiment, SCALE), "seeds": seeds, "compile_s": compile_s,
            "eval_s_per_eval": 1.0, "sps_per_seed": sps_per_seed, "overhead_s": 2.0}


def test_estimate_uses_the_matching_measurement():
    job = campaign.Job("crl_4c_pd5_r12", [0, 1], 0)
    assert campaign.estimate(job, SCALE, []) is None
    # Another repetition factor costs the same per step; another agent or task does not count.
    calibration = [_entry("ppo_4c_pd5", 2, 1.0), _entry("crl_4c_pd5", 2, 400.0)]
    steps = campaign._steps("crl_4c_pd5_r12", SCALE)
    evals = 3
    assert campaign.estimate(job, SCALE, calibration) == pytest.approx(10 + 2 + steps / 400 + evals * 1.0)
    # A group larger than the measured one gets the measured total rate, shared.
    bigger = campaign.Job("crl_4c_pd5_r12", [0, 1, 2, 3], 0)
    assert campaign.estimate(bigger, SCALE, calibration) == pytest.approx(
        10 + 2 + steps / 200 + evals * 2.0)


def test_jobs_that_cannot_finish_are_not_started(tmp_path):
    jobs = [campaign.Job("ppo_1c_pd5", [0], 0)]
    slow = [_entry("ppo_1c_pd5", 1, sps_per_seed=1.0)]  # 4,000 steps at 1 step/s
    done, _ = campaign.run_campaign(jobs, SCALE, tmp_path, budget_s=60, calibration=slow,
                                    say=lambda line: None, poll_s=0.05)
    assert done[0].state == "skipped" and "estimate" in done[0].reason
    assert not (tmp_path / SCALE / "runs").exists()


def _campaign(tmp_path, *args, timeout=900):
    env = {**os.environ, "XLA_FLAGS": os.environ.get(
        "XLA_FLAGS", "--xla_cpu_enable_concurrency_optimized_scheduler=false")}
    return subprocess.run(
        [sys.executable, "-m", "repro", "campaign", "--scale", SCALE, "--experiments", "ppo_1c_pd5",
         "--seeds", "1", "--root", str(tmp_path / "results"), "--archive", str(tmp_path / "out.tar.gz"),
         *args], capture_output=True, text=True, timeout=timeout, env=env)


def _archive(tmp_path) -> tuple[list[str], dict]:
    with tarfile.open(tmp_path / "out.tar.gz") as tar:
        names = tar.getnames()
        summary = json.load(tar.extractfile("campaign.json"))
    return names, summary


def test_a_run_killed_at_the_deadline_leaves_nothing(tmp_path):
    done = _campaign(tmp_path, "--budget-minutes", "0.05")
    assert done.returncode == 1, done.stderr[-2000:]
    folder = tmp_path / "results" / SCALE / "runs" / "ppo_1c_pd5" / "seed0"
    assert done_rule.inspect_run(folder).state == "absent"
    assert not (tmp_path / "results" / SCALE / ".campaign").exists()
    names, summary = _archive(tmp_path)
    assert names == ["campaign.json"]
    assert [j["state"] for j in summary["jobs"]] == ["killed"]


@pytest.mark.slow
def test_campaign_trains_packs_and_calibrates(tmp_path):
    done = _campaign(tmp_path, "--budget-minutes", "12")
    assert done.returncode == 0, done.stderr[-3000:]
    folder = tmp_path / "results" / SCALE / "runs" / "ppo_1c_pd5" / "seed0"
    assert done_rule.inspect_run(folder).done
    names, summary = _archive(tmp_path)
    prefix = "smoke/runs/ppo_1c_pd5/seed0/"  # relative to the results root
    assert {prefix + f for f in ("metrics.csv", "run.json", "policy.msgpack")} <= set(names)
    assert f"{SCALE}/{CALIBRATION}" in names  # the next call starts calibrated
    assert (tmp_path / "out.tar.gz").stat().st_size < 16 * 2**20
    assert summary["jobs"][0]["state"] == "done" and summary["policies_left_out"] == []
    calibration = json.loads((tmp_path / "results" / SCALE / CALIBRATION).read_text())
    assert calibration[0]["sps_per_seed"] > 0
    # Nothing is missing now: a second campaign plans no job and packs nothing new.
    again = _campaign(tmp_path, "--budget-minutes", "1", "--dry-run")
    assert again.returncode == 0 and "0 jobs" in again.stderr
    # The archive comes back with `repro import`, into another results root (a fresh clone).
    from repro.gpu import archive

    clone = tmp_path / "clone" / "results"
    report = archive.import_archive(tmp_path / "out.tar.gz", clone)
    assert [o.action for o in report.runs] == ["imported"], report.describe()
    imported = clone / SCALE / "runs" / "ppo_1c_pd5" / "seed0"
    assert done_rule.inspect_run(imported).done
    for name in ("metrics.csv", "run.json", "policy.msgpack"):
        assert (imported / name).read_bytes() == (folder / name).read_bytes()
    assert json.loads((clone / SCALE / CALIBRATION).read_text()) == calibration
    assert [o.action for o in archive.import_archive(tmp_path / "out.tar.gz", clone).runs] == ["unchanged"]
