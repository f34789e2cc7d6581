"""Writing a run folder, so that a kill at any instant leaves it absent, incomplete and
resumable, or complete (the states: `repro.runs.done_rule`).

Hold `locked(folder)` (an exclusive `fcntl.flock`; a second writer is refused at once); call
`claim` to refuse a complete or invalid folder unless forced; write the rows so far with
`stage` after every evaluation (into `folder/.staging/`, so a complete run already in the
folder stays whole until it is replaced); finish with `publish`, which stages the final
files with a manifest (run.json, written last, lists every file's SHA-256), then copies
them into the folder, manifest last. `finish_publish` completes an interrupted publish from
the staged copy. `write_run` publishes rows made elsewhere (tests, imports) the same way.

This module imports no JAX.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from pathlib import Path
from typing import Iterator, Mapping

from repro import atomic
from repro.runs import locks
from repro.contracts import MANIFEST, METRICS, SHARED_COLUMNS, Identity, identity_of
from repro.runs.done_rule import RunStatus, inspect_run
from repro.runs.formats import (CHECKPOINT_NAME, LOCK, RunError, RunLocked, config_diff,
                                 identity_mismatch, manifest_bytes, metrics_csv, read_record,
                                 record_fingerprint, record_problems, sha256_file, staging_dir)

@contextlib.contextmanager
def locked(folder: str | os.PathLike) -> Iterator[Path]:
    """Hold the run folder's exclusive lock (created if needed); a RunLocked error at once
    when another process holds it. The lock file is removed on release."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK
    while True:
        fd = locks.try_lock(path)
        if fd is None:
            try:
                holder = path.read_text().strip() or "unknown"
            except OSError:
                holder = "unknown"
            raise RunLocked(f"{folder} is being written by another process (pid {holder}); "
                            "two writers would mix their files. Wait for it, or stop it.")
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # the holder removed the file as we opened it: lock the new one
    try:
        locks.write_pid(fd)
        yield folder
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)
        os.close(fd)


def staged_record(folder: str | os.PathLike) -> dict | None:
    """The staged run.json of a folder, or None (absent or unreadable)."""
    path = staging_dir(folder) / MANIFEST
    if not path.is_file():
        return None
    try:
        return read_record(path)
    except RunError:
        return None


def claim(folder: str | os.PathLike, identity: Identity, wanted: Mapping | None,
          force: bool = False) -> RunStatus:
    """Decide whether a process may (re)write `folder` for `identity`; call it holding
    `locked(folder)`. Refuses (RunError) a complete run, an invalid folder, a folder of
    another run and a staged run of another config, naming what differs, unless `force`;
    with `force` a staged run of another config is discarded. `wanted` is the
    `fingerprint` of the run about to be trained (None: not compared)."""
    folder = Path(folder)
    named = identity_of(folder)
    if named is not None and named != identity:
        raise RunError(f"{folder} is the run folder of {named}, not of {identity} "
                       f"({', '.join(identity_mismatch(named, identity))})")
    status = inspect_run(folder, identity)
    if force:
        pass
    elif status.state == "invalid":
        raise RunError(f"{folder} is not a valid run folder: {'; '.join(status.reasons)}. "
                       "Move it aside, or pass --force to replace it.")
    elif status.published:
        found = record_fingerprint(status.record)
        differs = config_diff(found, wanted) if found is not None and wanted is not None else []
        if status.state == "complete" or differs:
            what = "a complete run" if status.state == "complete" else f"an {status.state} run"
            detail = f" of another config ({', '.join(differs)})" if differs else f" of {identity}"
            raise RunError(f"{folder} holds {what}{detail}. It is kept; pass --force to "
                           "retrain it (the old files stay until the new run is published).")
    staged = staged_record(folder)
    if staged is not None and wanted is not None:
        differs = config_diff(record_fingerprint(staged) or {}, wanted)
        if differs and not force:
            raise RunError(f"{staging_dir(folder)} holds a staged run of another config "
                           f"({', '.join(differs)}); pass --force to discard it")
        if differs:
            shutil.rmtree(staging_dir(folder))
    return status


def _encode(data) -> bytes:
    return data if isinstance(data, bytes) else str(data).encode()

def stage(folder: str | os.PathLike, files: Mapping[str, bytes | str], record: Mapping) -> None:
    """Write an unfinished run's files (metrics.csv so far, ...) and its run.json (status
    `running`) into the folder's staging area, run.json last. The published files, if
    any, are not touched."""
    files = {name: _encode(data) for name, data in files.items()}
    staging = staging_dir(folder)
    for name, data in files.items():
        atomic.atomic_write_bytes(staging / name, data)
    atomic.atomic_write_bytes(staging / MANIFEST, manifest_bytes(record, files, "running"))


def publish(folder: str | os.PathLike, files: Mapping[str, bytes | str], record: Mapping) -> None:
    """Publish a finished run: `files` (metrics.csv and any others, e.g. a kept policy)
    and `record` as run.json with `status: complete` and the files' SHA-256.

    The files are staged first, manifest last, so that from then on the folder's state is
    recoverable whatever happens; then the checkpoint is removed and the files are copied
    into the folder, the old run.json removed first and the new one written last: a reader
    never sees a complete run.json beside a metrics.csv of another run."""
    files = {name: _encode(data) for name, data in files.items()}
    if METRICS not in files or MANIFEST in files:
        raise ValueError(f"publish needs {METRICS} among the files and run.json as the record")
    staging = staging_dir(folder)
    for name, data in files.items():
        atomic.atomic_write_bytes(staging / name, data)
    atomic.atomic_write_bytes(staging / MANIFEST, manifest_bytes(record, files, "complete"))
    if not finish_publish(folder):  # pragma: no cover - the staged files were just written
        raise RunError(f"{staging}: the staged run does not verify after writing it")


def finish_publish(folder: str | os.PathLike) -> bool:
    """Complete the publish of a staged complete run; False when none is staged (or it
    does not verify: then it is left alone). Idempotent: a kill anywhere in here is
    repaired by calling it again."""
    folder = Path(folder)
    staging = staging_dir(folder)
    record = staged_record(folder)
    if record is None or record.get("status") != "complete" or record_problems(record):
        return False
    listed = record["files"]
    for name, digest in listed.items():
        if not (staging / name).is_file() or sha256_file(staging / name) != digest:
            return False
    manifest = (staging / MANIFEST).read_bytes()
    with contextlib.suppress(FileNotFoundError):
        os.unlink(folder / CHECKPOINT_NAME)
    with contextlib.suppress(FileNotFoundError):
        os.unlink(folder / MANIFEST)
    for name in listed:
        atomic.atomic_write_bytes(folder / name, (staging / name).read_bytes())
    atomic.atomic_write_bytes(folder / MANIFEST, manifest)
    shutil.rmtree(staging, ignore_errors=True)
    remove_stale_temporaries(folder)
    return True


def remove_stale_temporaries(folder: str | os.PathLike) -> list[str]:
    """Remove the temporary files of atomic writes that a killed writer left in the folder
    (`.<name>.<random>.tmp`, repro.atomic); call it holding the folder's lock."""
    removed = []
    for path in Path(folder).glob(".*.tmp"):
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
            removed.append(path.name)
    return removed


def write_run(folder: str | os.PathLike, identity: Identity, rows: list[dict],
              columns: list[str] | None = None, **record) -> RunStatus:
    """Publish a run folder from rows made elsewhere (synthetic runs of tests, runs
    imported from another tool), under the same lock and publish step as a trained run;
    `record` adds run.json fields (config, provenance). Returns the folder's state, which
    says whether the rows make a complete run."""
    columns = list(columns or SHARED_COLUMNS)
    body = {"experiment": identity.experiment, "seed": identity.seed, "scale": identity.scale,
            "num_evals": len(rows), "columns": columns, **record}
    with locked(folder):
        publish(folder, {METRICS: metrics_csv(rows, columns)}, body)
    return inspect_run(folder, identity)
