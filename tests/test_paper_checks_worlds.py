"""The claim checker on the synthetic worlds that used to fool it (issue 22).

Each world is written as run folders with `repro.runs.folder.RunFolder.publish` (tests/claim_worlds.py),
128 episodes per evaluation, and judged by `paper_checks.judge_all` exactly as real runs
are: overlapping "about" windows, ties read as certainty, many claims without family-wise
control, a broken agent read as "the paper is wrong", overflowing numbers, unnamed dropped
seeds, a stale figure CSV and a one-sided "~8.7x". The counts of the issue's "Done when"
are asserted here on folders; `paper_checks.power` states the same rates over many more
draws (and a test below checks that it judges drawn worlds as `judge_all` judges folders).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from claim_worlds import (GPU, PAPER, curve, paper_spread, paper_world, publish, steps_of,
                          verdicts_by_id, window_evals, write_bench, write_draws, write_figures,
                          write_runs)
from paper_checks import CONTRADICTED, NOT_SHOWN, NOT_TESTABLE, RULE, SUPPORTED, judge_all, power
from paper_checks.claims import check_claims, claims_for, magnitude_windows
from paper_checks.stats import decide, fmt, one_sample, safe_mean_std, variance_ratio, welch
from repro import contracts

CLAIMS = claims_for("paper")  # the paper's own claims (a scale's analogues are judged there)
BY_ID = {c.id: c for c in CLAIMS}
READS = sorted({e for c in CLAIMS for e in c.reads})
"""Every experiment some claim reads (arms and controls)."""
DIRECTIONAL = [c for c in CLAIMS if c.directional]


def judge_folder_world(tmp_path: Path, world, spread, scale, seed: int, k: int, flat=False, bench=False):
    """Draw one world (`power.draw_world`), write it as run folders, judge it; `bench`:
    with a benchmark table at the paper's Figure 2 ratios."""
    rng = np.random.default_rng([seed, k])
    final = power.draw_world(world, spread, scale.name, 1, rng, window_evals(scale), experiments=READS)
    root = tmp_path / f"w{k}"
    write_draws(root, final, scale, flat=flat)
    if bench:
        write_bench(root, ppo=(16.0, 1.0), crl=(8.7, 1.0))
    return final, judge_all(root, scale.name)


# -- 1. magnitudes that discriminate -------------------------------------------------------


def test_magnitude_windows_meet_at_the_geometric_midpoints():
    w = magnitude_windows((150, 9, 2))
    assert w[9.0] == pytest.approx((math.sqrt(18), math.sqrt(1350)))
    assert w[2.0][1] == w[9.0][0] and w[9.0][1] == w[150.0][0]  # they touch, never overlap
    assert w[150.0][1] / 150 == pytest.approx(150 / w[150.0][0])  # outer edges mirror inner ones
    assert w[2.0][0] == pytest.approx(2 / (w[2.0][1] / 2))
    for tag, target in (("raw", 150), ("pd1", 9), ("pd5", 2)):
        assert BY_ID[f"fig4_distance_ratio_{tag}_about_{target}"].window == pytest.approx(w[float(target)])
    bad = dataclasses.replace(BY_ID["fig4_distance_ratio_pd5_about_2"], window=(0.632, 6.32))
    with pytest.raises(ValueError, match="overlap"):
        check_claims([*CLAIMS, dataclasses.replace(bad, id="old_reading")])
    check_claims(CLAIMS)  # the registry's own windows pass


def test_one_value_supports_at_most_one_magnitude():
    """On a grid of geometric means, with and without spread: never two "about"s at once."""
    mags = [c for c in CLAIMS if c.kind == "magnitude" and c.metric == "distance_ratio"]
    level, sd = np.meshgrid(np.log(np.geomspace(0.3, 3000, 400)), [0.0, 0.05, 0.3])
    e = one_sample(level, sd, 3, 0.05)
    supported = sum(np.asarray(decide(e, *np.log(c.window)).outcome) == SUPPORTED for c in mags)
    assert supported.max() == 1 and supported[0].sum() > 250  # exact values: one window each, inside 0.94-612


@pytest.mark.parametrize("spread_", [0.02, 0.25])
def test_a_ratio_of_five_for_pd1_and_pd5_supports_at_most_one_of_9_and_2(tmp_path, spread_):
    """The issue's world: PD-1 and PD-5 both at 5.0 supported "~9" and "~2" at once."""
    world = paper_world()
    world["crl_4c_pd1"]["distance_ratio"] = world["crl_4c_pd5"]["distance_ratio"] = 5.0
    spread = {**paper_spread(), "crl_4c_pd1": spread_, "crl_4c_pd5": spread_}
    ids = ["fig4_distance_ratio_pd1_about_9", "fig4_distance_ratio_pd5_about_2",
           "fig4_distance_ratio_pd5_lt_pd1"]
    write_runs(tmp_path, world, experiments=["crl_4c_raw", "crl_4c_pd1", "crl_4c_pd5"], spread=spread)
    got = verdicts_by_id(judge_all(tmp_path, "paper", claims=[BY_ID[i] for i in ids]))
    about = [got[i].verdict for i in ids[:2]]
    assert about.count(SUPPORTED) <= 1, about
    assert got["fig4_distance_ratio_pd5_about_2"].verdict != SUPPORTED  # 5.0 is not ~2
    assert got["fig4_distance_ratio_pd5_lt_pd1"].verdict == NOT_SHOWN  # a tie: no ordering shown
    assert got["fig4_distance_ratio_pd1_about_9"].a.level == pytest.approx(5.0, rel=0.05)
    if spread_ < 0.05:  # seeds within the floor: 5.0 is shown to be ~9, and shown not to be ~2
        assert about == [SUPPORTED, CONTRADICTED]


# -- 2. a floor on uncertainty: ties -------------------------------------------------------


def _tied(value: float, n: int) -> list[list[float]]:
    return [[value] * n]


def test_tied_seeds_at_0301_and_0300_are_not_shown(tmp_path):
    """0.301 x 3 against 0.300 x 3 SUPPORTED "r12 > r6" at p = 0 before the floor."""
    claim = BY_ID["fig6_r12_gt_r6"]
    steps = steps_of(PAPER)
    curves = {("crl_4c_pd5_r12", "easy_success", s): curve(0.301, steps) for s in range(3)}
    curves.update({("crl_4c_pd5_r6", "easy_success", s): curve(0.300, steps) for s in range(3)})
    write_runs(tmp_path, paper_world(), experiments=claim.reads, curves=curves)
    (v,) = judge_all(tmp_path, "paper", claims=[claim])
    assert v.verdict == NOT_SHOWN and v.p_value > 0.3, v.reason
    assert "judged at the evaluation's floor" in v.reason
    assert v.a.std == 0.0 and v.high - v.low > 0.05  # the interval has the evaluation's width


def test_an_all_zero_arm_decides_no_variance_claim(tmp_path):
    """An all-zero StableCRL arm SUPPORTED "Scaled more variable" at p = 0 before."""
    world = paper_world()
    world["stablecrl_4c_pd5"]["success"] = 0.0
    claim = BY_ID["fig8_scaled_more_variable_4c_pd5"]
    write_runs(tmp_path, world, experiments=claim.reads)
    (v,) = judge_all(tmp_path, "paper", claims=[claim])
    assert v.verdict == NOT_SHOWN and "variance is not measured" in v.reason
    assert math.isnan(v.p_value) and not v.family


def test_two_tied_scaled_seeds_are_not_less_variable(tmp_path):
    """At the gpu scale's 2 seeds, two collapsed Scaled seeds gave "less variable", CONTRADICTED."""
    claim = BY_ID["fig8_scaled_more_variable_4c_raw"]
    steps = steps_of(GPU)
    curves = {("stablecrl_scaled_4c_raw", "success", s): curve(0.2, steps) for s in range(2)}
    spread = {**paper_spread(), "stablecrl_4c_raw": 0.4}
    write_runs(tmp_path, paper_world(), experiments=claim.reads, scale=GPU, curves=curves, spread=spread)
    (v,) = judge_all(tmp_path, "gpu", claims=[claim])
    assert v.verdict == NOT_SHOWN and "variance is not measured" in v.reason
    v_direct = variance_ratio(0.0, 2, 0.2, 2, RULE, 0.03, 0.03)
    assert not v_direct.resolved and math.isnan(v_direct.p_less)


@pytest.mark.parametrize("scale", [PAPER, GPU], ids=lambda s: s.name)
def test_a_world_of_ties_is_never_supported_or_contradicted(tmp_path, scale):
    """Every arm at one value, every seed equal (success 0 or 0.4): no ordering is shown."""
    for value in (0.0, 0.4):
        world = {e: {m: (value if m in ("success", "easy_success") else v) for m, v in ms.items()}
                 for e, ms in power.null_world().items()}
        root = tmp_path / f"v{value}"
        write_runs(root, world, experiments=READS, scale=scale, spread={e: 0.0 for e in world})
        for v in judge_all(root, scale.name):
            if v.claim.directional:
                assert v.verdict in (NOT_SHOWN, NOT_TESTABLE), (value, v.claim.id, v.reason)


# -- 3. family-wise control ----------------------------------------------------------------


def test_null_worlds_rarely_support_any_directional_claim(tmp_path):
    """No arm differs: before, 17 of 20 worlds SUPPORTED some "A beats B"; now at most 3."""
    hits, reasons = 0, []
    for k in range(20):
        _, verdicts = judge_folder_world(tmp_path, power.null_world(), power.spreads(0.3, 0.3), PAPER, 22, k)
        found = [v for v in verdicts if v.claim.directional and v.verdict == SUPPORTED]
        hits += bool(found)
        reasons += [v.reason for v in found]
        # Every directional claim with a p-value is in the family (a variance claim whose
        # seeds fall within the floor has none).
        assert {v.claim.id for v in verdicts if v.family} == {
            v.claim.id for v in verdicts if v.claim.directional and not math.isnan(v.p_value)}
    assert hits <= 3, reasons


def test_without_the_family_rule_null_worlds_support_often():
    """The same worlds judged claim by claim at 5% (the old rule) support far more often."""
    each = dataclasses.replace(RULE, multiplicity="none")
    d = np.array([c.directional for c in claims_for("paper")])
    old = power.simulate(power.null_world(), power.spreads(0.3, 0.3), "paper", 200, seed=5, rule=each)
    new = power.simulate(power.null_world(), power.spreads(0.3, 0.3), "paper", 200, seed=5)
    assert np.mean(np.any(old[:, d] == SUPPORTED, axis=1)) >= 0.5
    assert np.mean(np.any(new[:, d] == SUPPORTED, axis=1)) <= 0.1


def test_rows_whose_agent_did_not_learn_carry_no_p_into_the_family(tmp_path):
    world = paper_world()
    claim = BY_ID["fig1_stablecrl_gt_crl_3c_pd5"]
    steps = steps_of(PAPER)
    flat = {(e, "reward", s): [0.5] * len(steps) for e in claim.experiments for s in range(3)}
    write_runs(tmp_path, world, experiments=READS, curves=flat)
    verdicts = verdicts_by_id(judge_all(tmp_path, "paper"))
    v = verdicts[claim.id]
    assert v.verdict == NOT_SHOWN and "the agent did not learn" in v.reason
    assert not v.family and math.isnan(v.p_holm) and v.p_value < 0.05  # its own p, kept for reference
    m = sum(x.family for x in verdicts.values())
    assert m == len(DIRECTIONAL) - 1
    assert all(f"over the {m} directional" in x.reason for x in verdicts.values() if x.family)


# -- 4. learning controls ------------------------------------------------------------------


def test_an_agent_that_learns_nothing_contradicts_no_claim(tmp_path):
    """Nothing learns (flat curves, no success): the positive claims were CONTRADICTED."""
    final, verdicts = judge_folder_world(tmp_path, power.nothing_learns_world(), power.spreads(0.4),
                                         PAPER, 22, 0, flat=True)
    seeds = [v for v in verdicts if v.claim.kind != "speedup"]
    assert not [v.claim.id for v in verdicts if v.verdict in (CONTRADICTED, SUPPORTED)]
    assert all(v.verdict == NOT_SHOWN and "the agent did not learn" in v.reason for v in seeds), \
        {v.claim.id: v.reason for v in seeds if "did not learn" not in v.reason}
    for i in ("fig1_stablecrl_progress_4c_raw", "fig8_scaled_progress_5c_raw",
              "fig4_distance_ratio_pd1_about_9", "fig4_shortcut_raw_nearly_1"):
        assert "the claim's own test alone: the opposite shown" in verdicts_by_id(verdicts)[i].reason


def test_a_learning_agent_can_still_contradict_a_positive_claim(tmp_path):
    """The control is the agent's learning, not the claim: reward rose, success stayed 0."""
    world = paper_world()
    world["stablecrl_4c_raw"]["success"] = 0.0
    claim = BY_ID["fig1_stablecrl_progress_4c_raw"]
    write_runs(tmp_path, world, experiments=claim.reads)
    (v,) = judge_all(tmp_path, "paper", claims=[claim])
    assert v.verdict == CONTRADICTED and v.control_verdict == SUPPORTED, v.reason


# -- 5. numerics and reporting -------------------------------------------------------------


def test_huge_ratios_stay_finite(tmp_path):
    """A ratio of 1e308 gave an infinite mean and a NaN spread (NOT SHOWN with p = 0)."""
    mean, sd = safe_mean_std(np.array([1e308, 1e308, 1e308]))
    assert mean == 1e308 and sd == 0.0
    e = welch(1e200, 1e200, 3, 0.0, 1e199, 3)
    assert np.isfinite(e.se) and np.isfinite(e.df) and 2.0 <= e.df <= 4.0
    assert fmt(1e308) == "1e+308"
    claim = BY_ID["fig4_distance_ratio_raw_about_150"]
    steps = steps_of(PAPER)
    curves = {("crl_4c_raw", "distance_ratio", s): curve(x, steps) for s, x in enumerate((1e308, 1e308, 1e300))}
    write_runs(tmp_path, paper_world(), experiments=claim.reads, curves=curves)
    (v,) = judge_all(tmp_path, "paper", claims=[claim])
    assert v.verdict == CONTRADICTED and v.p_contra < 1e-3, v.reason
    assert math.isfinite(v.a.mean) and math.isfinite(v.a.std) and v.estimate > 1e299


def test_every_dropped_seed_is_named_with_its_reason(tmp_path):
    claim = BY_ID["fig7_r12_gt_entropy"]
    write_runs(tmp_path, paper_world(), experiments=claim.reads)
    folder = Path(contracts.run_dir("paper", "crl_4c_pd5_r12", 0, tmp_path))
    record = json.loads((folder / contracts.MANIFEST).read_text())
    (folder / contracts.MANIFEST).write_text(json.dumps({**record, "status": "running"}))
    steps = steps_of(PAPER)
    publish(tmp_path, PAPER, "crl_4c_pd5_ent001", 2,
            {"reward": curve(0.5, steps), "success": [0.0] * len(steps), "easy_success": [0.0] * len(steps),
             "distance_ratio": [-1.0] * len(steps)}, steps)  # no distance ratio a log can take
    (v,) = judge_all(tmp_path, "paper", claims=[claim])
    assert v.a.n == 2 and v.a.seeds == (1, 2)
    assert "crl_4c_pd5_r12 left out seed0 is incomplete" in v.reason
    ratio = dataclasses.replace(BY_ID["fig4_distance_ratio_pd5_about_2"], id="t", figure="fig7",
                                a="crl_4c_pd5_ent001", control=claim.control)
    (r,) = judge_all(tmp_path, "paper", claims=[ratio])
    assert "seed2 has a non-positive distance_ratio" in r.reason and r.a.n == 2


def test_a_stale_figure_csv_never_stands_in_for_unfinished_runs(tmp_path):
    claim = BY_ID["fig7_r12_gt_entropy"]
    world = paper_world()
    write_figures(tmp_path, world, figures=["fig7"], experiments=claim.reads)
    half = [s // 2 for s in steps_of(PAPER)]
    write_runs(tmp_path, world, experiments=["crl_4c_pd5_r12"], steps=half)
    (v,) = judge_all(tmp_path, "paper", claims=[claim])
    assert v.verdict == NOT_TESTABLE and "crl_4c_pd5_r12: 0 usable seed(s)" in v.reason
    assert v.a is None and "incomplete" in v.reason
    # Without any run folder of the experiment the table is read, and says so.
    for seed in range(3):
        for f in Path(contracts.run_dir("paper", "crl_4c_pd5_r12", seed, tmp_path)).iterdir():
            f.unlink()
    (v,) = judge_all(tmp_path, "paper", claims=[claim])
    assert v.verdict == SUPPORTED and v.source == "fig7.csv"


def test_the_point_speedup_is_two_sided_and_up_to_one_sided(tmp_path):
    """Figure 2's "~8.7x" is a point value: 900x does not support it; "up to ~16x" is a bound."""
    write_bench(tmp_path, ppo=(900_000.0, 1_000.0), crl=(900_000.0, 1_000.0))
    got = verdicts_by_id(judge_all(tmp_path, "paper", claims=[c for c in CLAIMS if c.kind == "speedup"]))
    assert got["fig2_crl_8c_speedup"].verdict == CONTRADICTED and "above" in got["fig2_crl_8c_speedup"].reason
    assert got["fig2_ppo_3c_speedup"].verdict == SUPPORTED and "one-sided" in got["fig2_ppo_3c_speedup"].reason
    write_bench(tmp_path, crl=(170_000.0, 18_000.0))  # 9.4x: inside [4.35, 17.4]
    (crl,) = judge_all(tmp_path, "paper", claims=[BY_ID["fig2_crl_8c_speedup"]])
    assert crl.verdict == SUPPORTED


# -- whole worlds: the Done-when counts, and the simulator against the folders -------------


def test_gpu_worlds_where_the_paper_is_right_rarely_contradict(tmp_path):
    """12 gpu-scale worlds (2 seeds, 25% spread): before, 10 of 12 showed a CONTRADICTED."""
    contradicted = []
    for k in range(12):
        _, verdicts = judge_folder_world(tmp_path, paper_world(), power.spreads(0.25), GPU, 122, k)
        contradicted.append([v.claim.id for v in verdicts if v.verdict == CONTRADICTED])
    assert sum(bool(c) for c in contradicted) <= 1, contradicted


def test_paper_worlds_at_25pct_spread_keep_35_of_56_supported_as_simulated(tmp_path):
    """Mean SUPPORTED over folder worlds >= 35 of 56, and each world's verdicts are exactly
    what `power.judge_draws` (the power table's engine) gives for the same draws."""
    counts = []
    for k in range(8):
        final, verdicts = judge_folder_world(tmp_path, paper_world(), power.spreads(0.25), PAPER, 225, k,
                                             bench=True)
        start = {key: np.zeros_like(x) for key, x in final.items()}
        engine = power.judge_draws(final, start, "paper", window_evals(PAPER), ratios=power.PAPER_RATIOS)[0]
        assert [v.verdict for v in verdicts] == list(engine)
        counts.append(sum(v.verdict == SUPPORTED for v in verdicts))
    assert len(verdicts) == 56 and np.mean(counts) >= 35, counts
