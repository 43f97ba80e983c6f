"""The report's comparisons as one family (:class:`Decisions`): each a test on process medians, Holm-corrected
over them all. The family depends on the records alone, so every section, finding and claim that reads one
comparison reads the same verdict.
"""
from __future__ import annotations

from renderers.registry import OURS, PEER_OF

from ...stats import EQUIVALENT, FASTER, NOT_DECIDED, NOT_SHOWN_EQUIVALENT, SLOWER, holm, two_cases
from .. import rules
from ..runs.sweep import spec_id
from . import costs

KEYS = ("total_s", "render_s")


def _groups(record, key):
    return [[v] for v in record["timing"][key].get("process_medians") or []]


def _key(a, b, key):
    return (spec_id(a["spec"]), spec_id(b["spec"]), key)


def crossover_pairs(records):
    """march against each mesh method at every common level, size and key (costs.crossover's comparisons)."""
    for size, group in costs.sizes(records):
        for method in costs.OUR_MESH_METHODS:
            march = {r["spec"]["n"]: r for r in costs.default_cases(records, "march", group, size)}
            other = {r["spec"]["n"]: r for r in costs.default_cases(records, method, group, size)}
            for n in sorted(set(march) & set(other)):
                for key in KEYS:
                    yield march[n], other[n], key


def setting_pairs(records):
    """Each setting against its method's default in the pareto group (or, where that group has none, the cost
    group's default case at the same level and size), on render time."""
    good = [r for r in records if r.get("ok")]
    pareto = [r for r in good if r["spec"]["group"] == "pareto"]
    for method in sorted({r["spec"]["method"] for r in pareto}):
        mine = [r for r in pareto if r["spec"]["method"] == method]
        default = next((r for r in mine if not r["spec"]["settings"]), None) or next(
            (r for r in good if r["spec"]["group"] == "cost" and r["spec"]["method"] == method
             and not r["spec"]["settings"] and r["spec"]["n"] == mine[0]["spec"]["n"]
             and r["spec"]["size"] == mine[0]["spec"]["size"]), None)
        for r in mine:
            if default is not None and r is not default:
                yield r, default, "render_s"


def peer_pairs(records):
    """Each peer against ours at its defaults (the cost group's case first) and ours configured like it."""
    good = [r for r in records if r.get("ok")]
    for r in (p for p in good if p["spec"]["group"] == "peers" and PEER_OF.get(p["spec"]["method"])):
        same = [o for o in good if o["spec"]["method"] == PEER_OF[r["spec"]["method"]]
                and o["spec"]["n"] == r["spec"]["n"] and o["spec"]["size"] == r["spec"]["size"]]
        default = sorted((o for o in same if not o["spec"]["settings"]), key=lambda o: o["spec"]["group"] != "cost")
        for ours in default[:1] + [o for o in same if o["spec"]["group"] == "peers"]:
            yield ours, r, "render_s"


def top_level_pairs(records):
    """Trace against raster on total time at the highest level all three measured (the ray-tracing claim)."""
    cases = {m: {r["spec"]["n"]: r for r in costs.default_cases(records, m)} for m in OURS}
    common = sorted(set.intersection(*(set(v) for v in cases.values())))
    if common:
        yield cases["trace"][common[-1]], cases["raster"][common[-1]], "total_s"


def march_cost_pairs(records):
    """March's render at its highest matched level against its lowest, at one error budget (the march-cost claim)."""
    low, high = costs.matched_march_ends(records)
    if low is not None and low is not high:
        yield high, low, "render_s"


def pairs(records) -> list:
    """Every comparison of the report, once: (a, b, key) with a and b pooled records."""
    seen, out = set(), []
    for source in (crossover_pairs, setting_pairs, peer_pairs, top_level_pairs, march_cost_pairs):
        for a, b, key in source(records):
            k = _key(a, b, key)
            if k not in seen and k[:2][::-1] + (key,) not in seen:
                seen.add(k)
                out.append((a, b, key))
    return out


class Decisions:
    """The family's tests on ``records``: :meth:`get` one comparison, Holm-adjusted over all of them.

    Two timed cases are compared on their processes' medians (``timing[key]["process_medians"]``,
    :func:`compare.bench.runs.sweep.aggregate`): Mann-Whitney U tests of a difference beyond rules.toml's
    margin (:func:`compare.stats.two_samples`), the p-value adjusted by Holm's step-down over :func:`pairs`,
    every comparison the report makes from these records. One is "faster" than the other (by more than the
    margin) only where the adjusted p-value is at most ``rules.ALPHA``; else "not decided" (never "the same":
    sameness is a separate claim, decided only by an equivalence test with a margin, :func:`equivalent`,
    Holm-corrected over its own family). The effect size is beside every verdict: the ratio of the geometric
    means of the process medians with its Welch interval.
    """

    def __init__(self, records, family=None):
        family = pairs(records) if family is None else family
        found = [two_cases(_groups(a, key), _groups(b, key), rules.MARGIN, rules.LEVEL) for a, b, key in family]
        adjusted = holm([f["p_difference"] for f in found]) if found else []
        self.alpha, self.size = rules.ALPHA, len(found)
        self.found = {}
        for (a, b, key), f, p in zip(family, found, adjusted):
            verdict = NOT_DECIDED if p > self.alpha else (FASTER if f["ratio"] < 1 else SLOWER)
            self.found[_key(a, b, key)] = {**f, "p_holm": float(p), "verdict": verdict}

    def get(self, a, b, key) -> dict:
        """a against b on ``key``: ``verdict`` (faster / slower / not decided), ``ratio`` a / b with
        ``ratio_ci``, ``p_difference`` and ``p_holm``. KeyError for a comparison outside the family."""
        k = _key(a, b, key)
        if k in self.found:
            return self.found[k]
        f = self.found[(k[1], k[0], key)]  # the other way round: the same test, the ratio inverted
        flip = {FASTER: SLOWER, SLOWER: FASTER}.get(f["verdict"], f["verdict"])
        return {**f, "verdict": flip, "ratio": 1 / f["ratio"], "ratio_ci": [1 / f["ratio_ci"][1], 1 / f["ratio_ci"][0]]}


_CACHE: dict = {}


def of(records) -> Decisions:
    """The family of ``records`` (one list of pooled records: computed once, the same object after)."""
    held = _CACHE.get(id(records))
    if held is None or held[0] is not records:
        _CACHE.clear()
        held = _CACHE[id(records)] = (records, Decisions(records))
    return held[1]


def equivalent(comparisons: list) -> list[str]:
    """Equivalence verdicts (TOST at ``rules.MARGIN``) for a family of :func:`compare.stats.two_cases`
    results, Holm-adjusted over that family: "equivalent" or "not shown equivalent" for each."""
    adjusted = holm([c["p_equivalence"] for c in comparisons]) if comparisons else []
    return [EQUIVALENT if p <= rules.ALPHA else NOT_SHOWN_EQUIVALENT for p in adjusted]


def ratio_text(found: dict) -> str:
    """A comparison's effect size in words: 'x0.82 [0.75-0.90], p(Holm) = 0.003'."""
    low, high = found["ratio_ci"]
    return f"x{found['ratio']:.3g} [{low:.3g}-{high:.3g}], p(Holm) {found['p_holm']:.2g}"
