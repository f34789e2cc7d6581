"""repro.pipeline.plots on synthetic figure CSVs: panels, curves, dashes, PDFs, sidecars, Figure 2."""

import json

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from repro.pipeline import plots
from repro.pipeline.aggregate import COLUMNS
from repro.registry.experiments import FIGURES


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
        assert ax.get_xlabel() == "environment steps"
        assert ax.get_ylabel() == plots.METRIC_LABELS[panel.metric]
    assert record["curves"] == sum(len(p.experiments) for p in layout.panels)
    assert record["missing"] == []
    assert fig.legends, "one figure-level legend"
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
