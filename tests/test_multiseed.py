"""Seeds trained as one vmapped program (repro.driver.multiseed, `repro train --seeds`): each seed's
folder holds the files a single-seed run writes, with the same numbers.

The reference is `repro.driver.training.run` of the same seed (the single-seed driver), the
smoke run test_policy.py uses too (smoke_runs.py).
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
import json
import math

import pytest

import smoke_runs
from helpers import kill_once_written
from repro import contracts
from repro.agents import evaluation
from repro.registry import experiments
from repro.driver import multiseed, policy, training
from repro.runs import formats, run_request
from repro.registry import config as run_config

# Every test here compiles or trains for minutes on 2 cores: outside `pytest -m "not slow"`.
pytestmark = pytest.mark.slow

AGENTS = smoke_runs.NAMES
SEEDS = [0, 1]
FIRST_CHUNK_REL = 1e-3
LATER_REL, LATER_ABS = 5e-2, 2e-2
"""Batched kernels round differently from unbatched ones (a few ulp per operation). After
one chunk of Adam steps the returns and losses differ by about 1e-4 relative (measured:
1.1e-4 at most); every later chunk starts from slightly different parameters and the
contact-rich episodes and PPO's clipping grow the difference (measured after two chunks:
up to 7e-3 relative, and 12% in the clip fraction, a count of samples past the clip
boundary). A wrong key or a mixed-up seed changes
the first chunk's numbers at order one, which the first-chunk tolerance catches."""
FIRST_EVAL_REL = 1e-2
"""The first evaluation after training (reward) runs its episodes with those parameters
through the contacts of the one-cube scene, which amplify the difference: measured on the
smoke CRL run (seed 1, one iteration a chunk, state compared leaf by leaf), the group and the
single run are bit-identical until the first gradient step, the parameters then differ by
1e-8 to 1e-6 and the critic losses agree to 7 digits, yet the actions of the next rollout,
1e-7 apart at its first decision, grow to 1e-5 and, in one environment, to 0.34 by the 16th;
the first-chunk reward then differs by about 0.25% (22.77 vs 22.83). A wrong key or seed
changes it at order one (the two seeds' rewards are compared below)."""
FIRST_CHUNK_ABS = 1e-3
"""The first chunk may also be this far apart in absolute terms. Its columns agree to
about 1e-4 absolute (measured, smoke CRL seed 1: critic and actor losses 9e-5, entropy 3.6e-4,
logsumexp 9e-5, shortcut accuracy 3.7e-4), which is 2e-5 relative for the losses (near 4.5)
but 0.3-0.4% for the columns whose values sit near zero: `entropy` (-0.098, the near-cancelling
sum of a Gaussian and a tanh-Jacobian term, each of order the action dimension) and
`logsumexp` (0.028, a mean of squares of near-zero numbers). The two seeds' first-chunk
entropies differ by 2.2 (checked below)."""
RATES = ("success", "easy_success")
COMPARED = 1
"""The seed compared with its single-seed run. At seed 0 the smoke PPO run's first chunk
ends with approx_kl near 12 (an unstable update), where rounding differences grow to
order one within the chunk (3.9 vmapped, 12.7 alone); seed 1's first chunk agreed to
1.1e-4 in every column when measured."""
EPISODES = experiments.SCALES["smoke"].eval_episodes


def read_rows(path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module", params=list(AGENTS))
def group_and_single(request, tmp_path_factory):
    """(agent, group root, single-seed folder of seed COMPARED)."""
    name = AGENTS[request.param]
    root = tmp_path_factory.mktemp(f"group_{request.param}")
    training.run_group(run_config.resolve(name, "smoke"), SEEDS, root, progress=None)
    return request.param, root / name, smoke_runs.single_run(request.param, COMPARED)


def test_parse_seeds():
    assert run_request.parse_seeds("0-2") == [0, 1, 2]
    assert run_request.parse_seeds("0,3,5") == [0, 3, 5]
    assert run_request.parse_seeds("0-1,4") == [0, 1, 4]
    for bad in ("2-0", "a", "1,1", "-1", "4294967296"):
        with pytest.raises(ValueError, match="seed"):
            run_request.parse_seeds(bad)


def test_vmapped_seed_equals_its_single_seed_run(group_and_single):
    agent, group, single = group_and_single
    if agent == "ppo":
        # The authors' normaliser (unclipped, std floor 1e-6) multiplies rounding
        # differences of batched kernels in near-constant inputs by up to 1e6, and the
        # ratio is taken across a normaliser update: approx_kl reaches 1e6-1e7 in smoke
        # iterations even at learning rate 0 (docs/agents_reference.md, "PPO's large
        # approx_kl", issue 24). Kept as the authors' behaviour; visible, not silent.
        pytest.xfail("smoke PPO: the authors' normaliser amplifies rounding (std floor 1e-6; "
                     "approx_kl 1e6-1e7 at learning rate 0): vmapped and single-seed runs "
                     "diverge at order one")
    vmapped_rows = read_rows(group / f"seed{COMPARED}" / "metrics.csv")
    single_rows = read_rows(single / "metrics.csv")
    assert list(vmapped_rows[0]) == list(single_rows[0])  # same columns, same order
    assert len(vmapped_rows) == len(single_rows)
    for index, (a, b) in enumerate(zip(vmapped_rows, single_rows)):
        assert a["env_steps"] == b["env_steps"] and a["raw_steps"] == b["raw_steps"]
        for column in a:
            if column in contracts.TIMING_COLUMNS:
                continue
            if b[column] == "":
                assert a[column] == "", column
                continue
            x, y = float(a[column]), float(b[column])
            where = (agent, column, a["env_steps"], x, y)
            if math.isnan(x) or math.isnan(y):
                assert math.isnan(x) and math.isnan(y), where
            elif index == 0:  # before training: the same init and episodes, exactly
                assert x == y, where
            elif column in RATES:  # a rounding difference may flip one episode
                assert abs(x - y) <= 1.0 / EPISODES + 1e-9, where
            elif index == 1:
                rel = FIRST_EVAL_REL if column in evaluation.METRICS else FIRST_CHUNK_REL
                assert x == pytest.approx(y, rel=rel, abs=FIRST_CHUNK_ABS), where
            else:
                assert x == pytest.approx(y, rel=LATER_REL, abs=LATER_ABS), where
    # The two seeds of the group are different runs.
    other = read_rows(group / f"seed{SEEDS[0]}" / "metrics.csv")
    assert [r["reward"] for r in other] != [r["reward"] for r in vmapped_rows]
    first = float(single_rows[1]["reward"])  # and the tolerance tells them apart
    assert abs(float(other[1]["reward"]) - first) > FIRST_EVAL_REL * abs(first), (other[1], single_rows[1])
    entropies = float(other[1]["entropy"]), float(single_rows[1]["entropy"])
    assert abs(entropies[0] - entropies[1]) > 100 * FIRST_CHUNK_ABS, entropies  # so does entropy's


def test_vmapped_folders_are_ordinary_run_folders(group_and_single):
    agent, group, single = group_and_single
    reference = json.loads((single / "run.json").read_text())
    for seed in SEEDS:
        record = json.loads((group / f"seed{seed}" / "run.json").read_text())
        assert record["seed"] == seed and record["status"] == "complete"
        assert record["seed_group"] == SEEDS
        assert record["config"] == reference["config"]
        assert set(reference) - {"files"} <= set(record), set(reference) - set(record)
        kept = policy.load(group / f"seed{seed}")
        assert kept.seed == seed and kept.chunks == reference["num_evals"] - 1
    # The vmapped seed's kept policy reproduces its own last row (its live evaluation).
    report = policy.eval_report(group / f"seed{SEEDS[1]}", None, None)
    last = read_rows(group / f"seed{SEEDS[1]}" / "metrics.csv")[-1]
    # (unbatched here, vmapped in training: rounding only)
    assert report["reward"] == pytest.approx(float(last["reward"]), rel=FIRST_CHUNK_REL)


def test_counters_stay_unbatched():
    """CRL's learn-or-collect branch tests a step counter: vmapped, it must stay a branch
    (an unbatched counter), not a select that runs the gradient steps for every seed."""
    import jax

    agent, _ = training.make_agent(run_config.resolve("crl_1c_pd5", "smoke"))
    keys = jax.numpy.stack([jax.random.PRNGKey(s) for s in SEEDS])
    _, _, _, axes = multiseed.vmapped(agent, keys)
    assert axes.iteration is None and axes.buffer.size is None
    assert axes.buffer.obs == 0 and axes.key == 0


# ---------------------------------------------------------------- a seed group resumes
#
# A seed group checkpoints (`repro train --seeds ... --checkpoint-every N` or `--stop-at T`)
# the vmapped state of all its seeds and every seed's rows in its first seed's folder. The
# reference is an uninterrupted group of the same seeds, trained by the same command in the
# same environment: each seed's metrics.csv must be the same, every column bitwise but the
# wall-time `sps` (the JAX implementation on the CPU reruns bit for bit; docs/gpu.md).

RESUMED = "crl_1c_pd5"  # CRL: its replay buffer is most of the state a checkpoint must carry


def _group_command(out_root, *extra) -> list[str]:
    return [sys.executable, "-m", "repro", "train", "--experiment", RESUMED, "--seeds",
            ",".join(map(str, SEEDS)), "--scale", "smoke", "--out-root", str(out_root), *extra]


def _train_env() -> dict:
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    env.pop("REPRO_JAX_CACHE", None)
    return env


def _group(out_root, *extra, expect: int = 0) -> str:
    done = subprocess.run(_group_command(out_root, *extra), env=_train_env(), capture_output=True,
                          text=True, timeout=1800)
    assert done.returncode == expect, (done.returncode, done.stderr[-3000:])
    return done.stderr


def _without_sps(folder) -> list[dict]:
    assert contracts.TIMING_COLUMNS == ("sps",)  # the only column left out; widen knowingly
    return [{k: v for k, v in row.items() if k not in contracts.TIMING_COLUMNS}
            for row in read_rows(folder / "metrics.csv")]


@pytest.fixture(scope="module")
def unbroken_group(tmp_path_factory):
    root = tmp_path_factory.mktemp("unbroken")
    _group(root)
    return root / RESUMED


def test_a_group_stopped_at_its_deadline_resumes_to_the_same_result(unbroken_group, tmp_path):
    first = tmp_path / RESUMED / f"seed{SEEDS[0]}"
    # --stop-at in the past: one chunk (every call makes progress), a checkpoint, exit 3.
    log = _group(tmp_path, "--stop-at", "1", expect=3)
    assert "stopped after chunk 1" in log, log[-3000:]
    assert (first / formats.CHECKPOINT_NAME).exists()
    for seed in SEEDS:
        assert not (tmp_path / RESUMED / f"seed{seed}" / "run.json").exists()  # nothing published
        staged = read_rows(formats.staging_dir(tmp_path / RESUMED / f"seed{seed}") / "metrics.csv")
        assert len(staged) == 2  # before training and after chunk 1
    log = _group(tmp_path, "--stop-at", str(time.time() + 3600))
    assert "resumed after chunk 1" in log, log[-3000:]
    for seed in SEEDS:
        folder = tmp_path / RESUMED / f"seed{seed}"
        record = json.loads((folder / "run.json").read_text())
        assert record["status"] == "complete" and record["resumed_from_chunk"] == 1
        assert record["seed_group"] == SEEDS
        assert _without_sps(folder) == _without_sps(unbroken_group / f"seed{seed}"), seed
    assert not (first / formats.CHECKPOINT_NAME).exists()  # removed once published
    # The two seeds of the group are different runs (the comparison can fail).
    assert _without_sps(tmp_path / RESUMED / f"seed{SEEDS[0]}") != _without_sps(
        tmp_path / RESUMED / f"seed{SEEDS[1]}")


def test_a_group_killed_after_a_checkpoint_resumes_to_the_same_result(unbroken_group, tmp_path):
    ckpt = tmp_path / RESUMED / f"seed{SEEDS[0]}" / formats.CHECKPOINT_NAME
    returncode, stderr = kill_once_written(_group_command(tmp_path, "--checkpoint-every", "1"),
                                           _train_env(), ckpt)
    assert returncode == -signal.SIGKILL, (returncode, stderr[-3000:])
    log = _group(tmp_path, "--checkpoint-every", "1")
    assert "resumed after chunk 1" in log, log[-3000:]
    for seed in SEEDS:
        assert _without_sps(tmp_path / RESUMED / f"seed{seed}") == _without_sps(unbroken_group / f"seed{seed}")
    assert not ckpt.exists()  # removed once published


def test_stop_at_needs_checkpoints_and_a_time(tmp_path):
    for extra, says in ((["--stop-at", "0"], "--stop-at is a time"),
                        (["--stop-at", "nan"], "--stop-at is a time")):
        done = subprocess.run(_group_command(tmp_path, *extra), capture_output=True, text=True,
                              timeout=300)
        assert done.returncode == 2 and says in done.stderr, done.stderr[-2000:]
    single = [sys.executable, "-m", "repro", "train", "--experiment", RESUMED, "--seed", "0",
              "--scale", "smoke", "--out", str(tmp_path / "one"), "--checkpoint-every", "0",
              "--stop-at", "5"]
    done = subprocess.run(single, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and "needs --checkpoint-every" in done.stderr, done.stderr[-2000:]
    assert not (tmp_path / "one").exists()
