"""GPU slots: several training processes share a card, each pinned to one device with a
bounded share of its memory.

    python -m repro.gpu.slots --slots-per-gpu K [--memory growth|fraction] -- COMMAND ...

takes one of the machine's `num_gpus x K` slots (an exclusive `fcntl` lock on a file in
`--lock-dir`, waiting while all are taken), runs COMMAND with

- CUDA_VISIBLE_DEVICES set to the slot's device, so the process sees one GPU;
- XLA_PYTHON_CLIENT_PREALLOCATE=false (`--memory growth`, the default: JAX allocates what
  it uses, so K processes of unequal size fit), or XLA_PYTHON_CLIENT_MEM_FRACTION =
  0.9 / K (`--memory fraction`: a fixed, preallocated share);

and releases the slot when COMMAND exits (a killed wrapper releases it too: the lock dies
with the process). Slots fill devices breadth first: with two GPUs and K = 2, the first two
jobs get one GPU each. Under SLURM (SLURM_JOB_ID set) the scheduler has pinned the job
already: CUDA_VISIBLE_DEVICES is kept, only the memory setting is applied. On a machine
without GPUs COMMAND runs as it is.

Snakemake's `--resources gpu_slots=N` bounds how many train jobs run at once; N = number
of GPUs x K makes every job find a slot at once.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Iterator

from repro.runs import locks

MEMORY_MODES = ("growth", "fraction")
MEMORY_FRACTION_TOTAL = 0.9
"""Share of a card the K processes of `--memory fraction` split between them."""
DEFAULT_LOCK_DIR = ".gpu_slots"


def visible_gpus() -> list[str]:
    """Device ids this process may use: CUDA_VISIBLE_DEVICES when set, else `nvidia-smi -L`,
    else none."""
    env = os.environ.get("CUDA_VISIBLE_DEVICES")
    if env is not None:
        return [d.strip() for d in env.split(",") if d.strip() and d.strip() != "-1"]
    if shutil.which("nvidia-smi") is None:
        return []
    try:
        out = subprocess.run(["nvidia-smi", "-L"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return []
    return [str(i) for i, line in enumerate(out.stdout.splitlines()) if line.startswith("GPU ")]


def memory_env(slots_per_gpu: int, mode: str = "growth") -> dict[str, str]:
    """The XLA memory settings of one of `slots_per_gpu` processes on a card."""
    if mode not in MEMORY_MODES:
        raise ValueError(f"unknown memory mode {mode!r}; allowed: {', '.join(MEMORY_MODES)}")
    if slots_per_gpu < 1:
        raise ValueError(f"slots per GPU must be >= 1, got {slots_per_gpu}")
    if mode == "growth":
        return {"XLA_PYTHON_CLIENT_PREALLOCATE": "false"}
    return {"XLA_PYTHON_CLIENT_PREALLOCATE": "true",
            "XLA_PYTHON_CLIENT_MEM_FRACTION": f"{MEMORY_FRACTION_TOTAL / slots_per_gpu:.3f}"}


def slot_order(devices: list[str], slots_per_gpu: int) -> list[tuple[str, int]]:
    """(device, slot) in the order they are taken: every device's slot 0, then slot 1, ..."""
    return [(d, k) for k in range(slots_per_gpu) for d in devices]


@contextlib.contextmanager
def slot(devices: list[str], slots_per_gpu: int, lock_dir: str | os.PathLike = DEFAULT_LOCK_DIR,
         poll_s: float = 1.0, timeout_s: float | None = None) -> Iterator[tuple[str, int]]:
    """Hold one free (device, slot), waiting while all are taken (TimeoutError after
    `timeout_s`)."""
    lock_dir = Path(lock_dir)
    lock_dir.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    while True:
        for device, k in slot_order(devices, slots_per_gpu):
            fd = locks.try_lock(lock_dir / f"gpu{device}.slot{k}.lock")
            if fd is None:
                continue
            try:
                locks.write_pid(fd)
                yield device, k
            finally:
                os.close(fd)
            return
        if timeout_s is not None and time.monotonic() - start > timeout_s:
            raise TimeoutError(f"no free GPU slot among {len(devices)} x {slots_per_gpu} "
                               f"after {timeout_s:.0f} s")
        time.sleep(poll_s)


def child_env(device: str | None, slots_per_gpu: int, mode: str, base=None) -> dict[str, str]:
    env = dict(os.environ if base is None else base)
    env.update(memory_env(slots_per_gpu, mode))
    if device is not None:
        env["CUDA_VISIBLE_DEVICES"] = device
    return env


def run_in_slot(command: list[str], slots_per_gpu: int = 1, mode: str = "growth",
                lock_dir: str | os.PathLike = DEFAULT_LOCK_DIR, devices: list[str] | None = None) -> int:
    """Run `command` in a GPU slot (module doc); return its exit status."""
    if not command:
        raise ValueError("no command to run")
    if os.environ.get("SLURM_JOB_ID"):
        return subprocess.call(command, env=child_env(None, slots_per_gpu, mode))
    devices = visible_gpus() if devices is None else devices
    if not devices:
        return subprocess.call(command, env=child_env(None, slots_per_gpu, mode))
    with slot(devices, slots_per_gpu, lock_dir) as (device, _):
        return subprocess.call(command, env=child_env(device, slots_per_gpu, mode))


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--" not in argv:
        print("usage: python -m repro.gpu.slots [--slots-per-gpu K] [--memory growth|fraction] "
              "[--lock-dir DIR] -- COMMAND ...", file=sys.stderr)
        return 2
    split = argv.index("--")
    p = argparse.ArgumentParser(prog="python -m repro.gpu.slots", description=__doc__.split("\n\n")[0])
    p.add_argument("--slots-per-gpu", type=int, default=int(os.environ.get("REPRO_SLOTS_PER_GPU", 1)))
    p.add_argument("--memory", choices=MEMORY_MODES, default="growth")
    p.add_argument("--lock-dir", default=os.environ.get("REPRO_GPU_LOCK_DIR", DEFAULT_LOCK_DIR))
    opts = p.parse_args(argv[:split])
    if opts.slots_per_gpu < 1:
        p.error(f"--slots-per-gpu must be >= 1, got {opts.slots_per_gpu}")
    return run_in_slot(argv[split + 1:], opts.slots_per_gpu, opts.memory, opts.lock_dir)


if __name__ == "__main__":
    raise SystemExit(main())
