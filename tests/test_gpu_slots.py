"""GPU slots (repro.gpu.slots). The throughput benchmark's CPU run is part of the first GPU call's
rehearsal (test_gpu_first_call.py)."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import pytest

from repro.gpu import slots as gpu
from repro.runs import locks


def test_slots_fill_devices_breadth_first():
    assert gpu.slot_order(["0", "1"], 2) == [("0", 0), ("1", 0), ("0", 1), ("1", 1)]


def test_memory_settings():
    assert gpu.memory_env(3) == {"XLA_PYTHON_CLIENT_PREALLOCATE": "false"}
    frac = gpu.memory_env(3, "fraction")
    assert float(frac["XLA_PYTHON_CLIENT_MEM_FRACTION"]) == pytest.approx(0.3)
    with pytest.raises(ValueError, match="growth, fraction"):
        gpu.memory_env(1, "all")
    with pytest.raises(ValueError, match=">= 1"):
        gpu.memory_env(0)


def test_try_lock_refuses_a_held_file_until_it_is_released(tmp_path):
    path = tmp_path / "x.lock"
    first = locks.try_lock(path)
    assert first is not None
    try:
        locks.write_pid(first)
        assert path.read_text() == f"{os.getpid()}\n"
        assert locks.try_lock(path) is None  # flock: a second open description is refused
    finally:
        os.close(first)
    again = locks.try_lock(path)
    assert again is not None
    os.close(again)
    with pytest.raises(FileNotFoundError):
        locks.try_lock(tmp_path / "missing" / "x.lock")


def test_k_jobs_share_a_device_and_the_next_waits(tmp_path):
    held, events = [], []
    with gpu.slot(["0"], 2, tmp_path) as a, gpu.slot(["0"], 2, tmp_path) as b:
        held += [a, b]

        def third():
            with gpu.slot(["0"], 2, tmp_path, poll_s=0.02) as c:
                events.append(("got", c, time.monotonic()))

        t = threading.Thread(target=third)
        t.start()
        time.sleep(0.3)
        assert not events  # both slots of the one device are taken
        released = time.monotonic()
    t.join(timeout=10)
    assert held == [("0", 0), ("0", 1)]
    assert events and events[0][2] >= released
    with pytest.raises(TimeoutError, match="no free GPU slot"):
        with gpu.slot(["0"], 1, tmp_path) as _:
            with gpu.slot(["0"], 1, tmp_path, poll_s=0.01, timeout_s=0.05):
                pass


def test_wrapper_pins_the_device_and_sets_memory(tmp_path):
    probe = ("import os; print(os.environ.get('CUDA_VISIBLE_DEVICES'), "
             "os.environ['XLA_PYTHON_CLIENT_PREALLOCATE'])")
    env = {k: v for k, v in os.environ.items() if k not in ("SLURM_JOB_ID",)}
    env["CUDA_VISIBLE_DEVICES"] = "3,5"
    out = subprocess.run([sys.executable, "-m", "repro.gpu.slots", "--slots-per-gpu", "2", "--lock-dir",
                          str(tmp_path), "--", sys.executable, "-c", probe],
                         capture_output=True, text=True, env=env, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["3", "false"]
    # No GPU: the command runs as it is (only the memory setting is added).
    env["CUDA_VISIBLE_DEVICES"] = ""
    out = subprocess.run([sys.executable, "-m", "repro.gpu.slots", "--lock-dir", str(tmp_path), "--",
                          sys.executable, "-c", probe], capture_output=True, text=True, env=env,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["false"]  # CUDA_VISIBLE_DEVICES stays empty

