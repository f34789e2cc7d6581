"""The report puts the paper's figures under "Figures" and this package's own under
"Beyond the paper" (rules/plot.smk reads repro.pipeline.captions.section)."""

from repro.registry.experiments import FIGURES
from repro.pipeline.captions import BEYOND_THE_PAPER, caption, section


def test_every_figure_has_a_section_and_the_extension_its_own():
    assert set(BEYOND_THE_PAPER) <= set(FIGURES)
    assert section("ext_reset") == "Beyond the paper"
    paper = [f for f in FIGURES if f.startswith("fig")]
    assert paper and all(section(f) == "Figures" for f in paper)
    assert all(caption(f).startswith("Beyond the paper") for f in BEYOND_THE_PAPER)
