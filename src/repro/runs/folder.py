"""One run folder as one object: `RunFolder` is where a run's files are, which run it is,
its record (run.json), its state under the done rule, its lock, staging and publishing,
its checkpoint and its metrics.csv.

Writing one, a kill at any instant leaves it absent, incomplete and resumable, or complete
(the states: `repro.runs.done_rule`). Hold `locked()` (an exclusive `fcntl.flock`; a second
writer is refused at once); call `claim` to refuse a complete or invalid folder unless
forced; write the rows so far with `stage` after every evaluation (into `.staging/`, so a
complete run already in the folder stays whole until it is replaced); finish with
`publish`, which stages the final files with a manifest (run.json, written last, lists
every file's SHA-256), then copies them into the folder, manifest last. `finish_publish`
completes an interrupted publish from the staged copy. `write_run` publishes rows made
elsewhere (tests, imports) the same way.

The formats of its files are `repro.runs.formats`; its state is `repro.runs.done_rule`. It
keeps its checkpoint too (`resume_history`, `load_checkpoint`, `save_checkpoint`), in the
format of `repro.runs.checkpoint`, which imports JAX and is imported only when one is asked for.

This module imports no JAX and no pandas: the Snakefile reads the runs layer.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from pathlib import Path
from typing import Iterator, Mapping

from repro import atomic
from repro.contracts import (EPISODE, MANIFEST, METRICS, POLICY, RESULTS, SHARED_COLUMNS, Identity,
                             identity_of, run_dir)
from repro.runs import locks
from repro.runs.done_rule import RunStatus, inspect_run
from repro.runs.formats import (CHECKPOINT_NAME, LOCK, STAGING, Metrics, PolicyError, RunError, RunLocked,
                                config_diff, identity_mismatch, manifest_bytes, metrics_csv,
                                read_metrics, read_record, record_fingerprint, record_problems,
                                sha256_file)

__all__ = ["RunFolder", "RunStatus"]


def _file(name: str, doc: str) -> property:
    """A path of the run folder: the folder / `name`."""
    return property(lambda self: self.path / name, doc=doc)


class RunFolder:
    """The run folder at `path`: `results/<scale>/runs/<experiment>/seed<k>/`
    (`RunFolder.of`), or a folder outside the layout whose run is `expect`.

    `identity` is `expect` or the run the path names (None for a folder outside the layout
    with no `expect`); `inspect()` applies the done rule with it, as
    `done_rule.inspect_run(path, expect)` does."""

    def __init__(self, path: str | os.PathLike, expect: Identity | None = None):
        self.path = Path(path)
        self.expect = expect

    @classmethod
    def of(cls, scale: str, experiment: str, seed, root: str | os.PathLike = RESULTS) -> "RunFolder":
        """The layout's run folder of (scale, experiment, seed) under `root` (`contracts.run_dir`),
        expecting that run."""
        folder = run_dir(scale, experiment, seed, root)
        return cls(folder, Identity(scale, experiment, int(seed)))

    def __repr__(self) -> str:
        return f"RunFolder({os.fspath(self.path)!r})"

    def __fspath__(self) -> str:
        return os.fspath(self.path)

    # ---------------------------------------------------------------- where its files are

    metrics_path = _file(METRICS, "metrics.csv, one row per evaluation.")
    record_path = _file(MANIFEST, "run.json, the manifest.")
    policy_path = _file(POLICY, "The kept policy of a complete run.")
    episode_path = _file(EPISODE, "The rendered episode (written after publishing; run.json does not list it).")
    checkpoint_path = _file(CHECKPOINT_NAME, "The training state of an unfinished run (read and "
                                             "written by repro.runs.checkpoint).")
    staging_dir = _file(STAGING, "Where the files of a run are staged until they are published.")
    lock_path = _file(LOCK, "The writer's lock (`locked`).")

    # ---------------------------------------------------------------- which run, and its state

    @property
    def identity(self) -> Identity | None:
        """The run this folder is for: `expect`, else the one its path names (`identity_of`)."""
        return self.expect or identity_of(self.path)

    def record(self) -> dict:
        """run.json as a dict (`formats.read_record`: a RunError naming the file)."""
        return read_record(self.record_path)

    def staged_record(self) -> dict | None:
        """The staged run.json, or None (absent or unreadable)."""
        path = self.staging_dir / MANIFEST
        if not path.is_file():
            return None
        try:
            return read_record(path)
        except RunError:
            return None

    def inspect(self) -> RunStatus:
        """The folder's state under the done rule, and why (`done_rule.inspect_run`)."""
        return inspect_run(self.path, self.expect)

    @property
    def state(self) -> str:
        """One of repro.contracts.RUN_STATES (read afresh each time)."""
        return self.inspect().state

    @property
    def done(self) -> bool:
        """Whether the folder holds a complete run (read afresh each time)."""
        return self.inspect().done

    def metrics(self) -> Metrics:
        """metrics.csv, parsed and checked (`formats.read_metrics`: a MetricsError naming
        the file)."""
        return read_metrics(self.metrics_path)

    def kept_policy(self) -> Path:
        """The kept policy of a complete run whose run.json lists it with this very hash
        (`repro eval` and `repro render` read nothing else); a PolicyError naming the
        folder's state, or the two hashes, otherwise. A policy left beside another run's
        files (an archive extracted over an older run) is refused, not evaluated."""
        status = self.inspect()
        if not status.done:
            raise PolicyError(f"{status.describe()}: only a complete run's policy is evaluated")
        path = self.policy_path
        listed = status.record["files"].get(POLICY)
        if listed is None:
            raise PolicyError(f"{self.path}/{MANIFEST} lists no {POLICY} (files: "
                              f"{', '.join(status.record['files'])})")
        if not path.is_file():
            raise PolicyError(f"{path}: missing; run.json lists it (the policy was left out of an "
                              "archive: import it, or retrain)")
        found = sha256_file(path)
        if found != listed:
            raise PolicyError(f"{path} is not the policy run.json lists ({found} != {listed}): "
                              "it belongs to another run; import the run's own, or retrain")
        return path

    # ---------------------------------------------------------------- its checkpoint
    # The checkpoint's format (repro.runs.checkpoint) imports JAX: only a training process
    # asks these, so the module is imported on first use and this one stays light.

    def resume_history(self, wanted: Mapping, config_hash: str, code: dict, force: bool,
                       allow_code_change: bool = False) -> list[dict] | None:
        """The resume rule for the folder's checkpoint (`checkpoint.resume_history`): a
        checkpoint of another config than `wanted` (a fingerprint) is refused, or removed
        when `force`; one written by other code than `code` is refused unless
        `allow_code_change`. Returns the code history a resumed run continues (None: no
        usable checkpoint)."""
        from repro.runs import checkpoint
        return checkpoint.resume_history(self.checkpoint_path, wanted, config_hash, code, force,
                                         allow_code_change)

    def load_checkpoint(self, like, config_hash: str):
        """(state, meta) from the folder's checkpoint in the structure of `like`, or None when
        there is none or it cannot be used (`checkpoint.load` warns why)."""
        if not self.checkpoint_path.exists():
            return None
        from repro.runs import checkpoint
        return checkpoint.load(self.checkpoint_path, like, config_hash=config_hash)

    def save_checkpoint(self, state, meta: dict) -> None:
        """Write the training state and `meta` as the folder's checkpoint (atomically: the
        file is the previous checkpoint or this one); `publish` removes it."""
        from repro.runs import checkpoint
        checkpoint.save(self.checkpoint_path, state, meta)

    # ---------------------------------------------------------------- writing it

    @contextlib.contextmanager
    def locked(self) -> Iterator["RunFolder"]:
        """Hold the folder's exclusive lock (created if needed); a RunLocked error at once
        when another process holds it. The lock file is removed on release."""
        folder = self.path
        folder.mkdir(parents=True, exist_ok=True)
        path = self.lock_path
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
            yield self
        finally:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(path)
            os.close(fd)

    def _run(self) -> Identity:
        if self.identity is None:
            raise ValueError(f"{self.path} is outside the results layout: give the run it is "
                             "for (RunFolder(path, expect=...)) to write it")
        return self.identity

    def claim(self, wanted: Mapping | None, force: bool = False) -> RunStatus:
        """Decide whether this process may (re)write the folder for its run; call it holding
        `locked()`. Refuses (RunError) a complete run, an invalid folder, a folder of
        another run and a staged run of another config, naming what differs, unless `force`;
        with `force` a staged run of another config is discarded. `wanted` is the
        `fingerprint` of the run about to be trained (None: not compared)."""
        folder, identity = self.path, self._run()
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
        staged = self.staged_record()
        if staged is not None and wanted is not None:
            differs = config_diff(record_fingerprint(staged) or {}, wanted)
            if differs and not force:
                raise RunError(f"{self.staging_dir} holds a staged run of another config "
                               f"({', '.join(differs)}); pass --force to discard it")
            if differs:
                shutil.rmtree(self.staging_dir)
        return status

    def _write_staged(self, files: Mapping[str, bytes | str], record: Mapping, status: str) -> None:
        files = {name: data if isinstance(data, bytes) else str(data).encode()
                 for name, data in files.items()}
        for name, data in files.items():
            atomic.atomic_write_bytes(self.staging_dir / name, data)
        atomic.atomic_write_bytes(self.staging_dir / MANIFEST, manifest_bytes(record, files, status))

    def stage(self, files: Mapping[str, bytes | str], record: Mapping) -> None:
        """Write an unfinished run's files (metrics.csv so far, ...) and its run.json (status
        `running`) into the folder's staging area, run.json last. The published files, if
        any, are not touched."""
        self._write_staged(files, record, "running")

    def publish(self, files: Mapping[str, bytes | str], record: Mapping) -> None:
        """Publish a finished run: `files` (metrics.csv and any others, e.g. a kept policy)
        and `record` as run.json with `status: complete` and the files' SHA-256.

        The files are staged first, manifest last, so that from then on the folder's state is
        recoverable whatever happens; then the checkpoint is removed and the files are copied
        into the folder, the old run.json removed first and the new one written last: a reader
        never sees a complete run.json beside a metrics.csv of another run."""
        if METRICS not in files or MANIFEST in files:
            raise ValueError(f"publish needs {METRICS} among the files and run.json as the record")
        self._write_staged(files, record, "complete")
        if not self.finish_publish():  # pragma: no cover - the staged files were just written
            raise RunError(f"{self.staging_dir}: the staged run does not verify after writing it")

    def finish_publish(self) -> bool:
        """Complete the publish of a staged complete run; False when none is staged (or it
        does not verify: then it is left alone). Idempotent: a kill anywhere in here is
        repaired by calling it again."""
        folder, staging = self.path, self.staging_dir
        record = self.staged_record()
        if record is None or record.get("status") != "complete" or record_problems(record):
            return False
        listed = record["files"]
        for name, digest in listed.items():
            if not (staging / name).is_file() or sha256_file(staging / name) != digest:
                return False
        manifest = (staging / MANIFEST).read_bytes()
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.checkpoint_path)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.record_path)
        for name in listed:
            atomic.atomic_write_bytes(folder / name, (staging / name).read_bytes())
        atomic.atomic_write_bytes(self.record_path, manifest)
        shutil.rmtree(staging, ignore_errors=True)
        self.remove_stale_temporaries()
        return True

    def remove_stale_temporaries(self) -> list[str]:
        """Remove the temporary files of atomic writes that a killed writer left in the folder
        (`.<name>.<random>.tmp`, repro.atomic); call it holding the folder's lock."""
        removed = []
        for path in self.path.glob(".*.tmp"):
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
                removed.append(path.name)
        return removed

    def replace(self, files: Mapping[str, bytes]) -> None:
        """The folder's files become `files`, a whole run with its run.json as written
        elsewhere (an imported run, kept byte for byte); call it holding `locked()`. Staged
        first, run.json last; then the old run.json goes (from there the folder is not
        complete), every old file with it (policy, checkpoint, episode, ...), and the new
        files are copied in, run.json last."""
        staging = self.staging_dir
        shutil.rmtree(staging, ignore_errors=True)
        for name, data in files.items():
            if name != MANIFEST:
                atomic.atomic_write_bytes(staging / name, data)
        atomic.atomic_write_bytes(staging / MANIFEST, files[MANIFEST])
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.record_path)
        for path in self.path.iterdir():
            if path.is_file() and path != self.lock_path:
                path.unlink()
        for name, data in files.items():
            if name != MANIFEST:
                atomic.atomic_write_bytes(self.path / name, data)
        atomic.atomic_write_bytes(self.record_path, files[MANIFEST])
        shutil.rmtree(staging, ignore_errors=True)

    def write_run(self, rows: list[dict], columns: list[str] | None = None, **record) -> RunStatus:
        """Publish the folder from rows made elsewhere (synthetic runs of tests, runs
        imported from another tool), under the same lock and publish step as a trained run;
        `record` adds run.json fields (config, provenance). Returns the folder's state, which
        says whether the rows make a complete run."""
        identity = self._run()
        columns = list(columns or SHARED_COLUMNS)
        body = {"experiment": identity.experiment, "seed": identity.seed, "scale": identity.scale,
                "num_evals": len(rows), "columns": columns, **record}
        with self.locked():
            self.publish({METRICS: metrics_csv(rows, columns)}, body)
        return inspect_run(self.path, identity)
