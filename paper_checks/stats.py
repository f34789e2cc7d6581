"""The statistical rule of `paper_checks` (docs/statistics.md is its one description).

Final performance of one seed is the mean of its final window: its last `final_evals` (3)
evaluations of the metric, counting only evaluations in the last `final_fraction` (a
quarter) of its steps. An arm (an experiment) is the mean, sample standard deviation
(ddof = 1) and count of its seeds' final values, on the metric's analysis scale (the
log for ratios, `LOG_METRICS`).

Every claim about means is one question: does the true value of an estimate lie in an
interval (lo, hi)? The estimate is a difference of two arms' means (Welch: unequal
variances, Welch-Satterthwaite degrees of freedom) or one arm's mean (one-sample t,
n - 1 degrees of freedom). With the one-sided (1 - alpha) confidence bounds L and U:

- SUPPORTED when L > lo and U < hi (for a two-sided interval this is TOST);
- CONTRADICTED when U < lo or L > hi (the whole interval lies on the other side);
- NOT SHOWN otherwise.

No interval is narrower than the evaluation can resolve: each arm's standard deviation is
at least its metric's floor (`floor_sd`: the binomial standard error of the episodes
behind a seed's success rate, and documented floors for the other metrics). An estimate
with no uncertainty at all decides nothing (NOT SHOWN, no p-value).

The functions take numpy arrays (or floats) and broadcast, so `paper_checks.power` and
the tests run the very rule the claims use, over many synthetic worlds at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from repro.contracts import CLAIM_OUTCOMES as OUTCOMES

SUPPORTED, CONTRADICTED, NOT_SHOWN, NOT_TESTABLE = OUTCOMES

MULTIPLICITY = ("bh", "holm", "none")


@dataclass(frozen=True)
class Rule:
    """The knobs of the rule; the defaults are the rule stated in docs/statistics.md."""

    final_evals: int = 3
    """Evaluations at the end of each seed's run that are averaged into its final value."""
    final_fraction: float = 0.25
    """Only evaluations in this last fraction of a run's steps belong to its final window."""
    alpha: float = 0.05
    """Error rate of every one-sided bound (a two-sided interval is two such bounds: TOST),
    and the level of the family's multiplicity rule."""
    power: float = 0.8
    """Power at which the minimum detectable effect is stated."""
    min_seeds: int = 2
    """Fewest usable seeds per arm a test needs (a standard deviation needs two)."""
    multiplicity: str = "bh"
    """How the directional claims of one run are decided together: "bh"
    (Benjamini-Hochberg, the rule), "holm", or "none" (each at `alpha`, for comparison)."""

    def __post_init__(self):
        if self.multiplicity not in MULTIPLICITY:
            raise ValueError(f"multiplicity {self.multiplicity!r}; allowed: {MULTIPLICITY}")


RULE = Rule()

# -- floors: what one evaluation can resolve ----------------------------------------------

RATE_METRICS = ("success", "easy_success")
"""Fractions of evaluation episodes: binomial over the episodes behind a seed's value."""
ACCURACY_METRICS = ("critic_accuracy", "shortcut_accuracy")
"""Fractions of a critic batch's rows: binomial over `CRITIC_ROWS` rows per evaluation."""
LOG_METRICS = ("distance_ratio", "raw_distance_ratio")
"""Positive ratios, analysed on the log scale (a ratio's spread is multiplicative)."""
CRITIC_ROWS = 1024
"""Rows of one critic batch (the CRL batch size of the paper and of this package); a
chunk averages many batches, so one batch per evaluation is a lower bound on the rows."""
LOG_FLOOR = 0.05
"""Floor on the standard deviation of a ratio's log: 5%, the batch-to-batch variation of
the raw-space distance ratio measured at initialisation (127 +- 9, 2.9 +- 0.2,
1.79 +- 0.05: 3-7%; docs/agents_reference.md)."""
REWARD_FLOOR = 0.01
"""Reward: 1% of |mean| per seed. metrics.csv does not record the episodes' spread of
returns, so this is a stated resolution rather than a measured one: two arms within 1% of
each other in reward are a tie, whatever their seeds say."""


def binomial_sd(p, count):
    """Standard error of a rate measured on `count` trials, never zero: p is shrunk to
    (p count + 2) / (count + 4) first (Agresti-Coull), so a rate of 0 or 1 still has the
    width a finite number of episodes leaves (at 384 episodes and p = 0: 0.0036)."""
    p, count = np.asarray(p, dtype=float), np.asarray(count, dtype=float)
    shrunk = (np.clip(p, 0.0, 1.0) * count + 2.0) / (count + 4.0)
    return np.sqrt(shrunk * (1.0 - shrunk) / count)


def floor_sd(metric: str, mean, episodes: int, evals) -> np.ndarray:
    """The smallest per-seed standard deviation the evaluation can resolve for `metric`,
    on its analysis scale (`mean` on that scale too), for a seed's final value averaged
    over `evals` evaluations of `episodes` episodes each. 0 for a metric without one."""
    mean, evals = np.asarray(mean, dtype=float), np.asarray(evals, dtype=float)
    if metric in RATE_METRICS:
        return binomial_sd(mean, episodes * evals)
    if metric in ACCURACY_METRICS:
        return binomial_sd(mean, CRITIC_ROWS * evals)
    if metric in LOG_METRICS:
        return np.full(mean.shape, LOG_FLOOR)
    if metric == "reward":
        return REWARD_FLOOR * np.abs(mean)
    return np.zeros(mean.shape)


def on_scale(metric: str, values) -> np.ndarray:
    """Values on the metric's analysis scale: the log for `LOG_METRICS` (NaN where <= 0)."""
    v = np.asarray(values, dtype=float)
    if metric in LOG_METRICS:
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(v > 0, np.log(np.where(v > 0, v, 1.0)), np.nan)
    return v


def from_scale(metric: str, x):
    """The inverse of `on_scale` (a geometric mean for `LOG_METRICS`)."""
    if metric in LOG_METRICS:
        with np.errstate(over="ignore"):
            return _scalar(np.exp(np.asarray(x, dtype=float)))
    return x


# -- arms ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Arm:
    """Final performance of one experiment on one metric, summarised over seeds.

    `mean` and `std` are on the metric's analysis scale (`on_scale`: the log of a ratio);
    `values` are the seeds' final values as measured."""

    experiment: str
    metric: str
    mean: float
    std: float
    """Sample standard deviation over seeds (ddof = 1), on the analysis scale."""
    n: int
    source: str = ""
    """Where the numbers come from: "runs" (per-seed folders) or a figure CSV's name."""
    values: tuple[float, ...] = ()
    """Per-seed final values, when read from run folders."""
    evals: int = 1
    """Evaluations averaged into each seed's final value (the fewest over the seeds)."""
    seeds: tuple[int, ...] = ()
    """The seeds used, when read from run folders."""

    @property
    def log(self) -> bool:
        return self.metric in LOG_METRICS

    @property
    def level(self) -> float:
        """The mean on the metric's own scale (the geometric mean of a ratio)."""
        return float(from_scale(self.metric, self.mean))

    def describe(self) -> str:
        if self.log:
            return (f"{self.experiment} {self.metric} {fmt(self.level)} (geometric) x/÷ "
                    f"{fmt(math.exp(min(self.std, 700.0)))} (n={self.n})")
        return f"{self.experiment} {self.metric} {fmt(self.mean)} ± {fmt(self.std)} (n={self.n})"


def safe_mean_std(values, axis=-1):
    """Mean and sample std (ddof = 1; 0 for one value) that never overflow: the values are
    divided by their largest magnitude first (a ratio of 1e308 has a finite mean)."""
    v = np.asarray(values, dtype=float)
    scale = np.max(np.abs(v), axis=axis, keepdims=True)
    scale = np.where((scale > 0) & np.isfinite(scale), scale, 1.0)
    u = v / scale
    mean = np.mean(u, axis=axis, keepdims=True)
    n = v.shape[axis]
    sd = np.sqrt(np.sum((u - mean) ** 2, axis=axis, keepdims=True) / (n - 1)) if n > 1 else 0.0 * mean
    return (np.squeeze(mean * scale, axis=axis), np.squeeze(sd * scale, axis=axis))


def safe_mean(values) -> float:
    """The mean of a 1-d sequence, without overflow (`safe_mean_std`)."""
    return float(safe_mean_std(np.asarray(values, dtype=float))[0])


def summarise(experiment: str, metric: str, finals, source: str = "runs", evals: int = 1,
              seeds=()) -> Arm:
    """Mean, sample std (ddof = 1; 0 for a single seed) and n of per-seed final values, on
    the metric's analysis scale; every value must be finite (and positive for a ratio)."""
    finals = tuple(float(v) for v in finals)
    if not finals:
        raise ValueError("no seeds to summarise")
    x = on_scale(metric, finals)
    if not np.isfinite(x).all():
        raise ValueError(f"{experiment} {metric}: values without a finite {'log' if metric in LOG_METRICS else 'value'}: {finals}")
    mean, std = safe_mean_std(x)
    return Arm(experiment, metric, float(mean), float(std), len(finals), source, finals, int(evals),
               tuple(seeds))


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
    return safe_mean(final_window(steps, values, rule))


# -- estimates ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Estimate:
    """A quantity with its standard error and degrees of freedom (arrays broadcast)."""

    est: np.ndarray
    se: np.ndarray
    df: np.ndarray


def floored(sd, floor) -> np.ndarray:
    """The standard deviation an arm is judged with: its seeds' spread, or the floor of
    what the evaluation resolves when the seeds agree more closely than that."""
    return np.maximum(np.asarray(sd, dtype=float), np.asarray(floor, dtype=float))


def one_sample(mean, sd, n, floor=0.0) -> Estimate:
    """The mean of one arm: standard error max(sd, floor) / sqrt(n), n - 1 degrees of freedom."""
    mean, n = np.asarray(mean, dtype=float), np.asarray(n, dtype=float)
    return Estimate(mean, floored(sd, floor) / np.sqrt(n), n - 1.0)


def welch(mean_a, sd_a, n_a, mean_b, sd_b, n_b, floor_a=0.0, floor_b=0.0) -> Estimate:
    """mean(a) - mean(b) with Welch's standard error and Welch-Satterthwaite df.

    Finite-safe: no square of a standard error is formed (hypot, and df from the ratio
    of the two standard errors), so spreads of 1e200 give a finite answer."""
    mean_a, n_a, mean_b, n_b = (np.asarray(x, dtype=float) for x in (mean_a, n_a, mean_b, n_b))
    se_a, se_b = floored(sd_a, floor_a) / np.sqrt(n_a), floored(sd_b, floor_b) / np.sqrt(n_b)
    se = np.hypot(se_a, se_b)
    big = np.maximum(se_a, se_b)
    with np.errstate(divide="ignore", invalid="ignore"):
        ra, rb = se_a / np.where(big > 0, big, 1.0), se_b / np.where(big > 0, big, 1.0)
        df = (ra**2 + rb**2) ** 2 / (ra**4 / (n_a - 1) + rb**4 / (n_b - 1))
    df = np.where(big > 0, df, np.minimum(n_a, n_b) - 1.0)
    with np.errstate(over="ignore", invalid="ignore"):
        est = np.where(np.isfinite(mean_a - mean_b), mean_a - mean_b,
                       np.sign(mean_a - mean_b) * np.inf)
    return Estimate(est, se, df)


def seeds_to_detect(gap, sd_a, sd_b, rule: "Rule" = None, floor_a=0.0, floor_b=0.0,
                    most: int = 1000) -> int | None:
    """Seeds per arm (the same for both) at which a difference `gap` away from the claim's
    limit is detectable with power `rule.power` by the one-sided Welch bound at `rule.alpha`,
    the arms' spreads staying as measured: the smallest n whose minimum detectable effect
    (`decide`'s mde) is at most `gap`. None when `gap` <= 0 (the observed difference is on
    the limit's wrong side: no seed count makes it so) or more than `most` would be needed."""
    rule = rule or RULE
    if not gap > 0:
        return None
    for n in range(2, most + 1):
        e = welch(0.0, sd_a, n, 0.0, sd_b, n, floor_a, floor_b)
        mde = (stats.t.ppf(1.0 - rule.alpha, e.df) + stats.t.ppf(rule.power, e.df)) * e.se
        if mde <= gap:
            return n
    return None


# -- the decision ------------------------------------------------------------------------


@dataclass(frozen=True)
class Decision:
    """The outcome of asking whether an estimate lies in (lo, hi), at the per-claim level."""

    outcome: np.ndarray
    """SUPPORTED, CONTRADICTED or NOT SHOWN (a string array, or a str for scalars)."""
    low: np.ndarray
    """One-sided (1 - alpha) lower confidence bound."""
    high: np.ndarray
    """One-sided (1 - alpha) upper confidence bound."""
    p: np.ndarray
    """P-value of the claim (of SUPPORTED): the larger p of the one-sided test at each
    finite limit; NaN where the estimate has no uncertainty (it decides nothing)."""
    mde: np.ndarray
    """Distance from the limit the true value needs to be SUPPORTED with `Rule.power`."""
    p_contra: np.ndarray = np.nan
    """P-value of CONTRADICTED: the smaller p of the one-sided tests beyond each limit."""


def decide(e: Estimate, lo=-np.inf, hi=np.inf, rule: Rule = RULE) -> Decision:
    """Is the true value of `e` inside (lo, hi)? See the module docstring.

    An estimate with zero (or non-finite) standard error, or a non-finite value, is NOT
    SHOWN with no p-value: the floors keep this for data nothing can resolve.
    """
    est, se, df = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (e.est, e.se, e.df)))
    lo, hi = (np.broadcast_to(np.asarray(x, dtype=float), est.shape) for x in (lo, hi))
    usable = (se > 0) & np.isfinite(se) & np.isfinite(est) & (df > 0)
    s = np.where(usable, se, 1.0)
    d = np.where(usable & np.isfinite(df), df, np.where(usable, 1e6, 1.0))
    x = np.where(usable, est, 0.0)
    t_a = stats.t.ppf(1.0 - rule.alpha, d)
    low = np.where(usable, x - t_a * s, np.nan)
    high = np.where(usable, x + t_a * s, np.nan)
    fin_lo, fin_hi = np.isfinite(lo), np.isfinite(hi)
    z_lo = np.where(fin_lo, (x - np.where(fin_lo, lo, 0.0)) / s, 0.0)
    z_hi = np.where(fin_hi, (x - np.where(fin_hi, hi, 0.0)) / s, 0.0)
    p_lo = np.where(fin_lo, stats.t.sf(z_lo, d), 0.0)  # H0: value <= lo
    p_hi = np.where(fin_hi, stats.t.cdf(z_hi, d), 0.0)  # H0: value >= hi
    c_lo = np.where(fin_lo, stats.t.cdf(z_lo, d), 1.0)  # H0: value >= lo (against "below lo")
    c_hi = np.where(fin_hi, stats.t.sf(z_hi, d), 1.0)  # H0: value <= hi (against "above hi")
    p = np.where(usable, np.maximum(p_lo, p_hi), np.nan)
    p_contra = np.where(usable, np.minimum(c_lo, c_hi), np.nan)
    outcome = np.where(usable & (low > lo) & (high < hi), SUPPORTED,
                       np.where(usable & ((high < lo) | (low > hi)), CONTRADICTED, NOT_SHOWN))
    mde = np.where(usable, (t_a + stats.t.ppf(rule.power, d)) * s, np.nan)
    return Decision(*(_scalar(v) for v in (outcome, low, high, p, mde, p_contra)))


@dataclass(frozen=True)
class VarianceRatio:
    """var(a) / var(b) with its one-sided F-test p-values."""

    ratio: np.ndarray
    p_greater: np.ndarray
    p_less: np.ndarray
    mde: np.ndarray
    """The true ratio the one-sided test detects with `Rule.power`."""
    resolved: np.ndarray = True
    """Both arms' seeds spread beyond the evaluation's floor (else the test decides nothing)."""


def variance_ratio(sd_a, n_a, sd_b, n_b, rule: Rule = RULE, floor_a=0.0, floor_b=0.0) -> VarianceRatio:
    """F-test of var(a) > var(b) (and of <), as for two normal samples.

    An arm whose seeds agree within its floor (all at 0 success, two tied seeds) has no
    measured variance: such a comparison is not `resolved` and has no p-value."""
    sd_a, n_a, sd_b, n_b = (np.asarray(x, dtype=float) for x in (sd_a, n_a, sd_b, n_b))
    d1, d2 = n_a - 1.0, n_b - 1.0
    resolved = (sd_a > np.asarray(floor_a)) & (sd_b > np.asarray(floor_b)) & (sd_b > 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ratio = np.where(resolved, (sd_a / np.where(sd_b > 0, sd_b, 1.0)) ** 2, np.nan)
    r = np.where(resolved, ratio, 1.0)
    mde = stats.f.ppf(1.0 - rule.alpha, d1, d2) / stats.f.ppf(1.0 - rule.power, d1, d2)
    p_greater = np.where(resolved, stats.f.sf(r, d1, d2), np.nan)
    p_less = np.where(resolved, stats.f.cdf(r, d1, d2), np.nan)
    return VarianceRatio(*(_scalar(x) for x in (ratio, p_greater, p_less, mde, resolved)))


def variance_outcome(v: VarianceRatio, rule: Rule = RULE):
    """SUPPORTED when var(a) > var(b) at alpha, CONTRADICTED when var(a) < var(b)."""
    pg, pl = np.asarray(v.p_greater), np.asarray(v.p_less)
    with np.errstate(invalid="ignore"):
        return _scalar(np.where(pg < rule.alpha, SUPPORTED, np.where(pl < rule.alpha, CONTRADICTED,
                                                                     NOT_SHOWN)))


# -- multiplicity ------------------------------------------------------------------------


def holm(pvalues) -> np.ndarray:
    """Holm-adjusted p-values along the last axis (NaN entries are left out of the family
    and stay NaN)."""
    return _adjust(pvalues, "holm")


def bh(pvalues) -> np.ndarray:
    """Benjamini-Hochberg adjusted p-values along the last axis (NaN entries are left out
    of the family and stay NaN): q_(i) = min over j >= i of m p_(j) / j."""
    return _adjust(pvalues, "bh")


def adjust(pvalues, method: str) -> np.ndarray:
    """`bh`, `holm`, or the p-values themselves ("none")."""
    if method == "none":
        return np.asarray(pvalues, dtype=float).copy()
    return _adjust(pvalues, method)


def _adjust(pvalues, method: str) -> np.ndarray:
    p = np.asarray(pvalues, dtype=float)
    flat = p.reshape(-1, p.shape[-1]) if p.ndim else p.reshape(1, 1)
    out = np.full(flat.shape, np.nan)
    for row in range(flat.shape[0]):
        idx = np.flatnonzero(~np.isnan(flat[row]))
        m = idx.size
        if m == 0:
            continue
        order = idx[np.argsort(flat[row, idx], kind="stable")]
        ranked = flat[row, order]
        if method == "holm":
            adj = np.maximum.accumulate((m - np.arange(m)) * ranked)
        elif method == "bh":
            adj = np.minimum.accumulate((m * ranked / np.arange(1, m + 1))[::-1])[::-1]
        else:
            raise ValueError(f"unknown method {method!r}")
        out[row, order] = np.minimum(1.0, adj)
    return out.reshape(p.shape) if p.ndim else out[0, 0]


def _scalar(x):
    x = np.asarray(x)
    if x.ndim:
        return x
    return x.item()


def fmt(x) -> str:
    if x is None:
        return "nan"
    x = float(x)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if abs(x) >= 1e6:
        return f"{x:.3g}"
    if abs(x) >= 1000:
        return f"{x:,.0f}"
    if abs(x) >= 10:
        return f"{x:.1f}"
    return f"{x:.3f}"
