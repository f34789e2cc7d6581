"""Tests of the claim checker (paper_checks) on synthetic results.

A synthetic "paper world" gives every experiment a final value per metric chosen so that
every claim of the paper holds; each claim is then reversed on its own and must FAIL;
runs with missing seeds, missing experiments, unfinished or non-finite runs must be
INCONCLUSIVE. The data are written as the pipeline writes them: per-seed
`runs/<experiment>/seed<k>/metrics.csv`, or (for the fallback) `figN.csv` only.
"""

from __future__ import annotations

import dataclasses
import math
import random
import re
import statistics
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from scipy import stats

ROOT = Path(__file__).resolve().parents[1]
# paper_checks lives at the repository root, outside the installed src/ package.
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from paper_checks import (  # noqa: E402
    CLAIMS, RULE, Arm, final_window, judge_all, seed_final, summarise, welch,
)
from paper_checks import report  # noqa: E402
from paper_checks.__main__ import main  # noqa: E402
from paper_checks.claims import VERDICTS  # noqa: E402
from repro.experiments import FIGURES, SCALES, get_experiment  # noqa: E402

SCALE = SCALES["gpu"]
STEPS = [round(SCALE.env_steps * i / (SCALE.num_evals - 1)) for i in range(SCALE.num_evals)]
SEED_CLAIMS = [c for c in CLAIMS if c.kind != "speedup"]
SPEED_CLAIMS = [c for c in CLAIMS if c.kind == "speedup"]
ALL_EXPERIMENTS = sorted({e for exps in FIGURES.values() for e in exps})
CRL_METRICS = ("critic_accuracy", "shortcut_accuracy", "distance_ratio")


# -- the synthetic world -------------------------------------------------------------------


def paper_world() -> dict[str, dict[str, float]]:
    """Final value of every experiment and metric, in a world where the paper is right."""
    world = {}
    for name in ALL_EXPERIMENTS:
        values = {"reward": 0.5, "success": 0.0, "easy_success": 0.0, "sps": 1e5}
        if get_experiment(name).agent == "crl":
            values.update(critic_accuracy=0.5, shortcut_accuracy=0.5, distance_ratio=5.0)
        world[name] = values
    settings = {
        "ppo_4c_raw": dict(reward=0.2),
        "ppo_4c_pd1": dict(reward=0.4, easy_success=0.1),
        "ppo_4c_pd5": dict(reward=0.6, easy_success=0.5, success=0.3),
        "crl_4c_raw": dict(reward=0.2, distance_ratio=150.0, shortcut_accuracy=0.99, critic_accuracy=0.95),
        "crl_4c_pd1": dict(reward=0.4, easy_success=0.05, distance_ratio=9.0, shortcut_accuracy=0.6,
                           critic_accuracy=0.7),
        "crl_4c_pd5": dict(reward=0.6, easy_success=0.1, distance_ratio=2.0, shortcut_accuracy=0.3,
                           critic_accuracy=0.5),
        "crl_4c_pd5_res16x256": dict(reward=0.55),
        "crl_4c_pd5_res32x1024": dict(reward=0.6),
        "crl_4c_pd5_r2": dict(easy_success=0.12),
        "crl_4c_pd5_r6": dict(easy_success=0.4),
        "crl_4c_pd5_r12": dict(easy_success=0.6),
        "crl_4c_pd5_r48": dict(easy_success=0.6),
        "crl_4c_pd5_ent001": dict(easy_success=0.15),
        "stablecrl_4c_pd5": dict(easy_success=0.8, success=0.6),
        "stablecrl_3c_pd5": dict(success=0.9),
        "ppo_3c_pd5": dict(success=0.4),
        "stablecrl_5c_pd5": dict(success=0.2),
        "ppo_5c_pd5": dict(success=0.2),
        "stablecrl_4c_raw": dict(success=0.3),
        "stablecrl_scaled_5c_raw": dict(success=0.1),
        "stablecrl_scaled_6c_pd5": dict(success=0.2),
        "stablecrl_6c_pd5": dict(success=0.02),
        "stablecrl_scaled_4c_pd5": dict(success=0.4),
        "stablecrl_scaled_4c_raw": dict(success=0.1),
        "stablecrl_scaled_5c_pd5": dict(success=0.1),
    }
    for name, values in settings.items():
        world[name].update(values)
    return world


def seed_factor(seed: int, n_seeds: int) -> float:
    """Multiplicative seed-to-seed spread of +-2% (zero stays zero)."""
    return 1.0 + 0.04 * (seed - (n_seeds - 1) / 2) / max(n_seeds - 1, 1)


def curve(final: float, steps=STEPS) -> list[float]:
    """A learning curve that ramps up and holds `final` over (at least) the final window."""
    ramp = max(len(steps) - RULE.final_evals, 1)
    return [final * min(i / ramp, 1.0) for i in range(len(steps))]


def write_runs(root: Path, world, experiments=None, seeds=2, scale=SCALE, steps=STEPS, curves=None):
    """results/<scale>/runs/<exp>/seed<k>/metrics.csv for each experiment and seed."""
    for name in experiments or world:
        for seed in range(seeds):
            folder = root / scale.name / "runs" / name / f"seed{seed}"
            folder.mkdir(parents=True, exist_ok=True)
            metrics = list(world[name])
            columns = {m: (curves or {}).get((name, m, seed)) or
                       curve(world[name][m] * seed_factor(seed, seeds), steps) for m in metrics}
            lines = [",".join(["env_steps", *metrics])]
            for i, step in enumerate(steps):
                lines.append(",".join([str(step), *(repr(float(columns[m][i])) for m in metrics)]))
            (folder / "metrics.csv").write_text("\n".join(lines) + "\n")


def write_figures(root: Path, world, figures=None, seeds=2, scale=SCALE, experiments=None):
    """results/<scale>/figN.csv only (no run folders), aggregated as the pipeline does."""
    (root / scale.name).mkdir(parents=True, exist_ok=True)
    for fig in figures or FIGURES:
        lines = ["experiment,env_steps,metric,mean,std,n_seeds"]
        for name in FIGURES[fig]:
            if experiments is not None and name not in experiments:
                continue
            for metric, final in world[name].items():
                per_seed = [curve(final * seed_factor(s, seeds)) for s in range(seeds)]
                for i, step in enumerate(STEPS):
                    vals = [c[i] for c in per_seed]
                    std = statistics.stdev(vals) if seeds > 1 else float("nan")
                    lines.append(f"{name},{step},{metric},{statistics.fmean(vals)!r},{std!r},{seeds}")
        (root / scale.name / f"{fig}.csv").write_text("\n".join(lines) + "\n")


def write_bench(root: Path, ppo=(900_000.0, 60_000.0), crl=(170_000.0, 15_000.0), device="gpu:NVIDIA H100 80GB HBM3"):
    rows = []
    for agent, cubes, (mjx, host) in (("ppo", 3, ppo), ("crl", 8, crl)):
        for backend, sps in (("mjx", mjx), ("host", host)):
            rows.append(dict(device=device, backend=backend, agent=agent, num_cubes=cubes, control="pd",
                             pd_steps=5, num_envs=2048, decisions_per_s=sps / 5, raw_steps_per_s=sps,
                             peak_mem_mb=1000))
    rows.append(dict(device=device, backend="mjx", agent="physics", num_cubes=3, control="raw", pd_steps=1,
                     num_envs=16384, decisions_per_s=5e6, raw_steps_per_s=5e6, peak_mem_mb=500))
    path = root / "bench" / "sps.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(path, index=False)
    return path


def reverse(claim, world):
    """The same world with one claim turned around."""
    world = {k: dict(v) for k, v in world.items()}
    a, m = claim.a, claim.metric
    if claim.kind in ("greater", "less"):
        world[a][m], world[claim.b][m] = world[claim.b][m], world[a][m]
    elif claim.kind == "not_greater":
        world[a][m] = world[claim.b][m] * 1.5 + 0.3
    elif claim.kind == "comparable":
        world[a][m] = world[claim.b][m] + 0.5
    elif claim.kind == "progress":
        world[a][m] = 0.0
    elif claim.kind == "none":
        world[a][m] = 0.5
    elif claim.kind == "under":
        world[a][m] = claim.threshold * 3 + 0.1
    else:
        raise AssertionError(claim.kind)
    return world


def verdicts_by_id(verdicts):
    return {v.claim.id: v for v in verdicts}


# -- the statistical rule ------------------------------------------------------------------


def test_seed_final_is_the_mean_of_the_final_window():
    # 41 evaluations (the paper scale): the last three.
    steps = [5 * i for i in range(41)]
    values = [i / 40 for i in range(41)]
    assert final_window(steps, values) == pytest.approx([38 / 40, 39 / 40, 1.0])
    assert seed_final(steps, values) == pytest.approx(39 / 40)
    # 6 evaluations over 5 units (the gpu scale): only 4 and 5 lie in the last quarter.
    assert final_window([0, 1, 2, 3, 4, 5], [0.0, 0.1, 0.2, 0.3, 0.4, 0.6]) == pytest.approx([0.4, 0.6])
    # Order of rows does not matter; a lone evaluation is its own window.
    assert seed_final([5, 4, 3], [0.6, 0.4, 0.3]) == pytest.approx(0.5)
    assert seed_final([7], [0.25]) == pytest.approx(0.25)
    with pytest.raises(ValueError):
        seed_final([], [])


def test_welch_matches_scipy_in_both_directions():
    rng = random.Random(0)
    for _ in range(20):
        xa = [rng.gauss(0.5, 0.1) for _ in range(rng.randint(2, 6))]
        xb = [rng.gauss(0.45, 0.2) for _ in range(rng.randint(2, 6))]
        test = welch(summarise("a", "m", xa), summarise("b", "m", xb))
        for alt, p in (("greater", test.p_greater), ("less", test.p_less)):
            ref = stats.ttest_ind(xa, xb, equal_var=False, alternative=alt)
            assert p == pytest.approx(ref.pvalue, rel=1e-9)
            assert test.t == pytest.approx(ref.statistic, rel=1e-9)


def test_welch_against_a_constant_is_a_one_sample_t_test():
    xa = [0.12, 0.18, 0.15]
    test = welch(summarise("a", "m", xa), 0.2)
    ref = stats.ttest_1samp(xa, 0.2, alternative="less")
    assert test.p_less == pytest.approx(ref.pvalue, rel=1e-9)
    assert test.df == pytest.approx(2)


def test_welch_with_zero_variance():
    zero = summarise("a", "m", [0.0, 0.0])
    assert welch(zero, 0.0).p_greater == 1.0  # no progress at all: "none" holds, "progress" fails
    assert welch(summarise("a", "m", [0.3, 0.3]), 0.0).p_greater == 0.0
    assert welch(zero, summarise("b", "m", [0.1, 0.1])).p_less == 0.0
    assert welch(zero, zero).p_greater == 1.0 and welch(zero, zero).p_less == 1.0


def test_summary_uses_the_sample_standard_deviation():
    arm = summarise("a", "m", [1.0, 2.0, 3.0])
    assert (arm.mean, arm.std, arm.n) == (2.0, 1.0, 3)


# -- the registry of claims ----------------------------------------------------------------


def test_every_figure_has_claims_and_the_issue_list_is_covered():
    figures = {c.figure for c in CLAIMS}
    assert figures == {"fig1", "fig2", "fig3", "fig4", "fig5", "fig6", "fig7", "fig8"}
    ids = {c.id for c in CLAIMS}
    for needed in [
        "fig3_ppo_pd1_reward_gt_raw", "fig3_crl_pd1_reward_gt_raw", "fig3_ppo_pd5_easy_gt_pd1",
        "fig3_crl_pd5_easy_gt_pd1", "fig4_distance_ratio_pd1_lt_raw", "fig4_distance_ratio_pd5_lt_pd1",
        "fig4_shortcut_accuracy_pd1_lt_raw", "fig4_shortcut_accuracy_pd5_lt_pd1",
        "fig4_critic_accuracy_pd1_lt_raw", "fig5_res16x256_not_gt_4x1024", "fig5_res32x1024_not_gt_4x1024",
        "fig6_r12_gt_r2", "fig6_r1_under_20pct", "fig6_r2_under_20pct", "fig6_r48_not_gt_r12",
        "fig7_r12_gt_entropy", "fig7_both_gt_r12", "fig7_both_gt_entropy",
        "fig1_stablecrl_gt_crl_3c_pd5", "fig1_stablecrl_gt_crl_4c_pd5", "fig1_stablecrl_gt_crl_5c_pd5",
        "fig1_stablecrl_gt_ppo_3c_pd5", "fig1_stablecrl_progress_4c_raw", "fig1_ppo_none_4c_raw",
        "fig1_crl_none_4c_raw", "fig8_scaled_progress_5c_raw", "fig8_stablecrl_none_5c_raw",
        "fig8_ppo_none_5c_raw", "fig8_crl_none_5c_raw", "fig8_scaled_gt_stablecrl_6c_pd5",
        "fig2_ppo_3c_speedup", "fig2_crl_8c_speedup",
    ]:
        assert needed in ids, needed


def _squash(text: str) -> str:
    return re.sub(r"\s+", "", text)


def test_statements_are_quoted_verbatim_from_the_paper():
    paper = ROOT.parent / "shared" / "paper.md"
    if not paper.is_file():
        pytest.skip(f"{paper} is not in this checkout")
    text = _squash(paper.read_text())
    for claim in CLAIMS:
        for fragment in claim.statement.split("[...]"):
            assert _squash(fragment) in text, (claim.id, fragment)


# -- verdicts on synthetic results ---------------------------------------------------------


@pytest.fixture(scope="module")
def world_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("results")
    write_runs(root, paper_world())
    write_bench(root)
    return root


def test_every_claim_passes_when_the_paper_holds(world_dir):
    verdicts = judge_all(world_dir, "gpu")
    assert len(verdicts) == len(CLAIMS)
    failing = {v.claim.id: v.reason for v in verdicts if v.verdict != "PASS"}
    assert not failing
    for v in verdicts:
        if v.claim.kind != "speedup":
            assert v.source == "runs" and v.n_seeds == 2


@pytest.mark.parametrize("claim", SEED_CLAIMS, ids=lambda c: c.id)
def test_each_claim_fails_when_reversed(tmp_path, claim):
    world = reverse(claim, paper_world())
    write_runs(tmp_path, world, experiments=claim.experiments)
    (verdict,) = judge_all(tmp_path, "gpu", claims=[claim])
    assert verdict.verdict == "FAIL", verdict.reason
    assert verdict.compared and verdict.reason


@pytest.mark.parametrize("claim", SEED_CLAIMS, ids=lambda c: c.id)
def test_figure_csv_fallback_passes_and_fails(tmp_path, claim):
    held, reversed_ = tmp_path / "held", tmp_path / "reversed"
    write_figures(held, paper_world(), figures=[claim.figure], experiments=claim.experiments)
    write_figures(reversed_, reverse(claim, paper_world()), figures=[claim.figure],
                  experiments=claim.experiments)
    (ok,) = judge_all(held, "gpu", claims=[claim])
    (bad,) = judge_all(reversed_, "gpu", claims=[claim])
    assert ok.verdict == "PASS", ok.reason
    assert ok.source == f"{claim.figure}.csv"
    assert bad.verdict == "FAIL", bad.reason


def test_figure_csv_fallback_agrees_with_the_runs(world_dir, tmp_path):
    write_figures(tmp_path, paper_world())
    from_runs = verdicts_by_id(judge_all(world_dir, "gpu", claims=SEED_CLAIMS))
    from_figs = verdicts_by_id(judge_all(tmp_path, "gpu", claims=SEED_CLAIMS))
    for cid, v in from_runs.items():
        w = from_figs[cid]
        assert w.verdict == v.verdict
        assert w.a.mean == pytest.approx(v.a.mean) and w.a.std == pytest.approx(v.a.std)


def test_one_seed_is_inconclusive(tmp_path):
    write_runs(tmp_path, paper_world(), seeds=1)
    for v in judge_all(tmp_path, "gpu", claims=SEED_CLAIMS):
        assert v.verdict == "INCONCLUSIVE"
        assert "1 usable seed(s)" in v.reason and "need 2" in v.reason


def test_one_seed_in_the_figure_csv_is_inconclusive(tmp_path):
    write_figures(tmp_path, paper_world(), seeds=1)
    for v in judge_all(tmp_path, "gpu", claims=SEED_CLAIMS):
        assert v.verdict == "INCONCLUSIVE" and "1 seed(s), need 2" in v.reason, v.reason


def test_a_missing_experiment_is_inconclusive_and_named(tmp_path):
    world = paper_world()
    write_runs(tmp_path, world, experiments=[e for e in world if e != "crl_4c_pd5_r12"])
    verdicts = judge_all(tmp_path, "gpu", claims=SEED_CLAIMS)
    for v in verdicts:
        if "crl_4c_pd5_r12" in v.claim.experiments:
            assert v.verdict == "INCONCLUSIVE" and "crl_4c_pd5_r12" in v.reason
        else:
            assert v.verdict == "PASS", (v.claim.id, v.reason)


def test_unfinished_runs_are_inconclusive(tmp_path):
    half = [s // 2 for s in STEPS]
    write_runs(tmp_path, paper_world(), experiments=["crl_4c_pd5_r12", "crl_4c_pd5_ent001"], steps=half)
    (v,) = judge_all(tmp_path, "gpu", claims=[c for c in CLAIMS if c.id == "fig7_r12_gt_entropy"])
    assert v.verdict == "INCONCLUSIVE" and "incomplete" in v.reason


def test_a_seed_with_non_finite_final_evaluations_does_not_count(tmp_path):
    world = paper_world()
    bad = curve(0.6)
    bad[-1] = float("nan")
    write_runs(tmp_path, world, experiments=["crl_4c_pd5_r12", "crl_4c_pd5_ent001"],
               curves={("crl_4c_pd5_r12", "easy_success", 1): bad})
    (v,) = judge_all(tmp_path, "gpu", claims=[c for c in CLAIMS if c.id == "fig7_r12_gt_entropy"])
    assert v.verdict == "INCONCLUSIVE" and "non-finite" in v.reason


def test_the_final_window_not_the_last_point_decides(tmp_path):
    """Last evaluation alone says r = 12 < entropy; the mean of the final window says >."""
    claim = next(c for c in CLAIMS if c.id == "fig7_both_gt_r12")
    size = len(final_window(STEPS, STEPS))
    assert size >= 2
    head = [0.0] * (len(STEPS) - size)
    curves = {("stablecrl_4c_pd5", "easy_success", s): head + [0.9] * (size - 1) + [0.1 + 0.01 * s]
              for s in (0, 1)}
    curves.update({("crl_4c_pd5_r12", "easy_success", s): head + [0.3] * (size - 1) + [0.3 + 0.01 * s]
                   for s in (0, 1)})
    write_runs(tmp_path, paper_world(), experiments=claim.experiments, curves=curves)
    (v,) = judge_all(tmp_path, "gpu", claims=[claim])
    assert v.verdict == "PASS", v.reason
    assert v.a.mean == pytest.approx((0.9 * (size - 1) + 0.105) / size)
    (last_only,) = judge_all(tmp_path, "gpu", rule=dataclasses.replace(RULE, final_evals=1), claims=[claim])
    assert last_only.verdict == "FAIL"


def test_evaluations_before_the_last_quarter_are_not_final(tmp_path):
    """A high middle of the run does not count: with 6 evaluations the window is 2 long."""
    claim = next(c for c in CLAIMS if c.id == "fig7_both_gt_r12")
    curves = {("stablecrl_4c_pd5", "easy_success", s): [0.0, 0.9, 0.9, 0.9, 0.1, 0.1 + 0.01 * s]
              for s in (0, 1)}
    curves.update({("crl_4c_pd5_r12", "easy_success", s): [0.0, 0.3, 0.3, 0.3, 0.3, 0.3 + 0.01 * s]
                   for s in (0, 1)})
    steps = [1_000_000 * i for i in range(6)]
    scale = dataclasses.replace(SCALE, name="gpu6", env_steps=5_000_000, num_evals=6)
    write_runs(tmp_path, paper_world(), experiments=claim.experiments, curves=curves, steps=steps,
               scale=scale)
    (v,) = judge_all(tmp_path, scale, claims=[claim])
    assert v.verdict == "FAIL" and "reversed" in v.reason
    wide = dataclasses.replace(RULE, final_fraction=1.0, final_evals=4)
    (v,) = judge_all(tmp_path, scale, rule=wide, claims=[claim])
    assert v.verdict == "PASS", v.reason


def test_not_significant_in_the_claimed_direction_fails_and_says_so(tmp_path):
    claim = next(c for c in CLAIMS if c.id == "fig6_r12_gt_r6")
    world = paper_world()
    head = [0.0] * (len(STEPS) - 3)
    curves = {("crl_4c_pd5_r12", "easy_success", 0): head + [0.3] * 3,
              ("crl_4c_pd5_r12", "easy_success", 1): head + [0.7] * 3,
              ("crl_4c_pd5_r6", "easy_success", 0): head + [0.35] * 3,
              ("crl_4c_pd5_r6", "easy_success", 1): head + [0.45] * 3}
    write_runs(tmp_path, world, experiments=claim.experiments, curves=curves)
    (v,) = judge_all(tmp_path, "gpu", claims=[claim])
    assert v.verdict == "FAIL" and "not significant" in v.reason and v.p_value > RULE.alpha


# -- scales and Figure 2 -------------------------------------------------------------------


def test_smoke_scale_is_inconclusive_with_a_reason(tmp_path):
    smoke = SCALES["smoke"]
    steps = [round(smoke.env_steps * i / (smoke.num_evals - 1)) for i in range(smoke.num_evals)]
    write_runs(tmp_path, paper_world(), scale=smoke, steps=steps)
    write_bench(tmp_path)
    verdicts = judge_all(tmp_path, "smoke")
    assert len(verdicts) == len(CLAIMS)
    for v in verdicts:
        assert v.verdict == "INCONCLUSIVE" and "smoke" in v.reason


def test_speedup_fails_when_the_host_is_nearly_as_fast(tmp_path):
    write_bench(tmp_path, ppo=(900_000.0, 200_000.0), crl=(170_000.0, 30_000.0))
    got = verdicts_by_id(judge_all(tmp_path, "gpu", claims=SPEED_CLAIMS))
    assert got["fig2_ppo_3c_speedup"].verdict == "FAIL"
    assert got["fig2_ppo_3c_speedup"].ratio == pytest.approx(4.5)
    assert "PD-5" in got["fig2_ppo_3c_speedup"].compared and "4.5x" in got["fig2_ppo_3c_speedup"].compared
    assert got["fig2_crl_8c_speedup"].verdict == "FAIL"


def test_speedup_is_inconclusive_without_a_gpu_measurement(tmp_path):
    for v in judge_all(tmp_path, "gpu", claims=SPEED_CLAIMS):
        assert v.verdict == "INCONCLUSIVE" and "no benchmark table" in v.reason
    write_bench(tmp_path, device="cpu:cpu")  # repro.bench names devices platform:kind
    for v in judge_all(tmp_path, "gpu", claims=SPEED_CLAIMS):
        assert v.verdict == "INCONCLUSIVE" and "no GPU setting" in v.reason


def test_speedup_compares_the_same_setting_only(tmp_path):
    path = write_bench(tmp_path)
    table = pd.read_csv(path)
    table = table[~((table.agent == "ppo") & (table.backend == "host"))]
    extra = table[(table.agent == "ppo") & (table.backend == "mjx")].assign(backend="host", control="raw")
    pd.concat([table, extra]).to_csv(path, index=False)
    got = verdicts_by_id(judge_all(tmp_path, "gpu", claims=SPEED_CLAIMS))
    assert got["fig2_ppo_3c_speedup"].verdict == "INCONCLUSIVE"
    assert got["fig2_crl_8c_speedup"].verdict == "PASS"


# -- outputs -------------------------------------------------------------------------------


def test_cli_writes_claims_csv_and_markdown(world_dir, tmp_path, capsys):
    out = tmp_path / "gpu" / "claims.csv"
    assert main(["--scale", "gpu", "--results-dir", str(world_dir), "--out", str(out)]) == 0
    table = pd.read_csv(out)
    assert list(table.columns) == list(report.COLUMNS)
    assert len(table) == len(CLAIMS) and set(table.verdict) == {"PASS"}
    assert set(table.scale) == {"gpu"}
    for col in ("claim", "figure", "statement", "verdict", "compared", "n_seeds", "reason"):
        assert table[col].notna().all() or col == "n_seeds"
    md = out.with_suffix(".md").read_text()
    assert md.count("**PASS**") == len(CLAIMS)
    assert "| fig6 |" in md
    printed = capsys.readouterr().out
    assert f"{len(CLAIMS)} PASS, 0 FAIL, 0 INCONCLUSIVE" in printed


def test_cli_strict_exits_nonzero_on_a_fail(tmp_path):
    claim = next(c for c in CLAIMS if c.id == "fig6_r12_gt_r2")
    write_runs(tmp_path, reverse(claim, paper_world()))
    out = tmp_path / "gpu" / "claims.csv"
    assert main(["--scale", "gpu", "--results-dir", str(tmp_path), "--out", str(out)]) == 0
    assert main(["--scale", "gpu", "--results-dir", str(tmp_path), "--out", str(out), "--strict"]) == 1
    table = pd.read_csv(out).set_index("claim")
    assert table.loc["fig6_r12_gt_r2", "verdict"] == "FAIL"
    assert set(table.verdict) <= set(VERDICTS)


def test_markdown_escapes_pipes():
    claim = dataclasses.replace(CLAIMS[0], summary="a | b")
    from paper_checks.claims import Verdict

    md = report.to_markdown([Verdict(claim, "PASS", "x", "gpu")], "gpu")
    assert "a \\| b" in md


def test_module_command_at_smoke_scale(tmp_path):
    """The exact command the pipeline's check rule runs."""
    out = tmp_path / "smoke" / "claims.csv"
    done = subprocess.run(
        [sys.executable, "-m", "paper_checks", "--scale", "smoke", "--results-dir", str(tmp_path),
         "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )
    assert done.returncode == 0, done.stderr
    table = pd.read_csv(out)
    assert set(table.verdict) == {"INCONCLUSIVE"} and table.reason.str.contains("smoke").all()
    assert "INCONCLUSIVE" in done.stdout and out.with_suffix(".md").is_file()


def test_arm_description_is_readable():
    arm = Arm("crl_4c_pd5", "reward", 0.61234, 0.0123, 3, "runs")
    assert arm.describe() == "crl_4c_pd5 reward 0.612 ± 0.012 (n=3)"
    assert not math.isnan(arm.mean)


def test_pytest_paper_checks_fails_on_a_reversed_claim_and_prints_the_table(tmp_path):
    """`pytest paper_checks` (the user's check) passes held claims and fails a reversed one."""
    claim = next(c for c in CLAIMS if c.id == "fig7_both_gt_r12")
    write_runs(tmp_path, reverse(claim, paper_world()))
    write_bench(tmp_path)
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "paper_checks", "-q", "-p", "no:cacheprovider",
         "--scale", "gpu", "--results-dir", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )
    assert done.returncode == 1, done.stdout[-2000:]
    assert f"1 failed, {len(CLAIMS) - 1} passed" in done.stdout
    assert "test_claim[fig7_both_gt_r12]" in done.stdout
    assert "paper claims" in done.stdout and "**FAIL**" in done.stdout


def test_the_pipelines_own_figure_csvs_give_the_same_verdicts(world_dir, tmp_path):
    """Contract with repro.aggregate: its figN.csv alone yields the run folders' verdicts."""
    aggregate = pytest.importorskip("repro.aggregate")
    scale_dir = tmp_path / SCALE.name
    scale_dir.mkdir(parents=True)
    paths = sorted(str(p) for p in (world_dir / SCALE.name / "runs").glob("*/seed*/metrics.csv"))
    for fig in FIGURES:
        aggregate.figure_table(fig, paths).to_csv(scale_dir / f"{fig}.csv", index=False)
    from_runs = verdicts_by_id(judge_all(world_dir, "gpu", claims=SEED_CLAIMS))
    for v in judge_all(tmp_path, "gpu", claims=SEED_CLAIMS):
        assert v.source == f"{v.claim.figure}.csv"
        assert v.verdict == from_runs[v.claim.id].verdict == "PASS", v.reason
        assert v.a.mean == pytest.approx(from_runs[v.claim.id].a.mean)
        assert v.a.std == pytest.approx(from_runs[v.claim.id].a.std)


def test_speedup_ignores_failed_benchmark_rows(tmp_path):
    """A row that failed (out of memory) has no throughput; it is not a measurement."""
    path = write_bench(tmp_path)
    table = pd.read_csv(path)
    host = (table.agent == "crl") & (table.backend == "host")
    table.loc[host, "raw_steps_per_s"] = float("nan")
    table["status"] = "ok"
    table.loc[host, "status"] = "failed: XlaRuntimeError: RESOURCE_EXHAUSTED"
    table.to_csv(path, index=False)
    got = verdicts_by_id(judge_all(tmp_path, "gpu", claims=SPEED_CLAIMS))
    assert got["fig2_crl_8c_speedup"].verdict == "INCONCLUSIVE"
    assert got["fig2_ppo_3c_speedup"].verdict == "PASS"
