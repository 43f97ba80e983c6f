"""The light (seed 001's point light, Lambert and inverse square, the ground): every lit frame's image error."""
from __future__ import annotations

from .... import effects as judge
from ...claims.protocol import TIMED_OUTCOMES, Measured, number
from ..costs import cell as timed_cell
from ..costs import part_share, time_text
from ..unit import Effect, Row, cell, claim, free_verdict

NAME = "light"
ROWS = (Row("light", "light"),)


def measure(frame, reference) -> dict:
    """The colour against the reference's on the pixels both see on the same surface: every lit frame's part."""
    return {"image": judge.image_error(frame, reference)}


SEED_LAMBERT = ("This is super simple to implement and it makes things look way better with only a marginal "
                "increase in processing time because we don't actually have to cast any new rays. / [inverse-square] "
                "it didn't add any more rays so it didn't affect compute time too much.")
LAMBERT_RULE = ("Judged on trace's lit frame (one point light), timed in the effects' fresh processes: holds when it "
                "casts no ray beyond one per pixel and shading (Lambert and inverse square, and the colour made from "
                "it: the span's secondary and shade parts) takes at most rules.toml's marginal share of its span, the "
                "whole interval (the ratio of geometric means over the processes, paired inside each, its upper end); "
                "in part when no rays are added but the whole interval lies above that share; does not hold when "
                "shading adds rays; not decided otherwise (an interval across the margin).")
# The parts of trace's span that shade (renderers/trace: its kernel's secondary pass, then the colour).
SHADING_PARTS = ("secondary_s", "shade_s")


def lambert(record) -> Measured:
    found = cell(record, "light", "trace")
    rays = found.get("rays_by_kind") or {}
    extra = sum(v for k, v in rays.items() if k != "primary")
    timed = timed_cell(record["costs"], "trace", "light")
    share = part_share(timed, SHADING_PARTS)
    low, high = share["ci"]
    return Measured({"extra_rays": extra, "share": share["ratio"], "share_low": low, "share_high": high,
                     "processes": share["processes"]},
                    f"trace, lit by one point light: {rays.get('primary', 0):,} primary rays and {extra:,} others; "
                    f"shading is {100 * share['ratio']:.0f}% [{100 * low:.0f}-{100 * high:.0f}%] of its "
                    f"{time_text(timed['render_s'])} span ({share['processes']} fresh processes)")


LAMBERT = claim("lambert", "001", SEED_LAMBERT, LAMBERT_RULE, lambert,
                lambda d: free_verdict(d["extra_rays"], number(d["share_high"]), number(d["share_low"])),
                outcomes=TIMED_OUTCOMES)

# Its image error in words is the matrix's own, for a cell no other effect's words describe.
UNIT = Effect(NAME, ROWS, measure, claims=(LAMBERT,))
