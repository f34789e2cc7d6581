"""Goal shapes of the stacking task: where the N cubes must end up, relative to a base.

A goal shape is a function `num_cubes -> (N, 3)` of slot offsets: x and y from the goal's
base point (drawn uniform in the goal box at every reset), z the slot's height above the
floor. The reward and success matching (`repro.stacking.matching`) is permutation
invariant, so the order of the slots does not matter. The paper's task is the tower;
adding a shape is one function and one `GOALS` entry (docs/extending.md), after which
`Task(goal=...)` (an experiment's task) trains on it with either backend.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from repro.stacking.scene import HALF_SIZE

CUBE = 2 * HALF_SIZE
"""Edge of a cube (m): the spacing of neighbouring slots."""


def tower(num_cubes: int) -> np.ndarray:
    """The paper's goal: one vertical tower, slot k at height 0.02 + 0.04 k (m)."""
    z = np.float32(HALF_SIZE) + np.float32(CUBE) * np.arange(num_cubes, dtype=np.float32)
    zero = np.zeros(num_cubes, np.float32)
    return np.stack([zero, zero, z], axis=-1)


GOALS: dict[str, Callable[[int], np.ndarray]] = {"tower": tower}
"""Goal shape name -> slot offsets (`repro.task.Task.goal`)."""


def offsets(name: str, num_cubes: int) -> np.ndarray:
    """The (N, 3) slot offsets of goal shape `name`; a ValueError names the allowed shapes."""
    if name not in GOALS:
        raise ValueError(f"unknown goal {name!r}; allowed: {', '.join(GOALS)}")
    slots = np.asarray(GOALS[name](num_cubes), dtype=np.float32)
    if slots.shape != (num_cubes, 3):
        raise ValueError(f"goal {name!r} gave slots of shape {slots.shape} for {num_cubes} cubes, "
                         f"not ({num_cubes}, 3)")
    return slots
