"""A campaign: train the missing runs of some figures inside a fixed wall-clock budget (one
short GPU call), and pack what finished for the trip back.

    python -m repro campaign --scale gpu --figures fig6,fig3 --budget-minutes 9 \\
        [--slots-per-gpu K] [--group-size G] [--render] [--archive PATH] [--max-archive-mb 16]

1. The plan: the figures' runs (`repro.pipeline.run_plan.planned_runs`, figure order, then the figure's
   experiments, then seeds) whose folders are not complete (`repro.runs.done_rule.inspect_run`). The
   missing seeds of one experiment form jobs of up to G seeds (default: all of them), each
   trained as one vmapped program (`repro train --seeds`).
2. Jobs start in priority order on free GPU slots (`repro.gpu.slots`: num_gpus x K; one on a CPU),
   but only when their estimated time fits in what is left of the budget: estimate =
   compile + steps / SPS + evaluations, from the most similar job measured so far (this
   campaign's, or a calibration file of earlier ones). A job nothing is known about starts
   only alone, as the calibration run. A job that does not fit is skipped (a later, smaller
   one may still fit).
3. A job trains into `<root>/<scale>/.campaign/<job>/` and its seed folders move into the
   results tree only once complete; at the deadline every running job is killed and its
   staging folder deleted, so an unfinished run leaves nothing that counts as done.
4. The archive (`.tar.gz`) holds the finished runs' metrics.csv and run.json, their
   policy.msgpack in priority order while the archive stays under the limit (policies left
   out are listed), and campaign.json: the plan, the estimates, what ran, how long, and why
   anything was skipped. The calibration measured here is written to
   `<root>/<scale>/campaign_calibration.json` for the next call.
5. Several GPUs: every GPU `nvidia-smi -L` lists (or CUDA_VISIBLE_DEVICES names) gets K
   slots; a job is pinned to its slot's GPU (CUDA_VISIBLE_DEVICES, one process a job) on
   the least busy GPU, and a calibration run starts alone on its GPU (on one GPU: alone).
6. `--resume-dir DIR` (a warm GPU machine's /tmp, kept between back-to-back calls): jobs
   train in DIR/<scale>/<job>/ with `repro train --stop-at <the budget's end>`, start
   whatever their estimate, stop themselves checkpointed at the first evaluation after
   which their next chunk would end past the budget (state `paused`), and the next campaign
   with the same DIR resumes them; one still running `--grace-s` after the budget is killed
   and keeps its last checkpoint. Exit status 3: jobs are left to resume.
7. `--render`: the first seed of each finished experiment gets `episode.gif` (one episode
   of its kept policy, `repro render`) inside the budget; the GIFs go into the archive
   before any policy (a 4 x 1024 CRL policy alone is larger than the archive limit).
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import tarfile
import time
import zlib
from pathlib import Path

from repro import atomic, contracts
from repro.runs.folder import RunFolder
from repro.runs.formats import RunError
from repro.registry import experiments
from repro.gpu import slots as gpu
from repro.pipeline import run_plan
from repro.registry import config as run_config
from repro.gpu.archive import install
from repro.gpu.calibration import CALIBRATION, load_calibration

STOPPED_EXIT = 3
"""`repro train`'s exit status when it stopped at `--stop-at`, checkpointed
(`repro.driver.training.STOPPED_EXIT`; not imported: that module imports JAX); also the
campaign's when jobs are left to resume."""

MiB = 2**20
RENDER_ESTIMATE_S = 90.0
"""Seconds reserved per render (a child process: imports, compile of one episode, frames)."""


@dataclasses.dataclass
class Job:
    experiment: str
    seeds: list[int]
    priority: int
    state: str = "pending"  # pending, running, done, failed, killed, skipped, paused
    estimate_s: float | None = None
    started: float | None = None
    ended: float | None = None
    reason: str = ""
    slot: str | None = None

    @property
    def name(self) -> str:
        return f"{self.experiment}_s{'-'.join(map(str, self.seeds))}"

    def record(self, t0: float) -> dict:
        rel = lambda t: None if t is None else round(t - t0, 1)  # noqa: E731
        return {"experiment": self.experiment, "seeds": self.seeds, "state": self.state,
                "estimate_s": None if self.estimate_s is None else round(self.estimate_s, 1),
                "started_s": rel(self.started), "ended_s": rel(self.ended),
                "wall_s": None if self.started is None or self.ended is None
                else round(self.ended - self.started, 1),
                "slot": self.slot, "reason": self.reason}


# ---------------------------------------------------------------- the plan


def plan(figures: list[str], scale: str, root: str | os.PathLike, seeds: int | None = None,
         group_size: int | None = None, experiment_names: list[str] | None = None) -> tuple[list[Job], list[str]]:
    """(jobs of the missing runs in priority order, notes on runs left out as invalid)."""
    if experiment_names:
        planned = [(e, s) for e in experiment_names for s in run_plan.planned_seeds(e, scale, seeds)]
    else:
        planned = run_plan.planned_runs(figures, scale, seeds)
    missing: dict[str, list[int]] = {}
    notes = []
    for experiment, seed in planned:
        status = RunFolder.of(scale, experiment, seed, root).inspect()
        if status.state == "complete":
            continue
        if status.state == "invalid":
            notes.append(f"left out (invalid): {status.describe()}")
            continue
        missing.setdefault(experiment, []).append(seed)
    jobs = []
    for experiment, todo in missing.items():
        size = group_size or len(todo)
        for i in range(0, len(todo), size):
            jobs.append(Job(experiment, todo[i:i + size], priority=len(jobs)))
    return jobs, notes


# ---------------------------------------------------------------- estimates


def _shape(experiment: str, scale: str) -> dict:
    """What a job's speed depends on: the agent's config minus budget and knobs that do
    not change the cost per step."""
    config = run_config.resolve(experiment, scale).to_dict()
    agent = {**config["agent"].pop("task"), **config["agent"]}
    keep = ("num_cubes", "control", "pd_steps", "architecture", "width", "depth", "num_envs",
            "unroll_length", "batch_size", "gradient_steps_per_iteration", "num_minibatches",
            "num_epochs", "buffer_capacity")
    return {"agent": config["experiment"]["agent"], **{k: agent.get(k) for k in keep if k in agent}}


def _steps(experiment: str, scale: str) -> int:
    return run_config.resolve(experiment, scale).agent.env_steps


def measure(job: Job, scale: str, staging: Path) -> dict | None:
    """A calibration entry from a finished job's run.json files."""
    records = []
    for seed in job.seeds:
        try:
            records.append(RunFolder(contracts.run_dir_in(staging, job.experiment, seed)).record())
        except RunError:
            return None
    r = records[0]
    steps = int(r["config"]["agent"].get("env_steps") or _steps(job.experiment, scale))
    if r.get("resumed_from_chunk"):  # this process trained only the chunks after it
        chunks = max(int(r.get("num_evals") or 2) - 1, 1)
        steps = steps * (chunks - int(r["resumed_from_chunk"])) / chunks
    train_s = max(float(r.get("train_s") or 0.0), 1e-6)
    return {"shape": _shape(job.experiment, scale), "seeds": len(job.seeds),
            "compile_s": float(r.get("compile_s") or 0.0),
            "eval_s_per_eval": float(r.get("eval_s") or 0.0) / max(int(r.get("num_evals") or 1), 1),
            "sps_per_seed": steps / train_s,
            "overhead_s": max(0.0, (job.ended - job.started) - float(r.get("wall_s") or 0.0))
            if job.started and job.ended else 0.0}


def _similarity(a: dict, b: dict) -> int:
    return sum(a.get(k) == b.get(k) for k in set(a) | set(b))


def estimate(job: Job, scale: str, calibration: list[dict], chunks: int | None = None) -> float | None:
    """Seconds the job should take, from the most similar measured job of the same agent
    (None: nothing comparable measured yet). SPS per seed scales with the measured group
    size's; a different network or task scales by nothing, so the match must share them.
    `chunks`: only its compile and first `chunks` chunks (a resumable job's first checkpoint)."""
    shape = _shape(job.experiment, scale)
    same = [c for c in calibration if c["shape"] == shape]
    if not same:
        return None
    best = min(same, key=lambda c: abs(c["seeds"] - len(job.seeds)))
    # Per-seed SPS of a group of g seeds, measured at g': assume the program's total rate
    # stays that of the measured group (the device is saturated), the conservative choice
    # when g > g'.
    total_sps = best["sps_per_seed"] * best["seeds"]
    sps_per_seed = min(best["sps_per_seed"], total_sps / len(job.seeds))
    evals = run_config.resolve(job.experiment, scale).agent.num_evals
    steps = _steps(job.experiment, scale)
    if chunks is not None:
        steps, evals = steps * chunks / max(evals - 1, 1), min(chunks + 1, evals)
    return (best["compile_s"] + best["overhead_s"] + steps / sps_per_seed
            + evals * best["eval_s_per_eval"] * max(1.0, len(job.seeds) / best["seeds"]))


# ---------------------------------------------------------------- running jobs


def job_command(job: Job, scale: str, staging: Path, slots_per_gpu: int,
                stop_at: float | None = None, checkpoint_every: int = 0) -> list[str]:
    """The job's `repro train --seeds` in a GPU slot; with `stop_at` (seconds since the epoch)
    it checkpoints and stops itself there (`--stop-at`), resumable by the same command."""
    train = [sys.executable, "-m", "repro", "train", "--experiment", job.experiment,
             "--seeds", ",".join(map(str, job.seeds)), "--scale", scale,
             "--out-root", str(staging)]
    if stop_at is not None:
        train += ["--stop-at", f"{stop_at:.1f}", "--checkpoint-every", str(checkpoint_every)]
    return [sys.executable, "-m", "repro.gpu.slots", "--slots-per-gpu", str(slots_per_gpu),
            "--lock-dir", str(staging.parent / "gpu_slots"), "--", *train]


def _stop(proc: subprocess.Popen, grace_s: float = 10.0) -> None:
    """End a job's process group (the wrapper and its training child)."""
    try:
        os.killpg(proc.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    try:
        proc.wait(timeout=grace_s)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()


def adopt(job: Job, scale: str, staging: Path, root: Path) -> list[str]:
    """Bring a finished job's complete seed folders into the results tree; return problems.

    Each destination is written under its lock (`repro.runs.folder.RunFolder.locked`, the one `repro train`
    takes), by `repro.gpu.archive.install`: a folder another process is writing is never
    touched, a complete one is kept, and the files of the new run replace the old ones
    (run.json last) without the folder ever being renamed or deleted."""
    problems = []
    for seed in job.seeds:
        src = staging / job.experiment / contracts.seed_dir_name(seed)
        identity = contracts.Identity(scale, job.experiment, seed)
        status = RunFolder(src, identity).inspect()
        if not status.done:
            problems.append(status.describe())
            continue
        dst = Path(contracts.run_dir(scale, job.experiment, seed, root))
        outcome = install(src, dst, identity, force=False)
        if outcome.action == "refused":
            problems.append(f"{dst}: kept as it is ({outcome.detail})")
    return problems


def slots(slots_per_gpu: int) -> list[str]:
    devices = gpu.visible_gpus()
    return [f"gpu{d}.{k}" for d, k in gpu.slot_order(devices, slots_per_gpu)] or ["cpu"]


def slot_device(slot_name: str) -> str | None:
    """'gpu3.1' -> '3' (the GPU a slot's job is pinned to); 'cpu' -> None."""
    return slot_name[3:].split(".")[0] if slot_name.startswith("gpu") else None


def pick_slot(free: list[str], running: list[str], alone: bool) -> str | None:
    """The free slot on the GPU with the fewest running jobs (first listed among equals);
    `alone` (a calibration run): only a slot on a GPU where nothing runs (None: none is)."""
    load = {}
    for name in running:
        load[slot_device(name)] = load.get(slot_device(name), 0) + 1
    ranked = sorted(free, key=lambda name: (load.get(slot_device(name), 0), free.index(name)))
    if alone:
        ranked = [name for name in ranked if not load.get(slot_device(name))]
    return ranked[0] if ranked else None


def run_campaign(jobs: list[Job], scale: str, root: Path, budget_s: float, slots_per_gpu: int = 1,
                 calibration: list[dict] | None = None, say=print, poll_s: float = 1.0,
                 start_margin_s: float = 5.0, resume_dir: Path | None = None,
                 grace_s: float = 60.0, checkpoint_every: int = 0) -> tuple[list[Job], list[dict]]:
    """Run `jobs` inside `budget_s` seconds; return (jobs, calibration).

    SIGTERM or SIGINT (a GPU call's time limit, Ctrl-C) ends the campaign as the deadline
    does: finished jobs are adopted, running ones are stopped (their process groups), and
    the caller still packs the archive; `stopped_by` names the signal."""
    t0 = time.monotonic()
    deadline = t0 + budget_s
    stopped_by.clear()
    previous = {}

    def stop(signum, frame):
        stopped_by.append(signal.Signals(signum).name)

    for sig in (signal.SIGTERM, signal.SIGINT):
        try:
            previous[sig] = signal.signal(sig, stop)
        except ValueError:  # not the main thread: the caller handles signals
            pass
    try:
        resume = None if resume_dir is None else (Path(resume_dir), grace_s, checkpoint_every)
        return _run_jobs(jobs, scale, root, t0, deadline, slots_per_gpu, calibration, say, poll_s,
                         start_margin_s, resume)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


stopped_by: list[str] = []
"""The signal that stopped the last `run_campaign` (empty: it ran to its end)."""


def _run_jobs(jobs, scale, root, t0, deadline, slots_per_gpu, calibration, say, poll_s,
              start_margin_s, resume=None):
    # resume: (folder kept between calls, seconds past the deadline before a kill, checkpoint_every)
    staging = root / scale / ".campaign" if resume is None else resume[0] / scale
    hard_deadline = deadline + (resume[1] if resume else 0.0)
    stop_at = None if resume is None else time.time() + (deadline - time.monotonic())
    staging.mkdir(parents=True, exist_ok=True)
    calibration = list(calibration or [])
    free = slots(slots_per_gpu)
    running: dict[str, tuple[Job, subprocess.Popen, Path]] = {}
    logs = staging / "logs"
    logs.mkdir(exist_ok=True)

    def start(job: Job, slot_name: str) -> None:
        out = staging / job.name
        if resume is None:
            shutil.rmtree(out, ignore_errors=True)
        out.mkdir(parents=True, exist_ok=True)
        log = open(logs / f"{job.name}.log", "a" if resume else "w")
        env = dict(os.environ)
        if slot_device(slot_name) is not None:  # the wrapper takes a slot of this GPU only
            env["CUDA_VISIBLE_DEVICES"] = slot_device(slot_name)
        command = job_command(job, scale, out, slots_per_gpu, stop_at, resume[2] if resume else 0)
        proc = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True, env=env)
        log.close()
        job.state, job.started, job.slot = "running", time.monotonic(), slot_name
        running[slot_name] = (job, proc, out)
        say(f"[campaign {time.monotonic() - t0:6.0f}s] start {job.name} on {slot_name} "
            f"(estimate {'unknown: calibration run' if job.estimate_s is None else f'{job.estimate_s:.0f} s'})")

    while True:
        now = time.monotonic()
        # ---- finished jobs
        for slot_name, (job, proc, out) in list(running.items()):
            if proc.poll() is None:
                continue
            job.ended = time.monotonic()
            del running[slot_name]
            free.append(slot_name)
            if proc.returncode == 0:
                entry = measure(job, scale, out)
                problems = adopt(job, scale, out, root)
                job.state = "failed" if problems else "done"
                job.reason = "; ".join(problems)
                if entry is not None:
                    calibration.append(entry)
            elif resume is not None and proc.returncode == STOPPED_EXIT:
                job.state = "paused"
                job.reason = f"checkpointed in {out} at the budget's end; the next call resumes it"
            else:
                job.state, job.reason = "failed", f"exit status {proc.returncode} (log {logs / job.name}.log)"
            if resume is None or job.state == "done":
                shutil.rmtree(out, ignore_errors=True)
            say(f"[campaign {job.ended - t0:6.0f}s] {job.state} {job.name} in "
                f"{job.ended - job.started:.0f} s {job.reason}")
        # ---- the deadline or a signal: stop what runs, start nothing (resumable jobs stop
        # themselves at the deadline; they are killed only `grace_s` after it)
        if (now >= deadline and not (resume and running)) or now >= hard_deadline or stopped_by:
            why = f"stopped by {stopped_by[0]}" if stopped_by else "still running at the deadline"
            for slot_name, (job, proc, out) in list(running.items()):
                _stop(proc)
                if resume is None:
                    shutil.rmtree(out, ignore_errors=True)
                job.state, job.ended = "killed", time.monotonic()
                job.reason = (f"{why}; its files were deleted" if resume is None else
                              f"{why}; its last checkpoint in {out}, if any, is kept for the next call")
                say(f"[campaign] killed {job.name}: {why}")
            running.clear()
            break
        # ---- start what fits
        pending = [j for j in jobs if j.state == "pending"] if now < deadline else []
        for job in pending:
            if not free:
                break
            job.estimate_s = estimate(job, scale, calibration)
            left = deadline - now - start_margin_s
            if resume is not None and _adopt_finished(job, scale, staging / job.name, root):
                job.state, job.reason = "done", "finished in an earlier call; adopted"
                say(f"[campaign {now - t0:6.0f}s] adopted {job.name}, finished in an earlier call")
                continue
            slot_name = pick_slot(free, list(running), alone=job.estimate_s is None)
            if slot_name is None:
                continue  # a calibration run starts alone on its GPU
            first = estimate(job, scale, calibration, chunks=1) if resume is not None else None
            if resume is not None and first is not None and first > left:
                job.state = "skipped"  # it could not reach a checkpoint: the next call starts it
                job.reason = f"compile and first chunk {first:.0f} s > {max(left, 0):.0f} s left"
                say(f"[campaign {now - t0:6.0f}s] skip {job.name}: {job.reason}")
                continue
            if job.estimate_s is None or resume is not None:
                pass  # a resumable job starts whatever its estimate: it checkpoints and resumes
            elif job.estimate_s > left:
                job.state = "skipped"
                job.reason = f"estimate {job.estimate_s:.0f} s > {max(left, 0):.0f} s left"
                say(f"[campaign {now - t0:6.0f}s] skip {job.name}: {job.reason}")
                continue
            free.remove(slot_name)
            start(job, slot_name)
        if not running and not any(j.state == "pending" for j in jobs):
            break
        time.sleep(poll_s)
    for job in jobs:
        if job.state == "pending":
            job.state = "skipped"
            job.reason = f"not started: {'stopped by ' + stopped_by[0] if stopped_by else 'the deadline'}"
    if resume is None:
        shutil.rmtree(staging, ignore_errors=True)
    return jobs, calibration


def _adopt_finished(job: Job, scale: str, out: Path, root: Path) -> bool:
    """Whether a resumable job's folder holds its seeds complete already (trained to the end
    in an earlier call that was cut off before adopting them): then they are adopted."""
    if not all(RunFolder(out / job.experiment / contracts.seed_dir_name(s),
                         contracts.Identity(scale, job.experiment, s)).inspect().done for s in job.seeds):
        return False
    if adopt(job, scale, out, root):
        return False
    shutil.rmtree(out, ignore_errors=True)
    return True


def render_finished(jobs: list[Job], scale: str, root: Path, deadline: float, say=print) -> list[str]:
    """Render the first seed of every finished job to <run>/episode.gif while time is left
    (`repro render` in a child process, killed at the deadline). Returns the GIFs written."""
    written = []
    for job in sorted((j for j in jobs if j.state == "done"), key=lambda j: j.priority):
        folder = Path(contracts.run_dir(scale, job.experiment, job.seeds[0], root))
        left = deadline - time.monotonic()
        if left < RENDER_ESTIMATE_S:
            say(f"[campaign] no time left to render {folder}")
            break
        cmd = [sys.executable, "-m", "repro", "render", "--run", str(folder),
               "--out", str(folder / contracts.EPISODE), "--width", "320", "--height", "240"]
        try:
            done = subprocess.run(cmd, capture_output=True, text=True, timeout=left)
        except subprocess.TimeoutExpired:
            say(f"[campaign] render of {folder} ran past the deadline")
            (folder / contracts.EPISODE).unlink(missing_ok=True)
            break
        if done.returncode == 0:
            written.append(str(folder / contracts.EPISODE))
        else:
            say(f"[campaign] render of {folder} failed: {done.stderr.strip().splitlines()[-1:]}")
    return written


# ---------------------------------------------------------------- the archive


def pack(jobs: list[Job], scale: str, root: Path, archive: Path, summary: dict,
         max_bytes: int = 16 * MiB) -> dict:
    """Write the finished runs, the calibration file and campaign.json to `archive`
    (tar.gz) under `max_bytes`; policies go in priority order while they fit. Returns what
    went in."""
    folders = []
    for job in sorted((j for j in jobs if j.state == "done"), key=lambda j: j.priority):
        for seed in job.seeds:
            run = RunFolder(contracts.run_dir(scale, job.experiment, seed, root))
            if run.done:
                folders.append(run)
    base_files = [path for f in folders for path in (f.metrics_path, f.record_path)]
    base_files += [f.episode_path for f in folders if f.episode_path.is_file()]
    if (root / scale / CALIBRATION).is_file():
        base_files.append(root / scale / CALIBRATION)
    policies = [f.policy_path for f in folders if f.policy_path.is_file()]
    # Compressed sizes, for choosing the policies; the final archive is checked again.
    budget = max_bytes - 64 * 1024  # tar headers, campaign.json, gzip framing
    used = sum(len(zlib.compress(p.read_bytes(), 6)) + 1024 for p in base_files)
    kept, left_out = [], []
    for p in policies:
        size = len(zlib.compress(p.read_bytes(), 6)) + 1024
        if used + size <= budget:
            kept.append(p)
            used += size
        else:
            left_out.append(str(p))
    while True:
        contents = {"runs": [str(f.path) for f in folders], "policies_left_out": left_out, **summary}
        data = _tar_gz(base_files + kept, root, json.dumps(contents, indent=2))
        if len(data) <= max_bytes or not kept:
            break
        left_out.insert(0, str(kept.pop()))
    if len(data) > max_bytes:
        raise RuntimeError(f"the run files alone make {len(data) / MiB:.1f} MiB > "
                           f"{max_bytes / MiB:.0f} MiB")
    archive.parent.mkdir(parents=True, exist_ok=True)
    atomic.atomic_write_bytes(archive, data)
    return {"archive": str(archive), "bytes": len(data), "runs": len(folders),
            "policies": len(kept), "policies_left_out": left_out}


def _tar_gz(files: list[Path], root: Path, campaign_json: str) -> bytes:
    """The archive: member names relative to the results root `root`
    (`<scale>/runs/<experiment>/seed<k>/<file>`), what `repro import` takes."""
    buf = io.BytesIO()
    base = root.resolve()
    with tarfile.open(fileobj=buf, mode="w:gz", compresslevel=6) as tar:
        for path in files:
            resolved = path.resolve()
            arcname = resolved.relative_to(base).as_posix()  # a file outside the root: a bug
            tar.add(resolved, arcname=arcname, recursive=False)
        info = tarfile.TarInfo("campaign.json")
        payload = campaign_json.encode()
        info.size, info.mtime = len(payload), int(time.time())
        tar.addfile(info, io.BytesIO(payload))
    return buf.getvalue()


# ---------------------------------------------------------------- command line


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    p = parser or argparse.ArgumentParser(prog="python -m repro campaign")
    p.add_argument("--scale", required=True, help=f"one of: {', '.join(experiments.SCALES)}")
    p.add_argument("--figures", help=f"comma-separated, in priority order; of: {', '.join(experiments.FIGURES)}")
    p.add_argument("--experiments", help="comma-separated experiments instead of --figures")
    p.add_argument("--budget-minutes", type=float, required=True,
                   help="wall-clock budget; jobs that cannot finish inside it do not start")
    p.add_argument("--seeds", type=int, help="seeds per experiment (default: the scale's)")
    p.add_argument("--group-size", type=int, help="seeds per vmapped job (default: all missing ones)")
    p.add_argument("--slots-per-gpu", type=int, default=1, help="jobs sharing one GPU")
    p.add_argument("--root", default=contracts.RESULTS, help="results tree (default results)")
    p.add_argument("--archive", help="tar.gz to write (default <root>/<scale>/campaign.tar.gz)")
    p.add_argument("--max-archive-mb", type=float, default=16.0)
    p.add_argument("--render", action="store_true",
                   help="render one episode (episode.gif) of each finished experiment inside the budget")
    p.add_argument("--dry-run", action="store_true", help="print the plan and estimates only")
    p.add_argument("--resume-dir", help="keep unfinished jobs checkpointed here and resume them in "
                   "the next campaign (a warm GPU machine's /tmp); jobs start whatever their estimate")
    p.add_argument("--grace-s", type=float, default=60.0,
                   help="with --resume-dir: seconds past the budget before a job still running is killed")
    p.add_argument("--checkpoint-every", type=int, default=0,
                   help="with --resume-dir: also checkpoint every N evaluations (0: only at the budget's end)")
    return p


def main(argv: list[str]) -> int:
    """`python -m repro campaign ...` (module doc)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.scale not in experiments.SCALES:
        parser.error(f"unknown scale {args.scale!r}; allowed: {', '.join(experiments.SCALES)}")
    if bool(args.figures) == bool(args.experiments):
        parser.error("give one of --figures or --experiments")
    figures = [f for f in (args.figures or "").split(",") if f]
    names = [e for e in (args.experiments or "").split(",") if e]
    for f in figures:
        if f not in experiments.FIGURES:
            parser.error(f"unknown figure {f!r}; allowed: {', '.join(experiments.FIGURES)}")
    for e in names:
        if e not in experiments.EXPERIMENTS:
            parser.error(f"unknown experiment {e!r}; allowed: {', '.join(sorted(experiments.EXPERIMENTS))}")
    for flag, value in (("--budget-minutes", args.budget_minutes), ("--slots-per-gpu", args.slots_per_gpu),
                        ("--group-size", args.group_size or 1), ("--seeds", args.seeds or 1),
                        ("--max-archive-mb", args.max_archive_mb)):
        if not value > 0:
            parser.error(f"{flag} must be > 0, got {value}")
    for flag, value in (("--grace-s", args.grace_s), ("--checkpoint-every", args.checkpoint_every)):
        if not value >= 0:
            parser.error(f"{flag} must be >= 0, got {value}")
    if args.resume_dir is None and (args.checkpoint_every or args.grace_s != 60.0):
        parser.error("--grace-s and --checkpoint-every are for resumable jobs: give --resume-dir")
    if args.seeds is not None and args.seeds > run_plan.MAX_SEEDS:
        parser.error(f"--seeds must be <= {run_plan.MAX_SEEDS} (seeds per experiment), got {args.seeds}")
    root = Path(args.root)
    archive = Path(args.archive) if args.archive else root / args.scale / "campaign.tar.gz"
    calibration_path = root / args.scale / CALIBRATION
    calibration = load_calibration(calibration_path)
    jobs, notes = plan(figures, args.scale, root, args.seeds, args.group_size, names)
    for note in notes:
        print(f"[campaign] {note}", file=sys.stderr)
    for job in jobs:
        job.estimate_s = estimate(job, args.scale, calibration)
    say = lambda line: print(line, file=sys.stderr, flush=True)  # noqa: E731
    say(f"[campaign] {len(jobs)} jobs ({sum(len(j.seeds) for j in jobs)} runs) missing for "
        f"{','.join(figures or names)} at scale {args.scale}; budget {args.budget_minutes:g} min")
    for job in jobs:
        est = "unknown" if job.estimate_s is None else f"{job.estimate_s:.0f} s"
        say(f"  {job.name}: estimate {est}")
    if args.dry_run:
        return 0
    t0 = time.monotonic()
    budget_s = args.budget_minutes * 60
    # With --render, training leaves room for one render (the renders use what is left).
    train_s = budget_s - (RENDER_ESTIMATE_S if args.render else 0.0)
    say(f"[campaign] slots: {', '.join(slots(args.slots_per_gpu))}"
        + (f"; resumable jobs in {args.resume_dir}" if args.resume_dir else ""))
    jobs, calibration = run_campaign(jobs, args.scale, root, max(train_s, 0.0),
                                     args.slots_per_gpu, calibration, say=say,
                                     resume_dir=Path(args.resume_dir) if args.resume_dir else None,
                                     grace_s=args.grace_s, checkpoint_every=args.checkpoint_every)
    stopped = list(stopped_by)
    rendered = render_finished(jobs, args.scale, root, t0 + budget_s, say) \
        if args.render and not stopped else []
    if calibration:
        atomic.atomic_write_json(calibration_path, calibration)
    summary = {"scale": args.scale, "figures": figures, "experiments": names, "stopped_by": stopped,
               "budget_minutes": args.budget_minutes, "slots_per_gpu": args.slots_per_gpu,
               "slots": slots(args.slots_per_gpu), "resume_dir": args.resume_dir,
               "wall_s": round(time.monotonic() - t0, 1), "notes": notes, "rendered": rendered,
               "jobs": [j.record(t0) for j in jobs], "calibration": calibration}
    packed = pack(jobs, args.scale, root, archive, summary, int(args.max_archive_mb * MiB))
    done = sum(len(j.seeds) for j in jobs if j.state == "done")
    say(f"[campaign] {done} runs finished; wrote {packed['archive']} "
        f"({packed['bytes'] / MiB:.2f} MiB, {packed['policies']} policies"
        + (f", {len(packed['policies_left_out'])} left out" if packed["policies_left_out"] else "") + ")")
    if stopped:
        return 128 + int(getattr(signal, stopped[0]))
    if args.resume_dir and not any(j.state == "failed" for j in jobs) \
            and any(j.state in ("paused", "killed") for j in jobs):
        return STOPPED_EXIT
    return 0 if all(j.state in ("done", "skipped") for j in jobs) else 1
