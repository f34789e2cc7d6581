"""A figure is one spec (repro.registry.figures.Figure: experiments, layout, caption): the registry's
tables, the plot layouts, the captions and the report sections are derived from it."""

from __future__ import annotations

import pytest

from repro.pipeline import captions, plots
from repro.registry import experiments, figures
from repro.registry.figures import Figure, Layout, Panel


def test_every_table_of_figures_is_derived_from_the_specs():
    specs = figures.SPECS
    assert experiments.ALL_FIGURES == tuple(specs)
    assert experiments.FIGURES == {n: list(s.experiments) for n, s in specs.items() if s.trained}
    assert set(specs) - set(experiments.FIGURES) == {"fig2"}
    assert plots.LAYOUTS == {n: s.layout for n, s in specs.items() if s.trained}
    assert captions.CAPTIONS == {n: s.caption for n, s in specs.items()}
    assert set(captions.BEYOND_THE_PAPER) == {"ext_reset", "cpu_controls", "gpu_controls", "cpu_trends", "cpu3_fig1", "cpu3_fig7", "cpu3_fig6", "cpu3_fig3", "cpu3_fig4"}
    assert experiments.DEFAULT_FIGURES == tuple(n for n, s in specs.items() if s.default)
    assert "cpu_trends" not in experiments.DEFAULT_FIGURES and "fig2" in experiments.DEFAULT_FIGURES
    for name, spec in specs.items():
        assert experiments.experiments_for(name) == list(spec.experiments)
        assert captions.section(name) == ("Beyond the paper" if spec.beyond_the_paper else "Figures")


def test_a_spec_whose_layout_draws_other_experiments_is_refused():
    layout = Layout((Panel("p", "success", ("crl_4c_pd5",)),), ncols=1)
    with pytest.raises(ValueError, match="the layout draws \\['crl_4c_pd5'\\].*'ppo_4c_pd5'"):
        Figure("figx", ("crl_4c_pd5", "ppo_4c_pd5"), caption="x", layout=layout)
    with pytest.raises(ValueError, match="needs a layout"):
        Figure("figx", ("crl_4c_pd5",), caption="x")


def test_unknown_figures_name_the_allowed():
    for lookup in (figures.get, experiments.experiments_for, captions.caption, captions.section):
        with pytest.raises(ValueError, match="unknown figure 'fig9'; allowed: fig1, fig2"):
            lookup("fig9")


def test_cpu_trends_draws_ppo_dashed_as_its_caption_says():
    """The layout once took its dashed curve from a loop variable that a later figure's loop
    had moved on (ppo_6c_pd5), so cpu_trends drew PPO solid against its caption."""
    spec = figures.SPECS["cpu_trends"]
    assert "PPO dashed" in spec.caption
    ppo = f"ppo_{figures.CPU_CUBES}c_pd5"
    assert spec.layout.dashed == frozenset({ppo})
    fig6_like = [p for p in spec.layout.panels if p.title.startswith("Fig. 6")]
    assert fig6_like and all(p.dashed is None and ppo in p.experiments for p in fig6_like)


def test_legend_labels_follow_the_panel_then_the_layout_then_the_registry():
    fig3 = plots.LAYOUTS["fig3"]
    assert [plots.curve_label(fig3, e, fig3.panels[0]) for e in fig3.panels[0].experiments] == [
        "raw", "PD-1", "PD-5"]
    fig6 = plots.LAYOUTS["fig6"]
    assert plots.curve_label(fig6, "crl_4c_pd5") == "r = 1"
    assert plots.curve_label(fig6, "ppo_4c_pd5") == experiments.EXPERIMENTS["ppo_4c_pd5"].label
    trends = plots.LAYOUTS["cpu_trends"]
    sweep, controls = trends.panels[0], trends.panels[-1]
    assert plots.curve_label(trends, "crl_2c_pd5", sweep) == "r = 1"
    assert plots.curve_label(trends, "crl_2c_pd5", controls) == "PD-5"
    assert plots.curve_label(trends, "crl_2c_pd5", trends.panels[2]) == "CRL"
