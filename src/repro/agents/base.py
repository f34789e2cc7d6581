"""The interface every agent offers to the training driver (docs/interfaces.md)."""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax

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
