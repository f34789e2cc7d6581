"""A campaign over several GPUs that resumes across calls (issue 43): `repro campaign
--resume-dir` and benchmarks/gpu_multi_campaign.sh.

Fast tests drive the campaign's scheduler with stand-in jobs (a child process that records
the GPU it was pinned to and exits as `repro train --stop-at` does, or never ends) on a fake
machine of two GPUs (CUDA_VISIBLE_DEVICES=0,1 on this CPU: each slot is a CPU process). The
slow rehearsal runs the GPU call's script twice back to back, as two device calls of a warm
machine would, with only its size knobs changed: the first call's budget ends before any job
can finish, so every job stops checkpointed; the second resumes them; both archives are
imported into a clean copy where a figure is rebuilt with train=false.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

from helpers import REPO, copy_workflow, snakemake

from repro.gpu import campaign
from repro.runs import done_rule

SCALE = "smoke"
MiB = 2**20


def test_slots_fill_every_gpu_least_busy_first(monkeypatch):
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "0,1")
    names = campaign.slots(2)
    assert names == ["gpu0.0", "gpu1.0", "gpu0.1", "gpu1.1"]
    assert [campaign.slot_device(n) for n in names] == ["0", "1", "0", "1"]
    assert campaign.slot_device("cpu") is None
    # gpu0 holds a job: the next goes to gpu1, then gpu0's second slot.
    assert campaign.pick_slot(["gpu1.0", "gpu0.1", "gpu1.1"], ["gpu0.0"], alone=False) == "gpu1.0"
    assert campaign.pick_slot(["gpu0.1", "gpu1.1"], ["gpu0.0", "gpu1.0"], alone=False) == "gpu0.1"
    # A calibration run starts only alone on its GPU: on one GPU, only when nothing runs.
    assert campaign.pick_slot(["gpu0.1", "gpu1.1"], ["gpu0.0", "gpu1.0"], alone=True) is None
    assert campaign.pick_slot(["gpu0.1", "gpu1.0", "gpu1.1"], ["gpu0.0"], alone=True) == "gpu1.0"
    assert campaign.pick_slot(["gpu0.1"], ["gpu0.0"], alone=True) is None
    assert campaign.pick_slot(["cpu"], [], alone=True) == "cpu"


def _entry(experiment: str, seeds: int, sps_per_seed: float) -> dict:
    return {"shape": campaign._shape(experiment, SCALE), "seeds": seeds, "compile_s": 10.0,
            "eval_s_per_eval": 1.0, "sps_per_seed": sps_per_seed, "overhead_s": 2.0}


def test_first_chunk_estimate_is_compile_one_chunk_and_two_evaluations():
    job = campaign.Job("crl_1c_pd5", [0, 1], 0)
    calibration = [_entry("crl_1c_pd5", 2, 100.0)]
    steps = campaign._steps("crl_1c_pd5", SCALE)  # 2 chunks (3 evaluations) at smoke
    assert campaign.estimate(job, SCALE, calibration, chunks=1) == pytest.approx(
        10 + 2 + steps / 2 / 100 + 2 * 1.0)
    assert campaign.estimate(job, SCALE, calibration) == pytest.approx(10 + 2 + steps / 100 + 3 * 1.0)


def test_a_resumed_run_is_measured_on_the_chunks_it_trained(monkeypatch, tmp_path):
    """A run resumed after chunk 1 of 2 trained half its steps in the process that finished it."""
    steps = campaign._steps("crl_1c_pd5", SCALE)
    record = {"config": {"agent": {"env_steps": steps}}, "train_s": 4.0, "compile_s": 1.0,
              "eval_s": 2.0, "num_evals": 3, "wall_s": 9.0, "resumed_from_chunk": 1}
    monkeypatch.setattr(campaign.RunFolder, "record", lambda self: dict(record))
    job = campaign.Job("crl_1c_pd5", [0], 0, started=0.0, ended=10.0)
    assert campaign.measure(job, SCALE, tmp_path)["sps_per_seed"] == pytest.approx(steps / 2 / 4.0)
    record["resumed_from_chunk"] = None
    assert campaign.measure(job, SCALE, tmp_path)["sps_per_seed"] == pytest.approx(steps / 4.0)


STAND_IN = """
import os, sys, time
out = sys.argv[sys.argv.index('--out-root') + 1]
stop_at = float(sys.argv[sys.argv.index('--stop-at') + 1])
open(os.path.join(out, 'device'), 'a').write(os.environ.get('CUDA_VISIBLE_DEVICES', '-') + '\\n')
if os.environ.get('STAND_IN_HANG'):
    time.sleep(600)
time.sleep(max(0.0, stop_at - time.time()))
sys.exit(3)  # stopped at --stop-at, checkpointed
"""


def _stand_in(monkeypatch, tmp_path):
    script = tmp_path / "stand_in.py"
    script.write_text(STAND_IN)
    real = campaign.job_command

    def command(job, scale, staging, slots_per_gpu, stop_at=None, checkpoint_every=0):
        train = real(job, scale, staging, slots_per_gpu, stop_at, checkpoint_every)
        wrapper = train[: train.index("--") + 1]  # the GPU slot wrapper, as in a real call
        return wrapper + [sys.executable, str(script)] + train[train.index("train") + 1:]

    monkeypatch.setattr(campaign, "job_command", command)
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "0,1")


def test_resumable_jobs_run_one_per_gpu_stop_at_the_budget_and_keep_their_folders(monkeypatch, tmp_path):
    _stand_in(monkeypatch, tmp_path)
    jobs = [campaign.Job("crl_1c_pd5", [0, 1], 0), campaign.Job("ppo_1c_pd5", [0, 1], 1),
            campaign.Job("stablecrl_1c_pd5", [0, 1], 2)]
    lines = []
    done, _ = campaign.run_campaign(jobs, SCALE, tmp_path / "results", budget_s=3.0,
                                    say=lines.append, poll_s=0.05, resume_dir=tmp_path / "keep",
                                    grace_s=30.0)
    # Both GPUs, one job each, at once (uncalibrated: each alone on its GPU); the third waits
    # for a free GPU and the budget ends first.
    assert [j.state for j in done] == ["paused", "paused", "skipped"], lines
    assert {j.slot for j in done[:2]} == {"gpu0.0", "gpu1.0"}
    assert abs(done[0].started - done[1].started) < 1.0
    devices = {(tmp_path / "keep" / SCALE / j.name / "device").read_text() for j in done[:2]}
    assert devices == {"0\n", "1\n"}  # each process saw its own GPU only
    assert (tmp_path / "keep" / SCALE / done[0].name).is_dir()  # kept for the next call
    assert not (tmp_path / "results" / SCALE / "runs").exists()
    # The next call finds the same jobs and starts them again in the same folders.
    again, _ = campaign.run_campaign([campaign.Job("crl_1c_pd5", [0, 1], 0)], SCALE, tmp_path / "results",
                                     budget_s=1.0, say=lines.append, poll_s=0.05,
                                     resume_dir=tmp_path / "keep", grace_s=30.0)
    assert again[0].state == "paused"
    assert (tmp_path / "keep" / SCALE / again[0].name / "device").read_text().count("\n") == 2


def test_a_job_still_running_past_the_grace_is_killed_and_keeps_its_folder(monkeypatch, tmp_path):
    _stand_in(monkeypatch, tmp_path)
    monkeypatch.setenv("STAND_IN_HANG", "1")
    jobs = [campaign.Job("crl_1c_pd5", [0], 0)]
    done, _ = campaign.run_campaign(jobs, SCALE, tmp_path / "results", budget_s=0.5,
                                    say=lambda line: None, poll_s=0.05,
                                    resume_dir=tmp_path / "keep", grace_s=1.0)
    assert done[0].state == "killed" and "kept for the next call" in done[0].reason
    assert done[0].ended - done[0].started < 20
    assert (tmp_path / "keep" / SCALE / done[0].name).is_dir()  # not deleted: its checkpoint would be there


def _campaign_cli(capsys, *args) -> tuple[int, str]:
    with pytest.raises(SystemExit) as exit_:
        campaign.main(list(args))
    return exit_.value.code, capsys.readouterr().err


def test_resume_options_are_checked_before_anything_starts(tmp_path, capsys):
    base = ["--scale", SCALE, "--experiments", "crl_1c_pd5", "--budget-minutes", "1",
            "--root", str(tmp_path / "results")]
    for extra, says in ((["--grace-s", "5"], "give --resume-dir"),
                        (["--resume-dir", str(tmp_path / "k"), "--grace-s", "-1"], "--grace-s must be >= 0"),
                        (["--resume-dir", str(tmp_path / "k"), "--checkpoint-every", "-2"],
                         "--checkpoint-every must be >= 0")):
        code, err = _campaign_cli(capsys, *base, *extra)
        assert code == 2 and says in err, err[-2000:]
    code, err = _campaign_cli(capsys, "--scale", "gpu9", "--experiments", "crl_1c_pd5",
                              "--budget-minutes", "1")
    assert code == 2 and "allowed: smoke" in err, err[-2000:]
    assert not (tmp_path / "results").exists() and not (tmp_path / "k").exists()


# ---------------------------------------------------------------- the scale's arithmetic


def _sizing():
    import importlib.util

    spec = importlib.util.spec_from_file_location("gpu_multi_scale", REPO / "benchmarks" / "gpu_multi_scale.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_sizing_arithmetic_against_hand_computed_values():
    sizing = _sizing()
    # 2e7 decisions in 10 chunks: ceil(2e7 / 655,360) = 31 CRL iterations a chunk; PPO's
    # 327,680-decision iterations: ceil(2e7 / 3,276,800) = 7 a chunk.
    assert sizing.decisions_of(20_000_000, 65_536, 10) == 31 * 655_360 == 20_316_160
    assert sizing.decisions_of(20_000_000, 2048 * 160, 10) == 7 * 3_276_800 == 22_937_600
    # 2 seeds x 1,000 decisions at 100/s = 20 s; 5 evaluations x 0.5 s x 2 seeds = 5 s; two
    # boundaries of one 5-s chunk and a 2-s checkpoint = 14 s.
    assert sizing.job_seconds(1000, 2, 100.0, 4, 0.5, 3, 2.0) == pytest.approx(39.0)
    assert sizing.job_seconds(1000, 2, 100.0, 4, 0.5, 1, 2.0) == pytest.approx(25.0)
    # 5 -> gpu0, 3 -> gpu1, 3 -> gpu1 (free at 3), 2 -> gpu0 (free at 5 < 6): ends at 7.
    assert sizing.makespan([5, 3, 3, 2], 2) == 7
    assert sizing.group_rate({1: 22_000.0, 2: 39_000.0}, 3) == 39_000.0
    assert sizing.group_rate({1: 22_000.0, 2: 39_000.0}, 1) == 22_000.0
    with pytest.raises(ValueError, match="no measured group"):
        sizing.group_rate({2: 39_000.0}, 1)
    # 3 calls of 480 s, less 3 process starts of 15 s, a 50-s compile and two cached of 6 s.
    assert sizing.training_s_per_gpu(50.0, 6.0, 3, 480.0) == pytest.approx(1440 - 45 - 50 - 12)
    assert sizing.session_s(3, 480.0) == pytest.approx(120 + 3 * (480 + 45))


def test_the_sizing_reads_the_committed_runs():
    sizing = _sizing()
    m = sizing.measurements(REPO.parent / "shared" / "gpu") if (REPO.parent / "shared" / "gpu").is_dir() else None
    if m is None:
        pytest.skip("the shared H200 CSVs are not beside this checkout")
    # docs/gpu.md: r = 1's group of two trained 5,242,880 decisions a seed in 269 s (268.76).
    assert m["crl"][0]["seeds"] == 2
    assert m["crl"][0]["rate"] == pytest.approx(2 * 5_242_880 / 268.76, rel=1e-3)
    assert m["crl_warp_1seed_h100"] == 44_531 and m["crl_jax_1seed_h100"] == 22_342


# ---------------------------------------------------------------- the rehearsal


REHEARSED = "cpu_controls"
TRAINED = ("ppo_1c_pd5", "crl_1c_pd5")
"""Two of the figure's three one-cube agents, 2 seeds each: one seed group per fake GPU."""


def _repository_copy(dest: Path) -> Path:
    copy_workflow(dest)
    shutil.copytree(REPO / "benchmarks", dest / "benchmarks")
    shutil.copytree(REPO / "results", dest / "results",
                    ignore=shutil.ignore_patterns(".lock", ".staging", ".campaign", "*.msgpack"))
    return dest


def _call(repo: Path, out: Path, state: Path, **knobs) -> subprocess.CompletedProcess:
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "OUT": str(out), "STATE": str(state),
           "SCALE": SCALE, "GPUS": "0,1", "EXPERIMENTS": ",".join(TRAINED), "SEEDS": "2", **knobs}
    shutil.rmtree(out, ignore_errors=True)  # a device call's $OUT starts empty
    return subprocess.run(["bash", "benchmarks/gpu_multi_campaign.sh"], cwd=repo, env=env,
                          capture_output=True, text=True, timeout=3600)


def _returned(out: Path) -> list[Path]:
    """What a device call brings back from $OUT, checked against its limits: at most 8 files of
    16 MiB, 64 MiB together, no deeper than $OUT/a/b/file."""
    files = [p for p in out.rglob("*") if p.is_file()]
    assert len(files) <= 8, files
    assert all(p.stat().st_size <= 16 * MiB for p in files)
    assert sum(p.stat().st_size for p in files) <= 64 * MiB
    assert all(len(p.relative_to(out).parts) <= 3 for p in files), files
    return files


def _summary(archive: Path) -> dict:
    with tarfile.open(archive) as tar:
        return json.load(tar.extractfile("campaign.json"))


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("REPRO_LONG_REHEARSALS"),
                    reason="REPRO_LONG_REHEARSALS=1 runs it (its two calls compile a CRL and a PPO group each and ran past 25 minutes on the loaded 2-core machine; not yet timed on CI's)")
def test_two_calls_on_two_fake_gpus_resume_and_rebuild_a_figure(tmp_path):
    repo = _repository_copy(tmp_path / "gpu")
    state = tmp_path / "tmp_of_the_machine"
    # Call 1: the budget ends at once; each job compiles, trains one chunk, stops checkpointed.
    first = _call(repo, tmp_path / "out1", state, BUDGET_MIN="0.05", GRACE_S="3000")
    assert first.returncode == 3, (first.stdout + first.stderr)[-4000:]
    _returned(tmp_path / "out1")
    summary = _summary(tmp_path / "out1" / "campaign.tar.gz")
    assert sorted(j["state"] for j in summary["jobs"]) == ["paused", "paused"], summary["jobs"]
    assert sorted(j["slot"] for j in summary["jobs"]) == ["gpu0.0", "gpu1.0"]
    assert summary["runs"] == []
    # Call 2, back to back on the same machine (its /tmp kept): the jobs resume and finish.
    second = _call(repo, tmp_path / "out2", state, BUDGET_MIN="30", GRACE_S="60")
    assert second.returncode == 0, (second.stdout + second.stderr)[-4000:]
    files = _returned(tmp_path / "out2")
    assert {p.name for p in files} >= {"campaign.tar.gz", "campaign.log", "jobs.tar.gz"}
    summary = _summary(tmp_path / "out2" / "campaign.tar.gz")
    assert sorted(j["state"] for j in summary["jobs"]) == ["done", "done"], summary["jobs"]
    assert len(summary["runs"]) == 4

    clone = _repository_copy(tmp_path / "clone")
    for out in ("out1", "out2"):
        done = subprocess.run([sys.executable, "-m", "repro", "import", str(tmp_path / out / "campaign.tar.gz"),
                               "--root", str(clone / "results")], cwd=clone, capture_output=True,
                              text=True, timeout=300)
        assert done.returncode == 0, done.stdout + done.stderr
    for experiment in TRAINED:
        for seed in (0, 1):
            folder = clone / "results" / SCALE / "runs" / experiment / f"seed{seed}"
            assert done_rule.inspect_run(folder).done, folder
            record = json.loads((folder / "run.json").read_text())
            assert record["resumed_from_chunk"] == 1 and record["seed_group"] == [0, 1]
    built = snakemake(clone, f"results/{SCALE}/{REHEARSED}.csv", "--cores", "2", "--config",
                      f"scale={SCALE}", "train=false", "seeds=2", f"figures=[{REHEARSED}]", timeout=900)
    assert built.returncode == 0, built.stderr[-4000:]
    with open(clone / "results" / SCALE / f"{REHEARSED}.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert {r["experiment"] for r in rows} == set(TRAINED)
    assert all(r["n_seeds"] == "2" for r in rows)
