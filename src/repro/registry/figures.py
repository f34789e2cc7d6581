"""The figures: each one spec (`Figure`) holding its experiments, its plot layout and its
caption, which everything that builds, plots, captions or documents a figure reads.

- `repro.registry.experiments` derives `FIGURES` (figure -> experiments), `ALL_FIGURES` and
  `DEFAULT_FIGURES` from `SPECS`, and checks that every experiment named exists; the
  Snakefile and the rules read those;
- `repro.pipeline.plots` draws `Figure.layout` (`LAYOUTS` is derived), `repro.pipeline.captions` shows
  `Figure.caption` in the report (`CAPTIONS`, `section`);
- `python -m repro.docgen.config_schema` writes config/schema.yaml's figure enum from `SPECS`.

A figure is written as one function (`@_figure()`): its name is the figure's, its
docstring the caption, and it returns the experiments and the layout. Adding a figure is
one such function (docs/extending.md, "A figure").

This module imports nothing of the package (no JAX, no matplotlib): the registry and the
Snakefile read it at every start. A layout names experiments by their registry names and
legend labels by text; the registry's own labels and task labels are looked up where the
figure is drawn (`repro.pipeline.plots`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

CPU_CUBES = 2
"""Cubes of the cpu scale's trend runs (cpu_trends): the paper's smallest task is 3 cubes
(Figure 1), but on the 2-core CPU one 3-cube run needs about 17 minutes to reach 0.3 easy
success (issue 25's table), more than the whole scale's hour allows for nine arms."""

METRIC_LABELS = {
    "success": "success rate",
    "easy_success": "easy success rate",
    "reward": "reward",
    "critic_accuracy": "critic accuracy",
    "shortcut_accuracy": "shortcut accuracy",
    "distance_ratio": "distance ratio (representation space)",
    "raw_distance_ratio": "distance ratio (raw goal space)",
}
"""Axis and panel names of the metrics the figures draw."""

FIG4_DISTANCE_RATIO = "raw_distance_ratio"
"""The distance ratio Figure 4 draws: the one whose magnitudes match the paper's text (see
the report's caption)."""


@dataclass(frozen=True)
class Panel:
    """One axes: a metric against environment steps for a few experiments."""

    title: str
    metric: str
    experiments: tuple[str, ...]
    log_y: bool = False
    labels: tuple[tuple[str, str], ...] = ()
    """(experiment, legend label) where this panel names an arm otherwise than the layout
    (cpu_trends: one 2-cube CRL run is "r = 1", "CRL" and "PD-5" in different panels)."""
    control_labels: bool = False
    """Label this panel's curves by their task's control ("raw", "PD-1", "PD-5")."""
    dashed: tuple[str, ...] | None = None
    """Curves drawn dashed in this panel; None means the layout's `dashed`."""


@dataclass(frozen=True)
class Layout:
    """A figure's panels on a grid, legend labels and which curves are dashed."""

    panels: tuple[Panel, ...]
    ncols: int
    labels: dict[str, str] = field(default_factory=dict)
    """Legend label per experiment, where it differs from the registry's `label`."""
    control_labels: bool = False
    """Label every curve by its task's control ("raw", "PD-1", "PD-5"; Figures 3 and 4)."""
    dashed: frozenset[str] = frozenset()
    """Reference curves drawn dashed (PPO against the CRL variants)."""

    @property
    def experiments(self) -> set[str]:
        return {e for p in self.panels for e in p.experiments}


@dataclass(frozen=True)
class Figure:
    """One figure: what it plots, how, and what the report says beside it."""

    name: str
    experiments: tuple[str, ...]
    """The experiments whose runs it needs, in the order its tables list them; empty for
    a figure drawn from the benchmark table (fig2)."""
    caption: str
    """The claim it tests and how to read it (report/figure.rst shows it)."""
    layout: Layout | None = None
    """Its panels; None for fig2, drawn from results/bench/sps.csv (`repro.pipeline.plots.draw_fig2`)."""
    beyond_the_paper: bool = False
    """A figure this package adds: the report shows it under "Beyond the paper"."""
    default: bool = True
    """Built by a scale without its own figure list (`Scale.figures`)."""
    title: str = ""
    """The figure's title in words ("Figure 6 at 3 cubes: repetition factor r"), drawn above
    its panels and shown in the report."""
    analogue_of: str | None = None
    """The paper figure this one stands for at a reduced scale (cpu3_fig6 -> fig6): what
    `figures/fig6.pdf` holds when the configured scale plans the analogue, not the figure."""

    def __post_init__(self):
        object.__setattr__(self, "experiments", tuple(self.experiments))
        if self.layout is None and self.experiments:
            raise ValueError(f"{self.name}: a figure with experiments needs a layout")
        if self.layout is not None and self.layout.experiments != set(self.experiments):
            raise ValueError(f"{self.name}: the layout draws {sorted(self.layout.experiments)}, "
                             f"the figure lists {sorted(self.experiments)}; they must be the same")

    @property
    def trained(self) -> bool:
        """Whether it plots training runs (every figure but fig2)."""
        return self.layout is not None


def _horizon(tag: str) -> str:
    return "short horizon (PD-5)" if tag == "pd5" else "long horizon (raw)"


def _per_metric(title: str, metrics, experiments, log_y=()) -> tuple[Panel, ...]:
    """One panel "<title>: <metric>" per metric, each drawing every experiment."""
    return tuple(Panel(f"{title}: {METRIC_LABELS[m]}", m, tuple(experiments), log_y=m in log_y)
                 for m in metrics)


_SPECS: list[Figure] = []


def _figure(title: str, beyond_the_paper: bool = False, default: bool = True,
            analogue_of: str | None = None):
    """Register the figure a function describes: its name is the function's, its caption
    the function's docstring (whitespace joined), and it returns (experiments, layout)."""
    def register(fn):
        experiments, layout = fn()
        _SPECS.append(Figure(fn.__name__, tuple(experiments), " ".join(fn.__doc__.split()),
                             layout, beyond_the_paper=beyond_the_paper, default=default,
                             title=title, analogue_of=analogue_of))
        return fn
    return register


@_figure("Figure 1: StableCRL against PPO and CRL, short and long horizons")
def fig1():
    """Claim (paper Figure 1): StableCRL solves long-horizon block stacking without explicit
    horizon reduction, and is much stronger than CRL. Success rate of PPO (dashed), CRL and
    StableCRL on 3, 4 and 5 cubes, short horizon (PD-5, top) and long horizon (raw actions,
    bottom)."""
    exps = [f"{a}_{n}c_{t}" for n in (3, 4, 5) for t in ("pd5", "raw") for a in ("ppo", "crl", "stablecrl")]
    panels = tuple(Panel(f"{n} cubes, {_horizon(tag)}", "success",
                         tuple(f"{a}_{n}c_{tag}" for a in ("ppo", "crl", "stablecrl")))
                   for tag in ("pd5", "raw") for n in (3, 4, 5))
    return exps, Layout(panels, ncols=3, dashed=frozenset(e for e in exps if e.startswith("ppo_")))


@_figure("Figure 2: training throughput, GPU-native against host-stepped")
def fig2():
    """Claim (paper Figure 2): the MJX environment trains far faster than the host-stepped
    BuilderBench architecture (about 16x for PPO on 3 cubes, 8.7x for CRL on 8 cubes in the
    paper). Training steps per second against the number of cubes, for PPO and CRL on both
    backends; left, rendered scenes when present."""
    return (), None


@_figure("Figure 3: BuilderBench is a horizon problem (4 cubes)")
def fig3():
    """Claim (paper Figure 3): BuilderBench is a horizon problem. Easy success rate (top) and
    reward (bottom) of PPO and CRL on 4 cubes with raw actions, PD-1 and PD-5:
    re-parameterising actions (PD-1) raises reward, and reducing the horizon (PD-5) raises
    success, for both agents."""
    exps = ["ppo_4c_raw", "ppo_4c_pd1", "ppo_4c_pd5", "crl_4c_raw", "crl_4c_pd1", "crl_4c_pd5"]
    panels = tuple(Panel(f"{agent.upper()}: {METRIC_LABELS[metric]}", metric,
                         tuple(f"{agent}_4c_{c}" for c in ("raw", "pd1", "pd5")))
                   for metric in ("easy_success", "reward") for agent in ("ppo", "crl"))
    return exps, Layout(panels, ncols=2, control_labels=True)


@_figure("Figure 4: horizon reduction regularises the CRL critic (4 cubes)")
def fig4():
    """Claim (paper Figure 4): horizon reduction implicitly regularises the CRL critic. With
    raw actions the contrastive problem is trivial (distance ratio near 150, shortcut
    accuracy near 100%); PD-1 and PD-5 lower the distance ratio (to about 9 and 2), the
    shortcut accuracy and the critic accuracy. The distance ratio drawn is mean negative
    over mean positive ||s - g|| in raw goal space (cube positions of the anchor against the
    sampled goals), the one whose magnitudes match those numbers; the representation-space
    ratio (the authors' logits_neg / logits_pos) is logged beside it as distance_ratio."""
    exps = ("crl_4c_raw", "crl_4c_pd1", "crl_4c_pd5")
    panels = (Panel("distance ratio", FIG4_DISTANCE_RATIO, exps, log_y=True),
              Panel("shortcut accuracy", "shortcut_accuracy", exps),
              Panel("critic accuracy", "critic_accuracy", exps))
    return exps, Layout(panels, ncols=3, control_labels=True)


@_figure("Figure 5: naive scaling of CRL (4 cubes, PD-5)")
def fig5():
    """Claim (paper Figure 5): naive scaling of CRL fails. Reward and easy success of CRL on 4
    cubes, PD-5, with the default 4 x 1024 MLP (9.8M parameters over actor and critic), a
    residual network of 16 blocks x 256 (the authors' crl-block-pd.py default, 12.8M
    parameters: what the paper calls an equal parameter count) and one of 32 layers (8
    blocks) x 1024 (101M): neither larger network does better."""
    exps = ["crl_4c_pd5", "crl_4c_pd5_res16x256", "crl_4c_pd5_res32x1024"]
    return exps, Layout(_per_metric("4 cubes, PD-5", ("reward", "easy_success"), exps), ncols=2,
                        labels={"crl_4c_pd5": "CRL 4 x 1024 (MLP)"})


@_figure("Figure 6: in-trajectory negatives, repetition factor r (4 cubes, PD-5)")
def fig6():
    """Claim (paper Figure 6): in-trajectory negatives help, and gains saturate at a repetition
    factor of 12. Easy success rate on 4 cubes, PD-5, for r in {1, 2, 6, 12, 48}, PPO
    dashed: r = 1, 2 stay under 20%, r = 6 improves much, r = 12 more, r = 48 adds little."""
    exps = ["crl_4c_pd5", "crl_4c_pd5_r2", "crl_4c_pd5_r6", "crl_4c_pd5_r12", "crl_4c_pd5_r48",
            "ppo_4c_pd5"]
    return exps, Layout((Panel("4 cubes, PD-5", "easy_success", tuple(exps)),), ncols=1,
                        labels={"crl_4c_pd5": "r = 1"}, dashed=frozenset({"ppo_4c_pd5"}))


@_figure("Figure 7: StableCRL ablations (4 cubes, PD-5)")
def fig7():
    """Claim (paper Figure 7): of StableCRL's two changes, the repetition factor (r = 12)
    matters most alone, entropy 0.01 alone is not particularly effective, and both together
    are best. Success and easy success on 4 cubes, PD-5."""
    exps = ["crl_4c_pd5", "crl_4c_pd5_r12", "crl_4c_pd5_ent001", "stablecrl_4c_pd5"]
    return exps, Layout(_per_metric("4 cubes, PD-5", ("success", "easy_success"), exps), ncols=2,
                        labels={"crl_4c_pd5": "CRL", "crl_4c_pd5_r12": "repetition factor 12 alone",
                                "stablecrl_4c_pd5": "StableCRL (both)"})


@_figure("Figure 8: scaling StableCRL")
def fig8():
    """Claim (paper Figure 8): scaling StableCRL to 32 x 1024 residual towers
    (StableCRL-Scaled) helps on the hardest tasks: it alone makes progress on 5 cubes with
    raw actions and beats StableCRL on 6 cubes PD-5, at the cost of variance (lower means on
    some easier tasks). Success rate per task."""
    exps = [f"{v}_{t}" for t in ("4c_pd5", "4c_raw", "5c_pd5", "5c_raw", "6c_pd5")
            for v in ("stablecrl", "stablecrl_scaled")] + ["ppo_5c_raw", "crl_5c_raw"]
    panels = []
    for n, tag in ((4, "pd5"), (4, "raw"), (5, "pd5"), (5, "raw"), (6, "pd5")):
        arms = [f"stablecrl_{n}c_{tag}", f"stablecrl_scaled_{n}c_{tag}"]
        if (n, tag) == (5, "raw"):
            arms += ["ppo_5c_raw", "crl_5c_raw"]
        panels.append(Panel(f"{n} cubes, {_horizon(tag)}", "success", tuple(arms)))
    return exps, Layout(tuple(panels), ncols=3, dashed=frozenset({"ppo_5c_raw"}))


@_figure("Beyond the paper: first-state against fresh auto-resets (4 cubes, PD-5)", beyond_the_paper=True)
def ext_reset():
    """Beyond the paper (no anchor has this figure): the paper explains CRL's failure on long
    horizons by an 'implicit context' shared by consecutive states, which in-trajectory
    negatives remove. The authors' training environments restart a finished episode from its
    own first state (same cubes, same goal), so an environment's episodes share context
    until the periodic hard reset; here CRL and StableCRL on 4 cubes, PD-5, train with that
    first-state auto-reset (solid, the runs of Figures 6-7) and with a fresh start and goal
    at every auto-reset (dashed). Success, easy success, shortcut accuracy and the raw-space
    distance ratio."""
    exps = ["crl_4c_pd5", "crl_4c_pd5_fresh", "stablecrl_4c_pd5", "stablecrl_4c_pd5_fresh"]
    metrics = ("success", "easy_success", "shortcut_accuracy", FIG4_DISTANCE_RATIO)
    return exps, Layout(
        _per_metric("4 cubes, PD-5", metrics, exps, log_y=(FIG4_DISTANCE_RATIO,)), ncols=2,
        labels={"crl_4c_pd5": "CRL, first-state auto-reset",
                "stablecrl_4c_pd5": "StableCRL, first-state auto-reset"},
        dashed=frozenset({"crl_4c_pd5_fresh", "stablecrl_4c_pd5_fresh"}))


@_figure("Positive controls on a CPU: one cube, PD-5", beyond_the_paper=True, default=False)
def cpu_controls():
    """Beyond the paper: positive controls of the cpu scale (not a figure of the paper): PPO
    (dashed, trained on the dense reward), CRL and StableCRL (goals only) on one cube with
    PD-5, native MuJoCo and 2 x 256 towers on a 2-core CPU. Each agent must end far above
    its untrained first evaluation; if one does not, the pipeline is broken, and no analogue
    claim that needs it as a control is judged."""
    exps = ["ppo_1c_pd5", "crl_1c_pd5", "stablecrl_1c_pd5"]
    return exps, Layout(_per_metric("1 cube, PD-5", ("success", "easy_success", "reward"), exps),
                        ncols=3, dashed=frozenset({"ppo_1c_pd5"}))


@_figure("Positive controls on a GPU: 3 cubes, PD-5", beyond_the_paper=True, default=False)
def gpu_controls():
    """Beyond the paper: positive controls of the gpu scale (not a figure of the paper): PPO
    (dashed, trained on the dense reward) and StableCRL (goals only) on the paper's smallest
    task, 3 cubes with PD-5, MJX and the paper's 4 x 1024 towers, for 5M decisions (2.5% of
    the paper's). Success, easy success and reward: each agent must end above its untrained
    first evaluation before a GPU campaign's verdicts mean anything."""
    exps = ["ppo_3c_pd5", "stablecrl_3c_pd5"]
    return exps, Layout(_per_metric("3 cubes, PD-5", ("success", "easy_success", "reward"), exps),
                        ncols=3, dashed=frozenset({"ppo_3c_pd5"}))


@_figure("Figures 6, 1 and 3 at 2 cubes on a CPU", beyond_the_paper=True, default=False)
def cpu_trends():
    """Beyond the paper: the trends of Figures 6, 1 and 3 at 2 cubes (PD-5 unless said), the
    smallest task that separates the arms within a CPU budget of about an hour for the whole
    scale (the paper's smallest is 3 cubes). Top: easy success and success of CRL with
    repetition factor r = 1, 2, 12 (entropy 0.1; PPO dashed), and of PPO, CRL and StableCRL
    (r = 12, entropy 0.01). Bottom: easy success and reward of PPO and CRL with raw actions,
    PD-1 and PD-5. Analogues of the paper's claims, judged as such
    (paper_checks/cpu_analogues.py); they test the trends at 2 cubes, not the paper's
    numbers."""
    n = CPU_CUBES
    exps = ([f"{a}_{n}c_{t}" for a in ("ppo", "crl") for t in ("raw", "pd1", "pd5")]
            + [f"stablecrl_{n}c_pd5", f"crl_{n}c_pd5_r2", f"crl_{n}c_pd5_r12"])
    sweep = (f"crl_{n}c_pd5", f"crl_{n}c_pd5_r2", f"crl_{n}c_pd5_r12", f"ppo_{n}c_pd5")
    versus = (f"ppo_{n}c_pd5", f"crl_{n}c_pd5", f"stablecrl_{n}c_pd5")
    named = ((f"crl_{n}c_pd5", "r = 1"), (f"ppo_{n}c_pd5", "PPO"))
    panels = (
        Panel(f"Fig. 6 at {n} cubes, PD-5: r", "easy_success", sweep, labels=named),
        Panel(f"Fig. 6 at {n} cubes, PD-5: r", "success", sweep, labels=named),
        Panel(f"Fig. 1 at {n} cubes, PD-5", "easy_success", versus),
        Panel(f"Fig. 1 at {n} cubes, PD-5", "success", versus),
    ) + tuple(
        Panel(f"Fig. 3 at {n} cubes: {agent.upper()}", metric,
              tuple(f"{agent}_{n}c_{c}" for c in ("raw", "pd1", "pd5")), control_labels=True,
              dashed=())
        for agent in ("ppo", "crl") for metric in ("easy_success", "reward")
    )
    return exps, Layout(panels, ncols=4, dashed=frozenset({f"ppo_{n}c_pd5"}))


@_figure("Figure 1 at 3 cubes: StableCRL against PPO and CRL (PD-5)", beyond_the_paper=True, default=False,
         analogue_of="fig1")
def cpu3_fig1():
    """Beyond the paper's budget: Figure 1's 3-cube PD-5 panel on a 2-core CPU (the cpu3
    scale). PPO (dashed, trained on the dense reward), CRL (r = 1, entropy 0.1) and StableCRL
    (r = 12, entropy 0.01) on the paper's own smallest task, with native MuJoCo and 2 x 256
    towers for 2.56M decisions (1.3% of the paper's). Success, easy success and reward; the
    paper's Figure 1 claims judged at this budget and network size (paper_checks)."""
    exps = ["ppo_3c_pd5", "crl_3c_pd5", "stablecrl_3c_pd5"]
    return exps, Layout(_per_metric("3 cubes, PD-5", ("success", "easy_success", "reward"), exps),
                        ncols=3, dashed=frozenset({"ppo_3c_pd5"}))


@_figure("Figure 7 at 3 cubes: StableCRL ablations (PD-5)", beyond_the_paper=True, default=False,
         analogue_of="fig7")
def cpu3_fig7():
    """Beyond the paper's budget: Figure 7's ablation on the paper's own 3-cube PD-5 task on a
    2-core CPU (the cpu3 scale; the paper's Figure 7 is at 4 cubes). CRL (r = 1, entropy 0.1),
    each of StableCRL's two changes alone (r = 12; entropy 0.01) and both (StableCRL), with
    native MuJoCo and 2 x 256 towers for 2.56M decisions. Success and easy success."""
    exps = ["crl_3c_pd5", "crl_3c_pd5_r12", "crl_3c_pd5_ent001", "stablecrl_3c_pd5"]
    return exps, Layout(_per_metric("3 cubes, PD-5", ("success", "easy_success"), exps), ncols=2,
                        labels={"crl_3c_pd5": "CRL", "stablecrl_3c_pd5": "StableCRL (both)"})


@_figure("Figure 6 at 3 cubes: in-trajectory negatives, repetition factor r (PD-5)",
         beyond_the_paper=True, default=False, analogue_of="fig6")
def cpu3_fig6():
    """Beyond the paper's budget: Figure 6's repetition-factor sweep on the paper's own 3-cube
    PD-5 task on a 2-core CPU (the cpu3 scale; the paper's Figure 6 is at 4 cubes). Easy
    success and success of CRL (entropy 0.1) for r in {1, 2, 6, 12, 48}, PPO dashed, with
    native MuJoCo and 2 x 256 towers for 2.56M decisions. At the cpu3 batch of 256 pairs,
    r = 48 leaves about 5 trajectories per batch (the paper's 1024 about 21)."""
    exps = ["crl_3c_pd5", "crl_3c_pd5_r2", "crl_3c_pd5_r6", "crl_3c_pd5_r12", "crl_3c_pd5_r48",
            "ppo_3c_pd5"]
    return exps, Layout(_per_metric("3 cubes, PD-5", ("easy_success", "success"), exps), ncols=2,
                        labels={"crl_3c_pd5": "r = 1", "crl_3c_pd5_r12": "r = 12",
                                "ppo_3c_pd5": "PPO"},
                        dashed=frozenset({"ppo_3c_pd5"}))


@_figure("Figure 3 at 3 cubes: CRL under raw actions, PD-1 and PD-5", beyond_the_paper=True,
         default=False, analogue_of="fig3")
def cpu3_fig3():
    """Beyond the paper's budget: Figure 3's CRL panels on the paper's own smallest task, 3
    cubes, on a 2-core CPU (the cpu3 scale; the paper's Figure 3 is at 4 cubes). Easy success
    and reward of CRL with raw actions, PD-1 and PD-5, native MuJoCo and 2 x 256 towers for
    2.56M decisions: PD-1 should raise reward over raw, and PD-5 success over PD-1. PPO's raw
    and PD-1 arms are not trained at this scale (PPO does not learn 3 cubes at this budget)."""
    exps = ["crl_3c_raw", "crl_3c_pd1", "crl_3c_pd5"]
    return exps, Layout(_per_metric("CRL, 3 cubes", ("easy_success", "reward"), exps), ncols=2,
                        control_labels=True)


@_figure("Figure 4 at 3 cubes: the CRL critic under raw actions, PD-1 and PD-5",
         beyond_the_paper=True, default=False, analogue_of="fig4")
def cpu3_fig4():
    """Beyond the paper's budget: Figure 4's critic diagnostics at 3 cubes on a 2-core CPU (the
    cpu3 scale). Raw-space distance ratio, shortcut accuracy and critic accuracy of CRL with
    raw actions, PD-1 and PD-5: horizon reduction should lower all three."""
    exps = ("crl_3c_raw", "crl_3c_pd1", "crl_3c_pd5")
    panels = (Panel("distance ratio", FIG4_DISTANCE_RATIO, exps, log_y=True),
              Panel("shortcut accuracy", "shortcut_accuracy", exps),
              Panel("critic accuracy", "critic_accuracy", exps))
    return exps, Layout(panels, ncols=3, control_labels=True)


SPECS: dict[str, Figure] = {f.name: f for f in _SPECS}
"""Every figure, in the order the registry, the schema and the docs list them. Figure 2
(throughput) comes from `repro bench`; ext_reset is not in the paper (fresh against
first-state auto-resets); cpu_controls (the agents learning one cube) and cpu_trends
(Figures 1, 3 and 6's arms at CPU_CUBES cubes) are the cpu scale's."""


def get(name: str) -> Figure:
    """The spec of a figure; unknown names raise a ValueError listing the allowed ones."""
    try:
        return SPECS[name]
    except KeyError:
        raise ValueError(f"unknown figure {name!r}; allowed: {', '.join(SPECS)}") from None
