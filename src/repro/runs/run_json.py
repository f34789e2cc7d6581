"""run.json, the manifest of a run folder: reading it, checking it field by field, the
identity and config fingerprint it records, and the SHA-256 digests it lists.

This module imports no JAX, and of the package only the light `repro.contracts`,
`repro.runs.run_layout`, `repro.task` and `repro.registry.experiments` (which reads a recorded experiment).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path
from typing import Mapping

from repro.contracts import MANIFEST, METRICS, Identity
from repro.registry.experiments import Experiment
from repro.runs.run_layout import RunError
from repro.task import nest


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


SCALE_FIELDS_OF_NO_RUN = ("seeds", "figures", "runtime_minutes", "mem_mb", "doc")
"""Scale fields that say what a scale plans or asks of a cluster, not what one run computes:
a scale that adds a seed or a figure, or asks for more wall time, keeps its runs."""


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
