"""Figure 2 from the committed GPU measurements: training decisions per second against the
number of cubes, MJX's JAX implementation and its Warp implementation on the GPU against
native MuJoCo stepped on the same kind of machine's CPU threads (left), and the physics
ceiling of both implementations (right).

    python benchmarks/warp_fig2.py        # results/bench/fig2_sps_h100.csv, figures/fig2.{pdf,png}

The table gathers the rows of the calls' own CSVs (each row keeps the device, commit and
versions that made it; `impl` is filled from `backend` for rows written before the column
existed); nothing is typed in. Where several rows share a point, the latest call's is
drawn. The host rows are 2026-12-25_warp_b's (native MuJoCo on the 16 cores of the H100
machine that ran the Warp rows, the same lease), the GPU rows 2026-12-25_warp's (one H100);
the footer names the call folders each line comes from.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from repro import contracts  # noqa: E402
from repro.pipeline import plots  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CALLS = ROOT / "results" / "bench" / "gpu_calls"
TRAINING = [  # oldest first: a later row replaces an earlier one at the same point
    CALLS / "2026-12-21" / "call1_sps_gpu.csv",
    CALLS / "2026-12-21" / "call3_sps_gpu.csv",
    CALLS / "2026-12-25_warp" / "callB_sps_warp.csv",
    CALLS / "2026-12-25_warp_b" / "call12_sps_host.csv",  # the host rows of the Warp rows' machine kind
]
PHYSICS = [CALLS / "2026-12-25_warp" / "callB_env_sps_warp.csv"]
MARKERS = {"mjx_warp": "o", "mjx": "s", "host": "^"}
STYLE = {contracts.BENCH_IMPLS[b]: (plots.FIG2_BACKENDS[b][1], marker,
                                    plots.FIG2_BACKENDS[b][0] + ("" if b == "host" else ", GPU"))
         for b, marker in MARKERS.items()}
"""impl -> (line style, marker, label): each backend's name and line style are the pipeline's
Figure 2's (`repro.pipeline.plots.FIG2_BACKENDS`)."""
COLOURS = {"ppo": "#0072B2", "crl": "#D55E00"}
ENV_CUBES = (3, 4, 8)
"""The scenes the physics ceiling was asked for (benchmarks/warp_call.sh's ENV_CUBES)."""


def rows_of(paths) -> list[dict]:
    rows = []
    for order, path in enumerate(paths):
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                row.setdefault("impl", None)
                row["impl"] = row["impl"] or contracts.BENCH_IMPLS[row["backend"]]
                row["source"] = str(path.relative_to(ROOT))
                row["order"] = order
                rows.append(row)
    return rows


def latest(rows, key) -> dict:
    points = {}
    for row in sorted(rows, key=lambda r: r["order"]):
        if row.get("status", "ok") == "ok" and row.get("decisions_per_s"):
            points[key(row)] = row
    return points


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--table", default=str(ROOT / "results" / "bench" / "fig2_sps_h100.csv"))
    p.add_argument("--out", default=str(ROOT / "figures" / "fig2.pdf"))
    args = p.parse_args(argv)
    training = latest(rows_of(TRAINING), lambda r: (r["agent"], r["impl"], int(r["num_cubes"])))
    physics = latest(rows_of(PHYSICS), lambda r: (r["impl"], int(r["num_envs"]), int(r["num_cubes"])))
    columns = list(contracts.BENCH_COLUMNS) + ["source"]
    with open(args.table, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        w.writerows(training[k] for k in sorted(training))

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    for agent in ("ppo", "crl"):
        for impl, (line, marker, label) in STYLE.items():
            pts = sorted((n, float(r["decisions_per_s"])) for (a, i, n), r in training.items()
                         if a == agent and i == impl)
            if pts:
                host = impl == "native-mujoco"
                left.plot(*zip(*pts), line, marker=marker, color=COLOURS[agent],
                          markersize=10 if host else 6, markerfacecolor="none" if host else COLOURS[agent],
                          label=f"{agent.upper()}, {label}")
    left.set(yscale="log", xlabel="number of cubes N", ylabel="training decisions per second",
             title="training throughput (PD-5)")
    for impl in ("mjx-warp", "mjx-jax"):
        for envs, shade in ((2048, 0.55), (16384, 1.0)):
            pts = sorted((n, float(r["raw_steps_per_s"])) for (i, e, n), r in physics.items()
                         if i == impl and e == envs)
            if pts:
                line, marker, label = STYLE[impl]
                right.plot(*zip(*pts), line, marker=marker, alpha=shade, color="#009E73" if impl == "mjx-warp" else "#555555",
                           label=f"{label.split(',')[0]}, {envs} worlds")
    missing = sorted({int(n) for n in ENV_CUBES} - {n for *_, n in physics})
    if missing:
        right.text(0.98, 0.5, "\n".join(f"{n} cubes: no row (call B's Warp run failed)" for n in missing),
                   transform=right.transAxes, ha="right", fontsize=7)
    right.set(yscale="log", xlabel="number of cubes N", ylabel="raw control steps per second",
              title="physics ceiling (random PD-5 actions)")
    for ax in (left, right):
        ax.set_xticks(sorted({n for *_, n in training} | {n for *_, n in physics}))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    devices = sorted({r["device"] for r in [*training.values(), *physics.values()]})
    commits = sorted({r["commit"][:7] for r in [*training.values(), *physics.values()]})
    fig.suptitle("Figure 2: MJX on the GPU (JAX and Warp) against native MuJoCo on the host", fontsize=11)
    calls = {impl: sorted({Path(r["source"]).parent.name for r in [*training.values(), *physics.values()]
                           if r["impl"] == impl}) for impl in STYLE}
    fig.text(0.5, 0.005, f"device: {', '.join(devices)}; commits {', '.join(commits)}; calls (results/bench/gpu_calls): "
             + "; ".join(f"{STYLE[i][2].split(',')[0]} {', '.join(c)}" for i, c in calls.items() if c),
             ha="center", fontsize=7)
    fig.tight_layout(rect=(0, 0.03, 1, 0.95))
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, metadata={"Title": "fig2", "CreationDate": None})
    fig.savefig(Path(args.out).with_suffix(".png"), dpi=110)
    print(f"wrote {args.table}, {args.out} and its PNG")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
