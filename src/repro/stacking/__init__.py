"""GPU-native block stacking on MJX (paper Section 3)."""

from repro.stacking.env import AutoReset, State, StackingEnv, episode_raw_steps
from repro.stacking.goals import GOALS
from repro.stacking.protocol import Env
from repro.stacking.registry import BACKENDS, env_for_task, make
from repro.stacking.matching import (
    EASY_SUCCESS_THRESHOLD,
    SUCCESS_THRESHOLD,
    dense_reward,
    matched_distances,
    success_metrics,
)
from repro.stacking.scene import SolverOptions, build_mjcf, build_model
from repro.task import Task

__all__ = [
    "AutoReset", "BACKENDS", "EASY_SUCCESS_THRESHOLD", "Env", "GOALS", "SUCCESS_THRESHOLD", "SolverOptions",
    "StackingEnv", "State", "Task", "build_mjcf", "build_model", "dense_reward", "env_for_task", "episode_raw_steps",
    "make", "matched_distances", "success_metrics",
]
