"""Exclusive, non-blocking `fcntl` locks on files: how a GPU slot (`repro.gpu.slots.slot`) and a
run folder (`repro.runs.folder.RunFolder.locked`) are held.

A lock lives as long as its open descriptor, so a killed holder releases it with no clean-up;
the holder's pid is written into the file only so that a refused caller can name it. The
module imports nothing of the package: the GPU wrapper takes its slot without loading JAX.
"""

from __future__ import annotations

import errno
import fcntl
import os

_HELD_ELSEWHERE = (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES)


def try_lock(path: str | os.PathLike) -> int | None:
    """The open descriptor of `path` (created if missing) holding its exclusive lock, or None
    at once when another descriptor holds it; any other OSError propagates. The caller
    closes the descriptor to release the lock."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as err:
        os.close(fd)
        if err.errno not in _HELD_ELSEWHERE:
            raise
        return None
    return fd


def write_pid(fd: int) -> None:
    """Replace the locked file's content with this process's pid (one line)."""
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
