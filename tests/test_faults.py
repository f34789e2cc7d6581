"""Fault injection: each fault a skeptical user found in the pipeline, and kill -9 at random
points of a real run.

The faults (every one of them was observed before the done rule (repro.runs.done_rule) existed):

1. a run folder holding another run's files (`--out .../crl_4c_pd1/seed0` with
   `--experiment crl_4c_pd5 --seed 1`) was read as the folder's run;
2. a run killed outside Snakemake counted as done, was never resumed, and was plotted;
3. a seed with NaN metrics vanished from the mean without a word;
4. `repro train` retrained over a complete run, and overwrote a checkpoint of another config;
5. two `repro train` on one folder both ran, and mixed their files;
6. seeds >= 2**32 aliased smaller ones (2**64 crashed after creating the folder);
7. `figures/figN.pdf` had no scale in its path;
8. `train=false` trained once `--rerun-incomplete` was set;
9. a bad `--out` gave a traceback (after compiling), outputs were mode 0600, empty and
   duplicated metrics crashed or counted twice, and missing config keys were defaulted.

Then: a real smoke run of the smallest experiment (one cube) is killed with SIGKILL at
random points, publish step included, and after each kill the folder must be absent,
incomplete (and the next run resumes it), or complete with the same metrics.csv as an
uninterrupted run, timing columns aside; and the publish step, interrupted in-process at
each of its file operations, is always recovered.

Cost: the real run is trained in subprocesses (a reference, and the killed chain) that share
the persistent XLA cache `.jax_cache/smoke`; the rest is synthetic run folders, in-process
calls that stop before anything compiles, and a few Snakemake runs of the cheap rules.
"""

from __future__ import annotations

import base64
import functools
import json
import math
import os
import random
import shutil
import signal
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import jax
import numpy as np
import pandas as pd
import pytest

import helpers
from helpers import REPO, copy_workflow, run_cli
from repro.pipeline import aggregate, plots, provenance
from repro.runs import checkpoint, done_rule, formats, run_request
from repro.runs.folder import RunFolder
from repro import contracts
from repro.registry import experiments
from repro.driver import training
from repro.registry import config as run_config

# Every test here compiles or trains for minutes on 2 cores: outside `pytest -m "not slow"`.
pytestmark = pytest.mark.slow

EXPERIMENT = "ppo_1c_pd5"  # the smallest experiment of the registry: one cube, PD-5
SCALE = "smoke"
BUDGET = experiments.SCALES[SCALE].env_steps
CACHE = REPO / ".jax_cache" / SCALE
TRAIN_TIMEOUT_S = 900


# ---------------------------------------------------------------- helpers

snakemake = functools.partial(helpers.snakemake, timeout=300)


def smoke_rows(reward=(0.1, 0.4, 0.9), steps=(0, BUDGET // 2, BUDGET)) -> list[dict]:
    return [{"env_steps": s, "raw_steps": 5 * s, "reward": r, "success": 0.1 * i,
             "easy_success": 0.2 * i, "sps": None if i == 0 else 900.0}
            for i, (s, r) in enumerate(zip(steps, reward))]


def synthetic(root: Path, experiment: str, seed: int, scale: str = SCALE, rows=None,
              identity: contracts.Identity | None = None) -> Path:
    """A run folder published as a trained run is; `identity` puts another run's files in
    the folder of (experiment, seed)."""
    folder = Path(contracts.run_dir(scale, experiment, seed, root / "results"))
    RunFolder(folder, identity or contracts.Identity(scale, experiment, seed)).write_run(rows or smoke_rows(), git={"commit": "0123456789abcdef"}, device="cpu", wall_s=1.0)
    return folder


@pytest.fixture
def no_compile(monkeypatch):
    """Fail the test if anything builds an agent (the refusals must come before)."""
    def refuse(*args, **kwargs):
        raise AssertionError("an agent was built: the error should have come before compiling")

    monkeypatch.setattr(training, "make_agent", refuse)


def config_of(experiment=EXPERIMENT, scale=SCALE) -> dict:
    return run_config.resolve(experiment, scale).to_dict()


def resolved(config: dict) -> dict:
    import dataclasses

    return {**config, "agent": dataclasses.asdict(run_config.RunConfig.from_dict(config).agent)}


def planned_jobs(output: str, rule: str) -> set[tuple[str, int]]:
    import re

    found = re.findall(rf"rule {rule}:.*?wildcards: scale=\w+, experiment=(\w+), seed=(\d+)", output, re.S)
    return {(e, int(s)) for e, s in found}


def mark_incomplete(workdir: Path, path: str) -> None:
    """What Snakemake leaves when it is killed while a job runs: an `incomplete` record of
    the job's output (its persistence layout: .snakemake/incomplete/<urlsafe b64 of path>)."""
    folder = workdir / ".snakemake" / "incomplete"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / base64.urlsafe_b64encode(path.encode()).decode()).write_text(
        json.dumps({"external_jobid": None}))


# ---------------------------------------------------------------- 1. run identity


def test_folder_of_another_run_is_refused_by_train_aggregate_and_provenance(tmp_path, capsys,
                                                                           no_compile):
    out = tmp_path / "results/smoke/runs/crl_4c_pd1/seed0"
    code, err = run_cli(capsys, "train", "--experiment", "crl_4c_pd5", "--seed", "1",
                        "--scale", "smoke", "--out", str(out))
    assert code == 2 and "experiment crl_4c_pd1 != crl_4c_pd5" in err and "seed 0 != 1" in err
    assert not out.exists()

    # The same folder holding crl_4c_pd5 seed 1's files (as the old driver let happen).
    folder = synthetic(tmp_path, "crl_4c_pd1", 0, identity=contracts.Identity(SCALE, "crl_4c_pd5", 1))
    status = done_rule.inspect_run(folder)
    assert status.state == "invalid"
    assert "experiment crl_4c_pd5 != crl_4c_pd1 (run.json != folder)" in status.reasons
    assert "seed 1 != 0 (run.json != folder)" in status.reasons
    with pytest.raises(SystemExit) as exit_:
        aggregate.main(["--figure", "fig3", "--out", str(tmp_path / "fig3.csv"), str(folder)])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert str(folder) in err and "seed 1 != 0" in err and not (tmp_path / "fig3.csv").exists()
    table = provenance.provenance(["fig3"], SCALE, root=str(tmp_path / "results"))
    row = table[(table.experiment == "crl_4c_pd1") & (table.seed == 0)].iloc[0]
    assert row.status == "invalid" and "seed 1 != 0" in row.problem and row.git_commit == "0123456789ab"


# ---------------------------------------------------------------- 2-3, 8: the pipeline


@pytest.fixture(scope="module")
def fig4_world(tmp_path_factory) -> Path:
    """A workflow copy whose fig4 runs are in every state (smoke, 2 seeds per experiment):

    crl_4c_pd1 seed0  invalid: crl_4c_pd5 seed 1's files
    crl_4c_pd1 seed1  incomplete: killed by the new driver (staged rows, a checkpoint)
    crl_4c_raw seed0  incomplete in place: run.json `running`, 2 of 3 rows, a checkpoint
    crl_4c_raw seed1  complete, diverged (NaN reward from the second evaluation)
    crl_4c_pd5 seed0  complete, marked incomplete by a Snakemake killed while it ran
    crl_4c_pd5 seed1  complete
    """
    work = copy_workflow(tmp_path_factory.mktemp("fig4_world"))
    synthetic(work, "crl_4c_pd1", 0, identity=contracts.Identity(SCALE, "crl_4c_pd5", 1))
    staged = Path(contracts.run_dir(SCALE, "crl_4c_pd1", 1, work / "results"))
    with RunFolder(staged).locked():
        RunFolder(staged).stage({contracts.METRICS: formats.metrics_csv(smoke_rows()[:2], list(contracts.SHARED_COLUMNS))}, {"experiment": "crl_4c_pd1", "seed": 1, "scale": SCALE})
    (staged / formats.CHECKPOINT_NAME).write_bytes(b"state")
    legacy = Path(contracts.run_dir(SCALE, "crl_4c_raw", 0, work / "results"))
    legacy.mkdir(parents=True)
    (legacy / "metrics.csv").write_text(formats.metrics_csv(smoke_rows()[:2], list(contracts.SHARED_COLUMNS)))
    (legacy / "run.json").write_text(json.dumps({"experiment": "crl_4c_raw", "seed": 0,
                                                 "scale": SCALE, "status": "running"}))
    (legacy / formats.CHECKPOINT_NAME).write_bytes(b"state")
    synthetic(work, "crl_4c_raw", 1, rows=smoke_rows(reward=(0.3, math.nan, math.nan)))
    synthetic(work, "crl_4c_pd5", 0)
    synthetic(work, "crl_4c_pd5", 1, rows=smoke_rows(reward=(0.2, 0.5, 1.1)))
    mark_incomplete(work, "results/smoke/runs/crl_4c_pd5/seed0/metrics.csv")
    return work


FIG4 = ["--config", "scale=smoke", "figures=[fig4]", "check=false", "seeds=null"]


@pytest.fixture(scope="module")
def fig4_built(fig4_world) -> subprocess.CompletedProcess:
    """`snakemake --rerun-incomplete ... train=false` on fig4_world (the SLURM profile's
    --rerun-incomplete, and a run Snakemake marked incomplete)."""
    return snakemake(fig4_world, "--cores", "1", "--rerun-incomplete", *FIG4, "train=false")


def test_train_true_refuses_an_invalid_folder_before_any_job(fig4_world):
    result = snakemake(fig4_world, "-n", *FIG4, "train=true")
    assert result.returncode != 0
    message = result.stdout + result.stderr
    assert "results/smoke/runs/crl_4c_pd1/seed0: invalid" in message and "seed 1 != 0" in message


def test_train_false_builds_from_done_runs_only_and_never_trains(fig4_world, fig4_built):
    """With --rerun-incomplete (the SLURM profile's) and a run Snakemake marked incomplete:
    no training job; the incomplete and invalid runs are named and left out; the diverged
    seed is named in the log, the figure CSV and the provenance table."""
    result = fig4_built
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    assert "rule train:" not in output
    assert "2 of 6 runs of the configured figures are incomplete" in output
    assert "1 of 6 runs of the configured figures are invalid" in output
    assert "DIVERGED crl_4c_raw seed 1 diverged at env_steps 2,000 (non-finite reward)" in output

    table = pd.read_csv(fig4_world / "results/smoke/fig4.csv", dtype={"diverged": str})
    reward = table[table.metric == "reward"]
    assert set(reward.experiment) == {"crl_4c_raw", "crl_4c_pd5"}  # crl_4c_pd1: nothing done
    raw = reward[reward.experiment == "crl_4c_raw"].set_index("env_steps")
    assert (raw.n_seeds == 1).all() and raw["std"].isna().all()  # the killed seed is not read
    assert list(raw["mean"]) == [0.3, 0.3, 0.3] and list(raw["diverged"].fillna("")) == ["", "1", "1"]
    log = (fig4_world / "logs/smoke/aggregate/fig4.log").read_text()
    assert "DIVERGED crl_4c_raw seed 1" in log
    curves = json.loads((fig4_world / "figures/smoke/fig4.json").read_text())
    assert curves["scale"] == "smoke" and curves["diverged"] == []  # fig4 draws no reward panel
    provenance = pd.read_csv(fig4_world / "results/smoke/provenance.csv", keep_default_na=False)
    status = {(r.experiment, r.seed): r.status for r in provenance.itertuples()}
    assert status == {("crl_4c_raw", 0): "incomplete", ("crl_4c_raw", 1): "done",
                      ("crl_4c_pd1", 0): "invalid", ("crl_4c_pd1", 1): "incomplete",
                      ("crl_4c_pd5", 0): "done", ("crl_4c_pd5", 1): "done"}
    diverged = provenance[provenance.diverged != ""]
    assert list(zip(diverged.experiment, diverged.seed)) == [("crl_4c_raw", 1)]


def test_train_true_resumes_incomplete_runs_and_keeps_done_ones(fig4_world, tmp_path):
    work = copy_workflow(tmp_path / "w")
    shutil.copytree(fig4_world / "results/smoke/runs", work / "results/smoke/runs")
    shutil.rmtree(work / "results/smoke/runs/crl_4c_pd1/seed0")  # the invalid one, moved aside
    dry = snakemake(work, "-n", *FIG4, "train=true")
    assert dry.returncode == 0, dry.stderr[-3000:]
    # the absent crl_4c_pd1 seed 1 is trained, the incomplete crl_4c_raw seed 0 resumed: one
    # rule, whose only output is a stamp outside the run folder
    assert planned_jobs(dry.stdout, "train") == {("crl_4c_pd1", 0), ("crl_4c_pd1", 1), ("crl_4c_raw", 0)}
    # The marker of a killed Snakemake (as in fig4_world) names a complete run: no option
    # plans it again (tests/test_integrity.py runs the whole sequence with a failing job).
    mark_incomplete(work, "results/smoke/runs/crl_4c_pd5/seed0/metrics.csv")
    mark_incomplete(work, "logs/smoke/train/crl_4c_pd5/seed0.trained")
    again = snakemake(work, "-n", "--rerun-incomplete", *FIG4, "train=true")
    assert again.returncode == 0, again.stderr[-3000:]
    assert ("crl_4c_pd5", 0) not in planned_jobs(again.stdout, "train"), again.stdout[-3000:]


def test_figures_carry_their_scale_in_path_and_metadata(fig4_world, fig4_built, tmp_path, capsys):
    dry = snakemake(fig4_world, "-n", "--config", "scale=gpu", "figures=[fig4, fig6]",
                    "check=false", "train=true")
    assert dry.returncode == 0, dry.stderr[-2000:]
    assert "figures/gpu/fig4.pdf" in dry.stdout and "figures/smoke/" not in dry.stdout
    pdf = fig4_world / "figures/smoke/fig4.pdf"
    assert b"scale smoke" in pdf.read_bytes()
    csv = fig4_world / "results/smoke/fig4.csv"
    with pytest.raises(SystemExit) as exit_:
        plots.main(["--figure", "fig4", "--scale", "gpu", "--csv", str(csv),
                    "--out", str(tmp_path / "figures/gpu/fig4.pdf")])
    assert exit_.value.code == 2 and "is of scale smoke, not gpu" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        plots.main(["--figure", "fig4", "--csv", str(csv), "--out", str(tmp_path / "x.pdf")])
    assert "needs its scale" in capsys.readouterr().err


def test_a_required_config_key_is_never_defaulted(tmp_path):
    work = copy_workflow(tmp_path / "w")
    config = work / "config/config.yaml"
    config.write_text("\n".join(line for line in config.read_text().splitlines()
                                if not line.startswith("check:")) + "\n")
    result = snakemake(work, "-n")
    assert result.returncode != 0
    message = result.stdout + result.stderr
    assert "'check' is a required property" in message
    assert not (work / "results").exists()


# ---------------------------------------------------------------- 3. divergence, in detail


def test_diverged_seed_is_named_in_provenance_and_figure(tmp_path):
    folders = [synthetic(tmp_path, "crl_4c_pd5", 0),
               synthetic(tmp_path, "crl_4c_pd5", 1, rows=smoke_rows(reward=(0.2, math.inf, math.nan)))]
    status = done_rule.inspect_run(folders[1])
    assert status.done and status.diverged == formats.Divergence(BUDGET // 2, ("reward",))
    table = aggregate.figure_table("fig5", folders)
    fig, record = plots.draw_training_figure("fig5", table, SCALE)
    assert record["diverged"] == ["crl_4c_pd5 seed 1"]
    assert "diverged or numeric fault, last value before it carried: crl_4c_pd5 seed 1" in fig._suptitle.get_text()
    row = provenance.provenance_row(SCALE, "crl_4c_pd5", 1, root=str(tmp_path / "results"))
    assert row["status"] == "done" and row["diverged"] == "diverged at env_steps 2,000 (non-finite reward)"


def test_the_figure_names_an_arms_carried_seeds_on_one_line(tmp_path):
    bad = smoke_rows(reward=(0.2, math.inf, math.nan))
    folders = [synthetic(tmp_path, "crl_4c_pd5", 0), synthetic(tmp_path, "crl_4c_pd5", 1, rows=bad),
               synthetic(tmp_path, "crl_4c_pd5", 2, rows=bad)]
    fig, record = plots.draw_training_figure("fig5", aggregate.figure_table("fig5", folders), SCALE)
    assert record["diverged"] == ["crl_4c_pd5 seed 1", "crl_4c_pd5 seed 2"]
    assert "last value before it carried: crl_4c_pd5 seeds 1, 2" in fig._suptitle.get_text()


# ---------------------------------------------------------------- 4. no silent overwrite


def test_complete_run_is_kept_unless_forced(tmp_path, capsys, monkeypatch, no_compile):
    monkeypatch.chdir(tmp_path)  # the default --out is the committed-results path
    folder = Path(contracts.run_dir(SCALE, EXPERIMENT, 0))
    config = resolved(config_of())
    RunFolder(folder, contracts.Identity(SCALE, EXPERIMENT, 0)).write_run(smoke_rows(), config=config)
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    code, err = run_cli(capsys, "train", "--experiment", EXPERIMENT, "--seed", "0", "--scale", SCALE)
    assert code == 2 and "holds a complete run of ppo_1c_pd5 seed 0 (smoke)" in err and "--force" in err
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before

    # A complete run of another config: the differing fields are named.
    other = {**config, "agent": {**config["agent"], "learning_rate": 0.5}}
    RunFolder(folder, contracts.Identity(SCALE, EXPERIMENT, 0)).write_run(smoke_rows(), config=other)
    code, err = run_cli(capsys, "train", "--experiment", EXPERIMENT, "--seed", "0", "--scale", SCALE)
    assert code == 2 and "another config (agent.learning_rate 0.5 != 0.0001)" in err

    # --force gets past the refusal to the training itself (stubbed here: it would compile).
    calls = []
    monkeypatch.setattr(training, "_train", lambda *a, **k: calls.append(a) or [])
    code, err = run_cli(capsys, "train", "--experiment", EXPERIMENT, "--seed", "0", "--scale", SCALE,
                        "--force", "--quiet")
    assert code == 0 and len(calls) == 1
    assert done_rule.inspect_run(folder).done  # the old run stays until a new one is published


def test_checkpoint_of_another_config_is_refused_naming_the_fields(tmp_path, no_compile):
    config = config_of()
    folder = tmp_path / "run"
    folder.mkdir()
    ckpt = folder / formats.CHECKPOINT_NAME
    checkpoint.save(ckpt, {"w": np.zeros(3, np.float32)},
                    {"fingerprint": formats.fingerprint(resolved(config), 0), "chunks": 1})
    saved = ckpt.read_bytes()
    with pytest.raises(formats.RunError, match=r"checkpoint of another config \(seed 0 != 1\)"):
        training.run(config, 1, folder, progress=None)
    wider = {**config, "agent": {**config["agent"], "width": 64}}
    with pytest.raises(formats.RunError, match=r"agent\.width 32 != 64"):
        training.run(wider, 0, folder, progress=None)
    assert ckpt.read_bytes() == saved and not (folder / formats.LOCK).exists()


def test_staged_run_of_another_config_is_refused(tmp_path):
    folder = tmp_path / "run"
    with RunFolder(folder).locked():
        RunFolder(folder).stage({contracts.METRICS: "env_steps\n"}, {"config": config_of(), "seed": 3})
        with pytest.raises(formats.RunError, match=r"staged run of another config \(seed 3 != 0"):
            RunFolder(folder, contracts.Identity(SCALE, EXPERIMENT, 0)).claim(formats.fingerprint(config_of(), 0))
        RunFolder(folder, contracts.Identity(SCALE, EXPERIMENT, 0)).claim(formats.fingerprint(config_of(), 0), force=True)
    assert not formats.staging_dir(folder).exists()


# ---------------------------------------------------------------- 5. one writer


def test_second_writer_is_refused_by_the_lock(tmp_path, capsys, no_compile):
    folder = tmp_path / "results/smoke/runs/ppo_1c_pd5/seed0"
    holder = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent("""
            import sys, time
            from repro.runs.folder import RunFolder
            with RunFolder(sys.argv[1]).locked():
                print("locked", flush=True)
                time.sleep(120)
        """), str(folder)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        code, err = run_cli(capsys, "train", "--experiment", EXPERIMENT, "--seed", "0",
                            "--scale", SCALE, "--out", str(folder))
        assert code == 2 and f"being written by another process (pid {holder.pid})" in err
        with pytest.raises(formats.RunLocked):
            with RunFolder(folder).locked():
                pass
    finally:
        holder.kill()
        holder.wait(timeout=30)
    with RunFolder(folder).locked():  # released with its holder's death
        pass
    assert not (folder / formats.LOCK).exists()


# ---------------------------------------------------------------- 6. seeds


def test_seeds_are_checked_and_never_share_a_key(tmp_path, capsys):
    for seed in (2**32, 2**63 - 1, 2**64, -1):
        out = tmp_path / f"s{seed}"
        code, err = run_cli(capsys, "train", "--experiment", EXPERIMENT, "--seed", str(seed),
                            "--scale", SCALE, "--out", str(out))
        assert code == 2 and "0 <= seed < 2**32" in err and not out.exists()
        with pytest.raises(ValueError, match=r"0 <= seed < 2\*\*32"):
            run_request.check_seed(seed)
    # Below 2**32, PRNGKey(seed) is the key [0, seed]: one key per seed (the map is
    # injective), checked at the boundaries and at random seeds.
    rng = random.Random(0)
    for seed in [0, 1, 2**31 - 1, 2**31, 2**32 - 1] + [rng.randrange(2**32) for _ in range(20)]:
        assert run_request.check_seed(seed) == seed
        assert np.asarray(jax.random.key_data(jax.random.PRNGKey(seed))).tolist() == [0, seed]


# ---------------------------------------------------------------- 9. inputs and outputs


def test_bad_out_is_a_usage_error_before_anything_compiles(tmp_path, capsys, no_compile):
    a_file = tmp_path / "file"
    a_file.write_text("x")
    for out, says in ((a_file, "exists and is not a folder"), (a_file / "run", "is a file, not a folder"),
                      (Path("/proc/repro-test/run"), "is not writable")):
        code, err = run_cli(capsys, "train", "--experiment", EXPERIMENT, "--seed", "0",
                            "--scale", SCALE, "--out", str(out))
        assert code == 2 and says in err and "Traceback" not in err, err
    if os.geteuid() != 0:  # root writes anywhere: only /proc above stands for it
        locked_dir = tmp_path / "ro"
        locked_dir.mkdir(mode=0o500)
        code, err = run_cli(capsys, "train", "--experiment", EXPERIMENT, "--seed", "0",
                            "--scale", SCALE, "--out", str(locked_dir / "run"))
        assert code == 2 and "is not writable" in err


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o002])
def test_outputs_honour_the_umask(tmp_path, mask):
    old = os.umask(mask)
    try:
        folder = synthetic(tmp_path, EXPERIMENT, 0)
    finally:
        os.umask(old)
    for name in ("metrics.csv", "run.json"):
        assert stat.S_IMODE((folder / name).stat().st_mode) == 0o666 & ~mask, name


@pytest.mark.parametrize("text, says", [
    ("", "empty (no header, no evaluations)"),
    (",".join(contracts.SHARED_COLUMNS) + "\n", "a header and no evaluations"),
    ("env_steps,reward\n0,1.0\n", "lacks the shared columns"),
    (formats.metrics_csv(smoke_rows() + smoke_rows()[-1:], list(contracts.SHARED_COLUMNS)),
     "duplicated evaluations at env_steps [4000]"),
    (formats.metrics_csv(smoke_rows(), list(contracts.SHARED_COLUMNS)).replace("0.4", "lots"), "'lots' is not a number"),
], ids=["empty", "header-only", "columns", "duplicated-rows", "text"])
def test_malformed_metrics_are_errors_naming_the_file(tmp_path, capsys, text, says):
    folder = synthetic(tmp_path, EXPERIMENT, 0)
    (folder / "metrics.csv").write_text(text)
    manifest = json.loads((folder / "run.json").read_text())
    manifest["files"]["metrics.csv"] = formats.sha256_file(folder / "metrics.csv")
    (folder / "run.json").write_text(json.dumps(manifest))
    status = done_rule.inspect_run(folder)
    assert status.state == "invalid" and says in status.reasons[0] and str(folder) in status.reasons[0]
    with pytest.raises(SystemExit) as exit_:
        aggregate.main(["--figure", "fig1", "--out", str(tmp_path / "f.csv"), str(folder)])
    assert exit_.value.code == 2 and f"{folder}/metrics.csv" in capsys.readouterr().err


def test_a_seed_given_twice_counts_once_or_not_at_all(tmp_path):
    folder = synthetic(tmp_path, "crl_4c_pd5", 0)
    with pytest.raises(formats.RunError, match="given twice"):
        aggregate.figure_table("fig5", [folder, folder / "metrics.csv"])


def test_edited_metrics_no_longer_match_the_manifest(tmp_path):
    folder = synthetic(tmp_path, EXPERIMENT, 0)
    (folder / "metrics.csv").write_text(formats.metrics_csv(smoke_rows(reward=(9, 9, 9)), list(contracts.SHARED_COLUMNS)))
    status = done_rule.inspect_run(folder)
    assert status.state == "incomplete" and "not the file run.json lists" in status.reasons[0]


# ---------------------------------------------------------------- kill -9 during a real run


# A sitecustomize module for the training subprocesses: it logs every file operation the
# process makes inside REPRO_FAULT_DIR (os.replace / os.rename / os.unlink: the atomic
# writes, the checkpoint, the publish step) and sends itself SIGKILL just before the one
# REPRO_FAULT_KILL names ("7": the seventh; "replace run.json": the first with that text).
HOOK = textwrap.dedent('''
    import os, signal
    _dir = os.environ.get("REPRO_FAULT_DIR")
    if _dir:
        _dir = os.path.realpath(_dir)
        _log, _kill = os.environ.get("REPRO_FAULT_LOG"), os.environ.get("REPRO_FAULT_KILL", "")
        _count = [0]

        def _wrap(op, real, target_arg):
            def hooked(*args, **kwargs):
                target = args[target_arg] if len(args) > target_arg else None
                if isinstance(target, (str, os.PathLike)) and not any(
                        k.endswith("dir_fd") and v is not None for k, v in kwargs.items()):
                    full = os.path.realpath(os.fspath(target))
                    if full.startswith(_dir + os.sep):
                        _count[0] += 1
                        event = op + " " + os.path.relpath(full, _dir)
                        if _log:
                            with open(_log, "a") as f:
                                f.write(event + "\\n")
                        if _kill in (str(_count[0]), event):
                            os.kill(os.getpid(), signal.SIGKILL)
                return real(*args, **kwargs)
            return hooked

        os.replace = _wrap("replace", os.replace, 1)
        os.rename = _wrap("rename", os.rename, 1)
        os.unlink = _wrap("unlink", os.unlink, 0)
        os.remove = _wrap("unlink", os.remove, 0)
''')
RECOVERY_EVENTS = ("unlink checkpoint.ckpt", "unlink run.json", "replace metrics.csv",
                   "replace policy.msgpack", "replace run.json")
"""File operations of a publish into the folder (what a restart after a kill repeats)."""


def _train_env(hook_dir: Path, folder: Path, **extra) -> dict:
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "JAX_COMPILATION_CACHE_DIR": str(CACHE),
           "PYTHONPATH": str(hook_dir), "REPRO_FAULT_DIR": str(folder)}
    env.pop("REPRO_JAX_CACHE", None)
    env.update({k: str(v) for k, v in extra.items()})
    return env


def _train(folder: Path, env: dict, kill_after_s: float | None = None) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "repro", "train", "--experiment", EXPERIMENT, "--seed", "0",
               "--scale", SCALE, "--out", str(folder)]
    if kill_after_s is None:
        return subprocess.run(command, env=env, capture_output=True, text=True, timeout=TRAIN_TIMEOUT_S)
    proc = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate(timeout=kill_after_s)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGKILL)
        out, err = proc.communicate(timeout=60)
    return subprocess.CompletedProcess(command, proc.returncode, out, err)


@pytest.fixture(scope="module")
def hook_dir(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("fault_hook")
    (folder / "sitecustomize.py").write_text(HOOK)
    return folder


@pytest.fixture(scope="module")
def reference(tmp_path_factory, hook_dir) -> tuple[Path, list[str]]:
    """One uninterrupted run of the smallest experiment, and the file operations it made."""
    CACHE.mkdir(parents=True, exist_ok=True)
    root = tmp_path_factory.mktemp("reference")
    folder = Path(contracts.run_dir(SCALE, EXPERIMENT, 0, root / "results"))
    log = root / "events.log"
    done = _train(folder, _train_env(hook_dir, folder, REPRO_FAULT_LOG=log))
    assert done.returncode == 0, done.stderr[-3000:]
    assert done_rule.inspect_run(folder).done
    return folder, log.read_text().splitlines()


def _state(folder: Path, expected: list[dict]) -> str:
    """The invariant: absent, incomplete, or complete with the uninterrupted run's metrics."""
    status = done_rule.inspect_run(folder, contracts.Identity(SCALE, EXPERIMENT, 0))
    assert status.state in ("absent", "incomplete", "complete"), status.describe()
    if status.done:
        assert formats.timing_free(status.metrics) == expected, "a complete run that differs"
    return status.state


def _next_is_recovery(folder: Path) -> bool:
    """Whether the folder holds a staged complete run (a restart only finishes its publish)."""
    staged = RunFolder(folder).staged_record()
    return bool(staged) and staged.get("status") == "complete"


def test_kill_9_at_random_points_never_leaves_a_wrong_run(reference, hook_dir, tmp_path):
    ref_folder, events = reference
    expected = formats.timing_free(formats.read_metrics(ref_folder / "metrics.csv"))
    # The publish step: from the staging of the final files to the last write into the folder.
    end = events.index("unlink checkpoint.ckpt")
    publish_at = max(i for i in range(end) if events[i] == "replace .staging/metrics.csv")
    unique = [e for e in events[publish_at:events.index("unlink .lock")] if events.count(e) == 1]
    recovery = [e for e in RECOVERY_EVENTS if e in events]
    rng = random.Random(int(os.environ.get("REPRO_FAULT_SEED", "13")))
    folder = Path(contracts.run_dir(SCALE, EXPERIMENT, 0, tmp_path / "results"))
    env = lambda kill: _train_env(hook_dir, folder, REPRO_FAULT_KILL=kill)  # noqa: E731

    history = []

    def kill_at(point: str, **how):
        done = _train(folder, env(how.get("event", "")), how.get("after_s"))
        assert done.returncode == -signal.SIGKILL or (done.returncode == 0 and "after_s" in how), (
            point, done.returncode, done.stderr[-2000:])
        history.append((point, _state(folder, expected)))

    # 1. at a random instant of start-up (import, tracing, compilation)
    kill_at("random instant", after_s=rng.uniform(0.3, 2.5))
    # 2. at a random file operation of the training once its first rows are staged
    kill_at("training", event=str(rng.randrange(3, publish_at + 1)))
    # 3. at a random file operation of the publish (the ones a run makes once: the kept
    # policy's staging, the checkpoint's removal, the writes into the folder; the in-process
    # test below tries every one of them)
    kill_at("publish", event=rng.choice(unique))
    # 4-5. the restarts, killed at random points of what they do next
    for attempt in ("restart 1", "restart 2"):
        if _next_is_recovery(folder):
            kill_at(f"{attempt}: finishing the publish", event=rng.choice(recovery))
        else:
            kill_at(f"{attempt}: resumed training", event=rng.choice(unique))
    print("kill -9 points and the folder after each:", history)
    assert len(history) >= 5 and "incomplete" in {s for _, s in history}

    finished = _train(folder, env(""))
    assert finished.returncode == 0, finished.stderr[-3000:]
    assert _state(folder, expected) == "complete"
    assert sorted(p.name for p in folder.iterdir()) == sorted(p.name for p in ref_folder.iterdir())
    again = _train(folder, env(""))
    assert again.returncode == 2 and "holds a complete run" in again.stderr


class Crash(Exception):
    """Stands in for a kill between two file operations (in-process, so every one is tried)."""


def _crash_at(monkeypatch, index: int) -> list[str]:
    seen: list[str] = []
    for name in ("replace", "unlink"):
        real = getattr(os, name)

        def hooked(*args, _real=real, _name=name, **kwargs):
            seen.append(f"{_name} {args[0]}")
            if len(seen) == index:
                raise Crash
            return _real(*args, **kwargs)

        monkeypatch.setattr(os, name, hooked)
    return seen


@pytest.mark.parametrize("over_old_run", [False, True], ids=["fresh", "forced-over-complete"])
def test_publish_interrupted_anywhere_is_whole_or_recoverable(reference, tmp_path, monkeypatch,
                                                              over_old_run):
    ref_folder, _ = reference
    files = {p.name: p.read_bytes() for p in ref_folder.iterdir() if p.name != contracts.MANIFEST}
    record = {k: v for k, v in formats.read_record(ref_folder / contracts.MANIFEST).items()
              if k not in ("status", "files")}
    new = formats.timing_free(formats.read_metrics(ref_folder / contracts.METRICS))
    old_rows = smoke_rows()

    def prepared(k: int) -> Path:
        folder = Path(contracts.run_dir(SCALE, EXPERIMENT, 0, tmp_path / f"k{k}" / "results"))
        if over_old_run:
            RunFolder(folder, contracts.Identity(SCALE, EXPERIMENT, 0)).write_run(old_rows)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / formats.CHECKPOINT_NAME).write_bytes(b"state")
        return folder

    counted = prepared(0)
    with monkeypatch.context() as m:  # count the file operations of one publish
        seen = _crash_at(m, 0)
        RunFolder(counted).publish(files, record)
    count = len(seen)
    assert count >= 6
    states = set()
    for k in range(1, count + 1):
        folder = prepared(k)
        with monkeypatch.context() as m:
            _crash_at(m, k)
            with pytest.raises(Crash):
                RunFolder(folder).publish(files, record)
        status = done_rule.inspect_run(folder)
        assert status.state in ("incomplete", "complete"), (k, status.describe())
        if status.done:  # the old run whole, or the new one whole: never a mix
            assert formats.timing_free(status.metrics) in (new, formats.timing_free(
                formats.parse_metrics(formats.metrics_csv(old_rows, list(contracts.SHARED_COLUMNS))))), k
        states.add(status.state)
        RunFolder(folder).finish_publish() or RunFolder(folder).publish(files, record)  # what a restart does
        assert done_rule.inspect_run(folder).done and formats.timing_free(done_rule.inspect_run(folder).metrics) == new, k
    assert "incomplete" in states
