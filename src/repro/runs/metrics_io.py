"""metrics.csv: one row per evaluation, the `SHARED_COLUMNS` first, then the agent's chunk
metrics; written by `metrics_csv`, read back and checked by `parse_metrics` / `read_metrics`.

An empty cell is a value that was not measured (the chunk metrics and `sps` of the row
before training); every evaluation measures `MEASURED_COLUMNS`, so an empty cell there makes
the file malformed (naming line and column), never a silently missing point; a non-finite measured value is written `nan`, `inf` or `-inf`, so a
diverged run is visible as such (`divergence`, and the rule `carry_forward`).

This module imports no JAX and no pandas: the Snakefile reads it at every start.
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass
from pathlib import Path

from repro.contracts import MEASURED_COLUMNS, METRICS, SHARED_COLUMNS, TIMING_COLUMNS
from repro.runs.run_layout import RunError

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
