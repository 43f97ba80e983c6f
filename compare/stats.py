"""Statistics the checks and the benchmark share: intervals, spreads, fits, correlations, fronts."""
from __future__ import annotations

import enum
import math

import numpy as np


def wilson(k: int, n: int) -> tuple:
    """95% Wilson score interval for a proportion k/n, in percent (scipy's ``binomtest(...).proportion_ci``);
    (nan, nan) for n = 0."""
    from scipy.stats import binomtest

    if n == 0:
        return (math.nan, math.nan)
    interval = binomtest(int(k), int(n)).proportion_ci(0.95, method="wilson")
    return (100 * float(interval.low), 100 * float(interval.high))


def spread(values) -> dict:
    """Median, min and max of repeated measurements."""
    values = np.asarray(values, dtype=np.float64)
    return {"median": float(np.median(values)), "min": float(values.min()), "max": float(values.max())}


def linfit(x, y) -> dict:
    """Least-squares line y = slope * x + intercept, with R^2 (nan where it cannot be fitted)."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if len(x) < 2 or np.ptp(x) == 0:
        return {"slope": float("nan"), "intercept": float("nan"), "r2": float("nan"), "points": len(x)}
    slope, intercept = np.polyfit(x, y, 1)
    resid = y - (slope * x + intercept)
    ss = np.sum((y - y.mean()) ** 2)
    r2 = 1.0 - np.sum(resid**2) / ss if ss > 0 else 1.0
    return {"slope": float(slope), "intercept": float(intercept), "r2": float(r2), "points": int(len(x))}


def correlation(x, y) -> dict:
    """Spearman and Pearson correlation (nan for fewer than 3 points or a constant series)."""
    from scipy import stats

    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if len(x) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return {"spearman": float("nan"), "pearson": float("nan")}
    return {"spearman": float(stats.spearmanr(x, y)[0]), "pearson": float(stats.pearsonr(x, y)[0])}


def pareto(points):
    """Indices of the non-dominated points of (time, error) pairs, both minimised."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], np.inf
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


def bootstrap_median_ci(groups, resamples: int = 1000, seed: int = 0, level: float = 0.95) -> tuple:
    """Percentile bootstrap interval of the median of grouped samples.

    ``groups`` is a list of lists (e.g. the repeats of each process): each
    resample draws the groups with replacement, then values within each drawn
    group, so variation between groups counts as well as within them.
    """
    return bootstrap_ci(groups, np.median, resamples, seed, level)


def bootstrap_ci(groups, statistic, resamples: int = 1000, seed: int = 0, level: float = 0.95) -> tuple:
    """Percentile bootstrap interval of ``statistic`` (of one array of values) over grouped samples,
    resampled as :func:`bootstrap_median_ci` does: the groups, then the values within each."""
    groups = [np.asarray(g, dtype=np.float64) for g in groups if len(g)]
    if not groups:
        return (math.nan, math.nan)
    rng = np.random.default_rng(seed)
    values = np.empty(resamples)
    for k in range(resamples):
        picked = [groups[i] for i in rng.integers(0, len(groups), len(groups))]
        values[k] = statistic(np.concatenate([g[rng.integers(0, len(g), len(g))] for g in picked]))
    tail = 100 * (1 - level) / 2
    return (float(np.percentile(values, tail)), float(np.percentile(values, 100 - tail)))


# ---------------------------------------------------------------- processes as the unit of replication
#
# A timed case runs in k fresh processes with a few repeats each. Repeats inside one process share its
# layout, JIT and frequency, so they are not independent draws: the process is the unit. Each process
# contributes its median; intervals and tests are on those k medians, in log space (a time is positive
# and its spread multiplicative), with Student's t (scipy), which holds its level for k >= 5 or so where
# a percentile bootstrap of k values does not.


def process_medians(groups) -> np.ndarray:
    """The median of each non-empty group (a process's repeats)."""
    return np.array([np.median(np.asarray(g, dtype=np.float64)) for g in groups if len(g)])


def log_t_interval(medians, level: float = 0.95) -> tuple:
    """Geometric mean of positive process medians (the last axis) and its two-sided ``level`` Student t
    interval (scipy's, on the logs): ``(center, low, high)``, arrays over the leading axes."""
    from scipy import stats

    logs = np.log(np.asarray(medians, dtype=np.float64))
    found = stats.ttest_1samp(logs, 0.0, axis=-1).confidence_interval(level)
    return np.exp(logs.mean(axis=-1)), np.exp(found.low), np.exp(found.high)


def center_interval(groups, level: float = 0.95) -> dict:
    """The typical process's time and its interval, from grouped repeats.

    Returns ``center`` (the geometric mean of the process medians), ``ci`` (its two-sided ``level``
    t interval, :func:`log_t_interval`; nan below 2 processes), ``processes``,
    ``between_cv`` (the standard deviation of the log process medians: the spread between processes,
    as a fraction) and ``within_cv`` (the median over processes of the standard deviation of the log
    repeats, nan with one repeat a process).
    """
    medians = process_medians(groups)
    if not len(medians) or np.any(medians <= 0):
        return {"center": math.nan, "ci": [math.nan, math.nan], "processes": int(len(medians)),
                "between_cv": math.nan, "within_cv": math.nan}
    center, low, high = log_t_interval(medians, level) if len(medians) >= 2 else (
        np.exp(np.log(medians).mean()), math.nan, math.nan)
    between = float(np.std(np.log(medians), ddof=1)) if len(medians) >= 2 else math.nan
    within = [np.std(np.log(np.asarray(g, dtype=np.float64)), ddof=1) for g in groups if len(g) >= 2]
    return {"center": float(center), "ci": [float(low), float(high)], "processes": int(len(medians)),
            "between_cv": between, "within_cv": float(np.median(within)) if within else math.nan}


def paired_ratio(a, b, level: float = 0.95) -> dict:
    """Positive ``a`` against ``b`` measured in pairs (one of each per process, the same process): the ratio of
    their geometric means, which is the geometric mean of the pairs' ratios, with its two-sided ``level``
    Student t interval over the pairs' log ratios (:func:`log_t_interval`). Pairing cancels what moves a whole
    process (its layout, its frequency, its neighbours), so the interval holds the spread of the ratio alone.

    Returns ``ratio``, ``ci`` (nan below two pairs), ``processes``, ``log_sd`` (the standard deviation of the
    log ratios) and ``covers_one``: whether the interval holds 1, i.e. no difference is shown (None where there
    is no interval).
    """
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(f"pass one value of each per process, paired: got shapes {a.shape} and {b.shape}")
    out = {"ratio": math.nan, "ci": [math.nan, math.nan], "processes": int(len(a)), "log_sd": math.nan,
           "covers_one": None}
    if not len(a) or np.any(a <= 0) or np.any(b <= 0):
        return out
    ratios = a / b
    if len(a) < 2:
        return {**out, "ratio": float(ratios[0])}
    center, low, high = log_t_interval(ratios, level)
    return {**out, "ratio": float(center), "ci": [float(low), float(high)],
            "log_sd": float(np.std(np.log(ratios), ddof=1)), "covers_one": bool(low <= 1.0 <= high)}


def two_samples(a, b, margin: float, level: float = 0.95) -> dict:
    """Positive process medians ``a`` against ``b`` (the last axis; leading axes are many comparisons at
    once): the raw p-values of a difference beyond the margin and of equivalence within it, the ratio of
    geometric means and its Welch ``level`` interval. All from scipy.stats.

    The difference is one a reader can rely on in a second run: a / b outside
    ``[1 / (1 + margin), 1 + margin]``, not merely away from 1 (a 5% lead that a machine's state can
    reverse is no finding). Its p-value is two one-sided Mann-Whitney U tests (exact for small samples)
    on the margin-shifted medians, a (1 + margin) < b (faster) and a > b (1 + margin) (slower): twice the
    smaller p, at most 1. Equivalence is TOST: two one-sided Welch t-tests on the logs that a / b lies
    inside that band, the larger p."""
    from scipy import stats

    la, lb = np.log(np.asarray(a, dtype=np.float64)), np.log(np.asarray(b, dtype=np.float64))
    delta = math.log1p(margin)
    found = stats.ttest_ind(la, lb, equal_var=False, axis=-1).confidence_interval(level)
    lower = stats.ttest_ind(la, lb - delta, equal_var=False, alternative="greater", axis=-1).pvalue
    upper = stats.ttest_ind(la, lb + delta, equal_var=False, alternative="less", axis=-1).pvalue
    faster = stats.mannwhitneyu(la + delta, lb, alternative="less", axis=-1).pvalue
    slower = stats.mannwhitneyu(la, lb + delta, alternative="greater", axis=-1).pvalue
    return {"p_difference": np.minimum(1.0, 2 * np.minimum(faster, slower)),
            "p_equivalence": np.maximum(lower, upper), "ratio": np.exp(la.mean(axis=-1) - lb.mean(axis=-1)),
            "ratio_ci": (np.exp(found.low), np.exp(found.high))}


def paired_difference(a, b, margin: float, level: float = 0.95) -> dict:
    """Positive ``a`` against ``b`` in pairs (one of each per round: the same stretch of the machine's time), as
    :func:`two_cases` reports two samples: the ratio (the geometric mean of the pairs' ratios) with its Student t
    ``level`` interval, ``p_difference`` and ``p_equivalence``. The difference is one beyond the margin: one-sided
    t-tests on the pairs' log ratios, a (1 + margin) < b (faster) and a > b (1 + margin) (slower), twice the
    smaller p, at most 1; equivalence is TOST on the same logs, the larger p. Pairing by round cancels what moves
    a whole round (the machine's state drifting over minutes), which unpaired tests would count as noise.
    Fewer than two pairs, or pairs whose ratios do not vary: every p-value 1 (nothing decided)."""
    from scipy import stats

    found = paired_ratio(a, b, level)
    out = {"processes": [found["processes"]] * 2, "p_difference": 1.0, "p_equivalence": 1.0,
           "ratio": found["ratio"], "ratio_ci": found["ci"], "margin": margin, "test": "paired t on log ratios"}
    if found["processes"] < 2 or not np.isfinite(found["log_sd"]) or found["log_sd"] == 0:
        return out
    logs = np.log(np.asarray(a, dtype=np.float64) / np.asarray(b, dtype=np.float64))
    delta = math.log1p(margin)
    faster = stats.ttest_1samp(logs + delta, 0.0, alternative="less").pvalue
    slower = stats.ttest_1samp(logs - delta, 0.0, alternative="greater").pvalue
    inside = max(stats.ttest_1samp(logs + delta, 0.0, alternative="greater").pvalue,
                 stats.ttest_1samp(logs - delta, 0.0, alternative="less").pvalue)
    return {**out, "p_difference": float(min(1.0, 2 * min(faster, slower))), "p_equivalence": float(inside)}


def two_cases(a_groups, b_groups, margin: float, level: float = 0.95) -> dict:
    """Case a against case b, each a list of processes' repeats: :func:`two_samples` of their process
    medians, as plain numbers with ``processes`` and ``margin``.

    Fewer than two processes a side: every p-value is 1 (nothing decided) and the interval nan.
    """
    a, b = process_medians(a_groups), process_medians(b_groups)
    out = {"processes": [int(len(a)), int(len(b))], "p_difference": 1.0, "p_equivalence": 1.0,
           "ratio": math.nan, "ratio_ci": [math.nan, math.nan], "margin": margin}
    if not (len(a) and len(b)) or np.any(a <= 0) or np.any(b <= 0):
        return out
    if len(a) < 2 or len(b) < 2:
        return {**out, "ratio": float(np.exp(np.log(a).mean() - np.log(b).mean()))}
    found = two_samples(a, b, margin, level)
    return {**out, "p_difference": float(found["p_difference"]), "p_equivalence": float(found["p_equivalence"]),
            "ratio": float(found["ratio"]), "ratio_ci": [float(v) for v in found["ratio_ci"]]}


def against_goal(ratios, goal: float, level: float = 0.95) -> dict:
    """Positive ratios (one per repeat) against a goal for their typical value: the geometric mean, its
    two-sided ``level`` Student t interval (on the logs) and the two-sided one-sample t-test's p-value that
    the log mean equals log(goal) (scipy). Fewer than two ratios: p = 1 and the interval nan."""
    from scipy import stats

    logs = np.log(np.asarray(ratios, dtype=np.float64))
    out = {"ratio": float(np.exp(logs.mean())) if len(logs) else math.nan, "ratio_ci": [math.nan, math.nan],
           "p": 1.0, "values": int(len(logs)), "goal": goal}
    if len(logs) < 2 or not np.all(np.isfinite(logs)):
        return out
    found = stats.ttest_1samp(logs, math.log(goal))
    interval = found.confidence_interval(level)
    return {**out, "ratio_ci": [float(np.exp(interval.low)), float(np.exp(interval.high))], "p": float(found.pvalue)}


def holm(pvalues) -> np.ndarray:
    """Holm's step-down adjusted p-values (family-wise error control; scipy has only BH's FDR)."""
    p = np.asarray(pvalues, dtype=np.float64)
    order = np.argsort(p)
    stepped = np.maximum.accumulate((len(p) - np.arange(len(p))) * p[order])
    out = np.empty_like(p)
    out[order] = np.minimum(stepped, 1.0)
    return out


class Verdict(enum.StrEnum):
    """The one set of verdict words every comparison speaks (stats, targets, claims, findings, the report): each
    member is its own text, so records and sentences hold plain strings."""

    FASTER = "faster"
    SLOWER = "slower"
    EQUIVALENT = "equivalent"
    NOT_SHOWN_EQUIVALENT = "not shown equivalent"
    NOT_DECIDED = "not decided"


FASTER, SLOWER, EQUIVALENT, NOT_SHOWN_EQUIVALENT, NOT_DECIDED = Verdict


def decide(p_difference: float, p_equivalence: float, ratio: float, alpha: float) -> str:
    """A verdict on a against b from Holm-adjusted p-values: faster / slower where the difference test
    rejects, equivalent where the equivalence test does, otherwise not decided."""
    if p_difference <= alpha:
        return FASTER if ratio < 1 else SLOWER
    if p_equivalence <= alpha:
        return EQUIVALENT
    return NOT_DECIDED
