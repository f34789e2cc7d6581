"""Every registered experiment's agent builds and traces at the smoke scale.

`jax.eval_shape` traces init and train_chunk without compiling them. Tracing the MJX step of
every experiment would cost minutes on a 2-core machine, so each experiment's agent (its own
config: towers, batch, buffer, resets) is traced against a stand-in env of the real task's
sizes, and one experiment per agent is traced against the real MJX env.
"""

from __future__ import annotations

import jax
import pytest

from repro.registry import experiments
from repro import stacking
from repro.agents import registry
from standins import CubeStandIn

SMOKE = experiments.SCALES["smoke"]


def _trace(agent):
    """Trace init and one train_chunk: the chunk keeps the state's structure, shapes and
    dtypes (so chunks chain), and its metrics are scalars."""
    state = jax.eval_shape(agent.init, jax.random.PRNGKey(0))
    new_state, metrics = jax.eval_shape(agent.train_chunk, state)
    assert jax.tree.structure(new_state) == jax.tree.structure(state)
    for a, b in zip(jax.tree.leaves(new_state), jax.tree.leaves(state)):
        assert (a.shape, a.dtype) == (b.shape, b.dtype)
    assert metrics and all(m.shape == () for m in metrics.values())
    return state, metrics


def _real_env(cfg):
    return stacking.env_for_task(cfg.task)


@pytest.mark.parametrize("name", sorted(experiments.EXPERIMENTS))
def test_every_experiment_agent_traces(name):
    exp = experiments.EXPERIMENTS[name]
    cfg = registry.config_for(exp, SMOKE)
    spec = registry.get(exp.agent)
    assert type(cfg) is spec.config_class
    _trace(spec.make_agent(cfg, CubeStandIn.sized_like(_real_env(cfg))))


@pytest.mark.parametrize("name", ["ppo_1c_pd5", "crl_1c_pd5"])
def test_agent_traces_on_the_real_env(name):
    exp = experiments.EXPERIMENTS[name]
    _trace(registry.get(exp.agent).make_agent(registry.config_for(exp, SMOKE)))
