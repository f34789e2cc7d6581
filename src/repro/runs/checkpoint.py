"""Checkpoints of a run's full training state, safe against preemption and kills.

A training job on a cluster can be killed at any instant (preemption, time limit, node
failure). `save` writes a checkpoint through a temporary file and a rename
(`repro.atomic.atomic_write_bytes`), so the file on disk is always either the previous
checkpoint or the new one. `load` returns ``None`` with a warning, never raises and never
returns a state that mixes two runs, when the file is missing, truncated, corrupt, built
for another pytree structure (leaf paths, shapes, dtypes) or written under another config.

File layout (all integers little-endian)::

    MAGIC (16 bytes) | header length (8 bytes) | header (JSON, UTF-8) | payload | SHA-256 (32 bytes)

The header holds the caller's ``meta`` and one record per leaf (key path, dtype, shape,
byte offset and length in the payload, PRNG implementation for typed keys). The payload
is the leaves' raw bytes, so the round trip is bitwise exact for every dtype, NaN
payloads and bfloat16 included. The trailing SHA-256 covers everything before it: a file
cut short or with a flipped bit fails the check before anything in it is trusted.

The resume rule lives here too (`resume_history`): a checkpoint of another config is
refused (or removed under `force`), and one written by other code is refused unless the
caller allows it, naming both; the training driver asks it before anything is built.

Typed PRNG keys (``jax.random.key``) are stored as their ``jax.random.key_data`` and
rebuilt with ``jax.random.wrap_key_data`` under the recorded implementation; legacy
uint32 keys are plain arrays.
"""

from __future__ import annotations

import hashlib
import json
import os
import struct
import warnings
from pathlib import Path
from typing import Any

import jax
import numpy as np

from repro.atomic import atomic_write_bytes
from repro.runs import formats

MAGIC = b"REPRO-CKPT-v1\x00\x00\n"
assert len(MAGIC) == 16
_DIGEST_BYTES = 32
_LENGTH = struct.Struct("<Q")


class CheckpointWarning(UserWarning):
    """A checkpoint could not be used; the caller starts over."""


def config_hash(config: Any) -> str:
    """SHA-256 of the canonical JSON of `config` (keys sorted): the identity of a run's setup."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _is_key(leaf) -> bool:
    dtype = getattr(leaf, "dtype", None)
    return dtype is not None and jax.dtypes.issubdtype(dtype, jax.dtypes.prng_key)


def _dtype_name(leaf) -> str:
    """Name of a leaf's dtype: "float32", "bfloat16", "key<fry>" (Python scalars via numpy)."""
    if _is_key(leaf):
        return str(leaf.dtype)
    dtype = getattr(leaf, "dtype", None)  # note: a numpy dtype is falsy, so no `or` here
    return np.dtype(dtype if dtype is not None else np.asarray(leaf).dtype).name


def _shape(leaf) -> list[int]:
    return list(leaf.shape) if hasattr(leaf, "shape") else list(np.shape(leaf))


def _leaf_record(path_str: str, leaf) -> tuple[dict, np.ndarray]:
    """Describe one leaf and return its host array (its key data for a typed key)."""
    if _is_key(leaf):
        key_impl = str(jax.random.key_impl(leaf))
        host = np.asarray(jax.random.key_data(leaf))
    else:
        key_impl = None
        host = np.asarray(leaf)
    record = {
        "path": path_str,
        "dtype": _dtype_name(leaf),
        "shape": _shape(leaf),
        "data_dtype": host.dtype.name,
        "data_shape": list(host.shape),
        "key_impl": key_impl,
    }
    return record, np.ascontiguousarray(host)


def _raw(host: np.ndarray) -> memoryview:
    """The bytes of a C-contiguous array, without a copy."""
    return memoryview(host.reshape(-1).view(np.uint8))


def save(path: str | os.PathLike, state_pytree, meta: dict | None = None) -> dict:
    """Write `state_pytree` and `meta` to `path` atomically; return the meta as stored.

    `meta` must be JSON-serialisable (floats round-trip exactly). If it has a ``config``
    entry and no ``config_hash``, the hash of that config is added; `load` compares it
    with the config it is given. The stored meta also records the payload's SHA-256
    under ``checksum``.
    """
    meta = dict(meta or {})
    if "config" in meta and "config_hash" not in meta:
        meta["config_hash"] = config_hash(meta["config"])
    leaves_with_paths, _ = jax.tree_util.tree_flatten_with_path(state_pytree)
    records, hosts, offset = [], [], 0
    payload_hash = hashlib.sha256()
    for key_path, leaf in leaves_with_paths:
        record, host = _leaf_record(jax.tree_util.keystr(key_path), leaf)
        record["offset"], record["nbytes"] = offset, host.nbytes
        offset += host.nbytes
        payload_hash.update(_raw(host))
        records.append(record)
        hosts.append(host)
    meta["checksum"] = "sha256:" + payload_hash.hexdigest()
    header = json.dumps(
        {"format": 1, "meta": meta, "leaves": records, "payload_nbytes": offset},
        sort_keys=True,
    ).encode()
    # One buffer of the file's size (a replay buffer may be gigabytes: no further copies).
    prefix = MAGIC + _LENGTH.pack(len(header)) + header
    data = bytearray(len(prefix) + offset + _DIGEST_BYTES)
    view = memoryview(data)
    view[: len(prefix)] = prefix
    for record, host in zip(records, hosts):
        start = len(prefix) + record["offset"]
        view[start : start + record["nbytes"]] = _raw(host)
    body = view[: len(data) - _DIGEST_BYTES]
    view[len(data) - _DIGEST_BYTES :] = hashlib.sha256(body).digest()
    body.release()
    view.release()
    atomic_write_bytes(path, data)
    return meta


class _Unusable(Exception):
    """Internal: the reason a checkpoint cannot be used (becomes the warning's text)."""


def _read_verified(path) -> tuple[dict, memoryview]:
    try:
        with open(path, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        raise _Unusable("no checkpoint file") from None
    except OSError as err:
        raise _Unusable(f"cannot read it ({err})") from None
    minimum = len(MAGIC) + _LENGTH.size + _DIGEST_BYTES
    if len(data) < minimum:
        raise _Unusable(f"truncated: {len(data)} bytes, fewer than the {minimum} of an empty one")
    if not data.startswith(MAGIC):
        raise _Unusable("not a repro checkpoint (bad magic bytes)")
    body, digest = memoryview(data)[:-_DIGEST_BYTES], data[-_DIGEST_BYTES:]  # no copy of the body
    if hashlib.sha256(body).digest() != digest:
        raise _Unusable("checksum mismatch: the file is truncated or corrupt")
    (header_len,) = _LENGTH.unpack_from(body, len(MAGIC))
    start = len(MAGIC) + _LENGTH.size
    try:
        header = json.loads(bytes(body[start : start + header_len]).decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise _Unusable(f"unreadable header ({err})") from None
    payload = body[start + header_len :]
    if header.get("format") != 1 or len(payload) != header.get("payload_nbytes"):
        raise _Unusable("unknown format or payload length mismatch")
    return header, payload


def _restore_leaf(record: dict, like, payload: memoryview):
    """Rebuild one leaf from its bytes, in the kind of container `like` is."""
    if _is_key(like):
        data = np.frombuffer(
            payload[record["offset"] : record["offset"] + record["nbytes"]],
            dtype=np.dtype(record["data_dtype"]),
        ).reshape(record["data_shape"])
        key = jax.random.wrap_key_data(data.copy(), impl=record["key_impl"])
        if key.dtype != like.dtype:
            raise _Unusable(f"{record['path']}: key type {key.dtype}, expected {like.dtype}")
        return _placed_like(key, like)
    like_dtype = getattr(like, "dtype", None)
    like_dtype = np.dtype(like_dtype if like_dtype is not None else np.asarray(like).dtype)
    chunk = payload[record["offset"] : record["offset"] + record["nbytes"]]
    if len(chunk) != like_dtype.itemsize * int(np.prod(record["shape"], dtype=np.int64)):
        raise _Unusable(f"{record['path']}: {len(chunk)} bytes do not fit {like_dtype.name}{record['shape']}")
    host = np.frombuffer(chunk, dtype=like_dtype).reshape(record["shape"]).copy()
    if isinstance(like, (bool, int, float)):
        return type(like)(host.item())
    if isinstance(like, np.ndarray):
        return host
    if isinstance(like, np.generic):
        return host[()]
    return _placed_like(jax.device_put(host), like)  # ShapeDtypeStruct etc.: a jax array


def _placed_like(array: jax.Array, like) -> jax.Array:
    """Place `array` as `like` is placed.

    A template committed to a device or sharding (explicit `device_put`, multi-device
    runs) gets the same sharding; an uncommitted one (what jitted functions return on one
    device) gets an uncommitted array: a committed one would make every jitted function
    of the training loop see another input placement and compile a second time.
    """
    if isinstance(like, jax.Array) and getattr(like, "committed", False):
        return jax.device_put(array, like.sharding)
    return array


def _check_matches(record: dict, path_str: str, like) -> None:
    if record["path"] != path_str:
        raise _Unusable(f"structure mismatch: leaf {record['path']} in the file, {path_str} expected")
    shape = _shape(like)
    if record["shape"] != shape:
        raise _Unusable(f"{path_str}: shape {tuple(record['shape'])} in the file, {tuple(shape)} expected")
    expected = _dtype_name(like)
    if record["dtype"] != expected:
        raise _Unusable(f"{path_str}: dtype {record['dtype']} in the file, {expected} expected")
    if _is_key(like) != (record["key_impl"] is not None):
        raise _Unusable(f"{path_str}: typed PRNG key on one side only")


def load(
    path: str | os.PathLike,
    like_pytree,
    *,
    config: Any = None,
    config_hash: str | None = None,
) -> tuple[Any, dict] | None:
    """Read the checkpoint at `path` into the structure of `like_pytree`.

    `like_pytree` is a pytree of the same structure as the saved state (for instance the
    freshly initialised state, or its `jax.eval_shape`); every leaf must match the saved
    one in key path, shape and dtype. If `config` (or its precomputed `config_hash`) is
    given, the checkpoint must have been written with the same config hash.

    Returns ``(state, meta)``, or ``None`` after a `CheckpointWarning` naming the reason
    when the checkpoint cannot be used; the caller then starts the run over.
    """
    expected_hash = config_hash if config_hash is not None else (
        _config_hash(config) if config is not None else None
    )
    try:
        header, payload = _read_verified(path)
        meta = header["meta"]
        if expected_hash is not None and meta.get("config_hash") != expected_hash:
            raise _Unusable(
                f"written under another config (hash {meta.get('config_hash')}, expected {expected_hash})"
            )
        like_leaves, treedef = jax.tree_util.tree_flatten_with_path(like_pytree)
        records = header["leaves"]
        if len(records) != len(like_leaves):
            raise _Unusable(
                f"structure mismatch: {len(records)} leaves in the file, {len(like_leaves)} expected"
            )
        restored = []
        for record, (key_path, like) in zip(records, like_leaves):
            _check_matches(record, jax.tree_util.keystr(key_path), like)
            restored.append(_restore_leaf(record, like, payload))
        state = jax.tree_util.tree_unflatten(treedef, restored)
    except (KeyError, TypeError, ValueError) as err:  # a header that passed the checksum yet is malformed
        reason = _Unusable(f"malformed header ({type(err).__name__}: {err})")
        warnings.warn(f"checkpoint {os.fspath(path)} not used: {reason}", CheckpointWarning, stacklevel=2)
        return None
    except _Unusable as reason:
        warnings.warn(f"checkpoint {os.fspath(path)} not used: {reason}", CheckpointWarning, stacklevel=2)
        return None
    return state, meta


_config_hash = config_hash  # `load` has a parameter of the same name


# ---------------------------------------------------------------- the resume rule

def describe_code(code: dict | None) -> str:
    """'commit 0123456789ab, source sha256:abababab': a code identity, as messages name it."""
    if not isinstance(code, dict) or not code.get("source"):
        return "unknown code (a checkpoint written before checkpoints recorded it)"
    commit = code.get("commit") or "no commit"
    return f"commit {str(commit)[:12]}, source {str(code.get('source'))[:19]}"


def read_meta(path: str | os.PathLike) -> dict | None:
    """The meta of a checkpoint file without restoring its state (None: unreadable; `load`
    then says why and the run starts over)."""
    try:
        header, _ = _read_verified(path)
        return header.get("meta") or {}
    except Exception:  # noqa: BLE001 - any unreadable file is left to load()'s warning
        return None


def resume_history(path: str | os.PathLike, wanted: dict, config_hash: str, now: dict,
                   force: bool, allow_code_change: bool = False) -> list[dict] | None:
    """Refuse a checkpoint of another config (RunError naming the fields), or remove it
    when `force`; refuse one written by other code than `now` (the running code's
    {"commit", "source"}; RunError naming both) unless `allow_code_change`. Returns the
    code history the resumed run continues (None: no usable checkpoint): one {"chunk",
    "commit", "source"} per code that trained it, from the chunk it started at."""
    path = Path(path)
    if not path.exists():
        return None
    meta = read_meta(path)
    if meta is None:
        return None
    differs = _config_differences(meta, wanted, config_hash)
    if differs:
        if not force:
            raise formats.RunError(f"{path} is the checkpoint of another config ({', '.join(differs)}); "
                                "pass --force to discard it and start over")
        path.unlink()
        return None
    history = meta.get("code_history")
    if not isinstance(history, list) or not history or not all(isinstance(h, dict) for h in history):
        code = meta.get("code") if isinstance(meta.get("code"), dict) else {}
        history = [{"chunk": 0, "commit": code.get("commit"), "source": code.get("source")}]
    written = {k: history[-1].get(k) for k in ("commit", "source")}
    # The package source decides (an uncommitted edit counts, a commit of docs does not);
    # the commit is named so the message says which program each side is.
    if written["source"] == now["source"]:
        return history
    if force and not allow_code_change:
        path.unlink()  # --force: start over under this code
        return None
    if not allow_code_change:
        raise formats.RunError(
            f"{path} was written by {describe_code(written)}; this is {describe_code(now)}. "
            "Resuming would mix the rows of two programs in one run: pass --allow-code-change "
            "to resume anyway (run.json then records every code and the chunk where it changed), "
            "or --force to start over")
    return history + [{"chunk": int(meta.get("chunks") or 0), **now}]


def _config_differences(meta: dict, wanted: dict, config_hash: str) -> list[str]:
    if "fingerprint" in meta:
        found = meta["fingerprint"]
        return formats.config_diff(formats.fingerprint(found, found.get("seed")), wanted)
    # written before checkpoints recorded their config: only the hash is known
    return [] if meta.get("config_hash") == config_hash else [
        f"config hash {meta.get('config_hash')} != {config_hash} (the fields are not recorded)"]
