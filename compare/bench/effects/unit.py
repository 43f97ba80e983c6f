"""What one effect is to the bench (:class:`Effect`), and what every effect's module shares. An effect's module
(``compare.bench.effects.units.<effect>``) holds its judge against the effects' reference (which function of the
frames, which tolerances of ``compare.tolerances``, pass or fail), its rows of the feature matrix, its own tables
and its claims; :data:`compare.bench.effects.units.UNITS` lists them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, NamedTuple

from renderers import render
from renderers.registry import OURS, effect_support

from ...stats import spread
from .. import rules
from ..claims.protocol import (
    CLAIMS_SECTION,
    DOES_NOT_HOLD,
    EFFECTS,
    EFFECTS_COMMAND,
    HOLDS,
    IN_PART,
    NOT_DECIDED,
    SEED_OUTCOMES,
    TIMED_OUTCOMES,
    Claim,
    Measured,
    number,
)
from .costs import cell as timed_cell
from .costs import extra as timed_extra
from .costs import share_text, time_text

# The kinds of a cell that draw the effect itself, not another quantity (an approximation) or nothing.
EXACT_KINDS = ("native", "extra rays", "extra pass", "mesh copies")


class Row(NamedTuple):
    """One row of the feature matrix: its label, its ``--effects`` text and per-technique settings (a variant row
    is drawn by the techniques it names, and by the reference)."""

    label: str
    text: str
    settings: dict = {}


@dataclass(frozen=True)
class Effect:
    """One effect: ``name`` (of ``scenes.effects.NAMES``), its matrix ``rows``, ``judge(frame, reference) -> dict``
    (its part of a cell's error against the reference's frame: ``{}`` where the frame does not draw it),
    ``text(error) -> str | None`` (that part in words, for the matrix's cell), its ``claims`` and ``match``: for
    matched error (``compare.bench.effects.matching``), the reference's ray-count setting, the error measure and the
    pixels it is read on (``"penumbra"`` or ``"all"``)."""

    name: str
    rows: tuple = ()
    judge: Callable | None = None
    text: Callable | None = None
    claims: tuple = ()
    match: tuple | None = None


def exact_methods(name: str) -> tuple:
    """Ours that draw effect ``name`` itself (not by approximation), in OURS' order."""
    return tuple(m for m in OURS if effect_support(m)[name][0] in EXACT_KINDS)


def inexact_cell(record: dict, label: str) -> dict | None:
    """The first cell of the matrix row starting ``label`` that does not draw the effect itself."""
    return next((c for c in record["matrix"] if c["effect"].startswith(label) and c["kind"] not in EXACT_KINDS), None)


def timed(method: str, scene, settings: dict, repeats: int) -> tuple:
    """The last of ``repeats`` frames and the spread of their render and setup seconds."""
    renders, setups, frame = [], [], None
    for _ in range(repeats):
        frame = render(method, scene, **settings)
        renders.append(frame.stats["render_s"])
        setups.append(frame.stats["setup_s"])
    return frame, spread(renders), spread(setups)


def by_depth(text_of, n, size, repeats, depths, methods, progress) -> list:
    """Rays (steps) and time of ``methods`` against a depth, the effect ``text_of(depth)``."""
    from scenes import Scene, view_camera
    from scenes.effects import parse

    rows = []
    for depth in depths:
        scene = Scene(n, view_camera(*size), effects=parse(text_of(depth)))
        for method in methods:
            progress(f"effects: {text_of(depth)} by {method} ...")
            frame, render_s, _ = timed(method, scene, {}, repeats)
            rows.append({"depth": depth, "method": method, "render_s": render_s,
                         **{k: frame.stats.get(k) for k in ("rays_by_kind", "steps_by_kind") if frame.stats.get(k)}})
    return rows


def image_text(error: dict, key: str = "image", what: str = "image") -> str:
    """An image error of a cell in words: its mean and share above 8 levels."""
    part = error[key]
    return f"{what} mean |error| {part['mean_abs']:.1f}/255, {100 * part['above_8_fraction']:.1f}% > 8"


# --------------------------------------------------------------------------
# What the effects' claims share: the record's cells and the fresh-process costs.
# --------------------------------------------------------------------------

def cell(record, effect, method):
    """The matrix's cell of ``effect`` (its row label) by ``method``."""
    return next(c for c in record["matrix"] if c["effect"] == effect and c["method"] == method)


def one_process(spread) -> str:
    """A median of one process's renders with their range, in parentheses: not an interval (the sweep's and the
    fresh-process costs' are in brackets)."""
    return (f"{1e3 * spread['median']:.3g} ms (one process, min-max {1e3 * spread['min']:.3g}-"
            f"{1e3 * spread['max']:.3g})")


def share(record, method, effect, base="light") -> dict:
    """The extra render time of ``effect`` over ``base`` as a share of the base's (ratio - 1), its interval's
    ends and the processes, from the fresh-process costs; nan ends (one process) decide nothing."""
    found = timed_extra(record["costs"], method, effect, base)["render_s"]
    low, high = (math.nan if v is None else v for v in found["ci"])
    return {"share": found["ratio"] - 1, "share_low": low - 1, "share_high": high - 1,
            "processes": found["processes"], "covers_zero": found["covers_one"]}


def timed_text(record, method, effect) -> str:
    """A cell's fresh-process render time with its interval."""
    return time_text(timed_cell(record["costs"], method, effect)["render_s"])


def claim(name, seed, words, rule, measure, judge, outcomes=SEED_OUTCOMES, section=CLAIMS_SECTION) -> Claim:
    """An effect claim: measured from the effects record, by ``python -m compare effects``."""
    return Claim(name, seed, words, rule, EFFECTS, measure=lambda inputs: measure(inputs.effects), judge=judge,
                 command=EFFECTS_COMMAND, outcomes=outcomes, section=section)


def image_error_text(error) -> str:
    """A cell's image error against the reference in words, for a claim's figure."""
    image = (error or {}).get("image")
    return "no figure" if not image else (f"mean |error| {image['mean_abs']:.2f}/255, "
                                          f"{100 * image['above_8_fraction']:.2f}% of pixels off by more than 8")



FREE_RULE = ("Judged on the effect's extra render time as a share of the light-only march's, timed in the same "
             "fresh processes (rules.toml's processes, each with a warm-up and shuffled rounds) and paired in each: "
             "the ratio of geometric means with its Student t interval (rules.toml's level) over the processes. "
             "Holds when the effect adds no ray, step or DE evaluation and the whole interval is at most rules.toml's "
             "marginal share (its upper end); in part when it adds no work but the whole interval lies above that "
             "share (its lower end); does not hold when it adds work; not decided otherwise (an interval across the "
             "margin, or a single process: a cost inside the noise is no support).")


def free_verdict(extra_evaluations: int, share_high: float, share_low: float) -> str:
    """:data:`FREE_RULE` on the effect's extra work and its extra share's interval, upper and lower end."""
    if extra_evaluations:
        return DOES_NOT_HOLD
    if share_high <= rules.MARGINAL:
        return HOLDS
    return IN_PART if share_low > rules.MARGINAL else NOT_DECIDED


def free(record, effect) -> Measured:
    """March's ``effect`` against its light-only frame: its extra work and extra share (:data:`FREE_RULE`)."""
    found = cell(record, effect, "march")
    extra = sum(sum(v.values()) for v in found["extra_work"].values())
    return Measured({"extra_evaluations": extra, **share(record, "march", effect)},
                    f"march {effect}: {timed_text(record, 'march', effect)} against "
                    f"{timed_text(record, 'march', 'light')} light-only; extra "
                    f"{share_text(timed_extra(record['costs'], 'march', effect)['render_s'])}; {extra:,} extra DE steps")


def free_claim(name, seed, words, effect) -> Claim:
    """A claim that ``effect`` comes free to march (:data:`FREE_RULE`)."""
    return claim(name, seed, words, FREE_RULE, lambda record: free(record, effect),
                 lambda d: free_verdict(d["extra_evaluations"], number(d["share_high"]), number(d["share_low"])),
                 outcomes=TIMED_OUTCOMES)


def drawn(frame) -> list:
    """The effects a frame was drawn with, by name."""
    from scenes.effects import parse

    return parse(frame.stats["effects"]).names() if frame.stats.get("effects") else []


def whole_image(frame, reference, name: str) -> dict:
    """The whole image's error (``compare.effects.whole_image_error``) where the frame draws effect ``name``: for
    effects that reach past the surfaces both hit."""
    from ... import effects as judge

    return {"whole_image": judge.whole_image_error(frame, reference)} if name in drawn(frame) else {}
