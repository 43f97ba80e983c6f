"""Cost against n from pooled sweep records: series with intervals, fits, crossovers. Every ranking here is
decided by the report's family of tests (:class:`compare.bench.report.verdicts.Decisions`, passed in as
``decisions``): one method is faster than another at a level only where the Holm-corrected rank test on their
process medians says so, and "not decided" otherwise. Render is compared with render, total with total. A
series' point is the geometric mean of the process medians (``center``) with its t interval.
"""
from __future__ import annotations

import math

import numpy as np

from renderers.registry import MESH_METHODS, OURS, technique

from ...stats import FASTER, NOT_DECIDED, SLOWER
from .. import rules

# Our techniques that draw the mesh (the registry's mesh methods are ours and the peers').
OUR_MESH_METHODS = tuple(m for m in OURS if m in MESH_METHODS)
KEYS = ("setup_s", "render_s", "total_s")


def default_cases(records, method: str, group: str = "cost", size=None) -> list[dict]:
    """The finished default-settings cases of ``method`` in ``group`` (at ``size``), by n."""
    found = [r for r in records if r.get("ok") and r["spec"].get("method") == method
             and r["spec"].get("group", "cost") == group and not r["spec"].get("settings")
             and (size is None or list(r["spec"]["size"]) == list(size))]
    return sorted(found, key=lambda r: r["spec"]["n"])


def series(records, method: str, key: str = "total_s", group: str = "cost", size=None) -> list[dict]:
    """The default-settings cases of ``method`` in ``group`` (at ``size``), by n: median, interval, counts."""
    rows = []
    for r in default_cases(records, method, group, size):
        spec = r["spec"]
        t = r["timing"][key]
        rows.append({"n": int(spec["n"]), "median": t.get("center", t["median"]),
                     "ci95": t.get("ci95") or [t["min"], t["max"]],
                     "triangles": r.get("triangles", 0), "error": r.get("error"), "size": list(spec["size"])})
    return rows


def matched_cases(records) -> list[dict]:
    """The finished cases of the ``matched`` group (march at each level at the eps of the error budget), by n."""
    found = [r for r in records if r.get("ok") and r["spec"].get("group") == "matched"]
    return sorted(found, key=lambda r: r["spec"]["n"])


def matched_march_ends(records) -> tuple:
    """March's matched cases at the lowest and the highest level (None, None without two)."""
    cases = matched_cases(records)
    return (cases[0], cases[-1]) if len(cases) >= 2 else (None, None)


def fit(rows, per: str) -> dict:
    """Least squares ``seconds = fixed + rate * x`` with x the triangle count (``per="triangle"``) or n
    (``per="level"``) over every level but the highest, which is held out: ``held_out`` is its measured time, the
    fit's prediction and their relative difference. Residuals per fitted level, relative to the measurement.
    Fewer than rules.toml's ``[fits] min_levels`` levels to fit (plus the one held out): no fit (nan figures, no
    residuals, ``reason`` saying why).

    A fixed cost (process, context, a pass over the image) sits under every
    level, so a pure power law fitted to log(time) would bend across it; the
    linear model separates the two and its residuals show where it fails.
    """
    if len(rows) < rules.FIT_MIN_LEVELS + 1:
        return {"fixed_s": math.nan, "rate_s": math.nan, "per": per, "r2": math.nan, "residuals": [],
                "held_out": None, "reason": f"{len(rows)} level{'s' if len(rows) != 1 else ''} measured: a fit needs "
                                            f"{rules.FIT_MIN_LEVELS} and one more held out to check it"}
    carried, held = rows[:-1], rows[-1]
    x = np.array([row["triangles"] if per == "triangle" else row["n"] for row in carried], dtype=np.float64)
    y = np.array([row["median"] for row in carried])
    # Weighted by 1/y: each level's relative error counts alike (small levels would vanish otherwise);
    # non-negative, as neither a fixed cost nor a cost per unit can be below zero.
    from scipy.optimize import nnls

    w = 1.0 / y
    design = np.stack([np.ones_like(x), x], axis=1) * w[:, None]
    (fixed, rate), _ = nnls(design, y * w)
    fitted = fixed + rate * x
    resid = (y - fitted) / y
    ss = np.sum((y - y.mean()) ** 2)
    predicted = fixed + rate * (held["triangles"] if per == "triangle" else held["n"])
    return {"fixed_s": float(fixed), "rate_s": float(rate), "per": per,
            "r2": float(1 - np.sum((y - fitted) ** 2) / ss) if ss > 0 else 1.0,
            "max_abs_residual": float(np.max(np.abs(resid))),
            "residuals": [{"n": row["n"], "measured_s": float(m), "fitted_s": float(f), "rel": float(e)}
                          for row, m, f, e in zip(carried, y, fitted, resid)],
            "held_out": {"n": held["n"], "measured_s": float(held["median"]), "predicted_s": float(predicted),
                         "rel": float((held["median"] - predicted) / held["median"])}}


def measured_growth(rows) -> float:
    """The measured time's factor per level between the last two levels measured (no fit):
    (t(n_hi) / t(n_lo)) ** (1 / (n_hi - n_lo)); nan with fewer than two levels."""
    if len(rows) < 2:
        return math.nan
    lo, hi = rows[-2], rows[-1]
    return float((hi["median"] / lo["median"]) ** (1 / max(1, hi["n"] - lo["n"])))


def rate_text(f: dict) -> str:
    """A fitted rate in words: ns per triangle, ms per level."""
    if f["per"] == "triangle":
        return f"{f['rate_s'] * 1e9:.3g} ns per triangle"
    return f"{f['rate_s'] * 1e3:.3g} ms per level"


def fits(records) -> dict:
    """:func:`fit` for every method and timing key of the cost group."""
    return {m: {key: fit(series(records, m, key), technique(m).cost_per) for key in KEYS} for m in OURS}


MARCH_FASTER, MARCH_SLOWER = "march faster", "march slower"


def crossover(records, method: str, key: str = "total_s", group: str = "cost", size=None, *, decisions) -> dict:
    """Where march overtakes ``method`` on ``key``, decided by the family's corrected tests (``decisions``).

    Returns ``{"levels", "verdicts", "ratios"}`` (per common level: "march faster", "march slower" or
    "not decided"; march / method with its interval) and ``crossover_n``: the smallest level from which
    march is decided faster at every larger level measured (None if it is not at the last level).
    """
    march = {r["spec"]["n"]: r for r in default_cases(records, "march", group, size)}
    other = {r["spec"]["n"]: r for r in default_cases(records, method, group, size)}
    levels = sorted(set(march) & set(other))
    words = {FASTER: MARCH_FASTER, SLOWER: MARCH_SLOWER, NOT_DECIDED: NOT_DECIDED}
    found = [decisions.get(march[n], other[n], key) for n in levels]
    verdicts = [words[f["verdict"]] for f in found]
    crossing = None
    for n, verdict in reversed(list(zip(levels, verdicts))):
        if verdict != MARCH_FASTER:
            break
        crossing = n
    return {"levels": levels, "verdicts": verdicts, "crossover_n": crossing,
            "ratios": [[f["ratio"], *f["ratio_ci"]] for f in found]}


def levels_with(found: dict, verdict: str) -> list[int]:
    """The levels of a crossover whose verdict is ``verdict``."""
    return [n for n, v in zip(found["levels"], found["verdicts"]) if v == verdict]


def sentence(found: dict, method: str) -> str:
    """One crossover in words, read off its verdicts: every level named by what the tests decided there."""
    if not found["levels"]:
        return f"{method}: not measured"
    parts = [f"{word} at n = {', '.join(map(str, levels))}" for word in (MARCH_FASTER, MARCH_SLOWER, NOT_DECIDED)
             if (levels := levels_with(found, word))]
    head = f"march against {method}" + ("" if found["crossover_n"] is None
                                         else f", faster from n = {found['crossover_n']} on")
    return f"{head}: {'; '.join(parts)}"


def sizes(records) -> list[tuple[tuple, str]]:
    """Each image size of the cost and resolution groups by pixel count, with the group that holds its
    default cases (the cost group at its size, else the resolution group)."""
    found = {tuple(r["spec"]["size"]) for r in records if r.get("ok") and r["spec"].get("group") in ("cost", "resolution")}
    cost = {tuple(r["spec"]["size"]) for r in records if r.get("ok") and r["spec"].get("group") == "cost"}
    return [(size, "cost" if size in cost else "resolution") for size in sorted(found, key=lambda s: s[0] * s[1])]


def crossover_by_size(records, key: str = "total_s", *, decisions) -> dict:
    """``{(w, h): {method: crossover}}`` over the cost group (its size) and the resolution group (each size)."""
    return {size: {method: crossover(records, method, key, group, size, decisions=decisions)
                   for method in OUR_MESH_METHODS} for size, group in sizes(records)}
