"""claims.md reads verdicts first (issue 40): the counts and one line per judged verdict
open it, the table follows, the NOT TESTABLE claims go to an appendix; each p shown is of
the direction its verdict is about; `python -m paper_checks --help` is whole."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from claim_worlds import GPU, paper_spread, paper_world, reverse, write_runs
from paper_checks import CONTRADICTED, NOT_SHOWN, NOT_TESTABLE, SUPPORTED, tables
from paper_checks.claims import CLAIMS, PAPER_STEPS, Verdict, judge_all

BY_ID = {c.id: c for c in CLAIMS}


@pytest.fixture(scope="module")
def contradicted(tmp_path_factory):
    """The paper world with one directional claim reversed: CONTRADICTED, the rest judged."""
    claim = BY_ID["fig6_r12_gt_r2"]
    world, spread = reverse(claim, paper_world(), paper_spread())
    root = tmp_path_factory.mktemp("world")
    write_runs(root, world, spread=spread)
    verdicts = judge_all(root, "paper")
    untestable = Verdict(CLAIMS[0], NOT_TESTABLE, "the scale cannot show it", GPU)
    return claim, verdicts + [untestable]


def test_the_summary_opens_claims_md_with_counts_and_one_line_per_judged_verdict(contradicted):
    claim, verdicts = contradicted
    md = tables.to_markdown(verdicts, "paper")
    lines = md.splitlines()
    begin, end = lines.index(tables.SUMMARY_BEGIN), lines.index(tables.SUMMARY_END)
    table = next(i for i, line in enumerate(lines) if line.startswith("| Figure |"))
    assert begin < end < table, "verdicts first, then the table"
    counts = {o: sum(v.verdict == o for v in verdicts) for o in (SUPPORTED, CONTRADICTED, NOT_SHOWN, NOT_TESTABLE)}
    assert lines[begin + 1].startswith("**Verdicts** at `paper`: ")
    assert ", ".join(f"{n} {o}" for o, n in counts.items()) in lines[begin + 1]
    judged = [v for v in verdicts if v.verdict != NOT_TESTABLE]
    one_liners = [line for line in lines[begin:end] if line.startswith("- ")]
    assert len(one_liners) == len(judged)
    line = next(x for x in one_liners if claim.summary in x)
    v = next(v for v in verdicts if v.claim.id == claim.id)
    assert line.startswith(f"- **{CONTRADICTED}**")
    for arm in (v.a, v.b):
        assert f"`{arm.experiment}` {tables.fmt(arm.level)} (n = {arm.n})" in line
    assert "paper's steps" in line  # the budget
    # verdict order: SUPPORTED, then CONTRADICTED, then NOT SHOWN
    order = [x.split("**")[1] for x in one_liners]
    assert order == sorted(order, key=[SUPPORTED, CONTRADICTED, NOT_SHOWN].index)


def test_not_testable_claims_are_in_the_appendix_only(contradicted):
    _, verdicts = contradicted
    md = tables.to_markdown(verdicts, "paper")
    n = sum(v.verdict == NOT_TESTABLE for v in verdicts)
    body, appendix = md.split(f"### Appendix: {n} claim{'s' if n > 1 else ''} {NOT_TESTABLE}")
    assert NOT_TESTABLE not in body.split("### Every judged claim")[1]
    assert f"`{CLAIMS[0].id}`" in appendix and "the scale cannot show it (1):" in appendix
    for v in verdicts:
        if v.verdict == NOT_TESTABLE:
            assert f"(`{v.claim.id}`)" in appendix


def test_a_contradicted_row_shows_the_p_of_the_opposite(contradicted):
    """The CONTRADICTED row showed `0.996 (0.996)` (the claim's p) while its reason cited
    p = 0.00367 for the opposite."""
    claim, verdicts = contradicted
    v = next(v for v in verdicts if v.claim.id == claim.id)
    assert v.verdict == CONTRADICTED and v.p_value > 0.5 and v.p_contra < 0.05
    row = next(line for line in tables.to_markdown(verdicts, "paper").splitlines()
               if line.startswith("| ") and claim.summary in line)
    p_cell = row.split(" | ")[7]
    assert p_cell.startswith(f"{v.p_contra:.3g} (") and f"{v.p_value:.3g}" not in p_cell
    adjusted = float(p_cell.split("(")[1].rstrip(")"))
    assert v.p_contra <= adjusted < 0.05


def test_the_control_column_never_ends_in_an_empty_colon(contradicted):
    _, verdicts = contradicted
    untestable = [v for v in verdicts if v.verdict == NOT_TESTABLE and v.claim.control]
    for v in untestable:
        assert not tables._control(v).endswith(": ")
    for line in tables.to_markdown(verdicts, "paper").splitlines():
        assert ":  |" not in line


def test_help_is_not_cut_off():
    out = subprocess.run([sys.executable, "-m", "paper_checks", "--help"], capture_output=True,
                         text=True, check=True).stdout
    description = " ".join(out.split("\n\n")[1].split())
    assert description.endswith("."), description
    assert "claims.md" in description


def test_a_line_says_when_its_learning_control_failed():
    """A NOT SHOWN line showed p = 0.006 for r = 1 < 0.2 at gpu without saying that its
    control (r = 12 learning) was not judged: the verdict looked wrong."""
    claim = next(c for c in CLAIMS if c.control is not None)
    v = Verdict(claim, NOT_SHOWN, "the agent did not learn", GPU, control_verdict=NOT_TESTABLE,
                p_value=0.006)
    line = tables.verdict_line(v, (0.006, math.nan), "gpu")
    assert f"its learning control ({claim.control.describe()}) is {NOT_TESTABLE}" in line
    ok = Verdict(claim, SUPPORTED, "x", GPU, control_verdict=SUPPORTED, p_value=0.001)
    assert "learning control" not in tables.verdict_line(ok, (0.001, math.nan), "gpu")
    share = f"{100 * GPU.env_steps / PAPER_STEPS:.3g}%"
    assert tables.verdict_line(ok, (0.001, math.nan), "gpu").endswith(
        f"at the paper's towers, {share} of the paper's steps.")
