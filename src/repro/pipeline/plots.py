"""Figure CSV -> figures/figN.pdf: the paper's panels, axes and legends, drawn with seaborn.

Every training curve is the mean over seeds (a seaborn line) with a +-1 standard deviation
band, read from `results/<scale>/figN.csv` (see `repro.pipeline.aggregate`). Each figure's layout
(`repro.registry.figures`: `Figure.layout`, collected in `LAYOUTS`) says which panels there are,
which metric each shows and which experiments it draws under which legend label; it
follows the paper's captions (paper.md, Figures 1 and 3-8).
Figure 2 (throughput) is drawn from the benchmark table `results/bench/sps.csv` instead.

Each PDF gets a JSON sidecar listing its panels and curves, so that tests and the report
can tell what was drawn (and what was missing) without parsing the PDF.

    python -m repro.pipeline.plots --figure fig6 --scale smoke --csv results/smoke/fig6.csv \
        --out figures/smoke/fig6.pdf --curves figures/smoke/fig6.json
    python -m repro.pipeline.plots --figure fig2 --bench results/bench/sps.csv --out figures/fig2.pdf \
        --curves figures/fig2.json
"""

from __future__ import annotations

import argparse
import glob
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import seaborn as sns  # noqa: E402

from repro import contracts  # noqa: E402
from repro.atomic import atomic_write_json  # noqa: E402
from repro.registry.experiments import EXPERIMENTS, SCALES  # noqa: E402
from repro.registry.figures import FIG4_DISTANCE_RATIO, METRIC_LABELS, SPECS, Layout, Panel  # noqa: E402

RATES = {"success", "easy_success", "critic_accuracy", "shortcut_accuracy"}
"""Metrics in [0, 1], drawn on a fixed 0-1 axis so that panels compare at a glance."""

BENCH_COLUMNS = list(contracts.FIGURE2_COLUMNS)
"""Columns of results/bench/sps.csv (written by `python -m repro bench`) that Figure 2 reads."""

LAYOUTS: dict[str, Layout] = {name: spec.layout for name, spec in SPECS.items() if spec.trained}
"""Figure -> its layout (`repro.registry.figures.Figure.layout`), for every figure drawn from runs."""


def curve_label(layout: Layout, experiment: str, panel: Panel | None = None) -> str:
    """The legend label of an experiment's curve: the panel's name for it, the task's
    control where the panel or the layout labels by control, the layout's name for it, the
    registry's label, or the experiment's name, in that order."""
    named = dict(panel.labels) if panel is not None else {}
    if experiment in named:
        return named[experiment]
    if (panel is not None and panel.control_labels) or (
            experiment not in layout.labels and layout.control_labels):
        return EXPERIMENTS[experiment].task.control_label
    return layout.labels.get(experiment) or EXPERIMENTS[experiment].label or experiment


def _style():
    sns.set_theme(style="whitegrid", context="paper", font_scale=1.1)


def _palette(layout: Layout) -> dict[str, tuple]:
    labels = list(dict.fromkeys(curve_label(layout, e, p) for p in layout.panels for e in p.experiments))
    return dict(zip(labels, sns.color_palette("colorblind", len(labels))))


def _grid(n_panels: int, ncols: int, panel_size=(4.2, 3.2)):
    nrows = math.ceil(n_panels / ncols)
    if ncols == 1:
        panel_size = (6.0, 4.0)
    fig, axes = plt.subplots(nrows, ncols, figsize=(panel_size[0] * ncols, panel_size[1] * nrows + 0.9),
                             squeeze=False)
    for ax in axes.flat[n_panels:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:n_panels])


def _legend(fig, axes) -> float:
    """One legend under the panels; returns the fraction of the height it takes."""
    handles: dict[str, object] = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, handle)
        if ax.get_legend() is not None:
            ax.get_legend().remove()
    if not handles:
        return 0.02
    ncol = max(1, min(len(handles), int(fig.get_figwidth() // 1.9)))
    rows = math.ceil(len(handles) / ncol)
    fig.legend(list(handles.values()), list(handles), loc="lower center", ncol=ncol,
               frameon=False, bbox_to_anchor=(0.5, 0.0))
    return (0.28 * rows + 0.15) / fig.get_figheight()


def draw_training_figure(figure: str, table: pd.DataFrame, scale: str = "") -> tuple[plt.Figure, dict]:
    """Draw a training figure from its CSV; returns the figure and a record of its curves."""
    layout = LAYOUTS[figure]
    palette = _palette(layout)
    _style()
    fig, axes = _grid(len(layout.panels), layout.ncols)
    record = {"figure": figure, "scale": scale, "panels": [], "curves": 0, "missing": []}
    seed_counts: list[int] = []
    notes: dict[str, None] = {}  # diverged seeds, in drawing order
    for ax, panel in zip(axes, layout.panels):
        drawn = []
        for experiment in panel.experiments:
            label = curve_label(layout, experiment, panel)
            curve = table[(table["experiment"] == experiment) & (table["metric"] == panel.metric)]
            curve = curve.sort_values("env_steps")
            if curve.empty:
                record["missing"].append({"panel": panel.title, "experiment": experiment})
                continue
            dashed = layout.dashed if panel.dashed is None else panel.dashed
            style = "--" if experiment in dashed else "-"
            sns.lineplot(data=curve, x="env_steps", y="mean", ax=ax, label=label,
                         color=palette[label], linestyle=style, errorbar=None)
            ax.fill_between(curve["env_steps"], curve["mean"] - curve["std"],
                            curve["mean"] + curve["std"], color=palette[label], alpha=0.2,
                            linewidth=0)
            seed_counts += list(curve["n_seeds"])
            diverged = sorted({int(s) for cell in curve.get("diverged", pd.Series(dtype=object)).dropna()
                               for s in str(cell).split()})
            for seed in diverged:
                notes.setdefault(f"{experiment} seed {seed}", None)
            drawn.append({"experiment": experiment, "label": label, "dashed": style == "--",
                          "points": int(len(curve)), "n_seeds": int(curve["n_seeds"].max()),
                          "min_seeds": int(curve["n_seeds"].min()), "diverged_seeds": diverged})
        if not drawn:
            ax.text(0.5, 0.5, "no runs yet", transform=ax.transAxes, ha="center", va="center")
        ax.set_title(panel.title)
        ax.set_xlabel("environment steps")
        ax.set_ylabel(METRIC_LABELS.get(panel.metric, panel.metric))
        ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 0))
        if panel.log_y and drawn:
            ax.set_yscale("log")
        elif panel.metric in RATES:
            ax.set_ylim(-0.03, 1.03)
        record["panels"].append({"title": panel.title, "metric": panel.metric, "curves": drawn})
        record["curves"] += len(drawn)
    bottom = _legend(fig, axes)
    seeds = f"{min(seed_counts)}-{max(seed_counts)}" if seed_counts else "0"
    if seed_counts and min(seed_counts) == max(seed_counts):
        seeds = str(seed_counts[0])
    title = f"{figure} (scale: {scale or '?'}; mean \u00b1 1 std over {seeds} seeds)"
    # Say where the band is narrower than the seeds would support: a point of one seed has
    # no band (its std is empty), a diverged seed repeats its last finite value.
    if seed_counts and min(seed_counts) < 2:
        title += "; no band where a point has 1 seed"
    if notes:
        title += "\ndiverged, last finite value carried: " + ", ".join(notes)
    record["diverged"] = list(notes)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, bottom, 1, 0.97 if not notes else 0.94))
    return fig, record


# ---------------------------------------------------------------- Figure 2


def draw_throughput_figure(bench: pd.DataFrame, renders: list[str]) -> tuple[plt.Figure, dict]:
    """Figure 2: rendered scenes (left, when present) and training SPS against N (right).

    SPS is agent decisions per second during training (the `sps` of metrics.csv), one line
    per (agent, backend): PPO and CRL, MJX (ours) solid and host-stepped MuJoCo (the
    original BuilderBench architecture) dashed. Where several rows share a point (e.g.
    several num_envs), the fastest is drawn; a row without a rate (out of memory) is an x.
    """
    lacking = [c for c in BENCH_COLUMNS if c not in bench.columns]
    if lacking:
        raise ValueError(f"the benchmark table lacks columns {lacking}; expected {BENCH_COLUMNS}")
    _style()
    rows = bench[bench["agent"].isin(["ppo", "crl"])].copy()
    rows["control_label"] = [("raw" if c == "raw" else f"PD-{int(n)}")
                             for c, n in zip(rows["control"], rows["pd_steps"])]
    controls = list(dict.fromkeys(rows["control_label"]))
    n_left = 1 if renders else 0
    n_panels = n_left + max(len(controls), 1)
    fig, axes = _grid(n_panels, n_panels, panel_size=(6.0, 4.0))
    record = {"figure": "fig2", "panels": [], "curves": 0, "renders": renders}
    if renders:
        left = axes[0]
        images = [plt.imread(p) for p in renders[:4]]
        left.imshow(np.concatenate([im[..., :3] for im in _same_height(images)], axis=1))
        left.set_axis_off()
        left.set_title("scenes")
    palette = dict(zip(["ppo", "crl"], sns.color_palette("colorblind", 2)))
    for ax, control in zip(axes[n_left:], controls):
        sub = rows[rows["control_label"] == control]
        drawn = []
        for (agent, backend), group in sub.groupby(["agent", "backend"], sort=True):
            rate = group.groupby("num_cubes")["decisions_per_s"].max().sort_index()
            ok = rate.dropna()
            label = f"{agent.upper()}, {'MJX' if backend == 'mjx' else 'host MuJoCo'}"
            style = "-" if backend == "mjx" else "--"
            if not ok.empty:
                sns.lineplot(x=ok.index.to_numpy(), y=ok.to_numpy(), ax=ax, label=label,
                             color=palette.get(agent), linestyle=style, marker="o", errorbar=None)
            failed = rate.index[rate.isna()].to_numpy()
            if len(failed):
                ax.scatter(failed, [ok.min() if not ok.empty else 1.0] * len(failed), marker="x",
                           color=palette.get(agent), label=f"{label}: out of memory")
            drawn.append({"agent": agent, "backend": backend, "points": int(len(ok)),
                          "out_of_memory": [int(n) for n in failed]})
        ax.set_yscale("log")
        ax.set_xlabel("number of cubes N")
        ax.set_ylabel("training steps per second")
        ax.set_title(f"training throughput ({control})")
        record["panels"].append({"title": control, "curves": drawn})
        record["curves"] += sum(1 for d in drawn if d["points"])
    bottom = _legend(fig, axes[n_left:])
    devices = ", ".join(sorted(set(map(str, bench["device"]))))
    fig.suptitle(f"fig2 (device: {devices})", fontsize=10)
    fig.tight_layout(rect=(0, bottom, 1, 0.96))
    return fig, record


def _same_height(images):
    height = min(im.shape[0] for im in images)
    return [im[:height] for im in images]


# ---------------------------------------------------------------- CLI


def scale_problem(scale: str, csv: str, out: str) -> str | None:
    """Why a training figure of `scale` must not be drawn from `csv` into `out`: the scale
    is required, and a known scale named in either path (results/<scale>/figN.csv,
    figures/<scale>/figN.pdf) must be this one."""
    if scale not in SCALES:
        return f"--scale {scale!r}: a training figure needs its scale, one of {', '.join(SCALES)}"
    for flag, path in (("--csv", csv), ("--out", out)):
        named = [part for part in Path(path).parts[:-1] if part in SCALES]
        if named and named[-1] != scale:
            return f"{flag} {path} is of scale {named[-1]}, not {scale}: refusing to mix scales"
    return None


def _save(fig, record, out: str, curves: str | None, png: str | None = None):
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    scale = record.get("scale")
    # No creation date: a figure rebuilt from the same CSV is the same bytes, so a rebuild
    # of committed figures leaves the tree clean.
    fig.savefig(out, metadata={"Title": record["figure"], "CreationDate": None,
                               "Subject": f"scale {scale}" if scale else "benchmark"})
    if png:
        Path(png).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(png, dpi=110, metadata={"Title": record["figure"],
                                            "Description": f"scale {scale}" if scale else "benchmark"})
    plt.close(fig)
    if curves:
        atomic_write_json(curves, record)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m repro.pipeline.plots", description=__doc__.split("\n")[0])
    parser.add_argument("--figure", required=True, choices=["fig2", *LAYOUTS])
    parser.add_argument("--csv", help="figure CSV (training figures)")
    parser.add_argument("--scale", default="",
                        help="scale of the figure CSV (training figures): checked against the "
                             "CSV's and the PDF's paths, shown in the title and PDF metadata")
    parser.add_argument("--bench", help="benchmark table (fig2)")
    parser.add_argument("--renders", default=f"{contracts.RESULTS}/{contracts.BENCH}/render_*.png",
                        help="glob of rendered scenes for fig2's left panel (optional)")
    parser.add_argument("--out", required=True, help="PDF to write")
    parser.add_argument("--curves", help="JSON sidecar recording the panels and curves drawn")
    parser.add_argument("--png", help="also write the figure as a PNG (for pages such as the README)")
    args = parser.parse_args(argv)

    if args.figure == "fig2":
        if not args.bench or not Path(args.bench).is_file():
            print(f"Figure 2 is drawn from {args.bench or contracts.BENCH_CSV}, which does not "
                  "exist yet. It is written by `python -m repro bench` (the throughput benchmark, "
                  "run on a GPU); run that first, or leave fig2 out of the targets. Nothing was "
                  "drawn.", file=sys.stderr)
            return 2
        fig, record = draw_throughput_figure(pd.read_csv(args.bench), sorted(glob.glob(args.renders)))
    else:
        if not args.csv:
            parser.error("--csv is required for training figures")
        problem = scale_problem(args.scale, args.csv, args.out)
        if problem:
            parser.error(problem)
        fig, record = draw_training_figure(args.figure, pd.read_csv(args.csv), args.scale)
    _save(fig, record, args.out, args.curves, args.png)
    print(f"{args.out}: {record['curves']} curves", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
