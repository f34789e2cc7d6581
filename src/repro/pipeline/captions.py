"""What the HTML report (`snakemake --report report.html`) says beside each figure.

Each figure's caption is part of its spec (`repro.registry.figures.Figure.caption`: the claim of the
paper that the figure tests, paper.md's caption in short, and how to read it); the
report's caption template (report/figure.rst) shows it. `section` puts the figures this
package adds (`Figure.beyond_the_paper`) under "Beyond the paper".
"""

from __future__ import annotations

from repro.registry.figures import SPECS, get

CAPTIONS: dict[str, str] = {name: spec.caption for name, spec in SPECS.items()}
"""Figure -> caption, as the specs hold them."""

BEYOND_THE_PAPER = tuple(name for name, spec in SPECS.items() if spec.beyond_the_paper)
"""Figures this package adds; the report shows them in their own section."""


def section(figure: str) -> str:
    """The report section of a figure: "Figures" (the paper's) or "Beyond the paper"."""
    return "Beyond the paper" if get(figure).beyond_the_paper else "Figures"


def caption(figure: str) -> str:
    """The claim a figure tests, for the report; an unknown figure is a ValueError naming
    the allowed ones."""
    return get(figure).caption
