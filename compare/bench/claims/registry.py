"""The one registry of every claim and every hard case (:data:`REGISTRY`, each entry a
:class:`compare.bench.claims.protocol.Claim` registered once), and the runner the report and ``hardcases``
use. The entries come from one module per family: ``seeds`` (claims that render or compute), ``march`` (the
marches the seeds warn about), ``costs`` (claims read from sweep records), ``effects`` (from an effects
record) and ``hardcases``. The report's claims section is :meth:`Registry.in_section` of ``CLAIMS_SECTION``,
in the order below; ``python -m compare hardcases`` runs ``HARD_CASES_SECTION``.
"""
from __future__ import annotations

import sys
import time

from . import costs as cost_claims
from . import effects as effect_claims
from . import hardcases
from . import march as march_claims
from . import seeds as seed_claims
from .protocol import Claim, Inputs


class Registry:
    """Claims by name, in the order given; a name registered twice is refused."""

    def __init__(self, claims):
        self.claims = tuple(claims)
        names = [c.name for c in self.claims]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice or not all(isinstance(c, Claim) for c in self.claims):
            raise ValueError(f"every registry entry must be a Claim registered once; twice: {twice}")

    def __iter__(self):
        return iter(self.claims)

    def __len__(self) -> int:
        return len(self.claims)

    def get(self, name: str) -> Claim:
        """The claim called ``name``; KeyError naming the known ones otherwise."""
        found = next((c for c in self.claims if c.name == name), None)
        if found is None:
            raise KeyError(f"no claim {name!r}: the registry holds {', '.join(c.name for c in self.claims)}")
        return found

    def in_section(self, section: str) -> tuple:
        """The claims a section shows, in order."""
        return tuple(c for c in self.claims if c.section == section)


REGISTRY = Registry([
    seed_claims.TRIANGLES, cost_claims.MARCH_COST, seed_claims.CONVERGENCE, seed_claims.AMBIENT_OCCLUSION,
    seed_claims.DE_BOUND, cost_claims.RAY_TRACING_SLOW, cost_claims.REAL_TIME, cost_claims.BETTER_ESTIMATE,
    march_claims.FIXED_STEP, march_claims.MIN_OF_N, *effect_claims.CLAIMS, *hardcases.CASES,
])


def run_all(claims, inputs: Inputs, progress: bool = False) -> list[dict]:
    """Each claim's row (:meth:`Claim.run`) with the ``seconds`` it took, in order.

    ``progress`` prints one line a claim (time, verdict, figure) to stderr.
    """
    claims = tuple(claims)
    rows = []
    for k, claim in enumerate(claims, 1):
        if progress:
            print(f"[{k}/{len(claims)}] {claim.name} ...", file=sys.stderr, end="", flush=True)
        start = time.perf_counter()
        row = claim.run(inputs)
        row["seconds"] = time.perf_counter() - start
        if progress:
            print(f" {row['seconds']:.1f} s, {row['verdict']}: {row['figure']}", file=sys.stderr)
        rows.append(row)
    return rows
