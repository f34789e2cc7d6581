"""The cpu scale (issue 25): its registry entries, and its committed runs rebuilt without
training.

The rebuild is `snakemake --config scale=cpu train=false` in a copy of the workflow with
the committed results/cpu/runs/ (no training, no JAX compile: aggregate, plot, check and
provenance), so CI proves that the extension figure and its claims follow from the runs.
"""

from __future__ import annotations

import shutil
import subprocess
import sys

import pandas as pd
import pytest

from helpers import REPO, copy_workflow, snakemake
from repro.docgen import cpu_summary
from repro.pipeline import run_plan
from repro.registry import config, experiments
from repro import contracts
from repro.runs import done_rule

SCALE = "cpu"
COMMITTED = REPO / contracts.RESULTS / SCALE / contracts.RUNS


@pytest.mark.parametrize("scale_name, figures, seeds", [
    ("cpu", ["cpu_controls", "cpu_trends"], 3), ("cpu3", ["cpu3_fig6", "cpu3_fig1", "cpu3_fig3", "cpu3_fig4", "cpu3_fig7"], 5)])
def test_cpu_scales_step_native_mujoco_and_name_their_figures(scale_name, figures, seeds):
    scale = experiments.get_scale(scale_name)
    assert experiments.figures_for(scale_name) == figures
    assert experiments.figures_for("gpu") == list(experiments.DEFAULT_FIGURES)
    for figure in experiments.figures_for(scale_name):
        for name in experiments.experiments_for(figure):
            cfg = config.resolve(name, scale_name).agent
            assert cfg.task.backend == "host", name
            assert (cfg.depth, cfg.width) == (scale.max_depth, scale.max_width), name
            assert experiments.seeds_for(name, scale_name) == list(range(seeds))
            # the CPU scales share CRL's sizes; PPO's batch keeps its steps under the limit
            assert scale.agent_overrides["crl"] == experiments.CPU_CRL_OVERRIDES
            if experiments.get_experiment(name).agent == "ppo":
                steps = cfg.num_minibatches * cfg.num_epochs * cfg.iterations_per_chunk * cfg.num_chunks
                assert 0.5 * experiments.CPU_PPO_MAX_UPDATES <= steps <= experiments.CPU_PPO_MAX_UPDATES, name
    # The other scales keep MJX: the CPU scales are the one documented exception.
    for other in ("smoke", "gpu", "paper"):
        assert config.resolve("crl_2c_pd5", other).agent.task.backend == "mjx"


def test_cpu3_trains_figure_1s_three_cube_panel_for_its_budget():
    scale = experiments.get_scale("cpu3")
    assert experiments.experiments_for("cpu3_fig1") == ["ppo_3c_pd5", "crl_3c_pd5", "stablecrl_3c_pd5"]
    for name in experiments.experiments_for("cpu3_fig1"):
        cfg = config.resolve(name, "cpu3").agent
        assert (cfg.task.num_cubes, cfg.task.control, cfg.task.pd_steps) == (3, "pd", 5)
        # whole evaluations: the budget is a whole number of iterations per chunk
        assert cfg.iterations_per_chunk * cfg.num_chunks * cfg.steps_per_iteration == scale.env_steps



def test_cpu3_fig7_changes_one_of_stablecrls_two_settings_at_a_time():
    # Figure 7's arms at 3 cubes: (repetition factor, entropy cost) of each, as resolved
    assert experiments.experiments_for("cpu3_fig7") == [
        "crl_3c_pd5", "crl_3c_pd5_r12", "crl_3c_pd5_ent001", "stablecrl_3c_pd5"]
    agents = {name: config.resolve(name, "cpu3").agent for name in experiments.experiments_for("cpu3_fig7")}
    got = {name: (agent.repetition_factor, agent.entropy_cost) for name, agent in agents.items()}
    assert got == {"crl_3c_pd5": (1, 0.1), "crl_3c_pd5_r12": (12, 0.1),
                   "crl_3c_pd5_ent001": (1, 0.01), "stablecrl_3c_pd5": (12, 0.01)}


def _complete_runs(scale: str = SCALE) -> list[tuple[str, int]]:
    return [(e, s) for e, s in run_plan.planned_runs(experiments.figures_for(scale), scale)
            if done_rule.inspect_run(contracts.run_dir(scale, e, s, REPO / contracts.RESULTS)).state == "complete"]


def test_docs_cpu3_table_lists_each_planned_run_once():
    # the cpu3 figures share arms (crl_3c_pd5 is in four): their runs are one row each, not
    # one per figure
    table = cpu_summary.block3(REPO / contracts.RESULTS).split("Analogue claims")[0]
    rows = [tuple(cell.strip() for cell in line.split("|")[1:3]) for line in table.splitlines()
            if line.startswith("| ") and not line.startswith("| experiment")]
    planned = run_plan.planned_runs(experiments.figures_for("cpu3"), "cpu3")
    assert rows == [(e, str(s)) for e, s in planned]
    assert len(set(rows)) == len(rows) == 50


def test_docs_cpu_summary_is_generated_from_the_committed_runs():
    out = subprocess.run([sys.executable, "-m", "repro.docgen.cpu_summary", "--check", "docs/cpu.md"],
                         cwd=REPO, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    out = subprocess.run([sys.executable, "-m", "repro.docgen.cpu_summary", "readme", "--check",
                          "README.md"], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    out = subprocess.run([sys.executable, "-m", "paper_checks.arms", "--check", "docs/cpu.md"],
                         cwd=REPO, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr


@pytest.mark.slow
@pytest.mark.parametrize("scale", ["cpu", "cpu3"])
def test_committed_cpu_runs_rebuild_the_figures_and_claims_without_training(tmp_path, scale):
    """`snakemake --config scale=<scale> train=false` over the committed runs rebuilds the
    committed CSVs, claims and figures byte for byte (a rebuild leaves the tree clean). The
    cpu scale's runs are all complete; cpu3's are trained over sessions, so it rebuilds what
    is there."""
    committed_runs = REPO / contracts.RESULTS / scale / contracts.RUNS
    if not committed_runs.is_dir():
        pytest.skip(f"no committed {scale} runs")
    done = _complete_runs(scale)
    planned = len(run_plan.planned_runs(experiments.figures_for(scale), scale))
    if scale == SCALE:
        assert len(done) == planned, f"{planned - len(done)} cpu runs are not complete"
    work = copy_workflow(tmp_path / "w")
    shutil.copytree(committed_runs, work / contracts.RESULTS / scale / contracts.RUNS)
    result = snakemake(work, "--cores", "2", "--config", f"scale={scale}", "train=false",
                       timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    for figure in experiments.figures_for(scale):
        for ext in ("pdf", "png", "json"):
            rebuilt = work / "figures" / scale / f"{figure}.{ext}"
            assert rebuilt.is_file(), (figure, ext)
            assert rebuilt.read_bytes() == (REPO / "figures" / scale / f"{figure}.{ext}").read_bytes(), (
                f"figures/{scale}/{figure}.{ext} is not what the committed runs draw")
        rebuilt = pd.read_csv(work / contracts.figure_csv(scale, figure))
        committed = pd.read_csv(REPO / contracts.figure_csv(scale, figure))
        key = ["experiment", "env_steps", "metric"]
        pd.testing.assert_frame_equal(rebuilt.sort_values(key).reset_index(drop=True),
                                      committed.sort_values(key).reset_index(drop=True))
    claims = ["claim", "verdict"]
    rebuilt = pd.read_csv(work / contracts.claims_csv(scale))[claims]
    committed = pd.read_csv(REPO / contracts.claims_csv(scale))[claims]
    pd.testing.assert_frame_equal(rebuilt, committed)
    assert rebuilt["claim"].str.startswith(f"{scale}_").any(), f"the {scale} analogue claims are judged"
