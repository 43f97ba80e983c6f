"""Ambient occlusion: each technique's occlusion against the reference's hemisphere rays, matched sample rays, and
the claim that march's comes free."""
from __future__ import annotations

from .... import effects as judge
from .... import tolerances as tol
from ..unit import Effect, Row, free_claim

NAME = "ao"
ROWS = (Row("ao", "ao"), Row("ao (five-sample)", "ao", {"march": {"ao_method": "five-sample"}}))
# What each technique's AO is when its row names no variant (its default setting).
DEFAULT_VARIANT = {"march": "step count", "raster": "screen-space"}
# Matched error (compare.bench.effects.matching): the reference's ray-count setting, the measure, every pixel.
MATCH = ("ao_rays", judge.ao_error, "all")


def measure(frame, reference) -> dict:
    """The occlusion's error (``compare.effects.ao_error``) where both frames have an AO map."""
    if "ao" not in frame.maps or "ao" not in reference.maps:
        return {}
    return {"ao": judge.ao_error(frame, reference)}


def passes(error: dict, step_count: bool = False) -> bool:
    """Occlusion that tracks the hemisphere rays: Spearman at least ``AO_MIN_SPEARMAN`` (``STEP_AO_MIN_SPEARMAN``
    for the step count, a proxy that only has to correlate)."""
    return error["spearman"] >= (tol.STEP_AO_MIN_SPEARMAN if step_count else tol.AO_MIN_SPEARMAN)


def text(error: dict) -> str | None:
    if "ao" not in error:
        return None
    return f"AO mean |error| {error['ao']['mean_abs_error']:.3f}, Spearman {error['ao']['spearman']:.2f}"


def variant(cell: dict) -> str:
    """A matrix cell's AO variant: its row's, or the technique's default."""
    return cell["effect"].partition(" ")[2].strip("()") or DEFAULT_VARIANT.get(cell["method"], "")


SEED_AO_FREE = "[ambient occlusion] This works great in practice, and it doesn't have any extra calculations."
AO_FREE = free_claim("ao_free", "000", SEED_AO_FREE, "ao")

UNIT = Effect(NAME, ROWS, measure, text, (AO_FREE,), MATCH)
