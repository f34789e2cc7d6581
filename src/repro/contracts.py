"""The contracts between the pipeline's stages, each written once: where a run and each
table live, which columns each CSV holds, which values a setting may take, and when a run
counts as done.

Every module that writes or reads one of these imports it from here (the CLI, the
Snakefile and its rules, the run-folder modules, aggregate, plots, report, bench,
paper_checks), so a
change here is a change everywhere, and a test that compares two of them compares one
thing with itself only where that is true.

- **Paths**: a run folder is `<root>/<scale>/runs/<experiment>/seed<k>` (`run_dir`), the
  root a folder named `results`; its path names the run, and `parse_run_path` reads it back, refusing any other path with the
  layout it expected. A figure's CSV is `<root>/<scale>/<figure>.csv`, the claims table
  `<root>/<scale>/claims.csv`, the provenance table `<root>/<scale>/provenance.csv`, the
  throughput table `<root>/bench/sps.csv`.
- **Schemas**: metrics.csv begins with `SHARED_COLUMNS`; a figure CSV has `FIGURE_COLUMNS`;
  the throughput table `BENCH_COLUMNS`, of which Figure 2 and the speed-up claims read
  `FIGURE2_COLUMNS`; claims.csv `CLAIMS_COLUMNS`; provenance.csv `PROVENANCE_COLUMNS`.
- **Allowed values**: `AGENTS`, `CONTROLS`, `ARCHITECTURES`, `AUTO_RESETS`, `BACKENDS`,
  `RUN_STATES`, `CLAIM_OUTCOMES`; `check_choice` refuses anything else naming the allowed
  values.
- **Records**: a config dataclass is written as `to_record` (`dataclasses.asdict`) and read
  back by `from_record`, the one typed loader of run.json's config (task, experiment, scale,
  agent config): nested dataclasses from their annotations, JSON lists back to tuples,
  unknown fields refused naming the allowed ones.
- **The done rule** is applied by `repro.runs.done_rule` (`is_done`, `inspect_run`), which
  imports this module.

This module imports neither JAX nor pandas nor any other part of repro: the Snakefile
imports it at every start, and the modules above import it at their top.
"""

from __future__ import annotations

import dataclasses
import operator
import os
import re
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Literal, get_args

# ---------------------------------------------------------------- allowed values

# Each set of names is written once, as the Literal that config fields are annotated with
# (`--set` reads a field's values from it); the tuple of its values is derived.

AgentName = Literal["ppo", "crl"]
AGENTS = get_args(AgentName)
"""Agents a run trains: "ppo" (the reward-based reference) or "crl" (CRL and StableCRL);
`repro.agents.registry.AGENTS` holds their implementations."""
Control = Literal["raw", "pd"]
CONTROLS = get_args(Control)
"""Action spaces: raw forces, or waypoints tracked by the PD controller (PD-n)."""
Architecture = Literal["mlp", "residual"]
ARCHITECTURES = get_args(Architecture)
"""Towers: the BuilderBench MLP, or residual blocks (Wang et al. 2025)."""
AutoResetMode = Literal["first_state", "fresh"]
AUTO_RESETS = get_args(AutoResetMode)
"""How a finished training environment restarts: its own first state (the authors'), or a
fresh start and goal."""
Backend = Literal["mjx", "mjx_warp", "host"]
BACKENDS = get_args(Backend)
"""Physics backends: MJX on the accelerator in its JAX implementation ("mjx") or its Warp
implementation ("mjx_warp", `mjx.put_model(m, impl="warp")`: a GPU, warp-lang, not
bit-deterministic), or native MuJoCo on the host (Figure 2);
`repro.stacking.registry.ENV_CLASSES` holds their implementations."""
RUN_STATES = ("complete", "incomplete", "invalid", "absent")
"""States of a run folder under the done rule (repro.runs.done_rule.inspect_run); only complete counts."""
CLAIM_OUTCOMES = ("SUPPORTED", "CONTRADICTED", "NOT SHOWN", "NOT TESTABLE")
"""Verdicts of a claim of the paper (paper_checks; docs/statistics.md)."""


def check_choice(what: str, value, allowed: Iterable):
    """`value` if it is one of `allowed`, else a ValueError naming `what` and the allowed values."""
    allowed = tuple(allowed)
    if value not in allowed:
        raise ValueError(f"unknown {what} {value!r}; allowed: {', '.join(map(str, allowed))}")
    return value


# ---------------------------------------------------------------- paths

RESULTS = "results"
"""Default root of the results tree: run folders, figure CSVs, claims, benchmarks."""
RUNS = "runs"
"""Sub-folder of a scale's results that holds its run folders."""
SEED_PREFIX = "seed"
METRICS = "metrics.csv"
MANIFEST = "run.json"
POLICY = "policy.msgpack"
"""A complete run's kept policy (repro.driver.policy), listed in its run.json."""
EPISODE = "episode.gif"
"""A rendered episode of a finished run (`repro campaign --render`)."""
RUN_FILES = (METRICS, MANIFEST, POLICY, EPISODE)
"""The files a published run folder may hold (what an archive may carry of it)."""
RUN_DIR_TEMPLATE = "{root}/{scale}/" + RUNS + "/{experiment}/" + SEED_PREFIX + "{seed}"
"""The layout of a run folder; `run_dir` fills it, `run_dir_pattern` leaves the wildcards."""
SEED_PATTERN = r"0|[1-9][0-9]*"
"""A seed as a folder name writes it: no sign, no leading zero, so one folder per seed."""
BENCH = "bench"
"""Sub-folder of the results root holding the throughput tables."""

_SEED_NAME = re.compile(rf"{SEED_PREFIX}({SEED_PATTERN})")


class RunPathError(ValueError):
    """A path that is not a run folder of the layout (or a file of one)."""


@dataclass(frozen=True, order=True)
class Identity:
    """Which run a folder holds: the path's and run.json's (scale, experiment, seed)."""

    scale: str
    experiment: str
    seed: int

    def __str__(self) -> str:
        return f"{self.experiment} seed {self.seed} ({self.scale})"


def _component(what: str, value) -> str:
    if not isinstance(value, str) or not value or "/" in value or value in (".", ".."):
        raise ValueError(f"{what} must be a non-empty name without '/', got {value!r}")
    return value


def seed_dir_name(seed) -> str:
    """The folder name of a seed: `seed<k>` (k an integer >= 0, or its digits)."""
    if isinstance(seed, str):
        if not re.fullmatch(SEED_PATTERN, seed):
            raise ValueError(f"seed must be an integer >= 0 written without a sign or leading "
                             f"zero, got {seed!r}")
        return SEED_PREFIX + seed
    if isinstance(seed, bool):
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    try:
        seed = operator.index(seed)
    except TypeError:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}") from None
    if seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed}")
    return f"{SEED_PREFIX}{seed}"


def seed_of_dir(name: str) -> int | None:
    """The seed a folder name `seed<k>` names, or None for any other name."""
    m = _SEED_NAME.fullmatch(name)
    return int(m.group(1)) if m else None


def scale_dir(scale: str, root: str | os.PathLike = RESULTS) -> str:
    """A scale's results: <root>/<scale> (figure CSVs, claims, provenance, run folders)."""
    return f"{os.fspath(root)}/{_component('scale', scale)}"


def runs_root(scale: str, root: str | os.PathLike = RESULTS) -> str:
    """The folder holding a scale's run folders: <root>/<scale>/runs."""
    return f"{scale_dir(scale, root)}/{RUNS}"


def run_dir(scale: str, experiment: str, seed, root: str | os.PathLike = RESULTS) -> str:
    """The run folder of one training job: <root>/<scale>/runs/<experiment>/seed<k>."""
    seed_dir_name(seed)
    return RUN_DIR_TEMPLATE.format(root=os.fspath(root), scale=_component("scale", scale),
                                   experiment=_component("experiment", experiment), seed=seed)


def run_dir_in(out_root: str | os.PathLike, experiment: str, seed) -> Path:
    """The run folder of (experiment, seed) inside a folder of run folders, e.g. a seed
    group's `--out-root`: out_root/<experiment>/seed<k> (`runs_root` for the layout's)."""
    return Path(out_root) / _component("experiment", experiment) / seed_dir_name(seed)


def run_dir_pattern(root: str | os.PathLike = RESULTS) -> str:
    """`run_dir` with the wildcards {scale}, {experiment} and {seed} left in (Snakemake)."""
    return RUN_DIR_TEMPLATE.format(root=os.fspath(root), scale="{scale}",
                                   experiment="{experiment}", seed="{seed}")


def folder_of(path: str | os.PathLike) -> Path:
    """A run folder from itself or from one of its files (metrics.csv, run.json)."""
    path = Path(path)
    return path.parent if path.name in (METRICS, MANIFEST) else path


def identity_of(folder: str | os.PathLike) -> Identity | None:
    """The run a folder's path names, or None for a folder outside the results layout.

    Only folders under a results root (a folder named `results`, RESULTS) are the layout:
    `results/<scale>/runs/<experiment>/seed<k>`. Anything else (`--out-root $OUT/runs`,
    a scratch copy) is a folder of its own, whose run is the one its run.json or the
    caller names, so a path that merely ends in `<name>/runs/<experiment>/seed<k>` is never
    read as scale `<name>`."""
    parts = Path(os.path.abspath(folder)).parts
    if len(parts) < 6 or parts[-5] != Path(RESULTS).name or parts[-3] != RUNS:
        return None
    seed = seed_of_dir(parts[-1])
    if seed is None:
        return None
    return Identity(scale=parts[-4], experiment=parts[-2], seed=seed)


def parse_run_path(path: str | os.PathLike) -> Identity:
    """(scale, experiment, seed) of a run folder or of one of its files; a RunPathError
    naming the path and the layout for anything else."""
    found = identity_of(folder_of(path))
    if found is None:
        raise RunPathError(f"{os.fspath(path)} is not a run folder: expected "
                           f"{run_dir_pattern('<root>')} with <root> a folder named "
                           f"{Path(RESULTS).name} (seed a whole number >= 0 without "
                           f"leading zeros), or its {METRICS} or {MANIFEST}")
    return found


def figure_csv(scale: str, figure: str, root: str | os.PathLike = RESULTS) -> str:
    """A figure's table of mean and std over seeds: <root>/<scale>/<figure>.csv."""
    return f"{scale_dir(scale, root)}/{_component('figure', figure)}.csv"


def claims_csv(scale: str, root: str | os.PathLike = RESULTS) -> str:
    """The claim verdicts of a scale: <root>/<scale>/claims.csv (claims.md beside it)."""
    return f"{scale_dir(scale, root)}/claims.csv"


def provenance_csv(scale: str, root: str | os.PathLike = RESULTS) -> str:
    """Where every run of a scale's figures came from: <root>/<scale>/provenance.csv."""
    return f"{scale_dir(scale, root)}/provenance.csv"


def bench_csv(root: str | os.PathLike = RESULTS) -> str:
    """The training throughput table (`python -m repro bench`; Figure 2): <root>/bench/sps.csv."""
    return f"{os.fspath(root)}/{BENCH}/sps.csv"


def bench_env_csv(root: str | os.PathLike = RESULTS) -> str:
    """The physics throughput table (`python -m repro bench-env`): <root>/bench/env_sps.csv."""
    return f"{os.fspath(root)}/{BENCH}/env_sps.csv"


BENCH_CSV = bench_csv()
"""The throughput table under the default results root."""


# ---------------------------------------------------------------- CSV schemas

SHARED_COLUMNS = ("env_steps", "raw_steps", "reward", "success", "easy_success", "sps")
"""The first columns of every metrics.csv, in order; the agent's chunk metrics follow."""
MEASURED_COLUMNS = ("raw_steps", "reward", "success", "easy_success")
"""Shared columns every evaluation row measures, the one before training included: an empty
cell there is not "not measured" but a broken file (only `sps` and the agent's chunk metrics
are empty before training)."""
TIMING_COLUMNS = ("sps",)
"""metrics.csv columns that depend on the machine's speed: left out when runs are compared
for equality and when divergence is looked for."""

FIGURE_COLUMNS = ("experiment", "env_steps", "metric", "mean", "std", "n_seeds", "diverged")
"""A figure CSV (repro.pipeline.aggregate), read by repro.pipeline.plots and paper_checks: one row per
(experiment, env_steps, metric)."""
PER_SEED_COLUMNS = ("experiment", "seed", "env_steps", "metric", "value", "carried")
"""The per-seed long table a figure CSV is aggregated from."""

BENCH_VERSION_COLUMNS = ("jax", "mujoco", "warp", "platform", "commit")
"""What every benchmark row ends with, so that a number names the software that made it
(repro.bench.throughput.versions)."""
BENCH_ENV_COLUMNS = (
    "device", "backend", "impl", "agent", "num_cubes", "control", "pd_steps", "num_envs",
    "solver_iterations", "ls_iterations", "decisions_per_s", "raw_steps_per_s",
    "physics_steps_per_s", "compile_s", "peak_mem_mb", "load1", "cpu_share", "cpu_count",
) + BENCH_VERSION_COLUMNS
"""The physics throughput table (`python -m repro bench-env`)."""
BENCH_COLUMNS = (
    "device", "backend", "impl", "agent", "num_cubes", "control", "pd_steps", "num_envs",
    "unroll_length", "batch_size", "iterations_timed", "decisions_per_s", "raw_steps_per_s",
    "compile_s", "peak_mem_mb", "status", "load1", "cpu_share", "cpu_count",
) + BENCH_VERSION_COLUMNS
"""The training throughput table results/bench/sps.csv (`python -m repro bench`). `impl`
names the physics of the row's backend (`BENCH_IMPLS`); `warp` is warp-lang's version
where it is installed."""
BENCH_IMPLS = {"mjx": "mjx-jax", "mjx_warp": "mjx-warp", "host": "native-mujoco"}
"""The `impl` column of a benchmark row of each backend: MJX's JAX implementation, MJX's
Warp implementation, native MuJoCo on the host's CPU threads."""
FIGURE2_COLUMNS = ("device", "backend", "agent", "num_cubes", "control", "pd_steps", "num_envs",
                   "decisions_per_s", "raw_steps_per_s", "peak_mem_mb")
"""The columns of the throughput table that Figure 2 and the speed-up claims read; a table
without one of them is refused naming it."""

PROVENANCE_COLUMNS = ("experiment", "seed", "status", "problem", "diverged", "git_commit",
                      "device", "wall_time_s", "compile_s", "env_steps", "final_success",
                      "versions", "path")
"""provenance.csv (repro.pipeline.provenance): one row per run a scale's figures need, whatever its state."""

CLAIMS_COLUMNS = (
    "claim", "figure", "kind", "summary", "verdict", "label", "budget_fraction", "n_seeds",
    "seeds_planned", "compared", "limit", "limit_why", "metric", "a", "a_mean", "a_std", "a_n",
    "b", "b_mean", "b_std", "b_n", "estimate", "ci_low", "ci_high", "mde", "p_value", "p_holm",
    "alpha", "control", "control_verdict", "scale", "source", "section", "statement", "reason",
)
"""claims.csv (paper_checks): one row per claim of the paper; `verdict` is a CLAIM_OUTCOMES."""


# ---------------------------------------------------------------- records


def to_record(value) -> dict:
    """The JSON form of a config dataclass as run.json records it: every field, nested
    dataclasses as mappings (`dataclasses.asdict`)."""
    return dataclasses.asdict(value)


def from_record(cls, data):
    """The `cls` (a dataclass) a `to_record` wrote, or its JSON round trip: nested
    dataclasses are rebuilt from the field annotations and JSON lists become the tuples a
    frozen config holds. An instance of `cls` comes back as it is; a value that is not a
    mapping, or a field `cls` lacks, is a ValueError naming the allowed fields."""
    if isinstance(data, cls):
        return data
    names = [f.name for f in dataclasses.fields(cls)]
    if not isinstance(data, Mapping):
        raise ValueError(f"a {cls.__name__} is a mapping of {', '.join(names)}; got {data!r}")
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ValueError(f"unknown {cls.__name__} fields {unknown}; allowed: {', '.join(names)}")
    hints = typing.get_type_hints(cls)
    return cls(**{name: _typed(hints[name], value) for name, value in data.items()})


def _typed(hint, value):
    nested = [h for h in (hint, *typing.get_args(hint)) if dataclasses.is_dataclass(h)]
    if nested and isinstance(value, Mapping):
        return from_record(nested[0], value)
    if isinstance(value, list):
        return tuple(_typed(None, v) for v in value)
    return value
