"""Soft shadows: the light's visibility (march's one-march penumbra, trace's N-ray area light) against the
reference's, matched sample rays, and the claim that they cost little."""
from __future__ import annotations

import math

from .... import effects as judge
from .... import tolerances as tol
from ... import rules
from ...claims.protocol import DOES_NOT_HOLD, HOLDS, IN_PART, NOT_DECIDED, TIMED_OUTCOMES, Measured, number
from ..costs import extra as timed_extra
from ..costs import share_text
from ..unit import Effect, Row, cell, claim, share, timed_text

NAME = "soft-shadows"
ROWS = (Row("soft-shadows", "soft-shadows"),)
# Matched error (compare.bench.effects.matching): the reference's ray-count setting, the error measure, and where it
# is read: in the reference's penumbra (strictly between lit and dark), where the effect is; everywhere else one
# shadow ray is exact and would hide the difference in lit and dark pixels.
MATCH = ("shadow_rays", judge.penumbra_error, "penumbra")


def measure(frame, reference) -> dict:
    """The light visibility's error (``compare.effects.penumbra_error``) where both frames have one."""
    if "visibility" not in frame.maps or "visibility" not in reference.maps:
        return {}
    return {"penumbra": judge.penumbra_error(frame, reference)}


def passes(error: dict) -> bool:
    """A penumbra close to the area light: mean error at most ``PENUMBRA_MEAN_ABS``, Pearson at least
    ``PENUMBRA_MIN_PEARSON``."""
    return error["mean_abs_error"] <= tol.PENUMBRA_MEAN_ABS and error["pearson"] >= tol.PENUMBRA_MIN_PEARSON


def text(error: dict) -> str | None:
    return f"visibility mean |error| {error['penumbra']['mean_abs_error']:.3f}" if "penumbra" in error else None


SEED_SOFT = "Another effect Is soft shadows. And again, it doesn't add much computation at all."
SOFT_RULE = ("Judged on render times paired in the same fresh processes (ratios of geometric means with their "
             "Student t intervals over the processes, as in the free rule): holds when march's soft shadows take no "
             "more steps than its hard shadows (the same shadow march) and the whole interval of their extra share "
             "over the hard shadows is at most rules.toml's marginal share; in part when they cost more than that but "
             "the whole interval lies below trace's N-ray area light over its hard shadows (the lower end of trace's "
             "ratio above the upper end of march's); does not hold when trace's upper end is at most march's lower "
             "end; not decided otherwise.")


def soft_verdict(extra_over_hard: int, share_high: float, share_low: float, trace_low: float,
                 trace_high: float) -> str:
    """:data:`SOFT_RULE` on march's extra steps, the interval of its extra share over its hard shadows (upper,
    lower end) and the interval of trace's soft-over-hard ratio (lower, upper end)."""
    if extra_over_hard <= 0 and share_high <= rules.MARGINAL:
        return HOLDS
    if trace_low > 1 + share_high:
        return IN_PART
    return DOES_NOT_HOLD if trace_high <= 1 + share_low else NOT_DECIDED


def soft_cheap(record) -> Measured:
    soft, hard = cell(record, "soft-shadows", "march"), cell(record, "shadows", "march")
    steps = sum((soft["extra_work"].get("steps_by_kind") or {}).values())
    hard_steps = sum((hard["extra_work"].get("steps_by_kind") or {}).values())
    found = share(record, "march", "soft-shadows", "shadows")
    trace = timed_extra(record["costs"], "trace", "soft-shadows", "shadows")["render_s"]
    trace_low, trace_high = (math.nan if v is None else v for v in trace["ci"])
    return Measured({"extra_steps_over_hard": steps - hard_steps, **found, "trace_factor": trace["ratio"],
                     "trace_low": trace_low, "trace_high": trace_high},
                    f"march soft {timed_text(record, 'march', 'soft-shadows')} vs hard "
                    f"{timed_text(record, 'march', 'shadows')}: "
                    f"extra {share_text(timed_extra(record['costs'], 'march', 'soft-shadows', 'shadows')['render_s'])}, "
                    f"{steps - hard_steps:+,} steps; trace's area light {timed_text(record, 'trace', 'soft-shadows')} "
                    f"costs x{trace['ratio']:.1f} [{trace_low:.1f}-{trace_high:.1f}] its hard shadows "
                    f"({timed_text(record, 'trace', 'shadows')})")


SOFT_CHEAP = claim("soft_cheap", "000", SEED_SOFT, SOFT_RULE, soft_cheap,
                   lambda d: soft_verdict(d["extra_steps_over_hard"], number(d["share_high"]), number(d["share_low"]),
                                          number(d["trace_low"]), number(d["trace_high"])),
                   outcomes=TIMED_OUTCOMES)

UNIT = Effect(NAME, ROWS, measure, text, (SOFT_CHEAP,), MATCH)
