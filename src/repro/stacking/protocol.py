"""What an environment must offer the agents and the driver: the `Env` protocol.

`repro.stacking.StackingEnv` (either backend) satisfies it; so do the tests' stand-ins. An
agent touches an environment only through these members (and `repro.stacking.AutoReset`,
which wraps any `Env`), so a new task variant that keeps them needs no agent change.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import jax


@runtime_checkable
class Env(Protocol):
    """A batched-by-vmap, jittable goal-conditioned environment."""

    num_cubes: int
    episode_length: int
    """Decisions per episode (the time limit)."""

    @property
    def observation_size(self) -> int: ...

    @property
    def goal_size(self) -> int: ...

    @property
    def action_size(self) -> int: ...

    @property
    def raw_steps_per_decision(self) -> int:
        """0.02 s control steps per decision (PD-n: n; raw: 1)."""

    def reset(self, key: jax.Array) -> Any:
        """key -> a state with `obs`, `goal`, `reward`, `done`, `metrics` (success,
        easy_success, ...) and `info` (steps, truncation, termination, ...)."""

    def step(self, state: Any, action: jax.Array) -> Any:
        """(state, action in [-1, 1]^action_size) -> the next state (no reset at an end)."""

    def achieved_goal(self, obs: jax.Array) -> jax.Array:
        """The goal-space coordinates of an observation (the cube positions)."""
