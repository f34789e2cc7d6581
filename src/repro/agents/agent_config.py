"""The fields every agent config shares: the task, the budget, the rollout and the tower.

`AgentConfig` is the base of each agent's frozen config (`PPOConfig`, `CRLConfig`); an
agent config adds only its own hyperparameters and may change a shared field's default (the
rollout size, the tower width, the hard-reset interval). The env's settings are one value,
`task` (a `repro.task.Task`), read as `cfg.task.num_cubes`. `task_fields(experiment, scale,
base)` is the one place where an experiment and a scale touch these fields: every agent's
`config_for` starts from it, then applies its own settings.

This module imports no JAX and nothing of the package but `repro.contracts` and
`repro.task`: the experiment registry (which takes the authors' budget from here) and the
Snakefile read configs too.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass
from typing import ClassVar, Literal

from repro import contracts, task as task_module
from repro.contracts import Architecture
from repro.task import Task

REFERENCE_ENV_STEPS = 200_000_000
"""The authors' num_timesteps (every training script's Args), from which their hard-reset
interval is derived."""
HARD_RESETS_PER_RUN = 50
"""The authors' num_reset_steps: every script hard-resets all training environments every
num_training_step // num_reset_steps iterations (after that iteration's gradient steps)."""


def reference_hard_reset_decisions(num_envs: int, unroll_length: int) -> int:
    """Decisions per environment between two hard resets in the authors' schedule at their
    budget: (REFERENCE_ENV_STEPS // (num_envs * unroll_length)) // HARD_RESETS_PER_RUN
    iterations of `unroll_length` decisions (CRL 1024 x 64: 61 x 64 = 3904; PPO 2048 x 160:
    12 x 160 = 1920)."""
    iterations = REFERENCE_ENV_STEPS // (num_envs * unroll_length) // HARD_RESETS_PER_RUN
    return iterations * unroll_length


def hard_reset_iterations(decisions: int, unroll_length: int) -> int:
    """Iterations between hard resets that keep about `decisions` per environment (>= 1)."""
    return max(1, round(decisions / unroll_length))


@dataclass(frozen=True)
class AgentConfig:
    """Task, budget, rollout and tower of one run; recorded in run.json with the agent's fields."""

    # --- task (from the experiment and the scale) ---
    experiment: str = ""
    """Registry name of the experiment this config was resolved for (empty when built by hand)."""
    task: Task = Task()
    """The env's settings: the experiment's task with the scale's episode length and any
    `--set` of a task field (`repro.task.Task`)."""
    hard_reset_interval: int = 0
    """Iterations between hard resets of every rollout environment (fresh starts and goals);
    0 never. `config_for` sets the authors' interval (`hard_reset_iterations`)."""

    # --- budget (from the scale) ---
    env_steps: int = 200_000_000
    """Agent decisions to train for (paper: 2e8); rounded up to whole chunks of iterations."""
    num_evals: int = 41
    """Evaluations per run, the first before training; chunks = num_evals - 1."""
    eval_episodes: int = 128
    """Episodes per evaluation, deterministic policy (paper Section 4: 128)."""

    # --- rollout (each agent sets its defaults) ---
    num_envs: int = 1024
    """Parallel environments of the rollout."""
    unroll_length: int = 64
    """Decisions per environment per iteration; an iteration is num_envs x unroll_length steps."""

    # --- towers (nets.py) ---
    architecture: Architecture = "mlp"
    """Tower of every network of the agent."""
    depth: int = 4
    """Hidden layers of each tower."""
    width: int = 256
    """Units per hidden layer."""

    recorded_before: ClassVar[dict] = {}
    """Fields added after runs were recorded, with the value those runs ran with: a record
    that holds every other field but not these predates them (`repro.registry.config.RunConfig.from_dict`
    rebuilds it with these values, not today's defaults)."""

    def __post_init__(self):
        if not isinstance(self.task, Task):
            raise ValueError(f"task must be a repro.task.Task, got {self.task!r}")
        contracts.check_choice("architecture", self.architecture, contracts.ARCHITECTURES)
        if self.num_evals < 2:
            raise ValueError("num_evals must be >= 2 (one before training, one after)")
        if self.hard_reset_interval < 0:
            raise ValueError(f"hard_reset_interval must be >= 0 (0: never), got {self.hard_reset_interval}")
        for name in ("num_envs", "unroll_length", "env_steps", "eval_episodes", "depth", "width"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")

    def with_fields(self, **fields) -> "AgentConfig":
        """This config with fields replaced, task fields (`num_cubes=3`) in its task."""
        task_fields_, own = task_module.split(fields)
        if task_fields_:
            own["task"] = dataclasses.replace(self.task, **task_fields_)
        return dataclasses.replace(self, **own)

    @property
    def steps_per_iteration(self) -> int:
        """Agent decisions per iteration (the paper's env_steps unit)."""
        return self.num_envs * self.unroll_length

    @property
    def num_chunks(self) -> int:
        """Training chunks: one evaluation before training and one after each chunk."""
        return self.num_evals - 1

    @property
    def iterations_per_chunk(self) -> int:
        """Iterations between two evaluations, rounded up so a run trains at least env_steps."""
        return max(1, math.ceil(self.env_steps / (self.steps_per_iteration * self.num_chunks)))

    def to_dict(self) -> dict:
        """The JSON form run.json records: every field, the task as a mapping."""
        return contracts.to_record(self)

    @classmethod
    def from_dict(cls, d: dict):
        """Rebuild from `to_dict` output or its JSON round trip (`contracts.from_record`), in
        today's layout or the one before the task was one value (its fields among the
        agent's: `repro.task.nest`)."""
        return contracts.from_record(cls, task_module.nest(d))


def task_fields(experiment, scale, base: AgentConfig) -> dict:
    """The shared fields of `experiment` (experiments.Experiment) at `scale` (Scale), as
    keyword arguments for `dataclasses.replace(base, ...)`:

    - the experiment's task, with the scale's episode length where it sets one; the tower
      (None in the experiment keeps the agent's default); the entropy cost where it sets one;
    - env_steps, num_evals and eval_episodes from the scale, with the tower capped by the
      scale's max_width / max_depth (smoke: tiny networks);
    - the scale's reductions for this agent (`scale.agent_overrides[experiment.agent]`; a
      task field among them, such as the cpu scale's backend, changes the task);
    - the hard-reset interval that keeps the authors' decisions per environment between
      hard resets (computed from the agent's default rollout) whatever the unroll length.
    """
    width = experiment.width if experiment.width is not None else base.width
    depth = experiment.depth if experiment.depth is not None else base.depth
    if scale.max_width is not None:
        width = min(width, scale.max_width)
    if scale.max_depth is not None:
        depth = min(depth, scale.max_depth)
    task = experiment.task
    if scale.episode_steps is not None:
        task = dataclasses.replace(task, episode_steps=scale.episode_steps)
    scale_task, scale_own = task_module.split(scale.agent_overrides.get(experiment.agent, {}))
    kw = dict(
        experiment=experiment.name,
        task=dataclasses.replace(task, **scale_task),
        env_steps=scale.env_steps,
        num_evals=scale.num_evals,
        eval_episodes=scale.eval_episodes,
        architecture=experiment.architecture,
        width=width,
        depth=depth,
    )
    if experiment.entropy_cost is not None:
        kw["entropy_cost"] = experiment.entropy_cost
    kw.update(scale_own)
    unroll = kw.get("unroll_length", base.unroll_length)
    kw["hard_reset_interval"] = hard_reset_iterations(
        reference_hard_reset_decisions(base.num_envs, base.unroll_length), unroll)
    return kw


def coerce(cls, name: str, text: str):
    """The value of field `name` of dataclass `cls` parsed from the text of `--set name=text`
    (its annotation decides: bool, int, float, str, a Literal's values, or None for
    "none"/"null" where the field allows it). A ValueError names the field and what it takes."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    if name not in fields:
        raise ValueError(f"{cls.__name__} has no field {name!r}; allowed: {', '.join(sorted(fields))}")
    hint = typing.get_type_hints(cls)[name]
    options = typing.get_args(hint) if typing.get_origin(hint) in (typing.Union, types.UnionType) else (hint,)
    if text.strip().lower() in ("none", "null") and type(None) in options:
        return None
    errors = []
    for option in options:
        if option is type(None):
            continue
        try:
            return _parse(option, text)
        except ValueError as err:
            errors.append(str(err))
    raise ValueError(f"{cls.__name__}.{name}: cannot read {text!r} ({'; '.join(errors)})")


def _parse(kind, text: str):
    if typing.get_origin(kind) is Literal:
        values = typing.get_args(kind)
        if text not in values:
            raise ValueError(f"allowed: {values}")
        return text
    if kind is bool:
        low = text.strip().lower()
        if low in ("true", "1", "yes", "on"):
            return True
        if low in ("false", "0", "no", "off"):
            return False
        raise ValueError("a bool: true or false")
    if kind is int:
        try:
            return int(text)
        except ValueError:
            value = float(text)  # "5e6"
            if not value.is_integer():
                raise ValueError(f"an integer, got {text!r}") from None
            return int(value)
    if kind is float:
        return float(text)
    if kind is str:
        return text
    raise ValueError(f"fields of type {kind} cannot be set from the command line")
