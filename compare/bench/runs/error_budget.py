"""One error budget for march at every level: the sweep's ``matched`` cases, each level's eps tuned to it first.
Each level draws with the loosest eps whose error is within ``rules.toml``'s ``[error_budget]``, measured on the
pixels the case's own error is measured on, so that march's cost against n compares levels at one error (why:
docs/methodology.md, "Benchmarks and the report").
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

from renderers.registry import TECHNIQUES
from scenes import Scene, default_camera

from ... import inputs
from ...io import code_identity, code_version
from ...score import PixelSample
from .. import rules
from . import matching
from .case import ERROR_SAMPLES
from .records import TuningEntry

TUNED = "error_budget.jsonl"
# The technique whose eps its record says is tuned to the budget (Technique.budget_setting).
METHOD = next(t.name for t in TECHNIQUES if t.budget_setting == "eps")


def budget() -> dict:
    """The budget of ``rules.toml``: ``mismatch_pct`` (status mismatches, percent of the sampled pixels) and
    ``depth_rel_p99`` (the relative depth error's 99th percentile where both hit)."""
    return {"mismatch_pct": rules.BUDGET_MISMATCH_PCT, "depth_rel_p99": rules.BUDGET_DEPTH_REL_P99}


def target(samples: int = ERROR_SAMPLES) -> dict:
    """The budget as :func:`compare.bench.runs.matching.meets` reads it: the most mismatches allowed on ``samples``."""
    found = budget()
    return {"count": math.floor(found["mismatch_pct"] / 100 * samples + 1e-9), "depth_rel_p99": found["depth_rel_p99"]}


def tune(n: int, size, samples: int = ERROR_SAMPLES) -> dict:
    """The loosest eps of march at level ``n`` and ``size`` within the budget (:func:`matching.tune_eps`'s result)."""
    scene = Scene(int(n), default_camera(*size))
    sample = PixelSample.exact(scene, samples, 0)  # compare.bench.runs.case.error_against_exact's pixels
    return matching.tune_eps(METHOD, scene, {}, sample, target(samples))


def recorded(case: dict) -> dict:
    """The budget a matched case was tuned to, as its spec carries it (None for a part it lacks)."""
    match = case["spec"].get("match") or {}
    return {k: match.get(k) for k in ("mismatch_pct", "depth_rel_p99")}


def within(error: dict | None, limits: dict | None = None) -> bool:
    """Whether a case's recorded error (compare.bench.runs.case.error_against_exact) is within the budget."""
    limits = limits or budget()
    if not error or error.get("mismatch_pct") is None:
        return False
    depth = error.get("depth_rel_p99")
    return error["mismatch_pct"] <= limits["mismatch_pct"] + 1e-12 and (
        depth is None or depth <= limits["depth_rel_p99"])


def _key(spec: dict) -> str:
    return json.dumps({"n": spec["n"], "size": list(spec["size"]), "samples": spec.get("error_samples", ERROR_SAMPLES),
                       "budget": budget(), "code": code_version(code_identity())}, sort_keys=True)


def _any_code(key: str) -> str:
    """A tuning's key without the code version it was tuned under."""
    return json.dumps({k: v for k, v in json.loads(key).items() if k != "code"}, sort_keys=True)


def resolve(specs: list[dict], out_dir, progress=print, mixed: bool = False) -> list[dict]:
    """``specs`` with every ``"match": true`` spec given its tuned eps; others as given.

    Run before the sweep schedules the specs (on a Dask cluster, on the client before any case is sent out).
    :func:`compare.bench.runs.matching.tune_eps` finds the eps (bisection in log eps, each step a render) on the
    exact float64 reference at :data:`compare.bench.runs.case.ERROR_SAMPLES` pixels, seed 0, the pixels the case's
    own error is measured on, so the case's recorded error confirms the match. The spec gets ``settings = {"eps":
    ...}`` and ``match`` = the budget, the eps it started from and whether the budget was reached inside the
    search's bracket. Tuning is deterministic for a deterministic renderer; its result is kept in ``out_dir``
    (:data:`TUNED`), so a resumed sweep finds the same case ids without tuning again.

    ValueError for a matched spec of another method than march, or one that sets eps itself.
    """
    pending = [s for s in specs if s.get("match") is True]
    if not pending:
        return specs
    for spec in pending:
        if spec["method"] != METHOD or "eps" in spec.get("settings", {}):
            raise ValueError(f"a matched case tunes march's eps: {spec['method']} n={spec['n']} with settings "
                             f"{spec.get('settings')} cannot be matched (use method march without eps)")
    path = Path(out_dir) / TUNED
    kept = {}
    if os.path.lexists(path):
        fix = f"delete {path} (the sweep tunes eps again)"
        for number, entry in inputs.read_json_lines(path, "the eps tuning", fix):
            inputs.typed(entry, TuningEntry, f"the eps tuning {path} line {number}", fix)
            kept[entry["key"]] = entry["tuned"]
    # With mixed, as the runs it reuses, a tuning of any version of the code (the last one kept) stands.
    of_any_code = {_any_code(key): tuned for key, tuned in kept.items()} if mixed else {}
    out = []
    for spec in specs:
        if spec.get("match") is not True:
            out.append(spec)
            continue
        key = _key(spec)
        if key not in kept and _any_code(key) in of_any_code:
            kept[key] = of_any_code[_any_code(key)]
        if key not in kept:
            if progress:
                progress(f"tuning march's eps at n = {spec['n']}, {spec['size'][0]}x{spec['size'][1]} to the error "
                         f"budget (mismatch <= {budget()['mismatch_pct']}%, depth p99 <= {budget()['depth_rel_p99']})")
            tuned = tune(spec["n"], spec["size"], spec.get("error_samples", ERROR_SAMPLES))
            kept[key] = {k: tuned[k] for k in ("start", "value", "reached", "error")}
            with path.open("a") as f:
                f.write(json.dumps({"key": key, "tuned": kept[key], "tried": tuned["tried"]}) + "\n")
        found = kept[key]
        out.append({**spec, "settings": {**spec.get("settings", {}), "eps": found["value"]},
                    "match": {**budget(), "tuned_from": found["start"], "reached": found["reached"]}})
    return out
