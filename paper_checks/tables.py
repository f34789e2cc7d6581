"""claims.csv and claims.md: the verdict table, written atomically."""

from __future__ import annotations

import io
import math
from collections import Counter
from pathlib import Path

import pandas as pd

from repro.contracts import CLAIMS_COLUMNS as COLUMNS  # claims.csv, in order
from repro.registry.experiments import get_scale
from repro.atomic import atomic_write_text

from .claims import EARLY, METHOD_NAMES, PAPER_STEPS, Verdict
from .stats import OUTCOMES, RULE, Rule, fmt


def to_frame(verdicts: list[Verdict], rule: Rule = RULE) -> pd.DataFrame:
    return pd.DataFrame([v.row(rule) for v in verdicts], columns=list(COLUMNS))


def to_csv(verdicts: list[Verdict], rule: Rule = RULE) -> str:
    buf = io.StringIO()
    to_frame(verdicts, rule).to_csv(buf, index=False, float_format="%.6g")
    return buf.getvalue()


def budget_line(scale: str) -> str:
    """The one line that opens the claims section: the budget the verdicts are about."""
    sc = get_scale(scale)
    frac = sc.env_steps / PAPER_STEPS
    line = (f"Budget: scale `{sc.name}` trains {sc.env_steps:,} steps per run, {100 * frac:.3g}% "
            f"of the paper's {PAPER_STEPS:,}")
    if frac < 1:
        line += f"; every claim about final performance is labelled `{EARLY}`."
    else:
        line += "; the paper's budget."
    return line


def _cell(text) -> str:
    if text is None or (isinstance(text, float) and math.isnan(text)):
        return ""
    return str(text).replace("|", "\\|").replace("\n", " ")


def _p(v: Verdict) -> str:
    if math.isnan(v.p_value):
        return ""
    if math.isnan(v.p_holm):
        return f"{v.p_value:.3g}"
    return f"{v.p_value:.3g} ({v.p_holm:.3g})"


def to_markdown(verdicts: list[Verdict], scale: str, rule: Rule = RULE) -> str:
    """A markdown table, one row per claim, opened by the budget and the verdict counts."""
    counts = Counter(v.verdict for v in verdicts)
    lines = [
        f"## Paper claims at scale `{scale}`",
        "",
        budget_line(scale),
        "",
        ", ".join(f"{counts[o]} {o}" for o in OUTCOMES) + f" of {len(verdicts)} claims. "
        f"One-sided {(1 - rule.alpha):.0%} confidence bounds (Welch or one-sample t; TOST for "
        f"margins) on each seed's mean of its last {rule.final_evals} evaluations within the last "
        f"{rule.final_fraction:.0%} of its steps, no narrower than the evaluation resolves; every "
        f"claim needs a SUPPORTED learning control (else NOT SHOWN: the agent did not learn); the "
        f"directional claims ({sum(v.family for v in verdicts)} tested) are decided together "
        f"({METHOD_NAMES[rule.multiplicity]} at {rule.alpha:g}); MDE: the distance from the limit "
        f"detectable with power {rule.power:g}; p (adjusted, directional claims). "
        f"The rule: docs/statistics.md.",
        "",
        "| Figure | Claim | Verdict | Label | Limit | Compared | MDE | p (adjusted) | Seeds | Control | Reason | The paper says |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for v in verdicts:
        seeds = v.seeds_text()
        control = f"{v.claim.control.describe()}: {v.control_verdict}" if v.claim.control else ""
        lines.append(
            "| " + " | ".join(_cell(x) for x in (
                v.claim.figure, v.claim.summary, f"**{v.verdict}**", v.label, v.claim.limit(),
                v.compared, "" if math.isnan(v.mde) else fmt(v.mde), _p(v), seeds, control, v.reason,
                v.claim.statement,
            )) + " |"
        )
    return "\n".join(lines) + "\n"


def claims_table(claims=None) -> str:
    """The claims with kind, limit and control, then each limit's and control's reason.

    docs/statistics.md carries this text verbatim (a test keeps the two equal).
    """
    from .claims import CLAIMS

    claims = CLAIMS if claims is None else claims
    whys: dict[str, list[str]] = {}
    controls: dict[str, list[str]] = {}
    lines = ["| Claim | Kind | Limit | Metric and arms | Learning control |",
             "| --- | --- | --- | --- | --- |"]
    for c in claims:
        arms = f"{c.metric}: a = `{c.a}`" + (f", b = `{c.b}`" if c.b else "") if c.final else \
            f"raw steps/s of {c.agent} training, {c.num_cubes} cubes"
        control = ""
        if c.control:
            control = c.control.describe()
            controls.setdefault(c.control.why, []).append(c.id)
        if c.why:
            whys.setdefault(c.why, []).append(c.id)
        kind = c.kind + (" (family)" if c.directional else "")
        lines.append("| " + " | ".join(_cell(x) for x in (f"`{c.id}`", kind, c.limit(), arms, control)) + " |")
    for title, table in (("Why these limits", whys), ("Why these controls", controls)):
        lines += ["", f"{title}:", ""]
        lines += [f"- {why} ({', '.join(f'`{i}`' for i in ids)})." for why, ids in table.items()]
    return "\n".join(lines) + "\n"


def write(verdicts: list[Verdict], out_csv: str | Path, scale: str, rule: Rule = RULE) -> Path:
    """Write claims.csv at `out_csv` and claims.md beside it; return the markdown path."""
    out_csv = Path(out_csv)
    out_md = out_csv.with_suffix(".md")
    atomic_write_text(out_csv, to_csv(verdicts, rule))
    atomic_write_text(out_md, to_markdown(verdicts, scale, rule))
    return out_md


def replace_block(text: str, name: str, block: str) -> str:
    """`text` with the lines between `<!-- name: ... -->` and `<!-- /name -->` set to `block`."""
    start = text.index(f"<!-- {name}")
    body = text.index("\n", start) + 1
    end = text.index(f"<!-- /{name} -->")
    return text[:body] + block + text[end:]


def doc_block(text: str, name: str) -> str:
    """The lines between `<!-- name: ... -->` and `<!-- /name -->` of `text`."""
    start = text.index(f"<!-- {name}")
    return text[text.index("\n", start) + 1 : text.index(f"<!-- /{name} -->")]


def write_docs(path: str | Path, power_table: str | None = None) -> None:
    """Regenerate docs/statistics.md's generated blocks: the claims table and (when given,
    from `power.markdown(power.table())`) the power table."""
    path = Path(path)
    text = replace_block(path.read_text(), "claims-table", claims_table())
    if power_table is not None:
        text = replace_block(text, "power-table", power_table)
    atomic_write_text(path, text)
