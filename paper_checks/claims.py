"""The paper's claims, one check each, quoted from the paper.

Every claim compares final performance (`paper_checks.stats`; docs/statistics.md states
the rule, the bounds, margins and controls) of experiments named in the registry
(`repro.registry.experiments.FIGURES`), or, for Figure 2, the throughput ratio in
`results/bench/sps.csv`. Kinds, each a question "is the true value in (lo, hi)?" on the
metric's analysis scale (the log for ratios):

- ``greater`` / ``less``: mean(a) - mean(b) above / below 0 (Welch).
- ``above`` / ``below``: mean(a) above / below ``bound`` (one-sample t).
- ``not_greater``: mean(a) - mean(b) below ``margin`` (one side of a TOST).
- ``comparable``: |mean(a) - mean(b)| below ``margin`` (TOST).
- ``magnitude``: mean(a) inside ``window`` (both bounds; windows of one metric are
  disjoint, `magnitude_windows`).
- ``more_variable``: var(a) > var(b) (one-sided F-test; both arms resolved).
- ``speedup``: Figure 2, GPU-native (mjx) over host-stepped raw steps per second of
  training, within a factor ``factor`` of ``target`` (at least target / factor for
  ``up_to``).

Every claim about a trained agent names a learning `Control`: an arm that must itself be
SUPPORTED as learning, else the claim is NOT SHOWN ("the agent did not learn") and carries
no p-value into the family. The directional kinds (``greater``, ``less``,
``more_variable``) of one run are decided together (`family_rule`, `Rule.multiplicity`).

`CLAIMS` is the one list; a claim naming `scales` is an analogue judged only at those
scales (`claims_for`). The functions on arrays (`test_claim`, `learned`, `family_rule`) are
the rule `judge_all` applies and `paper_checks.power` simulates.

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
from repro.registry.experiments import FIGURES, SCALES, Scale, get_scale

from . import stats
from .data import Results
from .stats import (CONTRADICTED, NOT_SHOWN, NOT_TESTABLE, OUTCOMES, RULE, SUPPORTED, Arm, Rule,
                    decide, fmt, one_sample, variance_outcome, variance_ratio, welch)

Kind = Literal["greater", "less", "above", "below", "not_greater", "comparable", "magnitude",
               "more_variable", "speedup"]
KINDS = ("greater", "less", "above", "below", "not_greater", "comparable", "magnitude",
         "more_variable", "speedup")
NEGATIVE_KINDS = ("below", "not_greater", "comparable")
DIRECTIONAL_KINDS = ("greater", "less", "more_variable")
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
    """A learning control: `experiment` (or one of `others`) must be SUPPORTED as learning
    on `metric`, else the claim is NOT SHOWN ("the agent did not learn").

    Learning means a final mean significantly above `above`, or, when `above` is None,
    significantly above the arm's own first evaluation (before training).
    """

    experiment: str
    metric: str
    above: float | None
    why: str
    others: tuple[str, ...] = ()
    """Alternatives: the control passes when any of `experiments` learns."""

    @property
    def experiments(self) -> tuple[str, ...]:
        return (self.experiment, *self.others)

    def describe(self) -> str:
        level = "its first evaluation" if self.above is None else fmt(self.above)
        return f"{' or '.join(self.experiments)} {self.metric} > {level}"


def magnitude_windows(targets) -> dict[float, tuple[float, float]]:
    """Disjoint windows for "about X" claims of one metric: each target's window runs to the
    geometric midpoints with its neighbours (150, 9, 2: 36.7 and 4.24), and as far beyond
    the outermost targets as the nearest midpoint lies inside them, so no value belongs to
    two windows. One target alone gets a factor sqrt(10) either side."""
    ts = sorted(float(t) for t in targets)
    if len(set(ts)) != len(ts) or not ts or ts[0] <= 0:
        raise ValueError(f"magnitude targets must be distinct and positive, got {targets}")
    if len(ts) == 1:
        f = math.sqrt(10.0)
        return {ts[0]: (ts[0] / f, ts[0] * f)}
    mids = [math.sqrt(x * y) for x, y in zip(ts, ts[1:])]
    out = {}
    for i, t in enumerate(ts):
        lo = mids[i - 1] if i > 0 else t * t / mids[0]
        hi = mids[i] if i < len(mids) else t * t / mids[-1]
        out[t] = (lo, hi)
    return out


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
    window: tuple[float, float] | None = None
    """``magnitude``: the values read as "about `target`" (`magnitude_windows`)."""
    factor: float | None = None
    """``speedup``: the tolerance, a multiplicative factor."""
    up_to: bool = False
    """``speedup``: the paper says "up to": one-sided (at least target / factor)."""
    why: str = ""
    """Why this bound, margin or tolerance."""
    control: Control | None = None
    """The learning control (every claim about a trained agent names one)."""
    agent: str = ""
    """Figure 2 only: the training agent whose throughput is compared."""
    num_cubes: int = 0
    """Figure 2 only."""
    scales: tuple[str, ...] = ()
    """Scales that judge this claim: () for the paper's own claims (every scale that can
    show them, `scale_problem`); a scale's analogue claims name it (judged there even when
    the scale shrinks the problem, since the claim is stated for that scale)."""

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
                 "magnitude": "window"}
        if self.kind in needs and getattr(self, needs[self.kind]) is None:
            raise ValueError(f"{self.id}: a {self.kind!r} claim needs a {needs[self.kind]}")
        if self.kind == "magnitude" and not (self.target and self.window[0] < self.target < self.window[1]):
            raise ValueError(f"{self.id}: a magnitude claim's window must hold its target")
        if self.control is None:
            raise ValueError(f"{self.id}: every claim about a trained agent names a learning control")
        known = {e for es in FIGURES.values() for e in es}
        unknown = [e for e in self.control.experiments if e not in known]
        if unknown:
            raise ValueError(f"{self.id}: control experiments {unknown} are not in the registry")
        if (self.bound is not None or self.margin is not None or self.window) and not self.why:
            raise ValueError(f"{self.id}: a bound, margin or tolerance states why")

    @property
    def experiments(self) -> tuple[str, ...]:
        return tuple(e for e in (self.a, self.b) if e)

    @property
    def reads(self) -> tuple[str, ...]:
        """Every experiment the verdict reads: its arms and its control's."""
        extra = self.control.experiments if self.control else ()
        return tuple(dict.fromkeys((*self.experiments, *extra)))

    @property
    def negative(self) -> bool:
        return self.kind in NEGATIVE_KINDS

    @property
    def directional(self) -> bool:
        """A two-arm ordering ("A beats B", "A is more variable"): decided as one family."""
        return self.kind in DIRECTIONAL_KINDS

    @property
    def final(self) -> bool:
        """About final performance (so judged below the paper's budget: early-training)."""
        return self.kind != "speedup"

    @property
    def log(self) -> bool:
        return self.metric in stats.LOG_METRICS

    @property
    def section(self) -> str:
        return section_of(self.statement)

    def limit(self) -> str:
        """The bound, margin or tolerance the claim is judged against, in words."""
        k = self.kind
        if k in ("greater", "less"):
            if self.log:
                return f"a / b {'>' if k == 'greater' else '<'} 1 (geometric means)"
            return f"a - b {'>' if k == 'greater' else '<'} 0"
        if k in ("above", "below"):
            return f"a {'>' if k == 'above' else '<'} {self.bound:g}"
        if k in ("not_greater", "comparable"):
            m = f"{self.margin:g} x |b|" if self.relative else f"{self.margin:g}"
            return f"a - b < {m}" if k == "not_greater" else f"|a - b| < {m}"
        if k == "magnitude":
            g = " (geometric mean)" if self.log else ""
            return f"a in ({self.window[0]:.3g}, {self.window[1]:.3g}){g}: ~{self.target:g}"
        if k == "more_variable":
            return "var(a) / var(b) > 1"
        lo, hi = self.target / self.factor, self.target * self.factor
        if self.up_to:
            return f"mjx / host >= {lo:g} (up to ~{self.target:g}, within x{self.factor:g})"
        return f"mjx / host in [{lo:g}, {hi:g}] (~{self.target:g} within x{self.factor:g})"


def check_claims(claims) -> None:
    """What a list of claims must hold together: unique ids, and disjoint "about" windows
    for each metric (a value supports at most one magnitude of a metric)."""
    ids = [c.id for c in claims]
    if len(set(ids)) != len(ids):
        raise ValueError(f"claim ids must be unique: {sorted({i for i in ids if ids.count(i) > 1})}")
    by_metric: dict[tuple, list[Claim]] = {}
    for c in claims:
        if c.kind == "magnitude":
            by_metric.setdefault((c.metric, c.scales), []).append(c)
    for (metric, _), group in by_metric.items():
        group = sorted(group, key=lambda c: c.window)
        for x, y in zip(group, group[1:]):
            same = x.target == y.target and x.window == y.window
            if x.window[1] > y.window[0] and not same:
                raise ValueError(f"{x.id} and {y.id}: windows {x.window} and {y.window} of {metric} overlap")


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
    """Unadjusted p of the claim (of SUPPORTED), kept for reference."""
    p_holm: float = math.nan
    """The family-adjusted p of a directional claim (`Rule.multiplicity`; the column keeps
    its name): what decides its verdict. NaN for claims outside the family."""
    mde: float = math.nan
    control_verdict: str = ""
    compared: str = ""
    p_contra: float = math.nan
    """Unadjusted p of CONTRADICTED (the test beyond the claim's limit)."""
    family: bool = False
    """A member of the run's directional family (testable, learned, with a p-value)."""
    planned: dict = field(default_factory=dict)
    """Seeds planned per experiment of the claim (`Results.planned_seeds`; `judge` fills it):
    empty for a claim without seeds (Figure 2) or on a scale built by hand."""

    def __post_init__(self):
        if self.verdict not in OUTCOMES:
            raise ValueError(f"unknown verdict {self.verdict!r}; allowed: {OUTCOMES}")

    @property
    def n_seeds(self) -> int | None:
        arms = [x for x in (self.a, self.b) if x is not None]
        return min(x.n for x in arms) if arms else None

    @property
    def seeds_planned(self) -> int | None:
        return min(self.planned.values()) if self.planned else None

    def seeds_text(self) -> str:
        """Seeds used of those planned, per arm: "10 of 10, 3 of 3" ("" without arms)."""
        parts = []
        for arm in (self.a, self.b):
            if arm is not None:
                planned = self.planned.get(arm.experiment)
                parts.append(f"{arm.n} of {planned}" if planned else str(arm.n))
        return ", ".join(parts)

    @property
    def budget_fraction(self) -> float:
        return self.scale.env_steps / PAPER_STEPS

    @property
    def label(self) -> str:
        early = EARLY if self.claim.final and self.budget_fraction < 1.0 else ""
        if self.claim.scales:  # a scale's analogue of a paper claim, never the claim itself
            return "analogue" + (f", {early}" if early else "")
        return early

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
            "a_mean": self.a.level if self.a else None,
            "a_std": self.a.std if self.a else None,
            "a_n": self.a.n if self.a else None,
            "b": c.b or (f"{c.agent} host" if speed else ""),
            "b_mean": self.b.level if self.b else None,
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
_WHY_MAG = ("'~' read on the log scale, up to the geometric midpoint with the paper's next value "
            "of the same metric (150, 9, 2: midpoints 36.7 and 4.24), so the windows of ~150, ~9 "
            "and ~2 are disjoint and one value supports at most one of them")
_WHY_REWARD = ("'does not improve reward': a gain below 10% of the baseline's reward counts as "
               "none (the paper gives no number; the reward's scale is the baseline's own)")
_WHY_RATE = ("'little improvement' / 'comparable' / 'not particularly effective' on a success "
             "rate: a difference below 0.1 (ten points; the paper gives no number, and half of "
             "its own 20% landmark is the largest gap this reading calls small)")
_WHY_SPEED = ("'up to ~16x' read as at least half the paper's ratio (factor 2; one-sided, since "
              "the sentence bounds the best case): our GPU and host-stepped baseline are not the "
              "paper's RTX 3090 and BuilderBench")
_WHY_SPEED_ABOUT = ("'~8.7x' read as within a factor 2 of the paper's ratio either way (two-sided: "
                    "a point value, so 900x does not support it); our GPU and host-stepped baseline "
                    "are not the paper's RTX 3090 and BuilderBench")
DISTANCE_RATIO_TARGETS = (150.0, 9.0, 2.0)
"""The paper's "about" values of the distance ratio (Section 4.1): one window each."""
DISTANCE_RATIO_WINDOWS = magnitude_windows(DISTANCE_RATIO_TARGETS)

_C_PD5_CRL = Control("stablecrl_3c_pd5", "success", NO_PROGRESS,
                     "the same CRL code on the easiest PD-5 task must succeed, else a broken CRL passes")
_C_RAW_CRL = Control("stablecrl_4c_raw", "success", NO_PROGRESS,
                     "the same CRL code on raw actions must succeed (the paper's StableCRL 4-cube raw)")
_C_RAW_PPO = Control("ppo_3c_raw", "success", NO_PROGRESS,
                     "PPO on raw actions must succeed on the easier 3-cube task ('>= 4 blocks' implies 3 can)")
_C_R12 = Control("crl_4c_pd5_r12", "easy_success", 0.2,
                 "an arm of the same sweep must exceed 20%, else 'under 20%' holds for a broken agent")


def _rose(*exps: str) -> Control:
    """The claim's agent learned at all: the reward of one of `exps` rose over training."""
    whose = "the arm's" if len(exps) == 1 else "one of the two arms'"
    return Control(exps[0], "reward", None,
                   f"the agent learned at all: {whose} reward rose above its untrained first "
                   "evaluation, else a broken agent decides the claim", others=exps[1:])


_C_CRL4 = Control("crl_4c_raw", "reward", None,
                  "the critic's diagnostics are those of a learning CRL: the reward of one of "
                  "Figure 4's CRL runs rose above its untrained first evaluation",
                  others=("crl_4c_pd1", "crl_4c_pd5"))


def _learns(exp: str, metric: str) -> Control:
    if metric == "reward":
        return Control(exp, metric, None, "the arm itself must learn (reward above its untrained start)")
    return Control(exp, metric, NO_PROGRESS, "the arm itself must learn (above the 'no progress' level)")


def _claims() -> list[Claim]:
    out: list[Claim] = []

    def add(**kw):
        """A claim; one that names no control gets the default: its agent learned at all."""
        if "control" not in kw and kw["kind"] != "speedup":
            kw["control"] = _rose(*(e for e in (kw.get("a"), kw.get("b")) if e))
        out.append(Claim(**kw))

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
            summary=f"CRL {label}: PD-1 < raw", metric=metric, a="crl_4c_pd1", b="crl_4c_raw",
            control=_C_CRL4)
        add(id=f"fig4_{metric}_pd5_lt_pd1", figure="fig4", statement=statement, kind="less",
            summary=f"CRL {label}: PD-5 < PD-1", metric=metric, a="crl_4c_pd5", b="crl_4c_pd1",
            control=_C_CRL4)
    for ctrl, label in (("pd1", "PD-1"), ("pd5", "PD-5")):
        add(id=f"fig4_critic_accuracy_{ctrl}_lt_raw", figure="fig4", statement=_S4_CRITIC,
            kind="less", summary=f"CRL critic accuracy: {label} < raw", metric="critic_accuracy",
            a=f"crl_4c_{ctrl}", b="crl_4c_raw", control=_C_CRL4)
    for tag, target in zip(("raw", "pd1", "pd5"), DISTANCE_RATIO_TARGETS):
        add(id=f"fig4_distance_ratio_{tag}_about_{target:g}", figure="fig4", statement=_S4_RATIO,
            kind="magnitude", summary=f"CRL distance ratio {tag} ~ {target:g}", metric="distance_ratio",
            a=f"crl_4c_{tag}", target=target, window=DISTANCE_RATIO_WINDOWS[target], why=_WHY_MAG,
            control=_C_CRL4)
    add(id="fig4_shortcut_raw_nearly_1", figure="fig4", statement=_S4_NEARLY, kind="above",
        summary="CRL shortcut accuracy raw > 0.9", metric="shortcut_accuracy", a="crl_4c_raw",
        bound=0.9, why=_WHY_NEARLY, control=_C_CRL4)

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
        summary="PPO 3 cubes: mjx up to ~16x host", agent="ppo", num_cubes=3, target=16.0,
        factor=2.0, up_to=True, why=_WHY_SPEED)
    add(id="fig2_crl_8c_speedup", figure="fig2", statement=_S2_CRL, kind="speedup",
        summary="CRL 8 cubes: mjx ~8.7x host", agent="crl", num_cubes=8, target=8.7, factor=2.0,
        why=_WHY_SPEED_ABOUT)
    return out


CLAIMS: list[Claim] = _claims()
"""Every claim, the paper's and (with `Claim.scales`) any scale's analogues: the one list.
A scale's analogue claims are added with `register` by `paper_checks.cpu_analogues`, which the
package imports right after this module, so the list is whole wherever it is read."""
check_claims(CLAIMS)


def register(claims: list[Claim]) -> None:
    """Add a scale's analogue claims (each with `scales=("<scale>",)`) to CLAIMS, checked
    together with those already there (unique ids, disjoint windows)."""
    check_claims(CLAIMS + list(claims))
    CLAIMS.extend(claims)


def claims_for(scale: str | Scale, claims: list[Claim] | None = None) -> list[Claim]:
    """The claims judged at `scale`: the paper's (no `scales`) and those naming it."""
    name = scale if isinstance(scale, str) else scale.name
    return [c for c in (CLAIMS if claims is None else claims) if not c.scales or name in c.scales]


# -- the rule on arrays: one claim, one control, the family --------------------------------


@dataclass(frozen=True)
class Summary:
    """An arm as the rule sees it (arrays broadcast over worlds): mean and seed spread on
    the metric's analysis scale, seed count, and the floor of what the evaluation resolves."""

    mean: np.ndarray
    sd: np.ndarray
    n: np.ndarray
    floor: np.ndarray

    @classmethod
    def of(cls, arm: Arm, episodes: int) -> "Summary":
        return cls(arm.mean, arm.std, arm.n, stats.floor_sd(arm.metric, arm.mean, episodes, arm.evals))


@dataclass(frozen=True)
class Test:
    """One claim's test at the per-claim level, before the family's rule (arrays)."""

    outcome: np.ndarray
    est: np.ndarray
    """On the analysis scale (a log or a log ratio for `stats.LOG_METRICS`)."""
    low: np.ndarray
    high: np.ndarray
    p: np.ndarray
    p_contra: np.ndarray
    mde: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    resolved: np.ndarray = True
    """``more_variable`` only: both arms' seeds spread beyond their floors."""


def interval(claim: Claim, b_mean=None) -> tuple:
    """(lo, hi) of the claim's question on the analysis scale; `b_mean` for relative margins."""
    k, inf = claim.kind, math.inf
    if k == "greater":
        return 0.0, inf
    if k == "less":
        return -inf, 0.0
    if k in ("above", "below"):
        bound = float(stats.on_scale(claim.metric, claim.bound))
        return (bound, inf) if k == "above" else (-inf, bound)
    if k == "magnitude":
        lo, hi = stats.on_scale(claim.metric, claim.window)
        return float(lo), float(hi)
    margin = claim.margin * np.abs(b_mean) if claim.relative else claim.margin
    if k == "not_greater":
        return -inf, margin
    if k == "comparable":
        return -margin, margin
    raise ValueError(f"{claim.id}: no interval for kind {k!r}")


def test_claim(claim: Claim, a: Summary, b: Summary | None, rule: Rule = RULE) -> Test:
    """The claim's question asked of summarised arms (scalars or arrays over worlds)."""
    nan = np.full(np.shape(a.mean), np.nan)
    if claim.kind == "more_variable":
        v = variance_ratio(a.sd, a.n, b.sd, b.n, rule, a.floor, b.floor)
        return Test(variance_outcome(v, rule), v.ratio, nan, nan, v.p_greater, v.p_less,
                    np.broadcast_to(v.mde, np.shape(nan)), 1.0, math.inf, v.resolved)
    if claim.kind in ("greater", "less", "not_greater", "comparable"):
        e = welch(a.mean, a.sd, a.n, b.mean, b.sd, b.n, a.floor, b.floor)
    else:
        e = one_sample(a.mean, a.sd, a.n, a.floor)
    lo, hi = interval(claim, None if b is None else b.mean)
    d = decide(e, lo, hi, rule)
    return Test(d.outcome, e.est, d.low, d.high, d.p, d.p_contra, d.mde, lo, hi)


def learned(control: Control, final: Summary, start: Summary | None, rule: Rule = RULE):
    """The control's outcome for one arm: SUPPORTED when it learned (arrays broadcast)."""
    if control.above is None:
        e = welch(final.mean, final.sd, final.n, start.mean, start.sd, start.n, final.floor, start.floor)
        return decide(e, lo=0.0, rule=rule)
    return decide(one_sample(final.mean, final.sd, final.n, final.floor),
                  lo=float(stats.on_scale(control.metric, control.above)), rule=rule)


def family_rule(outcome, p, p_contra, member, rule: Rule = RULE):
    """The directional family's verdicts (claims along the last axis, worlds before it).

    Members (`member`: testable, learned, with a p-value) are decided by the adjusted p:
    SUPPORTED when the adjusted p of SUPPORTED is <= alpha, CONTRADICTED when that of
    CONTRADICTED is; the two are adjusted as two families (each p of SUPPORTED against the
    others, each p of CONTRADICTED against the others). Others keep `outcome`.
    Returns (outcome, q, q_contra)."""
    member = np.asarray(member, dtype=bool)
    q = stats.adjust(np.where(member, p, np.nan), rule.multiplicity)
    qc = stats.adjust(np.where(member, p_contra, np.nan), rule.multiplicity)
    with np.errstate(invalid="ignore"):
        decided = np.where(q <= rule.alpha, SUPPORTED, np.where(qc <= rule.alpha, CONTRADICTED, NOT_SHOWN))
    return np.where(member, decided, outcome), q, qc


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

    @property
    def episodes(self) -> int:
        return self.results.scale.eval_episodes

    def control(self, c: Control) -> tuple[str, str]:
        """(outcome, reason) of a learning control, judged once per run set: SUPPORTED when
        any of its experiments learned."""
        if c not in self.controls:
            found = [self._learned(c, e) for e in c.experiments]
            ok = [f for f in found if f[0] == SUPPORTED]
            if ok:
                self.controls[c] = ok[0]
            else:
                worst = NOT_TESTABLE if all(f[0] == NOT_TESTABLE for f in found) else NOT_SHOWN
                self.controls[c] = (worst, "; ".join(f[1] for f in found))
        return self.controls[c]

    def _learned(self, c: Control, experiment: str) -> tuple[str, str]:
        final = self.results.arm(experiment, c.metric)
        if final.arm is None:
            return NOT_TESTABLE, final.problem
        start = None
        if c.above is None:
            found = self.results.arm(experiment, c.metric, at="start")
            if found.arm is None:
                return NOT_TESTABLE, found.problem
            start = Summary.of(found.arm, self.episodes)
            what = f"{final.arm.describe()} vs start {fmt(found.arm.level)}"
        else:
            what = final.arm.describe()
        d = learned(c, Summary.of(final.arm, self.episodes), start, self.rule)
        return d.outcome, f"{what}: {d.outcome} (lower bound {fmt(d.low)})"


def judge(claim: Claim, results: Results, bench: Path | None = None, _j: _Judge | None = None) -> Verdict:
    """The verdict of one claim on the results of one scale, at the per-claim level (the
    directional family's rule is applied over all claims by `judge_all`)."""
    j = _j or _Judge(results, bench)
    problem = "" if results.scale.name in claim.scales else scale_problem(results.scale)
    if problem:
        verdict = Verdict(claim, NOT_TESTABLE, problem, results.scale, compared=_plain(claim))
    elif claim.kind == "speedup":
        verdict = _judge_speedup(claim, j)
    else:
        verdict = _judge_seeds(claim, j)
    if claim.final:  # Figure 2 has no seeds
        plans = {e: results.planned_seeds(e) for e in claim.experiments}
        verdict.planned = {e: len(p) for e, p in plans.items() if p is not None}
    return verdict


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
    notes = [n for n in (_fewer_seeds_note(x, j.results) for x in (a, b) if x is not None) if n] + lookup_notes
    k = claim.kind
    sa = Summary.of(a, j.episodes)
    sb = Summary.of(b, j.episodes) if b is not None else None
    t = test_claim(claim, sa, sb, rule)
    outcome = str(t.outcome)
    floors = _floor_note(claim, a, sa, b, sb)

    if k == "more_variable":
        est, low, high = t.est, math.nan, math.nan
        compared = f"sd {a.describe()} vs {b.describe()}: variance ratio {fmt(t.est)}"
        if not t.resolved:
            reason = ("the seeds of an arm agree within what the evaluation resolves (tied seeds, "
                      f"or every seed at a bound): its variance is not measured ({floors})")
        else:
            reason = {SUPPORTED: f"F-test p = {t.p:.3g} < {rule.alpha}",
                      CONTRADICTED: f"significantly less variable: F-test p = {t.p_contra:.3g}",
                      NOT_SHOWN: (f"F-test p = {t.p:.3g}; a variance ratio of {fmt(t.mde)} would be "
                                  f"detected with power {rule.power:g} at n = {a.n}, {b.n}")}[outcome]
    else:
        est, low, high = (_back(claim, x) for x in (t.est, t.low, t.high))
        what = _what(claim)
        compared = f"{a.describe()}" + (f" vs {b.describe()}" if b is not None else "")
        compared += f"; {what} = {fmt(est)} [{fmt(low)}, {fmt(high)}]"
        limit = claim.limit()
        if k in ("not_greater", "comparable") and claim.relative:
            limit += f" = {fmt(t.hi)}"
        if math.isnan(t.p):
            reason = "no uncertainty to judge with: every seed equal and the metric has no floor"
        elif outcome == SUPPORTED:
            reason = f"{(1 - rule.alpha):.0%} bound(s) inside {limit} (p = {t.p:.3g})"
        elif outcome == CONTRADICTED:
            reason = (f"the opposite shown: {(1 - rule.alpha):.0%} bound(s) outside {limit} "
                      f"(p = {t.p_contra:.3g})")
        else:
            reason = (f"neither shown: bounds [{fmt(low)}, {fmt(high)}] straddle {limit} "
                      f"(p = {t.p:.3g}); detectable with power {rule.power:g} at {_n(a, b)}: "
                      f"{fmt(t.mde)} from the limit")
            if k in ("not_greater", "comparable") and np.isfinite(t.hi) and t.mde > t.hi:
                reason += f", wider than the margin {fmt(t.hi)}: too few seeds for this margin"
            if k in ("greater", "less") and b is not None:
                reason += "; " + _seeds_needed(claim, t, sa, sb, rule)
        if floors:
            reason += f"; {floors}"
    control_verdict, why = j.control(claim.control)
    learned_ok = control_verdict == SUPPORTED
    if not learned_ok:
        reason = (f"the agent did not learn ({claim.control.describe()}: {why}); no positive "
                  f"control, so a broken agent would decide it; the claim's own test alone: {reason}")
        outcome = NOT_SHOWN
    member = claim.directional and learned_ok and not math.isnan(t.p)
    return _done(claim, outcome, reason, notes, scale, a, b, est, low, high, t.p, t.mde, compared,
                 control_verdict, p_contra=t.p_contra, family=member)


def _seeds_needed(claim: Claim, t: Test, sa: Summary, sb: Summary, rule: Rule) -> str:
    """How many seeds per arm would decide an undecided ordering, if the observed difference
    held (`stats.seeds_to_detect`), in words."""
    gap = float(t.est) if claim.kind == "greater" else -float(t.est)
    n = stats.seeds_to_detect(gap, sa.sd, sb.sd, rule, sa.floor, sb.floor)
    if n is None and not gap > 0:
        return "the observed difference points the other way: more seeds would not support it"
    if n is None:
        return "more than 1000 seeds per arm would be needed to detect the observed difference"
    return (f"{n} seeds per arm would detect the observed difference with power {rule.power:g} "
            f"(at today's spread)")


def _back(claim: Claim, x) -> float:
    """An estimate or bound from the analysis scale back to the metric's (a ratio for logs)."""
    if not claim.log:
        return float(x)
    with np.errstate(over="ignore"):
        return float(np.exp(x))


def _what(claim: Claim) -> str:
    two = claim.kind in ("greater", "less", "not_greater", "comparable")
    if claim.log:
        return "a / b (geometric means)" if two else "geometric mean"
    return "a - b" if two else "mean"


def _floor_note(claim: Claim, a: Arm, sa: Summary, b: Arm | None, sb: Summary | None) -> str:
    """Names the arms judged with the evaluation's floor instead of their seeds' spread."""
    used = [f"{arm.experiment} sd {fmt(arm.std)} -> {fmt(float(s.floor))}"
            for arm, s in ((a, sa), (b, sb)) if arm is not None and s.floor > arm.std]
    if not used:
        return ""
    return "judged at the evaluation's floor (" + ", ".join(used) + ")"


def _done(claim, outcome, reason, notes, scale, a, b, estimate, low, high, p, mde, compared,
          control_verdict="", p_contra=math.nan, family=False) -> Verdict:
    if outcome == NOT_SHOWN and scale.env_steps < PAPER_STEPS:
        notes = [*notes, f"judged at {100 * scale.env_steps / PAPER_STEPS:.3g}% of the paper's steps"]
    if notes:
        reason += "; " + "; ".join(notes)
    return Verdict(claim, outcome, reason, scale, a, b, estimate=float(estimate), low=float(low),
                   high=float(high), p_value=float(p), mde=float(mde),
                   control_verdict=control_verdict, compared=compared, p_contra=float(p_contra),
                   family=bool(family))


def _n(a: Arm, b: Arm | None) -> str:
    return f"n = {a.n}" + (f", {b.n}" if b is not None else "")


def _plain(claim: Claim) -> str:
    """What a claim compares, without numbers (for rows that have none)."""
    if claim.kind == "speedup":
        return f"{claim.agent} {claim.num_cubes} cubes raw steps/s: {claim.limit()}"
    names = f"a = {claim.a}" + (f", b = {claim.b}" if claim.b else "")
    return f"{claim.metric}: {claim.limit()} ({names})"


def _fewer_seeds_note(arm: Arm, results: Results) -> str:
    seeds = results.planned_seeds(arm.experiment)
    if seeds is None:
        return ""  # a scale built by hand (tests) plans no seeds
    planned = len(seeds)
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
    if "status" in rows.columns:  # repro.bench.throughput records failures (out of memory) as rows
        rows = rows[rows["status"].fillna("ok").astype(str) == "ok"]
    sps = pd.to_numeric(rows["raw_steps_per_s"], errors="coerce")
    rows = rows[(sps > 0) & np.isfinite(sps)]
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
    ratios = [(math.exp(math.log(m) - math.log(h)), d, c, n, m, h) for d, c, n, m, h in settings]
    best = max(ratios)
    outcome, reason = speedup_outcome(claim, best[0])
    compared = "; ".join(
        f"{_control(c, n)} on {d}: mjx {fmt(m)} vs host {fmt(h)} raw steps/s = {r:.1f}x"
        for r, d, c, n, m, h in ratios
    )
    return Verdict(claim, outcome, f"{reason} over {len(ratios)} setting(s)", scale,
                   estimate=best[0], compared=compared)


def speedup_outcome(claim: Claim, ratio: float) -> tuple[str, str]:
    """(outcome, reason) of a Figure 2 claim for the best mjx / host ratio: within a factor
    `factor` of the paper's either way, or, for "up to", at least target / factor."""
    lo, hi = claim.target / claim.factor, claim.target * claim.factor
    if claim.up_to:
        ok = ratio >= lo
        reason = (f"best speedup {ratio:.1f}x {'>=' if ok else '<'} {lo:g}x (paper: up to "
                  f"~{claim.target:g}x, within x{claim.factor:g}; one-sided)")
        if ratio > hi:
            reason += f"; larger than the paper's by more than x{claim.factor:g} (a different GPU)"
    else:
        ok = lo <= ratio <= hi
        side = "inside" if ok else ("above" if ratio > hi else "below")
        reason = (f"best speedup {ratio:.1f}x {side} [{lo:g}x, {hi:g}x] (paper ~{claim.target:g}x "
                  f"within x{claim.factor:g} either way)")
    return (SUPPORTED if ok else CONTRADICTED), reason


def _control(control, pd_steps) -> str:
    if control == "pd":
        try:
            return f"PD-{int(pd_steps)}"
        except (TypeError, ValueError):
            return "PD"
    return str(control)


METHOD_NAMES = {"bh": "Benjamini-Hochberg", "holm": "Holm", "none": "no adjustment"}


def with_family(verdicts: list[Verdict], rule: Rule = RULE) -> list[Verdict]:
    """Decide the directional claims of one run together (`family_rule`): each member's
    `p_holm` is its adjusted p, and its verdict follows the adjusted p's of SUPPORTED and
    CONTRADICTED. Rows outside the family (not directional, not testable, the agent did
    not learn, no p-value) carry no p into it and keep their verdict."""
    members = [v for v in verdicts if v.family]
    if not members:
        return verdicts
    per_claim = np.array([v.verdict for v in members])
    out, q, qc = family_rule(per_claim, np.array([v.p_value for v in members]),
                             np.array([v.p_contra for v in members]), np.ones(len(members), bool), rule)
    name, m = METHOD_NAMES[rule.multiplicity], len(members)
    for v, new, qi, qci in zip(members, out, q, qc):
        v.p_holm = float(qi)
        tail = (f"{name} over the {m} directional claims of this run: adjusted p = {qi:.3g} "
                f"for the claim, {qci:.3g} for its opposite")
        if new != v.verdict:
            v.reason = (f"{v.verdict} at the per-claim level, {new} after {tail} at {rule.alpha:g}; "
                        f"per-claim: {v.reason}")
            v.verdict = str(new)
        else:
            v.reason += f"; {tail}"
    return verdicts


def with_holm(verdicts: list[Verdict], rule: Rule = RULE) -> list[Verdict]:
    """The family's rule (kept under its old name; the rule is `Rule.multiplicity`)."""
    return with_family(verdicts, rule)


def judge_all(results_dir: str | Path, scale: str | Scale, rule: Rule = RULE,
              bench: Path | None = None, claims: list[Claim] | None = None,
              seeds: int | None = None) -> list[Verdict]:
    """Verdicts of every claim judged at `scale` (`claims_for`; or of `claims`), the
    directional family decided together (`with_family`), on the seeds the scale plans (or
    `seeds`, the pipeline's knob): those its figures plot."""
    scale = get_scale(scale) if isinstance(scale, str) else scale
    results = Results(Path(results_dir), scale, rule, seeds)
    j = _Judge(results, bench)
    chosen = claims_for(scale) if claims is None else claims
    return with_family([judge(c, results, bench, j) for c in chosen], rule)


__all__ = ["CLAIMS", "Claim", "Control", "Verdict", "KINDS", "NEGATIVE_KINDS", "DIRECTIONAL_KINDS",
           "VERDICTS", "EARLY", "Summary", "Test", "check_claims", "claims_for", "family_rule",
           "interval", "judge", "judge_all", "learned", "magnitude_windows", "scale_problem",
           "passages", "section_of", "test_claim", "with_family", "with_holm", "stats"]
