"""Render the report's episode of one arm (`repro.pipeline.episodes` chooses the seed): a GIF
of the kept policy's episode and, beside it, a JSON with that episode's reward and success.

    python -m repro.pipeline.episode_render --scale cpu3 --experiment stablecrl_3c_pd5 \
        --out figures/cpu3/episodes/stablecrl_3c_pd5.gif

A command, not a library: importing it picks MuJoCo's GL backend (MUJOCO_GL, which MuJoCo
reads once, when first imported) and imports JAX and MuJoCo. The episode is the first of
the run's last evaluation: `policy.evaluate` of one episode on that evaluation's key runs
the episode whose reset key is the key's one split, which `policy.render` draws.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from repro import contracts
from repro.atomic import atomic_write_json
from repro.pipeline import episodes
from repro.registry import experiments as registry
from repro.runs import preflight

if not os.environ.get("MUJOCO_GL"):  # before anything imports mujoco
    _backend = preflight.gl_backend()
    if _backend:
        os.environ["MUJOCO_GL"] = _backend

import jax  # noqa: E402

from repro.driver import policy  # noqa: E402


def render(scale: str, experiment: str, out: str | os.PathLike, seeds: int | None = None,
           root: str | os.PathLike = contracts.RESULTS) -> dict:
    """Render the best seed's episode to `out` and write its JSON beside it; returns the JSON."""
    seed = episodes.best_seed(scale, experiment, seeds, root)
    if seed is None:
        episodes.policy_input(scale, experiment, seeds, root)  # raises, naming the arms with one
    if not os.environ.get("MUJOCO_GL"):
        raise RuntimeError("no MuJoCo GL backend renders on this machine; on Debian install "
                           "libegl1 and libegl-mesa0 (egl) or libosmesa6 (osmesa)")
    folder = contracts.run_dir(scale, experiment, seed, root)
    kept = policy.load(Path(folder) / contracts.POLICY)
    key = policy.final_evaluation_key(kept)
    drawn = policy.render(kept, out, jax.random.split(key, 1)[0], size=episodes.SIZE)
    measured = policy.evaluate(kept, key, episodes=1)  # the same episode (module docstring)
    info = {"experiment": experiment, "scale": scale, "seed": seed, "run": folder,
            "reward": measured["reward"], "success": bool(measured["success"] > 0),
            "easy_success": bool(measured["easy_success"] > 0), "frames": drawn["frames"],
            "fps": round(drawn["fps"], 3), "rendered_success": drawn["success"]}
    atomic_write_json(Path(out).with_suffix(".json"), info)
    return info


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m repro.pipeline.episode_render",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--scale", required=True, choices=list(registry.SCALES))
    parser.add_argument("--experiment", required=True, choices=list(registry.EXPERIMENTS))
    parser.add_argument("--out", required=True, help="GIF to write (its JSON goes beside it)")
    parser.add_argument("--seeds", type=int, help="seeds per experiment, as the pipeline's `seeds`")
    parser.add_argument("--root", default=contracts.RESULTS, help="results tree")
    args = parser.parse_args(argv)
    if not args.out.endswith(".gif"):
        parser.error(f"--out {args.out}: a .gif")
    try:
        info = render(args.scale, args.experiment, args.out, args.seeds, args.root)
    except (ValueError, RuntimeError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(f"wrote {args.out}: {info['experiment']} seed {info['seed']}, reward {info['reward']:.1f}, "
          f"success {info['success']}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
