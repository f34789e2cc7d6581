"""One run folder as one object: `RunFolder` is where a run's files are, which run it is,
its record (run.json), its state under the done rule, its lock, staging and publishing,
and its metrics.csv.

It owns no rule of its own: each method calls the function that holds the rule
(`repro.runs.done_rule`, `repro.runs.publishing`, `repro.runs.formats`), so its behaviour and messages are
theirs. The checkpoint's format is `repro.runs.checkpoint` (which imports JAX); a RunFolder
only says where the file is.

This module imports no JAX and no pandas: the Snakefile reads the runs layer.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Iterator, Mapping

from repro.contracts import EPISODE, MANIFEST, METRICS, POLICY, RESULTS, Identity, identity_of, run_dir
from repro.runs import publishing
from repro.runs.done_rule import RunStatus, inspect_run
from repro.runs.formats import (CHECKPOINT_NAME, LOCK, Metrics, STAGING, read_metrics,
                                 read_record)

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
        """The staged run.json, or None (`publishing.staged_record`)."""
        return publishing.staged_record(self.path)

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

    # ---------------------------------------------------------------- writing it

    @contextlib.contextmanager
    def locked(self) -> Iterator["RunFolder"]:
        """Hold the folder's exclusive lock (`publishing.locked`: RunLocked at once when
        another process holds it)."""
        with publishing.locked(self.path):
            yield self

    def claim(self, wanted: Mapping | None, force: bool = False) -> RunStatus:
        """Whether this process may (re)write the folder for its run (`publishing.claim`);
        call it holding `locked()`."""
        if self.identity is None:
            raise ValueError(f"{self.path} is outside the results layout: give the run it is "
                             "for (RunFolder(path, expect=...)) to claim it")
        return publishing.claim(self.path, self.identity, wanted, force=force)

    def stage(self, files: Mapping[str, bytes | str], record: Mapping) -> None:
        """Stage an unfinished run's files and run.json (`publishing.stage`)."""
        publishing.stage(self.path, files, record)

    def publish(self, files: Mapping[str, bytes | str], record: Mapping) -> None:
        """Publish a finished run (`publishing.publish`)."""
        publishing.publish(self.path, files, record)

    def finish_publish(self) -> bool:
        """Complete an interrupted publish (`publishing.finish_publish`)."""
        return publishing.finish_publish(self.path)

    def remove_stale_temporaries(self) -> list[str]:
        """Remove a killed writer's temporary files (`publishing.remove_stale_temporaries`)."""
        return publishing.remove_stale_temporaries(self.path)
