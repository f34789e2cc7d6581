"""The agent table is the one dispatch point: every agent name the experiment registry
allows has a spec, and config/schema.yaml's enums equal the registry's names."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from repro import contracts
from repro.registry import experiments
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


def test_schema_registry_block_is_generated(tmp_path):
    """config/schema.yaml's scales, seed bound and figures are `python -m repro.docgen.config_schema`'s
    output; a schema that lists a figure the registry lacks (or lacks one it has) fails."""
    check = [sys.executable, "-m", "repro.docgen.config_schema", "--check"]
    done = subprocess.run(check + [str(SCHEMA)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    stale = tmp_path / "schema.yaml"
    stale.write_text(SCHEMA.read_text().replace(", cpu_trends", ""))
    done = subprocess.run(check + [str(stale)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 1 and "--write" in done.stderr, done.stderr
    assert subprocess.run([sys.executable, "-m", "repro.docgen.config_schema", "--write", str(stale)],
                          capture_output=True, timeout=120).returncode == 0
    assert stale.read_text() == SCHEMA.read_text()


def test_a_run_holds_its_peak_within_the_tolerance_and_not_beyond():
    from repro.registry.experiments import PEAK_TOLERANCE, holds_peak

    assert PEAK_TOLERANCE == 0.2  # issue 31: within 20% of the peak
    assert holds_peak(100.0, 100.0) and holds_peak(80.0, 100.0) and holds_peak(240.0, 297.0)
    assert not holds_peak(79.9, 100.0) and not holds_peak(0.29, 1.0)
