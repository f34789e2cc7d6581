"""Action spaces: raw forces and PD-n waypoints (paper Section 4, "Raw Actions" and "PD-n").

An action is (x, y, z, yaw, select) in [-1, 1]^5. `select` is cut into N equal bins to pick
the cube that the first four entries act on; every other cube is unforced.

- raw: the four entries map onto the selected cube's actuator ranges (mid + a * half-span).
- PD-n: the entries are a waypoint (xyz = a * half-span + median of the workspace box, yaw
  a * pi/2) that a PD controller with gravity compensation tracks for n raw control steps.

Which `select` picks the cube differs between the two, as in the authors' env: under raw
control the cube moved at step t is the one chosen by step t-1's select value (their
`CreativeCube.step` reads the stored value before storing the new one); a PD-n decision
acts on the cube of its own select value, and what the env stores (and observes) is the
centre of that cube's bin (`select_bin_centre`), the value their `PDWrapper` steps the raw
env with.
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
_BOX_LO = jnp.array(scene.WORKSPACE_LO)
_BOX_HI = jnp.array(scene.WORKSPACE_HI)


def selected_cube(select: jax.Array, num_cubes: int) -> jax.Array:
    """Index of the cube picked by `select` in [-1, 1]: N equal bins, edges clipped."""
    idx = jnp.floor((jnp.clip(select, -1.0, 1.0) + 1.0) * 0.5 * num_cubes).astype(jnp.int32)
    return jnp.clip(idx, 0, num_cubes - 1)


def select_bin_centre(select: jax.Array, num_cubes: int) -> jax.Array:
    """The centre (2 k + 1) / N - 1 of the bin of cube k that `select` picks, clipped to
    [-1, 1]: the select value the authors' `PDWrapper` passes to the raw env at every
    sub-step of a PD-n decision, so the observation's last entry under PD-n holds it (their
    `get_action`: ((2 k + 1) pi / N - pi) / pi). At select = 1 their bin index is N (past
    the last bin), whose centre 1 + 1 / N is clipped to 1; the cube moved is the last one."""
    k = jnp.floor((jnp.clip(select, -1.0, 1.0) + 1.0) * 0.5 * num_cubes)
    return jnp.clip((2.0 * k + 1.0) / num_cubes - 1.0, -1.0, 1.0).astype(jnp.float32)


def scatter_ctrl(cube_ctrl: jax.Array, idx: jax.Array, num_cubes: int) -> jax.Array:
    """(4,) controls of one cube -> (4 N,) actuator vector, zeros for every other cube."""
    ctrl = jnp.zeros((num_cubes, 4), cube_ctrl.dtype).at[idx].set(cube_ctrl)
    return ctrl.reshape(-1)


def raw_ctrl(action: jax.Array) -> jax.Array:
    """(x, y, z, yaw) in [-1, 1]^4 -> forces and torque in the actuator ranges."""
    a = jnp.clip(action[:4], -1.0, 1.0)
    return 0.5 * (_HI + _LO) + a * 0.5 * (_HI - _LO)


def waypoint(action: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(x, y, z, yaw) in [-1, 1]^4 -> target position (3,) in the workspace box and yaw."""
    a = jnp.clip(action[:4], -1.0, 1.0)
    target = 0.5 * (_BOX_HI + _BOX_LO) + a[:3] * 0.5 * (_BOX_HI - _BOX_LO)
    return target, a[3] * YAW_RANGE


def out_of_box(cube_pos: jax.Array) -> jax.Array:
    """1.0 when some cube centre (N, 3) lies outside the workspace box, else 0.0."""
    inside = jnp.all((cube_pos >= _BOX_LO) & (cube_pos <= _BOX_HI))
    return 1.0 - inside.astype(jnp.float32)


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
