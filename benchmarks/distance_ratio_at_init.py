"""Which distance ratio has the magnitudes of the paper's Figure 4 text?

The paper reports final distance ratios of about 150 (raw actions), 9 (PD-1) and 2 (PD-5)
on 4 cubes. The ratio in raw goal space (mean negative over mean positive ||s - g|| of cube
positions) depends on the data only, so it can be measured without training: this script
rolls out an untrained CRL policy (the data CRL starts from), fills the replay buffer and
reports both diagnostics that need no trained critic, per control. A CPU run takes about
20 minutes (three compiles and 32 environments x one episode each).

    python benchmarks/distance_ratio_at_init.py --out results/bench/distance_ratio_init.csv
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from repro import contracts, stacking
from repro.agents.crl import buffer as replay
from repro.agents.crl import losses
from repro.agents.crl import train as crl_train
from repro.agents.crl.config import CRLConfig
from repro.task import Task

SETTINGS = (("raw", 1), ("pd", 1), ("pd", 5))
COLUMNS = ["num_cubes", "control", "pd_steps", "num_envs", "decisions", "batches", "rows",
           "raw_distance_ratio", "raw_distance_ratio_std", "shortcut_accuracy", "wall_s",
           "device", *contracts.BENCH_VERSION_COLUMNS]


def measure(control: str, pd_steps: int, num_cubes: int, num_envs: int, rows: int,
            batches: int, seed: int) -> dict:
    task = Task(num_cubes=num_cubes, control=control, pd_steps=pd_steps)
    decisions = stacking.env_for_task(task).episode_length  # one whole episode per env
    cfg = CRLConfig(task=task, env_steps=num_envs * decisions, num_evals=2, eval_episodes=2,
                    num_envs=num_envs, unroll_length=decisions, buffer_capacity=decisions,
                    min_replay_size=decisions, batch_size=rows, gradient_steps_per_iteration=1,
                    width=32, depth=2, hard_reset_interval=0)
    start = time.time()
    agent = crl_train.make_agent(cfg)
    state = agent.init(jax.random.key(seed))
    state, _ = agent.train_chunk(state)  # collection only: learning starts at a full buffer
    goal_size = 3 * num_cubes
    ratios, shortcut = [], []
    for k in range(batches):
        batch = replay.sample_goal_batch(state.buffer, jax.random.key(1000 + k),
                                         num_trajectories=rows, repetition_factor=1,
                                         discount=cfg.discount, goal_size=goal_size)
        d = losses.critic_diagnostics(jnp.zeros((rows, rows)), batch.achieved_goal, batch.goal)
        ratios.append(float(d["raw_distance_ratio"]))
        shortcut.append(float(d["shortcut_accuracy"]))
    return {"num_cubes": num_cubes, "control": control, "pd_steps": pd_steps,
            "num_envs": num_envs, "decisions": decisions, "batches": batches, "rows": rows,
            "raw_distance_ratio": float(np.mean(ratios)),
            "raw_distance_ratio_std": float(np.std(ratios)),
            "shortcut_accuracy": float(np.mean(shortcut)), "wall_s": round(time.time() - start, 1)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cubes", type=int, default=4)
    parser.add_argument("--envs", type=int, default=32)
    parser.add_argument("--rows", type=int, default=256)
    parser.add_argument("--batches", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="results/bench/distance_ratio_init.csv")
    args = parser.parse_args(argv)
    from repro.bench import throughput as bench  # the provenance every benchmark row carries

    provenance = {"device": bench.device_name(), **bench.versions()}
    results = [{**measure(c, n, args.cubes, args.envs, args.rows, args.batches, args.seed), **provenance}
               for c, n in SETTINGS]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(results)
    print(f"{'control':>8} {'raw distance ratio':>20} {'shortcut acc':>13}  (paper, final: ~150 / ~9 / ~2)")
    for r in results:
        ctrl = "raw" if r["control"] == "raw" else f"PD-{r['pd_steps']}"
        print(f"{ctrl:>8} {r['raw_distance_ratio']:>12.2f} +- {r['raw_distance_ratio_std']:<5.2f} "
              f"{r['shortcut_accuracy']:>13.3f}")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
