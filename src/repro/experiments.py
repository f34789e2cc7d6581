"""The experiment registry: every run of every figure, as explicit frozen configs.

An `Experiment` says *what* is trained (agent, task, network, StableCRL knobs); a `Scale`
says *how much* (steps, evaluations, seeds, smoke-sized networks). A scale changes budgets,
never the algorithm. Agent hyperparameters (batch sizes, learning rates, ...) live beside
each agent (`repro.agents.<agent>.config`), and `resolve(name, scale)` joins the three into
the one config a run is trained and recorded with.

Runs shared by several figures are one entry: `crl_4c_pd5` serves Figures 3, 4, 5, 6 and 7.

Choices the paper leaves open are written next to the entries they concern (`why=`), and
collected in `CHOICES` so that `python -m repro list` and the README can show them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

AGENTS = ("ppo", "crl")
CONTROLS = ("raw", "pd")
ARCHITECTURES = ("mlp", "residual")


@dataclass(frozen=True)
class Experiment:
    """One trained setting of the paper."""

    name: str
    agent: Literal["ppo", "crl"]
    """"ppo" (reward-based reference) or "crl" (CRL and StableCRL are one agent)."""
    num_cubes: int
    """Number of cubes N in 1..9; the goal is an N-cube tower."""
    control: Literal["raw", "pd"] = "pd"
    """"raw" forces (long horizon) or "pd" waypoints tracked by the PD controller."""
    pd_steps: int = 5
    """n of PD-n: raw control steps per decision (ignored for raw control)."""
    architecture: Literal["mlp", "residual"] = "mlp"
    """"mlp" (BuilderBench tower) or "residual" (Wang et al. 2025)."""
    depth: int | None = None
    """Hidden layers of every tower; None means the agent's default (PPO 4, CRL 4)."""
    width: int | None = None
    """Units per hidden layer; None means the agent's default (PPO 256, CRL 1024)."""
    repetition_factor: int = 1
    """r of in-trajectory negatives: each trajectory contributes r pairs per batch (CRL only)."""
    entropy_cost: float | None = None
    """Entropy coefficient; None means the agent's default (PPO 0.02, CRL 0.1)."""
    paper_seeds: int = 3
    """Seeds at paper scale (3, or 10 for StableCRL-Scaled as in Figure 8)."""
    label: str = ""
    """Legend label in the figures."""
    why: str = ""
    """Reason for any choice the paper leaves unstated."""

    def __post_init__(self):
        if self.agent not in AGENTS:
            raise ValueError(f"{self.name}: unknown agent {self.agent!r}; allowed: {AGENTS}")
        if self.control not in CONTROLS:
            raise ValueError(f"{self.name}: unknown control {self.control!r}; allowed: {CONTROLS}")
        if self.architecture not in ARCHITECTURES:
            raise ValueError(
                f"{self.name}: unknown architecture {self.architecture!r}; allowed: {ARCHITECTURES}"
            )
        if not 1 <= self.num_cubes <= 9:
            raise ValueError(f"{self.name}: num_cubes must be in 1..9, got {self.num_cubes}")
        if self.repetition_factor < 1:
            raise ValueError(f"{self.name}: repetition_factor must be >= 1")
        if self.agent == "ppo" and self.repetition_factor != 1:
            raise ValueError(f"{self.name}: repetition_factor is a CRL setting")

    @property
    def task(self) -> str:
        """Task label, e.g. "4 cubes, PD-5" or "4 cubes, raw"."""
        ctrl = f"PD-{self.pd_steps}" if self.control == "pd" else "raw"
        return f"{self.num_cubes} cubes, {ctrl}"


@dataclass(frozen=True)
class Scale:
    """A budget: how long each run trains and how it is evaluated."""

    name: str
    env_steps: int
    """Agent decisions per run (num_envs x unroll per iteration), as the paper's 2e8."""
    num_evals: int
    """Evaluations per run (rows of metrics.csv), evenly spaced; the first is before training."""
    eval_episodes: int
    """Episodes per evaluation (the paper: 128)."""
    seeds: int | None
    """Seeds per experiment; None means each experiment's `paper_seeds`."""
    max_width: int | None = None
    """Cap on tower width (smoke only: tiny networks so a CPU run takes seconds)."""
    max_depth: int | None = None
    """Cap on tower depth (smoke only)."""
    episode_steps: int | None = None
    """Raw control steps per episode; None means the task's 100 + 50 N (smoke shortens it)."""
    runtime_minutes: int = 20
    """Wall-time request of one training job on a cluster (SLURM profile)."""
    mem_mb: int = 16000
    """Host memory request of one training job."""
    doc: str = ""


SCALES: dict[str, Scale] = {
    s.name: s
    for s in (
        Scale(
            name="smoke",
            env_steps=4_000,
            num_evals=3,
            eval_episodes=8,
            seeds=2,
            max_width=32,
            max_depth=4,
            episode_steps=60,
            runtime_minutes=10,
            mem_mb=4000,
            doc="seconds per run on a CPU; proves the pipeline, not the science",
        ),
        Scale(
            name="gpu",
            env_steps=5_000_000,
            num_evals=6,
            eval_episodes=128,
            seeds=2,
            runtime_minutes=30,
            mem_mb=32000,
            # Sized to the device leases this package was built with (30 GPU-minutes per
            # session): a few minutes per 3-cube run on one H100, 2.5% of the paper's steps.
            doc="a few minutes per run on one H100 (5e6 steps, 2.5% of the paper's)",
        ),
        Scale(
            name="paper",
            env_steps=200_000_000,
            num_evals=41,
            eval_episodes=128,
            seeds=None,
            runtime_minutes=720,
            mem_mb=64000,
            doc="the paper's protocol: 2e8 steps, 3 seeds (10 for StableCRL-Scaled)",
        ),
    )
}


def _stablecrl(**kw) -> dict:
    """StableCRL = CRL + r = 12 in-trajectory negatives + entropy 0.01 (paper Section 4.2)."""
    return dict(agent="crl", repetition_factor=12, entropy_cost=0.01, **kw)


def _scaled(**kw) -> dict:
    """StableCRL-Scaled: 32 x 1024 residual towers, 10 seeds (paper Section 4.3, Figure 8)."""
    return _stablecrl(architecture="residual", depth=32, width=1024, paper_seeds=10, **kw)


def _entries() -> list[Experiment]:
    out: list[Experiment] = []
    add = lambda **kw: out.append(Experiment(**kw))  # noqa: E731

    # Figure 1 (and Figure 8's reference curves): PPO, CRL, StableCRL on 3, 4, 5 cubes,
    # short horizon (PD-5) and long horizon (raw).
    for n in (3, 4, 5):
        for control, tag in (("pd", "pd5"), ("raw", "raw")):
            add(name=f"ppo_{n}c_{tag}", agent="ppo", num_cubes=n, control=control, label="PPO",
                why="Figure 1 shows 3-5 cubes; raw is the paper's 'long horizon'")
            add(name=f"crl_{n}c_{tag}", agent="crl", num_cubes=n, control=control, label="CRL")
            add(name=f"stablecrl_{n}c_{tag}", num_cubes=n, control=control, label="StableCRL",
                **_stablecrl())

    # Sanity runs outside the figures: one cube, the easiest task (issue 3's GPU check).
    add(name="ppo_1c_pd5", agent="ppo", num_cubes=1, label="PPO",
        why="not in a figure: the one-cube check that PPO learns at all")
    add(name="crl_1c_pd5", agent="crl", num_cubes=1, label="CRL",
        why="not in a figure: the one-cube check that CRL learns at all")

    # Figure 3/4: PD-1 (re-parameterised action space without horizon reduction).
    why34 = "the paper does not say which cube count Figures 3-4 use; 4 cubes is the count of Figures 5-7"
    add(name="ppo_4c_pd1", agent="ppo", num_cubes=4, control="pd", pd_steps=1, label="PPO", why=why34)
    add(name="crl_4c_pd1", agent="crl", num_cubes=4, control="pd", pd_steps=1, label="CRL", why=why34)

    # Figure 5: naive scaling of CRL on 4 cubes PD-5.
    add(name="crl_4c_pd5_res16x256", agent="crl", num_cubes=4, architecture="residual", depth=16,
        width=256, label="CRL 16 x 256 (residual)",
        why="same parameter count as 4 x 1024, traded for depth (Section 4.1)")
    add(name="crl_4c_pd5_res32x1024", agent="crl", num_cubes=4, architecture="residual", depth=32,
        width=1024, label="CRL 32 x 1024 (residual)")

    # Figure 6: repetition factor sweep; r = 1 is crl_4c_pd5 and r = 12 is crl_4c_pd5_r12.
    why6 = ("the paper does not state Figure 6's entropy cost; we keep CRL's 0.1 so r = 1 is plain "
            "CRL and r = 12 is Figure 7's 'repetition factor alone'")
    for r in (2, 6, 12, 48):
        add(name=f"crl_4c_pd5_r{r}", agent="crl", num_cubes=4, repetition_factor=r,
            label=f"r = {r}", why=why6)

    # Figure 7: entropy 0.01 alone (r = 12 alone is crl_4c_pd5_r12; both is stablecrl_4c_pd5).
    add(name="crl_4c_pd5_ent001", agent="crl", num_cubes=4, entropy_cost=0.01,
        label="entropy 0.01 alone")

    # Figure 8: StableCRL-Scaled on the hard tasks, against StableCRL.
    for n, control, tag in ((4, "pd", "pd5"), (4, "raw", "raw"), (5, "pd", "pd5"),
                            (5, "raw", "raw"), (6, "pd", "pd5")):
        add(name=f"stablecrl_scaled_{n}c_{tag}", num_cubes=n, control=control,
            label="StableCRL-Scaled", **_scaled())
    add(name="stablecrl_6c_pd5", num_cubes=6, label="StableCRL", **_stablecrl())
    return out


EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in _entries()}

_F1 = [f"{a}_{n}c_{t}" for n in (3, 4, 5) for t in ("pd5", "raw") for a in ("ppo", "crl", "stablecrl")]

FIGURES: dict[str, list[str]] = {
    "fig1": _F1,
    "fig3": ["ppo_4c_raw", "ppo_4c_pd1", "ppo_4c_pd5", "crl_4c_raw", "crl_4c_pd1", "crl_4c_pd5"],
    "fig4": ["crl_4c_raw", "crl_4c_pd1", "crl_4c_pd5"],
    "fig5": ["crl_4c_pd5", "crl_4c_pd5_res16x256", "crl_4c_pd5_res32x1024"],
    "fig6": ["crl_4c_pd5", "crl_4c_pd5_r2", "crl_4c_pd5_r6", "crl_4c_pd5_r12", "crl_4c_pd5_r48",
             "ppo_4c_pd5"],
    "fig7": ["crl_4c_pd5", "crl_4c_pd5_r12", "crl_4c_pd5_ent001", "stablecrl_4c_pd5"],
    "fig8": [f"{v}_{t}" for t in ("4c_pd5", "4c_raw", "5c_pd5", "5c_raw", "6c_pd5")
             for v in ("stablecrl", "stablecrl_scaled")] + ["ppo_5c_raw", "crl_5c_raw"],
}
"""Figure -> the experiments it plots. Figure 2 (throughput) comes from `repro bench`."""

TRAINED_FIGURES = tuple(FIGURES)
ALL_FIGURES = ("fig1", "fig2", "fig3", "fig4", "fig5", "fig6", "fig7", "fig8")

CHOICES: dict[str, str] = {
    "fig3/fig4 cube count": "4 cubes: the count of Figures 5-7 (the paper does not say)",
    "fig6 entropy cost": "0.1 (CRL default) so r = 1 is plain CRL and r = 12 is Figure 7's 'r alone'",
    "fig1 horizons": "3, 4, 5 cubes with PD-5 (short) and raw (long)",
    "fig8 tasks": "4 and 5 cubes PD-5 and raw, 6 cubes PD-5; PPO and CRL at 5 cubes raw for 'only'",
    "fig5 baseline": "the default 4 x 1024 MLP tower of BuilderBench (crl_4c_pd5)",
}


def get_experiment(name: str) -> Experiment:
    """Look up an experiment; unknown names raise a ValueError listing the allowed ones."""
    try:
        return EXPERIMENTS[name]
    except KeyError:
        raise ValueError(
            f"unknown experiment {name!r}; allowed: {', '.join(sorted(EXPERIMENTS))}"
        ) from None


def get_scale(name: str) -> Scale:
    """Look up a scale; unknown names raise a ValueError listing the allowed ones."""
    try:
        return SCALES[name]
    except KeyError:
        raise ValueError(f"unknown scale {name!r}; allowed: {', '.join(SCALES)}") from None


def seeds_for(experiment: str, scale: str) -> list[int]:
    """Seeds trained for an experiment at a scale: 0 .. n-1."""
    exp, sc = get_experiment(experiment), get_scale(scale)
    return list(range(sc.seeds if sc.seeds is not None else exp.paper_seeds))


def experiments_for(figure: str) -> list[str]:
    """Experiments a figure plots (fig2 plots none: it is drawn from the benchmark)."""
    if figure == "fig2":
        return []
    try:
        return list(FIGURES[figure])
    except KeyError:
        raise ValueError(f"unknown figure {figure!r}; allowed: {', '.join(ALL_FIGURES)}") from None


def figures_of(experiment: str) -> list[str]:
    """Figures that plot an experiment."""
    return [f for f, exps in FIGURES.items() if experiment in exps]


def resolve(experiment: str, scale: str) -> dict:
    """The full config of a run: experiment, scale and the agent's hyperparameters, as a dict.

    The agent module's `config_for(experiment, scale)` returns its frozen config dataclass;
    this dict is what run.json records.
    """
    exp, sc = get_experiment(experiment), get_scale(scale)
    agent_cfg = agent_config(exp, sc)
    return {
        "experiment": dataclasses.asdict(exp),
        "scale": dataclasses.asdict(sc),
        "agent": dataclasses.asdict(agent_cfg),
    }


def agent_config(exp: Experiment, sc: Scale):
    """The agent's frozen config for an experiment at a scale."""
    if exp.agent == "ppo":
        from repro.agents.ppo.config import config_for
    else:
        from repro.agents.crl.config import config_for
    return config_for(exp, sc)


# Sanity of the registry itself: every figure's experiments exist.
for _fig, _exps in FIGURES.items():
    for _e in _exps:
        assert _e in EXPERIMENTS, (_fig, _e)
