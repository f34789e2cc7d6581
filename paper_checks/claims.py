"""The paper's claims, one check each, quoted from the paper.

Every claim compares final performance (`paper_checks.stats`; docs/statistics.md states
the rule, the bounds, margins and controls) of experiments named in the registry
(`repro.experiments.FIGURES`), or, for Figure 2, the throughput ratio in
`results/bench/sps.csv`. Kinds, each a question "is the true value in (lo, hi)?":

- ``greater`` / ``less``: mean(a) - mean(b) above / below 0 (Welch).
- ``above`` / ``below``: mean(a) above / below ``bound`` (one-sample t).
- ``not_greater``: mean(a) - mean(b) below ``margin`` (one side of a TOST).
- ``comparable``: |mean(a) - mean(b)| below ``margin`` (TOST).
- ``magnitude``: mean(a) within a factor ``factor`` of ``target`` (both bounds inside).
- ``more_variable``: var(a) > var(b) (one-sided F-test).
- ``speedup``: Figure 2, GPU-native (mjx) over host-stepped raw steps per second of
  training, at least ``target / factor``.

Negative kinds (``below``, ``not_greater``, ``comparable``) are what an agent that learns
nothing would also show, so each names a positive `Control`: an arm of the same run set
that must itself be SUPPORTED as learning, else the claim is NOT SHOWN.

The sentences are quoted verbatim from the passages in `paper_quotes.json` (package data,
with their section); " [...] " marks text the paper breaks off (a figure in between).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Literal

import numpy as np
import pandas as pd

from repro import contracts
from repro.experiments import FIGURES, SCALES, Scale, get_scale, seeds_for

from . import stats
from .data import Results
from .stats import (CONTRADICTED, NOT_SHOWN, NOT_TESTABLE, OUTCOMES, RULE, SUPPORTED, Arm, Rule,
                    arm_estimate, decide, fmt, holm, variance_outcome, variance_ratio)

Kind = Literal["greater", "less", "above", "below", "not_greater", "comparable", "magnitude",
               "more_variable", "speedup"]
KINDS = ("greater", "less", "above", "below", "not_greater", "comparable", "magnitude",
         "more_variable", "speedup")
NEGATIVE_KINDS = ("below", "not_greater", "comparable")
VERDICTS = OUTCOMES
EARLY = "early-training"
PAPER_STEPS = SCALES["paper"].env_steps
"""The paper's training budget (2e8 steps): the denominator of every budget fraction."""

# -- the vendored quotes -----------------------------------------------------------------


@lru_cache(maxsize=1)
def passages() -> tuple[dict, ...]:
    """The paper's passages the claims quote: ({"section", "text"}, ...), verbatim."""
    raw = resources.files(__package__).joinpath("paper_quotes.json").read_text(encoding="utf-8")
    return tuple(json.loads(raw)["passages"])


def _squash(text: str) -> str:
    return "".join(text.split())


def section_of(statement: str) -> str:
    """The section of the passage holding the statement's first fragment ("" if none)."""
    first = _squash(statement.split("[...]")[0])
    for p in passages():
        if first in _squash(p["text"]):
            return p["section"]
    return ""


# -- claims ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Control:
    """A positive control: `experiment` must be SUPPORTED as learning on `metric`.

    Learning means a final mean significantly above `above`, or, when `above` is None,
    significantly above the arm's own first evaluation (before training).
    """

    experiment: str
    metric: str
    above: float | None
    why: str

    def describe(self) -> str:
        level = "its first evaluation" if self.above is None else fmt(self.above)
        return f"{self.experiment} {self.metric} > {level}"


@dataclass(frozen=True)
class Claim:
    """One claim of the paper as a decision."""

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
    bound: float | None = None
    """``above`` / ``below``: the level."""
    margin: float | None = None
    """``not_greater`` / ``comparable``: the equivalence margin."""
    relative: bool = False
    """The margin is a fraction of |mean(b)| rather than absolute."""
    target: float | None = None
    """``magnitude`` / ``speedup``: the paper's number."""
    factor: float | None = None
    """``magnitude`` / ``speedup``: the tolerance, a multiplicative factor."""
    why: str = ""
    """Why this bound, margin or tolerance."""
    control: Control | None = None
    agent: str = ""
    """Figure 2 only: the training agent whose throughput is compared."""
    num_cubes: int = 0
    """Figure 2 only."""

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"{self.id}: unknown kind {self.kind!r}; allowed: {KINDS}")
        if self.kind == "speedup":
            if not (self.agent and self.num_cubes and self.target and self.factor):
                raise ValueError(f"{self.id}: a speedup names an agent, a cube count, target and factor")
            return
        exps = FIGURES.get(self.figure, [])
        if self.a not in exps:
            raise ValueError(f"{self.id}: {self.a!r} is not an experiment of {self.figure}")
        two = ("greater", "less", "not_greater", "comparable", "more_variable")
        if self.kind in two and self.b not in exps:
            raise ValueError(f"{self.id}: {self.b!r} is not an experiment of {self.figure}")
        needs = {"above": "bound", "below": "bound", "not_greater": "margin", "comparable": "margin",
                 "magnitude": "target"}
        if self.kind in needs and getattr(self, needs[self.kind]) is None:
            raise ValueError(f"{self.id}: a {self.kind!r} claim needs a {needs[self.kind]}")
        if self.kind == "magnitude" and not (self.factor and self.factor > 1):
            raise ValueError(f"{self.id}: a magnitude claim needs a factor > 1")
        if (self.kind in NEGATIVE_KINDS) != (self.control is not None):
            raise ValueError(f"{self.id}: negative kinds {NEGATIVE_KINDS}, and only they, name a control")
        if (self.bound is not None or self.margin is not None or self.factor) and not self.why:
            raise ValueError(f"{self.id}: a bound, margin or tolerance states why")

    @property
    def experiments(self) -> tuple[str, ...]:
        return tuple(e for e in (self.a, self.b) if e)

    @property
    def negative(self) -> bool:
        return self.kind in NEGATIVE_KINDS

    @property
    def final(self) -> bool:
        """About final performance (so judged below the paper's budget: early-training)."""
        return self.kind != "speedup"

    @property
    def section(self) -> str:
        return section_of(self.statement)

    def limit(self) -> str:
        """The bound, margin or tolerance the claim is judged against, in words."""
        k = self.kind
        if k in ("greater", "less"):
            return f"a - b {'>' if k == 'greater' else '<'} 0"
        if k in ("above", "below"):
            return f"a {'>' if k == 'above' else '<'} {self.bound:g}"
        if k in ("not_greater", "comparable"):
            m = f"{self.margin:g} x |b|" if self.relative else f"{self.margin:g}"
            return f"a - b < {m}" if k == "not_greater" else f"|a - b| < {m}"
        if k == "magnitude":
            return (f"a in ({self.target / self.factor:.3g}, {self.target * self.factor:.3g}): "
                    f"~{self.target:g} within x{self.factor:.3g}")
        if k == "more_variable":
            return "var(a) / var(b) > 1"
        return f"mjx / host >= {self.target / self.factor:g} (~{self.target:g} within x{self.factor:g})"


@dataclass
class Verdict:
    """The outcome of one claim: a row of claims.csv."""

    claim: Claim
    verdict: str
    reason: str
    scale: Scale
    a: Arm | None = None
    b: Arm | None = None
    estimate: float = math.nan
    low: float = math.nan
    high: float = math.nan
    p_value: float = math.nan
    p_holm: float = math.nan
    mde: float = math.nan
    control_verdict: str = ""
    compared: str = ""

    def __post_init__(self):
        if self.verdict not in OUTCOMES:
            raise ValueError(f"unknown verdict {self.verdict!r}; allowed: {OUTCOMES}")

    @property
    def n_seeds(self) -> int | None:
        arms = [x for x in (self.a, self.b) if x is not None]
        return min(x.n for x in arms) if arms else None

    @property
    def seeds_planned(self) -> int | None:
        if not self.claim.final or SCALES.get(self.scale.name) != self.scale:
            return None  # Figure 2 has no seeds; a scale built by hand (tests) plans none
        return min(len(seeds_for(e, self.scale.name)) for e in self.claim.experiments)

    def seeds_text(self) -> str:
        """Seeds used of those planned, per arm: "10 of 10, 3 of 3" ("" without arms)."""
        registered = SCALES.get(self.scale.name) == self.scale
        parts = []
        for arm in (self.a, self.b):
            if arm is not None:
                planned = len(seeds_for(arm.experiment, self.scale.name)) if registered else None
                parts.append(f"{arm.n} of {planned}" if planned else str(arm.n))
        return ", ".join(parts)

    @property
    def budget_fraction(self) -> float:
        return self.scale.env_steps / PAPER_STEPS

    @property
    def label(self) -> str:
        return EARLY if self.claim.final and self.budget_fraction < 1.0 else ""

    @property
    def source(self) -> str:
        if self.claim.kind == "speedup":
            return "bench/sps.csv" if not math.isnan(self.estimate) else ""
        return ", ".join(sorted({x.source for x in (self.a, self.b) if x is not None}))

    def row(self, rule: Rule = RULE) -> dict:
        c = self.claim
        speed = c.kind == "speedup"
        return {
            "claim": c.id,
            "figure": c.figure,
            "kind": c.kind,
            "summary": c.summary,
            "verdict": self.verdict,
            "label": self.label,
            "budget_fraction": self.budget_fraction,
            "n_seeds": self.n_seeds,
            "seeds_planned": self.seeds_planned,
            "compared": self.compared,
            "limit": c.limit(),
            "limit_why": c.why,
            "metric": "raw_steps_per_s" if speed else c.metric,
            "a": c.a or f"{c.agent} mjx",
            "a_mean": self.a.mean if self.a else None,
            "a_std": self.a.std if self.a else None,
            "a_n": self.a.n if self.a else None,
            "b": c.b or (f"{c.agent} host" if speed else ""),
            "b_mean": self.b.mean if self.b else None,
            "b_std": self.b.std if self.b else None,
            "b_n": self.b.n if self.b else None,
            "estimate": self.estimate,
            "ci_low": self.low,
            "ci_high": self.high,
            "mde": self.mde,
            "p_value": self.p_value,
            "p_holm": self.p_holm,
            "alpha": None if speed else rule.alpha,
            "control": c.control.describe() if c.control else "",
            "control_verdict": self.control_verdict,
            "scale": self.scale.name,
            "source": self.source,
            "section": c.section,
            "statement": c.statement,
            "reason": self.reason,
        }


# -- the statements ----------------------------------------------------------------------

_S3_PD1 = ("Switching from raw actions to the PD-1 action space improves attained reward for both "
           "PPO and CRL, suggesting that simply reformatting the action space is helpful.")
_S3_PD5 = ("Similarly, reducing the effective horizon by changing the controller from PD-1 to PD-5 "
           "results in a significant increase in success rate for both PPO and CRL.")
_S4_RATIO = ("Re-parameterizing the action space reduces the final distance ratio from $\\sim 150$ "
             "to $\\sim 9$, and decreasing the effective horizon reduces it to $\\sim 2$.")
_S4_SHORTCUT = _S4_RATIO + " We observe a similar decrease in shortcut accuracy."
_S4_NEARLY = ("In the long-horizon setting, the critic overfits to a trivial classification problem, "
              "as indicated by an extremely large distance ratio and nearly 100% shortcut accuracy "
              "(Figure 4).")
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
_S1_CRL = ("Short horizon and long horizon refers to PD-5 and the raw action space, respectively. "
           "StableCRL is significantly stronger than CRL and solves long-horizon tasks without "
           "explicit horizon reduction techniques.")
_S1_PPO = ("StableCRL achieves much higher success rates than PPO on 3-block stacking, higher "
           "success on 4-block stacking, and comparable success on the 5-block stacking tasks in "
           "the short-horizon setting.")
_S1_NEAR = ("The default CRL algorithm, by contrast, has success rates near zero for the "
            "short-horizon 4- and 5-block tasks (see Figure 1).")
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

# -- bounds, margins and tolerances, each with its reason (docs/statistics.md repeats them) --

NO_PROGRESS = 0.02
_WHY_NONE = ("'no progress' / 'no success' / 'cannot solve' / 'near zero' read as success below "
             "0.02, about 2 episodes in 100 (one success in a 128-episode evaluation is 0.008); the "
             "same level defines 'progress', so no arm can be both")
_WHY_PROGRESS = "'non-zero progress' / 'can solve' read as success above the 'no progress' level 0.02"
_WHY_UNDER = "the paper's own number: 'under 20%' is an upper bound of 0.2 on the final rate"
_WHY_NEARLY = "'nearly 100%' read as above 0.9 (nine rows in ten solved by the Euclidean shortcut)"
_WHY_MAG = ("'~' read as the order of magnitude: within a factor sqrt(10) ~ 3.16 (half a decade) "
            "of the paper's value, so ~150, ~9 and ~2 stay distinguishable")
_WHY_REWARD = ("'does not improve reward': a gain below 10% of the baseline's reward counts as "
               "none (the paper gives no number; the reward's scale is the baseline's own)")
_WHY_RATE = ("'little improvement' / 'comparable' / 'not particularly effective' on a success "
             "rate: a difference below 0.1 (ten points; the paper gives no number, and half of "
             "its own 20% landmark is the largest gap this reading calls small)")
_WHY_SPEED = ("'~' read as at least half the paper's ratio (factor 2): our GPU and host-stepped "
              "baseline are not the paper's RTX 3090 and BuilderBench; a larger ratio also supports "
              "'faster' (the PPO sentence says 'up to')")
MAGNITUDE_FACTOR = math.sqrt(10.0)

_C_PD5_CRL = Control("stablecrl_3c_pd5", "success", NO_PROGRESS,
                     "the same CRL code on the easiest PD-5 task must succeed, else a broken CRL passes")
_C_RAW_CRL = Control("stablecrl_4c_raw", "success", NO_PROGRESS,
                     "the same CRL code on raw actions must succeed (the paper's StableCRL 4-cube raw)")
_C_RAW_PPO = Control("ppo_3c_raw", "success", NO_PROGRESS,
                     "PPO on raw actions must succeed on the easier 3-cube task ('>= 4 blocks' implies 3 can)")
_C_R12 = Control("crl_4c_pd5_r12", "easy_success", 0.2,
                 "an arm of the same sweep must exceed 20%, else 'under 20%' holds for a broken agent")


def _learns(exp: str, metric: str) -> Control:
    if metric == "reward":
        return Control(exp, metric, None, "the arm itself must learn (reward above its untrained start)")
    return Control(exp, metric, NO_PROGRESS, "the arm itself must learn (above the 'no progress' level)")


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

    # Figure 4: the critic's diagnostics fall with horizon reduction, and their magnitudes.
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
    for tag, target in (("raw", 150.0), ("pd1", 9.0), ("pd5", 2.0)):
        add(id=f"fig4_distance_ratio_{tag}_about_{target:g}", figure="fig4", statement=_S4_RATIO,
            kind="magnitude", summary=f"CRL distance ratio {tag} ~ {target:g}", metric="distance_ratio",
            a=f"crl_4c_{tag}", target=target, factor=MAGNITUDE_FACTOR, why=_WHY_MAG)
    add(id="fig4_shortcut_raw_nearly_1", figure="fig4", statement=_S4_NEARLY, kind="above",
        summary="CRL shortcut accuracy raw > 0.9", metric="shortcut_accuracy", a="crl_4c_raw",
        bound=0.9, why=_WHY_NEARLY)

    # Figure 5: naive scaling of CRL does not improve reward.
    for exp, label, statement in (("crl_4c_pd5_res16x256", "16 x 256", _S5_DEEP),
                                  ("crl_4c_pd5_res32x1024", "32 x 1024", _S5_WIDE)):
        add(id=f"fig5_{exp.split('_')[-1]}_not_gt_4x1024", figure="fig5", statement=statement,
            kind="not_greater", summary=f"CRL {label} reward not > 4 x 1024", metric="reward",
            a=exp, b="crl_4c_pd5", margin=0.1, relative=True, why=_WHY_REWARD,
            control=_learns(exp, "reward"))

    # Figure 6: repetition factor r, easy success.
    for exp, r in (("crl_4c_pd5", 1), ("crl_4c_pd5_r2", 2)):
        add(id=f"fig6_r{r}_under_20pct", figure="fig6", statement=_S6_LOW, kind="below",
            summary=f"r = {r} final easy success < 0.2", metric="easy_success", a=exp,
            bound=0.2, why=_WHY_UNDER, control=_C_R12)
    for hi, lo in ((6, 2), (12, 6), (12, 2)):
        add(id=f"fig6_r{hi}_gt_r{lo}", figure="fig6", statement=_S6_UP, kind="greater",
            summary=f"r = {hi} > r = {lo}", metric="easy_success",
            a=f"crl_4c_pd5_r{hi}", b=f"crl_4c_pd5_r{lo}")
    add(id="fig6_r48_not_gt_r12", figure="fig6", statement=_S6_SAT, kind="not_greater",
        summary="r = 48 not > r = 12", metric="easy_success", a="crl_4c_pd5_r48", b="crl_4c_pd5_r12",
        margin=0.1, why=_WHY_RATE, control=_learns("crl_4c_pd5_r48", "easy_success"))

    # Figure 7: StableCRL ablations, easy success.
    add(id="fig7_r12_gt_entropy", figure="fig7", statement=_S7_ALONE, kind="greater",
        summary="r = 12 alone > entropy 0.01 alone", metric="easy_success",
        a="crl_4c_pd5_r12", b="crl_4c_pd5_ent001")
    add(id="fig7_both_gt_r12", figure="fig7", statement=_S7_ALONE, kind="greater",
        summary="both > r = 12 alone", metric="easy_success", a="stablecrl_4c_pd5", b="crl_4c_pd5_r12")
    add(id="fig7_both_gt_entropy", figure="fig7", statement=_S7_BOTH, kind="greater",
        summary="both > entropy 0.01 alone", metric="easy_success",
        a="stablecrl_4c_pd5", b="crl_4c_pd5_ent001")
    add(id="fig7_entropy_not_gt_crl", figure="fig7", statement=_S7_BOTH, kind="not_greater",
        summary="entropy 0.01 alone not > CRL", metric="easy_success",
        a="crl_4c_pd5_ent001", b="crl_4c_pd5", margin=0.1, why=_WHY_RATE,
        control=_learns("crl_4c_pd5_ent001", "easy_success"))

    # Figure 1: StableCRL against CRL and PPO, success.
    # Long horizon (raw) at 3 and 4 cubes only: at 5 cubes raw the paper's own Figure 8
    # sentence says StableCRL makes no progress (only StableCRL-Scaled does).
    for n, tag in ((3, "pd5"), (4, "pd5"), (5, "pd5"), (3, "raw"), (4, "raw")):
        add(id=f"fig1_stablecrl_gt_crl_{n}c_{tag}", figure="fig1", statement=_S1_CRL,
            kind="greater", summary=f"StableCRL > CRL, {n} cubes {_TASK[tag]}",
            a=f"stablecrl_{n}c_{tag}", b=f"crl_{n}c_{tag}")
    for n in (3, 4):
        add(id=f"fig1_stablecrl_gt_ppo_{n}c_pd5", figure="fig1", statement=_S1_PPO, kind="greater",
            summary=f"StableCRL > PPO, {n} cubes PD-5", a=f"stablecrl_{n}c_pd5", b=f"ppo_{n}c_pd5")
    add(id="fig1_stablecrl_comparable_ppo_5c_pd5", figure="fig1", statement=_S1_PPO,
        kind="comparable", summary="StableCRL ~ PPO, 5 cubes PD-5", a="stablecrl_5c_pd5",
        b="ppo_5c_pd5", margin=0.1, why=_WHY_RATE, control=_learns("stablecrl_5c_pd5", "success"))
    add(id="fig1_stablecrl_progress_4c_raw", figure="fig1", statement=_S1_LONG, kind="above",
        summary="StableCRL success > 0.02, 4 cubes raw", a="stablecrl_4c_raw",
        bound=NO_PROGRESS, why=_WHY_PROGRESS)
    for n in (3, 4, 5):
        for tag in ("pd5", "raw"):
            add(id=f"fig1_crl_none_{n}c_{tag}", figure="fig1",
                statement=_S1_NEAR if (tag == "pd5" and n > 3) else _S1_HARD, kind="below",
                summary=f"CRL success < 0.02, {n} cubes {_TASK[tag]}", a=f"crl_{n}c_{tag}",
                bound=NO_PROGRESS, why=_WHY_NONE, control=_C_PD5_CRL if tag == "pd5" else _C_RAW_CRL)
    for n in (4, 5):
        add(id=f"fig1_ppo_none_{n}c_raw", figure="fig1",
            statement=_S1_LONG if n == 4 else _S1_HARD, kind="below",
            summary=f"PPO success < 0.02, {n} cubes raw", a=f"ppo_{n}c_raw",
            bound=NO_PROGRESS, why=_WHY_NONE, control=_C_RAW_PPO)

    # Figure 8: StableCRL-Scaled, success.
    add(id="fig8_scaled_progress_5c_raw", figure="fig8", statement=_S8_ONLY, kind="above",
        summary="StableCRL-Scaled success > 0.02, 5 cubes raw", a="stablecrl_scaled_5c_raw",
        bound=NO_PROGRESS, why=_WHY_PROGRESS)
    for exp, name, control in (("stablecrl_5c_raw", "StableCRL", _C_RAW_CRL),
                               ("ppo_5c_raw", "PPO", _C_RAW_PPO), ("crl_5c_raw", "CRL", _C_RAW_CRL)):
        add(id=f"fig8_{exp.split('_')[0]}_none_5c_raw", figure="fig8", statement=_S8_ONLY,
            kind="below", summary=f"{name} success < 0.02, 5 cubes raw", a=exp,
            bound=NO_PROGRESS, why=_WHY_NONE, control=control)
    add(id="fig8_scaled_gt_stablecrl_6c_pd5", figure="fig8", statement=_S8_ONLY, kind="greater",
        summary="StableCRL-Scaled > StableCRL, 6 cubes PD-5",
        a="stablecrl_scaled_6c_pd5", b="stablecrl_6c_pd5")
    for task, label in (("4c_pd5", "4 cubes PD-5"), ("4c_raw", "4 cubes raw"), ("5c_pd5", "5 cubes PD-5")):
        add(id=f"fig8_scaled_lt_stablecrl_{task}", figure="fig8", statement=_S8_WORSE, kind="less",
            summary=f"StableCRL-Scaled < StableCRL, {label}",
            a=f"stablecrl_scaled_{task}", b=f"stablecrl_{task}")
        add(id=f"fig8_scaled_more_variable_{task}", figure="fig8", statement=_S8_WORSE,
            kind="more_variable", summary=f"StableCRL-Scaled variance > StableCRL, {label}",
            a=f"stablecrl_scaled_{task}", b=f"stablecrl_{task}")

    # Figure 2: throughput, GPU-native against host-stepped.
    add(id="fig2_ppo_3c_speedup", figure="fig2", statement=_S2_PPO, kind="speedup",
        summary="PPO 3 cubes: mjx ~16x host", agent="ppo", num_cubes=3, target=16.0, factor=2.0,
        why=_WHY_SPEED)
    add(id="fig2_crl_8c_speedup", figure="fig2", statement=_S2_CRL, kind="speedup",
        summary="CRL 8 cubes: mjx ~8.7x host", agent="crl", num_cubes=8, target=8.7, factor=2.0,
        why=_WHY_SPEED)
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


@dataclass
class _Judge:
    results: Results
    bench: Path | None = None
    controls: dict = field(default_factory=dict)

    @property
    def rule(self) -> Rule:
        return self.results.rule

    def control(self, c: Control) -> tuple[str, str]:
        """(outcome, reason) of a positive control, judged once per run set."""
        if c not in self.controls:
            self.controls[c] = self._control(c)
        return self.controls[c]

    def _control(self, c: Control) -> tuple[str, str]:
        final = self.results.arm(c.experiment, c.metric)
        if final.arm is None:
            return NOT_TESTABLE, final.problem
        if c.above is None:
            start = self.results.arm(c.experiment, c.metric, at="start")
            if start.arm is None:
                return NOT_TESTABLE, start.problem
            d = decide(arm_estimate(final.arm, start.arm), lo=0.0, rule=self.rule)
            what = f"{final.arm.describe()} vs start {fmt(start.arm.mean)}"
        else:
            d = decide(arm_estimate(final.arm), lo=c.above, rule=self.rule)
            what = final.arm.describe()
        return d.outcome, f"{what}: {d.outcome} (lower bound {fmt(d.low)})"


def judge(claim: Claim, results: Results, bench: Path | None = None, _j: _Judge | None = None) -> Verdict:
    """The verdict of one claim on the results of one scale."""
    j = _j or _Judge(results, bench)
    problem = scale_problem(results.scale)
    if problem:
        return Verdict(claim, NOT_TESTABLE, problem, results.scale, compared=_plain(claim))
    if claim.kind == "speedup":
        return _judge_speedup(claim, j)
    return _judge_seeds(claim, j)


def _judge_seeds(claim: Claim, j: _Judge) -> Verdict:
    rule, scale = j.rule, j.results.scale
    arms, problems, lookup_notes = {}, [], []
    for exp in claim.experiments:
        found = j.results.arm(exp, claim.metric, claim.figure)
        arms[exp] = found.arm
        if found.arm is None:
            problems.append(found.problem or f"no results for {exp}")
        elif found.note:
            lookup_notes.append(found.note)
    a = arms.get(claim.a)
    b = arms.get(claim.b) if claim.b else None
    if problems:
        return Verdict(claim, NOT_TESTABLE, "missing or unfinished runs: " + "; ".join(problems),
                       scale, a, b, compared=_plain(claim))
    notes = [n for n in (_fewer_seeds_note(x, scale) for x in (a, b) if x is not None) if n] + lookup_notes
    k = claim.kind

    if k == "more_variable":
        v = variance_ratio(a.std, a.n, b.std, b.n, rule)
        outcome = variance_outcome(v, rule)
        p = v.p_greater
        compared = f"sd {a.describe()} vs {b.describe()}: variance ratio {fmt(v.ratio)}"
        reason = {SUPPORTED: f"F-test p = {p:.3g} < {rule.alpha}",
                  CONTRADICTED: f"significantly less variable: F-test p = {v.p_less:.3g}",
                  NOT_SHOWN: (f"F-test p = {p:.3g}; a variance ratio of {fmt(v.mde)} would be "
                              f"detected with power {rule.power:g} at n = {a.n}, {b.n}")}[outcome]
        return _done(claim, outcome, reason, notes, scale, a, b, v.ratio, math.nan, math.nan, p, v.mde,
                     compared)

    est = arm_estimate(a, b if k in ("greater", "less", "not_greater", "comparable") else None)
    lo, hi, what = _interval(claim, a, b)
    d = decide(est, lo, hi, rule)
    compared = f"{a.describe()}" + (f" vs {b.describe()}" if b is not None and k != "magnitude" else "")
    compared += f"; {what} = {fmt(est.est)} [{fmt(d.low)}, {fmt(d.high)}]"
    limit = claim.limit()
    if k in ("not_greater", "comparable") and claim.relative:
        limit += f" = {fmt(hi)}"
    if d.outcome == SUPPORTED:
        reason = f"{(1 - rule.alpha):.0%} bound(s) inside {limit} (p = {d.p:.3g})"
    elif d.outcome == CONTRADICTED:
        reason = f"the opposite shown: {(1 - rule.alpha):.0%} bound(s) outside {limit}"
    else:
        reason = (f"neither shown: bounds [{fmt(d.low)}, {fmt(d.high)}] straddle {limit} "
                  f"(p = {d.p:.3g}); detectable with power {rule.power:g} at {_n(a, b)}: "
                  f"{fmt(d.mde)} from the limit")
        if claim.kind in ("not_greater", "comparable") and np.isfinite(hi) and d.mde > hi:
            reason += f", wider than the margin {fmt(hi)}: too few seeds for this margin"
    control_verdict = ""
    if claim.negative and d.outcome == SUPPORTED:
        control_verdict, why = j.control(claim.control)
        if control_verdict != SUPPORTED:
            d_outcome = NOT_SHOWN
            reason = (f"no positive control: a broken agent would pass ({claim.control.describe()}: "
                      f"{why}); the claim's own test alone: {reason}")
            return _done(claim, d_outcome, reason, notes, scale, a, b, est.est, d.low, d.high, d.p,
                         d.mde, compared, control_verdict)
    elif claim.negative:
        control_verdict = j.control(claim.control)[0]
    return _done(claim, d.outcome, reason, notes, scale, a, b, est.est, d.low, d.high, d.p, d.mde,
                 compared, control_verdict)


def _interval(claim: Claim, a: Arm, b: Arm | None) -> tuple[float, float, str]:
    """(lo, hi, name of the estimate) of the claim's question."""
    k, inf = claim.kind, math.inf
    if k == "greater":
        return 0.0, inf, "a - b"
    if k == "less":
        return -inf, 0.0, "a - b"
    if k == "above":
        return claim.bound, inf, "mean"
    if k == "below":
        return -inf, claim.bound, "mean"
    if k == "magnitude":
        return claim.target / claim.factor, claim.target * claim.factor, "mean"
    margin = claim.margin * abs(b.mean) if claim.relative else claim.margin
    if k == "not_greater":
        return -inf, margin, "a - b"
    return -margin, margin, "a - b"  # comparable


def _done(claim, outcome, reason, notes, scale, a, b, estimate, low, high, p, mde, compared,
          control_verdict="") -> Verdict:
    if outcome == NOT_SHOWN and scale.env_steps < PAPER_STEPS:
        notes = [*notes, f"judged at {100 * scale.env_steps / PAPER_STEPS:.3g}% of the paper's steps"]
    if notes:
        reason += "; " + "; ".join(notes)
    return Verdict(claim, outcome, reason, scale, a, b, estimate=float(estimate), low=float(low),
                   high=float(high), p_value=float(p), mde=float(mde),
                   control_verdict=control_verdict, compared=compared)


def _n(a: Arm, b: Arm | None) -> str:
    return f"n = {a.n}" + (f", {b.n}" if b is not None else "")


def _plain(claim: Claim) -> str:
    """What a claim compares, without numbers (for rows that have none)."""
    if claim.kind == "speedup":
        return f"{claim.agent} {claim.num_cubes} cubes raw steps/s: {claim.limit()}"
    names = f"a = {claim.a}" + (f", b = {claim.b}" if claim.b else "")
    return f"{claim.metric}: {claim.limit()} ({names})"


def _fewer_seeds_note(arm: Arm, scale: Scale) -> str:
    if SCALES.get(scale.name) != scale:
        return ""  # a scale built by hand (tests) plans no seeds
    planned = len(seeds_for(arm.experiment, scale.name))
    if arm.n < planned:
        return f"{arm.experiment} has {arm.n} of its {planned} planned seeds"
    return ""


_BENCH_COLUMNS = set(contracts.FIGURE2_COLUMNS)


def _judge_speedup(claim: Claim, j: _Judge) -> Verdict:
    results, scale = j.results, j.results.scale
    bench = Path(j.bench) if j.bench is not None else Path(contracts.bench_csv(results.results_dir))

    def untestable(why: str) -> Verdict:
        return Verdict(claim, NOT_TESTABLE, why, scale, compared=_plain(claim))

    if not bench.is_file():
        return untestable(f"no benchmark table at {bench}")
    try:
        table = pd.read_csv(bench)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError):
        return untestable(f"{bench} is unreadable")
    if not _BENCH_COLUMNS <= set(table.columns):
        return untestable(f"{bench} lacks columns {sorted(_BENCH_COLUMNS - set(table.columns))}")
    rows = table[(table["agent"] == claim.agent) & (table["num_cubes"] == claim.num_cubes)]
    if "status" in rows.columns:  # repro.bench records failures (out of memory) as rows
        rows = rows[rows["status"].fillna("ok").astype(str) == "ok"]
    rows = rows[pd.to_numeric(rows["raw_steps_per_s"], errors="coerce") > 0]
    if rows.empty:
        return untestable(f"no {claim.agent} training rows at {claim.num_cubes} cubes in {bench.name}")
    on_gpu = rows[~rows["device"].astype(str).str.lower().str.contains("cpu")]
    settings = []
    # Compare like with like: the same device, control and PD-n; the best batch of each.
    for (device, control, pd_steps), group in on_gpu.groupby(["device", "control", "pd_steps"], dropna=False):
        best = group.groupby("backend")["raw_steps_per_s"].max()
        if "mjx" in best and "host" in best:
            settings.append((device, control, pd_steps, float(best["mjx"]), float(best["host"])))
    if not settings:
        return untestable(f"{bench.name} has no GPU setting with both mjx and host rows for "
                          f"{claim.agent} at {claim.num_cubes} cubes")
    ratios = [(m / h, d, c, n, m, h) for d, c, n, m, h in settings]
    best = max(ratios)
    floor = claim.target / claim.factor
    ok = best[0] >= floor
    compared = "; ".join(
        f"{_control(c, n)} on {d}: mjx {fmt(m)} vs host {fmt(h)} raw steps/s = {r:.1f}x"
        for r, d, c, n, m, h in ratios
    )
    reason = (f"best speedup {best[0]:.1f}x {'>=' if ok else '<'} {floor:g}x "
              f"(paper ~{claim.target:g}x within x{claim.factor:g}) over {len(ratios)} setting(s)")
    if best[0] > claim.target * claim.factor:
        reason += f"; larger than the paper's by more than x{claim.factor:g} (a different GPU)"
    return Verdict(claim, SUPPORTED if ok else CONTRADICTED, reason, scale, estimate=best[0],
                   compared=compared)


def _control(control, pd_steps) -> str:
    if control == "pd":
        try:
            return f"PD-{int(pd_steps)}"
        except (TypeError, ValueError):
            return "PD"
    return str(control)


def with_holm(verdicts: list[Verdict]) -> list[Verdict]:
    """Set each verdict's Holm-adjusted p within its figure (claims with a p-value only)."""
    by_fig: dict[str, list[Verdict]] = {}
    for v in verdicts:
        by_fig.setdefault(v.claim.figure, []).append(v)
    for group in by_fig.values():
        for v, adj in zip(group, holm([v.p_value for v in group])):
            v.p_holm = float(adj)
    return verdicts


def judge_all(results_dir: str | Path, scale: str | Scale, rule: Rule = RULE,
              bench: Path | None = None, claims: list[Claim] | None = None) -> list[Verdict]:
    """Verdicts of every claim (or of `claims`) at one scale, with Holm p per figure."""
    scale = get_scale(scale) if isinstance(scale, str) else scale
    results = Results(Path(results_dir), scale, rule)
    j = _Judge(results, bench)
    return with_holm([judge(c, results, bench, j) for c in (CLAIMS if claims is None else claims)])


__all__ = ["CLAIMS", "Claim", "Control", "Verdict", "KINDS", "NEGATIVE_KINDS", "VERDICTS", "EARLY",
           "judge", "judge_all", "scale_problem", "passages", "section_of", "with_holm", "stats"]
