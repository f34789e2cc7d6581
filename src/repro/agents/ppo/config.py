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
from dataclasses import dataclass

from repro.agents.agent_config import AgentConfig, task_fields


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
    reward_scaling: float = 1.0
    """Multiplier of the dense reward before GAE (1: the reward as the environment gives it)."""
    max_grad_norm: float | None = None
    """Global gradient-norm clip; None means none (Brax's PPO default)."""

    # --- networks (nets.py towers) ---
    layer_norm: bool = False
    """LayerNorm in the MLP tower (BuilderBench's PPO towers are plain swish MLPs)."""
    min_std: float = 0.001
    """Floor of the pre-tanh Gaussian's standard deviation (softplus(raw) + min_std)."""

    def __post_init__(self):
        super().__post_init__()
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
