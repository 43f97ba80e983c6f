"""The effect claims' rules: each outcome reachable, and the figures read from the record they are given."""
import pytest

from compare.bench import effect_claims as ec
from compare.bench import effects
from compare.bench.protocol import Inputs


def judged(claim, record) -> dict:
    """The claim's row, measured from ``record`` as the report measures it."""
    return claim.run(Inputs(effects=record))


# (extra work, overhead at its most, at its least): a cost inside the noise is not decided, never "holds".
@pytest.mark.parametrize("args, verdict", [((0, 0.05, -0.05), "holds"), ((0, 0.5, -0.1), "not decided"),
                                           ((0, 0.5, 0.3), "holds in part"), ((10, 0.0, -0.1), "does not hold")])
def test_free_rule(args, verdict):
    assert ec.free_verdict(*args) == verdict


# (extra steps over hard, overhead at its most, at its least, trace's factor)
@pytest.mark.parametrize("args, verdict", [((0, 0.05, -0.1, 20.0), "holds"), ((0, 0.5, 0.2, 20.0), "holds in part"),
                                           ((100, 0.0, -0.1, 20.0), "holds in part"),
                                           ((100, 0.7, 0.5, 1.2), "does not hold"),
                                           ((0, 0.7, 0.1, 1.4), "not decided")])
def test_soft_rule(args, verdict):
    assert ec.soft_verdict(*args) == verdict


@pytest.mark.parametrize("ratio, verdict", [(1.2, "holds"), (2.0, "holds in part"), (5.0, "does not hold")])
def test_modulo_rule(ratio, verdict):
    assert ec.modulo_verdict(ratio) == verdict


@pytest.mark.parametrize("args, verdict", [((0, 0.05), "holds"), ((0, 0.4), "holds in part"), ((5, 0.0), "does not hold")])
def test_lambert_rule(args, verdict):
    assert ec.lambert_verdict(*args) == verdict


def test_lights_reflections_like_tracing_and_budget_rules():
    assert ec.lights_verdict(True) == "holds" and ec.lights_verdict(False) == "does not hold"
    assert ec.reflections_verdict(False, False) == "holds"
    assert ec.reflections_verdict(False, True) == "holds in part"
    assert ec.reflections_verdict(True, True) == "does not hold"
    assert [ec.like_tracing_verdict(*a) for a in ((True, True, True), (True, False, True), (False, True, False),
                                                  (False, False, False))] == \
        ["holds", "holds in part", "holds in part", "does not hold"]
    assert [ec.recursive_verdict(*a) for a in ((True, True), (True, False), (False, True))] == \
        ["holds", "holds in part", "does not hold"]
    assert ec.budget_verdict(True, 690_000, 680_000, 0.5) == "holds"
    assert ec.budget_verdict(True, 900_000, 680_000, 0.5) == "holds in part"
    assert ec.budget_verdict(True, 680_000, 680_000, 0.2) == "holds in part"
    assert ec.budget_verdict(False, 680_000, 680_000, 0.5) == "does not hold"


def spread(ms):
    return {"median": ms / 1e3, "min": ms / 1e3, "max": ms / 1e3}


def cell(effect, method, ms, kind="native", extra=None, error=None, **more):
    return {"effect": effect, "method": method, "kind": kind, "how": "", "render_s": spread(ms),
            "setup_s": spread(1.0), "extra_ms": 0.0, "extra_work": extra or {}, "error": error, **more}


def test_claims_read_their_figures_from_the_record():
    record = {
        "matrix": [cell("light", "march", 20.0), cell("ao", "march", 20.5), cell("glow", "march", 40.0),
                   cell("shadows", "march", 30.0, extra={"steps_by_kind": {"shadow": 1000}}),
                   cell("soft-shadows", "march", 31.0, extra={"steps_by_kind": {"shadow": 1000}}),
                   cell("shadows", "trace", 30.0), cell("soft-shadows", "trace", 600.0),
                   cell("light", "trace", 50.0, render_parts={"cast_s": 0.045, "secondary_s": 0.005},
                        rays_by_kind={"primary": 100, "shadow": 0})],
        "repetition": [{"method": "march", "copies": 1, "render_s": spread(10.0), "setup_s": spread(0.5)},
                       {"method": "march", "copies": 64, "render_s": spread(12.0), "setup_s": spread(0.5)}],
    }
    assert judged(ec.AO_FREE, record)["verdict"] == "holds"
    glow = judged(ec.GLOW_FREE, record)
    assert glow["verdict"] == "holds in part" and "+100%" in glow["figure"]
    soft = judged(ec.SOFT_CHEAP, record)
    assert soft["verdict"] == "holds" and "x20.0" in soft["figure"]
    modulo = judged(ec.MODULO, record)
    assert modulo["verdict"] == "holds" and "x1.20" in modulo["figure"]
    lam = judged(ec.LAMBERT, record)
    assert lam["verdict"] == "holds" and "10%" in lam["figure"]
    rows = [judged(claim, record) for claim in ec.CLAIMS]  # what the record lacks is said, not hidden
    assert any(r["verdict"] == "not measured" and "lacks what it needs" in r["figure"] for r in rows)
    assert all(r["rule"] and r["command"] == "python -m compare effects" for r in rows)
    assert judged(ec.LAMBERT, None)["figure"] == "no effects record"


def test_budget_line_is_written_the_seed_way():
    assert effects.budget_line(effects.SEED_BUDGET) == "360,000 + 180,000 + 140,000 = 680,000"
    assert effects.picture_name("ao (five-sample)") == "ao-five-sample"


def test_repetition_says_where_each_technique_stops(gl_context, monkeypatch):
    from renderers import meshes

    monkeypatch.setattr(meshes, "available_bytes", lambda: 2**30)  # the same verdict on any machine
    rows = effects.repetition(n=8, size=(32, 32), copies=(1, 4096), repeats=1, progress=lambda line: None)
    by = {(r["method"], r["copies"]): r for r in rows}
    assert by[("trace", 4096)]["stopped"].startswith("out of memory")  # 4096 copies of 262,144 triangles
    assert by[("raster", 4096)]["stopped"].startswith("too many triangles")
    assert "render_s" in by[("march", 4096)] and "stopped" not in by[("march", 4096)]
    assert effects.repetition_growth(rows, "trace")["stopped"].startswith("out of memory")
    # A measured case past the time budget is kept, says so, and is the technique's last.
    timed = effects.repetition(n=1, size=(16, 16), copies=(1, 4), repeats=1, budget_s=0.0, progress=lambda line: None)
    assert all(r["copies"] == 1 and r["stopped"].startswith("past the") for r in timed)
