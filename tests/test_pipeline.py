"""The Snakemake pipeline: planned jobs equal the registry's grid, lint, config validation,
committed runs reused without retraining, and an end-to-end smoke figure.

Every test runs snakemake in a temporary copy of the workflow files (the package itself is
installed), so that no test sees, locks or writes the repository's own results/. The
copies share the repository's .jax_cache/ (tests/helpers.copy_workflow) so that compiled
programs carry over between tests and test runs.

Time on the project's 2-core CPU machine: the dry runs, the paper DAG and lint take
about 40 CPU-seconds; the schema and reuse tests about 30. The end-to-end test trains the
one-cube controls figure's 3 smoke jobs (one seed, --cores 2): about 100 s with a warm
compilation cache, 3-4 min cold.
"""

import importlib.util
import json
import os
import re
import shutil
import time
from pathlib import Path

import pandas as pd
import pytest

from helpers import copy_workflow, snakemake
from repro import contracts
from repro.runs.folder import RunFolder
from repro.pipeline import run_plan
from repro.pipeline.aggregate import COLUMNS
from repro.pipeline.plots import LAYOUTS
from repro.pipeline.run_plan import planned_runs
from repro.registry.experiments import (ALL_FIGURES, EXPERIMENTS, FIGURES, SCALES, experiments_for,
                               figures_for, seeds_for)

REPO_RESULTS = Path(__file__).resolve().parents[1] / "results"
TRAIN_JOB = re.compile(r"rule train:.*?wildcards: scale=(\w+), experiment=(\w+), seed=(\d+)", re.S)


def figure_target(figure: str, scale: str) -> str:
    """The PDF of a figure: figures/<scale>/figN.pdf (fig2, the benchmark's, has no scale)."""
    return "figures/fig2.pdf" if figure == "fig2" else f"figures/{scale}/{figure}.pdf"


def planned_train_jobs(output: str) -> list[tuple[str, str, int]]:
    return sorted((s, e, int(k)) for s, e, k in TRAIN_JOB.findall(output))


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    return copy_workflow(tmp_path_factory.mktemp("workflow"))


# ---------------------------------------------------------------- the DAG


AGGREGATE_JOB = re.compile(r"rule aggregate:\n\s+input: (.*?)\n.*?wildcards: scale=\w+, figure=(\w+)", re.S)
STAMP = re.compile(r"logs/(\w+)/train/(\w+)/seed(\d+)\.trained")


@pytest.mark.parametrize("scale", list(SCALES))
def test_dry_run_plans_the_registry_grid(workdir, scale):
    """Every figure at once (one DAG per scale, as `snakemake` without a target builds it):
    the train jobs are the union of the figures' grids, each run once, and each figure's
    aggregate job waits for exactly its own experiments x seeds."""
    planned = figures_for(scale)
    targets = [figure_target(figure, scale) for figure in planned]
    result = snakemake(workdir, "-n", *targets, "--config", f"scale={scale}", "train=true")
    assert result.returncode == 0, result.stderr + result.stdout
    grids = {f: sorted((scale, e, s) for e in experiments_for(f) for s in seeds_for(e, scale))
             for f in planned}
    assert planned_train_jobs(result.stdout) == sorted({run for g in grids.values() for run in g})
    waits = {figure: sorted((sc, e, int(k)) for sc, e, k in STAMP.findall(inputs))
             for inputs, figure in AGGREGATE_JOB.findall(result.stdout)}
    assert waits == {f: g for f, g in grids.items() if f != "fig2"}
    assert ("rule fig2:" in result.stdout) == ("fig2" in planned)
    assert result.stdout.count("rule plot:") == len([f for f in planned if f != "fig2"])


def test_short_figure_name_follows_the_config_scale(tmp_path):
    """`snakemake figures/fig6.pdf` draws the config scale's figure under the short name, and
    a copy left from another scale is removed at start-up (so it is redrawn, not kept)."""
    work = copy_workflow(tmp_path / "w")
    (work / "figures").mkdir()
    (work / "figures/fig6.pdf").write_text("a gpu-scale figure")
    (work / "figures/fig6.scale").write_text("gpu\n")
    result = snakemake(work, "-n", "figures/fig6.pdf", "--config", "scale=smoke")
    assert result.returncode == 0, result.stderr + result.stdout
    assert not (work / "figures/fig6.pdf").exists()
    assert "rule figure_of_config_scale:" in result.stdout and "rule plot:" in result.stdout
    grid = sorted(("smoke", e, s) for e in experiments_for("fig6") for s in seeds_for(e, "smoke"))
    assert planned_train_jobs(result.stdout) == grid


def _committed_cpu3_runs(work: Path, figure: str, only=None) -> list[tuple[str, int]]:
    """Copy the repository's committed cpu3 runs of `figure` (of the experiments `only`, if
    given), run.json and metrics.csv, into `work`."""
    copied = []
    for experiment, seed in planned_runs([figure], "cpu3"):
        if only and experiment not in only:
            continue
        src = REPO_RESULTS / "cpu3" / "runs" / experiment / f"seed{seed}"
        if not RunFolder.of("cpu3", experiment, seed, REPO_RESULTS).inspect().done:
            continue
        dest = work / "results" / "cpu3" / "runs" / experiment / f"seed{seed}"
        dest.mkdir(parents=True)
        for name in ("run.json", "metrics.csv"):
            shutil.copy2(src / name, dest / name)
        copied.append((experiment, seed))
    return copied


def test_the_users_fig6_command_draws_the_3_cube_figure_from_committed_runs(tmp_path):
    """`snakemake figures/fig6.pdf --cores 1` with the shipped config: cpu3's Figure 6
    (cpu3_fig6) from the committed runs, no training planned, whatever runs are missing."""
    work = copy_workflow(tmp_path / "w")
    assert _committed_cpu3_runs(work, "cpu3_fig6"), "no committed cpu3 run of cpu3_fig6"
    result = snakemake(work, "-n", "figures/fig6.pdf")
    assert result.returncode == 0, result.stderr + result.stdout
    assert planned_train_jobs(result.stdout) == []
    assert "figures/cpu3/cpu3_fig6.pdf" in result.stdout
    trained = snakemake(work, "-n", "figures/fig6.pdf", "--config", "train=true")
    missing = [(e, s) for e, s in planned_runs(["cpu3_fig6"], "cpu3")
               if not (work / "results/cpu3/runs" / e / f"seed{s}").exists()]
    assert planned_train_jobs(trained.stdout) == sorted(("cpu3", e, s) for e, s in missing)


@pytest.mark.parametrize("target, words", [
    ("figures/fig9.pdf", ["no figure 'fig9'", "cpu3_fig6", "fig6"]),
    ("figures/fig8.pdf", ["scale 'cpu3' has no figure 'fig8'", "fig6"]),
    ("figures/cpu3/fig8.pdf", ["scale 'cpu3' does not plan figure 'fig8'", "cpu3_fig6",
                                "--config scale=cpu3 figures=[fig8]"]),
    ("figures/cpu3/cpu3_fig4.pdf", ["cpu3_fig4 at scale cpu3: no complete run", "train=true"]),
])
def test_a_figure_the_scale_cannot_draw_stops_before_any_job(tmp_path, target, words):
    work = copy_workflow(tmp_path / "w")
    result = snakemake(work, "--cores", "1", target)
    assert result.returncode != 0
    message = result.stdout + result.stderr
    for word in words:
        assert word in message, message[-3000:]
    assert not list((work / "figures").rglob("*.pdf")) if (work / "figures").exists() else True


def test_the_config_figures_list_names_any_figure_and_refuses_unknown_ones(tmp_path):
    """`figures=[...]` names a figure outright, planned at the scale or not (the end-to-end
    test trains cpu_controls' three arms at smoke budgets); a paper figure's name still
    stands for the scale's analogue; a name no figure has stops (config/schema.yaml), listing
    every figure."""
    work = copy_workflow(tmp_path / "w")
    result = snakemake(work, "-n", "--config", "scale=smoke", "seeds=1", "figures=[cpu_controls]")
    assert result.returncode == 0, result.stderr + result.stdout
    assert planned_train_jobs(result.stdout) == sorted(
        ("smoke", e, s) for e, s in planned_runs(["cpu_controls"], "smoke", seeds=1))
    assert "figures/smoke/cpu_controls.pdf" in result.stdout
    analogue = snakemake(work, "-n", "--config", "figures=[fig6]")
    assert analogue.returncode == 0, analogue.stderr  # (the copy has no runs: left out by name)
    assert "left out (no complete run at scale cpu3" in analogue.stderr and "cpu3_fig6" in analogue.stderr
    unknown = snakemake(work, "-n", "--config", "figures=[fig9]")
    assert unknown.returncode != 0
    message = unknown.stdout + unknown.stderr
    assert "'fig9' is not one of" in message and "cpu_controls" in message


def test_the_default_target_leaves_out_figures_of_no_run(tmp_path):
    work = copy_workflow(tmp_path / "w")
    assert _committed_cpu3_runs(work, "cpu3_fig1", only=["ppo_3c_pd5"])
    result = snakemake(work, "-n")
    assert result.returncode == 0, result.stderr + result.stdout
    assert "left out (no complete run at scale cpu3" in result.stderr
    for figure in ("cpu3_fig1", "cpu3_fig6"):  # the figures with PPO
        assert f"figures/cpu3/{figure}.pdf" in result.stdout
    for figure in ("cpu3_fig3", "cpu3_fig4", "cpu3_fig7"):
        assert f"figures/cpu3/{figure}.pdf" not in result.stdout
        assert f"results/cpu3/{figure}.csv" not in result.stdout


def test_slurm_profile_plans_the_whole_paper(workdir):
    result = snakemake(workdir, "-n", "--profile", "slurm", "--config", "scale=paper")
    assert result.returncode == 0, result.stderr + result.stdout
    jobs = planned_train_jobs(result.stdout)
    assert jobs == sorted(("paper", e, s) for e, s in planned_runs(figures_for("paper"), "paper"))
    # 134 runs of the paper plus ext_reset's two fresh-reset arms x 3 seeds; a run shared by
    # several figures is one job
    assert len(jobs) == len(set(jobs)) == 134 + 6
    paper = SCALES["paper"]
    train_blocks = [b for b in result.stdout.split("\n\n") if "rule train:" in b]
    assert all(f"runtime={paper.runtime_minutes}" in b and f"mem_mb={paper.mem_mb}" in b
               and "gpu=1" in b for b in train_blocks)
    for name in ("check", "provenance"):
        assert f"rule {name}:" in result.stdout


def test_lint_is_clean(workdir):
    result = snakemake(workdir, "--lint")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Lints for" not in result.stdout + result.stderr


@pytest.mark.parametrize("override, key, allowed", [
    ("scale=huge", "scale", ["smoke", "gpu", "paper"]),
    ("scael=smoke", "scael", ["scale", "seeds", "figures", "train", "check"]),
    ("figures=[fig6,fig9]", "figures", ["fig1", "fig8"]),
    ("seeds=0", "seeds", ["minimum of 1"]),
    (f"seeds={run_plan.MAX_SEEDS + 1}", "seeds", [f"maximum of {run_plan.MAX_SEEDS}"]),
    ("train=maybe", "train", ["boolean"]),
])
def test_bad_config_is_refused_before_any_job(tmp_path, override, key, allowed):
    work = copy_workflow(tmp_path / "w")
    result = snakemake(work, "--cores", "1", "figures/smoke/fig6.pdf", "--config", override)
    message = result.stdout + result.stderr
    assert result.returncode != 0
    assert "Error validating config file" in message
    assert key in message and all(a in message for a in allowed), message
    assert not (work / "results").exists() and not (work / "logs").exists()


# ---------------------------------------------------------------- committed runs


def fake_run(workdir: Path, scale: str, experiment: str, seed: int, mtime: float) -> None:
    """A complete run folder as committed from a GPU run (metrics.csv and run.json)."""
    folder = workdir / "results" / scale / "runs" / experiment / f"seed{seed}"
    steps = [0, SCALES[scale].env_steps // 2, SCALES[scale].env_steps]
    columns = {"env_steps": steps, "raw_steps": [5 * s for s in steps], "reward": [0.1, 0.4, 0.9],
               "success": [0.0, 0.1, 0.3], "easy_success": [0.0, 0.3, 0.6 + 0.1 * seed],
               "sps": [None, 900.0, 950.0]}
    if EXPERIMENTS[experiment].agent == "crl":
        columns.update(critic_accuracy=[0.1, 0.5, 0.7], shortcut_accuracy=[0.2, 0.6, 0.9],
                       distance_ratio=[1.0, 2.0, 3.0])
    rows = [dict(zip(columns, values)) for values in zip(*columns.values())]
    status = RunFolder(folder, contracts.Identity(scale, experiment, seed)).write_run(rows, list(columns), git={"commit": "0123456789abcdef"}, device="NVIDIA H100", wall_s=600.0)
    assert status.done, status.describe()
    for name in ("metrics.csv", "run.json"):
        os.utime(folder / name, (mtime, mtime))


def test_committed_runs_are_done_whatever_their_dates(tmp_path):
    """A fresh clone gives files arbitrary dates; no date or code change retrains a run."""
    work = copy_workflow(tmp_path / "w")
    old, new = time.time() - 10 * 86400, time.time() + 60
    for i, (experiment, seed) in enumerate(planned_runs(["fig6"], "smoke")):
        fake_run(work, "smoke", experiment, seed, old if i % 2 else new)
    for code in ("Snakefile", "rules/train.smk", "config/config.yaml"):
        os.utime(work / code, None)  # code newer than half of the runs
    result = snakemake(work, "-n", "figures/smoke/fig6.pdf", "--config", "scale=smoke")
    assert result.returncode == 0, result.stderr
    assert planned_train_jobs(result.stdout) == []
    assert "rule aggregate:" in result.stdout and "rule plot:" in result.stdout


@pytest.mark.slow
def test_train_false_builds_figure_and_report_from_the_runs_present(tmp_path):
    work = copy_workflow(tmp_path / "w")
    present = [("crl_4c_pd5", 0), ("crl_4c_pd5", 1), ("crl_4c_pd5_r12", 0), ("ppo_4c_pd5", 0)]
    for experiment, seed in present:
        fake_run(work, "smoke", experiment, seed, time.time())
    config = ["--config", "scale=smoke", "train=false", "figures=[fig6]", "check=false", "seeds=null"]

    dry = snakemake(work, "-n", *config)
    assert dry.returncode == 0, dry.stderr
    assert planned_train_jobs(dry.stdout) == []
    assert "8 of 12 runs of the configured figures are missing" in dry.stderr and "crl_4c_pd5_r48 (seeds 0, 1)" in dry.stderr

    built = snakemake(work, "--cores", "1", *config)
    assert built.returncode == 0, built.stderr
    table = pd.read_csv(work / "results/smoke/fig6.csv")
    assert list(table.columns) == COLUMNS
    assert set(table.experiment) == {"crl_4c_pd5", "crl_4c_pd5_r12", "ppo_4c_pd5"}
    final = table[(table.experiment == "crl_4c_pd5") & (table.metric == "easy_success")
                  & (table.env_steps == SCALES["smoke"].env_steps)]
    assert final["mean"].item() == pytest.approx(0.65) and final["n_seeds"].item() == 2
    assert (work / "figures/smoke/fig6.pdf").read_bytes()[:5] == b"%PDF-"
    curves = json.loads((work / "figures/smoke/fig6.json").read_text())
    assert curves["curves"] == 3 and len(curves["missing"]) == 3
    provenance = pd.read_csv(work / "results/smoke/provenance.csv")
    assert (provenance.status == "missing").sum() == 8 and (provenance.status == "done").sum() == 4

    report = snakemake(work, "--report", "report.html", *config)
    assert report.returncode == 0, report.stderr
    html = (work / "report.html").read_text(errors="replace")
    assert "repetition factor" in html  # the figure caption states its claim


@pytest.mark.slow
def test_fig2_fails_clearly_until_the_benchmark_exists(tmp_path):
    work = copy_workflow(tmp_path / "w")
    result = snakemake(work, "--cores", "1", "figures/fig2.pdf", "--config", "scale=smoke")
    assert result.returncode != 0
    assert "python -m repro bench" in result.stdout + result.stderr
    assert not (work / "figures/fig2.pdf").exists()
    default = snakemake(work, "-n", "--config", "scale=smoke")
    assert "fig2 left out" in default.stderr and "rule fig2:" not in default.stdout


def test_every_figure_has_a_claim_caption_and_provenance_reads_run_json(tmp_path):
    from repro.pipeline import captions, provenance

    assert set(captions.CAPTIONS) == set(ALL_FIGURES)
    with pytest.raises(ValueError, match="allowed"):
        captions.caption("fig9")
    fake_run(tmp_path, "smoke", "crl_4c_pd5", 0, time.time())
    table = provenance.provenance(["fig6"], "smoke", root=str(tmp_path / "results"))
    assert list(table.columns) == provenance.PROVENANCE_COLUMNS and len(table) == 12
    done = table[table.status == "done"].iloc[0]
    assert (done.experiment, done.seed, done.git_commit, done.env_steps) == (
        "crl_4c_pd5", 0, "0123456789ab", SCALES["smoke"].env_steps)
    assert done.final_success == pytest.approx(0.3)


# ---------------------------------------------------------------- end to end


def _training_available() -> bool:
    needed = ("repro.cli", "repro.driver.training", "repro.agents.ppo.train", "repro.agents.crl.train")
    return all(importlib.util.find_spec(m) is not None for m in needed)


E2E_FIGURE = "cpu_controls"
"""The end-to-end test's figure: the three agents on one cube (PPO, CRL, StableCRL), the
cheapest figure whose jobs exercise every agent and rule (one-cube programs compile in a
fraction of the four-cube ones, and the suite's other one-cube smoke runs warm the shared
compilation cache). The README's fig6 command runs the same rules on six four-cube arms."""


@pytest.mark.slow
@pytest.mark.skipif(not _training_available(), reason="needs `python -m repro train` for PPO and CRL")
def test_smoke_end_to_end(tmp_path):
    """Real smoke training jobs (the figure's 3 experiments x 1 seed), then CSV, PDF,
    claims, report, and a rerun with nothing to do.

    One seed instead of smoke's two halves the CI time (the curves and columns are the
    same); docs/pipeline.md gives the two-seed time of the user's fig6 command.
    """
    work = copy_workflow(tmp_path / "w")
    config = ["--config", "scale=smoke", "seeds=1", f"figures=[{E2E_FIGURE}]"]
    start = time.time()
    result = snakemake(work, "--cores", "2", *config, timeout=1500)
    elapsed = time.time() - start
    assert result.returncode == 0, result.stderr[-4000:]
    print(f"smoke {E2E_FIGURE} end to end: {elapsed:.0f} s")

    planned = planned_runs([E2E_FIGURE], "smoke", seeds=1)
    assert {EXPERIMENTS[e].agent for e, _ in planned} == {"ppo", "crl"} and len(planned) == 3
    for experiment, seed in planned:
        folder = work / "results/smoke/runs" / experiment / f"seed{seed}"
        metrics = pd.read_csv(folder / "metrics.csv")
        expected = {"env_steps", "raw_steps", "reward", "success", "easy_success", "sps"}
        if EXPERIMENTS[experiment].agent == "crl":
            expected |= {"critic_accuracy", "shortcut_accuracy", "distance_ratio"}
        assert expected <= set(metrics.columns), (experiment, list(metrics.columns))
        assert len(metrics) == SCALES["smoke"].num_evals
        assert json.loads((folder / "run.json").read_text())
        assert (work / f"logs/smoke/train/{experiment}/seed{seed}.log").exists()

    table = pd.read_csv(work / f"results/smoke/{E2E_FIGURE}.csv")
    assert list(table.columns) == COLUMNS
    easy = table[table.metric == "easy_success"]
    assert set(easy.experiment) == set(FIGURES[E2E_FIGURE]) and (easy.n_seeds == 1).all()
    assert (work / f"figures/smoke/{E2E_FIGURE}.pdf").read_bytes()[:5] == b"%PDF-"
    curves = json.loads((work / f"figures/smoke/{E2E_FIGURE}.json").read_text())
    panels = LAYOUTS[E2E_FIGURE].panels  # one curve per experiment of each panel
    assert curves["curves"] == sum(len(p.experiments) for p in panels) and curves["missing"] == []
    provenance = pd.read_csv(work / "results/smoke/provenance.csv")
    assert (provenance.status == "done").all() and len(provenance) == len(planned)
    assert (work / "results/smoke/claims.csv").exists()

    report = snakemake(work, "--report", "report.html", *config)
    assert report.returncode == 0, report.stderr[-2000:]
    again = snakemake(work, "--cores", "2", *config)
    assert again.returncode == 0 and "Nothing to be done" in again.stdout + again.stderr
