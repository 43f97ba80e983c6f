"""Cost against n from pooled sweep records: series with intervals, fits, crossovers.

Every ranking here is decided by intervals: one method is faster than another
at a level only where their bootstrap 95% intervals (``timing[key]["ci95"]``,
from :func:`compare.bench.sweep.aggregate`) are disjoint, and
"indistinguishable" otherwise. Render is compared with render, total with
total.
"""
from __future__ import annotations

import math

import numpy as np

from renderers.registry import MESH_METHODS, OURS

from ..stats import compare_intervals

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
        rows.append({"n": int(spec["n"]), "median": t["median"], "ci95": t.get("ci95") or [t["min"], t["max"]],
                     "triangles": r.get("triangles", 0), "error": r.get("error"), "size": list(spec["size"])})
    return rows


def fit(rows, per: str) -> dict:
    """Least squares ``seconds = fixed + rate * x`` with x the triangle count (``per="triangle"``) or n
    (``per="level"``), over every level; residuals per level, relative to the measurement.

    A fixed cost (process, context, a pass over the image) sits under every
    level, so a pure power law fitted to log(time) would bend across it; the
    linear model separates the two and its residuals show where it fails.
    """
    if len(rows) < 2:
        return {"fixed_s": math.nan, "rate_s": math.nan, "per": per, "r2": math.nan, "residuals": []}
    x = np.array([row["triangles"] if per == "triangle" else row["n"] for row in rows], dtype=np.float64)
    y = np.array([row["median"] for row in rows])
    # Weighted by 1/y: each level's relative error counts alike (small levels would vanish otherwise);
    # non-negative, as neither a fixed cost nor a cost per unit can be below zero.
    from scipy.optimize import nnls

    w = 1.0 / y
    design = np.stack([np.ones_like(x), x], axis=1) * w[:, None]
    (fixed, rate), _ = nnls(design, y * w)
    fitted = fixed + rate * x
    resid = (y - fitted) / y
    ss = np.sum((y - y.mean()) ** 2)
    return {"fixed_s": float(fixed), "rate_s": float(rate), "per": per,
            "r2": float(1 - np.sum((y - fitted) ** 2) / ss) if ss > 0 else 1.0,
            "max_abs_residual": float(np.max(np.abs(resid))),
            "residuals": [{"n": row["n"], "measured_s": float(m), "fitted_s": float(f), "rel": float(e)}
                          for row, m, f, e in zip(rows, y, fitted, resid)]}


def rate_text(f: dict) -> str:
    """A fitted rate in words: ns per triangle, ms per level."""
    if f["per"] == "triangle":
        return f"{f['rate_s'] * 1e9:.3g} ns per triangle"
    return f"{f['rate_s'] * 1e3:.3g} ms per level"


def growth_at(f: dict, n: int) -> float:
    """The fitted time's factor from level n - 1 to n (4x the triangles for a mesh, one more fold for march)."""
    def at(k):
        return f["fixed_s"] + f["rate_s"] * (4 * 4**k if f["per"] == "triangle" else k)
    return at(n) / at(n - 1)


def fits(records) -> dict:
    """:func:`fit` for every method and timing key of the cost group."""
    return {m: {key: fit(series(records, m, key), "level" if m == "march" else "triangle") for key in KEYS}
            for m in (*OUR_MESH_METHODS, "march")}


def crossover(records, method: str, key: str = "total_s", group: str = "cost", size=None) -> dict:
    """Where march overtakes ``method`` on ``key``, decided by disjoint intervals.

    Returns ``{"levels", "verdicts"}`` (per common level: "march faster", "march slower" or
    "indistinguishable") and ``crossover_n``: the smallest level from which march is faster at
    every larger level measured (None if it never is at the last level).
    """
    march = {row["n"]: row for row in series(records, "march", key, group, size)}
    other = {row["n"]: row for row in series(records, method, key, group, size)}
    levels = sorted(set(march) & set(other))
    words = {"faster": "march faster", "slower": "march slower", "indistinguishable": "indistinguishable"}
    verdicts = [words[compare_intervals(march[n]["ci95"], other[n]["ci95"])] for n in levels]
    found = None
    for n, verdict in reversed(list(zip(levels, verdicts))):
        if verdict != "march faster":
            break
        found = n
    return {"levels": levels, "verdicts": verdicts, "crossover_n": found}


def sentence(found: dict, method: str) -> str:
    """One crossover in words, saying where the intervals could not tell."""
    if not found["levels"]:
        return f"{method}: not measured"
    tied = [n for n, v in zip(found["levels"], found["verdicts"]) if v == "indistinguishable"]
    tail = f"; indistinguishable at n = {', '.join(map(str, tied))}" if tied else ""
    if found["crossover_n"] is None:
        return f"march is not faster than {method} at the last level measured{tail}"
    return f"march is faster than {method} from n = {found['crossover_n']} on (intervals disjoint){tail}"


def crossover_by_size(records, key: str = "total_s") -> dict:
    """``{(w, h): {method: crossover}}`` over the cost group (its size) and the resolution group (each size)."""
    sizes = {tuple(r["spec"]["size"]) for r in records if r.get("ok") and r["spec"].get("group") in ("cost", "resolution")}
    out = {}
    for size in sorted(sizes, key=lambda s: s[0] * s[1]):
        out[size] = {}
        for method in OUR_MESH_METHODS:
            found = crossover(records, method, key, "cost", size)
            if not found["levels"]:
                found = crossover(records, method, key, "resolution", size)
            out[size][method] = found
    return out
