"""Orbit-trap colouring (the folded hit point): a mesh method's image against march's."""
from __future__ import annotations

from .... import effects as judge
from .... import tolerances as tol
from ..unit import Effect, Row

NAME = "orbit-trap"
ROWS = (Row("orbit-trap", "orbit-trap"),)


def passes(error: dict) -> bool:
    """A mesh method's trap colours against march's (its image error): ``ORBIT_TRAP_MEAN_ABS``,
    ``ORBIT_TRAP_ABOVE_8``."""
    return judge.image_passes(error, tol.ORBIT_TRAP_MEAN_ABS, tol.ORBIT_TRAP_ABOVE_8)


UNIT = Effect(NAME, ROWS)
