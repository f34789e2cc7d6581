"""Shared fixtures of the PPO, evaluation and driver tests.

- `point_env`: standins.PointEnv, a stand-in environment with the repro.stacking interface
  (a point pushed towards a goal on a line) whose compiles take a second, for tests of code
  that only needs the interface.
- `tiny_ppo_config` / `tiny_ppo_run`: one small PPO run on the real one-cube PD-5 task,
  trained once per session and shared by the learning test (test_ppo.py) and the
  determinism, CLI and resume tests (test_training_cli.py). Every run of this config in
  the session reuses the same compiled functions (make_agent is cached per config), so
  only the first one pays the JAX compile (about two minutes on a 2-core CPU).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

# One persistent XLA compilation cache for the whole suite, in-process and in every child
# (`repro train`, Snakemake's jobs, the GPU-script rehearsals): JAX reads the variable when
# it is first imported, and the children inherit it. Most of the suite's time is XLA
# compiling the same smoke-scale programs in different processes; with the cache each is
# compiled once per suite run (on a clean clone too) and loaded after that. It is the
# folder the workflow copies of tests/test_pipeline.py share and the smoke train rule uses.
# Set JAX_COMPILATION_CACHE_DIR yourself to use another (an empty one measures a cold run).
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR",
                      str(Path(__file__).resolve().parents[1] / ".jax_cache" / "smoke"))


@pytest.fixture(scope="session")
def point_env_class():
    """standins.PointEnv itself, for tests that need another episode length (imported here,
    not at the top: it loads repro.stacking, which tests without JAX need not pay for)."""
    from standins import PointEnv

    return PointEnv


@pytest.fixture(scope="session")
def point_env(point_env_class):
    return point_env_class()


TINY_PPO_STEPS = 48_000
TINY_PPO_EVALS = 4


@pytest.fixture(scope="session")
def tiny_ppo_config() -> dict:
    """A resolved-config dict (the run.json form of repro.registry.config.RunConfig) for one cube, PD-5.

    For CI only, and said so: the episode is shortened to 100 raw steps (20 decisions; the
    task's own is 150: long enough to carry the cube from the authors' start row to the
    goal box and earn reward there), the rollout and towers are small (64 envs x 10 decisions, 5
    minibatches of 2 whole time steps, 2 x 64 swish towers) and Adam's step is 3e-4 (the
    default 1e-4 needs about three times the steps). Everything else is the BuilderBench default.
    """
    from repro.registry import config as run_config

    base = run_config.resolve("ppo_3c_pd5", "smoke").to_dict()
    return {
        "experiment": {**base["experiment"], "name": "ppo_1c_pd5_tiny", "num_cubes": 1},
        "scale": {**base["scale"], "name": "smoke", "env_steps": TINY_PPO_STEPS,
                  "num_evals": TINY_PPO_EVALS, "episode_steps": 100, "eval_episodes": 128},
        "agent": {"num_envs": 64, "unroll_length": 10, "num_minibatches": 5, "width": 64,
                  "depth": 2, "learning_rate": 3e-4},
    }


@pytest.fixture(scope="session")
def tiny_ppo_run(tiny_ppo_config, tmp_path_factory):
    """(out_dir, rows) of one uninterrupted run of tiny_ppo_config with seed 0."""
    from repro.driver import training

    out = tmp_path_factory.mktemp("tiny_ppo_seed0")
    rows = training.run(tiny_ppo_config, 0, out, progress=None)
    assert math.isfinite(rows[-1]["reward"])
    return out, rows
