"""Action spaces: raw forces and PD-n waypoints (paper Section 4, "Raw Actions" and "PD-n").

An action is (x, y, z, yaw, select) in [-1, 1]^5. `select` is cut into N equal bins to pick
the cube that the first four entries act on; every other cube is unforced.

- raw: the four entries map onto the selected cube's actuator ranges (mid + a * half-span).
- PD-n: the entries are a waypoint (xyz scaled to the workspace box, yaw to +-pi/2) that a
  PD controller with gravity compensation tracks for n raw control steps.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from repro.stacking import scene

KP_POS, KD_POS = 10.0, 2.0
KP_YAW, KD_YAW = 10.0, 0.5
YAW_RANGE = jnp.pi / 2

_LO = jnp.array([r[0] for r in scene.CTRL_RANGES])
_HI = jnp.array([r[1] for r in scene.CTRL_RANGES])


def selected_cube(select: jax.Array, num_cubes: int) -> jax.Array:
    """Index of the cube picked by `select` in [-1, 1]: N equal bins, edges clipped."""
    idx = jnp.floor((jnp.clip(select, -1.0, 1.0) + 1.0) * 0.5 * num_cubes).astype(jnp.int32)
    return jnp.clip(idx, 0, num_cubes - 1)


def scatter_ctrl(cube_ctrl: jax.Array, idx: jax.Array, num_cubes: int) -> jax.Array:
    """(4,) controls of one cube -> (4 N,) actuator vector, zeros for every other cube."""
    ctrl = jnp.zeros((num_cubes, 4), cube_ctrl.dtype).at[idx].set(cube_ctrl)
    return ctrl.reshape(-1)


def raw_ctrl(action: jax.Array) -> jax.Array:
    """(x, y, z, yaw) in [-1, 1]^4 -> forces and torque in the actuator ranges."""
    a = jnp.clip(action[:4], -1.0, 1.0)
    return 0.5 * (_HI + _LO) + a * 0.5 * (_HI - _LO)


def waypoint(action: jax.Array, num_cubes: int) -> tuple[jax.Array, jax.Array]:
    """(x, y, z, yaw) in [-1, 1]^4 -> target position (3,) in the workspace and yaw."""
    a = jnp.clip(action[:4], -1.0, 1.0)
    lo_z, hi_z = scene.HALF_SIZE, scene.z_max(num_cubes)
    xy = a[:2] * scene.WORKSPACE_XY
    z = lo_z + (a[2] + 1.0) * 0.5 * (hi_z - lo_z)
    return jnp.concatenate([xy, z[None]]), a[3] * YAW_RANGE


def yaw_of(quat: jax.Array) -> jax.Array:
    """Yaw (rotation about world z) of a (w, x, y, z) quaternion."""
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    return jnp.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def wrap_angle(a: jax.Array) -> jax.Array:
    return jnp.mod(a + jnp.pi, 2 * jnp.pi) - jnp.pi


def pd_ctrl(
    target_pos: jax.Array,
    target_yaw: jax.Array,
    pos: jax.Array,
    lin_vel: jax.Array,
    quat: jax.Array,
    yaw_rate: jax.Array,
) -> jax.Array:
    """PD forces (x, y, z) with gravity compensation m g on z, and PD yaw torque; clipped."""
    force = KP_POS * (target_pos - pos) - KD_POS * lin_vel
    force = force.at[2].add(scene.CUBE_MASS * scene.GRAVITY)
    torque = KP_YAW * wrap_angle(target_yaw - yaw_of(quat)) - KD_YAW * yaw_rate
    return jnp.clip(jnp.concatenate([force, torque[None]]), _LO, _HI)
