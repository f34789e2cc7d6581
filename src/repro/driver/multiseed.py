"""The device part of a run: the agent's pure functions for one seed, or vmapped over the
seeds of a group, as one `Program` that the host loop (`repro.driver.training.train`) drives the
same way whatever the number of seeds.

A seed's keys are `repro.agents.evaluation.run_keys(PRNGKey(seed))` in both, so seed k of a group
evaluates the episodes `repro train --seed k` does, and its files equal that run's up to
float rounding of batched kernels, timing columns aside. `sps` of a seed is its own
decisions per second of wall time (the program's total is that times the number of seeds).

Scalar integer counters of the state that no seed's randomness can reach (iteration and
gradient-step counts, the replay buffer's size and write index) are kept unbatched when the
agent's functions allow it: a `lax.cond` on such a counter (CRL's "is the buffer full
enough to learn") then stays a branch instead of becoming a select that runs both sides for
every seed.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp

from repro.agents.base import Agent
from repro.agents.evaluation import run_keys


class Program(NamedTuple):
    """What the host loop runs on the device for the seeds of one run."""

    init: Callable[[], object]
    """() -> the training state of every seed."""
    train_chunk: Callable[[object], tuple[object, dict]]
    """state -> (state, chunk metrics): one chunk of every seed (jitted, the state donated)."""
    evaluate: Callable[[object, int], dict]
    """(state, evaluation index) -> reward, success, easy_success of every seed."""
    seed_state: Callable[[object, int], object]
    """(state, i) -> the i-th seed's state (its kept policy is taken from it)."""
    pick: Callable[[dict, int], dict]
    """(metrics of every seed, i) -> the i-th seed's."""


def one_seed_program(agent: Agent, seed: int) -> Program:
    """The agent's own jitted functions for one seed (no vmap: `repro train --seed`)."""
    init_key, eval_root = run_keys(jax.random.PRNGKey(seed))
    train_chunk = agent.train_chunk if hasattr(agent.train_chunk, "lower") else jax.jit(agent.train_chunk)
    evaluate = agent.evaluate if hasattr(agent.evaluate, "lower") else jax.jit(agent.evaluate)
    return Program(init=lambda: agent.init(init_key), train_chunk=train_chunk,
                   evaluate=lambda state, index: evaluate(state, jax.random.fold_in(eval_root, index)),
                   seed_state=lambda state, i: state, pick=lambda tree, i: tree)


def group_program(agent: Agent, seeds: list[int]) -> Program:
    """`init`, `train_chunk` and `evaluate` vmapped over the seeds' keys (`vmapped`)."""
    keys = jnp.stack([jax.random.PRNGKey(s) for s in seeds])
    init_keys, eval_roots = jax.vmap(run_keys)(keys)
    init, train_chunk, evaluate, axes = vmapped(agent, init_keys)

    def evaluate_all(state, index: int):
        return evaluate(state, jax.vmap(lambda root: jax.random.fold_in(root, index))(eval_roots))

    return Program(init=lambda: init(init_keys), train_chunk=train_chunk, evaluate=evaluate_all,
                   seed_state=lambda state, i: seed_slice(state, axes, i),
                   pick=lambda tree, i: {name: value[i] for name, value in tree.items()})


# ---------------------------------------------------------------- vmapping


def _is_none(x) -> bool:
    return x is None


def _seed_axes(init, keys) -> object:
    """Axis tree of the batched state: 0 everywhere, None for the scalar integer leaves
    (candidates for staying unbatched; `vmapped` checks that the agent allows it)."""
    states = jax.eval_shape(jax.vmap(init), keys)

    def axis(leaf):
        return None if leaf.ndim == 1 and jnp.issubdtype(leaf.dtype, jnp.integer) else 0

    return jax.tree.map(axis, states)


def vmapped(agent, keys):
    """(init, train_chunk, evaluate, axes) over seeds; `axes` is the state's axis tree."""
    candidate = _seed_axes(agent.init, keys)

    def build(axes):
        init = jax.jit(jax.vmap(agent.init, out_axes=axes))
        chunk = jax.jit(jax.vmap(agent.train_chunk, in_axes=(axes,), out_axes=(axes, 0)),
                        donate_argnums=0)
        evaluate = jax.jit(jax.vmap(agent.evaluate, in_axes=(axes, 0)))
        return init, chunk, evaluate

    for axes in (candidate, jax.tree.map(lambda _: 0, candidate, is_leaf=_is_none)):
        init, chunk, evaluate = build(axes)
        try:
            shapes = jax.eval_shape(init, keys)
            jax.eval_shape(chunk, shapes)
            jax.eval_shape(evaluate, shapes, keys)
        except ValueError:  # a counter the agent makes seed-dependent: batch everything
            continue
        return init, chunk, evaluate, axes
    raise AssertionError("unreachable: the fully batched program always traces")


def seed_slice(state, axes, index: int):
    """Seed `index`'s state out of the batched one."""
    return jax.tree.map(lambda a, x: x if a is None else x[index], axes, state, is_leaf=_is_none)


