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
from repro.registry import config, experiments
from repro import contracts
from repro.runs import done_rule

SCALE = "cpu"
COMMITTED = REPO / contracts.RESULTS / SCALE / contracts.RUNS


def test_cpu_scale_steps_native_mujoco_and_names_its_figures():
    scale = experiments.get_scale(SCALE)
    assert experiments.figures_for(SCALE) == ["cpu_controls", "cpu_trends"]
    assert experiments.figures_for("gpu") == list(experiments.DEFAULT_FIGURES)
    for figure in experiments.figures_for(SCALE):
        for name in experiments.experiments_for(figure):
            cfg = config.resolve(name, SCALE).agent
            assert cfg.task.backend == "host", name
            assert (cfg.depth, cfg.width) == (scale.max_depth, scale.max_width), name
            assert experiments.seeds_for(name, SCALE) == [0, 1, 2]
    # The other scales keep MJX: the cpu scale is the one documented exception.
    for other in ("smoke", "gpu", "paper"):
        assert config.resolve("crl_2c_pd5", other).agent.task.backend == "mjx"


def _complete_runs() -> list[tuple[str, int]]:
    return [(e, s) for f in experiments.figures_for(SCALE) for e in experiments.experiments_for(f)
            for s in experiments.seeds_for(e, SCALE)
            if done_rule.inspect_run(contracts.run_dir(SCALE, e, s, REPO / contracts.RESULTS)).state == "complete"]


def test_docs_cpu_summary_is_generated_from_the_committed_runs():
    out = subprocess.run([sys.executable, "-m", "repro.docgen.cpu_summary", "--check", "docs/cpu.md"],
                         cwd=REPO, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr


@pytest.mark.slow
@pytest.mark.skipif(not COMMITTED.is_dir(), reason="no committed cpu-scale runs")
def test_committed_cpu_runs_rebuild_the_figures_and_claims_without_training(tmp_path):
    done = _complete_runs()
    planned = sum(len(experiments.seeds_for(e, SCALE)) for f in experiments.figures_for(SCALE)
                  for e in experiments.experiments_for(f))
    assert len(done) == planned, f"{planned - len(done)} cpu runs are not complete"
    work = copy_workflow(tmp_path / "w")
    shutil.copytree(COMMITTED, work / contracts.RESULTS / SCALE / contracts.RUNS)
    result = snakemake(work, "--cores", "2", "--config", f"scale={SCALE}", "train=false",
                       timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    for figure in experiments.figures_for(SCALE):
        for ext in ("pdf", "png", "json"):
            assert (work / "figures" / SCALE / f"{figure}.{ext}").is_file(), (figure, ext)
        rebuilt = pd.read_csv(work / contracts.figure_csv(SCALE, figure))
        committed = pd.read_csv(REPO / contracts.figure_csv(SCALE, figure))
        key = ["experiment", "env_steps", "metric"]
        pd.testing.assert_frame_equal(rebuilt.sort_values(key).reset_index(drop=True),
                                      committed.sort_values(key).reset_index(drop=True))
    claims = ["claim", "verdict"]
    rebuilt = pd.read_csv(work / contracts.claims_csv(SCALE))[claims]
    committed = pd.read_csv(REPO / contracts.claims_csv(SCALE))[claims]
    pd.testing.assert_frame_equal(rebuilt, committed)
    assert rebuilt["claim"].str.startswith("cpu_").any(), "the cpu analogue claims are judged"
