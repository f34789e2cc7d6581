"""repro.pipeline.plots on synthetic figure CSVs: panels, curves, dashes, PDFs, sidecars, Figure 2."""

import json

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from repro.pipeline import plots
from repro.pipeline.aggregate import COLUMNS
from repro.registry.experiments import EXPERIMENTS, FIGURES, SCALES
from repro.registry.figures import SPECS


def synthetic_table(experiments, steps=(0, 1000, 2000)):
    rows = []
    for i, experiment in enumerate(experiments):
        for metric in ("reward", "success", "easy_success", "critic_accuracy",
                       "shortcut_accuracy", "distance_ratio", "raw_distance_ratio"):
            if experiment.startswith("ppo_") and metric in ("critic_accuracy", "shortcut_accuracy",
                                                            "distance_ratio", "raw_distance_ratio"):
                continue
            for j, step in enumerate(steps):
                rows.append((experiment, step, metric, 0.1 * i + 0.2 * j + 0.5, 0.05, 2, ""))
    return pd.DataFrame(rows, columns=COLUMNS)


@pytest.mark.parametrize("figure", list(FIGURES))
def test_every_panel_draws_one_curve_per_experiment(figure):
    fig, record = plots.draw_training_figure(figure, synthetic_table(FIGURES[figure]), "smoke")
    layout = plots.LAYOUTS[figure]
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert len(visible) == len(layout.panels)
    for ax, panel in zip(visible, layout.panels):
        assert len(ax.get_lines()) == len(panel.experiments)
        assert ax.get_xlabel() == "agent decisions"
        assert ax.get_ylabel() == plots.METRIC_LABELS[panel.metric]
    assert record["curves"] == sum(len(p.experiments) for p in layout.panels)
    assert record["missing"] == []
    assert fig.legends or any(ax.get_legend() for ax in visible), "a legend"
    plt.close(fig)


def test_fig6_is_the_repetition_sweep_with_ppo_dashed():
    fig, record = plots.draw_training_figure("fig6", synthetic_table(FIGURES["fig6"]), "smoke")
    (panel,) = record["panels"]
    assert panel["metric"] == "easy_success"
    assert [c["label"] for c in panel["curves"]] == ["r = 1", "r = 2", "r = 6", "r = 12", "r = 48", "PPO"]
    styles = {line.get_label(): line.get_linestyle() for line in fig.axes[0].get_lines()}
    assert styles["PPO"] == "--" and styles["r = 12"] == "-"
    plt.close(fig)


def test_fig3_and_fig4_panels():
    fig, record = plots.draw_training_figure("fig3", synthetic_table(FIGURES["fig3"]))
    assert [p["metric"] for p in record["panels"]] == ["easy_success", "easy_success", "reward", "reward"]
    assert [c["label"] for c in record["panels"][0]["curves"]] == ["raw", "PD-1", "PD-5"]
    plt.close(fig)
    fig, record = plots.draw_training_figure("fig4", synthetic_table(FIGURES["fig4"]))
    assert [p["metric"] for p in record["panels"]] == ["raw_distance_ratio", "shortcut_accuracy", "critic_accuracy"]
    assert fig.axes[0].get_yscale() == "log"
    plt.close(fig)


def test_ext_reset_draws_first_state_solid_and_fresh_dashed():
    fig, record = plots.draw_training_figure("ext_reset", synthetic_table(FIGURES["ext_reset"]))
    assert [p["metric"] for p in record["panels"]] == [
        "success", "easy_success", "shortcut_accuracy", "raw_distance_ratio"]
    curves = {c["experiment"]: c for c in record["panels"][0]["curves"]}
    assert {e: c["dashed"] for e, c in curves.items()} == {
        "crl_4c_pd5": False, "crl_4c_pd5_fresh": True,
        "stablecrl_4c_pd5": False, "stablecrl_4c_pd5_fresh": True}
    assert curves["crl_4c_pd5"]["label"] == "CRL, first-state auto-reset"
    plt.close(fig)


def test_missing_experiments_are_recorded_not_drawn():
    table = synthetic_table(["crl_4c_pd5", "ppo_4c_pd5"])
    fig, record = plots.draw_training_figure("fig6", table, "smoke")
    assert record["curves"] == 2
    assert {m["experiment"] for m in record["missing"]} == {"crl_4c_pd5_r2", "crl_4c_pd5_r6",
                                                            "crl_4c_pd5_r12", "crl_4c_pd5_r48"}
    plt.close(fig)
    fig, record = plots.draw_training_figure("fig6", pd.DataFrame(columns=COLUMNS), "smoke")
    assert record["curves"] == 0
    plt.close(fig)


def test_cli_writes_pdf_and_sidecar(tmp_path):
    csv = tmp_path / "fig6.csv"
    synthetic_table(FIGURES["fig6"]).to_csv(csv, index=False)
    pdf, sidecar = tmp_path / "fig6.pdf", tmp_path / "fig6.json"
    assert plots.main(["--figure", "fig6", "--scale", "smoke", "--csv", str(csv),
                       "--out", str(pdf), "--curves", str(sidecar)]) == 0
    assert pdf.read_bytes()[:5] == b"%PDF-"
    record = json.loads(sidecar.read_text())
    assert record["curves"] == 6 and record["scale"] == "smoke"


def test_a_figure_drawn_twice_is_the_same_bytes(tmp_path):
    """A rebuild of committed figures leaves the tree clean: no creation date in the PDF (it
    would differ at every draw), and the PNG and the sidecar are stable too."""
    csv = tmp_path / "fig6.csv"
    synthetic_table(FIGURES["fig6"]).to_csv(csv, index=False)
    drawn = []
    for k in (1, 2):
        out = tmp_path / str(k)
        assert plots.main(["--figure", "fig6", "--scale", "smoke", "--csv", str(csv), "--out",
                           str(out / "fig6.pdf"), "--curves", str(out / "fig6.json"),
                           "--png", str(out / "fig6.png")]) == 0
        drawn.append({n: (out / n).read_bytes() for n in ("fig6.pdf", "fig6.png", "fig6.json")})
    assert b"/CreationDate" not in drawn[0]["fig6.pdf"]
    assert drawn[0] == drawn[1]


def bench_table():
    rows = []
    for backend in ("mjx", "host"):
        for agent in ("ppo", "crl", "physics"):
            for n in range(1, 10):
                rate = 1e6 / n if backend == "mjx" else 2e4 / n
                if agent == "crl" and backend == "mjx" and n == 9:
                    rate = np.nan  # out of memory, as in the paper
                rows.append(("H100", backend, agent, n, "pd", 5, 1024, rate, 5 * rate, 1000.0))
    return pd.DataFrame(rows, columns=plots.BENCH_COLUMNS)


def test_fig2_draws_both_agents_on_both_backends(tmp_path):
    fig, record = plots.draw_throughput_figure(bench_table(), renders=[])
    assert record["curves"] == 4
    (ax,) = [a for a in fig.axes if a.get_visible()]
    assert len(ax.get_lines()) == 4 and ax.get_yscale() == "log"
    crl_mjx = [c for c in record["panels"][0]["curves"] if c["agent"] == "crl" and c["backend"] == "mjx"]
    assert crl_mjx[0]["out_of_memory"] == [9]
    plt.close(fig)


def test_fig2_names_each_backend_with_its_own_line():
    """MJX's Warp rows are not host MuJoCo: each backend has its label and line style."""
    warp = bench_table().query("backend == 'mjx'").assign(backend="mjx_warp")
    fig, record = plots.draw_throughput_figure(pd.concat([bench_table(), warp]), renders=[])
    (ax,) = [a for a in fig.axes if a.get_visible()]
    styles = {line.get_label(): line.get_linestyle() for line in ax.get_lines()}
    assert styles == {"PPO, MJX (JAX)": "-", "PPO, MJX (Warp)": "-.", "PPO, native MuJoCo, host CPU": "--",
                      "CRL, MJX (JAX)": "-", "CRL, MJX (Warp)": "-.", "CRL, native MuJoCo, host CPU": "--"}
    assert record["curves"] == 6
    plt.close(fig)


def test_fig2_with_rendered_scenes(tmp_path):
    for n in (1, 3):
        plt.imsave(tmp_path / f"render_{n}.png", np.random.default_rng(n).random((20, 30, 3)))
    csv = tmp_path / "sps.csv"
    bench_table().to_csv(csv, index=False)
    pdf = tmp_path / "fig2.pdf"
    assert plots.main(["--figure", "fig2", "--bench", str(csv), "--renders", str(tmp_path / "render_*.png"),
                       "--out", str(pdf), "--curves", str(tmp_path / "fig2.json")]) == 0
    assert pdf.read_bytes()[:5] == b"%PDF-"
    assert len(json.loads((tmp_path / "fig2.json").read_text())["renders"]) == 2


def test_fig2_without_benchmark_fails_clearly(tmp_path, capsys):
    pdf = tmp_path / "fig2.pdf"
    code = plots.main(["--figure", "fig2", "--bench", str(tmp_path / "sps.csv"), "--out", str(pdf)])
    assert code != 0 and not pdf.exists()
    assert "python -m repro bench" in capsys.readouterr().err


def test_fig2_refuses_a_table_without_the_contract_columns():
    with pytest.raises(ValueError, match="lacks columns"):
        plots.draw_throughput_figure(bench_table().drop(columns=["backend"]), renders=[])


# ---------------------------------------------------------------- read at a glance (issue 40)


def _styles(record):
    return [(c["experiment"], c["colour"], c["dashed"]) for p in record["panels"] for c in p["curves"]]


def test_one_colour_and_line_style_per_arm_in_every_figure():
    """CRL was orange in one figure and blue in another (colours went by legend order)."""
    seen: dict[str, set] = {}
    for figure in FIGURES:
        fig, record = plots.draw_training_figure(figure, synthetic_table(FIGURES[figure]), "smoke")
        plt.close(fig)
        for panel in record["panels"]:
            styles = [(c["colour"], c["dashed"]) for c in panel["curves"]]
            assert len(set(styles)) == len(styles), f"{figure}, {panel['title']}: two curves alike"
        for experiment, colour, dashed in _styles(record):
            seen.setdefault(plots.arm_of(experiment), set()).add((colour, dashed))
    assert {arm: s for arm, s in seen.items() if len(s) > 1} == {}
    assert seen["crl_pd5"] == {(plots.ARM_STYLES["crl_pd5"][0], False)}


def test_the_controls_of_one_agent_differ_in_line_style_not_only_in_shade():
    """Figures 3 and 4 draw CRL's raw, PD-1 and PD-5 in three shades of one blue: each
    control has its own line style too, so light shades stay apart."""
    fig, record = plots.draw_training_figure("cpu3_fig3", synthetic_table(FIGURES["cpu3_fig3"]), "cpu3")
    plt.close(fig)
    crl = {c["experiment"]: c["linestyle"] for p in record["panels"] for c in p["curves"]
           if c["experiment"].startswith("crl_")}
    assert crl == {"crl_3c_pd5": "-", "crl_3c_pd1": "-.", "crl_3c_raw": ":"}


def test_every_registry_arm_has_its_own_style_and_the_layouts_dashes_agree():
    arms = {plots.arm_of(e) for e in EXPERIMENTS}
    assert arms <= set(plots.ARM_STYLES), sorted(arms - set(plots.ARM_STYLES))
    for name, layout in plots.LAYOUTS.items():
        for experiment in layout.dashed:
            assert plots.arm_style(experiment)[1] == "--", (name, experiment)


def test_titles_are_the_specs_words_not_internal_names():
    for figure in ("cpu3_fig1", "cpu3_fig6", "cpu_trends"):
        fig, record = plots.draw_training_figure(figure, synthetic_table(FIGURES[figure]), "cpu3")
        title = fig._suptitle.get_text()
        plt.close(fig)
        assert title.splitlines()[0] == SPECS[figure].title
        assert figure not in title


def _run_json(root, scale, experiment, seed, commit, depth, width):
    folder = root / scale / "runs" / experiment / f"seed{seed}"
    folder.mkdir(parents=True)
    (folder / "run.json").write_text(json.dumps({
        "code": {"commit": commit},
        "config": {"agent": {"depth": depth, "width": width, "architecture": "mlp"}}}))


def test_the_footer_names_scale_cubes_decisions_towers_seeds_episodes_and_commit(tmp_path):
    """config.yaml promised the scale "in its footer"; the figures had none."""
    scale, paper = SCALES["cpu3"], SCALES["paper"]
    _run_json(tmp_path, "cpu3", "crl_3c_pd5", 0, "abcdef0123456789", 3, 77)
    table = synthetic_table(["crl_3c_pd5", "ppo_3c_pd5"])
    fig, record = plots.draw_training_figure("cpu3_fig6", table, "cpu3", runs_root=tmp_path)
    drawn = [t.get_text().replace("\n", " ") for t in fig.texts]
    plt.close(fig)
    foot = record["footer"]
    assert foot in drawn
    paper_cubes = sorted({EXPERIMENTS[e].task.num_cubes for e in SPECS["fig6"].experiments})
    assert foot.startswith("scale cpu3 \u00b7 3 cubes")
    assert f"(paper's fig6: {', '.join(map(str, paper_cubes))} cubes)" in foot
    assert f"{scale.env_steps:,} decisions per run" in foot
    assert f"{100 * scale.env_steps / paper.env_steps:.3g}% of the paper's" in foot
    assert "towers 3 x 77" in foot
    planned = len(SPECS["cpu3_fig6"].experiments) * scale.seeds
    assert f"seeds {2 * min(2, scale.seeds)} of {planned} planned" in foot
    assert f"{scale.eval_episodes} episodes per evaluation" in foot
    assert "abcdef0" in foot


def test_the_footer_without_runs_says_the_scale_cap():
    fig, record = plots.draw_training_figure("cpu_trends", synthetic_table(FIGURES["cpu_trends"]), "cpu")
    plt.close(fig)
    cap = SCALES["cpu"]
    assert f"towers at most {cap.max_depth} x {cap.max_width}" in record["footer"]
    assert "paper's" in record["footer"] and "commit: no runs" in record["footer"]


def test_bands_are_clipped_to_the_metric_range():
    """A rate of mean 0.95 and sd 0.2 drew its band to 1.15."""
    rows = [(e, step, m, 0.95 if e.startswith("crl") else 0.05, 0.2, 3, "")
            for e in FIGURES["cpu3_fig1"] for step in (0, 1000) for m in ("success", "easy_success", "reward")]
    fig, record = plots.draw_training_figure("cpu3_fig1", pd.DataFrame(rows, columns=COLUMNS), "cpu3")
    for ax, panel in zip(fig.axes, record["panels"]):
        ys = np.concatenate([c.get_paths()[0].vertices[:, 1] for c in ax.collections])
        if panel["metric"] in plots.RATES:
            assert ys.min() >= 0.0 and ys.max() <= 1.0, panel["metric"]
        else:  # reward: unbounded, the band is the full sd
            assert ys.max() == pytest.approx(0.95 + 0.2)
    plt.close(fig)


def test_cpu_trends_has_a_legend_per_group_of_panels_not_one_of_nine():
    fig, record = plots.draw_training_figure("cpu_trends", synthetic_table(FIGURES["cpu_trends"]), "cpu")
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    assert not fig.legends and len(legends) >= 3
    for ax in fig.axes:
        if ax.get_legend() is not None:
            shown = {t.get_text() for t in ax.get_legend().get_texts()}
            assert shown == {line.get_label() for line in ax.get_lines()}
    plt.close(fig)


def test_panel_titles_name_their_metric_once_and_log_axes_read_plain_numbers():
    for figure in ("cpu3_fig4", "cpu_trends", "fig5"):
        fig, record = plots.draw_training_figure(figure, synthetic_table(FIGURES[figure]), "smoke")
        fig.canvas.draw()
        for ax, panel in zip(fig.axes, record["panels"]):
            label = plots.METRIC_LABELS[panel["metric"]]
            title = ax.get_title().replace("\n", " ")
            assert title.count(label) == 1, (figure, title)
            if ax.get_yscale() == "log":
                ticks = [t.get_text() for t in ax.get_yticklabels(which="both") if t.get_text()]
                assert ticks and not any("times" in t or "^" in t for t in ticks), ticks
        plt.close(fig)


def test_fig2_is_titled_in_words(tmp_path):
    fig, _ = plots.draw_throughput_figure(bench_table(), [])
    assert fig._suptitle.get_text().splitlines()[0] == SPECS["fig2"].title
    plt.close(fig)


def test_arms_without_runs_are_named_unambiguously():
    table = synthetic_table(["crl_3c_pd5", "ppo_3c_pd5", "crl_3c_pd5_r12"])
    fig, record = plots.draw_training_figure("cpu3_fig6", table, "cpu3")
    assert fig._suptitle.get_text().splitlines()[-1] == "no runs yet: r = 2, r = 6, r = 48"
    plt.close(fig)
    gpu_like = synthetic_table(["ppo_3c_pd5", "stablecrl_3c_pd5", "crl_4c_pd5"])
    fig, record = plots.draw_training_figure("fig1", gpu_like, "gpu")
    absent = len(FIGURES["fig1"]) - 3
    assert fig._suptitle.get_text().splitlines()[-1] == (
        f"no runs yet: {absent} of {len(FIGURES['fig1'])} arms (their panels say so)")
    plt.close(fig)
    fig, _ = plots.draw_training_figure("fig1", synthetic_table([e for e in FIGURES["fig1"] if e != "crl_3c_raw"]), "gpu")
    assert fig._suptitle.get_text().splitlines()[-1] == "no runs yet: crl_3c_raw"  # 'CRL' is six arms
    plt.close(fig)
