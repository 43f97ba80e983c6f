"""Values a user types (a level, a size, a vector, a bounded number), parsed and bounded once. The command line
and the demo server both take these; each raises ValueError naming the value and what to pass instead (the
command line turns it into an argparse error, the server into a 400 naming the parameter).
"""
from __future__ import annotations

import math
import re

from renderers.settings import shown

MAX_SIDE = 8192
MAX_PIXELS = MAX_SIDE * MAX_SIDE
# The tetrahedron is 2 units wide; an eye farther than this sees it below a
# float32 ulp of a pixel, and float32 GL matrices overflow long before 1e300.
MAX_COORDINATE = 1e6


def vector(text: str) -> tuple:
    """X,Y,Z: three finite numbers, each within MAX_COORDINATE."""
    try:
        values = tuple(float(p) for p in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"expected three numbers like 3,2.2,3.8, got {shown(text)}")
    if max(abs(v) for v in values) > MAX_COORDINATE:
        raise ValueError(f"coordinates must be within +-{MAX_COORDINATE:g} "
                                         f"(the object is 2 units wide), got {shown(text)}")
    return values


def size(text: str) -> tuple:
    """WIDTHxHEIGHT, each side from 1 to MAX_SIDE (8192) pixels."""
    try:
        width, height = (int(p) for p in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"expected WIDTHxHEIGHT like 600x600, got {shown(text)}") from None
    if not (1 <= width <= MAX_SIDE and 1 <= height <= MAX_SIDE):
        raise ValueError(f"size must be positive and at most {MAX_SIDE}x{MAX_SIDE} (each side), got {shown(text)}")
    return width, height


def whole_number(minimum: int, name: str, maximum: int | None = None):
    """An argparse type: a whole number in [minimum, maximum], refused naming ``name``."""
    def parse(text: str) -> int:
        if not re.fullmatch(r"[+-]?\d{1,12}", text.strip()):
            raise ValueError(f"{name} must be a whole number"
                                             + (f" from {minimum} to {maximum}" if maximum is not None else "")
                                             + f", got {shown(text)}")
        return whole_value(int(text), name, minimum, maximum)

    return parse


def whole_value(value, name: str, minimum: int, maximum: int | None = None) -> int:
    """``value`` (a number read from JSON, or parsed) when it is a whole number in [minimum, maximum]; ValueError
    naming ``name`` otherwise (true and false are not numbers here)."""
    bound = f"from {minimum} to {maximum}" if maximum is not None else f">= {minimum}"
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{name} must be a whole number {bound}, got {shown(repr(value))}")
    if value < minimum or (maximum is not None and value > maximum):
        raise ValueError(f"{name} must be {bound}, got {value}")
    return value


def number(name: str, low: float, high: float, low_open: bool = True, high_open: bool = False):
    """An argparse type: a finite number in (low, high] (each end closed or open as ``low_open`` and
    ``high_open`` say)."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"{name} must be a number, got {shown(text)}") from None
        above = value > low if low_open else value >= low
        below = value < high if high_open else value <= high
        if not math.isfinite(value) or not above or not below:
            raise ValueError(f"{name} must be {'>' if low_open else '>='} {low:g} and {'<' if high_open else '<='} "
                             f"{high:g}, got {shown(text)}")
        return value

    return parse


def fov(name: str):
    """The vertical field of view in degrees, within the camera's own bound (``scenes.camera.MAX_FOV``)."""
    from scenes.camera import MAX_FOV

    return number(name, 0.0, MAX_FOV, high_open=True)


def level(text: str) -> int:
    from scenes.sierpinski import MAX_LEVEL

    return whole_number(0, "n", MAX_LEVEL)(text)


def folder_name(text: str) -> str:
    """A plain folder name: no separators, not '.' or '..', so it cannot escape its parent."""
    if not text or text in (".", "..") or "/" in text or "\\" in text or "\0" in text or text.startswith("."):
        raise ValueError(f"a plain folder name like latest is needed (no '/', '..' or leading '.'), got {shown(text)}")
    return text
