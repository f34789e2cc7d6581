"""Stand-in environments with the repro.stacking interface whose jit compiles in about a
second, for tests of code that needs only the interface (evaluation, the agents' loops,
auto-resets, tracing). Imported as a module (`import standins`): pytest puts tests/ on
sys.path.

- `PointEnv`: x on a line pushed towards a goal; no auto-reset support (conftest's
  `point_env`).
- `LineEnv`: the same line with what repro.stacking.AutoReset needs and a terminal flag.
- `CubeStandIn`: cube positions that move towards the commanded point, of any task's sizes
  (`CubeStandIn.sized_like(env)`), with auto-reset support.
"""

from __future__ import annotations

import flax.struct
import jax
import jax.numpy as jnp

from repro.stacking import State


def goal_metrics(distance: jax.Array, success_below: float, easy_below: float) -> dict:
    """The env's per-step metrics from the distance to the goal."""
    return {"success": (distance < success_below).astype(jnp.float32),
            "easy_success": (distance < easy_below).astype(jnp.float32), "distance": distance}


def first_info(select) -> dict:
    """The info of an episode's first state, as repro.stacking's `state_from` writes it."""
    zero = jnp.zeros(())
    return {"steps": jnp.zeros((), jnp.int32), "truncation": zero, "termination": zero,
            "nonfinite": zero, "select": jnp.asarray(select, jnp.float32)}


@flax.struct.dataclass
class Data:
    """The part of the physics state that AutoReset reads (`data.qpos`, `data.qvel`)."""

    qpos: jax.Array
    qvel: jax.Array


# ---------------------------------------------------------------- a point on a line


@flax.struct.dataclass
class PointState:
    obs: jax.Array
    goal: jax.Array
    reward: jax.Array
    done: jax.Array
    metrics: dict
    info: dict


class PointEnv:
    """x on a line, pushed by 0.5 * action[0]; the goal is a point in [-1, 1].

    observation (x, last push) , goal (g,); reward 1 - |x - g| per step; success |x - g| <
    0.1, easy success < 0.3. The episode ends at `episode_length` decisions, or early when
    |x| > 2 (flagged like the stacking env's non-finite physics: info["nonfinite"] = 1).
    After an end, the plain env keeps stepping (no reset), as repro.stacking's does.
    """

    observation_size = 2
    goal_size = 1
    action_size = 5
    raw_steps_per_decision = 3
    num_cubes = 1

    def __init__(self, episode_length: int = 6):
        self.episode_length = episode_length

    def _metrics(self, x, goal):
        return goal_metrics(jnp.abs(x - goal[0]), 0.1, 0.3)

    @staticmethod
    def merge_data(cond, a, b):
        """`a` where `cond`, else `b` (the stacking env's `merge_data`, for this plain Data)."""
        return jax.tree.map(lambda x, y: jnp.where(cond, x, y), a, b)

    def reset(self, key):
        kx, kg = jax.random.split(key)
        x = jax.random.uniform(kx, (), minval=-1.0, maxval=1.0)
        goal = jax.random.uniform(kg, (1,), minval=-1.0, maxval=1.0)
        zero = jnp.zeros(())
        return PointState(
            obs=jnp.stack([x, zero]), goal=goal, reward=zero, done=zero,
            metrics=self._metrics(x, goal),
            info={"steps": jnp.zeros((), jnp.int32), "truncation": zero, "nonfinite": zero},
        )

    def step(self, state, action):
        push = 0.5 * action[0]
        x = state.obs[0] + push
        steps = state.info["steps"] + 1
        escaped = (jnp.abs(x) > 2.0).astype(jnp.float32)
        truncation = (steps >= self.episode_length).astype(jnp.float32) * (1.0 - escaped)
        return PointState(
            obs=jnp.stack([x, push]), goal=state.goal, reward=1.0 - jnp.abs(x - state.goal[0]),
            done=jnp.maximum(truncation, escaped), metrics=self._metrics(x, state.goal),
            info={"steps": steps, "truncation": truncation, "nonfinite": escaped},
        )


class LineEnv:
    """PointEnv's line (x pushed by 0.5 * action[0] towards a goal in [-1, 1]) with what
    repro.stacking.AutoReset needs (data.qpos / qvel, info["select"], state_from) and the
    stacking env's flags: leaving |x| <= `bound` is a terminal step (info["termination"]),
    the time limit a truncation."""

    observation_size, goal_size, action_size, raw_steps_per_decision, num_cubes = 2, 1, 5, 3, 1

    def __init__(self, episode_length: int = 6, bound: float = 2.0):
        self.episode_length, self.bound = episode_length, bound

    merge_data = staticmethod(PointEnv.merge_data)

    def _metrics(self, x, goal):
        return goal_metrics(jnp.abs(x - goal[0]), 0.1, 0.3)

    def state_from(self, qpos, qvel, goal, select):
        zero = jnp.zeros(())
        return State(data=Data(qpos=qpos, qvel=qvel), obs=jnp.stack([qpos[0], zero]),
                     goal=goal, reward=zero, done=zero, metrics=self._metrics(qpos[0], goal),
                     info=first_info(select))

    def reset(self, key):
        kx, kg = jax.random.split(key)
        x = jax.random.uniform(kx, (1,), minval=-1.0, maxval=1.0)
        goal = jax.random.uniform(kg, (1,), minval=-1.0, maxval=1.0)
        return self.state_from(x, jnp.zeros(1), goal, jnp.zeros(()))

    def step(self, state, action):
        push = 0.5 * action[0]
        x = state.data.qpos[0] + push
        steps = state.info["steps"] + 1
        out = (jnp.abs(x) > self.bound).astype(jnp.float32)
        truncation = (steps >= self.episode_length).astype(jnp.float32) * (1.0 - out)
        info = {**state.info, "steps": steps, "truncation": truncation, "termination": out}
        return state.replace(
            data=Data(qpos=x[None], qvel=push[None]), obs=jnp.stack([x, push]),
            reward=1.0 - jnp.abs(x - state.goal[0]), done=jnp.maximum(truncation, out),
            metrics=self._metrics(x, state.goal), info=info)


# ---------------------------------------------------------------- cubes of any task's sizes


class CubeStandIn:
    """The stacking interface with trivial dynamics: the goal_size cube coordinates (the
    observation's first entries, the rest zeros) move halfway to 0.2 x the clipped action
    (its first goal_size entries, repeated if shorter) at each decision; reward
    1 - tanh(5 d), success d < 0.02, easy success d < 0.05, where d is the distance to the
    goal; episodes of `episode_length` decisions, never terminal. Starts and goals are
    uniform in [-0.2, 0.2]. The defaults are one cube with the real task's sizes and
    8-decision episodes."""

    merge_data = staticmethod(PointEnv.merge_data)

    def __init__(self, num_cubes: int = 1, observation_size: int = 14, goal_size: int = 3,
                 action_size: int = 5, episode_length: int = 8, raw_steps_per_decision: int = 1):
        self.num_cubes, self.episode_length = num_cubes, episode_length
        self.observation_size, self.goal_size = observation_size, goal_size
        self.action_size, self.raw_steps_per_decision = action_size, raw_steps_per_decision

    @classmethod
    def sized_like(cls, env) -> "CubeStandIn":
        """A stand-in with `env`'s sizes, episode length and raw steps per decision."""
        return cls(env.num_cubes, env.observation_size, env.goal_size, env.action_size,
                   env.episode_length, env.raw_steps_per_decision)

    def achieved_goal(self, obs):
        return obs[..., : self.goal_size]

    def _obs(self, pos):
        return jnp.concatenate([pos, jnp.zeros(self.observation_size - self.goal_size)])

    def _metrics(self, pos, goal):
        return goal_metrics(jnp.linalg.norm(pos - goal), 0.02, 0.05)

    def state_from(self, qpos, qvel, goal, select):
        zero = jnp.zeros(())
        return State(data=Data(qpos=qpos, qvel=qvel), obs=self._obs(qpos), goal=goal,
                     reward=zero, done=zero, metrics=self._metrics(qpos, goal),
                     info=first_info(select))

    def reset(self, key):
        k_pos, k_goal = jax.random.split(key)
        pos = jax.random.uniform(k_pos, (self.goal_size,), minval=-0.2, maxval=0.2)
        goal = jax.random.uniform(k_goal, (self.goal_size,), minval=-0.2, maxval=0.2)
        return self.state_from(pos, jnp.zeros(self.goal_size), goal, jnp.zeros(()))

    def step(self, state, action):
        target = jnp.resize(jnp.clip(action, -1, 1), (self.goal_size,))
        pos = state.data.qpos + 0.5 * (0.2 * target - state.data.qpos)
        steps = state.info["steps"] + 1
        done = (steps >= self.episode_length).astype(jnp.float32)
        info = {**state.info, "steps": steps, "truncation": done}
        return state.replace(data=Data(qpos=pos, qvel=state.data.qvel), obs=self._obs(pos),
                             reward=1 - jnp.tanh(5 * jnp.linalg.norm(pos - state.goal)),
                             done=done, metrics=self._metrics(pos, state.goal), info=info)
