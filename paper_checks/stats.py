"""The statistical rule of `paper_checks` (docs/statistics.md is its one description).

Final performance of one seed is the mean of its final window: its last `final_evals` (3)
evaluations of the metric, counting only evaluations in the last `final_fraction` (a
quarter) of its steps. An arm (an experiment) is the mean, sample standard deviation
(ddof = 1) and count of its seeds' final values.

Every claim about means is one question: does the true value of an estimate lie in an
interval (lo, hi)? The estimate is a difference of two arms' means (Welch: unequal
variances, Welch-Satterthwaite degrees of freedom) or one arm's mean (one-sample t,
n - 1 degrees of freedom). With the one-sided (1 - alpha) confidence bounds L and U:

- SUPPORTED when L > lo and U < hi (for a two-sided interval this is TOST);
- CONTRADICTED when U < lo or L > hi (the whole interval lies on the other side);
- NOT SHOWN otherwise.

"A beats B" is the interval (0, inf); "below 0.02" is (-inf, 0.02); "comparable within
0.1" is (-0.1, 0.1). A claim is never SUPPORTED by a failed rejection.

The functions take numpy arrays (or floats) and broadcast, so the simulations in the
tests run the very rule the claims use, over many synthetic worlds at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from repro.contracts import CLAIM_OUTCOMES as OUTCOMES

SUPPORTED, CONTRADICTED, NOT_SHOWN, NOT_TESTABLE = OUTCOMES


@dataclass(frozen=True)
class Rule:
    """The knobs of the rule; the defaults are the rule stated in docs/statistics.md."""

    final_evals: int = 3
    """Evaluations at the end of each seed's run that are averaged into its final value."""
    final_fraction: float = 0.25
    """Only evaluations in this last fraction of a run's steps belong to its final window."""
    alpha: float = 0.05
    """Error rate of every one-sided bound (a two-sided interval is two such bounds: TOST)."""
    power: float = 0.8
    """Power at which the minimum detectable effect is stated."""
    min_seeds: int = 2
    """Fewest usable seeds per arm a test needs (a standard deviation needs two)."""


RULE = Rule()


@dataclass(frozen=True)
class Arm:
    """Final performance of one experiment on one metric, summarised over seeds."""

    experiment: str
    metric: str
    mean: float
    std: float
    """Sample standard deviation over seeds (ddof = 1)."""
    n: int
    source: str = ""
    """Where the numbers come from: "runs" (per-seed folders) or a figure CSV's name."""
    values: tuple[float, ...] = ()
    """Per-seed final values, when read from run folders."""

    def describe(self) -> str:
        return f"{self.experiment} {self.metric} {fmt(self.mean)} ± {fmt(self.std)} (n={self.n})"


@dataclass(frozen=True)
class Estimate:
    """A quantity with its standard error and degrees of freedom (arrays broadcast)."""

    est: np.ndarray
    se: np.ndarray
    df: np.ndarray


@dataclass(frozen=True)
class Decision:
    """The outcome of asking whether an estimate lies in (lo, hi)."""

    outcome: np.ndarray
    """SUPPORTED, CONTRADICTED or NOT SHOWN (a string array, or a str for scalars)."""
    low: np.ndarray
    """One-sided (1 - alpha) lower confidence bound."""
    high: np.ndarray
    """One-sided (1 - alpha) upper confidence bound."""
    p: np.ndarray
    """P-value of the claim: the larger p of the one-sided test at each finite limit."""
    mde: np.ndarray
    """Distance from the limit the true value needs to be SUPPORTED with `Rule.power`."""


# -- per-seed final values ---------------------------------------------------------------


def final_window(steps, values, rule: Rule = RULE) -> list[float]:
    """The evaluations that make a seed's final performance, in step order.

    The last `rule.final_evals` of those at or after (1 - `rule.final_fraction`) of the
    last evaluation's steps; the last evaluation always belongs to it.
    """
    pairs = sorted(zip((float(s) for s in steps), (float(v) for v in values)), key=lambda sv: sv[0])
    if not pairs:
        raise ValueError("a seed needs at least one evaluation")
    start = (1.0 - rule.final_fraction) * pairs[-1][0]
    inside = [v for s, v in pairs if s >= start]
    return inside[-rule.final_evals :]


def seed_final(steps, values, rule: Rule = RULE) -> float:
    """Final performance of one seed: the mean of its final window (`final_window`)."""
    window = final_window(steps, values, rule)
    return sum(window) / len(window)


def summarise(experiment: str, metric: str, finals, source: str = "runs") -> Arm:
    """Mean, sample std (ddof = 1; 0 for a single seed) and n of per-seed final values."""
    finals = tuple(float(v) for v in finals)
    if not finals:
        raise ValueError("no seeds to summarise")
    std = float(np.std(finals, ddof=1)) if len(finals) > 1 else 0.0
    return Arm(experiment, metric, float(np.mean(finals)), std, len(finals), source, finals)


# -- estimates ---------------------------------------------------------------------------


def one_sample(mean, sd, n) -> Estimate:
    """The mean of one arm: standard error sd / sqrt(n), n - 1 degrees of freedom."""
    mean, sd, n = (np.asarray(x, dtype=float) for x in (mean, sd, n))
    return Estimate(mean, sd / np.sqrt(n), n - 1.0)


def welch(mean_a, sd_a, n_a, mean_b, sd_b, n_b) -> Estimate:
    """mean(a) - mean(b) with Welch's standard error and Welch-Satterthwaite df."""
    mean_a, sd_a, n_a, mean_b, sd_b, n_b = (np.asarray(x, dtype=float)
                                            for x in (mean_a, sd_a, n_a, mean_b, sd_b, n_b))
    va, vb = sd_a**2 / n_a, sd_b**2 / n_b
    se = np.sqrt(va + vb)
    with np.errstate(divide="ignore", invalid="ignore"):
        df = (va + vb) ** 2 / (va**2 / (n_a - 1) + vb**2 / (n_b - 1))
    return Estimate(mean_a - mean_b, se, df)


def arm_estimate(a: Arm, b: Arm | None = None) -> Estimate:
    """`one_sample(a)` or `welch(a, b)` for summarised arms."""
    if b is None:
        return one_sample(a.mean, a.std, a.n)
    return welch(a.mean, a.std, a.n, b.mean, b.std, b.n)


# -- the decision ------------------------------------------------------------------------


def decide(e: Estimate, lo=-np.inf, hi=np.inf, rule: Rule = RULE) -> Decision:
    """Is the true value of `e` inside (lo, hi)? See the module docstring.

    With zero standard error (every seed equal) the bounds collapse onto the estimate: a
    value strictly inside is SUPPORTED, one on a limit is not.
    """
    est, se, df = np.broadcast_arrays(e.est, e.se, e.df)
    lo, hi = np.broadcast_to(np.asarray(lo, dtype=float), est.shape), np.broadcast_to(
        np.asarray(hi, dtype=float), est.shape)
    exact = ~(se > 0)
    safe_se = np.where(exact, 1.0, se)
    safe_df = np.where(exact | ~np.isfinite(df), 1.0, df)
    half = np.where(exact, 0.0, stats.t.ppf(1.0 - rule.alpha, safe_df) * safe_se)
    low, high = est - half, est + half
    with np.errstate(invalid="ignore"):
        p_lo = np.where(np.isfinite(lo), np.where(exact, np.where(est > lo, 0.0, 1.0),
                                                  stats.t.sf((est - lo) / safe_se, safe_df)), 0.0)
        p_hi = np.where(np.isfinite(hi), np.where(exact, np.where(est < hi, 0.0, 1.0),
                                                  stats.t.cdf((est - hi) / safe_se, safe_df)), 0.0)
    outcome = np.where((low > lo) & (high < hi), SUPPORTED,
                       np.where((high < lo) | (low > hi), CONTRADICTED, NOT_SHOWN))
    mde = np.where(exact, 0.0, (stats.t.ppf(1.0 - rule.alpha, safe_df)
                                + stats.t.ppf(rule.power, safe_df)) * safe_se)
    return Decision(*(_scalar(x) for x in (outcome, low, high, np.maximum(p_lo, p_hi), mde)))


@dataclass(frozen=True)
class VarianceRatio:
    """var(a) / var(b) with its one-sided F-test p-values."""

    ratio: np.ndarray
    p_greater: np.ndarray
    p_less: np.ndarray
    mde: np.ndarray
    """The true ratio the one-sided test detects with `Rule.power`."""


def variance_ratio(sd_a, n_a, sd_b, n_b, rule: Rule = RULE) -> VarianceRatio:
    """F-test of var(a) > var(b) (and of <), as for two normal samples."""
    sd_a, n_a, sd_b, n_b = (np.asarray(x, dtype=float) for x in (sd_a, n_a, sd_b, n_b))
    d1, d2 = n_a - 1.0, n_b - 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = sd_a**2 / sd_b**2
    ratio = np.where((sd_a == 0) & (sd_b == 0), 1.0, ratio)
    mde = stats.f.ppf(1.0 - rule.alpha, d1, d2) / stats.f.ppf(1.0 - rule.power, d1, d2)
    return VarianceRatio(*(_scalar(x) for x in (ratio, stats.f.sf(ratio, d1, d2),
                                                 stats.f.cdf(ratio, d1, d2), mde)))


def variance_outcome(v: VarianceRatio, rule: Rule = RULE):
    """SUPPORTED when var(a) > var(b) at alpha, CONTRADICTED when var(a) < var(b)."""
    return _scalar(np.where(np.asarray(v.p_greater) < rule.alpha, SUPPORTED,
                            np.where(np.asarray(v.p_less) < rule.alpha, CONTRADICTED, NOT_SHOWN)))


def holm(pvalues) -> np.ndarray:
    """Holm-adjusted p-values (NaN entries are left out of the family and stay NaN)."""
    p = np.asarray(pvalues, dtype=float)
    out = np.full(p.shape, np.nan)
    idx = np.flatnonzero(~np.isnan(p))
    m = idx.size
    if m == 0:
        return out
    order = idx[np.argsort(p[idx], kind="stable")]
    scaled = (m - np.arange(m)) * p[order]
    out[order] = np.minimum(1.0, np.maximum.accumulate(scaled))
    return out


def _scalar(x):
    x = np.asarray(x)
    if x.ndim:
        return x
    return x.item()


def fmt(x) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "nan"
    if isinstance(x, float) and math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if abs(x) >= 1000:
        return f"{x:,.0f}"
    if abs(x) >= 10:
        return f"{x:.1f}"
    return f"{x:.3f}"
