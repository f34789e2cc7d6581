"""Host-stepped backend: the same scene stepped by native MuJoCo on the CPU.

This reproduces the architecture of the original BuilderBench (paper Section 3): the
training loop runs in JAX, but every raw control step leaves the device through a host
callback, runs `mujoco.rollout` on CPU threads, and comes back. It exists for the speed
comparison of Figure 2 (`backend="host"`); everything but the physics (reset, PD control,
matching, reward) is shared with the MJX env, so the two differ only in where physics runs.
"""

from __future__ import annotations

import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import rollout

from repro.stacking.env import SUBSTEPS, StackingEnv

_STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


class HostPhysics:
    """Batched raw control steps on the CPU: (qpos, qvel, ctrl) -> (qpos, qvel)."""

    def __init__(self, mj_model: mujoco.MjModel, num_threads: int | None = None):
        self.model = mj_model
        self.num_threads = num_threads or os.cpu_count() or 1
        self.datas = [mujoco.MjData(mj_model) for _ in range(self.num_threads)]
        self.nq, self.nv, self.nu = mj_model.nq, mj_model.nv, mj_model.nu
        self.template = np.empty(mujoco.mj_stateSize(mj_model, _STATE_SPEC))
        mujoco.mj_getState(mj_model, self.datas[0], self.template, _STATE_SPEC)
        # Layout of a full-physics state: time, qpos, qvel, ...
        self._qpos = slice(1, 1 + self.nq)
        self._qvel = slice(1 + self.nq, 1 + self.nq + self.nv)

    def __call__(self, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray):
        batch_shape = qpos.shape[:-1]
        qpos = np.asarray(qpos, np.float64).reshape(-1, self.nq)
        qvel = np.asarray(qvel, np.float64).reshape(-1, self.nv)
        ctrl = np.asarray(ctrl, np.float64).reshape(-1, self.nu)
        init = np.repeat(self.template[None], qpos.shape[0], axis=0)
        init[:, self._qpos] = qpos
        init[:, self._qvel] = qvel
        control = np.repeat(ctrl[:, None, :], SUBSTEPS, axis=1)
        state, _ = rollout.rollout(self.model, self.datas, init, control, persistent_pool=True)
        last = state[:, -1]
        return (
            last[:, self._qpos].astype(np.float32).reshape(*batch_shape, self.nq),
            last[:, self._qvel].astype(np.float32).reshape(*batch_shape, self.nv),
        )


class HostStackingEnv(StackingEnv):
    """`StackingEnv` whose physics runs on the host through `jax.pure_callback`."""

    def __init__(self, *args, num_threads: int | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.host = HostPhysics(self.mj_model, num_threads)

    def _physics(self, data, ctrl):
        shapes = (
            jax.ShapeDtypeStruct(data.qpos.shape, jnp.float32),
            jax.ShapeDtypeStruct(data.qvel.shape, jnp.float32),
        )
        # broadcast_all: a vmapped call becomes one callback over the whole batch.
        qpos, qvel = jax.pure_callback(
            self.host, shapes, data.qpos, data.qvel, ctrl, vmap_method="broadcast_all"
        )
        return data.replace(qpos=qpos, qvel=qvel, ctrl=ctrl)
