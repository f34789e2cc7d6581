"""claims.csv and claims.md: the verdict table, written atomically."""

from __future__ import annotations

import io
import math
from collections import Counter
from pathlib import Path

import pandas as pd

from repro.io import atomic_write_text

from .claims import Verdict
from .stats import RULE, Rule

COLUMNS = ("claim", "figure", "summary", "statement", "verdict", "compared", "metric", "a", "a_mean",
           "a_std", "a_n", "b", "b_mean", "b_std", "b_n", "threshold", "t", "df", "p_value", "ratio",
           "alpha", "n_seeds", "scale", "source", "reason")


def to_frame(verdicts: list[Verdict], rule: Rule = RULE) -> pd.DataFrame:
    return pd.DataFrame([v.row(rule) for v in verdicts], columns=list(COLUMNS))


def to_csv(verdicts: list[Verdict], rule: Rule = RULE) -> str:
    buf = io.StringIO()
    to_frame(verdicts, rule).to_csv(buf, index=False, float_format="%.6g")
    return buf.getvalue()


def _cell(text) -> str:
    if text is None or (isinstance(text, float) and math.isnan(text)):
        return ""
    return str(text).replace("|", "\\|").replace("\n", " ")


def to_markdown(verdicts: list[Verdict], scale: str, rule: Rule = RULE) -> str:
    """A markdown table, one row per claim, headed by the verdict counts and the rule."""
    counts = Counter(v.verdict for v in verdicts)
    lines = [
        f"## Paper claims at scale `{scale}`",
        "",
        f"{counts['PASS']} PASS, {counts['FAIL']} FAIL, {counts['INCONCLUSIVE']} INCONCLUSIVE "
        f"of {len(verdicts)} claims. Final performance = mean of each seed's last "
        f"{rule.final_evals} evaluations within the last {rule.final_fraction:.0%} of its steps; "
        f"one-sided Welch t-test at alpha = {rule.alpha} (docs/statistics.md).",
        "",
        "| Figure | Claim | Verdict | Compared | Seeds | Reason | The paper says |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for v in verdicts:
        n = v.n_seeds
        lines.append(
            "| " + " | ".join(_cell(x) for x in (
                v.claim.figure, v.claim.summary, f"**{v.verdict}**", v.compared,
                "" if n is None else n, v.reason, v.claim.statement,
            )) + " |"
        )
    return "\n".join(lines) + "\n"


def write(verdicts: list[Verdict], out_csv: str | Path, scale: str, rule: Rule = RULE) -> Path:
    """Write claims.csv at `out_csv` and claims.md beside it; return the markdown path."""
    out_csv = Path(out_csv)
    out_md = out_csv.with_suffix(".md")
    atomic_write_text(out_csv, to_csv(verdicts, rule))
    atomic_write_text(out_md, to_markdown(verdicts, scale, rule))
    return out_md
