"""The experiment registry: every run of every figure, as explicit frozen configs.

An `Experiment` says *what* is trained (agent, task, network, StableCRL knobs); a `Scale`
says *how much* (steps, evaluations, seeds, smoke-sized networks). A scale changes budgets,
never the algorithm. Agent hyperparameters (batch sizes, learning rates, ...) live beside
each agent (`repro.agents.<agent>.config`), and `repro.registry.config.resolve(name, scale)` joins
the three into the one config a run is trained and recorded with (`repro.registry.config.RunConfig`).

Runs shared by several figures are one entry: `crl_4c_pd5` serves Figures 3, 4, 5, 6 and 7.

Choices the paper leaves open are written next to the entries they concern (`why=`), and
collected in `CHOICES` so that `python -m repro list` and the README can show them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Mapping

from repro import contracts, task as task_module
from repro.registry import figures
from repro.agents.agent_config import REFERENCE_ENV_STEPS
from repro.contracts import AgentName, Architecture
from repro.registry.figures import CPU_CUBES
from repro.task import Task

REFERENCE_EARLY_TERMINATION = {
    "ppo.py": True,
    "ppo_pd.py": False,
    "crl.py": False,  # the mirror's post-BuilderBench crl.py (9b18a4d); BuilderBench's own: True
    "crl_pd.py": False,
    "stable_crl.py": False,
    "crl-block-pd.py": False,
}
"""env_early_termination as each of the authors' training scripts defaults it (Args): the
newest authors' version of each file in the mirror (Okyumi/builderbench-stablecrl-dcc).
`crl.py` there is the post-BuilderBench rewrite (9b18a4d; it takes a repetition_factor, as
stable_crl.py) with early termination off; the copy of BuilderBench's original crl.py
(4a275cf) had it on. `ppo.py` of the same commit keeps it on."""


@dataclass(frozen=True)
class Experiment:
    """One trained setting of the paper."""

    name: str
    agent: AgentName
    """"ppo" (reward-based reference) or "crl" (CRL and StableCRL are one agent)."""
    task: Task
    """The env's settings (`repro.task.Task`): cubes, control, PD-n, goal, auto-reset mode,
    early termination (`experiment()` sets it from the authors' script for the setting)."""
    architecture: Architecture = "mlp"
    """"mlp" (BuilderBench tower) or "residual" (Wang et al. 2025)."""
    depth: int | None = None
    """Hidden layers of every tower; None means the agent's default (PPO 4, CRL 4)."""
    width: int | None = None
    """Units per hidden layer; None means the agent's default (PPO 256, CRL 1024)."""
    repetition_factor: int = 1
    """r of in-trajectory negatives: each trajectory contributes r pairs per batch (CRL only)."""
    entropy_cost: float | None = None
    """Entropy coefficient; None means the agent's default (PPO 0.02, CRL 0.1)."""
    scale_actor_branches: bool = False
    """Residual towers: the actor's blocks add branch / sqrt(blocks) (CRL only)."""
    scale_critic_branches: bool = False
    """Residual towers: both encoders' blocks add branch / sqrt(blocks) (CRL only)."""
    paper_seeds: int = 3
    """Seeds at paper scale (3, or 10 for StableCRL-Scaled as in Figure 8)."""
    label: str = ""
    """Legend label in the figures."""
    why: str = ""
    """Reason for any choice the paper leaves unstated."""

    def __post_init__(self):
        if not isinstance(self.task, Task):
            raise ValueError(f"{self.name}: task must be a repro.task.Task, got {self.task!r}")
        for what, allowed in (("agent", contracts.AGENTS), ("architecture", contracts.ARCHITECTURES)):
            if getattr(self, what) not in allowed:
                raise ValueError(f"{self.name}: unknown {what} {getattr(self, what)!r}; "
                                 f"allowed: {', '.join(allowed)}")
        if self.repetition_factor < 1:
            raise ValueError(f"{self.name}: repetition_factor must be >= 1")
        if self.agent == "ppo" and self.repetition_factor != 1:
            raise ValueError(f"{self.name}: repetition_factor is a CRL setting")
        if self.agent == "ppo" and (self.scale_actor_branches or self.scale_critic_branches):
            raise ValueError(f"{self.name}: residual branch scaling is a CRL setting")

    def to_dict(self) -> dict:
        """The JSON form run.json records (the task as a mapping)."""
        return contracts.to_record(self)

    @classmethod
    def from_dict(cls, fields: Mapping) -> "Experiment":
        """The experiment a `to_dict` wrote, or a run.json of the layout before the task was
        one value (the task's fields among the experiment's, `early_termination` None for
        the authors' default): read as `experiment(**fields)` reads them. Unknown fields
        raise a ValueError naming the allowed ones."""
        if "task" not in fields:  # the layout before tasks: read as experiment() reads it
            fields = dict(fields)
            if fields.get("early_termination", False) is None:
                del fields["early_termination"]
            return experiment(**fields)
        return contracts.from_record(cls, task_module.nest(fields))


def experiment(**fields) -> Experiment:
    """An Experiment from flat fields: the task's (`repro.task.FIELDS`) and the
    experiment's own. Without `early_termination` the task takes the default of the
    authors' script for the setting (`REFERENCE_EARLY_TERMINATION`, `reference_script`)."""
    task_fields, own = task_module.split(fields)
    names = {f.name for f in dataclasses.fields(Experiment)} - {"task"}
    unknown = set(own) - names
    if unknown:
        raise ValueError(f"{fields.get('name', '?')}: unknown fields {sorted(unknown)}; allowed: "
                         f"{', '.join(sorted(names | set(task_module.FIELDS)))}")
    try:
        task = Task(**task_fields)
    except ValueError as err:
        raise ValueError(f"{fields.get('name', '?')}: {err}") from None
    exp = Experiment(task=task, **own)
    if "early_termination" in task_fields:
        return exp
    early = REFERENCE_EARLY_TERMINATION[reference_script(exp)]
    return dataclasses.replace(exp, task=dataclasses.replace(task, early_termination=early))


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
    figures: tuple[str, ...] | None = None
    """Figures the pipeline builds at this scale when the config leaves `figures` null;
    None means the paper's figures and ext_reset (the cpu scale names its own)."""
    committed: bool = True
    """Its runs are committed under results/<scale>/runs: the pipeline builds its figures from
    them and trains only when asked (`train: true`); a scale that is not (smoke, paper)
    trains its missing runs by default (config.yaml's `train: null`)."""
    agent_overrides: dict = field(default_factory=dict, hash=False)
    """Agent name -> agent config fields this scale changes (smoke: smaller rollouts and
    replay), applied by every agent's `config_for` after the task and budget. They change
    batch and budget sizes, never the algorithm (losses, coefficients and r are untouched)."""
    doc: str = ""

    def __post_init__(self):
        # run.json holds `figures` as a JSON list; the scale read back must equal the registry's.
        if self.figures is not None:
            object.__setattr__(self, "figures", tuple(self.figures))


CPU_CRL_OVERRIDES: dict = dict(
    # 16 gradient steps of 256 pairs per iteration; 2,000 slots, 200 before learning.
    backend="host", num_envs=64, unroll_length=40, batch_size=256,
    gradient_steps_per_iteration=16, buffer_capacity=2000, min_replay_size=200)
"""CRL's rollout, batch and replay sizes in every CPU scale (`cpu`, `cpu3`): native MuJoCo
(backend=host); batch and budget sizes only (losses, coefficients and r are the registry's)."""

CPU_PPO_MAX_UPDATES = 200
"""The most PPO gradient steps (minibatches x epochs x iterations) a CPU scale's budget may
hold. At 3 cubes PD-5 issue 42's sweep confirmed it (results/bench/ppo_cpu3_sweep.csv,
docs/cpu.md "A fair PPO at cpu3"): 400 steps held the peak on the sweep's seed 0 (317 -> 266)
but on none of seeds 1-4 (369 -> 236, 360 -> 170, 258 -> 143, 332 -> 230), and 1,000-1,600
collapse. Measured first at 2 cubes PD-5 (benchmarks/ppo_cpu_batch_sweep.py, docs/cpu.md "PPO's
batch on a CPU"): at every batch tried, from 64 x 40 decisions in minibatches of 640 to
1024 x 40 in minibatches of 10,240, with 1 to 8 epochs, PPO's evaluation peaks after about
160-350 Adam steps and then collapses (entropy and reward fall, at 2 cubes below the
untrained policy's), whatever the decisions per step; the old cpu batch took 1,280 steps in
its 102,400 decisions. So each CPU scale sizes PPO's batch to its budget (envs, unroll,
minibatches, epochs: never a loss or a coefficient) so that the whole run stays under this
many steps, near where the sweep's curves peak."""


PEAK_TOLERANCE = 0.2
"""A run holds its peak when its last evaluation is within 20% of its best (issue 31's rule
for PPO on a CPU; the sweep and docs/cpu.md's cpu3 table apply it through `holds_peak`)."""


def holds_peak(last: float, peak: float) -> bool:
    """Whether a run's last value is within `PEAK_TOLERANCE` of its best."""
    return last >= (1 - PEAK_TOLERANCE) * peak


def _cpu_overrides(ppo_envs: int, ppo_epochs: int) -> dict:
    """A CPU scale's agent_overrides: CRL's shared sizes; PPO with `ppo_envs` x 40 decisions
    an iteration in 4 minibatches, `ppo_epochs` epochs (its budget's share of
    CPU_PPO_MAX_UPDATES)."""
    return {"ppo": dict(backend="host", num_envs=ppo_envs, unroll_length=40, num_minibatches=4,
                        num_epochs=ppo_epochs),
            "crl": dict(CPU_CRL_OVERRIDES)}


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
            committed=False,
            agent_overrides={
                # BuilderBench's PPO: 2048 envs x 160 decisions, 32 minibatches.
                "ppo": dict(num_envs=16, unroll_length=16, num_minibatches=4),
                # BuilderBench's CRL: 1024 envs x 64 decisions, batch 1024, 64 gradient steps
                # per iteration, 10000 buffer slots, 1000 before learning. 96 pairs >= 48, the
                # largest repetition factor of the registry, keep >= 2 trajectories a batch.
                "crl": dict(num_envs=16, unroll_length=16, batch_size=96,
                            gradient_steps_per_iteration=4, buffer_capacity=256,
                            min_replay_size=32),
            },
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
            env_steps=REFERENCE_ENV_STEPS,
            num_evals=1 + 50,
            eval_episodes=128,
            seeds=None,
            runtime_minutes=720,
            mem_mb=64000,
            committed=False,
            # One before training and the authors' 50 (num_eval_steps, every script).
            doc="the paper's protocol: 2e8 steps, 3 seeds (10 for StableCRL-Scaled)",
        ),
        # Sized on the shared 2-core machine (December 2026, load 7-13 from other work, a
        # vmapped group of 3 seeds getting a fraction of a core): a 2-cube PD-5 CRL group
        # trains at 450-1,500 decisions per second over its 3 seeds (raw actions 1,100-1,400,
        # one cube about 600-1,100), and compiles for 1.5-4.5 minutes, every time: programs
        # that step native MuJoCo through host callbacks never enter JAX's persistent cache.
        # With 2 x 256 towers, CRL on 2 cubes PD-5 (r = 1) reached easy success 0-0.81 per
        # seed at 82k decisions and 0.78-1.0 at 123k (success 0-0.03: the 0.02 m threshold
        # needs several times that); StableCRL on one cube 0.05-0.84 at 61k and 0.34-0.68
        # (final window) at 123k; PPO on one cube 0.81 at 123k (1.0 at 330k). 102,400
        # decisions (40 iterations of 64 envs x 40) is what the scale's twelve groups fit in
        # about an hour, two at a time (65 minutes: docs/cpu.md), where
        # those curves have risen most of the way. 2 x 256 towers (issue 25's measurements: 2.2-4.7k
        # decisions per second alone on the machine) keep the networks a small part of a
        # host-stepped iteration; the BuilderBench rollouts and batches are cut as smoke's
        # are (batch and budget sizes, never the algorithm: losses, coefficients and r are
        # the registry's).
        Scale(
            name="cpu",
            env_steps=102_400,
            num_evals=9,
            # 64 episodes (the paper: 128): an evaluation of 3 x 128 PD-5 episodes took about
            # 20 s of a group's time here, a third of its training; seeds, not episodes,
            # dominate the spread of a final mean.
            eval_episodes=64,
            seeds=3,
            max_width=256,
            max_depth=2,
            runtime_minutes=30,
            mem_mb=8000,
            figures=("cpu_controls", "cpu_trends"),
            # PPO: 8 iterations (one per evaluation) of 320 x 40, 4 minibatches x 4 epochs =
            # 128 steps (the old 64 x 40 x 8 epochs took 1,280 and collapsed after about 40k
            # decisions).
            agent_overrides=_cpu_overrides(ppo_envs=320, ppo_epochs=4),
            doc=("native MuJoCo (backend=host) and 2 x 256 towers, 102,400 decisions, 3 seeds, "
                 "64 evaluation episodes: "
                 "the agents learning on a 2-core CPU and the paper's trends at 2 cubes, as "
                 "analogues"),
        ),
    )
}

# The paper's own smallest task (Figure 1, 3 cubes PD-5) on the cpu scale's machine settings
# (issue 31): native MuJoCo, 2 x 256 towers, CRL's rollout, batch and replay, 64 evaluation
# episodes. A one-seed probe of StableCRL's settings reached easy success 0.03 at 1.0M
# decisions and 0.27-0.31 at 2.3-2.5M (about 17 minutes alone on the 2-core machine), so the
# budget is 1,000 CRL iterations of 64 envs x 40 decisions, 11 evaluations (one every 100
# iterations); 5 seeds (the minimum for CRL and StableCRL).
SCALES["cpu3"] = dataclasses.replace(
    SCALES["cpu"],
    name="cpu3",
    env_steps=2_560_000,
    num_evals=11,
    seeds=5,
    runtime_minutes=90,
    figures=("cpu3_fig6", "cpu3_fig1", "cpu3_fig3", "cpu3_fig4", "cpu3_fig7"),
    # PPO: 50 iterations of 1,280 x 40, 4 minibatches x 1 epoch = 200 steps.
    agent_overrides=_cpu_overrides(ppo_envs=1280, ppo_epochs=1),
    doc=("the paper's 3-cube PD-5 task (Figure 1) on native MuJoCo with 2 x 256 towers, "
         "2.56M decisions (1.3% of the paper's), 5 seeds, 64 evaluation episodes"),
)


def budget_label(scale: str) -> str:
    """'2 x 256 towers, 1.3% of the paper's steps': the network cap and budget fraction a
    verdict at a reduced scale is about."""
    sc, paper = SCALES[scale], SCALES["paper"]
    return (f"{sc.max_depth} x {sc.max_width} towers, "
            f"{100 * sc.env_steps / paper.env_steps:.1f}% of the paper's steps")


def _stablecrl(**kw) -> dict:
    """StableCRL = CRL + r = 12 in-trajectory negatives + entropy 0.01 (paper Section 4.2)."""
    return dict(agent="crl", repetition_factor=12, entropy_cost=0.01, **kw)


WHY_SCALED_BRANCHES = (
    "32 x 1024 residual towers = 8 blocks (stable_crl.py's block architecture, num_blocks 8); "
    "the actor's branches scaled by 1 / sqrt(8), the encoders' not, as the authors' residual "
    "script crl-block-pd.py does (the same towers as Figure 5's 32 x 1024 arm, so Figure 8 "
    "adds only StableCRL's r = 12 and entropy 0.01 to them). Scaling the encoders too "
    "(scale_critic_residual_by_depth) appears only in copies of stable_crl.py edited in the "
    "mirror; run it with --set scale_critic_branches=true")
"""Why StableCRL-Scaled scales the actor's residual branches and not the critic's."""


def _scaled(**kw) -> dict:
    """StableCRL-Scaled: 32 x 1024 residual towers (8 blocks), the actor's branches scaled by
    1 / sqrt(8) and the encoders' not (WHY_SCALED_BRANCHES), 10 seeds (paper Section 4.3,
    Figure 8)."""
    return _stablecrl(architecture="residual", depth=32, width=1024, paper_seeds=10,
                      scale_actor_branches=True, scale_critic_branches=False,
                      why=WHY_SCALED_BRANCHES, **kw)


def reference_script(exp: "Experiment") -> str:
    """The authors' training script that runs this setting (for its defaults)."""
    if exp.agent == "ppo":
        return "ppo.py" if exp.task.control == "raw" else "ppo_pd.py"
    if exp.repetition_factor > 1 or exp.entropy_cost is not None:
        return "stable_crl.py"
    if exp.architecture == "residual":
        return "crl-block-pd.py"
    return "crl.py" if exp.task.control == "raw" else "crl_pd.py"


def _entries() -> list[Experiment]:
    out: list[Experiment] = []
    add = lambda **kw: out.append(experiment(**kw))  # noqa: E731

    # Figure 1 (and Figure 8's reference curves): PPO, CRL, StableCRL on 3, 4, 5 cubes,
    # short horizon (PD-5) and long horizon (raw).
    for n in (3, 4, 5):
        for control, tag in (("pd", "pd5"), ("raw", "raw")):
            add(name=f"ppo_{n}c_{tag}", agent="ppo", num_cubes=n, control=control, label="PPO",
                why="Figure 1 shows 3-5 cubes; raw is the paper's 'long horizon'")
            add(name=f"crl_{n}c_{tag}", agent="crl", num_cubes=n, control=control, label="CRL")
            add(name=f"stablecrl_{n}c_{tag}", num_cubes=n, control=control, label="StableCRL",
                **_stablecrl())

    # Sanity runs outside the figures: one cube, the easiest task (a quick check of a GPU box).
    add(name="ppo_1c_pd5", agent="ppo", num_cubes=1, label="PPO",
        why="not in a figure: the one-cube check that PPO learns at all")
    add(name="crl_1c_pd5", agent="crl", num_cubes=1, label="CRL",
        why="not in a figure: the one-cube check that CRL learns at all")
    add(name="stablecrl_1c_pd5", num_cubes=1, label="StableCRL",
        why="the cpu scale's positive control for StableCRL (cpu_controls)", **_stablecrl())

    # Figure 3/4: PD-1 (re-parameterised action space without horizon reduction).
    why34 = "the paper does not say which cube count Figures 3-4 use; 4 cubes is the count of Figures 5-7"
    add(name="ppo_4c_pd1", agent="ppo", num_cubes=4, control="pd", pd_steps=1, label="PPO", why=why34)
    add(name="crl_4c_pd1", agent="crl", num_cubes=4, control="pd", pd_steps=1, label="CRL", why=why34)

    # Figure 5: naive scaling of CRL on 4 cubes PD-5 (the authors' crl-block-pd.py, whose
    # defaults are num_blocks 16, hidden_dim 256: 16 blocks of four layers, not 16 layers).
    add(name="crl_4c_pd5_res16x256", agent="crl", num_cubes=4, architecture="residual", depth=64,
        width=256, scale_actor_branches=True, label="CRL 16 x 256 (residual)",
        why=("'16 x 256' is what crl-block-pd.py runs by default: 16 residual blocks of four "
             "Dense layers (depth 64 here) at width 256; with 4 cubes (obs 53, goal 12, "
             "action 5, rep 64) that is 12,816,010 parameters (actor 4,276,746, critic "
             "8,539,264) against 9,806,986 (actor 3,288,074, critic 6,518,912) for the 4 x 1024 "
             "MLP (x1.31), while 16 layers (4 blocks) would have 3,268,234 (x0.33): the "
             "paper's 'equal parameter count' is the closer 16 blocks. The script scales the "
             "actor's branches by 1 / sqrt(blocks) and not the encoders'"))
    add(name="crl_4c_pd5_res32x1024", agent="crl", num_cubes=4, architecture="residual", depth=32,
        width=1024, scale_actor_branches=True, label="CRL 32 x 1024 (residual)",
        why=("32 layers at width 1024 = 8 blocks (the depth the paper gives StableCRL-Scaled, "
             "stable_crl.py's num_blocks 8), run through crl-block-pd.py: actor branches "
             "scaled by 1 / sqrt(8), encoders not; 101,300,362 parameters with 4 cubes"))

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

    # Beyond the paper (ext_reset): fresh auto-resets against the authors' first-state ones
    # (the first_state arms are crl_4c_pd5 and stablecrl_4c_pd5).
    why_reset = ("not in the paper: a finished environment draws a new start and goal instead "
                 "of restarting from its own first state, which removes the 'implicit context' "
                 "shared by consecutive episodes of one environment (paper Section 4.1)")
    add(name="crl_4c_pd5_fresh", agent="crl", num_cubes=4, auto_reset="fresh",
        label="CRL, fresh auto-reset", why=why_reset)
    add(name="stablecrl_4c_pd5_fresh", num_cubes=4, auto_reset="fresh",
        label="StableCRL, fresh auto-reset", why=why_reset, **_stablecrl())

    # Beyond the paper (cpu_trends, the cpu scale): the arms of Figures 1, 3 and 6 at
    # CPU_CUBES cubes, where a 2-core CPU can train them (Figure 6's entropy cost as why6).
    n = CPU_CUBES
    why_cpu = (f"not in the paper: Figures 1, 3 and 6's arms at {n} cubes, which a 2-core CPU "
               "trains in minutes (the cpu scale), for analogues of the paper's claims")
    for agent in ("ppo", "crl"):
        for control, steps, tag in (("raw", 5, "raw"), ("pd", 1, "pd1"), ("pd", 5, "pd5")):
            add(name=f"{agent}_{n}c_{tag}", agent=agent, num_cubes=n, control=control,
                pd_steps=steps, label=agent.upper(), why=why_cpu)
    add(name=f"stablecrl_{n}c_pd5", num_cubes=n, label="StableCRL", why=why_cpu, **_stablecrl())
    for r in (2, 12):
        add(name=f"crl_{n}c_pd5_r{r}", agent="crl", num_cubes=n, repetition_factor=r,
            label=f"r = {r}", why=f"{why_cpu}; {why6}")

    # Beyond the paper's budget (cpu3_fig7, the cpu3 scale): Figure 7's two single-change arms
    # on the paper's own 3-cube task (CRL is crl_3c_pd5; both changes is stablecrl_3c_pd5).
    why7 = ("Figure 7's ablation at 3 cubes, which a 2-core CPU trains in the cpu3 scale's "
            "budget (the paper's Figure 7 is at 4 cubes)")
    add(name="crl_3c_pd5_r12", agent="crl", num_cubes=3, repetition_factor=12,
        label="repetition factor 12 alone", why=f"{why7}; {why6}")
    add(name="crl_3c_pd5_ent001", agent="crl", num_cubes=3, entropy_cost=0.01,
        label="entropy 0.01 alone", why=why7)

    # Beyond the paper's budget (cpu3_fig6, cpu3_fig3, cpu3_fig4, the cpu3 scale): Figure 6's
    # repetition sweep and Figures 3-4's PD-1 arm on the paper's own 3-cube task (r = 1 is
    # crl_3c_pd5, r = 12 crl_3c_pd5_r12, raw actions crl_3c_raw: Figure 1's arms).
    why3 = ("Figures 3, 4 and 6 at 3 cubes, which a 2-core CPU trains in the cpu3 scale's "
            "budget (the paper's are at 4 cubes)")
    for r in (2, 6, 48):
        add(name=f"crl_3c_pd5_r{r}", agent="crl", num_cubes=3, repetition_factor=r,
            label=f"r = {r}", why=f"{why3}; {why6}")
    add(name="crl_3c_pd1", agent="crl", num_cubes=3, control="pd", pd_steps=1, label="CRL",
        why=why3)
    return out


EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in _entries()}

FIGURES: dict[str, list[str]] = {name: list(spec.experiments) for name, spec in figures.SPECS.items()
                                 if spec.trained}
"""Figure -> the experiments it plots, from the figure specs (`repro.registry.figures.SPECS`, where
each figure's experiments, layout and caption are one entry). Figure 2 (throughput) comes
from `repro bench` and plots no experiment."""

ALL_FIGURES = tuple(figures.SPECS)
DEFAULT_FIGURES = tuple(name for name, spec in figures.SPECS.items() if spec.default)
"""Figures a scale without its own list (`Scale.figures`) builds."""

CHOICES: dict[str, str] = {
    "fig3/fig4 cube count": "4 cubes: the count of Figures 5-7 (the paper does not say)",
    "fig1 horizons": "3, 4, 5 cubes with PD-5 (short) and raw (long)",
    "fig8 tasks": "4 and 5 cubes PD-5 and raw, 6 cubes PD-5; PPO and CRL at 5 cubes raw for 'only'",
    "fig5 32 x 1024": "8 residual blocks (32 layers) of width 1024, the depth the paper gives "
                      "StableCRL-Scaled, with crl-block-pd.py's branch scaling (actor only)",
    "StableCRL-Scaled branch scaling": "actor branches / sqrt(8), encoders unscaled "
                                       "(crl-block-pd.py); --set scale_critic_branches=true "
                                       "scales the encoders too (mirror-edited stable_crl.py)",
    "hard resets at reduced budgets": "every 3904 decisions per environment (CRL) or 1920 "
                                      "(PPO), the authors' interval at 2e8 steps, rather than "
                                      "50 per run whatever the budget",
}
"""Choices the paper and the authors' code leave open, with what this package does."""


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


def figures_for(scale: str) -> list[str]:
    """Figures the pipeline builds at a scale when the config's `figures` is null."""
    sc = get_scale(scale)
    return list(sc.figures if sc.figures is not None else DEFAULT_FIGURES)


def figure_at(scale: str, name: str) -> str:
    """The figure of `scale` that `figures/<name>.pdf` holds: `name` itself when the scale
    plans it, else the scale's analogue of that paper figure (cpu3: fig6 -> cpu3_fig6). A name
    the scale has no figure for is a ValueError listing the names it has."""
    planned = figures_for(scale)
    if name in planned or (name == "fig2" and name in ALL_FIGURES):
        return name
    for figure in planned:
        if figures.SPECS[figure].analogue_of == name:
            return figure
    raise ValueError(f"scale {scale!r} has no figure {name!r}; its figures: "
                     f"{', '.join(figure_names(scale))} (other scales: --config scale=...; "
                     f"every figure: {', '.join(ALL_FIGURES)})")


def configured_figure(scale: str, name: str) -> str:
    """A name of the config's `figures` list at `scale`: the scale's figure for it
    (`figure_at`), else any figure of the registry by its own name (the config names it
    outright: `--config scale=smoke figures=[cpu_controls]` trains that figure's arms at smoke
    budgets). Only a name no figure has is a ValueError, listing the allowed ones."""
    try:
        return figure_at(scale, name)
    except ValueError:
        if name in ALL_FIGURES:
            return name
        raise


def figure_names(scale: str) -> list[str]:
    """The names `figure_at` takes at `scale`: its figures and the paper figures they stand for."""
    planned = figures_for(scale)
    aliases = [figures.SPECS[f].analogue_of for f in planned if figures.SPECS[f].analogue_of]
    return list(dict.fromkeys(planned + aliases))


def seeds_for(experiment: str, scale: str) -> list[int]:
    """Seeds trained for an experiment at a scale: 0 .. n-1."""
    exp, sc = get_experiment(experiment), get_scale(scale)
    return list(range(sc.seeds if sc.seeds is not None else exp.paper_seeds))


def experiments_for(figure: str) -> list[str]:
    """Experiments a figure plots (fig2 plots none: it is drawn from the benchmark); an
    unknown figure is a ValueError naming the allowed ones."""
    return list(figures.get(figure).experiments)


def figures_of(experiment: str) -> list[str]:
    """Figures that plot an experiment."""
    return [f for f, exps in FIGURES.items() if experiment in exps]


def _check_registry() -> None:
    """Every figure's experiments exist, and so does every figure a scale names."""
    for figure, names in FIGURES.items():
        unknown = [e for e in names if e not in EXPERIMENTS]
        if unknown:
            raise ValueError(f"figure {figure} names unknown experiments {unknown} "
                             "(repro.registry.figures.SPECS; add them to repro.registry.experiments._entries)")
    for scale in SCALES.values():
        unknown = sorted(set(scale.figures or ()) - set(ALL_FIGURES))
        if unknown:
            raise ValueError(f"scale {scale.name} names unknown figures {unknown}; allowed: "
                             f"{', '.join(ALL_FIGURES)}")


_check_registry()
