"""The host driver of every training run, shared by every agent (docs/interfaces.md, "Driver").

One host loop (`train`) trains a checked request (`repro.runs.run_request`): one seed
(`run(config, seed, out_dir)`, the agent's own program) or a seed group as one vmapped
program (`run_group(config, seeds, out_root)`; the device part of both is a
`repro.driver.multiseed.Program`). It builds the agent of a run config (`repro.registry.config.RunConfig`,
from `repro.registry.config.resolve`), evaluates it before training and after every chunk, and
writes one run folder per seed under the rules of `repro.runs.folder`:

- `metrics.csv`: one row per evaluation; columns `env_steps` (agent decisions, the paper's
  2e8 unit), `raw_steps` (0.02 s control steps), `reward`, `success`, `easy_success`
  (repro.agents.evaluation), `sps` (agent decisions per second of the chunk before the row;
  compilation and evaluation excluded; empty on the row before training), then the agent's
  chunk metrics in the order the agent returns them (empty before training). A non-finite
  value is written `nan` / `inf`: a diverged run shows as one.
- `run.json`: the resolved config, seed, scale, git commit, package versions, device,
  compile and wall times, `status` and the SHA-256 of the files published with it.

The folder is locked for the whole run (a second writer is refused), a folder holding a
complete run or a checkpoint of another config is refused unless `force`, the rows so far
are staged after every evaluation (`folder/.staging/`), and the finished files are
published together, run.json last (`repro.runs.folder.RunFolder.publish`).

A run is resumable: every `checkpoint_every` evaluations the training state, the rows so
far and the elapsed time go to the run folder's checkpoint (`RunFolder.save_checkpoint`,
`out_dir/checkpoint.ckpt` in the format of `repro.runs.checkpoint`); a
restarted run with the same config and seed continues from there, and because every
evaluation key is derived from (seed, evaluation index) the finished files are the same as
an uninterrupted run's, timing columns aside. The checkpoint is removed once the run is
published (run folders are committed; checkpoints are large). A seed group keeps one
checkpoint, the vmapped state of all its seeds and every seed's rows, in its first seed's
folder (off by default: `checkpoint_every=0`). `stop_at` (seconds since the epoch: a GPU
call's end) makes a run stop itself at the first evaluation after which the next chunk,
as long as the last one took, would end past it: it checkpoints there and raises `Stopped`
(`repro train` exits with STOPPED_EXIT); the same command continues it later. It always
trains at least one chunk, so every call makes progress.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import functools
import hashlib
import math
import os
import platform
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path
from typing import Callable

import jax
import numpy as np

from repro.runs import checkpoint, formats, run_request
from repro.driver import multiseed, policy
from repro.agents import registry
from repro.agents.base import Agent
from repro.registry.config import RunConfig, as_run_config
from repro.contracts import METRICS, POLICY, SHARED_COLUMNS, TIMING_COLUMNS
from repro.runs.folder import RunFolder
from repro.runs.formats import metrics_csv

STOPPED_EXIT = 3
"""`repro train`'s exit status when it stopped at `--stop-at` with a checkpoint to resume."""


class Stopped(Exception):
    """A run stopped at its `stop_at` after checkpointing; the same request resumes it."""

    def __init__(self, message: str, chunks: int):
        super().__init__(message)
        self.chunks = chunks


VERSIONED_PACKAGES = ("repro", "jax", "jaxlib", "flax", "optax", "mujoco", "mujoco-mjx", "warp-lang",
                      "numpy")

NOT_BIT_REPRODUCIBLE = {
    "mjx_warp": ("MJX's Warp backend is not bit-deterministic: a rerun of this seed differs "
                 "(about 1e-6 m in cube positions after one or two decisions, growing as contact "
                 "dynamics do; docs/gpu.md, 'The Warp backend')"),
}
"""Backends whose reruns of one seed are not bit-identical: run.json says so ("reproducibility")."""


def print_to_stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


# ---------------------------------------------------------------- configuration


def make_agent(config: RunConfig | dict) -> tuple[Agent, object]:
    """The agent of a run config (or of its run.json form): (Agent, the agent's config)."""
    cfg = as_run_config(config)
    return registry.get(cfg.experiment.agent).make_agent(cfg.agent), cfg.agent


def configure_compilation_cache() -> str | None:
    """Use a persistent XLA compilation cache when REPRO_JAX_CACHE (or JAX's own
    JAX_COMPILATION_CACHE_DIR) names a folder; return the folder or None."""
    path = os.environ.get("REPRO_JAX_CACHE") or os.environ.get("JAX_COMPILATION_CACHE_DIR")
    if path:
        Path(path).mkdir(parents=True, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", path)
    return path or None


# ---------------------------------------------------------------- provenance


def git_commit() -> dict:
    """Commit of the source tree this package runs from, and whether tracked files differ."""
    here = Path(__file__).resolve().parent

    def git(*args) -> str | None:
        try:
            out = subprocess.run(["git", *args], cwd=here, capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.SubprocessError):
            return None
        return out.stdout.strip() if out.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    if commit is not None and not git("ls-files", "--", str(Path(__file__).resolve())):
        # The git found is another tree's: this source is a copy inside its folder (a GPU
        # call's snapshot, `git archive` into an ignored folder), which that commit did not run.
        commit = None
    status = git("status", "--porcelain", "--untracked-files=no") if commit else None
    if commit is None and os.environ.get("REPRO_GIT_COMMIT"):
        # A copy of the tree without .git (a remote GPU machine): the launcher names the
        # commit it shipped and whether the tree differed from it.
        return {"commit": os.environ["REPRO_GIT_COMMIT"],
                "dirty": os.environ.get("REPRO_GIT_DIRTY", "unknown") == "1",
                "source": "REPRO_GIT_COMMIT"}
    return {"commit": commit, "dirty": bool(status) if status is not None else None}


@functools.lru_cache(maxsize=1)
def source_hash() -> str:
    """SHA-256 of the package's source: every .py file under the installed `repro` package,
    by relative path and content, so an uncommitted change counts."""
    package = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return "sha256:" + digest.hexdigest()


def code_identity() -> dict:
    """The code a process runs: its git commit (or the launcher's REPRO_GIT_COMMIT) and the
    hash of the package source. A checkpoint records it; resuming where the source differs
    is refused unless allowed (`repro.runs.checkpoint.resume_history`)."""
    return {"commit": git_commit().get("commit"), "source": source_hash()}


def package_versions() -> dict:
    versions = {"python": platform.python_version()}
    for name in VERSIONED_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def device_info() -> dict:
    devices = jax.devices()
    return {
        "platform": devices[0].platform,
        "device_kind": devices[0].device_kind,
        "count": len(devices),
        "host": platform.node(),
    }


# ---------------------------------------------------------------- files


def _format_eta(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    return f"{hours}:{rest // 60:02d}:{rest % 60:02d}" if hours else f"{rest // 60}:{rest % 60:02d}"


def state_bytes(agent: Agent) -> dict:
    """Bytes of one seed's training state by top-level field (CRL's `buffer` among them) and
    in `total`, from shapes alone: what a run holds on the device besides temporaries."""
    shapes = jax.eval_shape(agent.init, jax.random.PRNGKey(0))
    size = lambda tree: sum(int(np.prod(x.shape)) * x.dtype.itemsize  # noqa: E731
                            for x in jax.tree.leaves(tree))
    fields = dataclasses.fields(shapes) if dataclasses.is_dataclass(shapes) else []
    out = {f.name: size(getattr(shapes, f.name)) for f in fields}
    out["total"] = size(shapes)
    return out


# ---------------------------------------------------------------- the run


def run_record(resolved: dict, seed: int, evaluations: int, num_evals: int, provenance: dict,
               columns: list[str], **timing) -> dict:
    """The run.json of a run (before `repro.runs.folder.RunFolder.publish` adds its status and files): the
    config, identity, evaluations so far, provenance (git, versions, device, state sizes),
    the timing fields (compile_s, wall_s, train_s, eval_s, started, resumed_from_chunk,
    compilation_cache, and seed_group for a seed group) and the metrics.csv columns."""
    return {
        "config": resolved,
        "experiment": resolved["experiment"]["name"],
        "agent": resolved["experiment"]["agent"],
        "scale": resolved["scale"]["name"],
        "seed": seed,
        "evaluations": evaluations,
        "num_evals": num_evals,
        **provenance,
        **timing,
        "columns": columns,
    }


def metrics_row(agent: Agent, chunks_done: int, result: dict, chunk_metric_names: list[str],
                chunk_metrics: dict | None, sps: float | None) -> dict:
    """One metrics.csv row (the SHARED_COLUMNS, then the chunk metrics; None before training)
    from one seed's evaluation `result` after `chunks_done` chunks."""
    row = {
        "env_steps": chunks_done * agent.steps_per_chunk,
        "raw_steps": chunks_done * agent.raw_steps_per_chunk,
        "reward": float(result["reward"]),
        "success": float(result["success"]),
        "easy_success": float(result["easy_success"]),
        "sps": sps,
    }
    for name in chunk_metric_names:
        row[name] = None if chunk_metrics is None else float(chunk_metrics[name])
    return row


def kept_files(config: dict, seed: int, state, chunks: int, env_steps: int) -> dict[str, bytes]:
    """Files published with a finished run beside metrics.csv: its kept policy."""
    return {POLICY: policy.policy_bytes(config, seed, state, chunks, env_steps)}


def run(
    config: RunConfig | dict,
    seed: int,
    out_dir: str | os.PathLike,
    progress: Callable[[str], None] | None = print_to_stderr,
    checkpoint_every: int = 1,
    force: bool = False,
    allow_code_change: bool = False,
) -> list[dict]:
    """Train one seed of a resolved config; publish out_dir/{metrics.csv, run.json, policy.msgpack}.

    config:           a `repro.registry.config.RunConfig` (`repro.registry.config.resolve(name, scale)`), or
                      its dict form as a run.json's `config` records it.
    seed:             integer, 0 <= seed < 2**32, the run's only randomness.
    progress:         called with one line per evaluation (None: silent).
    checkpoint_every: evaluations between checkpoints; 0 turns checkpoints and resume off.
    force:            retrain over a complete run, an invalid folder, or a checkpoint or
                      staged run of another config (otherwise a repro.runs.formats.RunError).
    allow_code_change: resume a checkpoint written by other code (commit or package
                      source); run.json's `code_history` then names every code and the
                      chunk where it took over. Without it such a resume is a RunError.
    Returns the rows of metrics.csv as dicts. Raises ValueError for a bad seed and
    repro.runs.formats.RunError (RunLocked when another process writes the folder) before
    anything is compiled, and repro.runs.formats.DiskFull when the disk fills up (the run
    stays resumable).
    """
    request = run_request.one_seed(as_run_config(config).to_dict(), seed, out_dir)
    return train(request, progress, checkpoint_every=checkpoint_every, force=force,
                 allow_code_change=allow_code_change)[request.seeds[0]]


def run_group(
    config: RunConfig | dict,
    seeds: list[int],
    out_root: str | os.PathLike,
    progress: Callable[[str], None] | None = print_to_stderr,
    force: bool = False,
    checkpoint_every: int = 0,
    stop_at: float | None = None,
) -> dict[int, list[dict]]:
    """Train `seeds` of a resolved config as one vmapped program (`repro.driver.multiseed`); one
    ordinary run folder per seed, `out_root/<experiment>/seed<k>`, each published as `run`
    publishes one. With `checkpoint_every` > 0 or `stop_at` the group checkpoints (in its
    first seed's folder) and a restart resumes it (module doc). Returns seed -> metrics.csv rows."""
    request = run_request.seed_group(as_run_config(config).to_dict(), seeds, out_root)
    return train(request, progress, checkpoint_every=checkpoint_every, force=force, stop_at=stop_at)


def train(request: run_request.RunRequest, progress: Callable[[str], None] | None = print_to_stderr,
          checkpoint_every: int = 0, force: bool = False,
          allow_code_change: bool = False, stop_at: float | None = None) -> dict[int, list[dict]]:
    """Train a checked request (`repro.runs.run_request`): one seed, or a seed group as one
    vmapped program. Every run folder is locked for the whole run and claimed (refused when
    it holds a complete run, an invalid folder or another config's files, unless `force`);
    a publish a kill interrupted is finished instead of training again. Returns seed ->
    metrics.csv rows."""
    if checkpoint_every < 0:
        raise ValueError(f"checkpoint_every must be >= 0, got {checkpoint_every}")
    say = progress or (lambda line: None)
    with contextlib.ExitStack() as stack:
        stack.enter_context(formats.disk_full_is_an_error(request.where))
        runs = _run_folders(request)
        for seed, run in runs.items():
            stack.enter_context(run.locked())
            run.claim(formats.fingerprint(request.config, seed), force=force)
        if all([run.finish_publish() for run in runs.values()]):
            for seed, run in runs.items():  # a kill interrupted the publish
                say(f"[{request.experiment} seed {seed}] published the finished run staged in "
                    f"{run.staging_dir}")
            return {seed: [dict(r) for r in run.metrics().rows] for seed, run in runs.items()}
        return _train(request, runs, say, checkpoint_every, force, allow_code_change, stop_at)


def _run_folders(request: run_request.RunRequest) -> dict[int, RunFolder]:
    """seed -> the run folder a request writes, expecting the request's run."""
    return {seed: RunFolder(folder, request.identity(seed)) for seed, folder in request.folders.items()}


def _resume(request, folder: RunFolder, wanted: dict, code: dict, resumable: bool,
            force: bool, allow_code_change: bool):
    """(config hash, code history) of a run whose checkpoints are on, refusing a
    checkpoint of another config than `wanted` (the first seed's fingerprint) or of other
    code than `code` before anything is built (the folder's `resume_history`); (None, None)
    when checkpoints are off. A seed group's hash covers all its seeds."""
    if not resumable:
        return None, None
    seeds = {"seeds": request.seeds} if request.batched else {"seed": request.seeds[0]}
    config_hash = checkpoint.config_hash({"config": request.config, **seeds})
    history = folder.resume_history(wanted, config_hash, code, force, allow_code_change)
    return config_hash, history


def _train(request, folders: dict[int, RunFolder], say, checkpoint_every: int, force: bool,
           allow_code_change: bool = False, stop_at: float | None = None) -> dict[int, list[dict]]:
    """The host loop of every run, one seed or a group, holding the folders' locks: evaluate
    before training and after every chunk, stage the rows after every evaluation but the
    last (and checkpoint a one-seed run), publish every seed's files at the end."""
    resolved, seeds = request.config, request.seeds
    wall_start = time.perf_counter()
    started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    cache_dir = configure_compilation_cache()
    name = resolved["experiment"]["name"]
    label = f"{name} seeds {','.join(map(str, seeds))}" if request.batched else f"{name} seed {seeds[0]}"

    # ---- resume (refusing a checkpoint of another config before anything is built)
    # the run's code and (one seed's) fingerprint, once: the resume rule and every checkpoint use them
    code, wanted = code_identity(), formats.fingerprint(resolved, seeds[0])
    ckpt_hash, code_history = _resume(request, folders[seeds[0]], wanted, code,
                                      bool(checkpoint_every) or stop_at is not None,
                                      force, allow_code_change)
    agent, agent_config = make_agent(resolved)
    program = (multiseed.group_program(agent, seeds) if request.batched
               else multiseed.one_seed_program(agent, seeds[0]))
    num_evals = agent.num_chunks + 1
    t = time.perf_counter()
    state = program.init()
    rows: dict[int, list[dict]] = {s: [] for s in seeds}
    done_chunks, wall_before, resumed_from = 0, 0.0, None
    loaded = folders[seeds[0]].load_checkpoint(state, ckpt_hash) if ckpt_hash is not None else None
    if loaded is not None:
        state, meta = loaded
        if request.batched:
            rows = {s: list(meta["rows_by_seed"][str(s)]) for s in seeds}
        else:
            rows[seeds[0]] = list(meta["rows"])
        done_chunks = int(meta["chunks"])
        wall_before, resumed_from = float(meta["wall_s"]), done_chunks
        say(f"[{label}] resumed after chunk {done_chunks} of {agent.num_chunks}")
        if code_history and code_history[-1]["chunk"] == done_chunks and len(code_history) > 1:
            say(f"[{label}] the code changed after chunk {done_chunks} "
                f"({checkpoint.describe_code(code_history[-2])} -> {checkpoint.describe_code(code_history[-1])}); "
                "run.json records both (--allow-code-change)")

    # ---- compile (timed apart, so SPS excludes it)
    chunk_metric_names = list(jax.eval_shape(program.train_chunk, state)[1])
    if done_chunks < agent.num_chunks:
        program.train_chunk.lower(state).compile()
    compile_s = time.perf_counter() - t
    columns = list(SHARED_COLUMNS) + [n for n in chunk_metric_names if n not in SHARED_COLUMNS]

    if resumed_from is None or not code_history:
        code_history = [{"chunk": 0, **code}]  # a fresh start (or an unusable checkpoint)
    provenance = {"git": git_commit(), "code": code, "versions": package_versions(),
                  "device": device_info(), "state_bytes": state_bytes(agent)}
    if len(code_history) > 1:
        provenance["code_history"] = code_history
    if agent_config.task.backend in NOT_BIT_REPRODUCIBLE:
        provenance["reproducibility"] = NOT_BIT_REPRODUCIBLE[agent_config.task.backend]
    chunk_times: list[float] = []
    eval_times: list[float] = []

    def record(seed: int) -> dict:
        group = {"seed_group": seeds} if request.batched else {}
        return run_record(resolved, seed, len(rows[seed]), num_evals, provenance, columns,
                          compile_s=compile_s, wall_s=wall_before + time.perf_counter() - wall_start,
                          train_s=sum(chunk_times), eval_s=sum(eval_times), started=started,
                          resumed_from_chunk=resumed_from, compilation_cache=cache_dir, **group)

    def evaluate_rows(state, chunks_done: int, chunk_metrics: dict | None, sps: float | None) -> None:
        t = time.perf_counter()
        result = jax.device_get(program.evaluate(state, chunks_done))
        eval_times.append(time.perf_counter() - t)
        for i, s in enumerate(seeds):
            mine = None if chunk_metrics is None else program.pick(chunk_metrics, i)
            rows[s].append(metrics_row(agent, chunks_done, program.pick(result, i),
                                       chunk_metric_names, mine, sps))

    def report() -> None:
        row = rows[seeds[0]][-1]
        evals = f"[{label}] eval {len(rows[seeds[0]])}/{num_evals} steps {row['env_steps']:,}"
        if request.batched:
            success = " ".join(f"{rows[s][-1]['success']:.3f}" for s in seeds)
            sps = "-" if row["sps"] is None else f"{row['sps'] * len(seeds):,.0f}"
            say(f"{evals} success {success} sps (all seeds) {sps}")
            return
        remaining = agent.num_chunks - (len(rows[seeds[0]]) - 1)
        per_chunk = (np.mean(chunk_times) if chunk_times else math.nan) + (
            np.mean(eval_times[1:]) if len(eval_times) > 1 else 0.0
        )
        sps = "-" if row["sps"] is None else f"{row['sps']:,.0f}"
        bad = [c for c, v in row.items() if c not in TIMING_COLUMNS and isinstance(v, float)
               and not math.isfinite(v)]
        say(f"{evals} reward {row['reward']:.2f} success {row['success']:.3f} "
            f"easy {row['easy_success']:.3f} sps {sps} eta {_format_eta(remaining * per_chunk)}"
            + (f" DIVERGED (non-finite {', '.join(bad)})" if bad else ""))

    def stage() -> None:
        for s in seeds:
            folders[s].stage({METRICS: metrics_csv(rows[s], columns)}, record(s))

    checkpoint_times: list[float] = []

    def save_checkpoint(chunks: int) -> None:
        t = time.perf_counter()
        mine = ({"seed_group": seeds, "rows_by_seed": {str(s): rows[s] for s in seeds}}
                if request.batched else {"rows": rows[seeds[0]]})
        folders[seeds[0]].save_checkpoint(state, {
            "config_hash": ckpt_hash, "fingerprint": wanted,
            "seed": seeds[0], "code": code, "code_history": code_history,
            "chunks": chunks, **mine,
            "wall_s": wall_before + time.perf_counter() - wall_start,
        })
        checkpoint_times.append(time.perf_counter() - t)

    if not rows[seeds[0]]:
        evaluate_rows(state, 0, None, None)
        if agent.num_chunks:
            stage()
        report()
    for chunk in range(done_chunks, agent.num_chunks):
        # ---- train one chunk (the state is donated: only the returned one is used)
        t = time.perf_counter()
        state, chunk_metrics = program.train_chunk(state)
        chunk_metrics = jax.device_get(chunk_metrics)
        chunk_times.append(time.perf_counter() - t)
        evaluate_rows(state, chunk + 1, chunk_metrics, agent.steps_per_chunk / chunk_times[-1])
        if chunk + 1 < agent.num_chunks:
            stage()
            # ---- checkpoint (before the progress line: a kill while reporting loses nothing)
            saved = ckpt_hash is not None and checkpoint_every and (chunk + 1) % checkpoint_every == 0
            if saved:
                save_checkpoint(chunk + 1)
            # ---- stop for a later call: the next chunk, as long as this one, would end past stop_at
            next_s = chunk_times[-1] + eval_times[-1] + (checkpoint_times[-1] if checkpoint_times else 0.0)
            if stop_at is not None and time.time() + next_s > stop_at:
                if not saved:
                    save_checkpoint(chunk + 1)
                report()
                message = (f"[{label}] stopped after chunk {chunk + 1} of {agent.num_chunks} "
                           f"(the next would end {time.time() + next_s - stop_at:.0f} s past --stop-at); "
                           "checkpointed: the same command resumes it")
                say(message)
                raise Stopped(message, chunk + 1)
        report()
    for i, s in enumerate(seeds):
        files = {METRICS: metrics_csv(rows[s], columns)}
        files.update(kept_files(resolved, s, program.seed_state(state, i), agent.num_chunks,
                                rows[s][-1]["env_steps"]))
        folders[s].publish(files, record(s))  # removes the checkpoint
    return rows
