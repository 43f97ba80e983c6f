"""The effect claims' rules: each outcome reachable, and the figures read from the record they are given."""
import math

import numpy as np
import pytest

from compare.bench import rules
from compare.bench.claims import effects as ec
from compare.bench.claims.protocol import Inputs
from compare.bench.effects import costs as effect_costs
from compare.bench.effects import matrix as effects
from compare.bench.effects import unit
from compare.bench.effects.units import ao as ao_unit
from compare.bench.effects.units import glow as glow_unit
from compare.bench.effects.units import light, lights, reflections, refraction, repeat, soft_shadows


def judged(claim, record) -> dict:
    """The claim's row, measured from ``record`` as the report measures it."""
    return claim.run(Inputs(effects=record))


# (extra work, the extra share's interval: upper end, lower end): a cost inside the noise is not decided, never
# "holds"; an interval that reaches past the margin is not decided even when its centre is inside it.
@pytest.mark.parametrize("args, verdict", [((0, 0.05, -0.05), "holds"), ((0, 0.5, -0.1), "not decided"),
                                           ((0, 0.12, 0.02), "not decided"), ((0, 0.5, 0.3), "holds in part"),
                                           ((10, 0.0, -0.1), "does not hold"),
                                           ((0, math.nan, math.nan), "not decided")])
def test_free_rule(args, verdict):
    assert unit.free_verdict(*args) == verdict


# (extra steps over hard, march's extra share's interval: upper, lower end; trace's soft/hard ratio: lower, upper)
@pytest.mark.parametrize("args, verdict", [((0, 0.05, -0.1, 18.0, 22.0), "holds"),
                                           ((0, 0.5, 0.2, 18.0, 22.0), "holds in part"),
                                           ((100, 0.0, -0.1, 18.0, 22.0), "holds in part"),
                                           ((100, 0.7, 0.5, 1.1, 1.3), "does not hold"),
                                           ((0, 0.7, 0.1, 1.3, 1.5), "not decided"),
                                           ((0, math.nan, math.nan, math.nan, math.nan), "not decided")])
def test_soft_rule(args, verdict):
    assert soft_shadows.soft_verdict(*args) == verdict


@pytest.mark.parametrize("ends, verdict", [((1.1, 1.3), "holds"), ((1.8, 2.2), "holds in part"),
                                          ((4.0, 5.0), "does not hold"), ((1.3, 1.7), "not decided"),
                                          ((2.5, 3.5), "not decided")])
def test_modulo_rule(ends, verdict):
    assert repeat.modulo_verdict(*ends) == verdict


@pytest.mark.parametrize("args, verdict", [((0, 0.08, 0.05), "holds"), ((0, 0.5, 0.4), "holds in part"),
                                           ((0, 0.12, 0.08), "not decided"), ((5, 0.0, 0.0), "does not hold")])
def test_lambert_rule(args, verdict):
    assert unit.free_verdict(*args) == verdict  # the same marginal rule, on the extra rays


def test_lights_reflections_like_tracing_and_budget_rules():
    assert lights.lights_verdict(True) == "holds" and lights.lights_verdict(False) == "does not hold"
    assert reflections.reflections_verdict(False, False) == "holds"
    assert reflections.reflections_verdict(False, True) == "holds in part"
    assert reflections.reflections_verdict(True, True) == "does not hold"
    assert [reflections.like_tracing_verdict(*a) for a in ((True, True, True), (True, False, True), (False, True, False),
                                                  (False, False, False))] == \
        ["holds", "holds in part", "holds in part", "does not hold"]
    assert [refraction.recursive_verdict(*a) for a in ((True, True), (True, False), (False, True))] == \
        ["holds", "holds in part", "does not hold"]
    assert reflections.budget_verdict(True, 690_000, 680_000, 0.5) == "holds"
    assert reflections.budget_verdict(True, 900_000, 680_000, 0.5) == "holds in part"
    assert reflections.budget_verdict(True, 680_000, 680_000, 0.2) == "holds in part"
    assert reflections.budget_verdict(False, 680_000, 680_000, 0.5) == "does not hold"


def spread(ms):
    return {"median": ms / 1e3, "min": ms / 1e3, "max": ms / 1e3}


def cell(effect, method, ms, kind="native", extra=None, error=None, **more):
    return {"effect": effect, "method": method, "kind": kind, "how": "", "render_s": spread(ms),
            "setup_s": spread(1.0), "extra_ms": 0.0, "extra_work": extra or {}, "error": error, **more}


# Each made-up process runs at its own speed (a swing its cells share, which pairing cancels), each cell with a
# little noise of its own; a cell's ratio to the light-only frame is what the claims judge.
SWING = np.array([1.0, 1.25, 0.85, 1.1, 0.95])
NOISE = np.array([1.01, 0.99, 1.0, 1.02, 0.98])
NOISY = np.array([1.0, 1.45, 0.95, 1.35, 1.05])  # a ratio that wanders from process to process


def costs_of(ms: dict) -> dict:
    """The fresh-process costs of made-up runs, from ``{(method, effect): ms}``: a number (times the process's
    NOISE, rolled by the cell's place so no two cells share it) or an array over the processes (no noise added)."""
    runs = []
    for k, swing in enumerate(SWING):
        cells = []
        for position, ((method, effect), value) in enumerate(ms.items()):
            noise = np.roll(NOISE, position) if np.ndim(value) == 0 else 1
            t = 1e-3 * swing * (np.asarray(value) * noise)[()]
            t = float(t if np.ndim(t) == 0 else t[k])
            shading = 0.06 * t * (1 + 0.01 * (k - 2))  # about 6% of the span, a little apart in each process
            parts = [{"cast_s": t - shading, "secondary_s": 0.8 * shading, "shade_s": 0.2 * shading}] * 2
            cells.append({"method": method, "effect": effect, "repeats": 2, "warmup": 1, "render_s": [t, t * 1.01],
                          "call_s": [t, t], "render_parts": parts})
        runs.append({"ok": True, "cells": cells})
    return effect_costs.summarise(runs)


def made_up(glow=40.0 / 20.0, ao=1.01, glow_work=None, soft=31.0 / 20.0, modulo=1.2) -> dict:
    costs = costs_of({("march", "light"): 20.0, ("march", "ao"): 20.0 * np.asarray(ao), ("march", "glow"): 20.0 * glow,
                      ("march", "shadows"): 30.0, ("march", "soft-shadows"): 20.0 * soft,
                      ("trace", "light"): 50.0, ("trace", "shadows"): 30.0, ("trace", "soft-shadows"): 600.0,
                      ("march", "repeat:1"): 10.0, ("march", "repeat:4096"): 10.0 * modulo})
    return {
        "matrix": [cell("light", "march", 20.0), cell("ao", "march", 20.5), cell("glow", "march", 40.0, extra=glow_work),
                   cell("shadows", "march", 30.0, extra={"steps_by_kind": {"shadow": 1000}}),
                   cell("soft-shadows", "march", 31.0, extra={"steps_by_kind": {"shadow": 1000}}),
                   cell("shadows", "trace", 30.0), cell("soft-shadows", "trace", 600.0),
                   cell("light", "trace", 50.0, render_parts={"cast_s": 0.045, "secondary_s": 0.005},
                        rays_by_kind={"primary": 100, "shadow": 0})],
        "costs": costs,
        "repetition": [{"method": "march", "copies": 1, "render_s": spread(10.0), "setup_s": spread(0.5)},
                       {"method": "march", "copies": 64, "render_s": spread(12.0), "setup_s": spread(0.5)}],
    }


def test_timed_claims_judge_the_fresh_process_intervals():
    record = made_up()
    ao = judged(ao_unit.AO_FREE, record)  # +1% with a tight interval: holds, and its interval covering zero is said
    assert ao["verdict"] == "holds" and ao["numbers"]["share_high"] <= rules.MARGINAL
    assert "5 processes" in ao["figure"] and "covers zero" in ao["figure"] and "[" in ao["figure"]
    glow = judged(glow_unit.GLOW_FREE, record)  # +100%: costs, but adds no work
    assert glow["verdict"] == "holds in part" and "+100" in glow["figure"] and "covers zero" not in glow["figure"]
    assert judged(glow_unit.GLOW_FREE, made_up(glow_work={"steps_by_kind": {"glow": 5}}))["verdict"] == "does not hold"
    # A +4% centre whose interval reaches past the 10% margin decides nothing; the same centre, tight, holds.
    wandering = judged(ao_unit.AO_FREE, made_up(ao=1.04 * NOISY / np.exp(np.log(NOISY).mean())))
    assert wandering["verdict"] == "not decided" and wandering["numbers"]["share_high"] > rules.MARGINAL
    assert abs(wandering["numbers"]["share"] - 0.04) < 1e-3  # the centre as made (light's NOISE averages 1 within 1e-4)
    assert judged(ao_unit.AO_FREE, made_up(ao=1.04))["verdict"] == "holds"
    # Soft shadows: +3% over hard (the same steps) holds; +60% is still far under trace's x20 area light.
    soft = judged(soft_shadows.SOFT_CHEAP, record)
    assert soft["verdict"] == "holds" and "x20.0 [" in soft["figure"]
    assert judged(soft_shadows.SOFT_CHEAP, made_up(soft=1.6 * 30.0 / 20.0))["verdict"] == "holds in part"
    # One process gives no interval: nothing timed is decided.
    one = dict(record, costs=effect_costs.summarise([{"ok": True, "cells": _cells_of_one(record)}]))
    assert judged(ao_unit.AO_FREE, one)["verdict"] == "not decided" and judged(glow_unit.GLOW_FREE, one)["verdict"] == "not decided"


def _cells_of_one(record) -> list:
    """The made-up record's first process as one run's cells."""
    return [{"method": c["method"], "effect": c["effect"], "repeats": 2, "warmup": 1,
             "render_s": [c["render_s"]["process_medians"][0]] * 2, "call_s": [c["call_s"]["process_medians"][0]] * 2}
            for c in record["costs"]["cells"]]


def test_claims_read_their_figures_from_the_record():
    record = made_up()
    assert judged(ao_unit.AO_FREE, record)["verdict"] == "holds"
    glow = judged(glow_unit.GLOW_FREE, record)
    assert glow["verdict"] == "holds in part" and "+100" in glow["figure"]
    soft = judged(soft_shadows.SOFT_CHEAP, record)
    assert soft["verdict"] == "holds" and "x20.0" in soft["figure"]
    modulo = judged(repeat.MODULO, record)  # x1.2 in fresh processes, paired: holds (the one-process table says x1.2 too)
    assert modulo["verdict"] == "holds" and "x1.20 [" in modulo["figure"] and "5 fresh processes" in modulo["figure"]
    assert judged(repeat.MODULO, made_up(modulo=2.0))["verdict"] == "holds in part"
    assert judged(repeat.MODULO, made_up(modulo=1.5 * NOISY / np.exp(np.log(NOISY).mean())))["verdict"] == "not decided"
    lam = judged(light.LAMBERT, record)
    assert lam["verdict"] == "holds" and "shading is 6% [6-6%]" in lam["figure"] and "5 fresh processes" in lam["figure"]
    # Shading parts from the fresh processes, not the matrix's one frame: a record without them says what to rerun.
    bare = dict(record, costs={**record["costs"], "cells": [{k: v for k, v in c.items() if k != "parts_s"}
                                                            for c in record["costs"]["cells"]]})
    assert judged(light.LAMBERT, bare)["verdict"] == "not measured"
    rows = [judged(claim, record) for claim in ec.CLAIMS]  # what the record lacks is said, not hidden
    assert any(r["verdict"] == "not measured" and "lacks what it needs" in r["figure"] for r in rows)
    assert all(r["rule"] and r["command"] == "python -m compare effects" for r in rows)
    assert judged(light.LAMBERT, None)["figure"] == "no effects record"
    # A record of the old shape (no fresh-process costs) leaves the timed claims unmeasured, saying what to rerun.
    old = {k: v for k, v in record.items() if k != "costs"}
    assert judged(ao_unit.AO_FREE, old)["verdict"] == "not measured"
    assert "rerun" in judged(ao_unit.AO_FREE, dict(old, costs={"cells": [], "extras": []}))["figure"]


def test_budget_line_is_written_the_seed_way():
    assert reflections.budget_line(reflections.SEED_BUDGET) == "360,000 + 180,000 + 140,000 = 680,000"
    assert effects.picture_name("ao (five-sample)") == "ao-five-sample"


def test_repetition_says_where_each_technique_stops(gl_context, monkeypatch):
    from renderers import meshes

    monkeypatch.setattr(meshes, "available_bytes", lambda: 2**30)  # the same verdict on any machine
    rows = repeat.repetition(n=8, size=(32, 32), copies=(1, 4096), repeats=1, progress=lambda line: None)
    by = {(r["method"], r["copies"]): r for r in rows}
    assert by[("trace", 4096)]["stopped"].startswith("out of memory")  # 4096 copies of 262,144 triangles
    assert by[("raster", 4096)]["stopped"].startswith("too many triangles")
    assert "render_s" in by[("march", 4096)] and "stopped" not in by[("march", 4096)]
    assert repeat.repetition_growth(rows, "trace")["stopped"].startswith("out of memory")
    # A measured case past the time budget is kept, says so, and is the technique's last.
    timed = repeat.repetition(n=1, size=(16, 16), copies=(1, 4), repeats=1, budget_s=0.0, progress=lambda line: None)
    assert all(r["copies"] == 1 and r["stopped"].startswith("past the") for r in timed)


def test_every_effect_is_one_unit_in_the_registry():
    from compare.bench.effects import units
    from scenes.effects import NAMES

    assert tuple(u.name for u in units.UNITS) == NAMES
    assert [r.label for r in units.ROWS] == [r.label for u in units.UNITS for r in u.rows]
    # every unit's claim is in the claims the report shows, once
    assert sorted(c.name for c in ec.CLAIMS) == sorted(c.name for c in units.CLAIMS)
