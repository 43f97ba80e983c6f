"""Statistics the checks and the benchmark share: intervals, spreads, fits, correlations, fronts."""
from __future__ import annotations

import math

import numpy as np


def wilson(k: int, n: int, z: float = 1.959964) -> tuple:
    """95% Wilson score interval for a proportion k/n, in percent."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    low = 0.0 if k == 0 else max(0.0, centre - half)
    high = 1.0 if k == n else min(1.0, centre + half)
    return (100 * low, 100 * high)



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


def compare_intervals(a, b) -> str:
    """"faster" if interval ``a`` lies wholly below ``b``, "slower" if wholly above, else "indistinguishable"."""
    if a[1] < b[0]:
        return "faster"
    if a[0] > b[1]:
        return "slower"
    return "indistinguishable"
