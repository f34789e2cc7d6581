"""The files of a run folder and their formats: what a folder holds besides its published
files (`STAGING`, `CHECKPOINT_NAME`, `LOCK`), what goes wrong writing or reading one (a
`RunError` and its kinds, naming the folder and the reason; the command line turns it into
exit status 2), whether a path may become one (`out_dir_problem`), metrics.csv and run.json.

**metrics.csv**: one row per evaluation, the `SHARED_COLUMNS` first, then the agent's chunk
metrics; written by `metrics_csv`, read back and checked by `parse_metrics` / `read_metrics`.
An empty cell is a value that was not measured (the chunk metrics and `sps` of the row
before training); every evaluation measures `MEASURED_COLUMNS`, so an empty cell there makes
the file malformed (naming line and column), never a silently missing point; a non-finite
measured value is written `nan`, `inf` or `-inf`, so a diverged run is visible as such
(`divergence`, and the rule `carry_forward`).

**run.json**, the manifest: reading it, checking it field by field, the identity and config
fingerprint it records, and the SHA-256 digests it lists.

A run folder is `repro.contracts.run_dir`; its state is `repro.runs.done_rule`, writing it
`repro.runs.folder`, and `repro.runs.folder.RunFolder` is the object the other stages ask.
This module imports no JAX and no pandas (the Snakefile reads it at every start), and of the
package only `repro.contracts`, `repro.task` and `repro.registry.experiments` (which reads a
recorded experiment).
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
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Mapping

from repro.contracts import MANIFEST, MEASURED_COLUMNS, METRICS, SHARED_COLUMNS, TIMING_COLUMNS, Identity, identity_of
from repro.registry.experiments import Experiment
from repro.task import nest


CHECKPOINT_NAME = "checkpoint.ckpt"
"""The training state of an unfinished run (repro.runs.checkpoint), removed once it is complete."""
STAGING = ".staging"
"""Sub-folder holding the files of a run until they are published."""
LOCK = ".lock"


class RunError(Exception):
    """A run folder that cannot be written or read as asked; the message names the folder
    and the reason. The command line turns it into exit status 2."""


class PolicyError(ValueError):
    """A policy file that cannot be used (missing, malformed, or not matching its config)."""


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


def staging_dir(folder: str | os.PathLike) -> Path:
    return Path(folder) / STAGING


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


# ========================================================================================
# metrics.csv

RATE_COLUMNS = ("success", "easy_success")
"""metrics.csv columns that are fractions of episodes: in [0, 1] (or non-finite: diverged)."""


class MetricsError(RunError, ValueError):
    """A metrics.csv that is not a table of evaluations; the message names the file."""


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
        empty = [c for c in MEASURED_COLUMNS if row[c] is None]
        if empty:
            raise MetricsError(f"{path}: line {line}, column {empty[0]}: empty, but every "
                               f"evaluation measures {', '.join(MEASURED_COLUMNS)} (a value "
                               "that is not finite is written nan or inf)")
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


def timing_free(metrics: Metrics) -> list[dict]:
    """Rows without the timing columns: what two runs of one config share exactly."""
    return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in metrics.rows]


# ========================================================================================
# run.json

def sha256_file(path: str | os.PathLike) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return "sha256:" + digest.hexdigest()


def sha256_bytes(data: bytes) -> str:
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
    for key, top, inner in (("experiment", experiment, as_mapping(config.get("experiment")).get("name")),
                            ("scale", scale, as_mapping(config.get("scale")).get("name"))):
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


def as_mapping(value) -> Mapping:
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


SCALE_FIELDS_OF_NO_RUN = ("seeds", "figures", "runtime_minutes", "mem_mb", "doc", "committed")
"""Scale fields that say what a scale plans, asks of a cluster or how the pipeline treats
its runs, not what one run computes: a scale that adds a seed or a figure, asks for more
wall time or commits its runs keeps its runs."""


def fingerprint(config: Mapping, seed: int) -> dict:
    """What must be equal for two processes to be writing the same run: the seed and the
    config's experiment, scale and agent, in today's layout (`current_layout`). Of the
    scale, only what one run computes: its budget fields and the run's own agent's
    overrides (a CPU scale's new PPO batch does not make its CRL runs other runs)."""
    config = current_layout(config)
    out = {"seed": seed, **{k: config[k] for k in ("experiment", "scale", "agent") if k in config}}
    scale = out.get("scale")
    if isinstance(scale, Mapping):
        agent = as_mapping(config.get("experiment")).get("agent")
        scale = {k: v for k, v in scale.items() if k not in SCALE_FIELDS_OF_NO_RUN}
        overrides = scale.get("agent_overrides")
        if isinstance(overrides, Mapping):
            scale["agent_overrides"] = {k: v for k, v in overrides.items() if k == agent}
        out["scale"] = scale
    return out


def current_layout(config: Mapping) -> dict:
    """A run.json "config" (or a fingerprint) in today's layout: one recorded before the
    task was one value (the task's fields among the experiment's and the agent's) gets its
    "task" mappings (`Experiment.from_dict`, `repro.task.nest`), so that it compares equal
    to the same run resolved today. A config of today's layout, or one too malformed to
    read (`record_problems` says what), comes back as it is."""
    out = dict(config)
    exp, agent = config.get("experiment"), config.get("agent")
    if isinstance(exp, Mapping) and "task" not in exp:
        try:
            out["experiment"] = Experiment.from_dict(exp).to_dict()
        except (TypeError, ValueError):
            pass
    if isinstance(agent, Mapping) and "task" not in agent:
        out["agent"] = nest(agent)
    return out


def record_fingerprint(record: Mapping) -> dict | None:
    config = record.get("config")
    if not isinstance(config, Mapping):
        return None
    return fingerprint(config, record.get("seed"))


def manifest_bytes(record: Mapping, files: Mapping[str, bytes], status: str) -> bytes:
    """The bytes of a run.json: `record` with its `status` and the SHA-256 of `files`."""
    body = {**record, "status": status, "files": {name: sha256_bytes(data) for name, data in files.items()}}
    return (json.dumps(body, indent=2, sort_keys=True, default=str) + "\n").encode()
