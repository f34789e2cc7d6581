"""repro: replication package for "Scaling the Horizon of Contrastive RL" (Yan et al.)."""

__version__ = "0.1.0"
