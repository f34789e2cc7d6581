"""The MJX block-stacking environment (paper Section 3; the authors' task, docs/reference.md).

`StackingEnv.reset(key)` places N cubes in the authors' start row and draws a goal tower;
`step(state, action)` applies one agent decision (one raw control step, or n of them under
PD-n, rewards summed). Both are pure, jit- and vmap-able. `AutoReset` wraps an env for
batched training: by default a finished environment restarts from its own first state
(same cubes, same goal), as the authors' `AutoResetWrapper` does, and the agents hard-reset
every environment at fixed intervals.
"""

from __future__ import annotations

import math
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct
from mujoco import mjx

from repro.contracts import AUTO_RESETS
from repro.stacking import control, goals, matching, scene
from repro.task import Task

SUBSTEPS = round(scene.CONTROL_DT / scene.SIM_DT)  # physics steps per raw control step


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
    """N cubes moved directly by the agent; the goal is an N-cube vertical tower (or another
    shape of `repro.stacking.goals`, the task's `goal`). Built from a `repro.task.Task`
    (`self.task`; its settings are also attributes: num_cubes, control, pd_steps (1 under
    raw control), goal, early_termination) and the solver's options.

    `state.info`: `steps` (decisions in this episode), `select` (the clipped select value of
    the last action, under PD-n the centre of the chosen cube's bin as the authors'
    PDWrapper stores it; drawn uniform in [-1, 1] at reset, as the authors do; under raw
    control it picks the cube of the NEXT step; the observation's last entry), `truncation` (1 when the time limit ended the
    episode), `termination` (1 when a terminal event ended it: non-finite physics, or, with
    `early_termination`, a cube centre outside the workspace box), `nonfinite`.
    `done = max(truncation, termination)`; a terminal step is not to be bootstrapped.
    """

    action_size = 5

    def __init__(self, task: Task, solver: scene.SolverOptions = scene.SolverOptions()):
        if not isinstance(task, Task):
            raise TypeError(f"{type(self).__name__} takes a repro.task.Task (repro.stacking.make "
                            f"builds one from fields), got {task!r}")
        self.task = task
        self.num_cubes = task.num_cubes
        self.control = task.control
        self.pd_steps = task.pd_steps if task.control == "pd" else 1
        self.solver = solver
        self.early_termination = task.early_termination
        self.goal = task.goal
        self._goal_offsets = goals.offsets(task.goal, task.num_cubes)
        self.episode_raw_steps = task.episode_steps or episode_raw_steps(task.num_cubes)
        self.episode_length = math.ceil(self.episode_raw_steps / self.raw_steps_per_decision)
        self.mj_model = scene.build_model(task.num_cubes, solver)
        self.mjx_model, self._template = self._device_model()

    def _device_model(self) -> tuple[mjx.Model, mjx.Data]:
        """(model, one world's data template) of MJX's JAX implementation; the Warp
        backend (`repro.stacking.warp`) puts them with `impl="warp"`."""
        return mjx.put_model(self.mj_model), mjx.make_data(self.mj_model)

    @staticmethod
    def merge_data(cond: jax.Array, a: mjx.Data, b: mjx.Data) -> mjx.Data:
        """`a` where `cond`, else `b`, for one world's physics data: MJX's `Data.where`,
        which is `jnp.where` on every leaf under the JAX implementation and, under Warp,
        keeps `b`'s buffers shared by all worlds (contacts), which a leaf-wise tree map
        would break (MJX refuses that merge)."""
        return b.where(cond, a)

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
        """(N, 3) start positions: cube i in start box perm[i] of the authors' row.

        Box k spans x in START_X at y = (k - (N - 1) / 2) * START_SLOT on the floor; the 8 cm
        slots keep cubes of identity orientation 4 cm apart (never touching).
        """
        n = self.num_cubes
        k_perm, k_x = jax.random.split(key)
        slot = jax.random.permutation(k_perm, n).astype(jnp.float32)
        x = jax.random.uniform(k_x, (n,), minval=scene.START_X[0], maxval=scene.START_X[1])
        y = (slot - (n - 1) / 2) * scene.START_SLOT
        return jnp.stack([x, y, jnp.full((n,), scene.HALF_SIZE)], axis=-1)

    def goal_positions(self, key: jax.Array) -> jax.Array:
        """(N, 3) goal slots: the goal shape's offsets (`goals.GOALS[self.goal]`; the paper's
        tower: heights 0.02, 0.06, 0.10, ... m) from a base uniform in the goal box."""
        base = jax.random.uniform(key, (2,), minval=jnp.array(scene.GOAL_BASE_LO),
                                  maxval=jnp.array(scene.GOAL_BASE_HI))
        slots = jnp.asarray(self._goal_offsets, jnp.float32)
        return slots + jnp.concatenate([base, jnp.zeros(1)])

    def state_from(self, qpos: jax.Array, qvel: jax.Array, goal: jax.Array, select: jax.Array) -> State:
        """The State of an episode's start: cube poses, velocities, goal (3 N) and select value.

        `reset` draws these; `AutoReset` rebuilds its saved first state with it, and a replay
        of recorded trajectories starts from recorded ones.
        """
        # No mjx.forward here: every mjx.step recomputes kinematics, contacts and constraints
        # from qpos and qvel, and the env reads only those. Training loops reset thousands
        # of environments per decision (jnp.where keeps the finished ones), so a forward
        # pass here would cost a physics step per environment per decision.
        data = self._template.replace(qpos=qpos, qvel=qvel, ctrl=jnp.zeros(4 * self.num_cubes))
        metrics = {**self._metrics(data, goal), "out_of_bounds": control.out_of_box(self.cube_pos(data))}
        zero = jnp.zeros(())
        select = jnp.asarray(select, jnp.float32)
        info = {"steps": jnp.zeros((), jnp.int32), "truncation": zero, "termination": zero,
                "nonfinite": zero, "select": select}
        return State(data=data, obs=self._obs(data, select), goal=goal, reward=zero, done=zero,
                     metrics=metrics, info=info)

    def reset(self, key: jax.Array) -> State:
        k_pos, k_goal, k_select = jax.random.split(key, 3)
        n = self.num_cubes
        quat = jnp.tile(jnp.array([1.0, 0.0, 0.0, 0.0]), (n, 1))  # identity, as the authors
        qpos = jnp.concatenate([self.initial_positions(k_pos), quat], axis=-1).reshape(-1)
        goal = self.goal_positions(k_goal).reshape(-1)
        select = jax.random.uniform(k_select, (), minval=-1.0, maxval=1.0)
        return self.state_from(qpos, jnp.zeros(6 * n), goal, select)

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

    def _cube_ctrl(self, data: mjx.Data, action: jax.Array, idx: jax.Array) -> jax.Array:
        """(4,) actuator values of the selected cube for one raw step of this decision."""
        if self.control == "raw":
            return control.raw_ctrl(action)
        target_pos, target_yaw = control.waypoint(action)
        q = data.qpos.reshape(self.num_cubes, 7)[idx]
        v = data.qvel.reshape(self.num_cubes, 6)[idx]
        return control.pd_ctrl(target_pos, target_yaw, q[:3], v[:3], q[3:], v[5])

    def step(self, state: State, action: jax.Array) -> State:
        n = self.num_cubes
        select = jnp.clip(action[4], -1.0, 1.0)
        # raw: the previous action's select picks the cube; PD-n: this decision's own.
        idx = control.selected_cube(state.info["select"] if self.control == "raw" else select, n)

        def raw_step(carry, _):
            """One raw control step; after a terminal sub-step nothing moves or counts."""
            data, alive, reward, hit, easy_hit, oob, nonfinite, distance = carry
            new = self._physics(data, control.scatter_ctrl(self._cube_ctrl(data, action, idx), idx, n))
            finite = jnp.all(jnp.isfinite(new.qpos)) & jnp.all(jnp.isfinite(new.qvel))
            # A non-finite state ends the episode and is flagged; the last finite state is
            # kept so that NaNs never reach the agent.
            keep = alive & finite
            new = self.merge_data(keep, new, data)
            d = self._distances(new, state.goal)  # one matching per raw step serves all below
            metrics = matching.success_metrics(d)
            out = control.out_of_box(self.cube_pos(new))
            live = keep.astype(jnp.float32)
            reward = reward + live * matching.dense_reward(d)
            hit = jnp.maximum(hit, live * metrics["success"])
            easy_hit = jnp.maximum(easy_hit, live * metrics["easy_success"])
            oob = jnp.maximum(oob, live * out)
            nonfinite = jnp.maximum(nonfinite, (alive & ~finite).astype(jnp.float32))
            distance = jnp.where(keep, metrics["distance"], distance)
            terminal = (~finite) | (self.early_termination & (out > 0))
            return (new, keep & ~terminal, reward, hit, easy_hit, oob, nonfinite, distance), None

        zero = jnp.zeros(())
        init = (state.data, jnp.array(True), zero, zero, zero, zero, zero, state.metrics["distance"])
        (data, alive, reward, hit, easy_hit, oob, nonfinite, distance), _ = jax.lax.scan(
            raw_step, init, None, length=self.pd_steps)

        if self.control == "pd":  # what the authors' PDWrapper stores: the bin's centre
            select = control.select_bin_centre(select, n)
        steps = state.info["steps"] + 1
        termination = 1.0 - alive.astype(jnp.float32)
        truncation = (steps >= self.episode_length).astype(jnp.float32) * (1.0 - termination)
        done = jnp.maximum(truncation, termination)
        info = {**state.info, "steps": steps, "truncation": truncation, "termination": termination,
                "nonfinite": nonfinite, "select": select}
        # success / easy_success: reached at any raw sub-step of the decision (the authors sum
        # the sub-steps' metrics); distance: at the decision's last live state.
        metrics = {"success": hit, "easy_success": easy_hit, "distance": distance, "out_of_bounds": oob}
        return state.replace(data=data, obs=self._obs(data, select), reward=reward, done=done,
                             metrics=metrics, info=info)

    # observation -----------------------------------------------------------------------
    def _obs(self, data: mjx.Data, select: jax.Array) -> jax.Array:
        """positions 3N, quaternions 4N, linear velocities 3N, angular velocities 3N, select."""
        n = self.num_cubes
        q = data.qpos.reshape(n, 7)
        v = data.qvel.reshape(n, 6)
        return jnp.concatenate(
            [q[:, :3].reshape(-1), q[:, 3:].reshape(-1), v[:, :3].reshape(-1),
             v[:, 3:].reshape(-1), jnp.asarray(select, jnp.float32)[None]]
        )


class AutoReset:
    """Resets finished environments inside `step`, so thousands can run under one vmap.

    mode="first_state" (default, the authors' `AutoResetWrapper`, Brax style): a finished
    environment restarts from the first state of its current batch episode: same cube
    poses, same select value, same goal. Only `reset` (the hard reset, which the agents call
    on every environment at fixed intervals) draws new ones. mode="fresh": every finished
    environment draws a new start and goal.

    After a done step, `obs`, `goal` and `data` belong to the next episode, while `reward`,
    `done` and `metrics` describe the step that finished, and `info["final_obs"]` is the
    observation that step reached (for bootstrapping a truncated episode).
    `info["episode"]` counts episodes per environment (the trajectory id of CRL's buffer);
    `info["rng"]` drives fresh resets; `info["first_qpos"]`, `first_qvel`, `first_select`
    hold the first state (the rest of it is rebuilt from them).
    """

    def __init__(self, env: StackingEnv, mode: str = "first_state"):
        if mode not in AUTO_RESETS:
            raise ValueError(f"unknown auto-reset mode {mode!r}; allowed: {AUTO_RESETS}")
        self.env = env
        self.mode = mode

    def __getattr__(self, name):
        return getattr(self.env, name)

    def _wrap(self, state: State, rng: jax.Array, episode: jax.Array) -> State:
        info = {**state.info, "rng": rng, "episode": episode, "final_obs": state.obs,
                "first_qpos": state.data.qpos, "first_qvel": state.data.qvel,
                "first_select": state.info["select"]}
        return state.replace(info=info)

    def reset(self, key: jax.Array) -> State:
        k_reset, k_next = jax.random.split(key)
        return self._wrap(self.env.reset(k_reset), k_next, jnp.zeros((), jnp.int32))

    def step(self, state: State, action: jax.Array) -> State:
        stepped = self.env.step(state, action)
        rng = state.info["rng"]
        if self.mode == "fresh":
            rng, k_reset = jax.random.split(rng)
            restart = self._wrap(self.env.reset(k_reset), rng, state.info["episode"])
        else:
            first = self.env.state_from(state.info["first_qpos"], state.info["first_qvel"],
                                        state.goal, state.info["first_select"])
            restart = self._wrap(first, rng, state.info["episode"])
        done = stepped.done > 0
        pick = lambda a, b: jnp.where(done, a, b)  # noqa: E731
        info = {**stepped.info, "rng": rng, "final_obs": stepped.obs,
                "episode": state.info["episode"] + done.astype(jnp.int32)}
        for name in ("steps", "select", "first_qpos", "first_qvel", "first_select"):
            info[name] = pick(restart.info[name], info[name])
        return stepped.replace(
            data=self.env.merge_data(done, restart.data, stepped.data),
            obs=pick(restart.obs, stepped.obs),
            goal=pick(restart.goal, stepped.goal),
            info=info,
        )
