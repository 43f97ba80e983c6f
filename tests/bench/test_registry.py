"""The one claim registry: every claim and hard case registered once, and each claim's rule driven,
through the claim itself, to each of its verdicts."""
import math

import pytest

from compare.bench.claims import costs as cost_claims
from compare.bench.claims import effects as effect_claims
from compare.bench.claims import hardcases
from compare.bench.claims import march as march_claims
from compare.bench.claims import registry as claims
from compare.bench.claims import seeds as seed_claims
from compare.bench.claims.protocol import (
    CASE_OUTCOMES,
    CLAIMS_SECTION,
    DOES_NOT_HOLD,
    FACTS_SECTION,
    HARD_CASES_SECTION,
    HOLDS,
    IN_PART,
    NOT_DECIDED,
    NOT_MEASURED,
    SWEEP,
    Claim,
    Inputs,
    Measured,
)

MODULES = (seed_claims, march_claims, cost_claims, effect_claims, hardcases)


def defined(module):
    """The Claims a module defines, alone or in tuples."""
    for value in vars(module).values():
        for item in value if isinstance(value, tuple) else (value,):
            if isinstance(item, Claim):
                yield item


def test_every_claim_and_hard_case_is_registered_once():
    made = {id(c): c for module in MODULES for c in defined(module)}
    assert sorted(id(c) for c in claims.REGISTRY) == sorted(made)  # all of them, none twice
    assert len({c.name for c in claims.REGISTRY}) == len(claims.REGISTRY) == 30
    assert len(claims.REGISTRY.in_section(CLAIMS_SECTION)) == 18
    # Counts true by how the counters are built leave the verdict table.
    assert {c.name for c in claims.REGISTRY.in_section(FACTS_SECTION)} == {"lights", "ray_budget"}
    assert claims.REGISTRY.in_section(HARD_CASES_SECTION) == hardcases.CASES
    assert all(c.outcomes == CASE_OUTCOMES and c.fix for c in hardcases.CASES)
    assert all(c.seed in ("000", "001", "000, 001") and c.words and c.rule for c in claims.REGISTRY.in_section(CLAIMS_SECTION))
    with pytest.raises(ValueError, match="twice"):
        claims.Registry([seed_claims.TRIANGLES, seed_claims.TRIANGLES])
    with pytest.raises(KeyError, match="no claim 'nope'"):
        claims.REGISTRY.get("nope")


# For every seed claim, figures (only those its rule reads) that give each of its verdicts.
OUTCOMES = {
    "triangles": {HOLDS: {"tetrahedra": 250_000, "triangles": 1_000_000},
                  IN_PART: {"tetrahedra": 1_048_576, "triangles": 4_194_304},
                  DOES_NOT_HOLD: {"tetrahedra": 300_000, "triangles": 1_200_000}},
    "march_cost": {HOLDS: {"within_budget": True, "equivalent": True, "decided_slower": False,
                           "march_growth_per_level": 1.5, "mesh_growth": 4.0},
                   IN_PART: {"within_budget": True, "equivalent": False, "decided_slower": True,
                             "march_growth_per_level": 1.2, "mesh_growth": 4.0},
                   DOES_NOT_HOLD: {"within_budget": True, "equivalent": False, "decided_slower": True,
                                   "march_growth_per_level": 1.2, "mesh_growth": math.nan},
                   NOT_DECIDED: {"within_budget": False, "equivalent": True, "decided_slower": False,
                                 "march_growth_per_level": 1.0, "mesh_growth": 4.0}},
    "convergence": {k: dict(zip(("fraction_ratios_in_0_1", "fit_r2", "steps_per_decade",
                                 "steps_per_decade_predicted_from_ratio"), v))
                    for k, v in {HOLDS: (0.95, 0.99, 3.0, 3.1), IN_PART: (0.95, 0.5, 3.0, 3.0),
                                 DOES_NOT_HOLD: (0.2, math.nan, 3.0, 3.0)}.items()},
    "ambient_occlusion": {HOLDS: {"spearman_steps_vs_occlusion": 0.7, "spearman_depth_vs_occlusion": 0.1},
                          IN_PART: {"spearman_steps_vs_occlusion": 0.35, "spearman_depth_vs_occlusion": 0.1},
                          DOES_NOT_HOLD: {"spearman_steps_vs_occlusion": math.nan, "spearman_depth_vs_occlusion": 0.1}},
    "de_bound": {HOLDS: {"over_estimates": 0}, DOES_NOT_HOLD: {"over_estimates": 1}},
    "ray_tracing_slow": {HOLDS: {"total_verdicts": ["slower", "slower"], "trace_render_vs_march": "slower"},
                         IN_PART: {"total_verdicts": ["slower", "slower"], "trace_render_vs_march": "faster"},
                         DOES_NOT_HOLD: {"total_verdicts": ["slower", "faster"], "trace_render_vs_march": "slower"},
                         NOT_DECIDED: {"total_verdicts": ["slower", "not decided"], "trace_render_vs_march": "slower"}},
    "real_time": {HOLDS: {"top_60fps_at_largest": {"raster": 8, "trace": 6, "march": None}},
                  IN_PART: {"top_60fps_at_largest": {"raster": 4, "trace": 6, "march": 2}},
                  DOES_NOT_HOLD: {"top_60fps_at_largest": {"raster": None, "trace": 6, "march": 3}}},
    "better_estimate": {HOLDS: {"steps_per_hit": {"exact": 5.0, "planes": 9.0}, "time": "faster"},
                        IN_PART: {"steps_per_hit": {"exact": 5.0, "planes": 9.0}, "time": "slower"},
                        NOT_DECIDED: {"steps_per_hit": {"exact": 5.0, "planes": 9.0}, "time": "not decided"},
                        DOES_NOT_HOLD: {"steps_per_hit": {"exact": 9.0, "planes": 9.0}, "time": "faster"}},
    "fixed_step": {k: dict(zip(("worse_at_equal_cost", "steps_ratio_at_equal_error", "time_ratio_at_equal_error"), v))
                   for k, v in {HOLDS: (True, 20.0, 20.0), IN_PART: (True, 2.0, 2.0),
                                DOES_NOT_HOLD: (False, math.nan, math.nan)}.items()},
    "min_of_n": {HOLDS: {"growth_per_level": 3.0, "slower_than_trace_at_top": True},
                 IN_PART: {"growth_per_level": 3.0, "slower_than_trace_at_top": False},
                 DOES_NOT_HOLD: {"growth_per_level": math.nan, "slower_than_trace_at_top": False}},
    "lambert": {HOLDS: {"extra_rays": 0, "share_high": 0.08, "share_low": 0.05},
                IN_PART: {"extra_rays": 0, "share_high": 0.5, "share_low": 0.4},
                NOT_DECIDED: {"extra_rays": 0, "share_high": 0.12, "share_low": 0.08},
                DOES_NOT_HOLD: {"extra_rays": 5, "share_high": 0.0, "share_low": 0.0}},
    "lights": {HOLDS: {"proportional": True}, DOES_NOT_HOLD: {"proportional": False}},
    "ray_budget": {HOLDS: {"rules_hold": True, "total": 690_000, "sky": 0.5},
                   IN_PART: {"rules_hold": True, "total": 900_000, "sky": 0.5},
                   DOES_NOT_HOLD: {"rules_hold": False, "total": 680_000, "sky": 0.5}},
    "reflections": {HOLDS: {"raster_can": False, "march_matches": False},
                    IN_PART: {"raster_can": False, "march_matches": True},
                    DOES_NOT_HOLD: {"raster_can": True, "march_matches": True}},
    "like_tracing": {HOLDS: {"shadows_pass": True, "reflections_match": True, "dof_match": True},
                     IN_PART: {"shadows_pass": False, "reflections_match": True, "dof_match": True},
                     DOES_NOT_HOLD: {"shadows_pass": False, "reflections_match": False, "dof_match": False}},
    "recursive": {HOLDS: {"trace_recurses": True, "march_matches": True},
                  IN_PART: {"trace_recurses": True, "march_matches": False},
                  DOES_NOT_HOLD: {"trace_recurses": False, "march_matches": True}},
    **{name: {HOLDS: {"extra_evaluations": 0, "share_high": 0.05, "share_low": -0.05},
              IN_PART: {"extra_evaluations": 0, "share_high": 0.7, "share_low": 0.3},
              DOES_NOT_HOLD: {"extra_evaluations": 10, "share_high": 0.0, "share_low": 0.0},
              # an interval across the margin: no support either way
              NOT_DECIDED: {"extra_evaluations": 0, "share_high": 0.5, "share_low": -0.1}}
       for name in ("ao_free", "glow_free")},
    "soft_cheap": {HOLDS: {"extra_steps_over_hard": 0, "share_high": 0.05, "share_low": -0.05,
                           "trace_low": 19.0, "trace_high": 21.0},
                   IN_PART: {"extra_steps_over_hard": 100, "share_high": 0.1, "share_low": 0.0,
                             "trace_low": 19.0, "trace_high": 21.0},
                   DOES_NOT_HOLD: {"extra_steps_over_hard": 100, "share_high": 0.7, "share_low": 0.5,
                                   "trace_low": 1.1, "trace_high": 1.3},
                   NOT_DECIDED: {"extra_steps_over_hard": 100, "share_high": 0.7, "share_low": 0.1,
                                 "trace_low": 1.3, "trace_high": 1.5}},
    "modulo": {HOLDS: {"ratio_low": 1.1, "ratio_high": 1.3}, IN_PART: {"ratio_low": 1.8, "ratio_high": 2.2},
               DOES_NOT_HOLD: {"ratio_low": 4.0, "ratio_high": 5.0}, NOT_DECIDED: {"ratio_low": 1.3, "ratio_high": 1.7}},
}


def test_every_claim_has_figures_for_each_of_its_verdicts():
    judged = claims.REGISTRY.in_section(CLAIMS_SECTION) + claims.REGISTRY.in_section(FACTS_SECTION)
    assert set(OUTCOMES) == {c.name for c in judged}
    for claim in judged:
        assert set(OUTCOMES[claim.name]) == set(claim.outcomes), claim.name


@pytest.mark.parametrize("name, outcome", [(n, o) for n, by in OUTCOMES.items() for o in by])
def test_each_rule_reaches_each_verdict_through_its_claim(name, outcome):
    claim = claims.REGISTRY.get(name)
    numbers = OUTCOMES[name][outcome]
    assert claim.verdict(numbers) == outcome  # judged on the JSON form: nan arrives as None
    assert claim.row(Measured(numbers, "figure"))["verdict"] == outcome


def test_a_claim_that_cannot_be_measured_says_why():
    def broken(inputs):
        raise LookupError("no march levels")

    claim = Claim("x", "000", "words", "rule", SWEEP, measure=broken, judge=lambda d: HOLDS)
    unmeasured = claim.run(Inputs())  # no records at all
    assert unmeasured["verdict"] == NOT_MEASURED and unmeasured["figure"] == "no sweep records"
    failed = claim.run(Inputs(records=[]))
    assert failed["verdict"] == NOT_MEASURED and failed["figure"] == "LookupError: no march levels"
    with pytest.raises(ValueError, match="may only say"):
        Claim("y", "000", "w", "r", SWEEP, measure=broken, judge=lambda d: "maybe").verdict({})


def test_the_sweep_claims_run_from_records_through_the_registry():
    from tests.bench.test_claims import _synthetic

    rows = claims.run_all([c for c in claims.REGISTRY.in_section(CLAIMS_SECTION) if c.source == SWEEP],
                          Inputs(records=_synthetic()))
    assert [r["name"] for r in rows] == ["march_cost", "ray_tracing_slow", "better_estimate"]
    # The synthetic records hold no pareto pair: that claim says so; the others are judged.
    assert [r["verdict"] for r in rows] == [IN_PART, HOLDS, NOT_MEASURED]
    assert "pareto" in rows[-1]["figure"] and all(r["seconds"] >= 0 for r in rows)
