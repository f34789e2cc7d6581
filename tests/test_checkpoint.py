"""repro.runs.checkpoint: bitwise round trips, and every unusable file refused with a warning.

The resume test at the end kills a real training process after its first checkpoint and
checks that the restarted run writes the same metrics.csv as an uninterrupted one.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import warnings

import flax.struct
import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from repro.runs import checkpoint, formats
from repro import contracts
from repro.runs.checkpoint import CheckpointWarning

from helpers import kill_once_written


@flax.struct.dataclass
class _TrainState:
    params: dict
    opt_state: tuple
    key: jax.Array
    step: jax.Array
    apply_fn: object = flax.struct.field(pytree_node=False, default=None)


def _apply(x):
    return x


def _state(seed: int = 0) -> _TrainState:
    """A small but realistic training state: params, Adam state, typed key, counters."""
    key = jax.random.key(seed)
    k1, k2 = jax.random.split(key)
    params = {
        "dense": {"kernel": jax.random.normal(k1, (3, 4)), "bias": jnp.zeros(4)},
        "log_std": jnp.full((2,), -0.5, jnp.bfloat16),
    }
    opt_state = optax.adam(3e-4).init(params)
    return _TrainState(params, opt_state, k2, jnp.asarray(7, jnp.int32), apply_fn=_apply)


def _odd_leaves() -> dict:
    """Leaves whose bits a careless format would lose."""
    nan_payload = np.array([0x7FC00001, 0xFFC12345, 0x00000001, 0x80000000], np.uint32).view(np.float32)
    return {
        "nan_payloads": nan_payload,  # NaNs with payloads, a denormal, -0.0
        "jax_nan": jnp.asarray(nan_payload),
        "bf16": jnp.asarray([1.5, -np.inf, np.nan], jnp.bfloat16),
        "f16": np.array([65504.0, -0.0], np.float16),
        "u64": np.array([2**64 - 1, 0], np.uint64),
        "i8": np.arange(-4, 4, dtype=np.int8).reshape(2, 4),
        "bool": np.array([True, False]),
        "empty": np.zeros((0, 3), np.float32),
        "np_scalar": np.float64(1 / 3),
        "py": (3, 0.1, True),
        "legacy_key": jax.random.PRNGKey(5),
        "rbg_key": jax.random.key(9, impl="rbg"),
        "keys": jax.random.split(jax.random.key(1), 3),
        "list": [jnp.ones((2, 2), jnp.int32), None],
    }


def _bits(leaf) -> tuple:
    if isinstance(leaf, jax.Array) and jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key):
        return ("key", str(leaf.dtype), np.asarray(jax.random.key_data(leaf)).tobytes())
    arr = np.asarray(leaf)
    return (type(leaf).__name__, arr.dtype.name, arr.shape, arr.tobytes())


def _assert_bitwise_equal(a, b) -> None:
    assert jax.tree_util.tree_structure(a) == jax.tree_util.tree_structure(b)
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        assert _bits(x) == _bits(y)


def _load_refused(path, like, **kw) -> str:
    """Load, expecting None and one CheckpointWarning; return the warning's text."""
    with pytest.warns(CheckpointWarning) as record:
        assert checkpoint.load(path, like, **kw) is None
    return str(record[0].message)


# --- round trips -------------------------------------------------------------------------


def test_round_trip_is_bitwise(tmp_path):
    state = {"train": _state(), "odd": _odd_leaves()}
    meta = {"config": {"lr": 3e-4, "agent": "crl"}, "evaluations": 2, "rows": [[1, 0.1]]}
    path = tmp_path / "ckpt.bin"
    stored = checkpoint.save(path, state, meta)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a usable checkpoint loads silently
        restored, meta_back = checkpoint.load(path, state, config=meta["config"])
    _assert_bitwise_equal(state, restored)
    assert meta_back == stored
    assert meta_back["rows"] == [[1, 0.1]] and meta_back["evaluations"] == 2
    assert meta_back["config_hash"] == checkpoint.config_hash(meta["config"])
    assert meta_back["checksum"].startswith("sha256:")
    # Static fields come from the template, so functions survive without being pickled.
    assert restored["train"].apply_fn is state["train"].apply_fn


def test_restored_keys_draw_the_same_numbers(tmp_path):
    state = _state(3)
    checkpoint.save(tmp_path / "c", state, {})
    restored, _ = checkpoint.load(tmp_path / "c", state)
    assert jax.random.key_impl(restored.key) == jax.random.key_impl(state.key)
    np.testing.assert_array_equal(
        jax.random.uniform(restored.key, (5,)), jax.random.uniform(state.key, (5,))
    )


def test_template_may_be_abstract(tmp_path):
    """The driver can pass jax.eval_shape of its init instead of a real state."""
    state = _state(1)
    checkpoint.save(tmp_path / "c", state, {})
    abstract = jax.eval_shape(lambda: _state(1))
    restored, _ = checkpoint.load(tmp_path / "c", abstract)
    _assert_bitwise_equal(state, restored)


def test_restored_arrays_are_placed_like_the_template(tmp_path):
    """Uncommitted stays uncommitted (else the driver's jitted loop compiles twice)."""
    device = jax.devices()[0]
    state = {
        "free": jnp.arange(4.0),
        "free_key": jax.random.key(0),
        "pinned": jax.device_put(jnp.arange(4.0), device),
        "pinned_key": jax.device_put(jax.random.key(1), device),
    }
    assert not state["free"].committed and state["pinned"].committed
    checkpoint.save(tmp_path / "c", state, {})
    restored, _ = checkpoint.load(tmp_path / "c", state)
    for name, leaf in restored.items():
        assert leaf.committed == state[name].committed, name
        assert leaf.sharding == state[name].sharding, name
    step = jax.jit(lambda s: jax.tree.map(lambda x: x, s))
    step(state)
    compiled = step._cache_size()
    step(restored)
    assert step._cache_size() == compiled, "a restored state compiled the step again"


def test_save_replaces_atomically(tmp_path, monkeypatch):
    path = tmp_path / "c"
    checkpoint.save(path, _state(0), {"evaluations": 1})
    import repro.atomic

    def fail(*args):
        raise OSError("killed during rename")

    monkeypatch.setattr(repro.atomic.os, "replace", fail)
    with pytest.raises(OSError):
        checkpoint.save(path, _state(1), {"evaluations": 2})
    monkeypatch.undo()
    restored, meta = checkpoint.load(path, _state(0))
    _assert_bitwise_equal(_state(0), restored)  # the old checkpoint, intact
    assert meta["evaluations"] == 1
    assert os.listdir(tmp_path) == ["c"]  # no temporary file left behind


# --- unusable files ----------------------------------------------------------------------


def test_missing_file_warns(tmp_path):
    assert "no checkpoint" in _load_refused(tmp_path / "absent", _state())


@pytest.mark.parametrize("keep", [0, 10, 16, 24, 100, 0.5, -33, -32, -1])
def test_truncated_file_is_refused(tmp_path, keep):
    path = tmp_path / "c"
    checkpoint.save(path, _state(), {"config": {"a": 1}})
    data = path.read_bytes()
    keep = int(len(data) * keep) if isinstance(keep, float) else keep
    path.write_bytes(data[:keep])
    _load_refused(path, _state())


def test_every_flipped_byte_is_detected(tmp_path):
    path = tmp_path / "c"
    checkpoint.save(path, _state(), {"config": {"a": 1}})
    data = path.read_bytes()
    positions = sorted(set(np.linspace(0, len(data) - 1, 60).astype(int)) | {len(data) - 1})
    for pos in positions:
        corrupt = bytearray(data)
        corrupt[pos] ^= 0x01
        path.write_bytes(bytes(corrupt))
        _load_refused(path, _state())
    path.write_bytes(data)
    assert checkpoint.load(path, _state()) is not None  # the undamaged file still loads


def test_foreign_file_is_refused(tmp_path):
    path = tmp_path / "c"
    path.write_bytes(b"PK\x03\x04" + os.urandom(500))
    _load_refused(path, _state())


def _saved(tmp_path, state, meta=None):
    path = tmp_path / "c"
    checkpoint.save(path, state, meta or {})
    return path


def test_shape_mismatch_is_refused(tmp_path):
    path = _saved(tmp_path, {"w": jnp.zeros((3, 4))})
    assert "shape" in _load_refused(path, {"w": jnp.zeros((4, 3))})


def test_dtype_mismatch_is_refused(tmp_path):
    path = _saved(tmp_path, {"w": jnp.zeros(4, jnp.float32)})
    assert "dtype" in _load_refused(path, {"w": jnp.zeros(4, jnp.int32)})
    assert "dtype" in _load_refused(path, {"w": jnp.zeros(4, jnp.bfloat16)})


def test_structure_mismatch_is_refused(tmp_path):
    path = _saved(tmp_path, {"a": jnp.zeros(2), "b": jnp.ones(2)})
    assert "structure" in _load_refused(path, {"a": jnp.zeros(2)})
    assert "structure" in _load_refused(path, {"a": jnp.zeros(2), "c": jnp.ones(2)})
    assert "structure" in _load_refused(path, {"a": jnp.zeros(2), "b": jnp.ones(2), "c": 1.0})


def test_key_mismatch_is_refused(tmp_path):
    path = _saved(tmp_path, {"k": jax.random.key(0)})
    _load_refused(path, {"k": jax.random.key(0, impl="rbg")})  # another implementation
    _load_refused(path, {"k": jax.random.PRNGKey(0)})  # typed key vs raw uint32 key
    path = _saved(tmp_path, {"k": jax.random.PRNGKey(0)})
    _load_refused(path, {"k": jax.random.key(0)})


def test_other_config_is_refused(tmp_path):
    config = {"experiment": "crl_4c_pd5", "scale": "smoke", "seed": 0}
    path = _saved(tmp_path, _state(), {"config": config})
    assert checkpoint.load(path, _state(), config=dict(config)) is not None
    assert "config" in _load_refused(path, _state(), config={**config, "seed": 1})
    assert "config" in _load_refused(path, _state(), config_hash="0" * 64)
    path = _saved(tmp_path, _state(), {})  # written without a config: never matches one
    _load_refused(path, _state(), config=config)


def test_config_hash_is_canonical():
    assert checkpoint.config_hash({"a": 1, "b": [1, 2]}) == checkpoint.config_hash({"b": [1, 2], "a": 1})
    assert checkpoint.config_hash({"a": 1}) != checkpoint.config_hash({"a": 1.5})


# --- resume of a real training process -----------------------------------------------------
#
# A run killed (SIGKILL, as a preemption or node failure would) after its first checkpoint
# and started again with the same output folder must end with the same metrics.csv as an
# uninterrupted run of the same seed: every column bitwise (the CSV holds each float's
# shortest round-trip repr) except the wall-time column `sps`
# (repro.contracts.TIMING_COLUMNS). A checkpoint cut short before the restart is refused
# with a warning and the run starts over, to the same result.

RESUME_EXPERIMENTS = os.environ.get("REPRO_RESUME_TEST_EXPERIMENTS", "crl_1c_pd5 ppo_1c_pd5").split()


def _train_command(experiment: str, out) -> list[str]:
    return [sys.executable, "-m", "repro", "train", "--experiment", experiment, "--seed", "0",
            "--scale", "smoke", "--out", str(out)]


def _train_env() -> dict:
    """The suite's environment (its compilation cache, conftest.py) on the CPU."""
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    env.pop("REPRO_JAX_CACHE", None)
    return env


def _finish(experiment: str, out, env) -> str:
    done = subprocess.run(_train_command(experiment, out), env=env, capture_output=True, text=True,
                          timeout=1800)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stderr


def _kill_after_first_checkpoint(experiment: str, out, env) -> None:
    ckpt = out / formats.CHECKPOINT_NAME
    returncode, stderr = kill_once_written(_train_command(experiment, out), env, ckpt)
    assert returncode == -signal.SIGKILL, (
        f"the run was to be killed after its first checkpoint, but it ended with status "
        f"{returncode} (checkpoint {'seen' if ckpt.exists() else 'never written'})\n{stderr[-3000:]}"
    )
    assert ckpt.exists()


def _metrics_rows(out) -> tuple[list[str], list[list[str]]]:
    with open(out / "metrics.csv", newline="") as f:
        header, *rows = list(csv.reader(f))
    return header, rows


def _without_timing(header, rows):
    keep = [i for i, name in enumerate(header) if name not in contracts.TIMING_COLUMNS]
    return [header[i] for i in keep], [[row[i] for i in keep] for row in rows]


@pytest.mark.slow
@pytest.mark.parametrize("experiment", RESUME_EXPERIMENTS)
def test_killed_run_resumes_to_the_same_metrics(tmp_path, experiment):
    assert contracts.TIMING_COLUMNS == ("sps",)  # the only column excluded below; widen knowingly
    env = _train_env()
    uninterrupted, resumed, restarted = tmp_path / "whole", tmp_path / "resumed", tmp_path / "corrupt"
    _finish(experiment, uninterrupted, env)

    _kill_after_first_checkpoint(experiment, resumed, env)
    # A killed run publishes nothing: its rows so far are staged (repro.runs.folder).
    assert not (resumed / "run.json").exists()
    header, rows = _metrics_rows(formats.staging_dir(resumed))
    assert json.loads((formats.staging_dir(resumed) / "run.json").read_text())["status"] == "running"
    expected_header, expected_rows = _metrics_rows(uninterrupted)
    assert len(rows) < len(expected_rows), "killed too late: nothing left to resume"
    # The same killed folder, with its checkpoint cut short (a partial write).
    shutil.copytree(resumed, restarted)
    ckpt = restarted / formats.CHECKPOINT_NAME
    ckpt.write_bytes(ckpt.read_bytes()[: ckpt.stat().st_size // 2])

    log = _finish(experiment, resumed, env)
    assert "resumed after chunk" in log, log[-3000:]
    assert json.loads((resumed / "run.json").read_text())["resumed_from_chunk"] == len(rows) - 1
    assert _without_timing(*_metrics_rows(resumed)) == _without_timing(expected_header, expected_rows)
    assert not (resumed / formats.CHECKPOINT_NAME).exists()  # removed once the run is complete

    log = _finish(experiment, restarted, env)
    assert "CheckpointWarning" in log and "not used" in log, log[-3000:]
    assert "resumed after chunk" not in log
    assert json.loads((restarted / "run.json").read_text())["resumed_from_chunk"] is None
    assert _without_timing(*_metrics_rows(restarted)) == _without_timing(expected_header, expected_rows)
