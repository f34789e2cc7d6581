"""The host-stepped backend (native MuJoCo through a host callback) agrees with MJX."""

import jax
import numpy as np
import pytest

from repro import stacking

# Same model, same actions: the backends differ in precision (MJX float32, MuJoCo float64),
# in solver warm-start and line search details. Over 1 s of PD-5 control (10 decisions,
# 200 physics steps) with 3 cubes they stay within 5 mm: an eighth of a cube, and under a
# quarter of the 2 cm success threshold. A wrong substep count, control mapping or state
# layout moves cubes by centimetres within one decision.
TOLERANCE_M = 0.005


def _rollout(env, keys, actions):
    step = jax.jit(jax.vmap(env.step))
    state = jax.jit(jax.vmap(env.reset))(keys)
    out = []
    for a in actions:
        state = step(state, a)
        out.append(np.asarray(env.achieved_goal(state.obs)))
    return np.stack(out)


@pytest.mark.slow
def test_host_backend_agrees_with_mjx():
    keys = jax.random.split(jax.random.PRNGKey(0), 8)
    actions = jax.random.uniform(jax.random.PRNGKey(1), (10, 8, 5), minval=-1, maxval=1)
    mjx_pos = _rollout(stacking.make(3, "pd", 5), keys, actions)
    host_pos = _rollout(stacking.make(3, "pd", 5, backend="host"), keys, actions)
    moved = np.abs(mjx_pos[-1] - mjx_pos[0]).max()
    assert moved > 0.02  # the rollout really moves cubes, so agreement means something
    assert np.abs(mjx_pos - host_pos).max() < TOLERANCE_M


def test_unknown_backend():
    with pytest.raises(ValueError, match="unknown backend 'warp'; allowed: mjx, mjx_warp, host"):
        stacking.make(2, backend="warp")
