"""The CPU throughput table (MJX against native MuJoCo), printed as markdown from the CSVs.

    python benchmarks/cpu_table.py             # results/bench/{env_sps_cpu,sps_cpu,sps_cpu_smoke}.csv
    python benchmarks/cpu_table.py --per-cpu   # rates per CPU-second instead of per second

Rows come from `python -m repro bench-env` (physics only: random PD-5 decisions, no agent)
and `python -m repro bench` (one PPO or CRL training iteration after a warm-up one) with
the paper's networks (sps_cpu.csv, `--scale paper`) and with the smoke scale's, the
networks a CPU run trains (sps_cpu_smoke.csv, `--scale smoke`). A column group appears
where its CSV has at least one row. Each
cell is decisions (agent steps; one PD-5 decision is 5 raw 0.02 s control steps) per wall
second, or with --per-cpu per CPU-second of the benchmark process (the rate divided by the
row's `cpu_share`), which is what to compare where the machine was shared: `load1` and
`cpu_share` of every row are in the CSVs, and their ranges are printed under the table.
Where a CSV holds several rows of one cell, the last one counts (a re-measurement is
appended); a row that did not finish shows its status.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys

CUBES = (1, 3, 5, 8, 9)
ENVS = (64, 256)
BACKENDS = ("host", "mjx")
AGENT_NAMES = {"physics": "physics", "ppo": "PPO", "crl": "CRL"}


def read(path: str) -> list[dict]:
    if not os.path.exists(path):
        raise SystemExit(f"{path}: no such CSV (write it with `python -m repro bench-env` / "
                         "`python -m repro bench`)")
    with open(path) as f:
        return list(csv.DictReader(f))


def cells(rows: list[dict]) -> dict:
    """(agent, backend, N, envs) -> the last PD-5 row of that cell (default solver 4/8)."""
    out = {}
    for r in rows:
        if r.get("control") != "pd" or r.get("pd_steps") != "5":
            continue
        if r.get("solver_iterations", "4") != "4" or r.get("ls_iterations", "8") != "8":
            continue
        out[(r["agent"], r["backend"], int(r["num_cubes"]), int(r["num_envs"]))] = r
    return out


def rate(row: dict | None, per_cpu: bool) -> float | None:
    if row is None or row.get("status", "ok") != "ok" or not row.get("decisions_per_s"):
        return None
    value = float(row["decisions_per_s"])
    if per_cpu:
        share = float(row["cpu_share"])
        return value / share if share > 0 else None
    return value


def fmt(row: dict | None, value: float | None) -> str:
    if row is None:
        return "not measured"
    if value is None:
        return row.get("status") or "no rate"
    return f"{value:,.0f}"


def table(groups: list[tuple[str, str, dict]], per_cpu: bool) -> list[str]:
    """groups: (title, agent, cells) per column group."""
    head = ["N", "envs"]
    for title, _, _ in groups:
        head += [f"{title} host", f"{title} MJX", "host/MJX"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---:|" * len(head)]
    for n in CUBES:
        for b in ENVS:
            line = [str(n), str(b)]
            for _, agent, group_cells in groups:
                values = []
                for backend in BACKENDS:
                    row = group_cells.get((agent, backend, n, b))
                    value = rate(row, per_cpu)
                    values.append(value)
                    line.append(fmt(row, value))
                host, mjx = values
                line.append(f"{host / mjx:.1f}x" if host and mjx else "")
            lines.append("| " + " | ".join(line) + " |")
    return lines


def spread(rows: list[dict], column: str) -> str:
    values = [float(r[column]) for r in rows if r.get(column)]
    if not values:
        return "n/a"
    low, high = min(values), max(values)
    return f"{low:g}" if low == high else f"{low:g}-{high:g}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env-csv", default="results/bench/env_sps_cpu.csv")
    p.add_argument("--train-csv", default="results/bench/sps_cpu.csv",
                   help="training rows with the paper's networks")
    p.add_argument("--smoke-csv", default="results/bench/sps_cpu_smoke.csv",
                   help="training rows with the smoke scale's networks (left out if absent)")
    p.add_argument("--per-cpu", action="store_true",
                   help="decisions per CPU-second of the process (rate / cpu_share)")
    args = p.parse_args(argv)
    env_cells, paper_cells = cells(read(args.env_csv)), cells(read(args.train_csv))
    smoke_cells = cells(read(args.smoke_csv)) if os.path.exists(args.smoke_csv) else {}
    groups = [("physics", "physics", env_cells)]
    for suffix, group_cells in (("", paper_cells), (" smoke", smoke_cells)):
        for agent in ("ppo", "crl"):
            if any(key[0] == agent for key in group_cells):
                groups.append((AGENT_NAMES[agent] + suffix, agent, group_cells))
    used = [r for _, _, group_cells in groups for r in group_cells.values()]
    sources = [args.env_csv, args.train_csv] + ([args.smoke_csv] if smoke_cells else [])
    unit = "per CPU-second of the process" if args.per_cpu else "per second (wall clock)"
    print(f"PD-5 decisions {unit}; physics: random actions; PPO/CRL: one training iteration "
          "after a warm-up one (compile excluded), paper networks; 'smoke': the smoke "
          "scale's networks.\n")
    print("\n".join(table(groups, args.per_cpu)))
    devices = sorted({r["device"] for r in used})
    versions = sorted({f"jax {r['jax']}, mujoco {r['mujoco']}" for r in used})
    print(f"\nDevice {', '.join(devices)} ({spread(used, 'cpu_count')} cores), "
          f"{'; '.join(versions)}; load1 {spread(used, 'load1')}, "
          f"cpu_share {spread(used, 'cpu_share')}. Source: {', '.join(sources)}.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
