"""The interface every agent offers to the training driver (docs/interfaces.md)."""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax

from repro.agents import evaluation
from repro import stacking

TrainState = Any


class Agent(NamedTuple):
    """A trainable agent as pure functions; the driver owns the host loop and all I/O."""

    init: Callable[[jax.Array], TrainState]
    """key -> initial training state (pure; jit- and vmap-able)."""
    train_chunk: Callable[[TrainState], tuple[TrainState, dict]]
    """state -> (state, chunk metrics): the iterations between two evaluations, jitted."""
    evaluate: Callable[[TrainState, jax.Array], dict]
    """(state, key) -> reward, success, easy_success of the deterministic policy, jitted."""
    steps_per_chunk: int
    """Agent decisions per chunk (the paper's env_steps unit)."""
    raw_steps_per_chunk: int
    """Raw 0.02 s control steps per chunk (a PD-5 decision counts five)."""
    num_chunks: int
    """Chunks per run; one evaluation before training and one after every chunk."""


def task_env(cfg, env=None):
    """`env` when given (tests pass a stand-in), else the plain stacking env of cfg's task
    (`cfg.task`, a repro.task.Task), cached."""
    if env is not None:
        return env
    return stacking.env_for_task(cfg.task)


def training_envs(cfg, env) -> tuple[Callable, Callable]:
    """(reset, step) of the rollout environments, vmapped over `cfg.num_envs` keys / states:
    `env` wrapped in repro.stacking.AutoReset with the `auto_reset` mode of cfg's task."""
    train_env = stacking.AutoReset(env, mode=cfg.task.auto_reset)
    return jax.vmap(train_env.reset), jax.vmap(train_env.step)


def jitted_agent(cfg, env, init: Callable[[jax.Array], TrainState],
                 train_chunk: Callable[[TrainState], tuple[TrainState, dict]],
                 act: Callable[[dict, jax.Array, jax.Array], jax.Array],
                 policy_params: Callable[[TrainState], dict]) -> Agent:
    """The Agent of pure `init` and `train_chunk` functions: both jitted (the chunk donates
    its state, so buffers update in place) and an `evaluate` that runs the deterministic
    policy act(policy_params(state), obs, goal) for `cfg.eval_episodes` episodes of the plain
    `env` (repro.agents.evaluation). The chunk sizes come from cfg's `iterations_per_chunk`,
    `steps_per_iteration` and `num_chunks`."""

    def evaluate(state: TrainState, key: jax.Array) -> dict:
        params = policy_params(state)
        return evaluation.evaluate(env, lambda obs, goal: act(params, obs, goal), key,
                                   cfg.eval_episodes)

    steps_per_chunk = cfg.iterations_per_chunk * cfg.steps_per_iteration
    return Agent(
        init=jax.jit(init),
        train_chunk=jax.jit(train_chunk, donate_argnums=0),
        evaluate=jax.jit(evaluate),
        steps_per_chunk=steps_per_chunk,
        raw_steps_per_chunk=steps_per_chunk * env.raw_steps_per_decision,
        num_chunks=cfg.num_chunks,
    )
