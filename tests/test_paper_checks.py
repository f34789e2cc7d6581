"""Tests of the claim checker (paper_checks).

Three layers:

1. The rule's helpers against scipy (t-tests, t intervals, noncentral-t power), the
   evaluation floors, and the definitions of Holm's and Benjamini-Hochberg's methods.
2. Simulations of many synthetic worlds at once (vectorised, fixed seeds) with realistic
   seed-to-seed spread (a coefficient of variation of 25-50%, docs/statistics.md says
   why): power at the paper's effect size and seed count, the false-SUPPORT rate of a
   null world, a reversed world reading CONTRADICTED; the power table against the docs.
3. The wiring, on synthetic results written as the pipeline writes them
   (tests/claim_worlds.py: per-seed `runs/<experiment>/seed<k>/metrics.csv`, or
   `figN.csv` only): a clean "paper world" (8% spread, 60% for StableCRL-Scaled) where
   every claim is SUPPORTED, each claim reversed on its own and CONTRADICTED, a world
   where nothing learns and no negative claim is SUPPORTED, missing or unfinished runs
   NOT TESTABLE, the smoke scale NOT TESTABLE throughout.

tests/test_paper_checks_worlds.py holds the worlds that used to fool the checker.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from paper_checks import (CONTRADICTED, NOT_SHOWN, NOT_TESTABLE, RULE, SUPPORTED, Arm,
                          decide, final_window, holm, judge_all, one_sample, seed_final, summarise,
                          welch)
from paper_checks import power, tables
from paper_checks.__main__ import main
from paper_checks.claims import EARLY, NEGATIVE_KINDS, VERDICTS, Verdict, claims_for, passages
from paper_checks.stats import bh, floor_sd, variance_outcome, variance_ratio
from claim_worlds import (GPU, PAPER, curve, needed, paper_spread, paper_world, reverse, steps_of,
                          verdicts_by_id, write_bench, write_figures, write_runs)
from repro import contracts
from repro.registry.experiments import FIGURES, SCALES, get_experiment

ROOT = Path(__file__).resolve().parents[1]
CLAIMS = claims_for("paper")  # the paper's own claims (a scale's analogues are judged there)
SEED_CLAIMS = [c for c in CLAIMS if c.kind != "speedup"]
SPEED_CLAIMS = [c for c in CLAIMS if c.kind == "speedup"]
ALL_EXPERIMENTS = sorted({e for exps in FIGURES.values() for e in exps})
BY_ID = {c.id: c for c in CLAIMS}


# -- the rule's helpers against scipy ------------------------------------------------------


def test_seed_final_is_the_mean_of_the_final_window():
    steps = [5 * i for i in range(41)]  # the paper scale: the last three
    values = [i / 40 for i in range(41)]
    assert final_window(steps, values) == pytest.approx([38 / 40, 39 / 40, 1.0])
    assert seed_final(steps, values) == pytest.approx(39 / 40)
    # 6 evaluations over 5 units (the gpu scale): only 4 and 5 lie in the last quarter.
    assert final_window([0, 1, 2, 3, 4, 5], [0.0, 0.1, 0.2, 0.3, 0.4, 0.6]) == pytest.approx([0.4, 0.6])
    assert seed_final([5, 4, 3], [0.6, 0.4, 0.3]) == pytest.approx(0.5)
    assert seed_final([7], [0.25]) == pytest.approx(0.25)
    with pytest.raises(ValueError):
        seed_final([], [])


def test_summary_uses_the_sample_standard_deviation():
    arm = summarise("a", "m", [1.0, 2.0, 3.0])
    assert (arm.mean, arm.std, arm.n) == (2.0, 1.0, 3)


def test_welch_decision_matches_scipy_ttest_in_both_directions():
    rng = np.random.default_rng(0)
    for _ in range(20):
        xa = rng.normal(0.5, 0.1, rng.integers(2, 7))
        xb = rng.normal(0.45, 0.2, rng.integers(2, 7))
        e = welch(xa.mean(), xa.std(ddof=1), xa.size, xb.mean(), xb.std(ddof=1), xb.size)
        greater = stats.ttest_ind(xa, xb, equal_var=False, alternative="greater")
        less = stats.ttest_ind(xa, xb, equal_var=False, alternative="less")
        assert decide(e, lo=0.0).p == pytest.approx(greater.pvalue, rel=1e-9)
        assert decide(e, hi=0.0).p == pytest.approx(less.pvalue, rel=1e-9)
        assert e.est / e.se == pytest.approx(greater.statistic, rel=1e-9)
        assert e.df == pytest.approx(greater.df, rel=1e-9)
        d = decide(e, lo=0.0)
        ci = greater.confidence_interval(confidence_level=0.95)
        assert d.low == pytest.approx(ci.low, rel=1e-9)
        assert d.outcome == (SUPPORTED if greater.pvalue < 0.05 else
                             CONTRADICTED if less.pvalue < 0.05 else NOT_SHOWN)


def test_bounds_against_a_number_are_one_sample_t_tests():
    xa = np.array([0.12, 0.18, 0.26])  # mean 0.187: the "under 20%" case
    d = decide(one_sample(xa.mean(), xa.std(ddof=1), 3), hi=0.2)
    ref = stats.ttest_1samp(xa, 0.2, alternative="less")
    assert d.p == pytest.approx(ref.pvalue, rel=1e-9)
    assert d.high == pytest.approx(ref.confidence_interval(0.95).high, rel=1e-9)
    assert d.outcome == NOT_SHOWN  # not shown below 0.2, and not above it either
    # [0.3, 0.5] is not "no progress" (the old rule passed it): its lower bound is far from 0.02.
    e = one_sample(0.4, np.std([0.3, 0.5], ddof=1), 2)
    assert decide(e, hi=0.02).outcome != SUPPORTED


def test_tost_is_two_one_sided_tests():
    rng = np.random.default_rng(1)
    xa, xb = rng.normal(0.50, 0.02, 5), rng.normal(0.52, 0.03, 4)
    e = welch(xa.mean(), xa.std(ddof=1), 5, xb.mean(), xb.std(ddof=1), 4)
    d = decide(e, lo=-0.1, hi=0.1)
    p_lo = stats.ttest_ind(xa + 0.1, xb, equal_var=False, alternative="greater").pvalue
    p_hi = stats.ttest_ind(xa - 0.1, xb, equal_var=False, alternative="less").pvalue
    assert d.p == pytest.approx(max(p_lo, p_hi), rel=1e-9)
    assert d.outcome == SUPPORTED
    # A difference outside the margin, shown: CONTRADICTED.
    assert decide(welch(0.8, 0.01, 3, 0.5, 0.01, 3), lo=-0.1, hi=0.1).outcome == CONTRADICTED


def test_no_uncertainty_decides_nothing():
    """Zero spread and no floor: NOT SHOWN with no p-value (it was SUPPORTED at p = 0)."""
    zeros = one_sample(0.0, 0.0, 3)
    for d in (decide(zeros, hi=0.02), decide(zeros, lo=0.02), decide(welch(0.3, 0.0, 2, 0.1, 0.0, 2), lo=0.0)):
        assert d.outcome == NOT_SHOWN and math.isnan(d.p) and math.isnan(d.p_contra)
    # With the floor of 384 episodes, an all-zero arm of 3 seeds is below 0.02 after all:
    floor = floor_sd("success", 0.0, 128, 3)
    assert floor == pytest.approx(math.sqrt((2 / 388) * (1 - 2 / 388) / 384))
    assert decide(one_sample(0.0, 0.0, 3, floor), hi=0.02).outcome == SUPPORTED
    assert decide(one_sample(0.0, 0.0, 3, floor), lo=0.02).outcome == CONTRADICTED
    # ... and two tied arms, or 0.3 against 0.1 with 2 tied seeds each, are what they are.
    tie = welch(0.0, 0.0, 2, 0.0, 0.0, 2, floor, floor)
    assert decide(tie, lo=0.0).outcome == NOT_SHOWN and decide(tie, hi=0.0).outcome == NOT_SHOWN
    f3, f1 = floor_sd("success", 0.301, 128, 3), floor_sd("success", 0.300, 128, 3)
    assert decide(welch(0.301, 0.0, 3, 0.300, 0.0, 3, f3, f1), lo=0.0).outcome == NOT_SHOWN
    # The floor is the evaluation's resolution, not a wall: 0.3 against 0.1 is resolved.
    f3, f1 = floor_sd("success", 0.3, 128, 3), floor_sd("success", 0.1, 128, 3)
    assert decide(welch(0.3, 0.0, 3, 0.1, 0.0, 3, f3, f1), lo=0.0).outcome == SUPPORTED


def test_minimum_detectable_effect_has_the_stated_power():
    """At a true distance of MDE from the limit, the noncentral t gives power ~ 0.8."""
    for n in (3, 5, 10):
        d = decide(one_sample(0.0, 1.0, n), lo=0.0)
        crit = stats.t.ppf(1 - RULE.alpha, n - 1)
        power = stats.nct.sf(crit, n - 1, d.mde / (1.0 / math.sqrt(n)))
        assert power == pytest.approx(RULE.power, abs=0.03), (n, power)


def _holm_by_definition(q, rank, m):
    """Holm's adjusted p of the rank-th smallest of m p-values `q` (sorted): a step-down max."""
    return min(1.0, max((m - j) * q[j] for j in range(rank + 1)))


def _bh_by_definition(q, rank, m):
    """Benjamini-Hochberg's adjusted p of the rank-th smallest: a step-up min."""
    return min(1.0, min(m * q[j] / (j + 1) for j in range(rank, m)))


@pytest.mark.parametrize("adjust, definition, seed", [(holm, _holm_by_definition, 2),
                                                      (bh, _bh_by_definition, 4)])
def test_adjustment_matches_its_definition(adjust, definition, seed):
    """Random p-value sets with missing members, against the formula written as a loop."""
    rng = np.random.default_rng(seed)
    for _ in range(20):
        p = rng.uniform(0, 0.2, rng.integers(1, 9))
        p[rng.uniform(size=p.size) < 0.2] = np.nan
        got = adjust(p)
        order = sorted((i for i in range(p.size) if not np.isnan(p[i])), key=lambda i: p[i])
        q = [p[i] for i in order]
        for rank, i in enumerate(order):
            assert got[i] == pytest.approx(definition(q, rank, len(order)))
        assert np.isnan(got[np.isnan(p)]).all()
    rows = rng.uniform(size=(5, 7))  # along the last axis, row by row
    assert np.allclose(adjust(rows), np.array([adjust(r) for r in rows]))


def test_variance_ratio_is_the_f_test():
    rng = np.random.default_rng(3)
    xa, xb = rng.normal(0, 2.0, 10), rng.normal(0, 1.0, 3)
    v = variance_ratio(xa.std(ddof=1), 10, xb.std(ddof=1), 3)
    ratio = np.var(xa, ddof=1) / np.var(xb, ddof=1)
    assert v.ratio == pytest.approx(ratio)
    assert v.p_greater == pytest.approx(stats.f.sf(ratio, 9, 2))
    # Power at the stated detectable ratio, from the F distribution itself.
    crit = stats.f.ppf(1 - RULE.alpha, 9, 2)
    assert stats.f.sf(crit / v.mde, 9, 2) == pytest.approx(RULE.power)


# -- simulations: many worlds with realistic seed spread -----------------------------------

WORLDS = 4000
SPREADS = power.SPREADS
"""Relative seed-to-seed standard deviation (coefficient of variation) of final performance."""
HEADLINE = power.HEADLINE


def _draw(rng, mean, spread, n, worlds=WORLDS):
    return power.draw(rng, mean, spread, n, worlds)


_beats = power.beats


def _rates(outcome):
    return {o: float(np.mean(outcome == o)) for o in (SUPPORTED, CONTRADICTED, NOT_SHOWN)}


@pytest.mark.parametrize("spread", (0.3, 0.4))
def test_power_of_the_headline_effect_at_the_papers_seed_count(spread):
    rng = np.random.default_rng(10)
    n = get_experiment("stablecrl_4c_pd5").paper_seeds
    a, b = (_draw(rng, m, spread, n) for m in HEADLINE)
    r = _rates(_beats(a, b))
    assert r[SUPPORTED] >= 0.8 and r[CONTRADICTED] == 0.0, r


def test_power_table_command_prints_and_writes(tmp_path, capsys):
    out = tmp_path / "power.csv"
    assert power.main(["--worlds", "200", "--world-draws", "10", "--out", str(out)]) == 0
    table = pd.read_csv(out)
    counts = table.scenario.str.contains("mean SUPPORTED")
    assert set(table.spread) == set(SPREADS) and table[~counts].supported.between(0, 1).all()
    assert table[counts].supported.between(0, len(CLAIMS)).all() and counts.sum() == 2 * len(SPREADS)
    assert table.contradicted.between(0, 1).all()
    assert "headline" in capsys.readouterr().out
    for bad in (["--worlds", "3"], ["--world-draws", "2"]):
        with pytest.raises(SystemExit):
            power.main(bad)


def test_power_limit_at_half_relative_spread_is_the_t_tests():
    """At 50% spread 3 seeds cannot reach 0.8: the simulation agrees with the noncentral t."""
    rng = np.random.default_rng(11)
    a = _draw(rng, 0.6, 0.5, 3, worlds=20000)
    b = np.zeros_like(a)  # "near zero" as exactly zero: the one-sample case
    simulated = _rates(_beats(a, b))[SUPPORTED]
    analytic = stats.nct.sf(stats.t.ppf(0.95, 2), 2, math.sqrt(3) / 0.5)
    assert simulated == pytest.approx(analytic, abs=0.03)
    assert simulated < 0.8  # docs/statistics.md reports this limit of 3 seeds


@pytest.mark.parametrize("spread", SPREADS)
def test_stablecrl_scaled_progress_with_ten_seeds(spread):
    rng = np.random.default_rng(12)
    n = get_experiment("stablecrl_scaled_5c_raw").paper_seeds
    a = _draw(rng, 0.1, spread, n)
    assert np.mean(power.above(a, 0.02) == SUPPORTED) >= 0.8


@pytest.mark.parametrize("spread", (0.3, 0.4))
def test_reversed_world_is_contradicted(spread):
    rng = np.random.default_rng(13)
    b, a = (_draw(rng, m, spread, 3) for m in HEADLINE)  # the claim is a > b; the world has a < b
    r = _rates(_beats(a, b))
    assert r[CONTRADICTED] >= 0.8 and r[SUPPORTED] == 0.0, r


@pytest.mark.parametrize("spread", SPREADS)
@pytest.mark.parametrize("n_a,n_b", [(2, 2), (3, 3), (10, 3)])
def test_null_world_rarely_supports_a_beats_claim(spread, n_a, n_b):
    rng = np.random.default_rng(14)
    a, b = _draw(rng, 0.4, spread, n_a), _draw(rng, 0.4, spread, n_b)
    mc = 3 * math.sqrt(0.05 * 0.95 / WORLDS)  # three Monte Carlo standard errors
    assert _rates(_beats(a, b))[SUPPORTED] <= 0.05 + 0.01 + mc  # Welch at few df: ~5%


@pytest.mark.parametrize("spread", SPREADS)
def test_null_at_the_limit_rarely_supports_a_negative_claim(spread):
    """True values on the limit: below-bound, TOST and variance claims SUPPORTED <= ~5%."""
    rng = np.random.default_rng(15)
    mc = 3 * math.sqrt(0.05 * 0.95 / WORLDS)
    at_bound = _draw(rng, 0.2, spread, 3)  # true mean exactly at "under 20%"
    below = decide(one_sample(at_bound.mean(1), at_bound.std(1, ddof=1), 3), hi=0.2).outcome
    assert np.mean(below == SUPPORTED) <= 0.05 + mc
    a, b = _draw(rng, 0.5, spread, 3), _draw(rng, 0.4, spread, 3)  # true gap = the 0.1 margin
    tost = decide(welch(a.mean(1), a.std(1, ddof=1), 3, b.mean(1), b.std(1, ddof=1), 3),
                  lo=-0.1, hi=0.1).outcome
    assert np.mean(tost == SUPPORTED) <= 0.05 + mc
    x, y = _draw(rng, 0.4, spread, 10), _draw(rng, 0.4, spread, 3)  # equal spreads
    v = variance_outcome(variance_ratio(x.std(1, ddof=1), 10, y.std(1, ddof=1), 3))
    assert np.mean(v == SUPPORTED) <= 0.05 + mc


# -- the registry of claims ----------------------------------------------------------------


def test_every_figure_has_claims_and_the_wording_fixes_are_there():
    assert {c.figure for c in CLAIMS} == {"fig1", "fig2", "fig3", "fig4", "fig5", "fig6", "fig7", "fig8"}
    assert BY_ID["fig6_r1_under_20pct"].kind == "below" and BY_ID["fig6_r1_under_20pct"].bound == 0.2
    assert BY_ID["fig2_ppo_3c_speedup"].target == 16.0 and BY_ID["fig2_crl_8c_speedup"].target == 8.7
    for tag, target in (("raw", 150), ("pd1", 9), ("pd5", 2)):
        assert BY_ID[f"fig4_distance_ratio_{tag}_about_{target}"].kind == "magnitude"
    assert BY_ID["fig4_shortcut_raw_nearly_1"].bound == 0.9
    for task in ("4c_pd5", "4c_raw", "5c_pd5"):
        assert BY_ID[f"fig8_scaled_more_variable_{task}"].kind == "more_variable"
        assert f"fig8_scaled_lt_stablecrl_{task}" in BY_ID
    for n in (3, 4):
        assert f"fig1_stablecrl_gt_crl_{n}c_raw" in BY_ID
    assert "fig1_stablecrl_gt_crl_5c_raw" not in BY_ID  # Figure 8: StableCRL makes no progress there
    near = [c for c in CLAIMS if "near zero" in c.statement]
    assert near and all(c.kind == "below" and c.bound == 0.02 for c in near)


def test_every_claim_about_an_agent_states_a_limit_a_reason_and_a_learning_control():
    registry = {e for exps in FIGURES.values() for e in exps}
    for c in CLAIMS:
        if c.kind == "speedup":
            assert c.control is None, c.id  # throughput is not a trained agent's behaviour
            continue
        assert c.control is not None and c.control.why, c.id
        assert set(c.control.experiments) <= registry
        if c.kind in NEGATIVE_KINDS:
            assert c.why and (c.bound is not None or c.margin is not None), c.id
        else:  # a positive claim's control reads the agent's own learning (reward over training)
            assert c.control.above is None and c.control.metric == "reward", c.id
    for claim_id in ("fig1_crl_none_3c_pd5", "fig1_stablecrl_progress_4c_raw", "fig3_crl_pd1_reward_gt_raw"):
        with pytest.raises(ValueError, match="control"):
            dataclasses.replace(BY_ID[claim_id], control=None)


def _squash(text: str) -> str:
    return re.sub(r"\s+", "", text)


def test_statements_are_quoted_from_the_vendored_passages_with_their_section():
    """Runs in every clone: the passages ship with the package (paper_quotes.json)."""
    texts = {p["section"]: [] for p in passages()}
    for p in passages():
        texts[p["section"]].append(_squash(p["text"]))
    for claim in CLAIMS:
        assert claim.section, claim.id
        for fragment in claim.statement.split("[...]"):
            assert any(_squash(fragment) in t for t in texts[claim.section]), (claim.id, fragment)


def test_vendored_passages_are_verbatim_from_the_paper():
    paper = ROOT.parent / "shared" / "paper.md"
    if not paper.is_file():
        pytest.skip(f"{paper} is not beside this checkout (the claims test above still runs)")
    text = _squash(paper.read_text())
    for p in passages():
        assert _squash(p["text"]) in text, p


def test_the_vendored_passages_are_package_data():
    data = json.loads((ROOT / "paper_checks" / "paper_quotes.json").read_text(encoding="utf-8"))
    assert len(data["passages"]) == len(passages()) > 0
    pyproject = (ROOT / "pyproject.toml").read_text()
    assert "paper_quotes.json" in pyproject or "*.json" in pyproject


# -- synthetic worlds on disk (tests/claim_worlds.py writes them) ------------------------


@pytest.fixture(scope="module")
def world_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("results")
    write_runs(root, paper_world())
    write_bench(root)
    return root


def test_every_claim_is_supported_when_the_paper_holds(world_dir):
    verdicts = judge_all(world_dir, "paper")
    assert len(verdicts) == len(CLAIMS)
    assert {v.claim.id: v.reason for v in verdicts if v.verdict != SUPPORTED} == {}
    for v in verdicts:
        assert v.label == ""  # the paper's budget
        if v.claim.kind != "speedup":
            assert v.source == "runs" and v.n_seeds == v.seeds_planned
            assert v.mde >= 0 and 0 <= v.p_value <= 1
            assert v.control_verdict == SUPPORTED  # every claim's agent learned
            if v.claim.directional:  # decided by the family's adjusted p
                assert v.family and v.p_value <= v.p_holm <= RULE.alpha
            else:
                assert not v.family and math.isnan(v.p_holm)


@pytest.mark.parametrize("claim", SEED_CLAIMS, ids=lambda c: c.id)
def test_each_claim_is_contradicted_when_reversed(tmp_path, claim):
    world, spread = reverse(claim, paper_world(), paper_spread())
    write_runs(tmp_path, world, experiments=needed(claim), spread=spread)
    (verdict,) = judge_all(tmp_path, "paper", claims=[claim])
    assert verdict.verdict == CONTRADICTED, verdict.reason
    assert verdict.compared and verdict.reason


def test_nothing_learns_supports_no_negative_claim(tmp_path):
    """Every agent stuck at its start: zero success, a noisy flat reward (40% seed spread)."""
    world = {name: {m: (0.3 if m == "reward" else 0.0) for m in values}
             for name, values in paper_world().items()}
    write_runs(tmp_path, world, spread={e: 0.4 for e in world}, flat=True)
    verdicts = judge_all(tmp_path, "paper")
    negative = [v for v in verdicts if v.claim.negative]
    assert negative and all(v.verdict == NOT_SHOWN for v in negative), \
        {v.claim.id: v.verdict for v in negative if v.verdict != NOT_SHOWN}
    assert any("no positive control" in v.reason for v in negative)
    assert not any(v.verdict == SUPPORTED and v.claim.kind in ("greater", "above") for v in verdicts)


def test_a_broken_control_makes_a_negative_claim_not_shown(tmp_path):
    claim = BY_ID["fig1_crl_none_4c_raw"]
    world = paper_world()
    world[claim.control.experiment]["success"] = 0.0
    write_runs(tmp_path, world, experiments=needed(claim))
    (v,) = judge_all(tmp_path, "paper", claims=[claim])
    assert v.verdict == NOT_SHOWN and "no positive control" in v.reason and v.control_verdict != SUPPORTED


@pytest.mark.parametrize("claim", [BY_ID[i] for i in (
    "fig3_crl_pd5_easy_gt_pd1", "fig6_r48_not_gt_r12", "fig1_stablecrl_comparable_ppo_5c_pd5",
    "fig1_crl_none_5c_pd5", "fig4_distance_ratio_raw_about_150", "fig8_scaled_more_variable_4c_pd5")],
    ids=lambda c: c.id)
def test_figure_csv_fallback_supports_and_contradicts(tmp_path, claim):
    held, reversed_ = tmp_path / "held", tmp_path / "reversed"
    figs = {claim.figure} | ({f for f, exps in FIGURES.items() if claim.control.experiment in exps}
                             if claim.control else set())
    write_figures(held, paper_world(), figures=sorted(figs), experiments=needed(claim))
    (ok,) = judge_all(held, "paper", claims=[claim])
    assert ok.verdict == SUPPORTED, ok.reason
    assert ok.source == f"{claim.figure}.csv"
    if claim.kind == "more_variable":
        return  # the figure writer's spreads are fixed; reversal is covered from run folders
    world, _ = reverse(claim, paper_world(), paper_spread())
    write_figures(reversed_, world, figures=sorted(figs), experiments=needed(claim))
    (bad,) = judge_all(reversed_, "paper", claims=[claim])
    assert bad.verdict == CONTRADICTED, bad.reason


def test_the_pipelines_own_figure_csvs_give_the_same_verdicts(world_dir, tmp_path):
    """Contract with repro.pipeline.aggregate: its figN.csv alone yields the run folders' verdicts."""
    aggregate = pytest.importorskip("repro.pipeline.aggregate")
    scale_dir = tmp_path / PAPER.name
    scale_dir.mkdir(parents=True)
    for fig, exps in FIGURES.items():
        paths = sorted(str(p) for e in exps for p in (world_dir / PAPER.name / "runs" / e).glob("seed*"))
        aggregate.figure_table(fig, paths).to_csv(scale_dir / f"{fig}.csv", index=False)
    from_runs = verdicts_by_id(judge_all(world_dir, "paper", claims=SEED_CLAIMS))
    for v in judge_all(tmp_path, "paper", claims=SEED_CLAIMS):
        assert v.source == f"{v.claim.figure}.csv"
        assert v.verdict == from_runs[v.claim.id].verdict == SUPPORTED, (v.claim.id, v.reason)
        if v.claim.log:  # log-normal moments of the table's mean and std: close, not equal
            assert v.a.level == pytest.approx(from_runs[v.claim.id].a.level, rel=0.01)
            continue
        assert v.a.mean == pytest.approx(from_runs[v.claim.id].a.mean)
        assert v.a.std == pytest.approx(from_runs[v.claim.id].a.std)


def test_below_the_papers_budget_claims_are_labelled_early_training(tmp_path):
    write_runs(tmp_path, paper_world(), scale=GPU)
    verdicts = judge_all(tmp_path, "gpu", claims=SEED_CLAIMS)
    assert {v.label for v in verdicts} == {EARLY}
    assert {v.budget_fraction for v in verdicts} == {GPU.env_steps / PAPER.env_steps}
    assert {v.n_seeds for v in verdicts} == {2}
    line = tables.to_markdown(verdicts, "gpu").splitlines()[2]
    assert line.startswith("Budget:") and "2.5%" in line and EARLY in line


def test_one_seed_is_not_testable(tmp_path):
    write_runs(tmp_path, paper_world(), seeds=1)
    for v in judge_all(tmp_path, "paper", claims=SEED_CLAIMS):
        assert v.verdict == NOT_TESTABLE
        assert "1 usable seed(s)" in v.reason and "need 2" in v.reason


def test_claims_read_the_seeds_the_figures_plan(tmp_path, capsys):
    """A seed folder beyond the scale's plan (here a fourth of three) is not read, as the
    figures do not plot it; the pipeline's `seeds` knob (`--seeds`) plans it in."""
    claim = BY_ID["fig7_r12_gt_entropy"]
    write_runs(tmp_path, paper_world(), experiments=claim.experiments, seeds=4)
    (planned,) = judge_all(tmp_path, "paper", claims=[claim])
    assert (planned.a.n, planned.b.n, planned.seeds_planned) == (3, 3, 3)
    assert planned.seeds_text() == "3 of 3, 3 of 3"
    (knob,) = judge_all(tmp_path, "paper", claims=[claim], seeds=4)
    assert (knob.a.n, knob.b.n, knob.seeds_planned) == (4, 4, 4)
    assert knob.a.mean != planned.a.mean  # the fourth seed's value counts only with the knob
    with pytest.raises(SystemExit) as exit_:
        main(["--scale", "paper", "--results-dir", str(tmp_path), "--seeds", "0"])
    assert exit_.value.code == 2 and "--seeds must be 1 <= seeds <= 1000, got 0" in capsys.readouterr().err


def test_a_missing_experiment_is_not_testable_and_named(tmp_path):
    world = paper_world()
    write_runs(tmp_path, world, experiments=[e for e in world if e != "crl_4c_pd5_r12"])
    for v in judge_all(tmp_path, "paper", claims=SEED_CLAIMS):
        if "crl_4c_pd5_r12" in v.claim.experiments:
            assert v.verdict == NOT_TESTABLE and "crl_4c_pd5_r12" in v.reason
        elif v.claim.control and v.claim.control.experiment == "crl_4c_pd5_r12":
            assert v.verdict == NOT_SHOWN and "crl_4c_pd5_r12" in v.reason
        else:
            assert v.verdict == SUPPORTED, (v.claim.id, v.reason)


def test_unfinished_runs_are_not_testable(tmp_path):
    half = [s // 2 for s in steps_of(PAPER)]
    claim = BY_ID["fig7_r12_gt_entropy"]
    write_runs(tmp_path, paper_world(), experiments=claim.experiments, steps=half)
    (v,) = judge_all(tmp_path, "paper", claims=[claim])
    assert v.verdict == NOT_TESTABLE and "incomplete" in v.reason


def test_a_diverged_seed_carries_its_last_finite_value_and_is_named(tmp_path):
    """repro.runs.formats's divergence rule, as in the figure CSVs: not dropped, not silently kept."""
    claim = BY_ID["fig7_r12_gt_entropy"]
    bad = curve(0.6, steps_of(PAPER))
    bad[-1] = float("nan")
    write_runs(tmp_path, paper_world(), experiments=claim.experiments,
               curves={("crl_4c_pd5_r12", "easy_success", 1): bad})
    (v,) = judge_all(tmp_path, "paper", claims=[claim])
    assert v.a.n == 3 and v.a.values[1] == pytest.approx(0.6)
    assert "seed1 diverged" in v.reason and "carried" in v.reason


def test_a_run_of_another_experiment_in_the_folder_is_not_read(tmp_path):
    claim = BY_ID["fig7_r12_gt_entropy"]
    write_runs(tmp_path, paper_world(), experiments=claim.experiments)
    folder = Path(contracts.run_dir("paper", "crl_4c_pd5_r12", 0, tmp_path))
    record = json.loads((folder / contracts.MANIFEST).read_text())
    (folder / contracts.MANIFEST).write_text(json.dumps({**record, "seed": 7}))
    (v,) = judge_all(tmp_path, "paper", claims=[claim])
    assert v.verdict == SUPPORTED and v.a.n == 2  # seed0's folder is invalid, seeds 1 and 2 count


def test_the_final_window_not_the_last_point_decides(tmp_path):
    """Last evaluation alone says both < r = 12; the mean of the final window says >."""
    claim = BY_ID["fig7_both_gt_r12"]
    steps = steps_of(PAPER, 41)
    scale = PAPER
    head = [0.0] * 38
    curves = {("stablecrl_4c_pd5", "easy_success", s): head + [0.9, 0.9, 0.1 + 0.01 * s] for s in range(3)}
    curves.update({("crl_4c_pd5_r12", "easy_success", s): head + [0.3, 0.3, 0.3 + 0.01 * s]
                   for s in range(3)})
    write_runs(tmp_path, paper_world(), experiments=claim.experiments, curves=curves, steps=steps,
               scale=scale, seeds=3)
    (v,) = judge_all(tmp_path, scale, claims=[claim])
    assert v.verdict == SUPPORTED, v.reason
    assert v.a.mean == pytest.approx((0.9 * 2 + 0.11) / 3)
    (last_only,) = judge_all(tmp_path, scale, rule=dataclasses.replace(RULE, final_evals=1), claims=[claim])
    assert last_only.verdict == CONTRADICTED


def test_in_the_claimed_direction_but_underpowered_is_not_shown(tmp_path):
    """The issue's case: [0.3, 0.5, 0.2] against [0.1, 0.15, 0.12] is NOT SHOWN, not a reversal."""
    claim = BY_ID["fig6_r12_gt_r6"]
    steps = steps_of(PAPER)
    head = [0.0] * (len(steps) - 1)
    curves = {("crl_4c_pd5_r12", "easy_success", s): head[:-1] + [x, x] for s, x in enumerate((0.3, 0.5, 0.2))}
    curves.update({("crl_4c_pd5_r6", "easy_success", s): head[:-1] + [x, x]
                   for s, x in enumerate((0.1, 0.15, 0.12))})
    write_runs(tmp_path, paper_world(), experiments=claim.experiments, curves=curves)
    (v,) = judge_all(tmp_path, "paper", claims=[claim])
    ref = stats.ttest_ind([0.3, 0.5, 0.2], [0.1, 0.15, 0.12], equal_var=False, alternative="greater")
    assert v.verdict == NOT_SHOWN and "detectable" in v.reason
    assert v.p_value == pytest.approx(ref.pvalue)
    assert v.mde > v.estimate > 0


def test_the_family_rule_is_benjamini_hochberg_over_the_directional_claims(world_dir):
    verdicts = judge_all(world_dir, "paper")
    members = [v for v in verdicts if v.family]
    assert [v.claim.id for v in members] == [c.id for c in CLAIMS if c.directional]
    for v, q in zip(members, bh([v.p_value for v in members])):
        assert v.p_holm == pytest.approx(q) and f"over the {len(members)} directional" in v.reason
    assert all(math.isnan(v.p_holm) for v in verdicts if not v.family)
    holm_rule = dataclasses.replace(RULE, multiplicity="holm")
    members = [v for v in judge_all(world_dir, "paper", rule=holm_rule) if v.family]
    for v, q in zip(members, holm([v.p_value for v in members])):
        assert v.p_holm == pytest.approx(q) and "Holm over" in v.reason
    with pytest.raises(ValueError, match="multiplicity"):
        dataclasses.replace(RULE, multiplicity="bonferroni")


# -- scales and Figure 2 -------------------------------------------------------------------


def test_smoke_scale_is_not_testable_with_a_reason(tmp_path):
    smoke = SCALES["smoke"]
    write_runs(tmp_path, paper_world(), scale=smoke, steps=steps_of(smoke, smoke.num_evals))
    write_bench(tmp_path)
    verdicts = judge_all(tmp_path, "smoke")
    assert len(verdicts) == len(CLAIMS)
    for v in verdicts:
        assert v.verdict == NOT_TESTABLE and "smoke" in v.reason and "cannot show" in v.reason


def test_speedup_within_the_tolerance_is_supported(tmp_path):
    write_bench(tmp_path)  # 15x and 9.4x
    got = verdicts_by_id(judge_all(tmp_path, "paper", claims=SPEED_CLAIMS))
    assert got["fig2_ppo_3c_speedup"].verdict == SUPPORTED
    assert got["fig2_ppo_3c_speedup"].estimate == pytest.approx(15.0)
    assert got["fig2_crl_8c_speedup"].verdict == SUPPORTED
    assert got["fig2_ppo_3c_speedup"].label == ""  # throughput is not a claim about training


def test_speedup_below_half_the_papers_is_contradicted(tmp_path):
    write_bench(tmp_path, ppo=(900_000.0, 200_000.0), crl=(170_000.0, 40_000.0))
    got = verdicts_by_id(judge_all(tmp_path, "paper", claims=SPEED_CLAIMS))
    assert got["fig2_ppo_3c_speedup"].verdict == CONTRADICTED  # 4.5x < 8x
    assert "PD-5" in got["fig2_ppo_3c_speedup"].compared and "4.5x" in got["fig2_ppo_3c_speedup"].compared
    assert got["fig2_crl_8c_speedup"].verdict == CONTRADICTED  # 4.25x < 4.35x


def test_speedup_is_not_testable_without_a_gpu_measurement(tmp_path):
    for v in judge_all(tmp_path, "paper", claims=SPEED_CLAIMS):
        assert v.verdict == NOT_TESTABLE and "no benchmark table" in v.reason
    write_bench(tmp_path, device="cpu:cpu")
    for v in judge_all(tmp_path, "paper", claims=SPEED_CLAIMS):
        assert v.verdict == NOT_TESTABLE and "no GPU setting" in v.reason


def test_speedup_compares_the_same_setting_only(tmp_path):
    path = write_bench(tmp_path)
    table = pd.read_csv(path)
    table = table[~((table.agent == "ppo") & (table.backend == "host"))]
    extra = table[(table.agent == "ppo") & (table.backend == "mjx")].assign(backend="host", control="raw")
    pd.concat([table, extra]).to_csv(path, index=False)
    got = verdicts_by_id(judge_all(tmp_path, "paper", claims=SPEED_CLAIMS))
    assert got["fig2_ppo_3c_speedup"].verdict == NOT_TESTABLE
    assert got["fig2_crl_8c_speedup"].verdict == SUPPORTED


def test_speedup_ignores_failed_benchmark_rows(tmp_path):
    path = write_bench(tmp_path)
    table = pd.read_csv(path)
    host = (table.agent == "crl") & (table.backend == "host")
    table.loc[host, "raw_steps_per_s"] = float("nan")
    table["status"] = "ok"
    table.loc[host, "status"] = "failed: XlaRuntimeError: RESOURCE_EXHAUSTED"
    table.to_csv(path, index=False)
    got = verdicts_by_id(judge_all(tmp_path, "paper", claims=SPEED_CLAIMS))
    assert got["fig2_crl_8c_speedup"].verdict == NOT_TESTABLE
    assert got["fig2_ppo_3c_speedup"].verdict == SUPPORTED


# -- outputs -------------------------------------------------------------------------------


def test_cli_writes_claims_csv_and_markdown(world_dir, tmp_path, capsys):
    out = tmp_path / "paper" / "claims.csv"
    assert main(["--scale", "paper", "--results-dir", str(world_dir), "--out", str(out)]) == 0
    table = pd.read_csv(out, keep_default_na=False)
    assert list(table.columns) == list(tables.COLUMNS)
    assert len(table) == len(CLAIMS) and set(table.verdict) == {SUPPORTED}
    assert set(table.scale) == {"paper"} and set(table.budget_fraction) == {1.0}
    for col in ("claim", "figure", "kind", "statement", "verdict", "compared", "limit", "section", "reason"):
        assert (table[col] != "").all(), col
    negative = table[table.kind.isin(NEGATIVE_KINDS)]
    assert (negative.control != "").all() and (negative.limit_why != "").all()
    md = out.with_suffix(".md").read_text()
    assert md.count(f"**{SUPPORTED}**") == len(CLAIMS)
    assert md.splitlines()[2].startswith("Budget:") and "| fig6 |" in md
    assert f"{len(CLAIMS)} SUPPORTED, 0 CONTRADICTED, 0 NOT SHOWN, 0 NOT TESTABLE" in capsys.readouterr().out


def test_cli_strict_exits_nonzero_on_a_contradiction(tmp_path):
    claim = BY_ID["fig6_r12_gt_r2"]
    world, spread = reverse(claim, paper_world(), paper_spread())
    write_runs(tmp_path, world, spread=spread)
    out = tmp_path / "paper" / "claims.csv"
    assert main(["--scale", "paper", "--results-dir", str(tmp_path), "--out", str(out)]) == 0
    assert main(["--scale", "paper", "--results-dir", str(tmp_path), "--out", str(out), "--strict"]) == 1
    table = pd.read_csv(out).set_index("claim")
    assert table.loc["fig6_r12_gt_r2", "verdict"] == CONTRADICTED
    assert set(table.verdict) <= set(VERDICTS)


def test_markdown_escapes_pipes():
    claim = dataclasses.replace(CLAIMS[0], summary="a | b")
    md = tables.to_markdown([Verdict(claim, SUPPORTED, "x", GPU)], "gpu")
    assert "a \\| b" in md


def test_verdict_names_are_checked():
    with pytest.raises(ValueError, match="allowed"):
        Verdict(CLAIMS[0], "PASS", "x", GPU)


def test_module_command_at_smoke_scale(tmp_path):
    """The exact command the pipeline's check rule runs."""
    out = tmp_path / "smoke" / "claims.csv"
    done = subprocess.run(
        [sys.executable, "-m", "paper_checks", "--scale", "smoke", "--results-dir", str(tmp_path),
         "--out", str(out)],
        cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )
    assert done.returncode == 0, done.stderr
    table = pd.read_csv(out)
    assert set(table.verdict) == {NOT_TESTABLE} and table.reason.str.contains("smoke").all()
    assert NOT_TESTABLE in done.stdout and out.with_suffix(".md").is_file()


def test_arm_description_is_readable():
    arm = Arm("crl_4c_pd5", "reward", 0.61234, 0.0123, 3, "runs")
    assert arm.describe() == "crl_4c_pd5 reward 0.612 ± 0.012 (n=3)"


def test_pytest_paper_checks_fails_on_a_contradicted_claim_and_prints_the_table(tmp_path):
    """The installed user's check, from any folder, fails on a CONTRADICTED claim."""
    claim = BY_ID["fig1_stablecrl_gt_crl_3c_raw"]  # its arms feed no other claim
    world, spread = reverse(claim, paper_world(), paper_spread())
    write_runs(tmp_path, world, spread=spread)
    write_bench(tmp_path)
    off = {v.claim.id: v.verdict for v in judge_all(tmp_path, "paper") if v.verdict != SUPPORTED}
    # CRL 3-cube raw now succeeds: "CRL makes no progress there" is contradicted as well.
    assert off == {claim.id: CONTRADICTED, "fig1_crl_none_3c_raw": CONTRADICTED}
    env = {**os.environ, "PAPER_CHECKS_SCALE": "paper", "PAPER_CHECKS_RESULTS": str(tmp_path)}
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "--pyargs", "paper_checks", "-q", "-p", "no:cacheprovider"],
        cwd=tmp_path, capture_output=True, text=True, timeout=120, env=env,
    )
    assert done.returncode == 1, done.stdout[-2000:]
    assert f"{len(off)} failed, {len(CLAIMS) - len(off)} passed" in done.stdout
    assert f"test_claim[{claim.id}]" in done.stdout
    assert "paper claims" in done.stdout and f"**{CONTRADICTED}**" in done.stdout


def test_docs_carry_the_claims_table_of_the_code():
    """docs/statistics.md shows each claim's kind, limit and control exactly as claims.py has them."""
    doc = (ROOT / "docs" / "statistics.md").read_text()
    assert tables.doc_block(doc, "claims-table") == tables.claims_table(), (
        "regenerate: python -m paper_checks.power --docs docs/statistics.md")


def test_docs_carry_the_power_table_the_command_prints(capsys):
    """docs/statistics.md's power table is `python -m paper_checks.power`'s output (defaults)."""
    assert power.main([]) == 0
    printed = capsys.readouterr().out
    doc = (ROOT / "docs" / "statistics.md").read_text()
    assert tables.doc_block(doc, "power-table") == printed, (
        "regenerate: python -m paper_checks.power --docs docs/statistics.md")
    rows = {line.split(" | ")[0]: line for line in printed.splitlines()}
    paper = rows[f"| paper world, mean SUPPORTED of {len(CLAIMS)} claims: SUPPORTED (any CONTRADICTED)"]
    assert float(paper.split(" | ")[2].split()[0]) >= 35  # at 25% spread, 3 seeds
