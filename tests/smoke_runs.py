"""Smoke-scale runs of the one-cube experiments, trained once per test session and shared by
test_policy.py and test_multiseed.py (each costs a compile; CI runs every module in one
process)."""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path

NAMES = {"ppo": "ppo_1c_pd5", "crl": "crl_1c_pd5"}


@functools.lru_cache(maxsize=None)
def single_run(agent: str, seed: int) -> Path:
    """Folder of a complete `repro.driver.training.run` of the agent's one-cube smoke experiment."""
    from repro.registry import config as run_config
    from repro.driver import training

    folder = Path(tempfile.mkdtemp(prefix=f"smoke_{agent}_seed{seed}_"))
    training.run(run_config.resolve(NAMES[agent], "smoke"), seed, folder, progress=None)
    return folder
