"""The seeds' claims about effects, judged from one ``python -m compare effects`` record alone (``Inputs.effects``):
each effect's unit's (``compare.bench.effects.units.UNITS``), in the report's order. A timed claim judges the
interval of an extra cost from the record's fresh-process ``costs`` (``compare.bench.effects.unit.share``,
:data:`compare.bench.effects.unit.FREE_RULE`): one that straddles the bound is "not decided", never support; the
matrix's one-process times are printed as figures and decide nothing.
"""
from __future__ import annotations

from ..effects.units import CLAIMS as UNIT_CLAIMS

# The report's order of the claims it names; any other unit's claim follows them, in the registry's order.
REPORT_ORDER = ("lambert", "lights", "ray_budget", "reflections", "like_tracing", "recursive", "ao_free", "glow_free",
                "soft_cheap", "modulo")


def _place(claim) -> int:
    return REPORT_ORDER.index(claim.name) if claim.name in REPORT_ORDER else len(REPORT_ORDER)


CLAIMS = tuple(sorted(UNIT_CLAIMS, key=_place))
