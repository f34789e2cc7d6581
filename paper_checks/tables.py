"""claims.csv and claims.md: the verdict table, written atomically."""

from __future__ import annotations

import io
import math
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd

from repro.contracts import CLAIMS_COLUMNS as COLUMNS  # claims.csv, in order
from repro.pipeline.captions import SUMMARY_BEGIN, SUMMARY_END  # the report shows that block
from repro.registry.experiments import budget_label, get_scale
from repro.atomic import atomic_write_text

from .claims import EARLY, METHOD_NAMES, PAPER_STEPS, Verdict, family_rule
from .stats import CONTRADICTED, NOT_TESTABLE, OUTCOMES, RULE, SUPPORTED, Rule, fmt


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




def _budget(scale: str) -> str:
    """The budget a verdict is about: '2 x 256 towers, 0.0512% of the paper's steps' (the
    paper's towers where the scale caps none)."""
    sc = get_scale(scale)
    towers = (f"{sc.max_depth} x {sc.max_width} towers" if sc.max_depth is not None and sc.max_width is not None
              else "the paper's towers")
    return f"{towers}, {100 * sc.env_steps / PAPER_STEPS:.3g}% of the paper's steps"


def _names_budget(summary: str, scale: str) -> bool:
    """Whether a claim's summary names the budget already (cpu3's analogues carry
    `budget_label`'s '2 x 256 towers, 1.3% of the paper's steps')."""
    sc = get_scale(scale)
    return _budget(scale) in summary or (sc.max_depth is not None and budget_label(scale) in summary)


def directed_p(verdicts: list[Verdict], rule: Rule = RULE) -> dict[int, tuple[float, float]]:
    """id(verdict) -> (p, adjusted p) of the direction its verdict is about: the claim's for
    SUPPORTED and NOT SHOWN, the opposite's (`p_contra`, adjusted as the family adjusts it:
    `claims.family_rule`) for CONTRADICTED; NaN where there is none. A CONTRADICTED row
    showed the claim's p (0.996) beside a reason that cites the opposite's (0.00367)."""
    members = [v for v in verdicts if v.family]
    contra_adjusted: dict[int, float] = {}
    if members:
        _, _, qc = family_rule(np.array([v.verdict for v in members]),
                               np.array([v.p_value for v in members]),
                               np.array([v.p_contra for v in members]),
                               np.ones(len(members), bool), rule)
        contra_adjusted = {id(v): float(q) for v, q in zip(members, qc)}
    out = {}
    for v in verdicts:
        if v.verdict == CONTRADICTED:
            out[id(v)] = (v.p_contra, contra_adjusted.get(id(v), math.nan))
        else:
            out[id(v)] = (v.p_value, v.p_holm)
    return out


def _p_text(p: float, adjusted: float) -> str:
    if math.isnan(p):
        return ""
    return f"{p:.3g}" if math.isnan(adjusted) else f"{p:.3g} ({adjusted:.3g})"


def _mean_text(arm) -> str:
    return f"`{arm.experiment}` {fmt(arm.level)} (n = {arm.n})"


def verdict_line(v: Verdict, p: tuple[float, float], scale: str) -> str:
    """One judged verdict in one line: verdict, figure, the claim in words, the two means
    with their n, the p of the verdict's direction and, unless the claim names it, the budget."""
    arms = [a for a in (v.a, v.b) if a is not None]
    metric = (v.a or v.b).metric.replace("_", " ") if arms else ""
    metric = "" if metric in v.claim.summary else metric + ": "
    means = metric + " vs ".join(_mean_text(a) for a in arms) if arms else v.compared
    line = f"- **{v.verdict}** {v.claim.figure}: {v.claim.summary} \u2014 {means}"
    p_value, adjusted = p
    if not math.isnan(p_value):
        which = "the opposite's p" if v.verdict == CONTRADICTED else "p"
        line += f"; {which} {p_value:.3g}" + ("" if math.isnan(adjusted) else f", adjusted {adjusted:.3g}")
    control = v.claim.control
    if control is not None and v.control_verdict and v.control_verdict != SUPPORTED:
        line += f"; its learning control ({control.describe()}) is {v.control_verdict}"
    if not _names_budget(v.claim.summary, scale):
        line += f"; at {_budget(scale)}"
    return _cell(line) + "."


def summary(verdicts: list[Verdict], scale: str, rule: Rule = RULE) -> list[str]:
    """The verdicts first: the counts, then each judged verdict in one line (SUPPORTED,
    CONTRADICTED, NOT SHOWN, in that order), between `SUMMARY_BEGIN` and `SUMMARY_END`."""
    counts = Counter(v.verdict for v in verdicts)
    judged = [v for o in OUTCOMES if o != NOT_TESTABLE for v in verdicts if v.verdict == o]
    ps = directed_p(verdicts, rule)
    head = (f"**Verdicts** at `{scale}`: " + ", ".join(f"{counts[o]} {o}" for o in OUTCOMES)
            + f" of {len(verdicts)} claims")
    if counts[NOT_TESTABLE]:
        head += f" (the {counts[NOT_TESTABLE]} {NOT_TESTABLE}: appendix)"
    lines = [SUMMARY_BEGIN, head + ".", ""]
    lines += [verdict_line(v, ps[id(v)], scale) for v in judged] or ["No claim is judged at this scale."]
    return lines + [SUMMARY_END]


def _control(v: Verdict) -> str:
    if not v.claim.control:
        return ""
    return f"{v.claim.control.describe()}: {v.control_verdict or 'not judged'}"


def to_markdown(verdicts: list[Verdict], scale: str, rule: Rule = RULE) -> str:
    """The budget, the verdicts first (`summary`), every judged claim in a table, and the
    NOT TESTABLE claims in an appendix grouped by their reason."""
    judged = [v for v in verdicts if v.verdict != NOT_TESTABLE]
    untestable = [v for v in verdicts if v.verdict == NOT_TESTABLE]
    ps = directed_p(verdicts, rule)
    lines = [
        f"## Paper claims at scale `{scale}`",
        "",
        budget_line(scale),
        "",
        *summary(verdicts, scale, rule),
        "",
        "### Every judged claim",
        "",
        f"One-sided {(1 - rule.alpha):.0%} confidence bounds (Welch or one-sample t; TOST for "
        f"margins) on each seed's mean of its last {rule.final_evals} evaluations within the last "
        f"{rule.final_fraction:.0%} of its steps, no narrower than the evaluation resolves; every "
        f"claim needs a SUPPORTED learning control (else NOT SHOWN: the agent did not learn); the "
        f"directional claims ({sum(v.family for v in verdicts)} tested) are decided together "
        f"({METHOD_NAMES[rule.multiplicity]} at {rule.alpha:g}); MDE: the distance from the limit "
        f"detectable with power {rule.power:g}; p: of the direction the verdict is about (the "
        f"claim's, or for {CONTRADICTED} the opposite's), adjusted over the directional claims in "
        f"brackets. The rule: docs/statistics.md.",
        "",
    ]
    if judged:
        lines += [
            "| Figure | Claim | Verdict | Label | Limit | Compared | MDE | p (adjusted) | Seeds | Control | Reason | The paper says |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for v in judged:
            lines.append("| " + " | ".join(_cell(x) for x in (
                v.claim.figure, v.claim.summary, v.verdict, v.label, v.claim.limit(), v.compared,
                "" if math.isnan(v.mde) else fmt(v.mde), _p_text(*ps[id(v)]), v.seeds_text(),
                _control(v), v.reason, v.claim.statement,
            )) + " |")
    else:
        lines.append("No claim is judged at this scale.")
    if untestable:
        n = len(untestable)
        lines += ["", f"### Appendix: {n} claim{'s' if n > 1 else ''} {NOT_TESTABLE} at `{scale}`", ""]
        by_reason: dict[str, list[Verdict]] = {}
        for v in untestable:
            by_reason.setdefault(v.reason, []).append(v)
        for reason, group in by_reason.items():
            lines += [f"{_cell(reason)} ({len(group)}):", ""]
            lines += [f"- {v.claim.figure}: {_cell(v.claim.summary)} (`{v.claim.id}`)" for v in group]
            lines.append("")
    return "\n".join(lines).rstrip("\n") + "\n"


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


def episode_floor_table(rule: Rule = RULE) -> str:
    """Per scale: episodes per evaluation, evaluations in a seed's final window (`final_window`
    of its evenly spaced evaluations), the episodes behind a seed's final rate and the floor
    on its standard deviation at a rate of 0 (`floor_sd`). docs/statistics.md carries it
    verbatim (a test keeps the two equal)."""
    from repro.registry.experiments import SCALES

    from .stats import final_window, floor_sd

    lines = ["| scale | episodes per evaluation | evaluations in the final window | episodes behind a seed's rate | floor at a rate of 0 |",
             "| --- | ---: | ---: | ---: | ---: |"]
    for sc in SCALES.values():
        steps = [sc.env_steps * i / (sc.num_evals - 1) for i in range(sc.num_evals)]
        evals = len(final_window(steps, steps, rule))
        floor = float(floor_sd("success", 0.0, sc.eval_episodes, evals))
        lines.append(f"| `{sc.name}` | {sc.eval_episodes} | {evals} | {sc.eval_episodes * evals} | {floor:.4f} |")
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
    text = replace_block(text, "episode-floor", episode_floor_table())
    if power_table is not None:
        text = replace_block(text, "power-table", power_table)
    atomic_write_text(path, text)
