"""Glow (a missed ray's closest approach): the whole image against the reference's, and the claim that it comes
free to march."""
from __future__ import annotations

from .... import effects as judge
from .... import tolerances as tol
from ..unit import Effect, Row, free_claim, image_text, whole_image

NAME = "glow"
ROWS = (Row("glow", "glow"),)


def measure(frame, reference) -> dict:
    """The whole image's error where the frame glows: glow reaches past the surfaces both hit."""
    return whole_image(frame, reference, NAME)


def passes(error: dict) -> bool:
    """A mesh method's glow against march's (its whole-image error): ``GLOW_MEAN_ABS``, ``GLOW_ABOVE_8``."""
    return judge.image_passes(error, tol.GLOW_MEAN_ABS, tol.GLOW_ABOVE_8)


def text(error: dict) -> str | None:
    return image_text(error, "whole_image", "whole image") if "whole_image" in error else None


SEED_GLOW = "Glow is another effect you can get for free."
GLOW_FREE = free_claim("glow_free", "000", SEED_GLOW, "glow")

UNIT = Effect(NAME, ROWS, measure, text, (GLOW_FREE,))
