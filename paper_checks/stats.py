"""The statistical rule every seed comparison of `paper_checks` uses (docs/statistics.md).

Final performance of one seed is the mean of its final window: its last `final_evals` (3)
evaluations of the metric, counting only evaluations in the last `final_fraction` (a
quarter) of its steps (so a short run with few evaluations is not judged on its middle:
at the gpu scale, 6 evaluations over 5e6 steps, the window is the 4e6 and 5e6 points; at
the paper scale, 41 over 2e8, it is 1.9e8, 1.95e8 and 2e8). An arm (an experiment) is
summarised by the mean, the sample standard deviation (ddof = 1) and the number n of its
seeds' final values. Two arms are compared with a one-sided Welch t-test at `alpha` =
0.05; a threshold (0 for "makes progress", 0.2 for "under 20%") is an arm with zero
variance, which reduces Welch's test to a one-sample t-test with n - 1 degrees of freedom.

This module is pure: numbers in, numbers out. Reading run folders and figure CSVs lives
in `paper_checks.data`, the claims in `paper_checks.claims`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scipy.special import stdtr  # Student t CDF; lighter to import than scipy.stats


@dataclass(frozen=True)
class Rule:
    """The knobs of the rule; the defaults are the rule stated in docs/statistics.md."""

    final_evals: int = 3
    """Evaluations at the end of each seed's run that are averaged into its final value."""
    final_fraction: float = 0.25
    """Only evaluations in this last fraction of a run's steps belong to its final window."""
    alpha: float = 0.05
    """Level of every one-sided Welch test (no correction across claims)."""
    min_seeds: int = 2
    """Fewest seeds per arm a comparison needs (a standard deviation needs two)."""
    complete_fraction: float = 0.95
    """A run counts only if its last evaluation reached this fraction of the scale's steps."""
    min_speedup: float = 8.0
    """Figure 2: GPU-native over host-stepped training throughput, at least."""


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
        return f"{self.experiment} {self.metric} {_fmt(self.mean)} ± {_fmt(self.std)} (n={self.n})"


@dataclass(frozen=True)
class Welch:
    """One-sided Welch t-test of mean(a) - mean(b) > 0."""

    diff: float
    t: float
    df: float
    p_greater: float
    """P-value of H0: mean(a) <= mean(b) against mean(a) > mean(b)."""
    p_less: float
    """P-value of H0: mean(a) >= mean(b) against mean(a) < mean(b)."""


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
    n = len(finals)
    if n == 0:
        raise ValueError("no seeds to summarise")
    mean = sum(finals) / n
    std = math.sqrt(sum((v - mean) ** 2 for v in finals) / (n - 1)) if n > 1 else 0.0
    return Arm(experiment, metric, mean, std, n, source, finals)


def welch(a: Arm, b: Arm | float) -> Welch:
    """Welch's t-test of a against b (an arm, or a constant threshold) in both directions.

    With zero variance in both arms the t statistic is infinite (or zero for equal means):
    a strictly larger mean is then significant at any level, an equal one at none.
    """
    if isinstance(b, Arm):
        mean_b, var_b, n_b = b.mean, b.std**2 / b.n, b.n
    else:
        mean_b, var_b, n_b = float(b), 0.0, None
    var_a = a.std**2 / a.n
    diff = a.mean - mean_b
    se = math.sqrt(var_a + var_b)
    if se == 0.0:
        t = math.copysign(math.inf, diff) if diff != 0 else 0.0
        return Welch(diff, t, math.nan, 0.0 if diff > 0 else 1.0, 0.0 if diff < 0 else 1.0)
    denom = var_a**2 / (a.n - 1) if var_a > 0 else 0.0
    if var_b > 0:
        denom += var_b**2 / (n_b - 1)
    df = (var_a + var_b) ** 2 / denom
    t = diff / se
    return Welch(diff, t, df, float(stdtr(df, -t)), float(stdtr(df, t)))


def _fmt(x: float) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "nan"
    if abs(x) >= 1000:
        return f"{x:,.0f}"
    if abs(x) >= 10:
        return f"{x:.1f}"
    return f"{x:.3f}"
