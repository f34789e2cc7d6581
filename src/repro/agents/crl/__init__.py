"""Contrastive RL and StableCRL as one agent (paper Sections 3, 4.1-4.3).

- `config`: `CRLConfig` (BuilderBench defaults) and `config_for(experiment, scale)`;
  StableCRL is `repetition_factor=12, entropy_cost=0.01`, StableCRL-Scaled adds 32 x 1024
  residual towers.
- `buffer`: the ring trajectory buffer and O(batch) truncated-geometric future-goal sampling
  with in-trajectory negatives.
- `networks`: phi(s, a), psi(g) and the tanh-Gaussian actor pi(a | s, psi(g)).
- `losses`: InfoNCE + logsumexp^2, the actor loss, and the critic diagnostics of Figure 4.
- `train`: `make_agent(cfg) -> repro.agents.base.Agent`.
"""
