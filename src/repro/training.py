"""The host driver of a training run, shared by every agent (docs/interfaces.md, "Driver").

`run(config, seed, out_dir)` builds the agent of a run config (`repro.config.RunConfig`,
from `repro.config.resolve`), evaluates it before training and after every chunk, and
writes the run folder under the rules of `repro.publishing`:

- `metrics.csv`: one row per evaluation; columns `env_steps` (agent decisions, the paper's
  2e8 unit), `raw_steps` (0.02 s control steps), `reward`, `success`, `easy_success`
  (repro.evaluation), `sps` (agent decisions per second of the chunk before the row;
  compilation and evaluation excluded; empty on the row before training), then the agent's
  chunk metrics in the order the agent returns them (empty before training). A non-finite
  value is written `nan` / `inf`: a diverged run shows as one.
- `run.json`: the resolved config, seed, scale, git commit, package versions, device,
  compile and wall times, `status` and the SHA-256 of the files published with it.

The folder is locked for the whole run (a second writer is refused), a folder holding a
complete run or a checkpoint of another config is refused unless `force`, the rows so far
are staged after every evaluation (`folder/.staging/`), and the finished files are
published together, run.json last (`repro.publishing.publish`).

A run is resumable: every `checkpoint_every` evaluations the training state, the rows so
far and the elapsed time go to `out_dir/checkpoint.ckpt` through `repro.checkpoint`; a
restarted run with the same config and seed continues from there, and because every
evaluation key is derived from (seed, evaluation index) the finished files are the same as
an uninterrupted run's, timing columns aside. The checkpoint is removed once the run is
published (run folders are committed; checkpoints are large).
"""

from __future__ import annotations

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

from repro import checkpoint, done_rule, policy, publishing, run_json, run_layout, run_request
from repro.agents import registry
from repro.agents.base import Agent
from repro.config import RunConfig, as_run_config
from repro.contracts import METRICS, POLICY, SHARED_COLUMNS, TIMING_COLUMNS, Identity
from repro.evaluation import run_keys
from repro.metrics_io import metrics_csv, read_metrics
from repro.run_layout import CHECKPOINT_NAME

VERSIONED_PACKAGES = ("repro", "jax", "jaxlib", "flax", "optax", "mujoco", "mujoco-mjx", "numpy")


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
    package = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return "sha256:" + digest.hexdigest()


def code_identity() -> dict:
    """The code a process runs: its git commit (or the launcher's REPRO_GIT_COMMIT) and the
    hash of the package source. A checkpoint records it; resuming where the source differs
    is refused unless allowed (`check_checkpoint`)."""
    return {"commit": git_commit().get("commit"), "source": source_hash()}


def describe_code(code: dict | None) -> str:
    if not isinstance(code, dict) or not code.get("source"):
        return "unknown code (a checkpoint written before checkpoints recorded it)"
    commit = code.get("commit") or "no commit"
    return f"commit {str(commit)[:12]}, source {str(code.get('source'))[:19]}"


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


def make_train(agent: Agent) -> Callable[[jax.Array], tuple[object, dict]]:
    """The whole run as one pure function `train(key) -> (final state, history)`, as
    purejaxrl writes it (`make_train(config) -> train(key)`): jit it, or vmap it over seeds' keys.

    history["evaluations"][name] has one entry per evaluation (num_chunks + 1, the first
    before training), history["chunks"][name] one per chunk. The keys are derived as in
    `run`, so `train(jax.random.PRNGKey(seed))` evaluates the episodes `run(..., seed)` does.
    No files, no progress and no checkpoints: that is what `run` adds on the host.
    """
    def train(key: jax.Array):
        init_key, eval_root = run_keys(key)
        state = agent.init(init_key)
        first = agent.evaluate(state, jax.random.fold_in(eval_root, 0))

        def chunk_then_evaluate(state, index):
            state, chunk_metrics = agent.train_chunk(state)
            result = agent.evaluate(state, jax.random.fold_in(eval_root, index))
            return state, (result, chunk_metrics)

        state, (results, chunks) = jax.lax.scan(
            chunk_then_evaluate, state, jax.numpy.arange(1, agent.num_chunks + 1)
        )
        evaluations = {
            name: jax.numpy.concatenate([jax.numpy.asarray(first[name])[None], results[name]])
            for name in first
        }
        return state, {"evaluations": evaluations, "chunks": chunks}

    return train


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
    """The run.json of a run (before `repro.publishing.publish` adds its status and files): the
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


def _checkpoint_meta(path: Path) -> dict | None:
    """The meta of a checkpoint file without restoring its state (None: unreadable; `load`
    then says why and the run starts over)."""
    try:
        header, _ = checkpoint._read_verified(path)  # the file format is repro.checkpoint's
        return header.get("meta") or {}
    except Exception:  # noqa: BLE001 - any unreadable file is left to load()'s warning
        return None


def check_checkpoint(path: Path, wanted: dict, config_hash: str, force: bool,
                     allow_code_change: bool = False) -> list[dict] | None:
    """Refuse a checkpoint of another config (RunError naming the fields), or remove it
    when `force`; refuse one written by other code (RunError naming both) unless
    `allow_code_change`. Returns the code history the resumed run continues (None: no
    usable checkpoint): one {"chunk", "commit", "source"} per code that trained it, from
    the chunk it started at."""
    if not path.exists():
        return None
    meta = _checkpoint_meta(path)
    if meta is None:
        return None
    differs = _config_differences(meta, wanted, config_hash)
    if differs:
        if not force:
            raise run_layout.RunError(f"{path} is the checkpoint of another config ({', '.join(differs)}); "
                                "pass --force to discard it and start over")
        path.unlink()
        return None
    history = meta.get("code_history")
    if not isinstance(history, list) or not history or not all(isinstance(h, dict) for h in history):
        code = meta.get("code") if isinstance(meta.get("code"), dict) else {}
        history = [{"chunk": 0, "commit": code.get("commit"), "source": code.get("source")}]
    written = {k: history[-1].get(k) for k in ("commit", "source")}
    now = code_identity()
    # The package source decides (an uncommitted edit counts, a commit of docs does not);
    # the commit is named so the message says which program each side is.
    if written["source"] == now["source"]:
        return history
    if force and not allow_code_change:
        path.unlink()  # --force: start over under this code
        return None
    if not allow_code_change:
        raise run_layout.RunError(
            f"{path} was written by {describe_code(written)}; this is {describe_code(now)}. "
            "Resuming would mix the rows of two programs in one run: pass --allow-code-change "
            "to resume anyway (run.json then records every code and the chunk where it changed), "
            "or --force to start over")
    return history + [{"chunk": int(meta.get("chunks") or 0), **now}]


def _config_differences(meta: dict, wanted: dict, config_hash: str) -> list[str]:
    if "fingerprint" in meta:
        return run_json.config_diff(meta["fingerprint"], wanted)
    # written before checkpoints recorded their config: only the hash is known
    return [] if meta.get("config_hash") == config_hash else [
        f"config hash {meta.get('config_hash')} != {config_hash} (the fields are not recorded)"]


def run(
    config: RunConfig | dict,
    seed: int,
    out_dir: str | os.PathLike,
    progress: Callable[[str], None] | None = print_to_stderr,
    checkpoint_every: int = 1,
    force: bool = False,
    allow_code_change: bool = False,
) -> list[dict]:
    """Train one seed of a resolved config; publish out_dir/{metrics.csv, run.json}.

    config:           a `repro.config.RunConfig` (`repro.config.resolve(name, scale)`), or
                      its dict form as a run.json's `config` records it.
    seed:             integer, 0 <= seed < 2**32, the run's only randomness.
    progress:         called with one line per evaluation (None: silent).
    checkpoint_every: evaluations between checkpoints; 0 turns checkpoints and resume off.
    force:            retrain over a complete run, an invalid folder, or a checkpoint or
                      staged run of another config (otherwise a repro.run_layout.RunError).
    allow_code_change: resume a checkpoint written by other code (commit or package
                      source); run.json's `code_history` then names every code and the
                      chunk where it took over. Without it such a resume is a RunError.
    Returns the rows of metrics.csv as dicts. Raises repro.run_layout.RunError (RunLocked when
    another process writes the folder) before anything is compiled, and
    repro.run_layout.DiskFull when the disk fills up (the run stays resumable).
    """
    seed = run_request.check_seed(seed)
    out_dir = Path(out_dir)
    resolved = as_run_config(config).to_dict()
    problem = run_layout.out_dir_problem(out_dir) or done_rule.overrides_problem(out_dir, resolved)
    if problem:
        raise run_layout.RunError(problem)
    say = progress or (lambda line: None)
    identity = Identity(resolved["scale"]["name"], resolved["experiment"]["name"], seed)
    wanted = run_json.fingerprint(resolved, seed)
    with run_layout.disk_full_is_an_error(out_dir), publishing.locked(out_dir):
        publishing.claim(out_dir, identity, wanted, force=force)
        if publishing.finish_publish(out_dir):  # a kill interrupted the publish of a finished run
            say(f"[{identity.experiment} seed {seed}] published the finished run staged in "
                f"{run_layout.staging_dir(out_dir)}")
            return [dict(r) for r in read_metrics(out_dir / METRICS).rows]
        return _train(resolved, seed, out_dir, say, checkpoint_every, force, wanted,
                      allow_code_change)


def _train(resolved: dict, seed: int, out_dir: Path, say, checkpoint_every: int, force: bool,
           wanted: dict, allow_code_change: bool = False) -> list[dict]:
    """The training loop of `run`, holding the folder's lock."""
    wall_start = time.perf_counter()
    started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    cache_dir = configure_compilation_cache()
    label = f"{resolved['experiment']['name']} seed {seed}"

    # ---- resume (refusing a checkpoint of another config before anything is built)
    ckpt = checkpoint if checkpoint_every else None
    ckpt_path = out_dir / CHECKPOINT_NAME
    ckpt_hash = ckpt.config_hash({"config": resolved, "seed": seed}) if ckpt is not None else None
    code_history = None
    if ckpt is not None:
        code_history = check_checkpoint(ckpt_path, wanted, ckpt_hash, force, allow_code_change)
    agent, _ = make_agent(resolved)
    init_key, eval_root = run_keys(jax.random.PRNGKey(seed))
    num_evals = agent.num_chunks + 1
    state = agent.init(init_key)
    rows: list[dict] = []
    done_chunks, wall_before, resumed_from = 0, 0.0, None
    if ckpt is not None and ckpt_path.exists():
        loaded = ckpt.load(ckpt_path, state, config_hash=ckpt_hash)
        if loaded is not None:
            state, meta = loaded
            rows, done_chunks = list(meta["rows"]), int(meta["chunks"])
            wall_before, resumed_from = float(meta["wall_s"]), done_chunks
            say(f"[{label}] resumed after chunk {done_chunks} of {agent.num_chunks}")
            if code_history and code_history[-1]["chunk"] == done_chunks and len(code_history) > 1:
                say(f"[{label}] the code changed after chunk {done_chunks} "
                    f"({describe_code(code_history[-2])} -> {describe_code(code_history[-1])}); "
                    "run.json records both (--allow-code-change)")

    # ---- compile (timed apart, so SPS excludes it)
    train_chunk = agent.train_chunk if hasattr(agent.train_chunk, "lower") else jax.jit(agent.train_chunk)
    evaluate = agent.evaluate if hasattr(agent.evaluate, "lower") else jax.jit(agent.evaluate)
    t = time.perf_counter()
    chunk_metric_names = list(jax.eval_shape(train_chunk, state)[1])
    if done_chunks < agent.num_chunks:
        train_chunk.lower(state).compile()
    compile_s = time.perf_counter() - t
    columns = list(SHARED_COLUMNS) + [n for n in chunk_metric_names if n not in SHARED_COLUMNS]

    code = code_identity()
    if resumed_from is None or not code_history:
        code_history = [{"chunk": 0, **code}]  # a fresh start (or an unusable checkpoint)
    provenance = {"git": git_commit(), "code": code, "versions": package_versions(),
                  "device": device_info(), "state_bytes": state_bytes(agent)}
    if len(code_history) > 1:
        provenance["code_history"] = code_history
    chunk_times: list[float] = []
    eval_times: list[float] = []

    def record() -> dict:
        return run_record(resolved, seed, len(rows), num_evals, provenance, columns,
                          compile_s=compile_s, wall_s=wall_before + time.perf_counter() - wall_start,
                          train_s=sum(chunk_times), eval_s=sum(eval_times), started=started,
                          resumed_from_chunk=resumed_from, compilation_cache=cache_dir)

    def evaluate_row(chunks_done: int, chunk_metrics: dict | None, sps: float | None) -> dict:
        t = time.perf_counter()
        result = jax.device_get(evaluate(state, jax.random.fold_in(eval_root, chunks_done)))
        eval_times.append(time.perf_counter() - t)
        return metrics_row(agent, chunks_done, result, chunk_metric_names, chunk_metrics, sps)

    def report(row: dict) -> None:
        remaining = agent.num_chunks - (len(rows) - 1)
        per_chunk = (np.mean(chunk_times) if chunk_times else math.nan) + (
            np.mean(eval_times[1:]) if len(eval_times) > 1 else 0.0
        )
        sps = "-" if row["sps"] is None else f"{row['sps']:,.0f}"
        bad = [c for c, v in row.items() if c not in TIMING_COLUMNS and isinstance(v, float)
               and not math.isfinite(v)]
        say(
            f"[{label}] eval {len(rows)}/{num_evals} steps {row['env_steps']:,} "
            f"reward {row['reward']:.2f} success {row['success']:.3f} "
            f"easy {row['easy_success']:.3f} sps {sps} eta {_format_eta(remaining * per_chunk)}"
            + (f" DIVERGED (non-finite {', '.join(bad)})" if bad else "")
        )

    def finish() -> list[dict]:
        files = {METRICS: metrics_csv(rows, columns)}
        files.update(kept_files(resolved, seed, state, agent.num_chunks, rows[-1]["env_steps"]))
        publishing.publish(out_dir, files, record())  # removes the checkpoint
        return rows

    if not rows:
        rows.append(evaluate_row(0, None, None))
        if not agent.num_chunks:
            report(rows[-1])
            return finish()
        publishing.stage(out_dir, {METRICS: metrics_csv(rows, columns)}, record())
        report(rows[-1])

    for chunk in range(done_chunks, agent.num_chunks):
        # ---- train one chunk (the state is donated: only the returned one is used)
        t = time.perf_counter()
        state, chunk_metrics = train_chunk(state)
        chunk_metrics = jax.device_get(chunk_metrics)
        chunk_times.append(time.perf_counter() - t)
        rows.append(evaluate_row(chunk + 1, chunk_metrics, agent.steps_per_chunk / chunk_times[-1]))
        if chunk + 1 == agent.num_chunks:
            report(rows[-1])
            break
        publishing.stage(out_dir, {METRICS: metrics_csv(rows, columns)}, record())
        # ---- checkpoint (before the progress line: a kill while reporting loses nothing)
        if ckpt is not None and (chunk + 1) % checkpoint_every == 0:
            ckpt.save(ckpt_path, state, {
                "config_hash": ckpt_hash, "fingerprint": wanted, "seed": seed,
                "code": code, "code_history": code_history,
                "chunks": chunk + 1, "rows": rows,
                "wall_s": wall_before + time.perf_counter() - wall_start,
            })
        report(rows[-1])
    return finish()
