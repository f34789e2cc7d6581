"""Kept policies: the trained actor of a finished run, re-evaluated or rendered later.

A complete run folder keeps `policy.msgpack` next to metrics.csv and run.json: the
parameters the deterministic evaluation policy needs (the agent's `policy_params(state)`:
CRL's actor and goal encoder, PPO's policy tower and observation normaliser), the resolved
config that rebuilds the networks and the task, the seed, and the number of chunks trained.
No optimiser state, critic-only tower or replay buffer: the file is the policy, not a
checkpoint (float32, so a 4 x 256 PPO policy is about 1 MB, a 4 x 1024 CRL actor with its
goal encoder about 26 MB).

- `policy_bytes(config, seed, state, chunks, env_steps)` is the file's content (the training
  driver publishes it with a complete run);
- `load(path)` rebuilds a `KeptPolicy` (env, act, params) from the file alone;
- `evaluate(kept, key, episodes)` runs `repro.agents.evaluation.evaluate` with it;
  `final_evaluation_key(kept)` is the key of the run's last metrics.csv row, so evaluating
  with it and the config's episode count reproduces that row;
- `render(kept, path, key)` records one episode with MuJoCo's offscreen renderer to a GIF
  (pillow) or an MP4 (imageio with ffmpeg, where installed). The GL backend is MuJoCo's
  MUJOCO_GL, read once when mujoco is first imported: `repro.runs.preflight.gl_backend()` finds
  one that works on this machine, and the command line sets it before importing this module.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Any, Callable, NamedTuple

import flax.serialization
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from PIL import Image

from repro.agents import evaluation
from repro.agents import registry
from repro.atomic import atomic_write_bytes
from repro.registry.config import RunConfig
from repro.runs.folder import RunFolder
from repro.runs.formats import PolicyError
from repro.runs.preflight import VIDEO_SUFFIXES
from repro.stacking import env as stacking_env
from repro.stacking import scene as stacking_scene

FORMAT = 1


class KeptPolicy(NamedTuple):
    config: dict
    """The resolved config of the run (run.json's `config`)."""
    seed: int
    chunks: int
    """Chunks trained when the policy was saved (its evaluation index)."""
    env_steps: int
    agent_config: Any
    env: Any
    """The plain env of the run's task."""
    act: Callable
    """act(params, obs, goal) -> action, per environment (the evaluation policy)."""
    params: Any


def _agent_module(config: dict):
    name = config["experiment"]["agent"]
    if name not in registry.AGENTS:
        raise PolicyError(f"unknown agent {name!r}; allowed: {', '.join(registry.AGENTS)}")
    return registry.AGENTS[name].module


def _host_tree(tree):
    """A pytree of dicts (flax structs become dicts) with numpy leaves."""
    return jax.tree.map(np.asarray, flax.serialization.to_state_dict(jax.device_get(tree)))


def policy_bytes(config: dict, seed: int, state, chunks: int, env_steps: int) -> bytes:
    """The msgpack bytes of a run's policy (see the module doc)."""
    params = _agent_module(config).policy_params(state)
    return flax.serialization.msgpack_serialize({
        "format": FORMAT,
        "config": json.dumps(config, sort_keys=True),
        "seed": int(seed),
        "chunks": int(chunks),
        "env_steps": int(env_steps),
        "params": _host_tree(params),
    })


def _template(module, agent_cfg, env):
    """policy_params of an initial state, as shapes only (nothing is computed)."""
    agent = module.make_agent(agent_cfg) if env is None else module.make_agent(agent_cfg, env)
    shapes = jax.eval_shape(agent.init, jax.random.PRNGKey(0))
    return module.policy_params(shapes)


def load(path: str | os.PathLike, env=None) -> KeptPolicy:
    """Rebuild a kept policy from its file alone (`env` replaces the task's env in tests).

    Raises PolicyError naming the problem when the file is missing or malformed, or its
    parameters do not have the shapes its config builds.
    """
    path = Path(path)
    if path.is_dir():
        path = RunFolder(path).policy_path
    try:
        raw = flax.serialization.msgpack_restore(path.read_bytes())
    except FileNotFoundError:
        raise PolicyError(f"{path}: no kept policy (a run keeps one only once complete)") from None
    except Exception as err:  # msgpack raises several unrelated types on garbage
        raise PolicyError(f"{path}: not a policy file ({type(err).__name__}: {err})") from None
    if not isinstance(raw, dict) or raw.get("format") != FORMAT:
        raise PolicyError(f"{path}: unknown policy format {raw.get('format') if isinstance(raw, dict) else raw!r}; "
                          f"this package reads format {FORMAT}")
    try:
        config = json.loads(raw["config"])
        module = _agent_module(config)
        agent_cfg = RunConfig.from_dict(config).agent
        seed, chunks, env_steps = int(raw["seed"]), int(raw["chunks"]), int(raw["env_steps"])
        raw["params"]
    except PolicyError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError) as err:  # config or fields malformed
        raise PolicyError(f"{path}: malformed policy file ({type(err).__name__}: {err})") from None
    env, act = module.make_policy(agent_cfg) if env is None else module.make_policy(agent_cfg, env)
    template = _template(module, agent_cfg, env)
    want = jax.tree_util.tree_flatten_with_path(flax.serialization.to_state_dict(template))[0]
    have = dict(
        (jax.tree_util.keystr(k), v)
        for k, v in jax.tree_util.tree_flatten_with_path(raw["params"])[0]
    )
    for key_path, like in want:
        name = jax.tree_util.keystr(key_path)
        if name not in have:
            raise PolicyError(f"{path}: parameter {name} missing")
        if tuple(np.shape(have[name])) != tuple(like.shape):
            raise PolicyError(f"{path}: parameter {name} has shape {np.shape(have[name])}, "
                              f"the config builds {tuple(like.shape)}")
    if len(have) != len(want):
        extra = sorted(set(have) - {jax.tree_util.keystr(k) for k, _ in want})
        raise PolicyError(f"{path}: parameters the config does not build: {extra}")
    params = flax.serialization.from_state_dict(template, raw["params"])
    params = jax.tree.map(lambda like, x: jax.numpy.asarray(x, like.dtype), template, params)
    return KeptPolicy(config=config, seed=seed, chunks=chunks, env_steps=env_steps,
                      agent_config=agent_cfg, env=env, act=act, params=params)


# ---------------------------------------------------------------- evaluation


def final_evaluation_key(kept: KeptPolicy):
    """The key of the run's last evaluation (metrics.csv's last row)."""
    _, eval_root = evaluation.run_keys(jax.random.PRNGKey(kept.seed))
    return jax.random.fold_in(eval_root, kept.chunks)


def fresh_key(seed: int):
    """A key for episodes no training evaluation used: the run's keys are fold_in(key, 0)
    (init) and fold_in(key, 1) (evaluations), so fold_in(PRNGKey(seed), 2) is disjoint from
    both for every seed."""
    return jax.random.fold_in(jax.random.PRNGKey(seed), 2)


def episode_key(kept: KeptPolicy, seed: int | None = None):
    """The reset key of one episode: without a seed, the first episode of the run's last
    evaluation (`repro.agents.evaluation.evaluate` splits its key into one per episode)."""
    if seed is None:
        return jax.random.split(final_evaluation_key(kept), kept.agent_config.eval_episodes)[0]
    return fresh_key(seed)


_EVALUATORS: dict = {}


def evaluate(kept: KeptPolicy, key, episodes: int | None = None) -> dict:
    """reward, success, easy_success of `episodes` episodes (default: the run's count)."""
    episodes = int(episodes or kept.agent_config.eval_episodes)
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    cache_key = (kept.agent_config, id(kept.env), episodes)
    if cache_key not in _EVALUATORS:
        env, act = kept.env, kept.act

        def run(params, key):
            return evaluation.evaluate(env, lambda obs, goal: act(params, obs, goal), key, episodes)

        _EVALUATORS[cache_key] = jax.jit(run)
    result = jax.device_get(_EVALUATORS[cache_key](kept.params, key))
    return {name: float(v) for name, v in result.items()}


def binomial_se(p: float, n: int) -> float:
    """Standard error of a success rate p measured on n episodes (at least that of 1/n)."""
    return float(np.sqrt(max(p * (1.0 - p), 1.0 / n) / n))


# ---------------------------------------------------------------- rendering


def episode_frames(kept: KeptPolicy, key) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(qpos (T + 1, nq), goal (3 N,), success (T + 1,)) of one deterministic episode,
    one frame per decision, up to and including the step that ended it."""
    env, act, params = kept.env, kept.act, kept.params

    @jax.jit
    def rollout(key):
        state = env.reset(key)

        def decision(carry, _):
            state, alive = carry
            new = env.step(state, act(params, state.obs, state.goal))
            return (new, alive * (1.0 - new.done)), (new.data.qpos, new.metrics["success"], alive)

        _, (qpos, success, alive) = jax.lax.scan(decision, (state, jnp.ones(())), None,
                                                 length=env.episode_length)
        return state.data.qpos, state.goal, state.metrics["success"], qpos, success, alive

    q0, goal, s0, qpos, success, alive = jax.device_get(rollout(key))
    keep = int(np.sum(alive > 0))  # decisions taken while the episode was running
    qpos = np.concatenate([q0[None], qpos[:keep]])
    success = np.concatenate([np.asarray(s0)[None], success[:keep]])
    return qpos, np.asarray(goal), success


def render(kept: KeptPolicy, path: str | os.PathLike, key, size=(480, 360),
           camera: str = "overview") -> dict:
    """Render one episode of `kept` to `path` (.gif or .mp4); the goal tower is drawn as
    translucent green cubes. Returns {frames, fps, success, path}.

    MuJoCo picks its GL backend from MUJOCO_GL when it is first imported: set it (or call
    `repro.runs.preflight.gl_backend()` and set it) before anything imports mujoco.
    """
    path = Path(path)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"unsupported video file {path.name!r}; allowed suffixes: {', '.join(VIDEO_SUFFIXES)}")
    qpos, goal, success = episode_frames(kept, key)
    model = kept.env.mj_model
    data = mujoco.MjData(model)
    half = np.full(3, stacking_scene.HALF_SIZE)
    goal = goal.reshape(-1, 3)
    frames = []
    with mujoco.Renderer(model, height=size[1], width=size[0]) as renderer:
        for q in qpos:
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=camera)
            scene = renderer.scene
            for g in goal:
                if scene.ngeom >= scene.maxgeom:
                    break
                mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_BOX,
                                    half, g, np.eye(3).reshape(-1),
                                    np.array([0.1, 0.8, 0.2, 0.35], np.float32))
                scene.ngeom += 1
            frames.append(renderer.render().copy())
    seconds_per_frame = kept.env.raw_steps_per_decision * model.opt.timestep * stacking_env.SUBSTEPS
    fps = 1.0 / seconds_per_frame
    data_bytes = _encode(frames, path.suffix.lower(), fps)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, data_bytes)
    return {"path": str(path), "frames": len(frames), "fps": fps,
            "success": bool(np.max(success) > 0)}


def _encode(frames: list[np.ndarray], suffix: str, fps: float) -> bytes:
    buf = io.BytesIO()
    if suffix == ".gif":
        images = [Image.fromarray(f) for f in frames]
        # GIF delays are in hundredths of a second; pillow takes milliseconds.
        images[0].save(buf, format="GIF", save_all=True, append_images=images[1:],
                       duration=max(20, int(round(1000.0 / fps))), loop=0)
        return buf.getvalue()
    try:
        import imageio.v3 as iio
    except ImportError:
        raise ValueError("an .mp4 needs imageio with ffmpeg (pip install imageio[ffmpeg]); "
                         "a .gif needs only pillow") from None
    return iio.imwrite("<bytes>", np.stack(frames), extension=".mp4", fps=fps)


# ---------------------------------------------------------------- command line


def describe(kept: KeptPolicy) -> str:
    exp = kept.config["experiment"]["name"]
    return f"{exp} seed {kept.seed} ({kept.env_steps:,} steps, {kept.config['scale']['name']} scale)"


def last_row(run_dir: Path) -> dict | None:
    """The last metrics.csv row of a run folder as floats (None where it has none)."""
    try:
        with open(RunFolder(run_dir).metrics_path, newline="") as f:
            rows = list(csv.DictReader(f))
    except FileNotFoundError:
        return None
    if not rows:
        return None
    return {k: float(v) if v not in ("", None) else None for k, v in rows[-1].items()}


def eval_report(run_dir: Path, episodes: int | None, seed: int | None) -> dict:
    """What `repro eval` prints: the new evaluation beside the run's last row."""
    kept = load(run_dir)
    key = final_evaluation_key(kept) if seed is None else fresh_key(seed)
    n = int(episodes or kept.agent_config.eval_episodes)
    result = evaluate(kept, key, n)
    row = last_row(run_dir)
    out = {"run": str(run_dir), "policy": describe(kept), "episodes": n,
           "key": "the run's last evaluation" if seed is None else f"fresh (seed {seed})",
           **result}
    if row is not None:
        recorded_n = int(kept.agent_config.eval_episodes)
        se = float(np.hypot(binomial_se(result["success"], n),
                            binomial_se(row["success"], recorded_n)))
        out.update(recorded_success=row["success"], recorded_reward=row["reward"],
                   recorded_episodes=recorded_n, success_difference=result["success"] - row["success"],
                   success_difference_se=se)
    return out


def format_eval(report: dict) -> str:
    lines = [f"{report['run']}: {report['policy']}",
             f"  {report['episodes']} episodes, key: {report['key']}",
             f"  reward {report['reward']:.3f}  success {report['success']:.3f}  "
             f"easy_success {report['easy_success']:.3f}"]
    if "recorded_success" in report:
        lines.append(
            f"  last metrics.csv row ({report['recorded_episodes']} episodes): reward "
            f"{report['recorded_reward']:.3f}  success {report['recorded_success']:.3f}; "
            f"difference {report['success_difference']:+.3f} (s.e. {report['success_difference_se']:.3f})")
    return "\n".join(lines)
