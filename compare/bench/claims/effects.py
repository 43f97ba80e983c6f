"""The seeds' claims about effects, judged from one ``python -m compare effects`` record: each effect's unit's
(``compare.bench.effects.units.UNITS``), in the report's order.

Each claim is a :class:`compare.bench.claims.protocol.Claim` measured from the
record alone (``Inputs.effects``): its figures, the rule (a string beside
its verdict function, which decides) and the verdict. An extra cost comes from
the record's ``costs`` (:mod:`compare.bench.effects.costs`): the effect against
its base timed in the same fresh processes, paired in each, as a ratio of
geometric means with its Student t interval over the processes. A timed rule
judges the interval's ends: "holds" (free, marginal) only when the whole
interval of the extra share is at most rules.toml's marginal share (an
equivalence-style bound: its upper end), and an interval that straddles the
bound is "not decided", never support. The matrix's one-process times are
printed as figures ("one process", min-max in parentheses) and decide nothing.
"""
from __future__ import annotations

from ..effects.units import CLAIMS as UNIT_CLAIMS

# The report's order of the claims it names; any other unit's claim follows them, in the registry's order.
REPORT_ORDER = ("lambert", "lights", "ray_budget", "reflections", "like_tracing", "recursive", "ao_free", "glow_free",
                "soft_cheap", "modulo")


def _place(claim) -> int:
    return REPORT_ORDER.index(claim.name) if claim.name in REPORT_ORDER else len(REPORT_ORDER)


CLAIMS = tuple(sorted(UNIT_CLAIMS, key=_place))
