"""One table of the stacking env's backends, and the constructors everything else uses.

`make` is the public entry point (the package's contract); adding a backend is one class
and one `ENV_CLASSES` entry. This module sits above `env` and `host`, so neither imports the
other's user.
"""

from __future__ import annotations

import functools

from repro.stacking.env import StackingEnv
from repro.stacking.host import HostStackingEnv

ENV_CLASSES: dict[str, type[StackingEnv]] = {"mjx": StackingEnv, "host": HostStackingEnv}
"""Backend name -> env class: "mjx" steps physics on the accelerator; "host" with native
MuJoCo on the CPU through a host callback (the original BuilderBench architecture, for the
Figure 2 comparison)."""
BACKENDS = tuple(ENV_CLASSES)

OPTIONS = ("episode_steps", "solver", "early_termination", "goal", "backend")


def make(num_cubes: int, control: str = "pd", pd_steps: int = 5, **overrides) -> StackingEnv:
    """The stacking env: `control` is "raw" or "pd"; `pd_steps` is n of PD-n.

    overrides: `episode_steps` (raw steps per episode; default 100 + 50 N), `solver`
    (`scene.SolverOptions`), `early_termination` (end an episode when a cube leaves the
    workspace box; default False), `goal` (a shape of `repro.stacking.goals.GOALS`; default
    "tower") and `backend` (one of BACKENDS; default "mjx").
    """
    unknown = set(overrides) - set(OPTIONS)
    if unknown:
        raise ValueError(f"unknown option(s) {sorted(unknown)}; allowed: {sorted(OPTIONS)}")
    backend = overrides.pop("backend", "mjx")
    if backend not in ENV_CLASSES:
        raise ValueError(f"unknown backend {backend!r}; allowed: {BACKENDS}")
    return ENV_CLASSES[backend](num_cubes, control=control, pd_steps=pd_steps, **overrides)


@functools.lru_cache(maxsize=16)
def env_for_task(num_cubes: int, control: str, pd_steps: int, episode_steps: int | None,
                 early_termination: bool = False, goal: str = "tower",
                 backend: str = "mjx") -> StackingEnv:
    """The plain env of an agent config's task, cached (building the model takes a second)."""
    overrides = {} if episode_steps is None else {"episode_steps": episode_steps}
    return make(num_cubes, control=control, pd_steps=pd_steps, early_termination=early_termination,
                goal=goal, backend=backend, **overrides)
