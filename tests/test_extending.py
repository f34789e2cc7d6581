"""The worked examples of docs/extending.md, run in CI:

- a "random" agent (one module's worth of code plus one table entry, registered only here)
  resolves through `repro.registry.config.resolve` like the paper's agents, accepts `--set`
  overrides of its own field, builds through the agent table and runs one chunk on the
  1-cube env at smoke scale;
- a "pyramid" goal shape (one function plus one `GOALS` entry) builds an env whose goal is
  the pyramid and whose success is measured against it.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from repro.registry import config as run_config
from repro.registry.config import Range
from repro import contracts, stacking
from repro.registry import experiments
from repro import task as task_module
from repro.agents import registry
from repro.agents.base import Agent, task_env
from repro.agents.agent_config import AgentConfig, task_fields
from repro.stacking import goals


# ---- the agent module (docs/extending.md, "An agent", step 1) ------------------------
@dataclass(frozen=True)
class RandomConfig(AgentConfig):
    num_envs: int = 2
    unroll_length: int = 3
    action_scale: float = 1.0
    """Half-width of the uniform actions (the agent's one hyperparameter)."""
    field_ranges: ClassVar[dict] = {"action_scale": Range(low=0.0, high=1.0)}
    """The allowed values of the agent's own fields, checked at the door like RANGES."""


def config_for(exp, scale) -> RandomConfig:
    base = RandomConfig()
    return dataclasses.replace(base, **task_fields(exp, scale, base))


def make_agent(cfg: RandomConfig, env=None) -> Agent:
    env = task_env(cfg, env)

    def init(key):
        keys = jax.random.split(key, cfg.num_envs + 1)
        return keys[0], jax.vmap(env.reset)(keys[1:])

    @jax.jit
    def train_chunk(state):
        def step(carry, _):
            key, env_state = carry
            key, k = jax.random.split(key)
            action = cfg.action_scale * jax.random.uniform(
                k, (cfg.num_envs, env.action_size), minval=-1, maxval=1)
            env_state = jax.vmap(env.step)(env_state, action)
            return (key, env_state), env_state.reward

        state, rewards = jax.lax.scan(step, state, None, length=cfg.unroll_length)
        return state, {"train_reward": jnp.mean(rewards)}

    steps = cfg.num_envs * cfg.unroll_length
    return Agent(init=init, train_chunk=train_chunk, evaluate=lambda state, key: {},
                 steps_per_chunk=steps, raw_steps_per_chunk=steps * env.raw_steps_per_decision,
                 num_chunks=cfg.num_chunks)


# ---- the table entry (step 2) -----------------------------------------------------------
RANDOM = registry.AgentSpec("random", RandomConfig, config_for, make_agent, module=None)


@pytest.fixture
def random_agent(monkeypatch):
    """The entry and the name, for this test only (step 2 and the JAX-free name list)."""
    monkeypatch.setitem(registry.AGENTS, "random", RANDOM)
    monkeypatch.setattr(contracts, "AGENTS", (*contracts.AGENTS, "random"))
    exp = experiments.experiment(name="random_1c_pd5", agent="random", num_cubes=1)  # step 3
    monkeypatch.setitem(experiments.EXPERIMENTS, exp.name, exp)
    return exp


def test_random_agent_resolves_builds_and_runs_one_chunk(random_agent):
    cfg = run_config.resolve("random_1c_pd5", "smoke", ["action_scale=0.5"])
    assert type(cfg.agent) is RandomConfig and cfg.agent.action_scale == 0.5
    assert (cfg.agent.task.num_cubes, cfg.agent.task.episode_steps, cfg.agent.width) == (1, 60, 32)  # smoke
    assert run_config.RunConfig.from_dict(cfg.to_dict()) == cfg
    agent = registry.make_agent(cfg.agent)  # found by its config class
    state = agent.init(jax.random.PRNGKey(0))
    (_, env_state), metrics = agent.train_chunk(state)
    assert env_state.obs.shape == (2, 14)  # 13 N + 1 for one cube
    assert np.all(np.asarray(env_state.info["steps"]) == 3)
    assert np.isfinite(float(metrics["train_reward"]))
    assert agent.raw_steps_per_chunk == 5 * agent.steps_per_chunk == 30


def test_an_unregistered_agent_name_is_refused_naming_the_allowed():
    with pytest.raises(ValueError, match="unknown agent 'random'; allowed"):
        registry.get("random")
    with pytest.raises(TypeError, match="registered: PPOConfig, CRLConfig"):
        registry.make_agent(RandomConfig())


# ---- an environment variant: a goal shape (docs/extending.md, "An environment variant") ---
def pyramid(num_cubes: int) -> np.ndarray:
    """3 cubes: two side by side on the floor, one on top between them."""
    if num_cubes != 3:
        raise ValueError(f"the pyramid goal is defined for 3 cubes, not {num_cubes}")
    c, h = goals.CUBE, goals.HALF_SIZE
    return np.array([[0.0, -c / 2, h], [0.0, c / 2, h], [0.0, 0.0, h + c]], np.float32)


def test_a_new_goal_shape_is_one_function_and_one_entry(monkeypatch):
    with pytest.raises(ValueError, match="unknown goal 'pyramid'; allowed: tower"):
        stacking.make(3, goal="pyramid")
    monkeypatch.setitem(goals.GOALS, "pyramid", pyramid)
    env = stacking.make(3, goal="pyramid")
    assert isinstance(env, stacking.Env)
    state = env.reset(jax.random.PRNGKey(3))
    slots = np.asarray(state.goal).reshape(3, 3)
    base = slots[2, :2]
    np.testing.assert_allclose(slots - np.array([*base, 0.0]), pyramid(3), atol=1e-7)
    assert 0.22 <= base[0] <= 0.32 and -0.1 <= base[1] <= 0.1
    # Cubes placed on the pyramid's slots (in any order) succeed; the start row does not.
    assert float(state.metrics["success"]) == 0.0
    qpos = np.asarray(state.data.qpos).reshape(3, 7).copy()
    qpos[:, :3] = slots[[2, 0, 1]]
    done = env.state_from(jnp.asarray(qpos.reshape(-1)), jnp.zeros(18), state.goal, 0.0)
    assert float(done.metrics["success"]) == 1.0
    # An experiment selects it by name; the agents pass it on to the env they build.
    exp = experiments.experiment(name="crl_3c_pyramid", agent="crl", num_cubes=3, goal="pyramid")
    cfg = registry.config_for(exp, experiments.SCALES["smoke"])
    assert cfg.task.goal == "pyramid" and task_env(cfg).goal == "pyramid"


NEW_SETTING = """
import json
from repro.registry import config, experiments
from repro import stacking
from repro.registry.config import RANGES, Range
RANGES["gravity_scale"] = Range(0.0, 10.0, open_low=True)  # its --set range (step 2)
exp = experiments.experiment(name="crl_1c_light", agent="crl", num_cubes=1, gravity_scale=0.5)
experiments.EXPERIMENTS[exp.name] = exp
cfg = config.resolve(exp.name, "smoke")
assert cfg.agent.task.gravity_scale == 0.5 and cfg.to_dict()["agent"]["task"]["gravity_scale"] == 0.5
assert config.RunConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
tweaked = config.resolve(exp.name, "smoke", ["gravity_scale=0.25"])
assert tweaked.agent.task.gravity_scale == 0.25 and tweaked.overrides == (("gravity_scale", 0.25),)
try:
    config.resolve(exp.name, "smoke", ["gravity_scale=0"])
    raise SystemExit("gravity_scale=0 was accepted")
except ValueError as err:
    assert "gravity_scale=0.0 must be" in str(err), err
assert stacking.make(cfg.agent.task).task.gravity_scale == 0.5  # the env holds it, to use
assert stacking.make(1, gravity_scale=2.0).task.gravity_scale == 2.0
print("ok")
"""


def test_a_new_env_setting_is_one_task_field(tmp_path):
    """docs/extending.md, "An env setting": a field added to repro.task.Task (in a copy of
    the package, task.py edited and nothing else) reaches the experiment, the agent's
    config, `--set`, run.json's config and the env."""
    package = tmp_path / "repro"
    shutil.copytree(Path(task_module.__file__).parent, package,
                    ignore=shutil.ignore_patterns("__pycache__"))
    source = (package / "task.py").read_text()
    anchor = '    backend: Backend = "mjx"\n'
    assert anchor in source
    (package / "task.py").write_text(source.replace(
        anchor, anchor + '    gravity_scale: float = 1.0\n    """A new setting."""\n'))
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    done = subprocess.run([sys.executable, "-c", NEW_SETTING], env=env, capture_output=True,
                          text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0 and done.stdout.strip().endswith("ok"), done.stderr[-3000:]
