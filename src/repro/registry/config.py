"""One run's config: what is trained (experiment), how much (scale) and how (the agent's config).

`resolve(experiment, scale, sets)` derives it once, from the registry
(`repro.registry.experiments`), the agent's `config_for` (found in `repro.agents.registry`) and any
`--set field=value` overrides of agent fields. `RunConfig.to_dict()` is what run.json
records under "config"; `RunConfig.from_dict` reads it back (the one JSON round trip:
`from_dict(json.loads(json.dumps(c.to_dict()))) == c`).

A run trained with overrides is not the registry's experiment: its config says so
(`overrides`), `repro train` refuses to write it into the results layout
(`results/<scale>/runs/...`), and the done rule (`repro.runs.done_rule.inspect_run`) calls such a folder
there invalid, so no figure or verdict ever reads it as the experiment's result.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Iterable, Mapping

from repro import contracts, task as task_module
from repro.registry import experiments
from repro.agents import registry
from repro.agents.agent_config import AgentConfig, coerce
from repro.stacking.goals import GOALS
from repro.task import Task


@dataclass(frozen=True)
class RunConfig:
    """The frozen, typed config of one run (any seed)."""

    experiment: experiments.Experiment
    scale: experiments.Scale
    agent: AgentConfig
    """The agent's own config dataclass (`registry.get(experiment.agent).config_class`),
    holding the run's task (`agent.task`)."""
    overrides: tuple[tuple[str, object], ...] = ()
    """(field, value) pairs set with `--set` on top of the registry's config, in order: the
    agent config's fields and its task's, by their names."""

    @property
    def name(self) -> str:
        return self.experiment.name

    def to_dict(self) -> dict:
        """The JSON form run.json records ("overrides" only when there are any, so a
        registry run's config is the same as before overrides existed); the experiment's
        and the agent's task are mappings of their own ("task")."""
        out = {"experiment": self.experiment.to_dict(),
               "scale": contracts.to_record(self.scale),
               "agent": self.agent.to_dict()}
        if self.overrides:
            out["overrides"] = dict(self.overrides)
        return out

    @classmethod
    def from_dict(cls, d: Mapping) -> "RunConfig":
        """Rebuild from `to_dict()` or its JSON round trip (a run.json's "config"), of
        today's layout or of the one before the task was one value (`Experiment.from_dict`,
        `AgentConfig.from_dict`).

        `agent` may hold a subset of the agent's fields (a test's smaller config); the rest
        come from the agent's `config_for`, except in a record that lacks only fields added
        since it was written (`AgentConfig.recorded_before`): those take the value its run
        ran with. Unknown fields raise a ValueError naming them."""
        for key in ("experiment", "scale"):
            if not isinstance(d.get(key), Mapping):
                raise ValueError(f"a run config needs {key!r} (a mapping); got keys {sorted(d)}")
        exp = experiments.Experiment.from_dict(d["experiment"])
        scale = contracts.from_record(experiments.Scale, d["scale"])
        spec = registry.get(exp.agent)
        fields = task_module.nest(d.get("agent") or {})
        names = {f.name for f in dataclasses.fields(spec.config_class)}
        absent, legacy = names - set(fields), spec.config_class.recorded_before
        if absent and absent <= set(legacy):  # a whole record from before these fields
            fields = {**{k: legacy[k] for k in absent}, **fields}
        task = fields["task"]
        if not (names <= set(fields) and set(task_module.FIELDS) <= set(task)):
            base = spec.config_for(exp, scale).to_dict()
            fields = {**base, **fields, "task": {**base["task"], **task}}
        agent = spec.config_class.from_dict(fields)
        return cls(exp, scale, agent, tuple((d.get("overrides") or {}).items()))

    def with_overrides(self, sets: Mapping[str, object]) -> "RunConfig":
        """This config with agent or task fields replaced (values already typed)."""
        if not sets:
            return self
        agent = self.agent.with_fields(**sets)
        merged = dict(self.overrides)
        merged.update(sets)
        return dataclasses.replace(self, agent=agent, overrides=tuple(merged.items()))


# ---------------------------------------------------------------- the allowed values of --set


@dataclass(frozen=True)
class Range:
    """The values a `--set` field may take: a number in [low, high] (`open_low`: low itself
    excluded), finite, or None where `none` allows it; `choices` for a name."""

    low: float | None = None
    high: float | None = None
    open_low: bool = False
    none: bool = False
    choices: tuple | None = None
    settable: bool = True

    def problem(self, value) -> str | None:
        """Why `value` is outside the range (None: inside)."""
        if not self.settable:
            return "is not settable (the experiment's name is the registry's)"
        if value is None:
            return None if self.none else "may not be none"
        if self.choices is not None:
            return None if value in self.choices else f"must be one of {', '.join(map(str, self.choices))}"
        if isinstance(value, bool) or self.low is None:
            return None
        if not math.isfinite(value):
            return f"must be finite, {self.describe()}"
        if value < self.low or (self.open_low and value == self.low) or value > self.high:
            return f"must be {self.describe()}"
        return None

    def describe(self) -> str:
        if not self.settable:
            return "not settable"
        if self.choices is not None:
            return "one of " + ", ".join(map(str, self.choices))
        if self.low is None:
            return "true or false"
        text = f"{'(' if self.open_low else '['}{_number(self.low)}, {_number(self.high)}]"
        return text + (" or none" if self.none else "")


def _number(value) -> str:
    return str(value) if isinstance(value, int) else f"{value:g}"


def _whole(low, high, none=False) -> Range:
    return Range(low, high, none=none)


LEARNING_RATE = Range(0.0, 1.0, open_low=True)
RANGES: dict[str, Range] = {
    # the task
    "experiment": Range(settable=False),
    "num_cubes": _whole(1, 9),
    "control": Range(choices=contracts.CONTROLS),
    "pd_steps": _whole(1, 100),
    "goal": Range(choices=None),  # filled below from repro.stacking.goals.GOALS
    "backend": Range(choices=contracts.BACKENDS),
    "episode_steps": _whole(1, 100_000, none=True),
    "early_termination": Range(),
    "auto_reset": Range(choices=contracts.AUTO_RESETS),
    "hard_reset_interval": _whole(0, 10**9),
    # the budget
    "env_steps": _whole(1, 10**12),
    "num_evals": _whole(2, 10_000),
    "eval_episodes": _whole(1, 100_000),
    # the rollout and the towers
    "num_envs": _whole(1, 2**20),
    "unroll_length": _whole(1, 10_000),
    "architecture": Range(choices=contracts.ARCHITECTURES),
    "depth": _whole(1, 64),
    "width": _whole(1, 16_384),
    # PPO
    "num_minibatches": _whole(1, 2**20),
    "num_epochs": _whole(1, 1_000),
    "learning_rate": LEARNING_RATE,
    "entropy_cost": Range(0.0, 100.0),
    "discount": Range(0.0, 1.0, open_low=True),
    "gae_lambda": Range(0.0, 1.0),
    "clip_epsilon": Range(0.0, 10.0, open_low=True),
    "value_cost": Range(0.0, 1_000.0),
    "normalize_advantage": Range(),
    "normalize_observations": Range(),
    "reward_scaling": Range(0.0, 1e6, open_low=True),
    "max_grad_norm": Range(0.0, 1e6, open_low=True, none=True),
    "layer_norm": Range(),
    "min_std": Range(0.0, 10.0, open_low=True),
    # CRL
    "buffer_capacity": _whole(1, 2**31 - 1),
    "min_replay_size": _whole(0, 2**31 - 1),
    "batch_size": _whole(1, 2**20),
    "gradient_steps_per_iteration": _whole(1, 10_000),
    "actor_learning_rate": LEARNING_RATE,
    "critic_learning_rate": LEARNING_RATE,
    "logsumexp_cost": Range(0.0, 1_000.0),
    "repetition_factor": _whole(1, 1_000),
    "rep_size": _whole(1, 16_384),
    "scale_actor_branches": Range(),
    "scale_critic_branches": Range(),
}
"""The range of every agent config field that `--set` may change (docs/interfaces.md,
"--set ranges"); a field of an agent config missing here cannot be set."""


def _goals() -> tuple[str, ...]:
    return tuple(GOALS)


def set_problems(agent) -> list[str]:
    """Why an agent config (after `--set` overrides) is outside the allowed values, field by
    field against RANGES. The rules between fields (PPO's minibatches dividing the rollout)
    are the agent config's own checks, which `resolve` reports the same way."""
    problems = []
    # An agent's own hyperparameters document their ranges beside them (`field_ranges`, a
    # ClassVar of its config); the shared fields' and the task's are RANGES.
    own = getattr(type(agent), "field_ranges", {})
    for name, value in settable_values(agent).items():
        rule = own.get(name, RANGES.get(name))
        if name == "goal":
            rule = Range(choices=_goals())
        if rule is None:
            problems.append(f"{name} has no documented range (repro.registry.config.RANGES or the "
                            "config's field_ranges)")
            continue
        if name == "experiment":
            continue
        problem = rule.problem(value)
        if problem:
            problems.append(f"{name}={value!r} {problem}")
    return problems


def settable_names(cls) -> tuple[str, ...]:
    """The names `--set` gives the fields of agent config class `cls`: the config's own and
    its task's (`num_cubes`, not `task.num_cubes`)."""
    return tuple(f.name for f in dataclasses.fields(cls) if f.name != "task") + task_module.FIELDS


def settable_values(agent) -> dict[str, object]:
    """Every field of an agent config by its `settable_names` name, with its value."""
    return {name: getattr(agent.task if name in task_module.FIELDS else agent, name)
            for name in settable_names(type(agent))}


def parse_sets(agent: str, sets: Iterable[str]) -> dict[str, object]:
    """`["learning_rate=3e-4", "agent.num_envs=512", "task.backend=host"]` -> typed fields
    of `agent`'s config and of its task.

    Keys are fields of the agent's config (optionally prefixed "agent.") or of its task
    (`repro.task.Task`, optionally prefixed "task."); the annotation of the field decides how
    the value is read. A ValueError names a malformed item, an unknown field (with the
    allowed ones) or a value the field cannot take."""
    cls = registry.get(agent).config_class
    allowed = sorted(settable_names(cls))
    out: dict[str, object] = {}
    for item in sets:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--set wants field=value, got {item!r}")
        if key.startswith(("experiment.", "scale.")):
            raise ValueError(f"--set {key}: only agent fields can be set (the experiment and "
                             "the scale are registry entries: add one to repro.registry.experiments)")
        key = key.removeprefix("agent.").removeprefix("task.")
        if key not in allowed:
            raise ValueError(f"{cls.__name__} has no field {key!r}; allowed: {', '.join(allowed)}")
        if key in RANGES and not RANGES[key].settable:
            raise ValueError(f"--set {key}: {RANGES[key].problem(None)}")
        out[key] = coerce(Task if key in task_module.FIELDS else cls, key, text)
    return out


def resolve(experiment: str, scale: str, sets: Iterable[str] = ()) -> RunConfig:
    """The config of a run of registry experiment `experiment` at scale `scale`, with the
    `--set field=value` overrides `sets` applied (validated by the agent config)."""
    exp, sc = experiments.get_experiment(experiment), experiments.get_scale(scale)
    base = RunConfig(exp, sc, registry.config_for(exp, sc))
    sets = parse_sets(exp.agent, sets)
    if not sets:
        return base
    problems = [f"{k}={v!r} {RANGES[k].problem(v)}" for k, v in sets.items()
                if k in RANGES and k != "goal" and RANGES[k].problem(v)]
    if problems:  # before the agent config's own checks, which may divide by a field
        raise ValueError("; ".join(problems) + " (the ranges: docs/interfaces.md, \"--set ranges\")")
    try:
        config = base.with_overrides(sets)
    except (TypeError, ValueError, ZeroDivisionError) as err:  # the agent config's own checks
        raise ValueError(f"{', '.join(f'{k}={v!r}' for k, v in sets.items())}: {err}") from None
    problems = set_problems(config.agent)
    if problems:
        raise ValueError("; ".join(problems) + " (the ranges: docs/interfaces.md, \"--set ranges\")")
    return config


def as_run_config(config: "RunConfig | Mapping") -> RunConfig:
    """A RunConfig from either form (the drivers accept a run.json "config" as well)."""
    return config if isinstance(config, RunConfig) else RunConfig.from_dict(config)
