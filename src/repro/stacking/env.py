"""The MJX block-stacking environment (paper Section 3; contract in DESIGN.md).

`StackingEnv.reset(key)` places N cubes at random non-overlapping floor positions and draws
a goal tower; `step(state, action)` applies one agent decision (one raw control step, or n
of them under PD-n, rewards summed). Both are pure, jit- and vmap-able; `AutoReset` wraps
an env for batched training.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
from flax import struct
from mujoco import mjx

from repro.stacking import control, matching, scene

CONTROLS = ("raw", "pd")
BACKENDS = ("mjx", "host")
SUBSTEPS = round(scene.CONTROL_DT / scene.SIM_DT)  # physics steps per raw control step
GRID_CELL = 0.08  # m; reset cells: two cubes in different cells never touch


@struct.dataclass
class State:
    data: mjx.Data
    obs: jax.Array
    goal: jax.Array
    reward: jax.Array
    done: jax.Array
    metrics: dict[str, jax.Array]
    info: dict[str, Any]


def episode_raw_steps(num_cubes: int) -> int:
    """Raw control steps per episode: 100 + 50 N."""
    return 100 + 50 * num_cubes


class StackingEnv:
    """N cubes moved directly by the agent; the goal is an N-cube vertical tower."""

    action_size = 5

    def __init__(
        self,
        num_cubes: int,
        control: str = "pd",
        pd_steps: int = 5,
        episode_steps: int | None = None,
        solver: scene.SolverOptions = scene.SolverOptions(),
    ):
        scene.check_num_cubes(num_cubes)
        if control not in CONTROLS:
            raise ValueError(f"unknown control {control!r}; allowed: {CONTROLS}")
        if not isinstance(pd_steps, int) or pd_steps < 1:
            raise ValueError(f"pd_steps must be an integer >= 1, got {pd_steps!r}")
        if episode_steps is not None and (not isinstance(episode_steps, int) or episode_steps < 1):
            raise ValueError(f"episode_steps must be a positive integer or None, got {episode_steps!r}")
        self.num_cubes = num_cubes
        self.control = control
        self.pd_steps = pd_steps if control == "pd" else 1
        self.solver = solver
        self.episode_raw_steps = episode_steps or episode_raw_steps(num_cubes)
        self.episode_length = math.ceil(self.episode_raw_steps / self.raw_steps_per_decision)
        self.mj_model = scene.build_model(num_cubes, solver)
        self.mjx_model = mjx.put_model(self.mj_model)
        self._template = mjx.make_data(self.mj_model)

    # sizes -----------------------------------------------------------------------------
    @property
    def raw_steps_per_decision(self) -> int:
        return self.pd_steps if self.control == "pd" else 1

    @property
    def observation_size(self) -> int:
        return 13 * self.num_cubes + 1

    @property
    def goal_size(self) -> int:
        return 3 * self.num_cubes

    def achieved_goal(self, obs: jax.Array) -> jax.Array:
        """The goal-space coordinates of an observation: the cube positions (3 N)."""
        return obs[..., : 3 * self.num_cubes]

    # reset -----------------------------------------------------------------------------
    def initial_positions(self, key: jax.Array) -> jax.Array:
        """(N, 3) random floor positions, one per grid cell, so no two cubes overlap."""
        k_cell, k_jit = jax.random.split(key)
        cells_per_side = int(2 * scene.WORKSPACE_XY // GRID_CELL)
        cells = jax.random.permutation(k_cell, cells_per_side**2)[: self.num_cubes]
        ij = jnp.stack([cells // cells_per_side, cells % cells_per_side], axis=-1)
        # Jitter keeps centres >= GRID_CELL - 2 * 0.01 = 6 cm apart (> 4 cm * sqrt 2).
        jitter = jax.random.uniform(k_jit, (self.num_cubes, 2), minval=-0.01, maxval=0.01)
        origin = -cells_per_side * GRID_CELL / 2 + GRID_CELL / 2
        xy = origin + ij * GRID_CELL + jitter
        z = jnp.full((self.num_cubes, 1), scene.HALF_SIZE)
        return jnp.concatenate([xy, z], axis=-1)

    def goal_tower(self, key: jax.Array) -> jax.Array:
        """(N, 3) tower slots: a random base (x, y), heights 0.02, 0.06, 0.10, ... m."""
        margin = scene.WORKSPACE_XY - 2 * scene.HALF_SIZE
        base = jax.random.uniform(key, (2,), minval=-margin, maxval=margin)
        z = scene.HALF_SIZE + 2 * scene.HALF_SIZE * jnp.arange(self.num_cubes)
        return jnp.concatenate([jnp.broadcast_to(base, (self.num_cubes, 2)), z[:, None]], axis=-1)

    def reset(self, key: jax.Array) -> State:
        k_pos, k_yaw, k_goal = jax.random.split(key, 3)
        n = self.num_cubes
        pos = self.initial_positions(k_pos)
        yaw = jax.random.uniform(k_yaw, (n,), minval=-jnp.pi, maxval=jnp.pi)
        quat = jnp.stack(
            [jnp.cos(yaw / 2), jnp.zeros(n), jnp.zeros(n), jnp.sin(yaw / 2)], axis=-1
        )
        qpos = jnp.concatenate([pos, quat], axis=-1).reshape(-1)
        # No mjx.forward here: every mjx.step recomputes kinematics, contacts and constraints
        # from qpos and qvel, and the env reads only those. Training loops reset thousands
        # of environments per decision (jnp.where keeps the finished ones), so a forward
        # pass here would cost a physics step per environment per decision.
        data = self._template.replace(qpos=qpos, qvel=jnp.zeros(6 * n), ctrl=jnp.zeros(4 * n))
        goal = self.goal_tower(k_goal).reshape(-1)
        metrics = self._metrics(data, goal)
        zero = jnp.zeros(())
        info = {"steps": jnp.zeros((), jnp.int32), "truncation": zero, "nonfinite": zero,
                "selected": jnp.zeros((), jnp.int32)}
        return State(data=data, obs=self._obs(data, info["selected"]), goal=goal,
                     reward=zero, done=zero, metrics=metrics, info=info)

    # step ------------------------------------------------------------------------------
    def _physics(self, data: mjx.Data, ctrl: jax.Array) -> mjx.Data:
        """One raw control step: `ctrl` held for SUBSTEPS physics steps."""
        data = data.replace(ctrl=ctrl)

        def substep(d, _):
            return mjx.step(self.mjx_model, d), None

        data, _ = jax.lax.scan(substep, data, None, length=SUBSTEPS)
        return data

    def cube_pos(self, data: mjx.Data) -> jax.Array:
        return data.qpos.reshape(self.num_cubes, 7)[:, :3]

    def _distances(self, data: mjx.Data, goal: jax.Array) -> jax.Array:
        return matching.matched_distances(self.cube_pos(data), goal.reshape(self.num_cubes, 3))

    def _metrics(self, data: mjx.Data, goal: jax.Array) -> dict:
        return matching.success_metrics(self._distances(data, goal))

    def step(self, state: State, action: jax.Array) -> State:
        n = self.num_cubes
        idx = control.selected_cube(action[4], n)
        data = state.data

        if self.control == "raw":
            ctrl = control.scatter_ctrl(control.raw_ctrl(action), idx, n)
            data = self._physics(data, ctrl)
            reward = matching.dense_reward(self._distances(data, state.goal))
        else:
            target_pos, target_yaw = control.waypoint(action, n)

            def pd_step(d, _):
                q = d.qpos.reshape(n, 7)[idx]
                v = d.qvel.reshape(n, 6)[idx]
                cube = control.pd_ctrl(target_pos, target_yaw, q[:3], v[:3], q[3:], v[5])
                d = self._physics(d, control.scatter_ctrl(cube, idx, n))
                return d, matching.dense_reward(self._distances(d, state.goal))

            data, rewards = jax.lax.scan(pd_step, data, None, length=self.pd_steps)
            reward = jnp.sum(rewards)

        finite = jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel))
        # A non-finite state ends the episode and is flagged; the last finite state is kept
        # so that NaNs never reach the agent.
        data = jax.tree.map(lambda new, old: jnp.where(finite, new, old), data, state.data)
        reward = jnp.where(finite, reward, 0.0)
        steps = state.info["steps"] + 1
        truncation = (steps >= self.episode_length).astype(jnp.float32)
        nonfinite = 1.0 - finite.astype(jnp.float32)
        done = jnp.maximum(truncation, nonfinite)
        info = {**state.info, "steps": steps, "truncation": truncation * (1.0 - nonfinite),
                "nonfinite": nonfinite, "selected": idx}
        return state.replace(data=data, obs=self._obs(data, idx), reward=reward, done=done,
                             metrics=self._metrics(data, state.goal), info=info)

    # observation -----------------------------------------------------------------------
    def _obs(self, data: mjx.Data, selected: jax.Array) -> jax.Array:
        """positions 3N, quaternions 4N, linear velocities 3N, angular velocities 3N, selector."""
        n = self.num_cubes
        q = data.qpos.reshape(n, 7)
        v = data.qvel.reshape(n, 6)
        sel = (selected.astype(jnp.float32) + 0.5) / n * 2.0 - 1.0
        return jnp.concatenate(
            [q[:, :3].reshape(-1), q[:, 3:].reshape(-1), v[:, :3].reshape(-1),
             v[:, 3:].reshape(-1), sel[None]]
        )


class AutoReset:
    """Resets finished environments inside `step`, so thousands can run under one vmap.

    After a done step, `obs`, `goal` and `data` belong to the next episode, while `reward`,
    `done` and `metrics` describe the step that finished. `info["episode"]` counts episodes
    per environment (the trajectory id of CRL's buffer); `info["rng"]` drives the resets.
    """

    def __init__(self, env: StackingEnv):
        self.env = env

    def __getattr__(self, name):
        return getattr(self.env, name)

    def reset(self, key: jax.Array) -> State:
        k_reset, k_next = jax.random.split(key)
        state = self.env.reset(k_reset)
        info = {**state.info, "rng": k_next, "episode": jnp.zeros((), jnp.int32)}
        return state.replace(info=info)

    def step(self, state: State, action: jax.Array) -> State:
        state = self.env.step(state, action)
        k_reset, k_next = jax.random.split(state.info["rng"])
        fresh = self.env.reset(k_reset)
        done = state.done > 0
        pick = lambda a, b: jnp.where(done, a, b)  # noqa: E731
        info = {**state.info, "rng": k_next,
                "episode": state.info["episode"] + done.astype(jnp.int32),
                "steps": pick(fresh.info["steps"], state.info["steps"]),
                "selected": pick(fresh.info["selected"], state.info["selected"])}
        return state.replace(
            data=jax.tree.map(pick, fresh.data, state.data),
            obs=pick(fresh.obs, state.obs),
            goal=pick(fresh.goal, state.goal),
            info=info,
        )


@functools.lru_cache(maxsize=16)
def env_for_task(num_cubes: int, control: str, pd_steps: int, episode_steps: int | None) -> StackingEnv:
    """The plain MJX env of an agent config's task, cached (building the model takes a second)."""
    overrides = {} if episode_steps is None else {"episode_steps": episode_steps}
    return make(num_cubes, control=control, pd_steps=pd_steps, **overrides)


def make(num_cubes: int, control: str = "pd", pd_steps: int = 5, **overrides) -> StackingEnv:
    """The stacking env of DESIGN.md: `control` is "raw" or "pd"; `pd_steps` is n of PD-n.

    overrides: `episode_steps` (raw steps per episode; default 100 + 50 N), `solver`
    (`scene.SolverOptions`) and `backend` ("mjx", or "host": native MuJoCo on the CPU
    through a host callback, for the Figure 2 comparison only).
    """
    allowed = {"episode_steps", "solver", "backend"}
    unknown = set(overrides) - allowed
    if unknown:
        raise ValueError(f"unknown option(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
    backend = overrides.pop("backend", "mjx")
    if backend == "mjx":
        return StackingEnv(num_cubes, control=control, pd_steps=pd_steps, **overrides)
    if backend == "host":
        from repro.stacking.host import HostStackingEnv

        return HostStackingEnv(num_cubes, control=control, pd_steps=pd_steps, **overrides)
    raise ValueError(f"unknown backend {backend!r}; allowed: {BACKENDS}")
