"""The registry of effects: one :class:`compare.bench.effects.unit.Effect` a name of ``scenes.effects.NAMES``, in
that order. The matrix, the claims and the report iterate it."""
from __future__ import annotations

from scenes.effects import NAMES

from . import ao, dof, glow, light, lights, orbit_trap, reflections, refraction, repeat, shadows, soft_shadows

UNITS = tuple(m.UNIT for m in (light, lights, shadows, soft_shadows, ao, glow, orbit_trap, reflections, refraction,
                               dof, repeat))
if tuple(u.name for u in UNITS) != NAMES:
    raise ValueError(f"the effect units must follow scenes.effects.NAMES {NAMES}, got {[u.name for u in UNITS]}")
BY_NAME = {u.name: u for u in UNITS}
ROWS = tuple(row for u in UNITS for row in u.rows)
CLAIMS = tuple(c for u in UNITS for c in u.claims)
