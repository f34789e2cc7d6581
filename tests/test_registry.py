"""The agent table is the one dispatch point: every agent name the experiment registry
allows has a spec, and config/schema.yaml's enums equal the registry's names."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from repro import contracts, experiments
from repro.agents import registry

SCHEMA = Path(__file__).resolve().parents[1] / "config" / "schema.yaml"


def test_every_allowed_agent_has_a_spec():
    """The agent table (the implementations, JAX) and the JAX-free names the experiment
    registry, the CLI and the Snakefile check against are written apart: they must agree."""
    assert tuple(registry.AGENTS) == contracts.AGENTS


def test_config_for_dispatches_on_the_experiment_agent():
    sc = experiments.SCALES["smoke"]
    for exp in experiments.EXPERIMENTS.values():
        cfg = registry.config_for(exp, sc)
        assert type(cfg) is registry.get(exp.agent).config_class, exp.name


def test_unknown_agent_names_the_allowed_ones():
    with pytest.raises(ValueError, match="allowed: ppo, crl"):
        registry.get("sac")


def test_schema_enums_equal_the_registry():
    props = yaml.safe_load(SCHEMA.read_text())["properties"]
    assert props["scale"]["enum"] == list(experiments.SCALES)
    assert props["figures"]["items"]["enum"] == list(experiments.ALL_FIGURES)
