"""One run's config: what is trained (experiment), how much (scale) and how (the agent's config).

`resolve(experiment, scale, sets)` derives it once, from the registry
(`repro.experiments`), the agent's `config_for` (found in `repro.agents.registry`) and any
`--set field=value` overrides of agent fields. `RunConfig.to_dict()` is what run.json
records under "config"; `RunConfig.from_dict` reads it back (the one JSON round trip:
`from_dict(json.loads(json.dumps(c.to_dict()))) == c`).

A run trained with overrides is not the registry's experiment: its config says so
(`overrides`), `repro train` refuses to write it into the results layout
(`results/<scale>/runs/...`), and the done rule (`repro.runs.inspect`) calls such a folder
there invalid, so no figure or verdict ever reads it as the experiment's result.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Iterable, Mapping

from repro import experiments
from repro.agents import registry
from repro.agents.task_config import TaskConfig, coerce


@dataclass(frozen=True)
class RunConfig:
    """The frozen, typed config of one run (any seed)."""

    experiment: experiments.Experiment
    scale: experiments.Scale
    agent: TaskConfig
    """The agent's own config dataclass (`registry.get(experiment.agent).config_class`)."""
    overrides: tuple[tuple[str, object], ...] = ()
    """(agent field, value) pairs set with `--set` on top of the registry's config, in order."""

    @property
    def name(self) -> str:
        return self.experiment.name

    def to_dict(self) -> dict:
        """The JSON form run.json records ("overrides" only when there are any, so a
        registry run's config is the same as before overrides existed)."""
        out = {"experiment": dataclasses.asdict(self.experiment),
               "scale": dataclasses.asdict(self.scale),
               "agent": dataclasses.asdict(self.agent)}
        if self.overrides:
            out["overrides"] = dict(self.overrides)
        return out

    @classmethod
    def from_dict(cls, d: Mapping) -> "RunConfig":
        """Rebuild from `to_dict()` or its JSON round trip (a run.json's "config").

        `agent` may hold a subset of the agent's fields (a test's smaller config); the rest
        come from the agent's `config_for`. Unknown fields raise a ValueError naming them."""
        for key in ("experiment", "scale"):
            if not isinstance(d.get(key), Mapping):
                raise ValueError(f"a run config needs {key!r} (a mapping); got keys {sorted(d)}")
        exp = _build(experiments.Experiment, d["experiment"])
        scale = _build(experiments.Scale, d["scale"])
        spec = registry.get(exp.agent)
        fields = dict(d.get("agent") or {})
        names = {f.name for f in dataclasses.fields(spec.config_class)}
        if set(fields) >= names:
            agent = spec.config_class.from_dict(fields)
        else:
            base = dataclasses.asdict(spec.config_for(exp, scale))
            agent = spec.config_class.from_dict({**base, **fields})
        return cls(exp, scale, agent, tuple((d.get("overrides") or {}).items()))

    def with_overrides(self, sets: Mapping[str, object]) -> "RunConfig":
        """This config with agent fields replaced (values already typed)."""
        if not sets:
            return self
        agent = dataclasses.replace(self.agent, **sets)
        merged = dict(self.overrides)
        merged.update(sets)
        return dataclasses.replace(self, agent=agent, overrides=tuple(merged.items()))


def _build(cls, fields: Mapping):
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(fields) - names
    if unknown:
        raise ValueError(f"unknown {cls.__name__} fields {sorted(unknown)}; allowed: {sorted(names)}")
    return cls(**fields)


def parse_sets(agent: str, sets: Iterable[str]) -> dict[str, object]:
    """`["learning_rate=3e-4", "agent.num_envs=512"]` -> typed agent fields of `agent`.

    Keys are fields of the agent's config (optionally prefixed "agent."); the annotation
    of the field decides how the value is read. A ValueError names a malformed item, an
    unknown field (with the allowed ones) or a value the field cannot take."""
    cls = registry.get(agent).config_class
    out: dict[str, object] = {}
    for item in sets:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--set wants field=value, got {item!r}")
        if key.startswith(("experiment.", "scale.")):
            raise ValueError(f"--set {key}: only agent fields can be set (the experiment and "
                             "the scale are registry entries: add one to repro.experiments)")
        key = key.removeprefix("agent.")
        out[key] = coerce(cls, key, text)
    return out


def resolve(experiment: str, scale: str, sets: Iterable[str] = ()) -> RunConfig:
    """The config of a run of registry experiment `experiment` at scale `scale`, with the
    `--set field=value` overrides `sets` applied (validated by the agent config)."""
    exp, sc = experiments.get_experiment(experiment), experiments.get_scale(scale)
    base = RunConfig(exp, sc, registry.config_for(exp, sc))
    return base.with_overrides(parse_sets(exp.agent, sets))


def as_run_config(config: "RunConfig | Mapping") -> RunConfig:
    """A RunConfig from either form (the drivers accept a run.json "config" as well)."""
    return config if isinstance(config, RunConfig) else RunConfig.from_dict(config)
