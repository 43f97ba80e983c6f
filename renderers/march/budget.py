"""llvmpipe's loop budget (:data:`LOOP_BUDGET`), and how many march steps fit in it. The bare marcher splits a
long march into stages that each fit; the lit marcher and the plain GLSL peer march in one pass and refuse
what would not.
"""
from __future__ import annotations

from scenes.sierpinski import check_level

# llvmpipe ends every loop of a shader invocation once all its loops together have run LOOP_BUDGET times
# (gallivm's loop limiter: max_steps above 65535 / (n + 2) came back cut short, as false misses). A loop
# counts its trips plus one (the test that ends it), unless the compiler unrolled it.
LOOP_BUDGET = 65535
# Iterations each stage keeps back: loading and storing a packet's rays (a few
# small loops per ray) and slack.
LOOP_RESERVE = 64


def steps_per_pass(n: int, shape: str = "planes", packet: int = 4) -> int:
    """March steps one stage can take at level ``n`` without reaching llvmpipe's loop budget.

    A step costs at most n + 2: the fold loop's n + 1 and the march loop's
    one (the exact shape adds its per-ray loops).
    """
    per_step = n + 2 + (6 * packet + 1 if shape == "exact" else 0)
    return max(1, (LOOP_BUDGET - LOOP_RESERVE - (n + 1)) // per_step)  # n + 1: the normals' fold loop


def min_of_n_steps_per_pass(n: int) -> int:
    """March steps one stage can take with ``de="min-of-n"`` at level ``n``; 0 where not even one fits.

    Its DE is one loop over the 4**n tetrahedra (4**n + 1 trips, whatever the
    packet: its rays share each trip), the march loop adds one a step, and the
    hits' normals take one more pass over the tetrahedra.
    """
    tetrahedra = 4 ** check_level(n)
    return max(0, (LOOP_BUDGET - LOOP_RESERVE - (tetrahedra + 1)) // (tetrahedra + 2))


def min_of_n_max_level() -> int:
    """The highest level at which one ``de="min-of-n"`` step fits llvmpipe's loop budget."""
    n = 0
    while min_of_n_steps_per_pass(n + 1) >= 1:
        n += 1
    return n


def min_of_n_too_deep(n: int) -> str:
    """The refusal of ``de="min-of-n"`` at a level where not one step fits."""
    return (f"de='min-of-n' at n={n} loops over {4 ** n:,} tetrahedra per DE call, so not one march step fits "
            f"llvmpipe's loop budget of {LOOP_BUDGET:,} iterations per shader invocation: use n <= "
            f"{min_of_n_max_level()} or de='fold' (the same distance in n folds)")
