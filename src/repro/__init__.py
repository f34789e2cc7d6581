"""repro: replication package for "Scaling the Horizon of Contrastive RL" (Yan et al.).

The package is layered by pipeline stage; a module imports only its own stage and the
stages listed before it in `LAYERS` (tests/test_layers.py enforces it):

- base modules: `contracts` (paths, names, columns), `task` (the env's settings), `atomic`
  (atomic file output), `generated` (generated doc blocks), `_xla_flags`;
- `stacking`: the MJX block-stacking env (paper Section 3);
- `agents`: PPO, CRL and StableCRL, towers, the evaluation protocol;
- `registry`: experiments, scales, figure specs, one run's config;
- `runs`: one run folder (record, state, lock, publishing, checkpoint, metrics);
- `driver`: the host loop that trains, evaluates and renders;
- `pipeline`: aggregate, plots, provenance, status, report captions;
- `gpu` (slots, campaigns, archives) and `bench` (throughput), side by side;
- `docgen`: generators of the docs' generated blocks;
- `cli` (`python -m repro`), on top.
"""

# First, before anything imports JAX: XLA flags are read once, when JAX creates its backends.
from repro import _xla_flags  # noqa: F401  (sets XLA_FLAGS; see its docstring)

__version__ = "0.1.0"

LAYERS: tuple[tuple[str, ...], ...] = (
    ("repro", "repro._xla_flags", "repro.contracts", "repro.task", "repro.atomic", "repro.generated"),
    ("repro.stacking",),
    ("repro.agents",),
    ("repro.registry",),
    ("repro.runs",),
    ("repro.driver",),
    ("repro.pipeline",),
    ("repro.gpu", "repro.bench"),
    ("repro.docgen",),
    ("repro.cli",),
    ("repro.__main__",),
)
"""The stages from the bottom up: a module may import modules of its own entry (a stage
imports its own folder freely; two stages sharing an entry, gpu and bench, not each other)
and of the entries before it, never one after it."""
