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
import json
import math
import re
import sys
import textwrap
import zlib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import seaborn as sns  # noqa: E402

from repro import contracts  # noqa: E402
from repro.atomic import atomic_write_json  # noqa: E402
from repro.pipeline import run_plan  # noqa: E402
from repro.registry.experiments import EXPERIMENTS, SCALES  # noqa: E402
from repro.registry.figures import FIG4_DISTANCE_RATIO, METRIC_LABELS, SPECS, Layout, Panel  # noqa: E402

RATES = {"success", "easy_success", "critic_accuracy", "shortcut_accuracy"}
"""Metrics in [0, 1], drawn on a fixed 0-1 axis so that panels compare at a glance."""

RANGES: dict[str, tuple[float | None, float | None]] = {
    **{m: (0.0, 1.0) for m in RATES},
    "distance_ratio": (0.0, None),
    "raw_distance_ratio": (0.0, None),
}
"""The values a metric can take, (low, high), None for unbounded: a +-1 sd band is clipped
to them (a rate's band never runs below 0 or above 1). Metrics not named are unbounded."""

X_LABEL = "agent decisions"
"""What the x axis counts: env_steps of metrics.csv, num_envs x unroll_length per
iteration (decisions of the agent; PD-n turns each into n raw control steps)."""

BENCH_COLUMNS = list(contracts.FIGURE2_COLUMNS)
"""Columns of results/bench/sps.csv (written by `python -m repro bench`) that Figure 2 reads."""

LAYOUTS: dict[str, Layout] = {name: spec.layout for name, spec in SPECS.items() if spec.trained}
"""Figure -> its layout (`repro.registry.figures.Figure.layout`), for every figure drawn from runs."""


# ---------------------------------------------------------------- one style per arm

ARM_STYLES: dict[str, tuple[str, str]] = {
    # PPO, the reward-based reference: greys, always dashed; darker the shorter the horizon.
    "ppo_pd5": ("#222222", "--"),
    "ppo_pd1": ("#6e6e6e", "--"),
    "ppo_raw": ("#a8a8a8", "--"),
    # CRL (r = 1, entropy 0.1): blues, darker the shorter the horizon, and one line style
    # per control (PD-5 solid, PD-1 dash-dot, raw dotted) so that the light shades of
    # Figures 3 and 4 stay apart at a glance.
    "crl_pd5": ("#0173b2", "-"),
    "crl_pd1": ("#56b4e9", "-."),
    "crl_raw": ("#9fd3f5", ":"),
    # CRL's repetition factor and entropy, each alone (Figures 6 and 7).
    "crl_pd5_r2": ("#029e73", "-"),
    "crl_pd5_r6": ("#cc78bc", "-"),
    "crl_pd5_r12": ("#c0392b", "-"),
    "crl_pd5_r48": ("#7f4f24", "-"),
    "crl_pd5_ent001": ("#17a2b8", "-"),
    # Bigger CRL towers (Figure 5).
    "crl_pd5_res16x256": ("#9aa51a", "-"),
    "crl_pd5_res32x1024": ("#6a3d9a", "-"),
    # StableCRL (r = 12 and entropy 0.01): oranges; StableCRL-Scaled: purples.
    "stablecrl_pd5": ("#de8f05", "-"),
    "stablecrl_raw": ("#f3c06b", ":"),
    "stablecrl_scaled_pd5": ("#7b3294", "-"),
    "stablecrl_scaled_raw": ("#c2a5cf", ":"),
    # Fresh auto-resets (ext_reset): the first-state arm's colour, dashed.
    "crl_pd5_fresh": ("#0173b2", "--"),
    "stablecrl_pd5_fresh": ("#de8f05", "--"),
}
"""The one home of the figures' colours and line styles: arm (an experiment's name less its
cube count, `arm_of`) -> (colour, line style), the same in every figure. So CRL (r = 1)
is the same blue whether a figure calls it "CRL", "r = 1" or "PD-5", PPO is always a
dashed grey, and no two arms of one panel share a style (tests/test_plots.py). An arm not
named here (an experiment added later) takes a colorblind-palette colour from its name."""


def arm_of(experiment: str) -> str:
    """The arm an experiment is at any cube count: its name less `_<N>c` (crl_3c_pd5_r12 ->
    crl_pd5_r12)."""
    return re.sub(r"_\d+c(?=_|$)", "", experiment)


def arm_style(experiment: str) -> tuple[str, str]:
    """(colour, line style) of an experiment's curve in every figure (`ARM_STYLES`)."""
    arm = arm_of(experiment)
    if arm in ARM_STYLES:
        return ARM_STYLES[arm]
    colours = sns.color_palette("colorblind").as_hex()
    dashed = experiment in EXPERIMENTS and EXPERIMENTS[experiment].agent == "ppo"
    return colours[zlib.crc32(arm.encode()) % len(colours)], "--" if dashed else "-"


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


def _grid(n_panels: int, ncols: int, panel_size=(4.2, 3.2)):
    nrows = math.ceil(n_panels / ncols)
    if ncols == 1:
        panel_size = (6.0, 4.0)
    fig, axes = plt.subplots(nrows, ncols, figsize=(panel_size[0] * ncols, panel_size[1] * nrows + 1.6),
                             squeeze=False)
    for ax in axes.flat[n_panels:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:n_panels])


def _entries(ax) -> list[tuple[str, object]]:
    """(label, handle) of an axes' curves, each label once, in drawing order."""
    entries: dict[str, object] = {}
    for handle, label in zip(*ax.get_legend_handles_labels()):
        entries.setdefault(label, handle)
    return list(entries.items())


def _look(handle) -> tuple:
    """What a legend entry looks like: a line's colour and style (a marker's colours)."""
    if hasattr(handle, "get_linestyle") and hasattr(handle, "get_color"):
        return str(handle.get_color()), str(handle.get_linestyle())
    return tuple(map(tuple, np.asarray(handle.get_facecolor()).tolist()))


def _legend(fig, axes, base: float = 0.0) -> float:
    """One legend under the panels when every panel draws the same curves; else a legend
    under each panel whose curves differ from its left neighbour's (cpu_trends). Returns
    the fraction of the figure's height the figure-level legend takes, drawn above `base`
    (the footer's share of the height)."""
    per_axis = [_entries(ax) for ax in axes]
    for ax in axes:
        if ax.get_legend() is not None:
            ax.get_legend().remove()
    keys = [tuple((label, _look(handle)) for label, handle in entries) for entries in per_axis]
    if not any(keys):
        return 0.02
    if all(k == keys[0] for k in keys if k):
        handles = dict(e for entries in per_axis for e in entries)
        ncol = max(1, min(len(handles), int(fig.get_figwidth() // 1.9)))
        rows = math.ceil(len(handles) / ncol)
        fig.legend(list(handles.values()), list(handles), loc="lower center", ncol=ncol,
                   frameon=False, bbox_to_anchor=(0.5, base))
        return (0.28 * rows + 0.15) / fig.get_figheight()
    ncols = axes[0].get_gridspec().ncols if axes else 1
    for i, (ax, entries) in enumerate(zip(axes, per_axis)):
        if not entries or (i % ncols and keys[i] == keys[i - 1]):
            continue
        ax.legend([h for _, h in entries], [label for label, _ in entries], loc="upper center",
                  bbox_to_anchor=(0.5, -0.22), ncol=min(len(entries), 4), frameon=False,
                  fontsize="small")
    return 0.02


# ---------------------------------------------------------------- the footer


def _share(value: int, paper: int) -> str:
    """2,560,000 of 2e8 -> '1.28%'."""
    return f"{100 * value / paper:.3g}%"


def _sci(value: int) -> str:
    """200000000 -> '2e8'."""
    mantissa, exponent = f"{value:e}".split("e")
    return f"{float(mantissa):g}e{int(exponent)}"


def _cubes(experiments) -> list[int]:
    return sorted({EXPERIMENTS[e].task.num_cubes for e in experiments if e in EXPERIMENTS})


def _cube_text(cubes: list[int]) -> str:
    if not cubes:
        return "? cubes"
    text = ", ".join(map(str, cubes))
    return f"{text} cube{'s' if cubes != [1] else ''}"


def paper_figure(figure: str) -> str | None:
    """The paper figure a figure stands for: its `analogue_of`, itself for a paper figure,
    None for a figure beyond the paper with no paper counterpart (cpu_trends)."""
    spec = SPECS[figure]
    if spec.analogue_of:
        return spec.analogue_of
    return None if spec.beyond_the_paper else figure


def run_manifests(experiments, scale: str, seeds, root) -> dict[str, list[dict]]:
    """Experiment -> the run.json of each planned seed present under `root`."""
    found: dict[str, list[dict]] = {}
    for experiment in experiments:
        for seed in seeds(experiment):
            path = Path(contracts.run_dir(scale, experiment, seed, root)) / contracts.MANIFEST
            try:
                found.setdefault(experiment, []).append(json.loads(path.read_text()))
            except (OSError, ValueError):
                continue
    return found


def _towers(scale, manifests: dict[str, list[dict]]) -> str:
    """Depth x width of the towers drawn: from the runs' configs, else the scale's cap."""
    towers = set()
    for runs in manifests.values():
        for run in runs:
            agent = run.get("config", {}).get("agent", {})
            if "depth" in agent and "width" in agent:
                kind = "" if agent.get("architecture", "mlp") == "mlp" else f" {agent['architecture']}"
                towers.add((agent["depth"], agent["width"], kind))
    if towers:
        return "towers " + ", ".join(f"{d} x {w}{k}" for d, w, k in sorted(towers))
    if scale.max_depth is not None and scale.max_width is not None:
        return f"towers at most {scale.max_depth} x {scale.max_width}"
    return "the paper's towers"


def _commits(manifests: dict[str, list[dict]]) -> str:
    commits = sorted({str(run.get("code", {}).get("commit") or run.get("git_commit") or "")[:7]
                      for runs in manifests.values() for run in runs} - {""})
    if not commits:
        return "commit: no runs"
    shown = ", ".join(commits[:2]) + (f" +{len(commits) - 2}" if len(commits) > 2 else "")
    return f"run{'s' if len(commits) > 1 else ''} of commit{'s' if len(commits) > 1 else ''} {shown}"


def footer(figure: str, scale_name: str, drawn: dict[str, int], runs_root=None,
           seeds: int | None = None) -> str:
    """The line under a training figure: scale, cubes (and the paper figure's), decisions
    per run (and their share of the paper's), towers, seeds present of planned, episodes
    per evaluation and the commit the runs were trained at.

    `drawn` is experiment -> seeds drawn (the most at any point); `runs_root` the results
    folder holding `<scale>/runs/` (their run.json give towers and commits)."""
    spec = SPECS[figure]
    if scale_name not in SCALES:
        return f"scale {scale_name or '?'}"
    scale, paper = SCALES[scale_name], SCALES["paper"]
    cubes = _cubes(spec.experiments)
    cube_text = _cube_text(cubes)
    original = paper_figure(figure)
    if original and original in SPECS and SPECS[original].experiments:
        theirs = _cubes(SPECS[original].experiments)
        if theirs != cubes:
            cube_text += f" (paper's {original}: {_cube_text(theirs)})"

    def plan(experiment):
        try:
            return run_plan.planned_seeds(experiment, scale_name, seeds)
        except (ValueError, KeyError):
            return []

    planned = sum(len(plan(e)) for e in spec.experiments)
    present = sum(min(drawn.get(e, 0), len(plan(e))) for e in spec.experiments)
    per_arm = {len(plan(e)) for e in spec.experiments}
    seeds_text = (f"seeds {present} of {planned} planned"
                  + (f" ({per_arm.pop()} per arm)" if len(per_arm) == 1 else ""))
    manifests = ({} if runs_root is None
                 else run_manifests(spec.experiments, scale_name, plan, runs_root))
    parts = [f"scale {scale_name}", cube_text,
             f"{scale.env_steps:,} decisions per run ({_share(scale.env_steps, paper.env_steps)} "
             f"of the paper's {_sci(paper.env_steps)})",
             _towers(scale, manifests), seeds_text,
             f"{scale.eval_episodes} episodes per evaluation", _commits(manifests)]
    return " \u00b7 ".join(parts)


ABSENT_NAMED = 6
"""The most arms without runs the subtitle names; beyond, it counts them."""


def _absent(layout: Layout, missing: list[dict], drawn: dict[str, int]) -> str:
    """The arms of no run at all: by legend label where the label names one arm of the
    figure (cpu3_fig6: 'r = 2'), else by experiment (Figure 1's 'CRL' is six arms)."""
    gone = list(dict.fromkeys(m["experiment"] for m in missing if m["experiment"] not in drawn))
    if not gone:
        return ""
    if len(gone) > ABSENT_NAMED:
        return f"{len(gone)} of {len(layout.experiments)} arms (their panels say so)"
    owners: dict[str, set] = {}
    for panel in layout.panels:
        for experiment in panel.experiments:
            owners.setdefault(curve_label(layout, experiment, panel), set()).add(experiment)
    names = []
    for experiment in gone:
        label = curve_label(layout, experiment)
        names.append(label if owners.get(label) == {experiment} else experiment)
    return ", ".join(names)


def _wrap(text: str, width: int) -> str:
    return "\n".join(textwrap.wrap(text, width)) if width > 0 else text


def draw_training_figure(figure: str, table: pd.DataFrame, scale: str = "", runs_root=None,
                         seeds: int | None = None) -> tuple[plt.Figure, dict]:
    """Draw a training figure from its CSV; returns the figure and a record of its curves.

    `runs_root` (the results folder: `<runs_root>/<scale>/runs/...`) gives the footer its
    towers and commits; `seeds` is the pipeline's seeds knob (the plan the footer counts)."""
    layout = LAYOUTS[figure]
    spec = SPECS[figure]
    _style()
    fig, axes = _grid(len(layout.panels), layout.ncols)
    record = {"figure": figure, "scale": scale, "title": spec.title or figure, "panels": [],
              "curves": 0, "missing": []}
    seed_counts: list[int] = []
    drawn_seeds: dict[str, int] = {}
    carried: dict[str, dict[int, None]] = {}  # arm -> its diverged seeds, in drawing order
    for ax, panel in zip(axes, layout.panels):
        drawn = []
        for experiment in panel.experiments:
            label = curve_label(layout, experiment, panel)
            curve = table[(table["experiment"] == experiment) & (table["metric"] == panel.metric)]
            curve = curve.sort_values("env_steps")
            if curve.empty:
                record["missing"].append({"panel": panel.title, "experiment": experiment})
                continue
            colour, style = arm_style(experiment)
            sns.lineplot(data=curve, x="env_steps", y="mean", ax=ax, label=label,
                         color=colour, linestyle=style, errorbar=None)
            low, high = RANGES.get(panel.metric, (None, None))
            std = curve["std"].fillna(0.0)
            ax.fill_between(curve["env_steps"], (curve["mean"] - std).clip(lower=low),
                            (curve["mean"] + std).clip(upper=high), color=colour, alpha=0.15,
                            linewidth=0)
            seed_counts += list(curve["n_seeds"])
            drawn_seeds[experiment] = max(drawn_seeds.get(experiment, 0), int(curve["n_seeds"].max()))
            diverged = sorted({int(s) for cell in curve.get("diverged", pd.Series(dtype=object)).dropna()
                               for s in str(cell).split()})
            for seed in diverged:
                carried.setdefault(experiment, {})[seed] = None
            drawn.append({"experiment": experiment, "label": label, "dashed": style == "--",
                          "linestyle": style, "colour": colour, "points": int(len(curve)),
                          "n_seeds": int(curve["n_seeds"].max()),
                          "min_seeds": int(curve["n_seeds"].min()), "diverged_seeds": diverged})
        if not drawn:
            ax.text(0.5, 0.5, "no runs yet", transform=ax.transAxes, ha="center", va="center")
        metric = METRIC_LABELS.get(panel.metric, panel.metric)
        # The panel's title says what it shows: "<title>: <metric>" unless it names the metric
        # already (or is the metric's label cut short: "distance ratio").
        title = (panel.title if metric in panel.title
                 else metric if metric.startswith(panel.title) else f"{panel.title}: {metric}")
        ax.set_title(_wrap(title, int(11 * fig.get_figwidth() / layout.ncols)))
        ax.set_xlabel(X_LABEL)
        ax.set_ylabel(metric)
        ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 0))
        if panel.log_y and drawn:
            ax.set_yscale("log")
            for axis in (ax.yaxis.set_major_formatter, ax.yaxis.set_minor_formatter):
                axis(matplotlib.ticker.LogFormatter(labelOnlyBase=False))  # 2, 5, 20: not 2 x 10^0
        elif panel.metric in RATES:
            ax.set_ylim(-0.03, 1.03)
        record["panels"].append({"title": panel.title, "metric": panel.metric, "curves": drawn})
        record["curves"] += len(drawn)
    subtitle = "mean over seeds, band \u00b11 sd"
    if any(p.metric in RANGES for p in layout.panels):
        subtitle += " clipped to the metric's range"
    # Say where the band is narrower than the seeds would support: a point of one seed has
    # no band (its std is empty), a diverged seed repeats its last finite value.
    if seed_counts and min(seed_counts) < 2:
        subtitle += "; no band where a point has 1 seed"
    absent = _absent(layout, record["missing"], drawn_seeds)
    if absent:
        subtitle += "\nno runs yet: " + absent
    if carried:  # one line per figure: "ppo_2c_pd5 seeds 0, 1, 2; ..."
        subtitle += ("\ndiverged or numeric fault, last value before it carried: "
                     + "; ".join(f"{arm} seed{'s' if len(k) > 1 else ''} {', '.join(map(str, k))}"
                                 for arm, k in carried.items()))
    record["diverged"] = [f"{arm} seed {seed}" for arm, k in carried.items() for seed in k]
    record["footer"] = footer(figure, scale, drawn_seeds, runs_root, seeds)
    foot = _wrap(record["footer"], int(fig.get_figwidth() * 15))
    fig.text(0.5, 0.01, foot, ha="center", va="bottom", fontsize=8, color="#444444")
    foot_h = (0.15 * (foot.count("\n") + 1) + 0.1) / fig.get_figheight()
    bottom = _legend(fig, axes, base=foot_h)
    fig.suptitle(f"{record['title']}\n{subtitle}", fontsize=11)
    fig.tight_layout(rect=(0, bottom + foot_h, 1, 1))  # tight_layout makes room for the suptitle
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
    palette = {"ppo": arm_style("ppo_3c_pd5")[0], "crl": arm_style("crl_3c_pd5")[0]}
    for ax, control in zip(axes[n_left:], controls):
        sub = rows[rows["control_label"] == control]
        drawn = []
        for (agent, backend), group in sub.groupby(["agent", "backend"], sort=True):
            rate = group.groupby("num_cubes")["decisions_per_s"].max().sort_index()
            ok = rate.dropna()
            name, style = FIG2_BACKENDS.get(backend, (backend, ":"))
            label = f"{agent.upper()}, {name}"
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
    fig.suptitle(f"{SPECS['fig2'].title or 'fig2'}\ndevice: {devices}", fontsize=10)
    fig.tight_layout(rect=(0, bottom, 1, 0.96))
    return fig, record


FIG2_BACKENDS = {"mjx": ("MJX (JAX)", "-"), "mjx_warp": ("MJX (Warp)", "-."),
                 "host": ("native MuJoCo, host CPU", "--")}
"""Figure 2's name and line style of each benchmark backend (`contracts.BENCH_IMPLS`), in the
pipeline's figure and in benchmarks/warp_fig2.py."""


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
    parser.add_argument("--runs-root", help="results folder holding SCALE/runs/ (the footer's towers "
                        "and commits; default: the CSV's results folder, results/SCALE/figN.csv)")
    parser.add_argument("--seeds", type=int, help="seeds per experiment, as the pipeline's `seeds` "
                        "(default: the scale's plan), counted in the footer")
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
        runs_root = args.runs_root or str(Path(args.csv).resolve().parent.parent)
        fig, record = draw_training_figure(args.figure, pd.read_csv(args.csv), args.scale,
                                           runs_root=runs_root, seeds=args.seeds)
    _save(fig, record, args.out, args.curves, args.png)
    print(f"{args.out}: {record['curves']} curves", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
