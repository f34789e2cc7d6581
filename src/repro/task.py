"""The task: every setting of the stacking env, as one frozen value.

A `Task` is what `repro.stacking.make(task)` builds an env from. The experiment registry
holds one per experiment (`Experiment.task`), every agent config embeds the resolved one
(`AgentConfig.task`: the experiment's, with the scale's episode length and any `--set`
task field), and run.json records it as a mapping under the experiment and the agent.
It is turned into a dict only where a file is written or read (`to_dict`, `from_dict`).

A new env setting is one field here plus its use in the env (`repro.stacking.env`);
`--set`, run.json and the config's checks pick it up from the field. Its `--set` range
lives in `repro.registry.config.RANGES` beside the other fields'.

This module imports nothing of the package but `repro.contracts`, and no JAX: the
registry, the Snakefile and the env layer all read it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Mapping

from repro import contracts
from repro.contracts import AutoResetMode, Backend, Control

MAX_CUBES = 9
"""The most cubes a scene holds (the authors' task goes to 9)."""


@dataclass(frozen=True)
class Task:
    """The settings of one stacking task; frozen and hashable (the env cache's key)."""

    num_cubes: int = 1
    """Cubes N of the stacking task, 1..MAX_CUBES; the goal is an N-cube tower."""
    control: Control = "pd"
    """"raw" forces or "pd" waypoints tracked by the PD controller (PD-n, paper Section 4)."""
    pd_steps: int = 5
    """n of PD-n: raw control steps per decision (the env ignores it under raw control)."""
    episode_steps: int | None = None
    """Raw control steps per episode; None means the task's 100 + 50 N."""
    goal: str = "tower"
    """Goal shape (`repro.stacking.goals.GOALS`, checked by the env): the paper's N-cube tower."""
    early_termination: bool = False
    """End an episode when a cube leaves the workspace box, as a terminal step (no
    bootstrap). The registry sets it from the authors' script for each experiment."""
    auto_reset: AutoResetMode = "first_state"
    """How a finished training environment restarts: from its own first state (same cubes,
    same goal; the authors' AutoResetWrapper) or from a fresh draw (the ext_reset figure)."""
    backend: Backend = "mjx"
    """Where the physics runs: "mjx" (MJX's JAX implementation; every registry run but the
    cpu scale's), "mjx_warp" (MJX's Warp implementation, `impl="warp"`: 3-4x the JAX
    physics on a GPU; needs warp-lang, the `warp` extra; contact and constraint buffers
    sized per world, `repro.stacking.warp`; reruns differ by about 1e-5, docs/gpu.md) or
    "host" (native MuJoCo on the CPU threads; several times faster on a CPU from 3 cubes,
    results/bench/, so `--set backend=host` is the fast way to try a variant on a CPU)."""

    def __post_init__(self):
        if isinstance(self.num_cubes, bool) or not isinstance(self.num_cubes, int) \
                or not 1 <= self.num_cubes <= MAX_CUBES:
            raise ValueError(f"num_cubes must be an integer in 1..{MAX_CUBES}, got {self.num_cubes!r}")
        contracts.check_choice("control", self.control, contracts.CONTROLS)
        if isinstance(self.pd_steps, bool) or not isinstance(self.pd_steps, int) or self.pd_steps < 1:
            raise ValueError(f"pd_steps must be an integer >= 1, got {self.pd_steps!r}")
        if self.episode_steps is not None and (isinstance(self.episode_steps, bool) or not isinstance(
                self.episode_steps, int) or self.episode_steps < 1):
            raise ValueError(f"episode_steps must be a positive integer or None, got {self.episode_steps!r}")
        if not isinstance(self.goal, str) or not self.goal:
            raise ValueError(f"goal must be the name of a goal shape, got {self.goal!r}")
        if not isinstance(self.early_termination, bool):
            raise ValueError(f"early_termination must be True or False, got {self.early_termination!r}")
        contracts.check_choice("auto-reset mode", self.auto_reset, contracts.AUTO_RESETS)
        contracts.check_choice("backend", self.backend, contracts.BACKENDS)

    @property
    def label(self) -> str:
        """Task label, e.g. "4 cubes, PD-5" or "4 cubes, raw"."""
        return f"{self.num_cubes} cubes, {self.control_label}"

    @property
    def control_label(self) -> str:
        """"raw" or "PD-n"."""
        return "raw" if self.control == "raw" else f"PD-{self.pd_steps}"

    def to_dict(self) -> dict:
        return contracts.to_record(self)

    @classmethod
    def from_dict(cls, fields: Mapping) -> "Task":
        """The task a `to_dict` (or its JSON round trip) wrote (`contracts.from_record`)."""
        return contracts.from_record(cls, fields)


FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(Task))
"""The names of the task's fields (a `--set` of one of them changes the task)."""


def split(fields: Mapping) -> tuple[dict, dict]:
    """(the task's fields, the rest) of a flat mapping of field names, e.g. a scale's
    agent_overrides or a run's `--set` overrides."""
    return ({k: v for k, v in fields.items() if k in FIELDS},
            {k: v for k, v in fields.items() if k not in FIELDS})


def nest(fields: Mapping) -> dict:
    """A config dict with the task's fields under "task": one of the layout before tasks
    were one value (the task's fields among the experiment's or the agent's own) reads as
    today's, and a task field given beside a "task" mapping (a test's `{**recorded,
    "num_cubes": 1}`) replaces the mapping's."""
    task, rest = split(fields)
    inner = rest.pop("task", {})
    inner = inner.to_dict() if isinstance(inner, Task) else inner
    if not isinstance(inner, Mapping):
        raise ValueError(f"a config's task is a mapping of {', '.join(FIELDS)}; got {inner!r}")
    return {**rest, "task": {**inner, **task}}
