"""Issue 42: a numeric fault is never silent. A PPO update whose approx_kl or losses are
non-finite or far outside PPO's range (`repro.agents.ppo.config.FAULT_LIMITS`) is counted in
metrics.csv's `numeric_fault` column (`repro.agents.ppo.train.update_fault`, against a
Python reference), makes the run's status diverged (`repro.runs.done_rule.numeric_fault`,
`inspect_run`, `python -m repro.runs.done_rule`, the pipeline's status table), and no figure
averages the faulty evaluations in, nor does any claim (`repro.runs.done_rule.carry_from`,
`RunStatus.carried_metrics`)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from repro import contracts
from repro.agents.ppo.config import FAULT_LIMITS
from repro.pipeline import aggregate, status as pipeline_status
from repro.registry.experiments import SCALES
from repro.runs import done_rule
from repro.runs.folder import RunFolder

SCALE = "smoke"
BUDGET = SCALES[SCALE].env_steps
STEPS = (0, BUDGET // 2, BUDGET)
PPO_COLUMNS = ("approx_kl", "clip_fraction", "policy_loss", "value_loss", "entropy", "numeric_fault")


def ppo_rows(kl=(0.02, 0.03), policy_loss=(0.1, -0.2), fault=(0, 0), reward=(0.1, 0.4, 0.9)):
    """metrics.csv rows of a PPO run: an evaluation before training (no training metrics),
    then one per chunk."""
    rows = [{"env_steps": 0, "raw_steps": 0, "reward": reward[0], "success": 0.0,
             "easy_success": 0.0, "sps": None, **dict.fromkeys(PPO_COLUMNS)}]
    for i, step in enumerate(STEPS[1:]):
        rows.append({"env_steps": step, "raw_steps": 5 * step, "reward": reward[i + 1],
                     "success": 0.1 * (i + 1), "easy_success": 0.2 * (i + 1), "sps": 900.0,
                     "approx_kl": kl[i], "clip_fraction": 0.05, "policy_loss": policy_loss[i],
                     "value_loss": 50.0 + i, "entropy": 2.5, "numeric_fault": fault[i]})
    return rows


def ppo_run(root, seed, rows, experiment="ppo_4c_pd5"):
    folder = contracts.run_dir(SCALE, experiment, seed, root)
    columns = list(contracts.SHARED_COLUMNS) + [c for c in rows[0] if c not in contracts.SHARED_COLUMNS]
    RunFolder(folder, contracts.Identity(SCALE, experiment, seed)).write_run(
        rows, columns, device="cpu", git={"commit": "0123456789abcdef"}, wall_s=1.0)
    return folder


# ---------------------------------------------------------------- the agent's column


def update_fault_reference(steps: dict[str, np.ndarray]) -> float:
    """The rule in plain Python: any step's loss or KL not finite, or an iteration mean of
    a limited metric beyond its limit."""
    for name in ("total_loss", "policy_loss", "value_loss", "entropy", "approx_kl"):
        if not all(math.isfinite(v) for v in steps[name].ravel()):
            return 1.0
    for name, limit in FAULT_LIMITS.items():
        if abs(sum(steps[name].ravel()) / steps[name].size) > limit:
            return 1.0
    return 0.0


@pytest.mark.parametrize("case", ["healthy", "kl_inf_one_step", "kl_mean_high", "policy_loss_high",
                                  "value_loss_large_but_finite", "value_loss_nan", "kl_spike_averaged"])
def test_update_fault_matches_the_python_rule(case):
    import jax.numpy as jnp

    from repro.agents.ppo import losses
    from repro.agents.ppo.train import update_fault

    rng = np.random.default_rng(0)
    shape = (4, 3)  # epochs x minibatches
    steps = {name: rng.uniform(0.0, 0.05, shape) for name in losses.LossMetrics._fields}
    steps["value_loss"] = rng.uniform(10, 100, shape)
    if case == "kl_inf_one_step":
        steps["approx_kl"][2, 1] = np.inf
    elif case == "kl_mean_high":
        steps["approx_kl"][:] = 10.5
    elif case == "policy_loss_high":
        steps["policy_loss"][:] = -12.0
    elif case == "value_loss_large_but_finite":
        steps["value_loss"][:] = 1e6  # the reward's scale: not a fault
    elif case == "value_loss_nan":
        steps["value_loss"][0, 0] = np.nan
    elif case == "kl_spike_averaged":
        steps["approx_kl"][0, 0] = 11.0 * 12  # one step, mean 11 + the others
    metrics = losses.LossMetrics(**{k: jnp.asarray(v, jnp.float32) for k, v in steps.items()})
    want = update_fault_reference(steps)
    assert float(update_fault(metrics)) == want
    assert want == (0.0 if case in ("healthy", "value_loss_large_but_finite") else 1.0)


# ---------------------------------------------------------------- the run's status


def test_a_kl_beyond_the_limit_makes_a_complete_run_diverged(tmp_path, capsys):
    """A run that predates the `numeric_fault` column is judged by its logged approx_kl (the
    committed cpu ppo_1c_pd5 seed 2 logged 1.8e8 at its second evaluation)."""
    rows = [{k: v for k, v in r.items() if k != "numeric_fault"} for r in ppo_rows(kl=(0.5, 1.8e8))]
    folder = ppo_run(tmp_path, 0, rows)
    status = done_rule.inspect_run(folder)
    assert status.done
    assert isinstance(status.diverged, done_rule.NumericFault)
    assert status.diverged.env_steps == BUDGET and status.diverged.metrics == ("approx_kl",)
    assert "numeric fault at env_steps" in status.describe() and "approx_kl 1.8e+08" in status.describe()
    assert done_rule.main([str(folder)]) == 0  # complete (exit 0), and says so
    assert "numeric fault" in capsys.readouterr().out


def test_the_fault_column_and_the_policy_loss_limit_flag_a_run(tmp_path):
    by_column = done_rule.inspect_run(ppo_run(tmp_path, 0, ppo_rows(fault=(1, 0))))
    assert by_column.diverged == done_rule.NumericFault(STEPS[1], ("numeric_fault",), "1 faulty update")
    by_loss = done_rule.inspect_run(ppo_run(tmp_path, 1, ppo_rows(policy_loss=(0.1, -40.0))))
    assert by_loss.diverged.env_steps == BUDGET and by_loss.diverged.metrics == ("policy_loss",)
    healthy = done_rule.inspect_run(ppo_run(tmp_path, 2, ppo_rows(kl=(FAULT_LIMITS["approx_kl"], 0.1))))
    assert healthy.done and healthy.diverged is None  # at the limit is not beyond it


def test_the_earlier_of_a_non_finite_value_and_a_fault_is_the_divergence(tmp_path):
    rows = ppo_rows(kl=(50.0, 0.01))
    rows[2]["value_loss"] = math.nan
    status = done_rule.inspect_run(ppo_run(tmp_path, 0, rows))
    assert isinstance(status.diverged, done_rule.NumericFault) and status.diverged.env_steps == STEPS[1]
    rows = ppo_rows(kl=(0.01, 50.0))
    rows[1]["value_loss"] = math.inf
    status = done_rule.inspect_run(ppo_run(tmp_path, 1, rows))
    assert not isinstance(status.diverged, done_rule.NumericFault)
    assert status.diverged.env_steps == STEPS[1] and status.diverged.metrics == ("value_loss",)


def test_the_pipeline_status_counts_a_faulty_run_as_diverged(tmp_path):
    statuses = {("ppo_4c_pd5", 0): done_rule.inspect_run(ppo_run(tmp_path, 0, ppo_rows(kl=(1e4, 0.1)))),
                ("ppo_4c_pd5", 1): done_rule.inspect_run(ppo_run(tmp_path, 1, ppo_rows()))}
    row = pipeline_status._row(SCALE, "fig1", statuses)
    assert row.complete == 2 and row.diverged == 1


# ---------------------------------------------------------------- figures


def test_no_figure_averages_a_faulty_evaluation_in(tmp_path, capsys):
    """Seed 1 faults at the middle evaluation (KL 2.9e3, its reward there a finite 5.0):
    from there every metric of seed 1 carries its step-0 value, and the seed is named."""
    folders = [ppo_run(tmp_path, 0, ppo_rows(reward=(0.1, 0.4, 0.9))),
               ppo_run(tmp_path, 1, ppo_rows(kl=(2.9e3, 0.01), reward=(0.2, 5.0, 7.0))),
               ppo_run(tmp_path, 2, ppo_rows(reward=(0.3, 0.6, 1.1)))]
    out = tmp_path / "fig1.csv"
    assert aggregate.main(["--figure", "fig1", "--scale", SCALE, "--out", str(out), *map(str, folders)]) == 0
    log = capsys.readouterr().err
    assert ("DIVERGED ppo_4c_pd5 seed 1 numeric fault at env_steps 2,000 (approx_kl 2.9e+03, limit 10): "
            "from there every metric carries its last value before the fault") in log
    table = pd.read_csv(out, dtype={"diverged": str})
    table["diverged"] = table["diverged"].fillna("")
    reward = table[(table.experiment == "ppo_4c_pd5") & (table.metric == "reward")].set_index("env_steps")
    for step, own in ((STEPS[1], (0.4, 0.6)), (STEPS[2], (0.9, 1.1))):
        expected = np.array([own[0], 0.2, own[1]])  # seed 1: its step-0 reward, not 5.0 or 7.0
        assert reward.loc[step, "mean"] == pytest.approx(expected.mean())
        assert reward.loc[step, "std"] == pytest.approx(expected.std(ddof=1))
        assert reward.loc[step, "n_seeds"] == 3 and reward.loc[step, "diverged"] == "1"
    assert reward.loc[0, "diverged"] == ""
    # a training metric has no value before the fault: seed 1 drops out of it, named
    kl = table[(table.experiment == "ppo_4c_pd5") & (table.metric == "approx_kl")].set_index("env_steps")
    assert list(kl["n_seeds"]) == [2, 2] and list(kl["diverged"]) == ["", ""]
    assert kl.loc[STEPS[1], "mean"] == pytest.approx(0.02)


def test_no_claim_averages_a_faulty_evaluation_in(tmp_path):
    """The claims read a seed as the figures do: from its fault on (seed 1, KL 2.9e3 at the
    middle evaluation, its reward there a finite 5.0 and then 7.0) its final window holds
    its step-0 reward, and the arm's note names the seed."""
    from paper_checks.data import Results

    ppo_run(tmp_path, 0, ppo_rows(reward=(0.1, 0.4, 0.9)))
    ppo_run(tmp_path, 1, ppo_rows(kl=(2.9e3, 0.01), reward=(0.2, 5.0, 7.0)))
    found = Results(tmp_path, SCALES[SCALE]).arm("ppo_4c_pd5", "reward")
    assert found.arm is not None, found.problem
    values = dict(zip(found.arm.seeds, found.arm.values))
    assert values[1] == pytest.approx(0.2) and values[0] > 0.3
    assert "seed1 numeric fault at env_steps 2,000" in found.note
    assert "its last reward before that is carried into its final window" in found.note
