"""The cluster path, against a real SLURM: `snakemake --profile slurm` on a smoke figure.

Needs the one-node test cluster of tests/slurm/start.sh (`.ci/run` starts it); without
`sbatch` or without an idle node the tests are skipped, or fail when REPRO_REQUIRE_SLURM=1
(CI), so that CI cannot pass without the pipeline having gone through the scheduler.

One scenario, in a temporary copy of the repository, checked by several tests:

1. `snakemake --profile slurm --profile tests/slurm/profile --keep-going figures/<fig>.pdf`
   with one training run made to fail (an injected non-zero exit, see `_FAIL_HOOK`):
   the other runs finish, and Snakemake names the failed run and its SLURM log. Another
   run is preempted once its first checkpoint exists (`scontrol requeue`, what SLURM's
   preemption does to a job submitted with --requeue): SLURM starts it again and the
   training resumes from the checkpoint.
2. The same command again, without the injected failure: only the missing run is
   trained, every training job of the figure has its SLURM log, and the figure is built.

The shipped profile (slurm/config.yaml) is used as is; tests/slurm/profile only adds what
the test cluster needs (squeue status queries, short polling, kept logs).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from repro.registry import experiments
from repro.runs import formats

REPO = Path(__file__).resolve().parents[1]
FIGURE = os.environ.get("REPRO_SLURM_TEST_FIGURE", "fig4")
SCALE = "smoke"
# One seed per experiment keeps the figure's jobs few (they share one advertised GPU, so
# they run one after another); the scale's own count (2) with REPRO_SLURM_TEST_SEEDS=0.
SEEDS = int(os.environ.get("REPRO_SLURM_TEST_SEEDS", "1"))
PARTITION = os.environ.get("SLURM_PARTITION", "ci")
SNAKEMAKE_TIMEOUT_S = int(os.environ.get("REPRO_SLURM_TEST_TIMEOUT_S", "2400"))

# Injected failure: a sitecustomize module on the jobs' PYTHONPATH (sbatch exports the
# environment) that ends the one `repro train` process of the chosen run with exit
# status 3 before it does anything. Nothing in the pipeline or the package changes.
_FAIL_HOOK = textwrap.dedent(
    '''
    import os, sys
    def _value(argv, flag):
        for i, arg in enumerate(argv):
            if arg == flag and i + 1 < len(argv):
                return argv[i + 1]
            if arg.startswith(flag + "="):
                return arg.split("=", 1)[1]
    _target = os.environ.get("REPRO_TEST_FAIL_RUN", "").split()
    _argv = list(getattr(sys, "orig_argv", sys.argv))
    if (_target and "train" in _argv and any("repro" in a for a in _argv)
            and _value(_argv, "--experiment") == _target[0] and _value(_argv, "--seed") == _target[1]):
        sys.stderr.write("repro test: injected failure of %s seed %s\\n" % tuple(_target))
        sys.stderr.flush()
        os._exit(3)
    '''
)
FAIL_MARK = "repro test: injected failure"


def _cluster_problem() -> str | None:
    """Why the test cluster cannot be used, or None when it can."""
    if shutil.which("sbatch") is None:
        return "sbatch not found: no SLURM here (start one with tests/slurm/start.sh)"
    try:
        states = subprocess.run(
            ["sinfo", "-h", "-o", "%T"], capture_output=True, text=True, timeout=30
        )
    except (OSError, subprocess.TimeoutExpired) as err:
        return f"sinfo failed ({err})"
    if states.returncode != 0:
        return f"SLURM cluster not up (sinfo: {states.stderr.strip()}); run tests/slurm/start.sh"
    if not {"idle", "mixed", "allocated"} & set(states.stdout.split()):
        return f"no usable SLURM node (sinfo states: {states.stdout.split()}); run tests/slurm/start.sh"
    return None


@pytest.fixture(scope="module")
def cluster():
    problem = _cluster_problem()
    if problem:
        if os.environ.get("REPRO_REQUIRE_SLURM") == "1":
            pytest.fail(f"REPRO_REQUIRE_SLURM=1 but {problem}")
        pytest.skip(problem)


def _copy_repo(dest: Path) -> None:
    """Copy the repository's files (tracked, and untracked but not ignored) to `dest`."""
    listed = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=REPO, capture_output=True, check=True,
    ).stdout.decode().split("\0")
    for rel in filter(None, listed):
        src = REPO / rel
        if src.is_file() and not rel.startswith(("results/", "figures/")):
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    for generated in ("results", "figures"):
        (dest / generated).mkdir(exist_ok=True)


def _environment(extra: dict[str, str]) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("SLURM_", "SBATCH_"))}
    # Jobs must find this interpreter's `python -m repro` and `snakemake`, even when
    # pytest was started without activating the virtual environment.
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["SBATCH_PARTITION"] = PARTITION
    env["JAX_PLATFORMS"] = "cpu"
    env.pop("REPRO_TEST_FAIL_RUN", None)
    env.pop("PYTHONPATH", None)
    env.update(extra)
    return env


@dataclass
class Invocation:
    returncode: int
    output: str  # stdout and stderr together, in order
    submitted_logs: list[Path]  # "Job N has been submitted with SLURM jobid J (log: PATH)"


_SUBMITTED = re.compile(r"has been submitted with SLURM jobid (\d+) \(log: (.+?)\)\.?\s*$", re.M)


# Pending reasons that never resolve on their own: the request does not fit the cluster.
_HOPELESS = ("PartitionConfig", "PartitionNodeLimit", "PartitionTimeLimit", "BadConstraints",
             "ReqNodeNotAvail", "InvalidAccount", "InvalidQOS")


def _our_jobs(workdir: Path, with_comment: bool = False) -> list[tuple]:
    """(job id, state, reason[, comment]) of the SLURM jobs submitted from `workdir`."""
    listed = subprocess.run(
        ["squeue", "--states=all", "-h", "-o", "%i|%T|%r|%Z|%k"], capture_output=True, text=True
    ).stdout
    jobs = []
    for line in listed.splitlines():
        job_id, state, reason, where, comment = line.split("|", 4)
        if Path(where) == workdir:
            jobs.append((job_id, state, reason, comment) if with_comment else (job_id, state, reason))
    return jobs


def _cancel_ours(workdir: Path) -> None:
    live = [j for j, state, _ in _our_jobs(workdir) if state in ("PENDING", "RUNNING", "CONFIGURING")]
    if live:
        subprocess.run(["scancel", *live], check=False)


class _Preempter:
    """Requeue the SLURM job of one run once its first checkpoint is on disk.

    `scontrol requeue` is what preemption does to a job submitted with --requeue: the job
    is killed and queued again, and SLURM later starts the same batch script. SLURM holds
    a requeued job for about two minutes (BeginTime); `StartTime=now` lifts the hold.
    """

    def __init__(self, workdir: Path, experiment: str, seed: int):
        self.workdir, self.wildcards = workdir, f"_{experiment}_{seed}"
        self.checkpoint = workdir / _run_folder(experiment, seed) / formats.CHECKPOINT_NAME
        self.job_id: str | None = None
        self._released_at = 0.0

    def __call__(self) -> None:
        if self.job_id is not None:
            self._release()
            return
        if not self.checkpoint.exists():
            return
        for job_id, state, _, comment in _our_jobs(self.workdir, with_comment=True):
            if state == "RUNNING" and comment.endswith(self.wildcards):
                subprocess.run(["scontrol", "requeue", job_id], check=True)
                self.job_id, self._released_at = job_id, 0.0

    def _release(self) -> None:
        """Lift the requeue hold once the job is pending again (not before: it is reset)."""
        if time.monotonic() - self._released_at < 2:
            return
        self._released_at = time.monotonic()
        for job_id, state, reason in _our_jobs(self.workdir):
            if job_id == self.job_id and state == "PENDING" and reason == "BeginTime":
                subprocess.run(["scontrol", "update", f"JobId={job_id}", "StartTime=now"], check=False)


def _snakemake(workdir: Path, env: dict[str, str], name: str, on_tick=None) -> Invocation:
    command = [
        sys.executable, "-m", "snakemake",
        "--profile", "slurm",
        "--profile", str(REPO / "tests" / "slurm" / "profile"),
        "--keep-going",
        "--config", f"scale={SCALE}", f"figures=[{FIGURE}]", f"seeds={SEEDS or 'null'}",
        "--", f"figures/{FIGURE}.pdf",
    ]
    out_path = workdir.parent / f"{workdir.name}.{name}.out"
    with open(out_path, "w") as out:
        proc = subprocess.Popen(command, cwd=workdir, env=env, stdout=out, stderr=subprocess.STDOUT)
        started, last_check, problem = time.monotonic(), 0.0, None
        while proc.poll() is None:
            time.sleep(0.25)
            if on_tick is not None:
                on_tick()
            if time.monotonic() - last_check < 3:
                continue
            last_check = time.monotonic()
            stuck = [(j, r) for j, state, r in _our_jobs(workdir) if state == "PENDING" and r in _HOPELESS]
            if stuck:
                problem = f"SLURM will never start jobs {stuck}: the request does not fit the test node"
            elif time.monotonic() - started > SNAKEMAKE_TIMEOUT_S:
                problem = f"snakemake still running after {SNAKEMAKE_TIMEOUT_S} s"
            if problem:
                proc.terminate()
                try:
                    proc.wait(60)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
                _cancel_ours(workdir)
                break
    output = out_path.read_text(errors="replace")
    if problem:
        pytest.fail(f"{name}: {problem}\n" + "\n".join(output.splitlines()[-40:]))
    logs = [Path(m.group(2)) for m in _SUBMITTED.finditer(output)]
    return Invocation(proc.returncode, output, logs)


def _outputs_in_log(log: Path) -> list[str]:
    """Output files of the Snakemake job whose SLURM log this is (from its rule banner)."""
    text = log.read_text(errors="replace")
    return [p.strip() for line in re.findall(r"^\s*output: (.*)$", text, re.M) for p in line.split(",")]


def _run_folder(experiment: str, seed: int) -> str:
    return f"results/{SCALE}/runs/{experiment}/seed{seed}"


def _metrics(workdir: Path, run: str) -> Path:
    return workdir / run / "metrics.csv"


def _stamp(run: str) -> str:
    """The train job's output for a run folder: its stamp outside the folder (rules/train.smk:
    Snakemake deletes a job's outputs, so no file of the run is one)."""
    return run.replace(f"results/{SCALE}/runs/", f"logs/{SCALE}/train/", 1) + ".trained"


def _training_logs(logs: list[Path]) -> dict[str, Path]:
    """Map a run folder to the SLURM log of the train job that wrote it (by its stamp)."""
    found = {}
    for log in logs:
        for out in _outputs_in_log(log):
            m = re.fullmatch(r"logs/(\w+)/train/(\w+)/seed(\d+)\.trained", out)
            if m:
                found[_run_folder(m.group(2), int(m.group(3)))] = log
    return found


@dataclass
class Scenario:
    workdir: Path
    runs: list[str]
    failed_run: str
    first: Invocation
    second: Invocation
    mtimes_before_rerun: dict[str, int]
    failed_rule_logs: str  # the train rule's own log(s) of the failed run, before the rerun
    preempted_run: str
    preempted_job: str | None  # SLURM job id requeued, None if it ended before its checkpoint was seen


@pytest.fixture(scope="module")
def scenario(cluster, tmp_path_factory) -> Scenario:
    workdir = tmp_path_factory.mktemp("repo")
    _copy_repo(workdir)
    hook_dir = tmp_path_factory.mktemp("fail_hook")
    (hook_dir / "sitecustomize.py").write_text(_FAIL_HOOK)

    seeds = SEEDS or experiments.SCALES[SCALE].seeds
    exps = experiments.experiments_for(FIGURE)
    runs = [_run_folder(e, s) for e in exps for s in range(seeds)]
    failed_experiment, failed_seed = exps[0], seeds - 1
    preempted_experiment = exps[1]
    preempter = _Preempter(workdir, preempted_experiment, 0)

    try:
        first = _snakemake(
            workdir,
            _environment({
                "PYTHONPATH": str(hook_dir),
                "REPRO_TEST_FAIL_RUN": f"{failed_experiment} {failed_seed}",
            }),
            "first",
            on_tick=preempter,
        )
        mtimes = {r: _metrics(workdir, r).stat().st_mtime_ns for r in runs if _metrics(workdir, r).exists()}
        # The rule may send the program's output to its own log, which the rerun rewrites.
        run_id = f"{failed_experiment}/seed{failed_seed}"
        rule_logs = "".join(
            p.read_text(errors="replace") for p in sorted(workdir.glob("logs/**/*.log")) if run_id in p.as_posix()
        )
        second = _snakemake(workdir, _environment({}), "rerun")
    finally:
        _cancel_ours(workdir)
    return Scenario(
        workdir, runs, _run_folder(failed_experiment, failed_seed), first, second, mtimes, rule_logs,
        _run_folder(preempted_experiment, 0), preempter.job_id,
    )


def _error_blocks(output: str) -> list[str]:
    """Snakemake's "Error in rule ...:" reports: the header and its indented lines."""
    blocks, current = [], None
    for line in output.splitlines():
        if line.startswith("Error in rule"):
            current = [line]
            blocks.append(current)
        elif current is not None and line.startswith((" ", "\t")):
            current.append(line)
        else:
            current = None
    return ["\n".join(b) for b in blocks]


def _show(inv: Invocation, lines: int = 60) -> str:
    return "\n".join(inv.output.splitlines()[-lines:])


def test_failed_job_is_named_with_its_log(scenario):
    first = scenario.first
    assert first.returncode != 0, "the run with an injected failure should exit non-zero\n" + _show(first)
    logs = _training_logs(first.submitted_logs)
    assert scenario.failed_run in logs, (
        f"{scenario.failed_run} was not submitted through sbatch\n" + _show(first)
    )
    failed_log = logs[scenario.failed_run]
    texts = [failed_log.read_text(errors="replace"), scenario.failed_rule_logs]
    assert any(FAIL_MARK in t for t in texts), (
        f"the injected failure did not happen in {failed_log}: does the train rule call "
        f"`python -m repro train --experiment E --seed K`?"
    )
    reports = [b for b in _error_blocks(first.output) if _stamp(scenario.failed_run) in b]
    assert reports, "no error report names the failed run\n" + _show(first)
    assert any(str(failed_log) in b for b in reports), (
        f"the failed job's SLURM log {failed_log} is not named in its error report:\n{reports[0]}"
    )
    others = [b for b in _error_blocks(first.output) if _stamp(scenario.failed_run) not in b]
    assert not others, "other jobs failed too:\n" + "\n".join(others)
    assert scenario.failed_run not in scenario.mtimes_before_rerun, "the failed run left a metrics.csv"


def test_other_runs_finish_despite_the_failure(scenario):
    missing = [r for r in scenario.runs if r != scenario.failed_run and r not in scenario.mtimes_before_rerun]
    assert not missing, f"--keep-going should finish the other runs; missing: {missing}\n" + _show(scenario.first)


def test_rerun_starts_only_what_is_missing(scenario):
    second = scenario.second
    assert second.returncode == 0, _show(second)
    retrained = sorted(_training_logs(second.submitted_logs))
    assert retrained == [scenario.failed_run], f"the rerun trained {retrained}"
    for run, mtime in scenario.mtimes_before_rerun.items():
        assert _metrics(scenario.workdir, run).stat().st_mtime_ns == mtime, f"{run} was rewritten"


def test_every_training_job_went_through_sbatch_and_the_figure_is_built(scenario):
    logs = _training_logs(scenario.first.submitted_logs + scenario.second.submitted_logs)
    assert sorted(logs) == sorted(scenario.runs), "training runs without a SLURM job"
    for run, log in logs.items():
        assert log.is_file(), f"{run}: SLURM log {log} missing"
        assert _metrics(scenario.workdir, run).is_file(), f"{run}: no metrics.csv"
    figure = scenario.workdir / "figures" / f"{FIGURE}.pdf"
    assert figure.is_file() and figure.stat().st_size > 0, f"{figure} not built\n" + _show(scenario.second)


def test_preempted_job_is_requeued_and_resumes_from_its_checkpoint(scenario):
    assert scenario.preempted_job is not None, (
        f"{scenario.preempted_run}: its job ended before its first checkpoint could be seen"
    )
    run = scenario.preempted_run
    assert run in scenario.mtimes_before_rerun, (
        f"{run} did not finish after its requeue (SLURM job {scenario.preempted_job})\n" + _show(scenario.first)
    )
    for block in _error_blocks(scenario.first.output):
        assert _stamp(run) not in block, f"the preempted run was reported failed:\n{block}"
    info = json.loads((scenario.workdir / run / "run.json").read_text())
    assert info["status"] == "complete"
    assert info["resumed_from_chunk"] is not None and info["resumed_from_chunk"] >= 1, (
        f"{run} started over instead of resuming from its checkpoint: {info['resumed_from_chunk']}"
    )
