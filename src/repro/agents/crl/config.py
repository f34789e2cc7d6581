"""CRL and StableCRL hyperparameters: BuilderBench's CRL defaults and the task and budget of
one run (paper Sections 3, 4.1-4.3).

StableCRL is this config with `repetition_factor` 12 and `entropy_cost` 0.01 (paper Section
4.2); StableCRL-Scaled adds 32 x 1024 residual towers (Section 4.3). The experiment registry
(`repro.registry.experiments`) names those settings. The task, budget, rollout and tower fields are
shared with every agent (`repro.agents.agent_config.AgentConfig`); `config_for(experiment,
scale)` fills them (`agent_config.task_fields`, where a scale's reductions are applied) and
adds the experiment's CRL settings.

Defaults and where they come from: the Args dataclass and training loop of BuilderBench's
`crl.py` and of the paper authors' `stable_crl.py` (branch `david` of David-Yan1/builderbench
at 6e8d56d, read through its public mirror github.com/Okyumi/builderbench-stablecrl-dcc):
num_envs 1024, rollout_length 64 (our unroll_length), batch = num_envs = 1024 pairs, one
gradient step per rollout step (64 per iteration: (rollout_length * num_envs) // num_envs),
max_replay_size 10000 and min_replay_size 1000 (time slots per environment), actor and critic
Adam 3e-4, discount 0.99, entropy_cost 0.1, logsumexp_cost 0.1, rep_size 64, towers 4 x 1024
with LayerNorm and swish. Training environments auto-reset to their own first state, and all
of them are hard-reset (fresh starts and goals) every `num_training_step // num_reset_steps`
iterations with num_reset_steps = 50 (`main` of every script), i.e. 61 iterations of 64
decisions at the paper's 2e8 steps and 1024 environments.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from repro.agents.crl.buffer import trajectories_per_batch
from repro.agents.agent_config import AgentConfig, task_fields


@dataclass(frozen=True)
class CRLConfig(AgentConfig):
    """Everything one CRL / StableCRL run needs; frozen, hashable, and recorded in run.json.
    The task, budget, rollout and tower fields are `AgentConfig`'s; these are CRL's own and
    its defaults."""

    hard_reset_interval: int = 61
    """Iterations between hard resets of every training environment (fresh starts and goals);
    0 never. The authors': 3051 // 50 = 61 at 2e8 steps of 1024 x 64."""
    num_envs: int = 1024
    """Parallel environments of the rollout (BuilderBench num_envs)."""
    unroll_length: int = 64
    """Decisions per environment per iteration (BuilderBench rollout_length)."""
    width: int = 1024
    """Units per hidden layer of the actor and both encoders."""

    # --- replay (BuilderBench CRL) ---
    buffer_capacity: int = 10_000
    """Ring buffer time slots per environment (BuilderBench max_replay_size)."""
    min_replay_size: int = 1_000
    """Stored decisions per environment before gradient steps begin (BuilderBench
    min_replay_size); the iterations before it only collect data, and count as env steps."""

    # --- learning (BuilderBench CRL) ---
    batch_size: int = 1024
    """(state, future goal) pairs per gradient step before the r rounding (BuilderBench: num_envs)."""
    gradient_steps_per_iteration: int = 64
    """Gradient steps (one actor and one critic Adam step each) per iteration: BuilderBench
    takes one per rollout step, i.e. one per num_envs environment steps."""
    actor_learning_rate: float = 3e-4
    """Adam step size of the actor."""
    critic_learning_rate: float = 3e-4
    """Adam step size of both encoders."""
    discount: float = 0.99
    """gamma of the future-goal law: offset k has probability proportional to gamma^k."""
    entropy_cost: float = 0.1
    """alpha of the actor loss mean(alpha log pi - Q), fixed (StableCRL: 0.01)."""
    logsumexp_cost: float = 0.1
    """Weight of mean(logsumexp^2) added to the InfoNCE critic loss."""
    repetition_factor: int = 1
    """r of in-trajectory negatives: pairs per trajectory in a batch (StableCRL: 12)."""

    # --- networks (nets.py towers) ---
    rep_size: int = 64
    """Dimension of phi(s, a) and psi(g)."""
    scale_actor_branches: bool = False
    """Residual towers only: the actor's blocks add branch / sqrt(blocks) (stable_crl.py and
    crl-block-pd.py: on by default)."""
    scale_critic_branches: bool = False
    """Residual towers only: both encoders' blocks add branch / sqrt(blocks) (stable_crl.py:
    on; crl-block-pd.py: none)."""

    def __post_init__(self):
        super().__post_init__()
        trajectories_per_batch(self.batch_size, self.repetition_factor)  # raises if B < r
        if not self.unroll_length <= self.buffer_capacity:
            raise ValueError("unroll_length must not exceed buffer_capacity")
        if not 2 <= self.min_replay_size <= self.buffer_capacity:
            raise ValueError("min_replay_size must be in 2 .. buffer_capacity")
        if self.architecture == "residual" and (self.depth < 4 or self.depth % 4):
            raise ValueError(f"residual depth must be a positive multiple of 4, got {self.depth}")

    @property
    def num_trajectories(self) -> int:
        """Trajectories per batch: floor(batch_size / r) (see buffer.trajectories_per_batch)."""
        return trajectories_per_batch(self.batch_size, self.repetition_factor)

    @property
    def buffer_slots(self) -> int:
        """Time slots the run's buffer allocates per environment: buffer_capacity, or fewer
        when the whole run stores fewer decisions per environment (iterations x unroll).
        The ring never wraps in either case, so the run is the same, in less memory."""
        stored = self.num_chunks * self.iterations_per_chunk * self.unroll_length
        return min(self.buffer_capacity, stored)

    @property
    def batch_rows(self) -> int:
        """Rows actually trained on: r * floor(batch_size / r) (1020 for B 1024, r 12)."""
        return self.num_trajectories * self.repetition_factor


def config_for(experiment, scale) -> CRLConfig:
    """The CRL config of `experiment` (repro.registry.experiments.Experiment) at `scale` (Scale):
    BuilderBench's defaults with the shared fields of `task_fields` (task, budget, tower,
    the scale's reductions, e.g. smoke's 16 x 16 rollout, 96-pair batches and 256-slot
    buffer, and a hard-reset interval keeping the authors' 3904 decisions per environment
    between hard resets), the repetition factor and branch scaling of the experiment. A
    capped residual depth is rounded down to a multiple of 4 (at least 4)."""
    if experiment.agent != "crl":
        raise ValueError(f"{experiment.name} is a {experiment.agent!r} experiment, not CRL")
    base = CRLConfig()
    kw = task_fields(experiment, scale, base)
    if experiment.architecture == "residual":
        kw["depth"] = max(4, kw["depth"] - kw["depth"] % 4)
    kw.update(repetition_factor=experiment.repetition_factor,
              scale_actor_branches=experiment.scale_actor_branches,
              scale_critic_branches=experiment.scale_critic_branches)
    return dataclasses.replace(base, **kw)
