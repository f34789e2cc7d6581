"""What the HTML report (`snakemake --report report.html`) says beside each figure.

Each figure's caption is part of its spec (`repro.registry.figures.Figure.caption`: the claim of the
paper that the figure tests, paper.md's caption in short, and how to read it); the
report's caption template (report/figure.rst) shows it. `section` puts the figures this
package adds (`Figure.beyond_the_paper`) under "Beyond the paper". `landing` is what the
landing page (report/workflow.rst) fills in: the scale's verdicts first (claims.md's summary),
its description and towers; `quiet_missing_metadata` keeps one line of Snakemake's "Missing
metadata" warnings.
"""

from __future__ import annotations

import logging
import os
import re
from pathlib import Path

from repro import contracts
from repro.registry.experiments import SCALES, get_scale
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


# ---------------------------------------------------------------- the landing page

SUMMARY_BEGIN, SUMMARY_END = "<!-- verdicts -->", "<!-- /verdicts -->"
"""Markers around claims.md's verdict summary (paper_checks.tables writes them); the
report's landing page shows the block between them."""

REPORT_KEY = "_report"
"""The config key rules/report.smk fills with `landing(scale)` for report/workflow.rst (its
template sees only `snakemake.config`)."""


def _rst(markdown_line: str) -> str:
    """One line of claims.md's summary as reStructuredText: `code` -> ``code``."""
    return re.sub(r"(?<!`)`([^`]+)`(?!`)", r"``\1``", markdown_line)


def verdict_summary(scale: str, root: str | os.PathLike = contracts.RESULTS) -> str:
    """The verdicts of `scale` for the landing page (reStructuredText): claims.md's summary
    block (`SUMMARY_BEGIN` .. `SUMMARY_END`), or a line saying how to make it."""
    path = Path(contracts.claims_csv(scale, root)).with_suffix(".md")
    command = f"snakemake --cores 2 --config scale={scale} train=false"
    try:
        text = path.read_text()
    except OSError:
        return f"No verdicts yet at scale ``{scale}``: ``{command}`` writes ``{path.as_posix()}``."
    if SUMMARY_BEGIN not in text or SUMMARY_END not in text:
        return (f"``{path.as_posix()}`` has no verdict summary (written before it had one): "
                f"``{command}`` rewrites it.")
    block = text.split(SUMMARY_BEGIN, 1)[1].split(SUMMARY_END, 1)[0]
    return "\n".join(_rst(line) for line in block.strip().splitlines())


def other_scales(scale: str, root: str | os.PathLike = contracts.RESULTS) -> str:
    """One line per other scale with a claims.md summary: its counts and where to read them."""
    lines = []
    for other in SCALES:
        path = Path(contracts.claims_csv(other, root)).with_suffix(".md")
        if other == scale or not path.is_file():
            continue
        text = path.read_text()
        if SUMMARY_BEGIN not in text:
            continue
        head = text.split(SUMMARY_BEGIN, 1)[1].strip().splitlines()[0]
        counts = head.split(": ", 1)[-1].rstrip(".")
        lines.append(f"- ``{other}``: {counts} (``{path.as_posix()}``)")
    return ("Other scales (their reports: ``--config scale=NAME``):\n\n" + "\n".join(lines)) if lines else ""


def towers_text(scale: str) -> str:
    """What a scale does to the networks: '2 x 256 towers at most' or 'the paper's towers'."""
    sc = get_scale(scale)
    if sc.max_depth is None and sc.max_width is None:
        return "the paper's towers"
    return f"towers of at most {sc.max_depth} x {sc.max_width}"


def landing(scale: str, root: str | os.PathLike = contracts.RESULTS) -> dict[str, str]:
    """What report/workflow.rst fills in: the scale's verdicts, its description and what
    it does to the towers."""
    sc = get_scale(scale)
    return {"verdicts": verdict_summary(scale, root), "others": other_scales(scale, root),
            "scale_doc": sc.doc, "towers": towers_text(scale)}


class OneMissingMetadataLine(logging.Filter):
    """Snakemake's report warns once per output without job metadata ("Missing metadata for
    file ..."): 18 lines at cpu3 in a fresh clone, whose committed results were built in
    another clone. The report shows those files all the same; this filter keeps the first
    line, reworded to say so, and drops the rest."""

    PREFIX = "Missing metadata for file"

    def __init__(self):
        super().__init__()
        self.seen = 0

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        if not message.startswith(self.PREFIX):
            return True
        self.seen += 1
        if self.seen > 1:
            return False
        first = message[len(self.PREFIX):].split(". Maybe")[0].strip()
        record.msg = (f"Some outputs have no Snakemake metadata (e.g. {first}): committed results "
                      "built in another clone. The report shows them without their job's record "
                      "(rule, times); the other such files are not listed.")
        record.args = ()
        return True


def quiet_missing_metadata(logger_name: str = "snakemake.logging") -> OneMissingMetadataLine:
    """Install `OneMissingMetadataLine` on Snakemake's logger once (rules/report.smk)."""
    logger = logging.getLogger(logger_name)
    for existing in logger.filters:
        if isinstance(existing, OneMissingMetadataLine):
            return existing
    installed = OneMissingMetadataLine()
    logger.addFilter(installed)
    return installed
