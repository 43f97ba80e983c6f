"""Hard cases: scenes where a technique is pushed past what it resolves, each a
:class:`compare.bench.claims.protocol.Claim` made by :func:`hard_case` and listed in order in :data:`CASES`.
``python -m compare hardcases [--quick] [--out DIR]`` runs them from the registry
(:mod:`compare.bench.claims.registry`) and writes :func:`files`. Nothing here is asserted: a verdict reports,
``tests/bench/test_hardcases.py`` holds the measured behaviour and checks that every verdict in the quick run
is "as expected".
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from renderers import OURS, render_each
from scenes.status import HIT, MISS, UNRESOLVED

from ... import maps
from ...io import json_text, machine, now
from ...score import PixelSample, percent, score
from .protocol import (
    AS_EXPECTED,
    CASE_OUTCOMES,
    HARD_CASES_SECTION,
    HARDCASES,
    RENDERS,
    Claim,
    Measured,
    expected,
    number,
)

_SEP = 2  # pixels of white between the panels of a case image


def hard_case(*, expect: str, fix: str, rule: str, holds: Callable[[dict], bool]):
    """Decorator: turn ``measure(quick) -> Measured`` into a hard case of the same name.

    The measuring function renders a scene built to hurt one technique and measures it against the exact
    float64 reference (``renderers.exact``): the words say what to expect, ``fix`` which setting fixes it, and
    the *rule* is a test over the case's own numbers that says whether the case behaved as the words expect
    (failed where a failure is expected, held up where it should): "as expected" or "NOT as expected".

    Parameters
    ----------
    expect : str
        What the technique is expected to do here (the claim's words).
    fix : str
        Which setting fixes it, if anything needs fixing.
    rule : str
        ``holds`` in words, for the row and ``index.md``.
    holds : callable
        ``holds(numbers) -> bool``: whether ``numbers`` (their JSON form) show the expected behaviour.
    """
    def wrap(measure):
        return Claim(measure.__name__, "", expect, rule, RENDERS, measure=lambda inputs: measure(inputs.quick),
                     judge=expected(holds), command=HARDCASES, section=HARD_CASES_SECTION, outcomes=CASE_OUTCOMES,
                     fix=fix)
    return wrap


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------

def _scene(n, eye, target=(0.0, 0.0, 0.0), fov=40.0, size=(96, 96)):
    from scenes import Camera, Scene

    return Scene(n, Camera(eye=tuple(eye), target=tuple(target), fov=fov, width=size[0], height=size[1]))


def _strip(images) -> np.ndarray:
    """Panels side by side, separated by white columns."""
    images = [np.asarray(i, dtype=np.uint8) for i in images]
    h = max(i.shape[0] for i in images)
    parts = []
    for k, image in enumerate(images):
        if image.shape[0] < h:
            image = np.concatenate([image, np.zeros((h - image.shape[0],) + image.shape[1:], np.uint8)])
        if k:
            parts.append(np.full((h, _SEP, 3), 255, np.uint8))
        parts.append(image)
    return np.concatenate(parts, axis=1)


def _vs(frame, reference) -> dict:
    """Status mismatch and depth error (where both hit) of ``frame`` against ``reference``, from the scorer."""
    figures = score(frame, reference).figures
    status, depth = figures["status"], figures["depth"]
    return {
        "mismatch_px": status["count"],
        "mismatch_%": status["percent"],
        "off_edge_px": status["off_edge"],
        "hit_where_ref_misses": status["a_hit_b_miss"],
        "miss_where_ref_hits": status["a_miss_b_hit"],
        "unresolved_px": status["frame_unresolved"],
        "depth_abs_p99": depth["abs_p99"],
        "depth_abs_max": depth["abs_max"],
        "depth_rel_p99": depth["rel_p99"],
        "depth_rel_max": depth["rel_max"],
    }


# --------------------------------------------------------------------------
# the cases: each rule sits just above the case it judges
# --------------------------------------------------------------------------

def _grazing_holds(g) -> bool:
    on_edges = all(g[m]["off_edge_px"] == 0 for m in ("raster", "trace", "march"))
    filled = all(g[m]["centre_row_hits"] > g["exact_centre_row_hits"] for m in ("raster", "march"))
    return on_edges and filled


@hard_case(
    expect=(
        "The centre row of pixels looks along face 0's plane. Whether such a ray touches the face (exact: "
        "the solid is closed, so touching is a hit) is decided by the last bit of a . d (~1e-17 here); the mesh "
        "methods see edge-on triangles of zero area, and the marcher hits wherever the DE (0 on the plane) "
        "drops below eps footprints. Expect mismatches only on that row (and at ordinary edges): exact "
        "sees the holes of the level-n Sierpinski triangle on that face as gaps in the row, raster and march "
        "fill them. The eye itself lies in the plane, and Embree may report a hit at t = 0 (-0.0) there."
    ),
    fix="none needed: the in-plane rays are a set of measure zero; move the eye off the plane by more than a "
        "pixel footprint (or supersample) if those pixels matter",
    rule="no method has a mismatch off the edges (the in-plane row counts as one), and raster and march each "
         "hit more pixels of the in-plane row than exact (they fill its holes)",
    holds=_grazing_holds,
)
def grazing(quick=False):
    """1. Camera in the plane of face 0 (x + y + z = -1), looking along it."""
    from renderers import exact

    size = (65, 65) if quick else (161, 121)  # odd height: the centre row has y = 0 exactly
    # Eye and target both exactly on the plane a_0 . p = 1 with a_0 = (-1,-1,-1); the
    # target (-1/2,-1/2,0) = (v1 + v2 + 2 v3)/4 is inside face 0. Looking along
    # f ~ (-1,2,-1) makes r = f x up = (1,0,-1)/sqrt(2) lie in the plane too, so the
    # whole centre row of pixels looks along the plane (to float64 rounding).
    scene = _scene(3, eye=(2.5, -6.5, 3.0), target=(-0.5, -0.5, 0.0), fov=40.0, size=size)
    ref = exact.render(scene)
    frames = render_each(OURS, scene)
    cam = scene.camera
    normal = np.ones(3) / math.sqrt(3.0)
    band = np.abs(cam.directions() @ normal) < cam.pixel_angle  # pixels whose ray is within a pixel of the plane
    centre = cam.height // 2
    numbers = {"n": scene.n, "size": list(size), "band_px": int(band.sum()),
               "centre_row_max_abs_d_dot_n": float(np.abs(cam.directions()[centre] @ normal).max()),
               "exact_centre_row_hits": int(ref.hit[centre].sum())}
    for name, frame in frames.items():
        row = _vs(frame, ref)
        diff = frame.status != ref.status
        row["mismatch_in_band_px"] = int((diff & band).sum())
        row["mismatch_outside_band_px"] = int((diff & ~band).sum())
        row["mismatch_centre_row_px"] = int(diff[centre].sum())
        row["centre_row_hits"] = int((frame.status[centre] == HIT).sum())
        row["hit_at_depth_le_0_px"] = int((frame.hit & (frame.depth <= 0)).sum())
        numbers[name] = row
    headline = ", ".join(f"{m} {numbers[m]['mismatch_px']} px ({numbers[m]['mismatch_centre_row_px']} on the in-plane row)"
                         for m in frames)
    return Measured(numbers, headline, _strip([ref.color] + [maps.diff_maps(f, ref)["status"] for f in frames.values()]))


def _fold_plane_holds(f) -> bool:
    # The check, not off_edge_px: at 128 x 128 a lone pixel off the edge band is a sub-pixel
    # feature that the check explains from the exact geometry, so it is agreement, not a fault.
    return all(f[m]["check_passed"] for m in ("raster", "trace", "march"))


@hard_case(
    expect=(
        "The eye lies on a mirror plane of the DE's folds; the fold leaves points with x + y = 0 where "
        "they are, so rays starting there fold consistently. All methods still agree with exact."
    ),
    fix="nothing to fix",
    rule="raster, trace and march each pass compare.checks.check against exact (status mismatches explained "
         "by sub-pixel edges, depths and normals within the method's tolerance)",
    holds=_fold_plane_holds,
)
def fold_plane(quick=False):
    """2. Eye exactly on the fold plane x + y = 0."""
    from renderers import exact

    from ...checks import check

    size = (64, 64) if quick else (128, 128)
    scene = _scene(4, eye=(3.5, -3.5, 1.5), size=size)
    ref = exact.render(scene)
    frames = render_each(OURS, scene)
    numbers = {"n": scene.n, "size": list(size), "eye": list(scene.camera.eye)}
    for name, frame in frames.items():
        verdict = check(frame, ref, scene)
        numbers[name] = _vs(frame, ref) | {"check_passed": verdict["passed"], "failures": verdict["failures"]}
    headline = ", ".join(f"{m} {'pass' if numbers[m]['check_passed'] else 'FAIL'} ({numbers[m]['mismatch_px']} px)"
                         for m in frames)
    return Measured(numbers, headline, _strip([ref.color] + [f.color for f in frames.values()]))


def _inside_holds(i) -> bool:
    pixels = i["size"][0] * i["size"][1]
    mesh_exits = all(i[m]["mismatch_px"] == 0 and number(i[m]["depth_rel_max"]) < 1e-5 for m in ("raster", "trace"))
    m = i["march"]
    return mesh_exits and m["hit_px"] == m["depth_zero_px"] == pixels and m["steps_max"] == 1


@hard_case(
    expect=(
        "Raster (no culling) and trace see the leaf's faces from behind and report where each ray leaves "
        "the leaf, as exact does. The marcher's DE is <= 0 at the eye, so every pixel is a hit at t = 0 "
        "(depth 0, one step): it reports 'inside', not the exit face."
    ),
    fix="keep the eye outside the solid for march (or march the negated DE from inside to find the exit)",
    rule="raster and trace match exact (0 px off, depth rel error < 1e-5); march hits every pixel at depth 0 "
         "in one step",
    holds=_inside_holds,
)
def inside(quick=False):
    """3. Eye inside a solid leaf (the centroid of leaf 0 at n = 2)."""
    from renderers import exact
    from scenes import sierpinski

    size = (64, 64) if quick else (128, 128)
    vertices, corners = sierpinski.tetrahedra(2)
    eye = vertices[corners[0]].mean(axis=0)  # (0.75, 0.75, 0.75)
    scene = _scene(2, eye=eye, fov=90.0, size=size)
    ref = exact.render(scene)
    frames = render_each(OURS, scene)
    numbers = {"n": 2, "size": list(size), "eye": [float(v) for v in eye],
               "exact_hit_px": int(ref.hit.sum()), "exact_depth_min": float(ref.depth[ref.hit].min())}
    for name, frame in frames.items():
        numbers[name] = _vs(frame, ref)
    m = frames["march"]
    numbers["march"].update(
        hit_px=int(m.hit.sum()),
        depth_zero_px=int((m.hit & (m.depth == 0)).sum()),
        depth_max=float(m.depth[m.hit].max()) if m.hit.any() else float("nan"),
        steps_max=int(m.steps.max()),
    )
    headline = (f"raster {numbers['raster']['mismatch_px']} px, trace {numbers['trace']['mismatch_px']} px off exact; "
                f"march depth 0 on {numbers['march']['depth_zero_px']}/{m.status.size} px")
    return Measured(numbers, headline, _strip([ref.color] + [f.color for f in frames.values()]))


def _far_away_holds(f) -> bool:
    near, far = f["1000"], f["100000"]
    f32, f64 = far["march_f32"], far["march_f64"]
    march_breaks = f32["unresolved_px"] > 0 and f64["unresolved_px"] == 0 \
        and f32["mismatch_px"] > 10 * max(1, f64["mismatch_px"])
    trace_breaks = far["trace"]["mismatch_px"] > near["trace"]["mismatch_px"]
    return march_breaks and trace_breaks and far["raster"]["mismatch_px"] < far["trace"]["mismatch_px"]


@hard_case(
    expect=(
        "float32 holds the eye to ~|eye| * 6e-8 (0.008 units at 1e5, a fifth of a leaf at n = 4): trace and "
        "march float32 place the object with that error, so silhouettes crumble and the march's steps "
        "vanish in t's rounding (unresolved). Raster is computed relative to the eye in float64 and "
        "rounded once into the matrix, so it holds up better. march float64 stays close to exact."
    ),
    fix="march --precision float64; for the mesh methods, move the world so the eye is near the origin "
        "(camera-relative coordinates)",
    rule="at 1e5, march float32 has unresolved px and over 10x the mismatches of march float64 (which has none "
         "unresolved); trace mismatches more than at 1e3, and more than raster",
    holds=_far_away_holds,
)
def far_away(quick=False):
    """4. Eye 1e3 and 1e5 units away, fov narrowed so the object fills the view."""
    from renderers import exact, march, raster, trace

    size = (64, 64) if quick else (128, 128)
    direction = np.array([4.8, 1.3, 1.6]) / np.linalg.norm([4.8, 1.3, 1.6])
    numbers, panels = {"n": 4, "size": list(size)}, []
    for dist in (1e3, 1e5):
        scene = _scene(4, eye=direction * dist, fov=2 * math.degrees(math.atan(2 / dist)), size=size)
        ref = exact.render(scene)
        frames = {
            "raster": raster.render(scene), "trace": trace.render(scene),
            "march_f32": march.render(scene), "march_f64": march.render(scene, precision="float64"),
        }
        numbers[f"{dist:g}"] = {name: _vs(f, ref) for name, f in frames.items()}
        numbers[f"{dist:g}"]["exact_hit_px"] = int(ref.hit.sum())
        panels += [ref.color] + [maps.diff_maps(f, ref)["status"] for f in frames.values()]
    far = numbers["100000"]
    headline = "at 1e5 mismatch px: " + ", ".join(f"{m} {far[m]['mismatch_px']}" for m in
                                                  ("raster", "trace", "march_f32", "march_f64"))
    rows = [_strip(panels[:5]), _strip(panels[5:])]
    image = np.concatenate([rows[0], np.full((_SEP, rows[0].shape[1], 3), 255, np.uint8), rows[1]])
    return Measured(numbers, headline, image)


def _touch_points():
    """The six points where level-1 children touch, and an approach direction for each.

    Each approach direction lies inside the normal cone of the level-0 edge, so
    a ray coming in along it meets the solid at the touching point and then
    runs into the central octahedral hole.
    """
    from scenes.sierpinski import VERTICES

    out = []
    for i in range(4):
        for j in range(i + 1, 4):
            k, l = (x for x in range(4) if x not in (i, j))
            m = (VERTICES[i] + VERTICES[j]) / 2
            d = -(VERTICES[k] + VERTICES[l])
            if abs(d[1]) == np.linalg.norm(d):  # straight along up: tilt inside the cone
                d = -(VERTICES[k] + 2 * VERTICES[l])
            out.append((f"v{i}v{j}", m, d / np.linalg.norm(d)))
    return out


_TOUCH_METHODS = ("exact", "trace", "raster", "march")


def _touch_ray(embree_scene, m, d, n, back, size):
    """Every method's answer on the one ray from ``back`` units along ``d`` through touch point ``m``.

    Returns
    -------
    row : dict
        Per method the status and t of the centre pixel, plus the DE at the point.
    panel : (size, size, 3) uint8
        The marcher's picture of the scene.
    """
    from renderers import exact, march, raster
    from renderers.trace import embree

    eye = m + back * d
    scene = _scene(n, eye=eye, target=m, fov=20.0, size=(size, size))
    c = size // 2
    direction = scene.camera.directions(np.array([c]), np.array([c]))  # == normalize(m - eye)
    t_exact, _, s_exact, _ = exact.intersect(eye[None], direction, n)
    # The next surface once past the touching point.
    skip = back + 1e-6
    t_after = skip + exact.intersect(eye[None] + skip * direction, direction, n)[0][0]
    tr = embree.cast(embree_scene, eye[None], direction)
    t_trace = float(tr["tfar"][0] * np.linalg.norm(direction.astype(np.float32).astype(np.float64)))
    r_frame, m_frame = raster.render(scene), march.render(scene)
    # The DE along the ray at the touching point itself.
    de32, _ = march.evaluate_de(m[None], n, precision="float32")
    row = {
        "exact": {"status": int(s_exact[0]), "t": float(t_exact[0])},
        "trace": {"status": int(tr["prim"][0] >= 0), "t": t_trace if tr["prim"][0] >= 0 else float("inf")},
        "raster": {"status": int(r_frame.status[c, c]), "t": float(r_frame.depth[c, c])},
        "march": {"status": int(m_frame.status[c, c]), "t": float(m_frame.depth[c, c]),
                  "steps": int(m_frame.steps[c, c])},
        "de_at_point_f32": float(de32[0]),
        "exact_t_after_touch": float(t_after),
        "direction_exact_in_float64": bool(np.count_nonzero(d) == 1),
    }
    for method in _TOUCH_METHODS:
        row[method]["at_touch"] = bool(abs(row[method]["t"] - back) < 1e-3)
    return row, m_frame.color


def _touch_points_holds(t) -> bool:
    back, rays = t["distance_to_point"], [t[k] for k in t if k.startswith("v")]

    def lands(row, method):  # a hit at the point itself or at the next surface behind it
        got = number(row[method]["t"])
        return row[method]["status"] == HIT and (abs(got - back) < 1e-3 or abs(got - row["exact_t_after_touch"]) < 1e-3)

    return (len(rays) == 6 and all(r["march"]["at_touch"] for r in rays)
            and all(r["exact"]["at_touch"] for r in rays if r["direction_exact_in_float64"])
            and all(lands(r, method) for r in rays for method in _TOUCH_METHODS))


@hard_case(
    expect=(
        "A ray through the single point where two children touch meets the solid there only, then runs "
        "through the central hole to a later surface (for the four axis rays, the opposite touch point at "
        "t = 5). exact (closed solid) stops at the point when the ray passes exactly through it (the axis "
        "rays); a tilted ray's direction is rounded, so whether it touches the point is decided by its last bit. Embree and the rasterizer "
        "each count some rays through the shared vertex and skip others. The marcher stops at every one: "
        "its DE is 0 there and eps footprints are far wider than the rounding."
    ),
    fix="none needed: a single point has no area, so any disagreement is one pixel that a sub-pixel "
        "shift settles",
    rule="march stops at all 6 touch points; exact stops at least at those whose ray direction is exact in "
         "float64; every method hits every ray, at the point or at the next surface behind it",
    holds=_touch_points_holds,
)
def touch_points(quick=False):
    """5. Rays straight through the points where children touch."""
    from renderers.meshes import gpu_mesh
    from renderers.trace import embree

    n, back, size = 3, 3.0, 33  # odd size: the centre pixel looks exactly along the view axis
    vertices, faces, _ = gpu_mesh(n)
    embree_scene, _, _ = embree.build(vertices, faces)
    numbers, panels = {"n": n, "distance_to_point": back}, []
    for name, m, d in _touch_points():
        numbers[name], panel = _touch_ray(embree_scene, m, d, n, back, size)
        panels.append(panel)
    counts = {m: sum(numbers[k][m]["at_touch"] for k, _, _ in _touch_points()) for m in _TOUCH_METHODS}
    numbers["rays_stopping_at_touch_point"] = counts
    headline = "rays stopping at the touch point (of 6): " + ", ".join(f"{k} {v}" for k, v in counts.items())
    return Measured(numbers, headline, _strip(panels))


def float32_vertex_collisions(n: int, sub: int = 8) -> dict:
    """Distinct level-n vertices that float32 merges.

    For ``n <= sub`` the whole level is cast; beyond, the corner cell at v0
    (a level-``sub`` copy scaled by 2**(sub - n) about v0, where coordinates
    sit just below 1 and float32 is coarsest) stands for it. float64 holds
    every vertex exactly (dyadic, at most n + 1 bits) up to n = 52.
    """
    from scenes.sierpinski import VERTICES, tetrahedra

    vertices, _ = tetrahedra(min(n, sub))
    if n > sub:
        vertices = VERTICES[0] + (vertices - VERTICES[0]) * 2.0 ** (sub - n)
    distinct64 = len(np.unique(vertices, axis=0))
    distinct32 = len(np.unique(vertices.astype(np.float32), axis=0))
    return {"n": n, "vertices": len(vertices), "distinct_float64": distinct64,
            "distinct_float32": distinct32, "merged": distinct64 - distinct32, "corner_cell": n > sub}


def _vertex_precision() -> dict:
    """float32 precision of mesh vertices, computed rather than rendered.

    The mesh cannot be built past n ~ 11-12, so the levels where float32 vertices
    fail are found from the vertex grid alone: vertices of level n are
    multiples of 2**(1-n) in [-1, 1], and float32's 24 significant bits hold
    k * 2**(1-n) exactly while n - 1 <= 24.
    """
    collisions = [float32_vertex_collisions(n) for n in (4, 8, 10, 20, 24, 25, 26, 27, 28)]
    edge = [2 * math.sqrt(2) / 2.0**n for n in range(40)]
    computed = next(n for n in range(1, 40) if (1.0 - 2.0 ** (1 - n)) != float(np.float32(1.0 - 2.0 ** (1 - n))))
    return {
        "note": "the mesh (300 bytes a triangle to build) cannot be built past n ~ 11-12 here; "
                "vertex precision is computed instead",
        "first_n_edge_below_float32_spacing_at_1": next(n for n in range(40) if edge[n] < 2.0**-23),
        "first_n_vertices_merge_computed": computed,
        "first_n_vertices_merge_measured": next((c["n"] for c in collisions if c["merged"]), None),
        "collisions": collisions,
    }


def _scan_level(n, size, samples):
    """float32 and float64 marchers at level ``n``, against each other and an exact pixel sample.

    Returns
    -------
    row : dict
        One entry of ``numbers["scan"]``.
    panel : (H, W, 3) uint8
        Where the float32 and float64 statuses differ.
    """
    from renderers import march

    scene = _scene(n, eye=(4.8, 1.3, 1.6), size=size)
    m32, m64 = march.render(scene), march.render(scene, precision="float64")
    exact = PixelSample.exact(scene, samples, seed=n)
    s = score(m32, m64).figures["status"]
    both = m32.hit & m64.hit
    row = {
        "f32_vs_f64_depth_abs_max": float(np.abs(m32.depth[both] - m64.depth[both].astype(np.float64)).max())
        if both.any() else float("nan"),
        "n": n,
        "f32_vs_f64_%": s["percent"], "f32_vs_f64_off_edge_px": s["off_edge"],
        "f32_vs_exact_%": score(m32, exact).figures["status"]["percent"],
        "f64_vs_exact_%": score(m64, exact).figures["status"]["percent"],
        "f32_unresolved_px": int((m32.status == UNRESOLVED).sum()), "f64_unresolved_px": int((m64.status == UNRESOLVED).sum()),
        "exact_hit_%_sampled": percent(int((exact.status == HIT).sum()), len(exact.status)),
    }
    return row, maps.diff_maps(m32, m64)["status"]


def _first_n(n, top) -> str:
    """``"from n=8"``, or ``"never (n <= 24)"`` when nothing happened up to the highest level ``top`` looked at."""
    return f"from n={n}" if n is not None else f"never (n <= {top})"


def _high_n_headline(h) -> str:
    scan, mesh = h["scan"], h["mesh"]
    top, merge_top = scan[-1]["n"], max(c["n"] for c in mesh["collisions"])
    return (f"march f32 vs f64 (>{h['deviation_threshold_%']:g}% px): "
            f"{_first_n(h['first_n_march_f32_deviates_from_f64'], top)}; "
            f"vs exact: {_first_n(h['first_n_march_f32_deviates_from_exact'], top)} "
            f"({scan[0]['f32_vs_exact_%']:.1f}% -> {scan[-1]['f32_vs_exact_%']:.1f}% at n={top}); "
            f"float32 vertices merge: {_first_n(mesh['first_n_vertices_merge_measured'], merge_top)}")


def _high_n_holds(h) -> bool:
    scan, mesh = h["scan"], h["mesh"]
    folds_agree = h["first_n_march_f32_deviates_from_f64"] is None and all(r["f32_unresolved_px"] == 0 for r in scan)
    dust_grows = scan[-1]["f32_vs_exact_%"] > scan[0]["f32_vs_exact_%"]
    merge = mesh["first_n_vertices_merge_measured"] == mesh["first_n_vertices_merge_computed"] == 26
    return folds_agree and dust_grows and merge


@hard_case(
    expect=(
        "Once a leaf is smaller than the hit threshold (eps pixel footprints, n ~ 12 here) deeper levels "
        "no longer change what the marcher hits: it draws the set thickened by eps footprints, so it "
        "hits dust that exact rays slip through, and its mismatch vs exact grows with n (hits where "
        "exact misses). float32 and float64 marchers agree pixel for pixel at every n scanned: the "
        "folds' float32 rounding (~1e-7 units) stays far below the threshold. Mesh vertices (multiples "
        "of 2^(1-n)) are exact in float32 up to n = 25 and merge from n = 26, though the mesh stops "
        "fitting in memory long before (n ~ 12)."
    ),
    fix="a smaller eps (more footprints resolved) to follow the dust further, with --precision float64 "
        "once eps * footprint nears float32 spacing; the mesh methods cannot go there at all",
    rule="float32 and float64 marchers never differ on more than 1% of pixels at any n scanned, and float32 "
         "leaves none unresolved; the march's mismatch vs exact is larger at the highest n than at the lowest; "
         "float32 vertices first merge at n = 26, as computed",
    holds=_high_n_holds,
)
def high_n(quick=False):
    """6. High n: where float32 marching and float32 vertices stop resolving the set."""
    from renderers import march

    size = (64, 64) if quick else (96, 96)
    levels = [8, 12, 16, 20, 24] if quick else [8, 12, 16, 18, 20, 22, 24]
    samples = 600 if quick else 2000
    scan, panels = [], []
    for n in levels:
        row, panel = _scan_level(n, size, samples)
        scan.append(row)
        panels.append(panel)
    threshold = 1.0  # percent of pixels

    def first(key):
        return next((r["n"] for r in scan if r[key] > threshold), None)

    cam = _scene(1, eye=(4.8, 1.3, 1.6), size=size).camera
    threshold_units = march.DEFAULTS["eps"] * cam.pixel_angle * float(np.linalg.norm(cam.eye))
    numbers = {
        "hit_threshold_units_at_origin": threshold_units,
        "first_n_leaf_edge_below_hit_threshold": next(n for n in range(60) if 2 * math.sqrt(2) / 2.0**n < threshold_units),
        "size": list(size), "exact_samples": samples, "deviation_threshold_%": threshold, "scan": scan,
        "first_n_march_f32_deviates_from_f64": first("f32_vs_f64_%"),
        "first_n_march_f32_deviates_from_exact": first("f32_vs_exact_%"),
        "first_n_march_f64_deviates_from_exact": first("f64_vs_exact_%"),
        "mesh": _vertex_precision(),
    }
    return Measured(numbers, _high_n_headline(numbers), _strip(panels))


def _eps_tiny_holds(e) -> bool:
    tiny = e["eps_1e-6"]
    return tiny["unresolved_px"] > 0 and e["unresolved_where_exact_misses"] == 0 and tiny["miss_where_ref_hits"] == 0


@hard_case(
    expect=(
        "The hit threshold eps * pixel_angle * t (~4e-8 at t ~ 5) is below float32 spacing at t, so steps "
        "vanish in t's rounding before the DE gets that small: those pixels come back UNRESOLVED "
        "(magenta), never as misses."
    ),
    fix="eps >= ~1e-3 in float32 (default 0.01), or --precision float64",
    rule="eps = 1e-6 leaves some pixels unresolved, all of them where exact hits, and returns none of exact's "
         "hits as a miss",
    holds=_eps_tiny_holds,
)
def eps_tiny(quick=False):
    """7. eps = 1e-6 pixel footprints in float32."""
    from renderers import exact, march

    size = (64, 64) if quick else (128, 128)
    scene = _scene(5, eye=(4.8, 1.3, 1.6), size=size)
    ref = exact.render(scene)
    default, tiny = march.render(scene), march.render(scene, eps=1e-6)
    numbers = {"n": 5, "size": list(size), "eps": 1e-6,
               "eps_default": _vs(default, ref) | {"mean_steps": float(default.steps.mean())},
               "eps_1e-6": _vs(tiny, ref) | {"mean_steps": float(tiny.steps.mean())}}
    t = numbers["eps_1e-6"]
    unresolved = tiny.status == UNRESOLVED
    numbers["unresolved_where_exact_hits"] = int((unresolved & ref.hit).sum())
    numbers["unresolved_where_exact_misses"] = int((unresolved & ~ref.hit).sum())
    numbers["tiny_miss_where_default_hit"] = int(((tiny.status == MISS) & default.hit).sum())
    headline = (f"eps=1e-6: {t['unresolved_px']} unresolved px, {t['miss_where_ref_hits']} misses where exact hits "
                f"(default eps: {numbers['eps_default']['miss_where_ref_hits']})")
    return Measured(numbers, headline, _strip([ref.color, default.color, tiny.color]))


def _step_over_holds(s) -> bool:
    one, two = s["step_1"], s["step_2"]
    return (two["mismatch_px"] > 2 * one["mismatch_px"] and two["miss_where_ref_hits"] > one["miss_where_ref_hits"]
            and number(two["depth_rel_p99"]) > number(one["depth_rel_p99"]))


@hard_case(
    expect=(
        "Stepping further than the DE allows can jump over thin parts and land inside or behind them: "
        "holes and wrong (deeper) depths, more with larger factors."
    ),
    fix="step_factor <= 1 (default 1)",
    rule="step_factor 2 mismatches more than twice as many pixels as 1, with more holes (misses where exact "
         "hits) and a larger p99 depth error",
    holds=_step_over_holds,
)
def step_over(quick=False):
    """8. step_factor > 1: overshoot."""
    from renderers import exact, march

    size = (64, 64) if quick else (128, 128)
    scene = _scene(5, eye=(4.8, 1.3, 1.6), size=size)
    ref = exact.render(scene)
    numbers, panels = {"n": 5, "size": list(size)}, [ref.color]
    for factor in (1.0, 1.5, 2.0):
        frame = march.render(scene, step_factor=factor)
        numbers[f"step_{factor:g}"] = _vs(frame, ref) | {"mean_steps": float(frame.steps.mean())}
        panels.append(maps.diff_maps(frame, ref)["status"])
    headline = ", ".join(f"x{f}: {numbers[f'step_{f}']['mismatch_px']} px, depth max "
                         f"{numbers[f'step_{f}']['depth_abs_max']:.2g}" for f in ("1", "1.5", "2"))
    return Measured(numbers, headline, _strip(panels))


def _step_under_holds(s) -> bool:
    one, shorter = s["step_1"], (s["step_0.8"], s["step_0.5"])
    more_steps = one["mean_steps"] < shorter[0]["mean_steps"] < shorter[1]["mean_steps"] \
        and shorter[1]["steps_ratio"] > 1.5
    # Time is left out on purpose: it is reported, never judged (it depends on the machine).
    return more_steps and all(r["mismatch_px"] <= one["mismatch_px"] + 10 for r in shorter)


@hard_case(
    expect=(
        "Shorter steps never overshoot but take more of them: ~1/factor as many near surfaces, so render "
        "time grows about as much; the picture barely changes."
    ),
    fix="step_factor 1 (the DE is a true bound, so 1 is already safe)",
    rule="mean steps rise as step_factor falls 1 -> 0.8 -> 0.5 (x0.5 takes over 1.5x the steps of x1) while "
         "neither mismatches more than 10 px beyond x1; time is not judged",
    holds=_step_under_holds,
)
def step_under(quick=False):
    """9. step_factor < 1: the cost of safety (timing is reported, never asserted)."""
    from renderers import exact, march

    size = (64, 64) if quick else (128, 128)
    scene = _scene(5, eye=(4.8, 1.3, 1.6), size=size)
    ref = exact.render(scene)
    march.render(scene)  # warm up the compile cache
    numbers, panels = {"n": 5, "size": list(size)}, [ref.color]
    for factor in (1.0, 0.8, 0.5):
        frame = march.render(scene, step_factor=factor)
        numbers[f"step_{factor:g}"] = _vs(frame, ref) | {
            "mean_steps": float(frame.steps.mean()), "render_s": frame.stats["render_s"]}
        panels.append(frame.color)
    base = numbers["step_1"]
    for factor in ("0.8", "0.5"):
        row = numbers[f"step_{factor}"]
        row["steps_ratio"] = row["mean_steps"] / base["mean_steps"]
        row["time_ratio"] = row["render_s"] / base["render_s"] if base["render_s"] > 0 else float("nan")
    headline = ", ".join(f"x{f}: {numbers[f'step_{f}']['steps_ratio']:.2f}x steps, "
                         f"{numbers[f'step_{f}']['time_ratio']:.2f}x time" for f in ("0.8", "0.5"))
    return Measured(numbers, headline, _strip(panels))


def _near_plane_holds(r) -> bool:
    default, u24 = number(r["unorm24_near_default"]["depth_rel_p99"]), number(r["unorm24_near_1e-06"]["depth_rel_p99"])
    return u24 > 1e-2 and u24 > 1000 * default and number(r["float32_near_1e-06"]["depth_rel_p99"]) < 1e-5


@hard_case(
    expect=(
        "A unorm24 buffer spends its 2^24 steps on 1/z: with near = 1e-6 almost all of them lie in front of "
        "the object, so depths quantise to ~0.05-1 units and faces z-fight. float32 reversed-Z puts its "
        "exponent range where 1/z is small and barely notices."
    ),
    fix="default near (hugs the bounding sphere) or --depth-format float32 (reversed-Z, the default)",
    rule="with near = 1e-6, unorm24's p99 relative depth error exceeds 1e-2 and 1000x its default-near value, "
         "while float32 reversed-Z stays below 1e-5",
    holds=_near_plane_holds,
)
def near_plane(quick=False):
    """10. Raster near plane far too close for the depth buffer."""
    from renderers import exact, raster

    size = (64, 64) if quick else (128, 128)
    scene = _scene(4, eye=(4.8, 1.3, 1.6), size=size)
    ref = exact.render(scene)
    numbers, panels = {"n": 4, "size": list(size)}, [ref.color]
    for fmt in ("float32", "unorm24"):
        for near in (None, 1e-4, 1e-6):
            frame = raster.render(scene, near=near, depth_format=fmt)
            key = f"{fmt}_near_{'default' if near is None else f'{near:g}'}"
            numbers[key] = _vs(frame, ref) | {"near": frame.stats["near"], "depth_quantum": frame.stats["depth_quantum"]}
            if near == 1e-6:
                panels.append(maps.diff_maps(frame, ref)["depth"])
    headline = ", ".join(f"{k}: p99 {numbers[k]['depth_rel_p99']:.2g}" for k in
                         ("float32_near_1e-06", "unorm24_near_default", "unorm24_near_1e-06"))
    return Measured(numbers, headline, _strip(panels))


CASES = (grazing, fold_plane, inside, far_away, touch_points, high_n, eps_tiny, step_over, step_under, near_plane)


# --------------------------------------------------------------------------
# what ``python -m compare hardcases`` writes (it runs the cases from the registry)
# --------------------------------------------------------------------------

def _index(rows) -> str:
    lines = ["# Hard cases", "", "| # | case | verdict | numbers | fix | image |", "|---|---|---|---|---|---|"]
    for k, row in enumerate(rows, 1):
        image = f"![{row['name']}]({k:02d}_{row['name']}.png)" if row.get("image") is not None else "-"
        # Bold the exceptions so a broken expectation stands out in a column of "as expected".
        verdict = row["verdict"] if row["verdict"] == AS_EXPECTED else f"**{row['verdict']}**"
        cells = [str(k), row["name"], verdict, row["figure"], row["fix"], image]
        lines.append("| " + " | ".join(c.replace("|", "/") for c in cells) + " |")
    lines += ["", "## What to expect, and the rule that judges it", ""]
    for k, r in enumerate(rows, 1):
        pad = " " * len(f"{k}. ")  # indent the rule under its item's text, so it stays inside the list item
        lines += [f"{k}. **{r['name']}**: {r['claim']}", "",
                  f"{pad}*Rule*: {r['rule']}. *Verdict*: {r['verdict']}.", ""]
    return "\n".join(lines)


def files(rows, quick: bool) -> dict:
    """``{name: writer(path)}`` of the hard-case outputs, for :func:`compare.io.write_outputs`.

    ``rows`` are the cases' rows (:meth:`compare.bench.claims.protocol.Claim.run`), each with its ``seconds``.

    They are ``hardcases.json``, one PNG per case and ``index.md`` (with a verdict column).
    """
    from skimage.io import imsave

    record = [{k: v for k, v in r.items() if k != "image"} for r in rows]
    ran = {"quick": bool(quick), "machine": machine(), "date": now()}  # the code that ran them is the machine's
    out = {"hardcases.json": lambda p: p.write_text(json_text({**ran, "cases": record}))}
    for k, row in enumerate(rows, 1):
        if row.get("image") is not None:
            out[f"{k:02d}_{row['name']}.png"] = (lambda image: lambda p: imsave(p, image, check_contrast=False))(row["image"])
    out["index.md"] = lambda p: p.write_text(_index(rows))
    return out
