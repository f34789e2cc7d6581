"""The agents: PPO (`ppo/`) and CRL / StableCRL (`crl/`), each networks, losses and a
pure `make_agent(cfg, env)`; the shared config fields (`agent_config`), the agent table
(`registry`), rollout envs and resets (`base`, `resets`), the towers (`nets`) and the
evaluation protocol every agent shares (`evaluation`).

May import: the base modules and `repro.stacking` (through its protocol only).
"""
