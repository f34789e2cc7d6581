"""What a run folder is, and when it counts: the one definition every stage uses.

A run folder is `<root>/<scale>/runs/<experiment>/seed<k>/` (`run_dir`); the path names the
run, and its `run.json` must name the same one. The folder is in one of four states
(`inspect`):

- **complete** (done): `run.json` says `status: complete`; its experiment, seed and scale
  equal the folder's; `metrics.csv` is the file `run.json` lists (same SHA-256, where
  run.json has a manifest); and metrics.csv is well formed and reached the scale's budget
  (its last `env_steps` >= `SCALES[scale].env_steps`, with every planned evaluation).
  Only complete runs are aggregated, plotted, judged or listed as done.
- **incomplete**: a run that was started and can be finished: a staged run, a checkpoint,
  a `run.json` that says `running`, one of the pair missing, a budget not reached, a
  metrics.csv that is not the one run.json lists. `repro train` (and the pipeline's train
  rule) resumes it; nothing reads it as a result.
- **invalid**: something that must not be trained over or read: a run.json of another
  experiment, seed or scale than its folder, an unreadable run.json, or a metrics.csv
  that is empty, has duplicated evaluations, lacks the shared columns or holds text where
  numbers belong. Every consumer refuses it with the folder and the mismatch.
- **absent**: nothing there (an empty folder, or one holding only a stale lock).

Writing a run folder (`repro train`, or any driver that trains several seeds): hold
`locked(folder)` (an exclusive `fcntl.flock`; a second writer is refused at once); call
`claim` to refuse a complete or invalid folder unless forced; write the rows so far with
`stage` after every evaluation (into `folder/.staging/`, so a complete run already in the
folder stays whole until it is replaced); finish with `publish`, which stages the final
files with a manifest (run.json, written last, lists every file's SHA-256), then copies
them into the folder, manifest last. A kill at any instant leaves the folder absent,
incomplete and resumable (`finish_publish` completes an interrupted publish from the
staged copy), or complete.

metrics.csv: one row per evaluation; the `SHARED_COLUMNS` first, then the agent's chunk
metrics. An empty cell is a value that was not measured (the chunk metrics and `sps` of the
row before training); a non-finite measured value is written `nan`, `inf` or `-inf`, so a
diverged run is visible as such (`divergence`, and the rule `carry_forward`).

This module imports no JAX and no pandas: the Snakefile reads it at every start.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import math
import os
import re
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator, Mapping

from repro import experiments
from repro import atomic
from repro import locks

# The path contract, the metrics.csv columns and the states live in repro.contracts; these
# names stay importable from here.
from repro.contracts import (MANIFEST, METRICS, RESULTS, SHARED_COLUMNS, TIMING_COLUMNS,  # noqa: F401
                             Identity, folder_of, identity_of, run_dir)
from repro.contracts import RUN_STATES as STATES  # noqa: F401

RATE_COLUMNS = ("success", "easy_success")
"""metrics.csv columns that are fractions of episodes: in [0, 1] (or non-finite: diverged)."""
CHECKPOINT_NAME = "checkpoint.ckpt"
"""The training state of an unfinished run (repro.checkpoint), removed once it is complete."""
STAGING = ".staging"
"""Sub-folder holding the files of a run until they are published."""
LOCK = ".lock"
MAX_SEEDS = 1000
"""The most seeds per experiment a plan may ask for (`run_seeds`; the paper uses 3 or 10)."""
SEED_LIMIT = 2**32
"""Seeds are 0 <= seed < 2**32: jax.random.PRNGKey(seed) is the key [0, seed] there, one
key per seed; larger integers wrap around onto those keys."""


class RunError(Exception):
    """A run folder that cannot be written or read as asked; the message names the folder
    and the reason. The command line turns it into exit status 2."""


class RunLocked(RunError):
    """Another process holds the run folder's lock."""


class DiskFull(RunError):
    """The disk (or quota) filled up while a run folder was written; the run is left
    resumable (atomic writes keep the previous file whole)."""


DISK_FULL_ERRNOS = (28, 122)  # ENOSPC, EDQUOT


@contextlib.contextmanager
def disk_full_is_an_error(folder: str | os.PathLike) -> Iterator[None]:
    """Turn an OSError of a full disk or quota inside the block into a DiskFull naming the
    folder and what to do (any other OSError propagates)."""
    try:
        yield
    except OSError as err:
        if err.errno not in DISK_FULL_ERRNOS:
            raise
        raise DiskFull(f"{folder}: no space left on the device while writing "
                       f"{err.filename or 'a file'} ({err.strerror}). Nothing complete was lost: "
                       "the run is resumable from its last checkpoint and staged rows; free "
                       "space and run the same command again") from None


class MetricsError(RunError, ValueError):
    """A metrics.csv that is not a table of evaluations; the message names the file."""


# ---------------------------------------------------------------- the path contract


def check_seed(seed) -> int:
    """`seed` as an int, or a ValueError naming the allowed range."""
    if isinstance(seed, bool) or not isinstance(seed, int) and not _is_numpy_int(seed):
        raise ValueError(f"seed must be an integer in 0 <= seed < 2**32, got {seed!r}")
    seed = int(seed)
    if not 0 <= seed < SEED_LIMIT:
        raise ValueError(f"seed must be an integer in 0 <= seed < 2**32 (4294967296), got {seed}")
    return seed


def _is_numpy_int(value) -> bool:
    try:
        import numpy as np
    except ImportError:  # pragma: no cover
        return False
    return isinstance(value, np.integer)


def enclosing_run(path: str | os.PathLike) -> Path | None:
    """The run folder that `path` is inside (not `path` itself), or None: a folder of the
    results layout, or one holding a run.json (published or staged). A run folder holds
    only its own files, so nothing else is written into one."""
    path = Path(os.path.abspath(path))
    for folder in path.parents:
        if identity_of(folder) is not None or (folder / MANIFEST).is_file() \
                or (folder / STAGING / MANIFEST).is_file():
            return folder
    return None


def out_dir_problem(folder: str | os.PathLike) -> str | None:
    """Why `folder` cannot be a run folder (inside another run folder, a file, or a place
    this process cannot write), or None. Checked before anything is compiled or created."""
    folder = Path(folder)
    inside = enclosing_run(folder)
    if inside is not None:
        return f"{folder} is inside the run folder {inside}, which holds only its own files"
    if folder.exists() and not folder.is_dir():
        return f"{folder} exists and is not a folder"
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        return f"{folder}: {probe} is a file, not a folder"
    try:  # os.access says yes to root on a read-only mount: try it (the file vanishes)
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as err:
        what = "the folder" if probe == folder else f"{probe}, where it would be created,"
        return f"{folder}: {what} is not writable ({err.strerror or err})"
    return None


def overrides_problem(folder: str | os.PathLike, config: Mapping | None) -> str | None:
    """Why a run of `config` (a run.json "config") must not be in `folder`, or None: a run
    trained with `--set` overrides is not the registry's experiment, so it may not sit in
    the results layout the pipeline reads. The one rule: `repro train` refuses to write such
    a folder and `inspect` calls one found there invalid."""
    overrides = config.get("overrides") if isinstance(config, Mapping) else None
    if not overrides or identity_of(folder) is None:
        return None
    experiment = _mapping(config.get("experiment")).get("name")
    if not isinstance(overrides, Mapping):
        return f"run.json's config.overrides {overrides!r} is not a mapping"
    sets = ", ".join(f"{k}={v}" for k, v in overrides.items())
    return (f"--set {sets}: a run with overrides is not the registry's {experiment}, so it "
            f"cannot be {folder} (the results/<scale>/runs layout the pipeline reads); "
            "give --out (or --out-root) outside it")


# ---------------------------------------------------------------- the plan


def run_seeds(experiment: str, scale: str, seeds: int | None = None) -> list[int]:
    """Seeds of an experiment at a scale; `seeds` (the config knob) overrides the registry."""
    if seeds is None:
        return experiments.seeds_for(experiment, scale)
    if seeds < 1 or seeds > MAX_SEEDS:
        raise ValueError(f"seeds must be 1 <= seeds <= {MAX_SEEDS} or None, got {seeds}")
    return list(range(seeds))


def planned_runs(figures, scale: str, seeds: int | None = None) -> list[tuple[str, int]]:
    """(experiment, seed) of every run the figures need, each once, in figure order."""
    experiments.get_scale(scale)
    planned: dict[tuple[str, int], None] = {}
    for figure in figures:
        for experiment in experiments.experiments_for(figure):
            for seed in run_seeds(experiment, scale, seeds):
                planned[(experiment, seed)] = None
    return list(planned)


def survey(figures, scale: str, seeds: int | None = None,
           root: str | os.PathLike = RESULTS) -> dict[tuple[str, int], "RunStatus"]:
    """The state of every run the figures need."""
    return {(e, s): inspect(run_dir(scale, e, s, root), Identity(scale, e, s))
            for e, s in planned_runs(figures, scale, seeds)}


def describe_runs(runs: Iterable[tuple[str, int]]) -> str:
    """One line per experiment: `  crl_4c_pd5 (seeds 0, 1)`."""
    by_experiment: dict[str, list[int]] = {}
    for experiment, seed in runs:
        by_experiment.setdefault(experiment, []).append(seed)
    return "\n".join(f"  {e} (seeds {', '.join(map(str, s))})" for e, s in by_experiment.items())


# ---------------------------------------------------------------- metrics.csv


@dataclass(frozen=True)
class Metrics:
    """A parsed metrics.csv: column names, and per row a value per column (None: not measured)."""

    path: str
    columns: tuple[str, ...]
    rows: tuple[dict, ...]

    def column(self, name: str) -> list[float | None]:
        return [row[name] for row in self.rows]

    @property
    def metric_columns(self) -> tuple[str, ...]:
        """Every column but env_steps and the timing columns."""
        return tuple(c for c in self.columns if c != "env_steps" and c not in TIMING_COLUMNS)


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, int) or type(value).__name__.startswith(("int", "uint")):
        return str(int(value))
    value = float(value)
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return repr(value)


def metrics_csv(rows: list[dict], columns: list[str]) -> str:
    """The text of a metrics.csv: None is an empty cell, NaN `nan`, infinities `inf`/`-inf`."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(row.get(c)) for c in columns])
    return buf.getvalue()


_NON_FINITE = {"nan": math.nan, "inf": math.inf, "+inf": math.inf, "-inf": -math.inf,
               "infinity": math.inf, "-infinity": -math.inf}


def _number(text: str, path, line: int, column: str) -> float | None:
    text = text.strip()
    if text == "":
        return None
    if text.lower() in _NON_FINITE:
        return _NON_FINITE[text.lower()]
    try:
        return float(text)
    except ValueError:
        raise MetricsError(f"{path}: line {line}, column {column}: {text!r} is not a number") from None


def parse_metrics(text: str, path: str | os.PathLike = METRICS) -> Metrics:
    """Parse metrics.csv text; a MetricsError names the file and what is wrong."""
    path = os.fspath(path)
    lines = list(csv.reader(io.StringIO(text)))
    if not lines or not any(cell.strip() for cell in lines[0]):
        raise MetricsError(f"{path}: empty (no header, no evaluations)")
    header = tuple(c.strip() for c in lines[0])
    duplicated = sorted({c for c in header if header.count(c) > 1})
    if duplicated:
        raise MetricsError(f"{path}: duplicated columns {duplicated}")
    lacking = [c for c in SHARED_COLUMNS if c not in header]
    if lacking:
        raise MetricsError(f"{path}: lacks the shared columns {lacking} (has {list(header)})")
    body = [(i + 2, r) for i, r in enumerate(lines[1:]) if any(cell.strip() for cell in r)]
    if not body:
        raise MetricsError(f"{path}: a header and no evaluations")
    rows = []
    for line, cells in body:
        if len(cells) != len(header):
            raise MetricsError(f"{path}: line {line} has {len(cells)} cells, the header {len(header)}")
        row = {c: _number(v, path, line, c) for c, v in zip(header, cells)}
        steps = row["env_steps"]
        if steps is None or not math.isfinite(steps) or steps != int(steps) or steps < 0:
            raise MetricsError(f"{path}: line {line}: env_steps {cells[header.index('env_steps')]!r} "
                               "is not a whole number >= 0")
        row["env_steps"] = int(steps)
        rows.append(row)
    for name in RATE_COLUMNS:
        for (line, _), row in zip(body, rows):
            value = row[name]
            if value is not None and math.isfinite(value) and not 0.0 <= value <= 1.0:
                raise MetricsError(f"{path}: line {line}, column {name}: {value!r} is not a rate "
                                   "in [0, 1]")
    steps = [r["env_steps"] for r in rows]
    repeated = sorted({s for s in steps if steps.count(s) > 1})
    if repeated:
        raise MetricsError(f"{path}: duplicated evaluations at env_steps {repeated} "
                           "(each evaluation is one row)")
    if steps != sorted(steps):
        raise MetricsError(f"{path}: env_steps are not increasing ({steps})")
    return Metrics(path, header, tuple(rows))


def read_metrics(path: str | os.PathLike) -> Metrics:
    path = Path(path)
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise MetricsError(f"{path}: not a text file") from None
    except OSError as err:
        raise MetricsError(f"{path}: cannot be read ({err.strerror or err})") from None
    return parse_metrics(text, path)


@dataclass(frozen=True)
class Divergence:
    """Where a seed first produced a non-finite measured value, and in which metrics."""

    env_steps: int
    metrics: tuple[str, ...]

    def describe(self) -> str:
        return f"diverged at env_steps {self.env_steps:,} (non-finite {', '.join(self.metrics)})"


def divergence(metrics: Metrics) -> Divergence | None:
    """The first evaluation with a non-finite value in a metric column, or None."""
    for row in metrics.rows:
        bad = tuple(c for c in metrics.metric_columns
                    if row[c] is not None and not math.isfinite(row[c]))
        if bad:
            return Divergence(row["env_steps"], bad)
    return None


def carry_forward(metrics: Metrics) -> tuple[Metrics, dict[str, list[bool]]]:
    """The divergence rule (docs/statistics.md, "Diverged seeds"): a non-finite value takes
    the last finite value of the same metric in the same seed; with none before it, the
    value stays missing (None). Returns the new table and, per metric column, which rows
    hold a carried value. Timing columns are left as they are."""
    carried = {c: [False] * len(metrics.rows) for c in metrics.metric_columns}
    last: dict[str, float | None] = dict.fromkeys(metrics.metric_columns)
    rows = []
    for i, row in enumerate(metrics.rows):
        new = dict(row)
        for c in metrics.metric_columns:
            value = row[c]
            if value is None:
                continue
            if math.isfinite(value):
                last[c] = value
            else:
                new[c] = last[c]
                carried[c][i] = True
        rows.append(new)
    return Metrics(metrics.path, metrics.columns, tuple(rows)), carried


# ---------------------------------------------------------------- run.json


def sha256_file(path: str | os.PathLike) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return "sha256:" + digest.hexdigest()


def _sha256(data: bytes) -> str:
    return "sha256:" + hashlib.sha256(data).hexdigest()


def read_record(path: str | os.PathLike) -> dict:
    """run.json as a dict, or a RunError naming the file."""
    try:
        record = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise RunError(f"{path}: unreadable ({type(err).__name__}: {err})") from None
    if not isinstance(record, dict):
        raise RunError(f"{path}: not a JSON object")
    return record


def record_identity(record: Mapping) -> tuple[Identity | None, list[str]]:
    """The run a run.json names, and what is inconsistent or missing in it."""
    problems = []
    scale, experiment, seed = record.get("scale"), record.get("experiment"), record.get("seed")
    config = record.get("config") if isinstance(record.get("config"), Mapping) else {}
    for key, top, inner in (("experiment", experiment, _mapping(config.get("experiment")).get("name")),
                            ("scale", scale, _mapping(config.get("scale")).get("name"))):
        if top is not None and inner is not None and top != inner:
            problems.append(f"{key}: run.json says {top!r} but its config {inner!r}")
    missing = [k for k, v in (("scale", scale), ("experiment", experiment), ("seed", seed)) if v is None]
    if missing:
        problems.append(f"run.json does not name the run's {', '.join(missing)}")
        return None, problems
    if isinstance(seed, bool) or not isinstance(seed, int):
        problems.append(f"run.json's seed {seed!r} is not an integer")
        return None, problems
    for key, value in (("scale", scale), ("experiment", experiment)):
        if not isinstance(value, str):
            problems.append(f"run.json's {key} {value!r} is not a name")
            return None, problems
    return Identity(scale, experiment, seed), problems


def _mapping(value) -> Mapping:
    """`value` if it is a mapping, else an empty one (a malformed field reads as absent;
    `record_problems` reports it)."""
    return value if isinstance(value, Mapping) else {}


_DIGEST = re.compile(r"sha256:[0-9a-f]{64}")


def record_problems(record: Mapping) -> list[str]:
    """What is malformed in a published run.json, field by field (empty: nothing): the
    manifest `files` (a mapping of plain file names to SHA-256 digests, metrics.csv among
    them), `num_evals` and `evaluations` (whole numbers >= 1), `columns` (a list of names),
    `status` (a name) and `config` (a mapping whose experiment, scale and agent are
    mappings, and whose overrides, if any, are a mapping)."""
    problems = []
    files = record.get("files")
    if not isinstance(files, Mapping):
        problems.append(f"run.json's files {files!r} is not a mapping of file names to SHA-256 "
                        "digests (the manifest)")
    else:
        for name, digest in files.items():
            if not isinstance(name, str) or not name or "/" in name or name in (".", "..", MANIFEST):
                problems.append(f"run.json's files lists {name!r}, not a file name of the folder")
            elif not isinstance(digest, str) or not _DIGEST.fullmatch(digest):
                problems.append(f"run.json's files[{name!r}] {digest!r} is not a sha256:<64 hex> digest")
        if METRICS not in files:
            problems.append(f"run.json's files does not list {METRICS}")
    for key in ("num_evals", "evaluations"):
        value = record.get(key)
        if (key == "num_evals" or value is not None) and (
                isinstance(value, bool) or not isinstance(value, int) or value < 1):
            problems.append(f"run.json's {key} {value!r} is not a whole number >= 1")
    columns = record.get("columns")
    if columns is not None and (not isinstance(columns, list)
                                or not all(isinstance(c, str) and c for c in columns)):
        problems.append(f"run.json's columns {columns!r} is not a list of column names")
    if not isinstance(record.get("status"), str):
        problems.append(f"run.json's status {record.get('status')!r} is not a name")
    config = record.get("config")
    if config is not None:
        if not isinstance(config, Mapping):
            problems.append(f"run.json's config {config!r} is not a mapping")
        else:
            for key in ("experiment", "scale", "agent", "overrides"):
                if key in config and not isinstance(config[key], Mapping):
                    problems.append(f"run.json's config.{key} {config[key]!r} is not a mapping")
    return problems


def identity_mismatch(found: Identity, expected: Identity) -> list[str]:
    """`seed 1 != 0`-style differences, run.json's value first."""
    return [f"{name} {getattr(found, name)} != {getattr(expected, name)}"
            for name in ("experiment", "seed", "scale")
            if getattr(found, name) != getattr(expected, name)]


def config_diff(found: Mapping, wanted: Mapping, prefix: str = "") -> list[str]:
    """Fields where two nested dicts differ, as `seed 0 != 1` / `agent.width 32 != 64`
    (found's value first); `seed` and the experiment's name lead."""
    out = []
    for key in sorted(set(found) | set(wanted), key=lambda k: (k != "seed", str(k))):
        a, b = found.get(key, "<absent>"), wanted.get(key, "<absent>")
        name = f"{prefix}{key}"
        if isinstance(a, Mapping) and isinstance(b, Mapping):
            out += config_diff(a, b, name + ".")
        elif _normal(a) != _normal(b):
            out.append(f"{name} {a} != {b}")
    return out


def _normal(value):
    """JSON turns tuples into lists: compare them as one."""
    if isinstance(value, (list, tuple)):
        return [_normal(v) for v in value]
    return value


def fingerprint(config: Mapping, seed: int) -> dict:
    """What must be equal for two processes to be writing the same run."""
    return {"seed": seed, **{k: config[k] for k in ("experiment", "scale", "agent") if k in config}}


def record_fingerprint(record: Mapping) -> dict | None:
    config = record.get("config")
    if not isinstance(config, Mapping):
        return None
    return fingerprint(config, record.get("seed"))


# ---------------------------------------------------------------- the state of a folder


@dataclass
class RunStatus:
    """What `inspect` found in a run folder."""

    folder: str
    state: str
    reasons: list[str] = field(default_factory=list)
    record: dict | None = None
    metrics: Metrics | None = None
    diverged: Divergence | None = None
    published: bool = False
    """Both metrics.csv and run.json are in the folder (whatever they say)."""
    staged: bool = False
    """A staged run (a publish that did not finish, or an unfinished run) is in .staging/."""
    checkpoint: bool = False

    @property
    def done(self) -> bool:
        return self.state == "complete"

    def describe(self) -> str:
        text = f"{self.folder}: {self.state}"
        if self.reasons:
            text += " (" + "; ".join(self.reasons) + ")"
        if self.diverged:
            text += f"; {self.diverged.describe()}"
        return text


def inspect(folder: str | os.PathLike, expect: Identity | None = None) -> RunStatus:
    """The state of a run folder under the done rule (module docstring).

    The run is the one the folder's path names (`identity_of`), or `expect` for a folder
    outside the path contract; with neither, run.json is only checked for consistency."""
    folder = Path(folder)
    expected = expect or identity_of(folder)
    status = RunStatus(str(folder), "absent")
    if not folder.is_dir():
        if folder.exists():
            status.state, status.reasons = "invalid", [f"{folder} is not a folder"]
        return status
    manifest, metrics_path = folder / MANIFEST, folder / METRICS
    status.checkpoint = (folder / CHECKPOINT_NAME).exists()
    status.staged = (folder / STAGING / MANIFEST).exists()
    status.published = manifest.is_file() and metrics_path.is_file()
    resumable = [text for flag, text in ((status.staged, "a staged run in .staging/"),
                                         (status.checkpoint, f"a checkpoint ({CHECKPOINT_NAME})")) if flag]

    def incomplete(reason: str) -> RunStatus:
        status.state = "incomplete"
        status.reasons = [reason] + ([f"resumable from {' and '.join(resumable)}"] if resumable else [])
        return status

    if not manifest.is_file():
        if metrics_path.is_file():
            return incomplete("metrics.csv without run.json (an interrupted publish)")
        if resumable:
            return incomplete("not published yet")
        return status  # absent: nothing, or a stale lock / empty staging folder
    try:
        record = read_record(manifest)
    except RunError as err:
        status.state, status.reasons = "invalid", [str(err)]
        return status
    status.record = record
    found, problems = record_identity(record)
    problems += record_problems(record) if record.get("status") == "complete" else []
    if found is not None and expected is not None:
        problems += [f"{m} (run.json != folder)" for m in identity_mismatch(found, expected)]
    config = _mapping(record.get("config"))
    overrides = _mapping(config.get("overrides"))
    misplaced = overrides_problem(folder, config)
    if misplaced:
        problems.append(misplaced)
    if problems:
        status.state, status.reasons = "invalid", problems
        return status
    if record.get("status") != "complete":
        return incomplete(f"run.json status {record.get('status')!r}")
    if not metrics_path.is_file():
        return incomplete("run.json without metrics.csv")
    listed = record["files"][METRICS]
    if sha256_file(metrics_path) != listed:
        return incomplete("metrics.csv is not the file run.json lists (an interrupted publish, "
                          "or an edit)")
    try:
        metrics = read_metrics(metrics_path)
    except MetricsError as err:
        status.state, status.reasons = "invalid", [str(err)]
        return status
    named = record.get("columns") or []
    lacking = [c for c in named if c not in metrics.columns]
    if lacking:
        status.state = "invalid"
        status.reasons = [f"{metrics_path}: lacks the columns {lacking} that run.json's columns name"]
        return status
    status.metrics, status.diverged = metrics, divergence(metrics)
    scale_name = (found or expected).scale if (found or expected) else None
    scale = experiments.SCALES.get(scale_name) if scale_name else None
    if scale is None:
        status.state = "invalid"
        status.reasons = [f"unknown scale {scale_name!r}; allowed: {', '.join(experiments.SCALES)}"]
        return status
    last = metrics.rows[-1]["env_steps"]
    budget = scale.env_steps
    if "env_steps" in overrides:  # a run outside the layout, with its own budget
        budget = overrides["env_steps"]
        if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
            status.state = "invalid"
            status.reasons = [f"{manifest}: config.overrides.env_steps {budget!r} is not a whole "
                              "number >= 1"]
            return status
    if last < budget:
        return incomplete(f"metrics.csv reached {last:,} of the {scale.name} scale's "
                          f"{budget:,} steps")
    planned = record["num_evals"]
    if len(metrics.rows) < planned:
        return incomplete(f"{len(metrics.rows)} of {planned} evaluations")
    status.state = "complete"
    return status


# ---------------------------------------------------------------- writing a run folder


@contextlib.contextmanager
def locked(folder: str | os.PathLike) -> Iterator[Path]:
    """Hold the run folder's exclusive lock (created if needed); a RunLocked error at once
    when another process holds it. The lock file is removed on release."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK
    while True:
        fd = locks.try_lock(path)
        if fd is None:
            try:
                holder = path.read_text().strip() or "unknown"
            except OSError:
                holder = "unknown"
            raise RunLocked(f"{folder} is being written by another process (pid {holder}); "
                            "two writers would mix their files. Wait for it, or stop it.")
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # the holder removed the file as we opened it: lock the new one
    try:
        locks.write_pid(fd)
        yield folder
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)
        os.close(fd)


def staging_dir(folder: str | os.PathLike) -> Path:
    return Path(folder) / STAGING


def staged_record(folder: str | os.PathLike) -> dict | None:
    """The staged run.json of a folder, or None (absent or unreadable)."""
    path = staging_dir(folder) / MANIFEST
    if not path.is_file():
        return None
    try:
        return read_record(path)
    except RunError:
        return None


def claim(folder: str | os.PathLike, identity: Identity, wanted: Mapping | None,
          force: bool = False) -> RunStatus:
    """Decide whether a process may (re)write `folder` for `identity`; call it holding
    `locked(folder)`. Refuses (RunError) a complete run, an invalid folder, a folder of
    another run and a staged run of another config, naming what differs, unless `force`;
    with `force` a staged run of another config is discarded. `wanted` is the
    `fingerprint` of the run about to be trained (None: not compared)."""
    folder = Path(folder)
    named = identity_of(folder)
    if named is not None and named != identity:
        raise RunError(f"{folder} is the run folder of {named}, not of {identity} "
                       f"({', '.join(identity_mismatch(named, identity))})")
    status = inspect(folder, identity)
    if force:
        pass
    elif status.state == "invalid":
        raise RunError(f"{folder} is not a valid run folder: {'; '.join(status.reasons)}. "
                       "Move it aside, or pass --force to replace it.")
    elif status.published:
        found = record_fingerprint(status.record)
        differs = config_diff(found, wanted) if found is not None and wanted is not None else []
        if status.state == "complete" or differs:
            what = "a complete run" if status.state == "complete" else f"an {status.state} run"
            detail = f" of another config ({', '.join(differs)})" if differs else f" of {identity}"
            raise RunError(f"{folder} holds {what}{detail}. It is kept; pass --force to "
                           "retrain it (the old files stay until the new run is published).")
    staged = staged_record(folder)
    if staged is not None and wanted is not None:
        differs = config_diff(record_fingerprint(staged) or {}, wanted)
        if differs and not force:
            raise RunError(f"{staging_dir(folder)} holds a staged run of another config "
                           f"({', '.join(differs)}); pass --force to discard it")
        if differs:
            shutil.rmtree(staging_dir(folder))
    return status


def _encode(data) -> bytes:
    return data if isinstance(data, bytes) else str(data).encode()


def _manifest_bytes(record: Mapping, files: Mapping[str, bytes], status: str) -> bytes:
    body = {**record, "status": status, "files": {name: _sha256(data) for name, data in files.items()}}
    return (json.dumps(body, indent=2, sort_keys=True, default=str) + "\n").encode()


def stage(folder: str | os.PathLike, files: Mapping[str, bytes | str], record: Mapping) -> None:
    """Write an unfinished run's files (metrics.csv so far, ...) and its run.json (status
    `running`) into the folder's staging area, run.json last. The published files, if
    any, are not touched."""
    files = {name: _encode(data) for name, data in files.items()}
    staging = staging_dir(folder)
    for name, data in files.items():
        atomic.atomic_write_bytes(staging / name, data)
    atomic.atomic_write_bytes(staging / MANIFEST, _manifest_bytes(record, files, "running"))


def publish(folder: str | os.PathLike, files: Mapping[str, bytes | str], record: Mapping) -> None:
    """Publish a finished run: `files` (metrics.csv and any others, e.g. a kept policy)
    and `record` as run.json with `status: complete` and the files' SHA-256.

    The files are staged first, manifest last, so that from then on the folder's state is
    recoverable whatever happens; then the checkpoint is removed and the files are copied
    into the folder, the old run.json removed first and the new one written last: a reader
    never sees a complete run.json beside a metrics.csv of another run."""
    files = {name: _encode(data) for name, data in files.items()}
    if METRICS not in files or MANIFEST in files:
        raise ValueError(f"publish needs {METRICS} among the files and run.json as the record")
    staging = staging_dir(folder)
    for name, data in files.items():
        atomic.atomic_write_bytes(staging / name, data)
    atomic.atomic_write_bytes(staging / MANIFEST, _manifest_bytes(record, files, "complete"))
    if not finish_publish(folder):  # pragma: no cover - the staged files were just written
        raise RunError(f"{staging}: the staged run does not verify after writing it")


def finish_publish(folder: str | os.PathLike) -> bool:
    """Complete the publish of a staged complete run; False when none is staged (or it
    does not verify: then it is left alone). Idempotent: a kill anywhere in here is
    repaired by calling it again."""
    folder = Path(folder)
    staging = staging_dir(folder)
    record = staged_record(folder)
    if record is None or record.get("status") != "complete" or record_problems(record):
        return False
    listed = record["files"]
    for name, digest in listed.items():
        if not (staging / name).is_file() or sha256_file(staging / name) != digest:
            return False
    manifest = (staging / MANIFEST).read_bytes()
    with contextlib.suppress(FileNotFoundError):
        os.unlink(folder / CHECKPOINT_NAME)
    with contextlib.suppress(FileNotFoundError):
        os.unlink(folder / MANIFEST)
    for name in listed:
        atomic.atomic_write_bytes(folder / name, (staging / name).read_bytes())
    atomic.atomic_write_bytes(folder / MANIFEST, manifest)
    shutil.rmtree(staging, ignore_errors=True)
    remove_stale_temporaries(folder)
    return True


def remove_stale_temporaries(folder: str | os.PathLike) -> list[str]:
    """Remove the temporary files of atomic writes that a killed writer left in the folder
    (`.<name>.<random>.tmp`, repro.atomic); call it holding the folder's lock."""
    removed = []
    for path in Path(folder).glob(".*.tmp"):
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
            removed.append(path.name)
    return removed


def discard_staging(folder: str | os.PathLike) -> None:
    shutil.rmtree(staging_dir(folder), ignore_errors=True)


def timing_free(metrics: Metrics) -> list[dict]:
    """Rows without the timing columns: what two runs of one config share exactly."""
    return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in metrics.rows]



def write_run(folder: str | os.PathLike, identity: Identity, rows: list[dict],
              columns: list[str] | None = None, **record) -> RunStatus:
    """Publish a run folder from rows made elsewhere (synthetic runs of tests, runs
    imported from another tool), under the same lock and publish step as a trained run;
    `record` adds run.json fields (config, provenance). Returns the folder's state, which
    says whether the rows make a complete run."""
    columns = list(columns or SHARED_COLUMNS)
    body = {"experiment": identity.experiment, "seed": identity.seed, "scale": identity.scale,
            "num_evals": len(rows), "columns": columns, **record}
    with locked(folder):
        publish(folder, {METRICS: metrics_csv(rows, columns)}, body)
    return inspect(folder, identity)


def main(argv=None) -> int:
    """`python -m repro.runs FOLDER...`: the state of run folders under the done rule; exit
    status 1 when any is not complete."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m repro.runs", description=main.__doc__.split(";")[0])
    parser.add_argument("folders", nargs="+", help="run folders (or their metrics.csv / run.json)")
    args = parser.parse_args(argv)
    worst = 0
    for path in args.folders:
        status = inspect(folder_of(path))
        print(status.describe())
        worst = max(worst, 0 if status.done else 1)
    return worst


if __name__ == "__main__":
    raise SystemExit(main())
