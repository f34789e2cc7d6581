"""campaign_calibration.json: what earlier campaign jobs measured (compile time, decisions
per second per seed, evaluation and start-up seconds, per job shape), from which
`repro campaign` estimates how long a job takes; `repro import` brings it back beside the
runs. A malformed file or entry is ignored with a warning naming the file and the field,
never an error.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

CALIBRATION = "campaign_calibration.json"
"""The calibration file of a scale: <root>/<scale>/campaign_calibration.json."""

CALIBRATION_NUMBERS = {"compile_s": 0.0, "eval_s_per_eval": 0.0, "overhead_s": 0.0}
"""Calibration entry fields that are finite seconds >= the value; `sps_per_seed` must be
finite and > 0, `seeds` a whole number >= 1, `shape` a mapping."""


def calibration_problem(entry) -> str | None:
    """Why one calibration entry cannot be used (None: it can)."""
    if not isinstance(entry, dict):
        return f"entry {entry!r} is not a mapping"
    if not isinstance(entry.get("shape"), dict):
        return f"shape {entry.get('shape')!r} is not a mapping"
    seeds = entry.get("seeds")
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        return f"seeds {seeds!r} is not a whole number >= 1"
    for name, low in {**CALIBRATION_NUMBERS, "sps_per_seed": None}.items():
        value = entry.get(name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            return f"{name} {value!r} is not a finite number"
        if (low is None and value <= 0) or (low is not None and value < low):
            return f"{name} {value!r} is out of range ({'> 0' if low is None else f'>= {low:g}'})"
    return None


def valid_calibration(data) -> tuple[list[dict], list[str]]:
    """(the usable entries of a calibration file's content, one reason per entry dropped)."""
    if not isinstance(data, list):
        return [], [f"the file holds {type(data).__name__}, not a list of entries"]
    kept, dropped = [], []
    for i, entry in enumerate(data):
        problem = calibration_problem(entry)
        if problem:
            dropped.append(f"entry {i}: {problem}")
        else:
            kept.append(entry)
    return kept, dropped


def load_calibration(path: Path, warn=None) -> list[dict]:
    """The usable entries of a calibration file; a malformed file or entry is ignored with a
    warning naming the file and the field (`warn`, default stderr), never an error."""
    warn = warn or (lambda line: print(line, file=sys.stderr))
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        return []
    except (OSError, ValueError) as err:
        warn(f"[campaign] {path}: ignored, unreadable ({type(err).__name__}: {err})")
        return []
    kept, dropped = valid_calibration(data)
    for reason in dropped:
        warn(f"[campaign] {path}: ignored {reason}")
    return kept
