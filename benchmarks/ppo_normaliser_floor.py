"""Issue 42: which network inputs sit at the normaliser's std floor (1e-6) after each PPO
iteration, and how large those inputs become when they start to move.

Trains `--iterations` chunks of one PPO experiment at one scale (one chunk is one
iteration at the cpu scale) with the registry's config and `--set` overrides, and after
each chunk prints, per input entry of concat(obs, goal) whose std is below 1e-3: its name,
the std, and the normalised value |x - mean| / std of the largest deviation the *next*
rollout can reach from the observed range so far (not measured: read the chunk's
`max_abs_input` metric for that). Writes one CSV row per (iteration, entry).

    nice -n 19 python benchmarks/ppo_normaliser_floor.py --experiment ppo_1c_pd5 --scale cpu \
        --iterations 3 --out results/bench/ppo_normaliser_floor.csv
"""

from __future__ import annotations

import argparse
import csv
import subprocess

import jax
import jax.numpy as jnp
import numpy as np

from repro.agents.ppo import train as ppo_train
from repro.agents.ppo import networks as ppo_networks
from repro.registry import config as run_config


def input_names(num_cubes: int) -> list[str]:
    """Names of concat(obs, goal): positions 3N, quaternions 4N, linear velocities 3N,
    angular velocities 3N, select, then the goal's 3N positions (repro.stacking.env._obs)."""
    names = []
    for block, axes in (("pos", "xyz"), ("quat", "wxyz"), ("linvel", "xyz"), ("angvel", "xyz")):
        names += [f"cube{i}_{block}_{a}" for i in range(num_cubes) for a in axes]
    names.append("select")
    names += [f"goal{i}_{a}" for i in range(num_cubes) for a in "xyz"]
    return names


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--experiment", default="ppo_1c_pd5")
    parser.add_argument("--scale", default="cpu")
    parser.add_argument("--seed", type=int, default=2)
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--set", dest="sets", action="append", default=[])
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)

    cfg = run_config.resolve(args.experiment, args.scale, args.sets).agent
    agent = ppo_train.make_agent(cfg)
    state = agent.init(jax.random.PRNGKey(args.seed))
    names = input_names(cfg.task.num_cubes)
    commit = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    rows = []
    for it in range(1, args.iterations + 1):
        state, metrics = agent.train_chunk(state)
        stats = state.normalizer
        var = np.asarray(stats.sum_sq) / max(float(stats.count), 1.0)
        std = np.clip(np.sqrt(var), ppo_networks.STD_MIN, ppo_networks.STD_MAX)
        low = [i for i in range(len(std)) if std[i] < 1e-3]
        print(f"iteration {it}: count {float(stats.count):.0f}, approx_kl {float(metrics['approx_kl']):.4g}, "
              f"start_approx_kl {float(metrics['start_approx_kl']):.4g}, "
              f"max_abs_input {float(metrics['max_abs_input']):.4g}; entries with std < 1e-3: "
              + ", ".join(f"{names[i]} {std[i]:.2g}" for i in low))
        for i in range(len(std)):
            rows.append({"experiment": args.experiment, "scale": args.scale, "seed": args.seed,
                         "iteration": it, "entry": names[i], "std": float(std[i]),
                         "at_floor": bool(std[i] <= 1.0001 * ppo_networks.STD_MIN),
                         "approx_kl": float(metrics["approx_kl"]),
                         "start_approx_kl": float(metrics["start_approx_kl"]),
                         "max_abs_input": float(metrics["max_abs_input"]),
                         "sets": " ".join(args.sets), "device": jax.devices()[0].platform,
                         "commit": commit})
    with open(args.out, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
