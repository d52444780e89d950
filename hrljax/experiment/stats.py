"""Statistics for the convergence tables (scipy.stats underneath).

* :func:`mean_ci`: mean over runs with a 95 % percentile-bootstrap confidence interval
  (2000 resamples, seeded, so a table is reproducible); above ``BOOTSTRAP_MAX_N`` runs
  the bootstrap distribution of a mean is normal to within its own resampling noise and
  the normal-theory interval is used instead (the table's caption says so). For a share of
  runs (``share``: an indicator metric, such as did it succeed or was the policy optimal,
  read over one row, so that each run's value is 0 or 1 by construction) the interval is the
  exact binomial (Clopper-Pearson) one: a bootstrap of six runs that all failed is [0, 0],
  which no share of runs can be known to be from six. Values that merely happen to be 0 or 1
  (a count that was 0 in every run) keep the interval of their kind. An indicator read over
  several rows (``fraction``: each run's value is its share of rows, in [0, 1]) whose runs
  all sit at 1 (or all at 0) gets the same exact interval as n successes in n: for X in
  [0, 1], P(X = 1) <= E[X], so all n runs at 1 is at most as likely as n successes of a
  share E[X], and the binomial bound holds for the mean (rather than [1, 1], as if every
  row were known to succeed always).
* :func:`median_iqr`: median and quartiles of "episodes to a threshold", where a run
  that never reaches it is +inf (so the median is "never" when half the runs or more never
  do) and NaN means "not measured" (left out).
* :func:`two_sample`: Welch's t test and the Mann-Whitney U test between two sets of
  per-run values, as the papers test (two-sided).
* :func:`paired`: the paired t test and the Wilcoxon signed-rank test on the differences
  of matched runs (two-sided), for cells whose runs share their random numbers replicate
  by replicate (``experiment.pair_over``): the tests above treat such runs as
  independent and so lose the power the common random numbers give.
* :func:`holm`: Holm's step-down adjustment of a family of p values (Holm 1979), which
  keeps the chance of any false rejection in the family at the nominal level.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy import stats

BOOTSTRAP_MAX_N = 20_000
N_RESAMPLES = 2000
LEVEL = 0.95


@dataclass
class MeanCI:
    mean: float
    lo: float
    hi: float
    n: int
    method: str  # "bootstrap" | "normal" | "binomial" (a share of runs) | "exact" (all values equal) | "-" (n < 2)


def mean_ci(values, level: float = LEVEL, seed: int = 0, share: bool = False, fraction: bool = False) -> MeanCI:
    """The mean of the finite ``values`` (one per run) with its ``level`` interval, chosen as
    the module docstring says; ``share``: the values are a 0/1 indicator per run;
    ``fraction``: each value is a run's share of rows of a 0/1 indicator, in [0, 1]."""
    x = np.asarray(values, np.float64)
    x = x[np.isfinite(x)]
    n = len(x)
    if n == 0:
        return MeanCI(np.nan, np.nan, np.nan, 0, "-")
    m = float(x.mean())
    # each run 0 or 1: the mean is a share of runs (an OPCR); of fractions, every run at one
    # end of [0, 1], whose mean the same interval bounds (the module docstring)
    if (share and np.all((x == 0.0) | (x == 1.0))) or (fraction and (np.all(x == 0.0) or np.all(x == 1.0))):
        k = int(x.sum())  # one run too: a run that failed says the share is below 0.975, no more
        ci = stats.binomtest(k, n).proportion_ci(confidence_level=level, method="exact")
        return MeanCI(m, float(ci.low), float(ci.high), n, "binomial")
    if n == 1:
        return MeanCI(m, np.nan, np.nan, 1, "-")
    if np.all(x == x[0]):
        return MeanCI(m, m, m, n, "exact")
    if n > BOOTSTRAP_MAX_N:
        half = stats.norm.ppf(0.5 + level / 2) * x.std(ddof=1) / np.sqrt(n)
        return MeanCI(m, m - half, m + half, n, "normal")
    res = stats.bootstrap((x,), np.mean, n_resamples=N_RESAMPLES, confidence_level=level, method="percentile",
                          vectorized=True, batch=max(1, int(4e6 // n)), random_state=np.random.default_rng(seed))
    return MeanCI(m, float(res.confidence_interval.low), float(res.confidence_interval.high), n, "bootstrap")


@dataclass
class MedianIQR:
    median: float
    q25: float
    q75: float
    reached: float  # share of runs that reached the threshold
    n: int


def _quantile(sorted_x: np.ndarray, q: float) -> float:
    """numpy's default (linear) quantile, except that a point between a finite value and
    +inf is +inf (numpy would give NaN or a meaningless finite number there)."""
    pos = q * (len(sorted_x) - 1)
    lo, hi = sorted_x[int(np.floor(pos))], sorted_x[int(np.ceil(pos))]
    return float(hi) if np.isinf(hi) else float(lo + (pos - np.floor(pos)) * (hi - lo))


def median_iqr(values) -> MedianIQR:
    x = np.asarray(values, np.float64)
    x = np.sort(x[~np.isnan(x)])
    n = len(x)
    if n == 0:
        return MedianIQR(np.nan, np.nan, np.nan, np.nan, 0)
    q25, med, q75 = (_quantile(x, q) for q in (0.25, 0.5, 0.75))
    return MedianIQR(med, q25, q75, float(np.isfinite(x).mean()), n)


@dataclass
class TwoSample:
    mean_a: float
    mean_b: float
    n_a: int
    n_b: int
    welch_t: float
    welch_p: float
    mwu_u: float
    mwu_p: float

    def p_greater(self) -> float:
        """The probability that a random value of a exceeds a random value of b, ties counting
        half: Mann-Whitney's U over n_a n_b (the common-language effect size), the direction
        its test reads, which the means need not share (a long tail, a placeholder for runs
        that never reach a threshold)."""
        return self.mwu_u / (self.n_a * self.n_b) if self.n_a and self.n_b else np.nan


def two_sample(a, b) -> TwoSample:
    """Welch's t and Mann-Whitney U tests (two-sided) between the finite values of ``a`` and
    ``b`` (one per run); NaN p values where either side has fewer than two."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if len(a) < 2 or len(b) < 2:
        return TwoSample(float(np.mean(a)) if len(a) else np.nan, float(np.mean(b)) if len(b) else np.nan,
                         len(a), len(b), np.nan, np.nan, np.nan, np.nan)
    with warnings.catch_warnings():  # near-identical samples: scipy warns, the p value is still right
        warnings.simplefilter("ignore", RuntimeWarning)
        if np.ptp(np.concatenate([a, b])) == 0:
            t, tp = 0.0, 1.0
        else:
            t, tp = stats.ttest_ind(a, b, equal_var=False)
        u, up = stats.mannwhitneyu(a, b, alternative="two-sided")
    return TwoSample(float(a.mean()), float(b.mean()), len(a), len(b), float(t), float(tp), float(u), float(up))


@dataclass
class Paired:
    n: int  # matched pairs with both values finite
    mean_diff: float  # mean of a - b
    t: float
    t_p: float
    wilcoxon_p: float


def paired(a, b) -> Paired:
    """Paired tests on ``a[i] - b[i]``; pairs with a non-finite value on either side are left out."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    if a.shape != b.shape:
        raise ValueError(f"paired samples must be matched one to one, got {a.shape} and {b.shape}")
    keep = np.isfinite(a) & np.isfinite(b)
    d = a[keep] - b[keep]
    n = len(d)
    if n < 2:
        return Paired(n, float(d.mean()) if n else np.nan, np.nan, np.nan, np.nan)
    if np.all(d == 0):  # the same value in every pair (e.g. both conditions always succeed)
        return Paired(n, 0.0, 0.0, 1.0, 1.0)
    with warnings.catch_warnings():  # ties and zero differences: scipy warns, the p values stand
        warnings.simplefilter("ignore", (RuntimeWarning, UserWarning))
        wp = stats.wilcoxon(d).pvalue
        if np.all(d == d[0]):  # one common non-zero difference: no spread, t is infinite and its
            # p of 0 would claim certainty from any n; the signed-rank test's exact p stands in
            t, tp = float(np.copysign(np.inf, d[0])), float(wp)
        else:
            t, tp = stats.ttest_rel(a[keep], b[keep])
    return Paired(n, float(d.mean()), float(t), float(tp), float(wp))


def holm(pvalues) -> np.ndarray:
    """Holm's step-down adjusted p values: with the m finite p values in increasing order
    p_(1) <= ... <= p_(m), p~_(i) = max_{j <= i} min(1, (m - j + 1) p_(j)). Rejecting
    every hypothesis with p~ <= alpha keeps the family-wise error rate at alpha whatever
    the dependence between the tests. NaN (no test) stays NaN and is not counted in m."""
    p = np.asarray(pvalues, np.float64)
    out = np.full(p.shape, np.nan)
    idx = np.flatnonzero(np.isfinite(p))
    order = idx[np.argsort(p[idx], kind="stable")]
    m = len(order)
    scaled = np.minimum(1.0, (m - np.arange(m)) * p[order])
    out[order] = np.maximum.accumulate(scaled)
    return out
