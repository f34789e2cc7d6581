"""The report's landing page (report/workflow.rst) opens with the scale's verdicts, says what
the scale does to the networks, and Snakemake's per-file "Missing metadata" warnings are one
line (issue 40)."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
from docutils.core import publish_parts
from jinja2 import Environment

from paper_checks import CONTRADICTED, NOT_TESTABLE, SUPPORTED, tables
from paper_checks.claims import CLAIMS, Verdict
from repro import contracts
from repro.pipeline import captions
from repro.registry.experiments import SCALES

ROOT = Path(__file__).resolve().parents[1]


def render_landing(scale: str, results: Path) -> str:
    """report/workflow.rst as Snakemake renders it (jinja with `snakemake.config`, then
    docutils), the config filled in as rules/report.smk fills it."""
    class Snakemake:
        config = {"scale": scale, captions.REPORT_KEY: captions.landing(scale, results)}

    text = (ROOT / "report" / "workflow.rst").read_text()
    rst = Environment(trim_blocks=True, lstrip_blocks=True).from_string(text).render(snakemake=Snakemake)
    # halt_level 2: a malformed landing page (a warning of docutils) fails the test
    return publish_parts(rst, writer_name="html", settings_overrides={"report_level": 5, "halt_level": 2})["html_body"]


def write_claims(results: Path, scale: str) -> list[Verdict]:
    sc = SCALES[scale]
    verdicts = [Verdict(CLAIMS[0], SUPPORTED, "x", sc), Verdict(CLAIMS[1], CONTRADICTED, "y", sc),
                Verdict(CLAIMS[2], NOT_TESTABLE, "z", sc)]
    tables.write(verdicts, contracts.claims_csv(scale, results), scale)
    return verdicts


def test_the_template_reads_the_key_rules_report_fills():
    assert f'config.get("{captions.REPORT_KEY}"' in (ROOT / "report" / "workflow.rst").read_text()
    assert "captions.landing" in (ROOT / "rules" / "report.smk").read_text() or \
        "landing(SCALE)" in (ROOT / "rules" / "report.smk").read_text()


@pytest.mark.parametrize("scale", ["cpu3", "gpu"])
def test_the_landing_page_opens_with_the_verdict_summary(tmp_path, scale):
    verdicts = write_claims(tmp_path, scale)
    html = render_landing(scale, tmp_path)
    verdicts_at = html.index("Verdicts")
    assert verdicts_at < html.index("About this report")
    assert "1 SUPPORTED, 1 CONTRADICTED, 0 NOT SHOWN, 1 NOT TESTABLE" in html
    for v in verdicts[:2]:
        assert v.claim.summary.replace(">", "&gt;").replace("<", "&lt;") in html
    assert "at smoke scale" not in html  # wrong for cpu3: its towers are capped too
    assert captions.towers_text(scale) in html


def test_the_towers_text_follows_the_scale_cap():
    cpu3 = SCALES["cpu3"]
    assert captions.towers_text("cpu3") == f"towers of at most {cpu3.max_depth} x {cpu3.max_width}"
    assert captions.towers_text("gpu") == "the paper's towers"


def test_without_claims_the_landing_page_says_how_to_make_them(tmp_path):
    html = render_landing("cpu3", tmp_path)
    assert "No verdicts yet at scale" in html and "scale=cpu3 train=false" in html
    md = Path(contracts.claims_csv("cpu3", tmp_path)).with_suffix(".md")
    md.parent.mkdir(parents=True)
    md.write_text("## an old claims.md\n")
    assert "has no verdict summary" in captions.verdict_summary("cpu3", tmp_path)


def test_missing_metadata_warnings_are_one_line(caplog):
    """18 lines at cpu3 in a fresh clone, one per committed output."""
    logger = logging.getLogger("test-missing-metadata")
    captions.quiet_missing_metadata(logger.name)
    captions.quiet_missing_metadata(logger.name)  # installed once
    with caplog.at_level(logging.WARNING, logger=logger.name):
        for k in range(18):
            logger.warning(f"Missing metadata for file results/cpu3/f{k}.csv. Maybe metadata was "
                           "deleted or it was created using an older version of Snakemake. This is "
                           "a non critical warning.")
        logger.warning("another warning")
    messages = [r.getMessage() for r in caplog.records]
    assert len(messages) == 2 and messages[1] == "another warning"
    assert "results/cpu3/f0.csv" in messages[0] and "no Snakemake metadata" in messages[0]


def test_the_landing_page_lists_the_other_scales_counts(tmp_path):
    write_claims(tmp_path, "cpu3")
    write_claims(tmp_path, "gpu")
    html = render_landing("cpu3", tmp_path)
    assert "Other scales" in html and "gpu</tt>: 1 SUPPORTED, 1 CONTRADICTED" in html
    assert "cpu3</tt>: 1 SUPPORTED" not in html.split("Other scales")[1]
    assert "Other scales" not in render_landing("cpu3", tmp_path / "none")
