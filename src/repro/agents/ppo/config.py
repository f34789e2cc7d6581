"""PPO hyperparameters: the BuilderBench defaults (docs/agents_reference.md, "PPO") and the
task and budget of one run.

PPO is the paper's reward-based reference (Figures 1, 3, 6 and 8; paper Section 4): it trains
on the dense Hungarian-matched reward, which CRL never sees. The task, budget, rollout and
tower fields are shared with every agent (`repro.agents.agent_config.AgentConfig`);
`config_for(experiment, scale)` fills them from the experiment and the scale
(`agent_config.task_fields`, where a scale's reductions are applied).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar, Literal

from repro.agents.agent_config import AgentConfig, task_fields


LossNormalizer = Literal["updated", "rollout"]
LOSS_NORMALIZERS: tuple[str, ...] = ("updated", "rollout")
"""Values of `PPOConfig.loss_normalizer`."""


class _Choices:
    """A `--set` range of named choices (the interface of `repro.registry.config.Range`)."""

    def __init__(self, choices: tuple[str, ...]):
        self.choices = choices

    def problem(self, value) -> str | None:
        return None if value in self.choices else f"must be one of {', '.join(self.choices)}"

    def describe(self) -> str:
        return "one of " + ", ".join(self.choices)


class _PositiveOrNone:
    """A `--set` range: a finite number > 0, or none."""

    def problem(self, value) -> str | None:
        if value is None:
            return None
        if isinstance(value, bool) or not math.isfinite(value) or value <= 0:
            return "must be a finite number > 0 or none"
        return None

    def describe(self) -> str:
        return "(0, inf) or none"

FAULT_LIMITS = {"approx_kl": 10.0, "policy_loss": 10.0}
"""An update (one PPO iteration) is a numeric fault when any of its losses or its approx_kl
is non-finite, or when one of these metrics' iteration mean exceeds the limit in absolute
value. A working PPO update has approx_kl about 0.001-0.1 (clip 0.3) and, with standardised
advantages, |policy_loss| <= (1 + clip) E|A| ~ 1; the value loss has the reward's scale and
is held to finiteness only. The agent counts such updates in metrics.csv's `numeric_fault`
column, and the done rule (`repro.runs.done_rule.numeric_fault`) applies the same limits to
metrics.csv rows, so runs that predate the column are judged too."""


@dataclass(frozen=True)
class PPOConfig(AgentConfig):
    """Everything one PPO run needs; frozen, hashable, and recorded in run.json. The task,
    budget, rollout and tower fields are `AgentConfig`'s; these are PPO's own and its defaults."""

    hard_reset_interval: int = 12
    """Iterations between hard resets of every rollout environment (fresh starts and
    goals); 0 never. The authors': 610 // 50 = 12 at 2e8 steps of 2048 x 160."""
    num_envs: int = 2048
    """Parallel environments of the rollout."""
    unroll_length: int = 160
    """Decisions per environment per iteration; an iteration is num_envs x unroll_length steps."""
    width: int = 256
    """Units per hidden layer of the policy and value towers."""

    # --- PPO (BuilderBench defaults, docs/agents_reference.md) ---
    num_minibatches: int = 32
    """Minibatches per epoch, each unroll_length / num_minibatches whole time steps of all
    environments (the time axis is permuted, not the transitions)."""
    num_epochs: int = 8
    """Passes over the iteration's transitions (Brax's num_updates_per_batch)."""
    learning_rate: float = 1e-4
    """Adam step size."""
    entropy_cost: float = 0.02
    """Weight of the entropy bonus in the loss."""
    discount: float = 0.99
    """gamma of the return and of GAE."""
    gae_lambda: float = 0.95
    """lambda of generalised advantage estimation (Schulman et al. 2016)."""
    clip_epsilon: float = 0.3
    """Clipping range of the probability ratio in the surrogate objective."""
    value_cost: float = 0.25
    """Weight of the squared value error in the loss (Brax's 0.5 * 0.5)."""
    normalize_advantage: bool = True
    """Standardise advantages over the whole iteration's batch, once before the epochs (the
    authors' learn_step)."""
    normalize_observations: bool = True
    """Running mean/std normalisation of the network input concat(obs, goal)."""
    loss_normalizer: LossNormalizer = "rollout"
    """Which normaliser the update evaluates the policy and value under: "rollout" (the
    statistics the rollout acted with; its data are folded in for the next rollout, so the
    ratio is exactly 1 before the first gradient step) or "updated" (the authors' ppo.py and
    Brax: the statistics with this rollout folded in, while the ratio's denominator was
    taken under the ones it acted with, so the ratio starts away from 1: clip fraction 0.6-0.7
    in the first iteration at the cpu batch). A listed difference (docs/agents_reference.md,
    "PPO's numbers, issue 42")."""
    input_clip: float | None = 10.0
    """Clip of the normalised network input to [-input_clip, input_clip]; None: unclipped,
    as the authors' ppo.py (`Actor.__call__`, `Value.__call__`). An entry that barely moved
    so far (a resting cube's tilt, std ~3e-5 after the first cpu iteration) normalises to
    1e3-1e5 once it moves; the clip keeps it at 10. A listed difference
    (docs/agents_reference.md, "PPO's numbers, issue 42")."""
    reward_scaling: float = 1.0
    """Multiplier of the dense reward before GAE (1: the reward as the environment gives it)."""
    max_grad_norm: float | None = None
    """Global gradient-norm clip; None means none (Brax's PPO default)."""

    # --- networks (nets.py towers) ---
    layer_norm: bool = False
    """LayerNorm in the MLP tower (BuilderBench's PPO towers are plain swish MLPs)."""
    min_std: float = 0.001
    """Floor of the pre-tanh Gaussian's standard deviation (softplus(raw) + min_std)."""

    recorded_before: ClassVar[dict] = {"loss_normalizer": "updated", "input_clip": None}
    """Issue 42 added both: a PPO run recorded before them ran the authors' order, unclipped."""
    field_ranges: ClassVar[dict] = {"loss_normalizer": _Choices(LOSS_NORMALIZERS),
                                    "input_clip": _PositiveOrNone()}
    """`--set` ranges of PPO's own fields that `repro.registry.config.RANGES` does not hold."""

    def __post_init__(self):
        super().__post_init__()
        if self.loss_normalizer not in LOSS_NORMALIZERS:
            raise ValueError(f"loss_normalizer {self.loss_normalizer!r}; allowed: {LOSS_NORMALIZERS}")
        if self.unroll_length % self.num_minibatches:
            raise ValueError(
                f"unroll_length ({self.unroll_length}) must be divisible by num_minibatches "
                f"({self.num_minibatches}): a minibatch is whole time steps across all envs"
            )

    @property
    def minibatch_size(self) -> int:
        """Transitions per minibatch: unroll_length / num_minibatches time steps x num_envs."""
        return self.steps_per_iteration // self.num_minibatches


def config_for(experiment, scale) -> PPOConfig:
    """The PPO config of `experiment` (repro.registry.experiments.Experiment) at `scale` (Scale):
    BuilderBench's defaults with the shared fields of `task_fields` (task, budget, tower,
    the scale's reductions, e.g. smoke's 16 x 16 rollout in 4 minibatches, and a hard-reset
    interval keeping the authors' 1920 decisions per environment between hard resets)."""
    if experiment.agent != "ppo":
        raise ValueError(f"{experiment.name} is a {experiment.agent!r} experiment, not PPO")
    base = PPOConfig()
    return dataclasses.replace(base, **task_fields(experiment, scale, base))
