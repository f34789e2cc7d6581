"""What a run folder holds besides its published files, what goes wrong writing one, and
whether a path may become one.

A run folder (`repro.contracts.run_dir`) holds metrics.csv and run.json once published
(`repro.runs.publishing`), and meanwhile a staging area (`STAGING`), a checkpoint
(`CHECKPOINT_NAME`) and the writer's lock (`LOCK`). `enclosing_run` and `out_dir_problem`
say, before anything is compiled or created, whether a path may be written as a run folder.
A `RunError` (and its kinds) names the folder and the reason; the command line turns it
into exit status 2.

This module imports no JAX and nothing of the package but `repro.contracts`.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Iterator

from repro.contracts import MANIFEST, identity_of

CHECKPOINT_NAME = "checkpoint.ckpt"
"""The training state of an unfinished run (repro.runs.checkpoint), removed once it is complete."""
STAGING = ".staging"
"""Sub-folder holding the files of a run until they are published."""
LOCK = ".lock"


class RunError(Exception):
    """A run folder that cannot be written or read as asked; the message names the folder
    and the reason. The command line turns it into exit status 2."""


class RunLocked(RunError):
    """Another process holds the run folder's lock."""


class DiskFull(RunError):
    """The disk (or quota) filled up while a run folder was written; the run is left
    resumable (atomic writes keep the previous file whole)."""


DISK_FULL_ERRNOS = (28, 122)  # ENOSPC, EDQUOT


@contextlib.contextmanager
def disk_full_is_an_error(folder: str | os.PathLike) -> Iterator[None]:
    """Turn an OSError of a full disk or quota inside the block into a DiskFull naming the
    folder and what to do (any other OSError propagates)."""
    try:
        yield
    except OSError as err:
        if err.errno not in DISK_FULL_ERRNOS:
            raise
        raise DiskFull(f"{folder}: no space left on the device while writing "
                       f"{err.filename or 'a file'} ({err.strerror}). Nothing complete was lost: "
                       "the run is resumable from its last checkpoint and staged rows; free "
                       "space and run the same command again") from None


def staging_dir(folder: str | os.PathLike) -> Path:
    return Path(folder) / STAGING


def enclosing_run(path: str | os.PathLike) -> Path | None:
    """The run folder that `path` is inside (not `path` itself), or None: a folder of the
    results layout, or one holding a run.json (published or staged). A run folder holds
    only its own files, so nothing else is written into one."""
    path = Path(os.path.abspath(path))
    for folder in path.parents:
        if identity_of(folder) is not None or (folder / MANIFEST).is_file() \
                or (folder / STAGING / MANIFEST).is_file():
            return folder
    return None


def out_dir_problem(folder: str | os.PathLike) -> str | None:
    """Why `folder` cannot be a run folder (inside another run folder, a file, or a place
    this process cannot write), or None. Checked before anything is compiled or created."""
    folder = Path(folder)
    inside = enclosing_run(folder)
    if inside is not None:
        return f"{folder} is inside the run folder {inside}, which holds only its own files"
    if folder.exists() and not folder.is_dir():
        return f"{folder} exists and is not a folder"
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        return f"{folder}: {probe} is a file, not a folder"
    try:  # os.access says yes to root on a read-only mount: try it (the file vanishes)
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as err:
        what = "the folder" if probe == folder else f"{probe}, where it would be created,"
        return f"{folder}: {what} is not writable ({err.strerror or err})"
    return None
