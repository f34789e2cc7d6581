"""The agent table: one `AgentSpec` per agent name (`Experiment.agent`).

Every caller that turns an agent name into a config or an agent (the training driver,
`repro.registry.config.resolve`, the policy loader and the benchmarks) looks the name up
here, so adding an agent is one module plus one entry in `AGENTS` (docs/extending.md).
Importing this module imports JAX (the agents' train modules); `repro.registry.experiments` never
imports it, so the experiment registry stays importable without JAX (it validates agent
names against the JAX-free `repro.contracts.AGENTS`, which a test keeps equal to `AGENTS`).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType
from typing import Callable

from repro.agents.crl import config as crl_config
from repro.agents.crl import train as crl_train
from repro.agents.ppo import config as ppo_config
from repro.agents.ppo import train as ppo_train


@dataclass(frozen=True)
class AgentSpec:
    """How one agent is configured and built."""

    name: str
    config_class: type
    """The agent's frozen config dataclass (recorded in run.json)."""
    config_for: Callable
    """config_for(experiment, scale) -> config_class instance."""
    make_agent: Callable
    """make_agent(cfg, env=None) -> repro.agents.base.Agent."""
    module: ModuleType
    """The train module; the policy loader uses its `make_policy` and `policy_params`."""


AGENTS: dict[str, AgentSpec] = {
    spec.name: spec
    for spec in (
        AgentSpec("ppo", ppo_config.PPOConfig, ppo_config.config_for, ppo_train.make_agent, ppo_train),
        AgentSpec("crl", crl_config.CRLConfig, crl_config.config_for, crl_train.make_agent, crl_train),
    )
}


def get(name: str) -> AgentSpec:
    """The spec of agent `name`; a ValueError names the allowed agents."""
    try:
        return AGENTS[name]
    except KeyError:
        raise ValueError(f"unknown agent {name!r}; allowed: {', '.join(AGENTS)}") from None


def config_for(experiment, scale):
    """The agent's frozen config for `experiment` (repro.registry.experiments.Experiment) at `scale`."""
    return get(experiment.agent).config_for(experiment, scale)


def make_agent(cfg, env=None):
    """The agent of a config dataclass, found by its class in the table."""
    for spec in AGENTS.values():
        if type(cfg) is spec.config_class:
            return spec.make_agent(cfg) if env is None else spec.make_agent(cfg, env)
    raise TypeError(f"no registered agent has config class {type(cfg).__name__}; "
                    f"registered: {', '.join(s.config_class.__name__ for s in AGENTS.values())}")
