"""The paper's qualitative claims, one check each, quoted from the paper.

Every claim compares final performance (see `paper_checks.stats` and docs/statistics.md)
of experiments named in the registry (`repro.experiments.FIGURES`), or, for Figure 2,
the throughput ratio in `results/bench/sps.csv`. Kinds:

- ``greater``: a beats b (one-sided Welch p < alpha). ``less``: a is below b.
- ``not_greater``: a is not better than b (the test of a > b does not reject); the paper's
  "does not improve" and "little improvement": it passes on absence of evidence.
- ``comparable``: neither one-sided test rejects.
- ``progress``: a is above 0 (``greater`` against a zero-variance arm at 0).
- ``none``: a makes no progress (``not_greater`` against 0).
- ``under``: a is below ``threshold`` (``less`` against a zero-variance arm).
- ``speedup``: Figure 2; GPU-native (mjx) over host-stepped raw control steps per second
  of training, at least ``Rule.min_speedup`` in every measured setting.

Metrics follow the figure the sentence cites: Figures 1 and 8 plot success, Figure 6
easy success (so its "final success rate of under 20%" is read on easy success, the
stricter of the two), Figure 7 is read on easy success like Figure 6 (same task, same
runs), Figure 3 on reward and easy success, Figure 5 on reward (the sentences say
"reward"), Figure 4 on the critic diagnostics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import pandas as pd

from repro.experiments import FIGURES, SCALES, Scale, get_scale, seeds_for

from .data import Results
from .stats import RULE, Arm, Rule, _fmt, welch

Kind = Literal["greater", "less", "not_greater", "comparable", "progress", "none", "under", "speedup"]
KINDS = ("greater", "less", "not_greater", "comparable", "progress", "none", "under", "speedup")
VERDICTS = ("PASS", "FAIL", "INCONCLUSIVE")


@dataclass(frozen=True)
class Claim:
    """One qualitative claim of the paper as a comparison."""

    id: str
    figure: str
    statement: str
    """The paper's sentence(s), verbatim; " [...] " marks text the paper breaks off."""
    kind: Kind
    summary: str
    """The comparison in a few words, for the table."""
    metric: str = "success"
    a: str = ""
    b: str = ""
    threshold: float | None = None
    agent: str = ""
    """Figure 2 only: the training agent whose throughput is compared."""
    num_cubes: int = 0
    """Figure 2 only."""

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"{self.id}: unknown kind {self.kind!r}; allowed: {KINDS}")
        if self.kind == "speedup":
            if not (self.agent and self.num_cubes):
                raise ValueError(f"{self.id}: a speedup claim names an agent and a cube count")
            return
        if self.a not in FIGURES.get(self.figure, []):
            raise ValueError(f"{self.id}: {self.a!r} is not an experiment of {self.figure}")
        if self.kind in ("greater", "less", "not_greater", "comparable"):
            if self.b not in FIGURES.get(self.figure, []):
                raise ValueError(f"{self.id}: {self.b!r} is not an experiment of {self.figure}")
        elif self.kind == "under" and self.threshold is None:
            raise ValueError(f"{self.id}: an 'under' claim needs a threshold")

    @property
    def experiments(self) -> tuple[str, ...]:
        return tuple(e for e in (self.a, self.b) if e)

    @property
    def constant(self) -> float | None:
        """The zero-variance arm a is compared with, for claims against a number."""
        if self.kind in ("progress", "none"):
            return 0.0
        if self.kind == "under":
            return self.threshold
        return None


@dataclass
class Verdict:
    """The outcome of one claim: a row of claims.csv."""

    claim: Claim
    verdict: str
    reason: str
    scale: str
    a: Arm | None = None
    b: Arm | None = None
    t: float = math.nan
    df: float = math.nan
    p_value: float = math.nan
    ratio: float = math.nan
    compared: str = ""

    @property
    def n_seeds(self) -> int | None:
        arms = [x for x in (self.a, self.b) if x is not None]
        return min(x.n for x in arms) if arms else None

    @property
    def source(self) -> str:
        if self.claim.kind == "speedup":
            return "bench/sps.csv" if not math.isnan(self.ratio) else ""
        return ", ".join(sorted({x.source for x in (self.a, self.b) if x is not None}))

    def row(self, rule: Rule = RULE) -> dict:
        c = self.claim
        return {
            "claim": c.id,
            "figure": c.figure,
            "summary": c.summary,
            "statement": c.statement,
            "verdict": self.verdict,
            "compared": self.compared,
            "metric": c.metric if c.kind != "speedup" else "raw_steps_per_s",
            "a": c.a or f"{c.agent} mjx",
            "a_mean": self.a.mean if self.a else None,
            "a_std": self.a.std if self.a else None,
            "a_n": self.a.n if self.a else None,
            "b": c.b or (f"{c.agent} host" if c.kind == "speedup" else ""),
            "b_mean": self.b.mean if self.b else None,
            "b_std": self.b.std if self.b else None,
            "b_n": self.b.n if self.b else None,
            "threshold": rule.min_speedup if c.kind == "speedup" else c.constant,
            "t": self.t,
            "df": self.df,
            "p_value": self.p_value,
            "ratio": self.ratio,
            "alpha": rule.alpha if c.kind != "speedup" else None,
            "n_seeds": self.n_seeds,
            "scale": self.scale,
            "source": self.source,
            "reason": self.reason,
        }


# -- the claims --------------------------------------------------------------------------

_S3_PD1 = ("Switching from raw actions to the PD-1 action space improves attained reward for both "
           "PPO and CRL, suggesting that simply reformatting the action space is helpful.")
_S3_PD5 = ("Similarly, reducing the effective horizon by changing the controller from PD-1 to PD-5 "
           "results in a significant increase in success rate for both PPO and CRL.")
_S4_RATIO = ("Re-parameterizing the action space reduces the final distance ratio from $\\sim 150$ "
             "to $\\sim 9$, and decreasing the effective horizon reduces it to $\\sim 2$.")
_S4_SHORTCUT = _S4_RATIO + " We observe a similar decrease in shortcut accuracy."
_S4_CRITIC = ("Re-parameterizing the action space (PD-1) and reducing the horizon (PD-5) lead to "
              "increased reward (Figure 3) but decreased critic accuracy.")
_S5_DEEP = ("Increasing the depth to 16 and decreasing the width to 256 slightly decreases the "
            "achieved reward.")
_S5_WIDE = ("We also try increasing the depth to 32 while maintaining a width of 1024, which "
            "similarly does not [...] improve reward.")
_S6_LOW = ("At low repetition factors ( $r = 1, 2$ ), training remains unstable and the model "
           "obtains a final success rate of under 20%.")
_S6_UP = ("Starting at $r = 6$, performance improves substantially and increasing $r$ to 12 [...] "
          "further improves performance.")
_S6_SAT = ("We observe diminishing returns for $r > 12$, with little improvement between $r = 12$ "
           "and $r = 48$.")
_S7_ALONE = ("Alone, increasing the repetition factor is the most important change, and combining "
             "it with a lower entropy penalty is especially effective.")
_S7_BOTH = ("Figure 7 shows that while decreasing the entropy weight alone is not particularly "
            "effective, combining it with in-trajectory negative sampling results in high performance.")
_S1_CRL = ("StableCRL is significantly stronger than CRL and solves long-horizon tasks without "
           "explicit horizon reduction techniques.")
_S1_PPO = ("StableCRL achieves much higher success rates than PPO on 3-block stacking, higher "
           "success on 4-block stacking, and comparable success on the 5-block stacking tasks in "
           "the short-horizon setting.")
_S1_LONG = "StableCRL can solve long-horizon 4-block stacking, while PPO and CRL make no progress."
_S1_HARD = ("Our environment remains difficult even without the robot arm; baseline CRL cannot solve "
            "any stacking tasks with $\\geq 3$ blocks, while PPO achieves no success on long-horizon "
            "versions of tasks with $\\geq 4$ blocks (Figure 1).")
_S8_ONLY = ("In Figure 8, StableCRL-Scaled is the only variant to make non-zero progress on the "
            "long-horizon 5-block environment with raw actions, and significantly outperforms base "
            "StableCRL on the horizon-reduced PD-5 6-block task.")
_S8_WORSE = ("However, scaling network size also leads to instabilities during training, resulting "
             "in higher variance and worse average performance than StableCRL on both 4-block "
             "stacking tasks and the 5-block short-horizon task.")
_S2_PPO = ("On simple environments such as 3-block stacking, we find up to a $\\sim 16\\times$ "
           "(265k vs 16.5k SPS) speedup on PPO training.")
_S2_CRL = ("Even on larger environments such as 8-block stacking, our implementation is "
           "$\\sim 8.7\\times$ (55k vs 6.3k SPS) faster when training CRL.")

_TASK = {"pd5": "PD-5", "raw": "raw"}


def _claims() -> list[Claim]:
    out: list[Claim] = []
    add = lambda **kw: out.append(Claim(**kw))  # noqa: E731

    # Figure 3: horizon reduction, 4 cubes.
    for agent, name in (("ppo", "PPO"), ("crl", "CRL")):
        add(id=f"fig3_{agent}_pd1_reward_gt_raw", figure="fig3", statement=_S3_PD1, kind="greater",
            summary=f"{name}: PD-1 reward > raw", metric="reward",
            a=f"{agent}_4c_pd1", b=f"{agent}_4c_raw")
        add(id=f"fig3_{agent}_pd5_easy_gt_pd1", figure="fig3", statement=_S3_PD5, kind="greater",
            summary=f"{name}: PD-5 easy success > PD-1", metric="easy_success",
            a=f"{agent}_4c_pd5", b=f"{agent}_4c_pd1")

    # Figure 4: the critic's diagnostics fall with horizon reduction.
    for metric, statement, label in (("distance_ratio", _S4_RATIO, "distance ratio"),
                                     ("shortcut_accuracy", _S4_SHORTCUT, "shortcut accuracy")):
        add(id=f"fig4_{metric}_pd1_lt_raw", figure="fig4", statement=statement, kind="less",
            summary=f"CRL {label}: PD-1 < raw", metric=metric, a="crl_4c_pd1", b="crl_4c_raw")
        add(id=f"fig4_{metric}_pd5_lt_pd1", figure="fig4", statement=statement, kind="less",
            summary=f"CRL {label}: PD-5 < PD-1", metric=metric, a="crl_4c_pd5", b="crl_4c_pd1")
    for ctrl, label in (("pd1", "PD-1"), ("pd5", "PD-5")):
        add(id=f"fig4_critic_accuracy_{ctrl}_lt_raw", figure="fig4", statement=_S4_CRITIC,
            kind="less", summary=f"CRL critic accuracy: {label} < raw", metric="critic_accuracy",
            a=f"crl_4c_{ctrl}", b="crl_4c_raw")

    # Figure 5: naive scaling of CRL does not improve reward.
    add(id="fig5_res16x256_not_gt_4x1024", figure="fig5", statement=_S5_DEEP, kind="not_greater",
        summary="CRL 16 x 256 reward not > 4 x 1024", metric="reward",
        a="crl_4c_pd5_res16x256", b="crl_4c_pd5")
    add(id="fig5_res32x1024_not_gt_4x1024", figure="fig5", statement=_S5_WIDE, kind="not_greater",
        summary="CRL 32 x 1024 reward not > 4 x 1024", metric="reward",
        a="crl_4c_pd5_res32x1024", b="crl_4c_pd5")

    # Figure 6: repetition factor r, easy success.
    for exp, r in (("crl_4c_pd5", 1), ("crl_4c_pd5_r2", 2)):
        add(id=f"fig6_r{r}_under_20pct", figure="fig6", statement=_S6_LOW, kind="under",
            summary=f"r = {r} final easy success < 0.2", metric="easy_success", a=exp, threshold=0.2)
    add(id="fig6_r6_gt_r2", figure="fig6", statement=_S6_UP, kind="greater",
        summary="r = 6 > r = 2", metric="easy_success", a="crl_4c_pd5_r6", b="crl_4c_pd5_r2")
    add(id="fig6_r12_gt_r6", figure="fig6", statement=_S6_UP, kind="greater",
        summary="r = 12 > r = 6", metric="easy_success", a="crl_4c_pd5_r12", b="crl_4c_pd5_r6")
    add(id="fig6_r12_gt_r2", figure="fig6", statement=_S6_UP, kind="greater",
        summary="r = 12 > r = 2", metric="easy_success", a="crl_4c_pd5_r12", b="crl_4c_pd5_r2")
    add(id="fig6_r48_not_gt_r12", figure="fig6", statement=_S6_SAT, kind="not_greater",
        summary="r = 48 not > r = 12", metric="easy_success", a="crl_4c_pd5_r48", b="crl_4c_pd5_r12")

    # Figure 7: StableCRL ablations, easy success.
    add(id="fig7_r12_gt_entropy", figure="fig7", statement=_S7_ALONE, kind="greater",
        summary="r = 12 alone > entropy 0.01 alone", metric="easy_success",
        a="crl_4c_pd5_r12", b="crl_4c_pd5_ent001")
    add(id="fig7_both_gt_r12", figure="fig7", statement=_S7_ALONE, kind="greater",
        summary="both > r = 12 alone", metric="easy_success", a="stablecrl_4c_pd5", b="crl_4c_pd5_r12")
    add(id="fig7_both_gt_entropy", figure="fig7", statement=_S7_BOTH, kind="greater",
        summary="both > entropy 0.01 alone", metric="easy_success",
        a="stablecrl_4c_pd5", b="crl_4c_pd5_ent001")

    # Figure 1: StableCRL against CRL and PPO, success.
    for n in (3, 4, 5):
        add(id=f"fig1_stablecrl_gt_crl_{n}c_pd5", figure="fig1", statement=_S1_CRL, kind="greater",
            summary=f"StableCRL > CRL, {n} cubes PD-5", a=f"stablecrl_{n}c_pd5", b=f"crl_{n}c_pd5")
    for n in (3, 4):
        add(id=f"fig1_stablecrl_gt_ppo_{n}c_pd5", figure="fig1", statement=_S1_PPO, kind="greater",
            summary=f"StableCRL > PPO, {n} cubes PD-5", a=f"stablecrl_{n}c_pd5", b=f"ppo_{n}c_pd5")
    add(id="fig1_stablecrl_comparable_ppo_5c_pd5", figure="fig1", statement=_S1_PPO,
        kind="comparable", summary="StableCRL ~ PPO, 5 cubes PD-5", a="stablecrl_5c_pd5", b="ppo_5c_pd5")
    add(id="fig1_stablecrl_progress_4c_raw", figure="fig1", statement=_S1_LONG, kind="progress",
        summary="StableCRL success > 0, 4 cubes raw", a="stablecrl_4c_raw")
    for n in (3, 4, 5):
        for tag in ("pd5", "raw"):
            add(id=f"fig1_crl_none_{n}c_{tag}", figure="fig1", statement=_S1_HARD, kind="none",
                summary=f"CRL no success, {n} cubes {_TASK[tag]}", a=f"crl_{n}c_{tag}")
    for n in (4, 5):
        add(id=f"fig1_ppo_none_{n}c_raw", figure="fig1",
            statement=_S1_LONG if n == 4 else _S1_HARD, kind="none",
            summary=f"PPO no success, {n} cubes raw", a=f"ppo_{n}c_raw")

    # Figure 8: StableCRL-Scaled, success.
    add(id="fig8_scaled_progress_5c_raw", figure="fig8", statement=_S8_ONLY, kind="progress",
        summary="StableCRL-Scaled success > 0, 5 cubes raw", a="stablecrl_scaled_5c_raw")
    for exp, name in (("stablecrl_5c_raw", "StableCRL"), ("ppo_5c_raw", "PPO"), ("crl_5c_raw", "CRL")):
        add(id=f"fig8_{exp.split('_')[0]}_none_5c_raw", figure="fig8", statement=_S8_ONLY,
            kind="none", summary=f"{name} no success, 5 cubes raw", a=exp)
    add(id="fig8_scaled_gt_stablecrl_6c_pd5", figure="fig8", statement=_S8_ONLY, kind="greater",
        summary="StableCRL-Scaled > StableCRL, 6 cubes PD-5",
        a="stablecrl_scaled_6c_pd5", b="stablecrl_6c_pd5")
    for task, label in (("4c_pd5", "4 cubes PD-5"), ("4c_raw", "4 cubes raw"), ("5c_pd5", "5 cubes PD-5")):
        add(id=f"fig8_scaled_lt_stablecrl_{task}", figure="fig8", statement=_S8_WORSE, kind="less",
            summary=f"StableCRL-Scaled < StableCRL, {label}",
            a=f"stablecrl_scaled_{task}", b=f"stablecrl_{task}")

    # Figure 2: throughput, GPU-native against host-stepped.
    add(id="fig2_ppo_3c_speedup", figure="fig2", statement=_S2_PPO, kind="speedup",
        summary="PPO 3 cubes: mjx >= 8x host", agent="ppo", num_cubes=3)
    add(id="fig2_crl_8c_speedup", figure="fig2", statement=_S2_CRL, kind="speedup",
        summary="CRL 8 cubes: mjx >= 8x host", agent="crl", num_cubes=8)
    return out


CLAIMS: list[Claim] = _claims()
assert len({c.id for c in CLAIMS}) == len(CLAIMS), "claim ids must be unique"


# -- judging -----------------------------------------------------------------------------


def scale_problem(scale: Scale) -> str:
    """Why a scale cannot show the paper's claims ("" when it can).

    A scale that shrinks the networks or shortens the episodes trains a different
    problem: its runs prove the pipeline, not the science.
    """
    shrunk = []
    if scale.max_width is not None or scale.max_depth is not None:
        shrunk.append(f"networks capped at {scale.max_depth} x {scale.max_width}")
    if scale.episode_steps is not None:
        shrunk.append(f"episodes cut to {scale.episode_steps} raw steps")
    if not shrunk:
        return ""
    return (f"scale {scale.name!r} cannot show the paper's claims ({', '.join(shrunk)}, "
            f"{scale.env_steps:,} steps; {scale.doc})")


def judge(claim: Claim, results: Results, bench: Path | None = None) -> Verdict:
    """The verdict of one claim on the results of one scale."""
    scale = results.scale
    problem = scale_problem(scale)
    if problem:
        return Verdict(claim, "INCONCLUSIVE", problem, scale.name, compared=_plain(claim))
    if claim.kind == "speedup":
        return _judge_speedup(claim, results, bench)
    return _judge_seeds(claim, results)


def _judge_seeds(claim: Claim, results: Results) -> Verdict:
    rule, scale = results.rule, results.scale
    arms, problems = {}, []
    for exp in claim.experiments:
        found = results.arm(exp, claim.metric, claim.figure)
        arms[exp] = found.arm
        if found.arm is None:
            problems.append(found.problem or f"no results for {exp}")
    a = arms.get(claim.a)
    b = arms.get(claim.b) if claim.b else None
    if problems:
        return Verdict(claim, "INCONCLUSIVE", "missing runs or seeds: " + "; ".join(problems),
                       scale.name, a, b, compared=_plain(claim))

    other = b if b is not None else claim.constant
    test = welch(a, other)
    other_text = b.describe() if b is not None else _fmt(claim.constant)
    notes = [n for n in (_fewer_seeds_note(x, scale) for x in (a, b) if x is not None) if n]

    kind = claim.kind
    if kind in ("greater", "progress"):
        p, ok = test.p_greater, test.p_greater < rule.alpha
    elif kind in ("less", "under"):
        p, ok = test.p_less, test.p_less < rule.alpha
    elif kind in ("not_greater", "none"):
        p, ok = test.p_greater, not test.p_greater < rule.alpha
    else:  # comparable: neither direction is significant
        p = min(test.p_greater, test.p_less)
        ok = not p < rule.alpha
    compared = f"{a.describe()} {_SIGN[kind]} {other_text}"

    if kind in ("greater", "progress", "less", "under"):
        direction = test.diff > 0 if kind in ("greater", "progress") else test.diff < 0
        if ok:
            reason = f"one-sided Welch p = {p:.3g} < {rule.alpha}"
        elif not direction:
            reason = f"reversed or equal: difference {_fmt(test.diff)} (one-sided Welch p = {p:.3g})"
        else:
            reason = (f"in the claimed direction (difference {_fmt(test.diff)}) but not significant: "
                      f"one-sided Welch p = {p:.3g} >= {rule.alpha}")
    elif kind in ("not_greater", "none"):
        if ok:
            reason = (f"no significant improvement (one-sided Welch p = {p:.3g} >= {rule.alpha}); "
                      "absence of evidence, not proof of equality")
        else:
            reason = f"significantly better: difference {_fmt(test.diff)}, one-sided Welch p = {p:.3g}"
    else:
        if ok:
            reason = f"neither one-sided Welch test rejects (smaller p = {p:.3g} >= {rule.alpha})"
        else:
            reason = f"significantly different: difference {_fmt(test.diff)}, one-sided Welch p = {p:.3g}"
    if notes:
        reason += "; " + "; ".join(notes)
    return Verdict(claim, "PASS" if ok else "FAIL", reason, scale.name, a, b,
                   t=test.t, df=test.df, p_value=p, compared=compared)


_SIGN = {"greater": ">", "progress": ">", "less": "<", "under": "<", "not_greater": "not >",
         "none": "not >", "comparable": "~"}


def _plain(claim: Claim) -> str:
    """What a claim compares, without numbers (for rows that have none)."""
    if claim.kind == "speedup":
        return f"{claim.agent} {claim.num_cubes} cubes raw steps/s: mjx >= {RULE.min_speedup:g} x host"
    other = claim.b or _fmt(claim.constant)
    return f"{claim.a} {claim.metric} {_SIGN[claim.kind]} {other}"


def _fewer_seeds_note(arm: Arm, scale: Scale) -> str:
    if SCALES.get(scale.name) != scale:
        return ""  # a scale built by hand (tests) plans no seeds
    planned = len(seeds_for(arm.experiment, scale.name))
    if arm.n < planned:
        return f"{arm.experiment} has {arm.n} of its {planned} planned seeds"
    return ""


_BENCH_COLUMNS = {"device", "backend", "agent", "num_cubes", "control", "pd_steps", "raw_steps_per_s"}


def _judge_speedup(claim: Claim, results: Results, bench: Path | None) -> Verdict:
    rule, scale = results.rule, results.scale
    bench = Path(bench) if bench is not None else Path(results.results_dir) / "bench" / "sps.csv"

    def inconclusive(why: str) -> Verdict:
        return Verdict(claim, "INCONCLUSIVE", why, scale.name, compared=_plain(claim))

    if not bench.is_file():
        return inconclusive(f"no benchmark table at {bench}")
    try:
        table = pd.read_csv(bench)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError):
        return inconclusive(f"{bench} is unreadable")
    if not _BENCH_COLUMNS <= set(table.columns):
        return inconclusive(f"{bench} lacks columns {sorted(_BENCH_COLUMNS - set(table.columns))}")
    rows = table[(table["agent"] == claim.agent) & (table["num_cubes"] == claim.num_cubes)]
    if "status" in rows.columns:  # repro.bench records failures (out of memory) as rows
        rows = rows[rows["status"].fillna("ok").astype(str) == "ok"]
    rows = rows[pd.to_numeric(rows["raw_steps_per_s"], errors="coerce") > 0]
    if rows.empty:
        return inconclusive(f"no {claim.agent} training rows at {claim.num_cubes} cubes in {bench.name}")
    on_gpu = rows[~rows["device"].astype(str).str.lower().str.contains("cpu")]
    settings = []
    # Compare like with like: the same device, control and PD-n; the best batch of each.
    for (device, control, pd_steps), group in on_gpu.groupby(["device", "control", "pd_steps"], dropna=False):
        best = group.groupby("backend")["raw_steps_per_s"].max()
        if "mjx" in best and "host" in best:
            settings.append((device, control, pd_steps, float(best["mjx"]), float(best["host"])))
    if not settings:
        return inconclusive(
            f"{bench.name} has no GPU setting with both mjx and host rows for {claim.agent} "
            f"at {claim.num_cubes} cubes"
        )
    ratios = [(m / h, d, c, n, m, h) for d, c, n, m, h in settings]
    worst = min(ratios)
    ok = worst[0] >= rule.min_speedup
    compared = "; ".join(
        f"{_control(c, n)} on {d}: mjx {_fmt(m)} vs host {_fmt(h)} raw steps/s = {r:.1f}x"
        for r, d, c, n, m, h in ratios
    )
    reason = (f"smallest speedup {worst[0]:.1f}x {'>=' if ok else '<'} {rule.min_speedup:g}x "
              f"over {len(ratios)} setting(s)")
    return Verdict(claim, "PASS" if ok else "FAIL", reason, scale.name, ratio=worst[0], compared=compared)


def _control(control, pd_steps) -> str:
    if control == "pd":
        try:
            return f"PD-{int(pd_steps)}"
        except (TypeError, ValueError):
            return "PD"
    return str(control)


def judge_all(results_dir: str | Path, scale: str | Scale, rule: Rule = RULE,
              bench: Path | None = None, claims: list[Claim] | None = None) -> list[Verdict]:
    """Verdicts of every claim (or of `claims`) at one scale."""
    scale = get_scale(scale) if isinstance(scale, str) else scale
    results = Results(Path(results_dir), scale, rule)
    return [judge(c, results, bench) for c in (CLAIMS if claims is None else claims)]
