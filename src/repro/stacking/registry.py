"""One table of the stacking env's backends, and the constructor everything else uses.

`make(task)` is the public entry point (the package's contract): the env of a
`repro.task.Task`, on the task's backend. Adding a backend is one class and one
`ENV_CLASSES` entry; adding an env setting is one `Task` field and its use in the env. This
module sits above `env` and `host`, so neither imports the other's user.
"""

from __future__ import annotations

import dataclasses
import functools

from repro.stacking.env import StackingEnv
from repro.stacking.host import HostStackingEnv
from repro.stacking.scene import SolverOptions
from repro.stacking.warp import WarpStackingEnv
from repro.task import FIELDS, Task

ENV_CLASSES: dict[str, type[StackingEnv]] = {"mjx": StackingEnv, "mjx_warp": WarpStackingEnv,
                                             "host": HostStackingEnv}
"""Backend name -> env class: "mjx" steps physics on the accelerator with MJX's JAX
implementation, "mjx_warp" with its Warp implementation (`repro.stacking.warp`: refused
with the allowed backends named where warp-lang is missing, before anything compiles);
"host" with native MuJoCo on the CPU through a host callback (the original BuilderBench
architecture, for the Figure 2 comparison). `repro.contracts.BACKENDS` names them (a test
keeps the two equal)."""
BACKENDS = tuple(ENV_CLASSES)


def make(task: Task | int | None = None, *fields, solver: SolverOptions = SolverOptions(),
         **named) -> StackingEnv:
    """The stacking env of `task`, a `repro.task.Task`, on its backend; `solver` holds the
    simulator's numerics (not part of the task: the tower test tunes them, `repro
    bench-env` compares them).

    The task may also be written out as its fields, positionally in the Task's order or by
    name: `make(3, "raw")` and `make(num_cubes=3, control="raw")` are
    `make(Task(num_cubes=3, control="raw"))`, and fields named beside a Task replace its
    own (`make(task, episode_steps=10)`). A field the Task does
    not have is a ValueError naming the allowed ones; a bad value, the Task's own error.
    """
    unknown = set(named) - set(FIELDS)
    if unknown:
        raise ValueError(f"unknown task field(s) {sorted(unknown)}; allowed: {', '.join(FIELDS)}")
    if isinstance(task, Task):
        if fields:
            raise TypeError("make(task, ...): give further fields by name beside a Task")
        task = dataclasses.replace(task, **named)
    else:  # the Task's own constructor refuses too many fields or one given twice
        task = Task(*(() if task is None else (task,)), *fields, **named)
    return ENV_CLASSES[task.backend](task, solver)


env_for_task = functools.lru_cache(maxsize=16)(make)
"""`make`, cached on its arguments (a Task is hashable; building the model takes a
second): the plain env of an agent config's task (`env_for_task(cfg.task)`)."""
