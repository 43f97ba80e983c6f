"""Ray tracing of the lit scene (``scenes.effects``): every effect paid for in rays, the reference the other
techniques' effects are measured against (:func:`draw`). The level-n mesh (copied once per tile: embreex has
no instancing) and the ground square's two triangles go into one Embree scene (:func:`lit_mesh`); every ray is
cast by the level's compiled kernel where it has one (``held.Level``), else by embreex: the same rays, the
same answers.
"""
from __future__ import annotations

import os

import numpy as np

from scenes import Scene
from scenes.effects import AO_RADIUS, GROUND_Y, LIGHT_RADIUS, ground_half, ground_triangles, tile_offsets
from scenes.lighting import (
    GLOW_HIT_PX,
    GLOW_MAX_STEPS,
    SKY,
    dielectric,
    glow_radiance,
    mix_reflection,
    mix_refraction,
    radiance,
    trap_albedo,
)
from scenes.lit_de import BOX_HALF, tetra_distance, tile_cells
from scenes.scene import ALBEDO

from ..frame import HIT, Frame, Timer, cost
from ..samplers import cosine_hemisphere, lens_points, light_disk
from .common import colour, surface_hits
from .embree import cast, lift, occluded, unblocked_fraction

UP = np.array([0.0, 1.0, 0.0])
# Hard shadow rays stop this far (relative) short of the light: the light is a point, not a surface.
LIGHT_STOP = 1.0 - 1e-6


def lit_mesh(vertices: np.ndarray, faces: np.ndarray, copies: int) -> tuple[np.ndarray, np.ndarray, int]:
    """The level's mesh copied onto each of ``copies`` tiles, plus the ground: vertices, faces, first ground face."""
    if copies > 1:
        offsets = tile_offsets(copies).astype(np.float32)
        faces = (faces[None] + (np.arange(copies, dtype=np.int32) * len(vertices))[:, None, None]).reshape(-1, 3)
        vertices = (vertices[None] + offsets[:, None]).reshape(-1, 3)
    ground_v, ground_f = ground_triangles(copies)
    return (np.concatenate([vertices, ground_v]), np.concatenate([faces, ground_f + len(vertices)]), len(faces))


class _Rays:
    """Occlusion and closest-hit queries on one level's Embree scene (its kernel's where it has one), by kind."""

    def __init__(self, level, threads):
        self.scene, self.kernel, self.threads, self.first_ground = (level.embree_scene, level.kernel, threads,
                                                                    level.first_ground)
        self.n = level.n
        self.counts = {"primary": 0, "shadow": 0, "reflection": 0, "ao": 0, "refraction": 0, "lens": 0}

    def blocked(self, origins, targets, kind: str) -> np.ndarray:
        """Whether anything lies between each origin and its target (a point light: stopping just short of it)."""
        self.counts[kind] += len(origins)
        if not len(origins):
            return np.zeros(0, dtype=bool)
        return occluded(self.scene, origins, targets - origins, LIGHT_STOP, self.threads, self.kernel)

    def unblocked(self, points: np.ndarray, count: int, targets_of, kind: str, max_dist: float) -> np.ndarray:
        """Fraction of ``count`` rays per point that reach their targets (``targets_of(slice)``: (m, count, 3))."""
        self.counts[kind] += len(points) * count
        return unblocked_fraction(self.scene, points, count,
                                  lambda batch, origins: targets_of(batch).reshape(-1, 3) - origins, max_dist,
                                  SAMPLE_BATCH_RAYS, self.threads, self.kernel)

    def closest(self, origins, directions, kind: str) -> dict:
        """Distance, normal and ground flag of each ray's first hit (hit False where none)."""
        self.counts[kind] += len(origins)
        directions32 = np.asarray(directions, dtype=np.float32)
        hits = surface_hits(cast(self.scene, origins, directions32, self.threads, kernel=self.kernel), directions32)
        ground = hits["hit"] & (hits["prim"] >= self.first_ground)
        normal = hits["normal"].astype(np.float64)
        normal[ground] = UP
        return {"t": hits["t"], "hit": hits["hit"], "ground": ground, "normal": normal}


# Per-hit sample rays (area-light shadows, AO) are cast in batches of at most
# this many, which bounds the arrays in flight (~100 bytes a ray, 1.6 GB); a
# 600x600 frame at the default 64 rays a hit (16.6 M) is one batch.
SAMPLE_BATCH_RAYS = 1 << 24


def visibility(rays: _Rays, effects, start: np.ndarray, shadow_rays: int, rng) -> np.ndarray:
    """(len, lights) fraction of each light each start point sees: 1 without shadows."""
    seen = np.ones((len(start), effects.lights))
    if effects.shadows == "off":
        return seen
    for k, light in enumerate(effects.light_positions()):
        if k == 0 and effects.shadows == "soft":
            seen[:, 0] = rays.unblocked(start, shadow_rays,
                                        lambda batch: light_disk(light, LIGHT_RADIUS, start[batch], shadow_rays, rng),
                                        "shadow", LIGHT_STOP)
        else:
            seen[:, k] = ~rays.blocked(start, np.broadcast_to(light, start.shape), "shadow")
    return seen


def occlusion(rays: _Rays, start: np.ndarray, normals: np.ndarray, ao_rays: int, rng) -> np.ndarray:
    """Unoccluded fraction of ``ao_rays`` cosine-weighted rays of length AO_RADIUS (1: open sky)."""
    return rays.unblocked(start, ao_rays,
                          lambda batch: start[batch, None] + cosine_hemisphere(normals[batch], ao_rays, rng) * AO_RADIUS,
                          "ao", 1.0)


def shade_hits(rays, effects, origins, directions, hits, shadow_rays, ao_rays, rng, with_ao: bool):
    """Linear radiance of hit rays, the mirror rays' start points and directions, and the maps' values."""
    idx = np.nonzero(hits["hit"])[0]
    t = hits["t"][idx]
    points = origins[idx] + directions[idx] * t[:, None]
    normals = hits["normal"][idx]
    start = lift(points, normals, t)
    seen = visibility(rays, effects, start, shadow_rays, rng)
    ao = occlusion(rays, start, normals, ao_rays, rng) if with_ao else None
    value = np.tile(SKY, (len(origins), 1))
    value[idx] = radiance(points, normals, hits["ground"][idx], effects, seen, ao)
    if effects.orbit_trap:  # the trap's albedo instead of ALBEDO, on the tetrahedra (one fold a hit)
        tetra = ~hits["ground"][idx]
        local = tile_cells(points[tetra], effects.copies)[1]
        value[idx[tetra]] *= trap_albedo(local, rays.n) / ALBEDO
    mirrored = directions[idx] - 2.0 * np.einsum("ij,ij->i", directions[idx], normals)[:, None] * normals
    return value, idx, start, mirrored, seen, ao


def draw(level, scene: Scene, setup_parts: dict, *, threads: int | None, ao_rays: int, shadow_rays: int, seed: int,
         **_) -> Frame:
    """The lit ``scene`` (``scene.effects`` set) cast into ``level`` (``held.Level``).

    On the primary hits:

    * shadows: one occlusion ray per hit per light, stopping at the light
      (hard), or ``shadow_rays`` rays to points on the first light's sphere
      (soft: the fraction that get through is the visibility);
    * ambient occlusion: ``ao_rays`` cosine-weighted hemisphere rays per hit,
      ``AO_RADIUS`` long; the unoccluded fraction scales the ambient term;
    * reflections: one mirror ray per tetrahedron hit per bounce, whose hit is
      shaded the same way (shadows included, AO not) and mixed in by
      ``scenes.lighting.mix_reflection``;
    * refraction: the tetrahedron is a dielectric; at each interface (entering
      where the ray meets a face against its outward normal, leaving where with
      it) one refracted ray (``scenes.lighting.dielectric``: exact Fresnel, the
      mirror ray under total internal reflection) goes on, up to the depth, and
      ``mix_refraction`` weighs the face's own shading by the reflectance;
    * orbit trap: the hit point (its tile's local coordinates) folded once by
      ``scenes.de.orbit_trap``, the march's rule (``scenes.lighting.trap_albedo``);
    * glow: a missed primary ray's closest approach to the tetrahedra, the
      float64 DE (``scenes.lit_de.tetra_distance``, march's twin) sphere-traced
      along it on the host to where it leaves the scene's box, as march keeps its
      smallest DE (``maps["glow"]``; ``glow_steps`` counts the DE evaluations);
    * depth of field: the frame's maps, depth and status are the pinhole ray's
      (one primary ray a pixel); its colour is the mean radiance of
      ``lens_samples`` lens rays a pixel (``Camera.lens_rays`` through
      ``samplers.lens_points``), each shaded with every effect above.

    Rays are counted by kind the way seed 001 counts them. Sample rays draw from one
    ``numpy.random.Generator`` seeded with the ``seed`` setting, anew each frame. The colour is made inside
    the span (``shade_s``) by the bare scene's rule (``common.colour``) from the per-pixel radiance.
    """
    effects, cam = scene.effects, scene.camera
    rng = np.random.default_rng(seed)
    rays = _Rays(level, threads)

    span = Timer()
    with span("rays_s"):
        directions = cam.directions().reshape(-1, 3)
        origins = np.broadcast_to(np.asarray(cam.eye, dtype=np.float64), directions.shape)
    with span("cast_s"):
        primary = rays.closest(origins, directions, "primary")
    with span("secondary_s"):
        seen = ao = None
        if effects.dof:  # the pinhole ray gives the maps; the lens rays the colour
            value = np.zeros((len(directions), 3))
            for point in lens_points(effects.lens_samples):
                origin, lens_directions = cam.lens_rays(point, effects.aperture, effects.focus)
                lens_directions = lens_directions.reshape(-1, 3)
                lens_origins = np.broadcast_to(origin, lens_directions.shape)
                hits = rays.closest(lens_origins, lens_directions, "lens")
                value += path_radiance(rays, effects, lens_origins, lens_directions, hits, shadow_rays, ao_rays, rng,
                                       effects.ao)[0]
            value /= effects.lens_samples
        else:
            value, seen, ao = path_radiance(rays, effects, origins, directions, primary, shadow_rays, ao_rays, rng,
                                            effects.ao)
    glow = None
    if effects.glow and not effects.dof:
        with span("glow_s"):
            glow, glow_steps = closest_approach(origins, directions, ~primary["hit"], scene.n, effects.copies,
                                                cam.pixel_angle)
            value[~primary["hit"]] = glow_radiance(glow[~primary["hit"]])
    with span("convert_s"):
        shape = (cam.height, cam.width)
        hit = primary["hit"]
        status = hit.astype(np.uint8).reshape(shape)
        depth = primary["t"].astype(np.float32).reshape(shape)
        normal = primary["normal"].astype(np.float32).reshape(shape + (3,))
        maps = {"ground": primary["ground"].reshape(shape)}
        if effects.shadows == "hard" and seen is not None:
            maps["shadow"] = _on_hits(hit, seen[:, 0] < 0.5, False).reshape(shape)
        if effects.shadows == "soft" and seen is not None:
            maps["visibility"] = _on_hits(hit, seen[:, 0], 1.0).astype(np.float32).reshape(shape)
        if effects.ao and ao is not None:
            maps["ao"] = _on_hits(hit, ao, 1.0).astype(np.float32).reshape(shape)
        if glow is not None:
            maps["glow"] = glow.astype(np.float32).reshape(shape)
    with span("shade_s"):
        # Out of focus, a pixel the pinhole ray misses can show the object: its colour is the lens rays' mean.
        # With glow a miss shows the glow's radiance, not the background.
        coloured = np.full(shape, HIT, dtype=np.uint8) if effects.dof or glow is not None else status
        color = colour(coloured, threads, level.kernel is not None, value=value.reshape(shape + (3,)), normal=normal)
    sampled = effects.ao or effects.shadows == "soft"
    return Frame(
        method="trace", color=color, depth=depth, normal=normal, status=status, maps=maps,
        stats=cost(setup_parts, span.parts, triangles=level.triangles, rays=sum(rays.counts.values()),
                   rays_by_kind=dict(rays.counts), cast_route=level.route, scene_bytes=level.scene_bytes,
                   scene_memory=level.scene_memory, memory_source=level.memory_source,
                   bvh_bytes_rss=level.bvh_bytes_rss, threads=threads or os.cpu_count(), copies=effects.copies,
                   effects=effects.describe(), ao_rays=ao_rays if effects.ao else 0,
                   shadow_rays=shadow_rays if effects.shadows == "soft" else 0,
                   lens_samples=effects.lens_samples if effects.dof else 0,
                   **({"glow_steps": glow_steps, "steps_by_kind": {"glow": glow_steps}} if glow is not None else {}),
                   **({"seed": seed} if sampled else {})),
    )


# Boxes are this much larger than what they hold, so rounding never starts a ray inside (march's margin).
BOX_MARGIN = 1e-3


def closest_approach(origins, directions, missed, n: int, copies: int, pixel_angle: float) -> tuple[np.ndarray, int]:
    """(N,) the smallest tetrahedron DE each ``missed`` ray meets, sphere-traced from its origin to where it leaves
    the scene's box (0 on the others), and the DE evaluations it took."""
    out = np.zeros(len(directions))
    rows = np.nonzero(missed)[0]
    o, d = np.asarray(origins, dtype=np.float64)[rows], np.asarray(directions, dtype=np.float64)[rows]
    half = ground_half(copies) + BOX_MARGIN
    lo, hi = np.array([-half, GROUND_Y - 2 * BOX_MARGIN, -half]), np.array([half, BOX_HALF + BOX_MARGIN, half])
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b = (lo - o) / d, (hi - o) / d
    end = np.nan_to_num(np.minimum.reduce(np.maximum(a, b), axis=1), nan=0.0, posinf=0.0)
    s, closest = np.zeros(len(rows)), np.full(len(rows), np.inf)
    live, evaluations = np.arange(len(rows)), 0
    for _ in range(GLOW_MAX_STEPS):
        if not len(live):
            break
        dist = tetra_distance(o[live] + s[live, None] * d[live], n, copies)
        evaluations += len(live)
        closest[live] = np.minimum(closest[live], dist)
        s[live] += dist
        live = live[(dist >= GLOW_HIT_PX * pixel_angle * s[live]) & (s[live] <= end[live])]
    out[rows] = closest
    return out, evaluations


def path_radiance(rays, effects, origins, directions, hits, shadow_rays, ao_rays, rng, with_ao: bool):
    """Linear radiance (N, 3) of rays whose first hits are ``hits``, every effect followed; and their first
    surfaces' light visibility and AO (for the maps)."""
    value, idx, start, mirrored, seen, ao = shade_hits(
        rays, effects, origins, directions, hits, shadow_rays, ao_rays, rng, with_ao)
    on_ground = hits["ground"][idx]
    value = _reflect(rays, effects, value, idx, start, mirrored, on_ground, shadow_rays, rng)
    if effects.refraction:
        points = origins[idx] + directions[idx] * hits["t"][idx][:, None]
        value = _refract(rays, effects, value, idx, points, directions[idx], hits["normal"][idx], hits["t"][idx],
                         on_ground, shadow_rays, rng)
    return value, seen, ao


def _on_hits(hit: np.ndarray, values: np.ndarray, fill) -> np.ndarray:
    out = np.full(hit.shape, fill, dtype=np.asarray(values).dtype if len(values) else type(fill))
    out[hit] = values
    return out


def _reflect(rays, effects, value, idx, start, mirrored, on_ground, shadow_rays, rng):
    """Follow mirror rays from tetrahedron hits up to ``effects.reflections`` bounces and mix them in."""
    if not effects.reflections:
        return value
    pixels = idx[~on_ground]  # image pixels whose ray goes on, and where it goes from
    origin, direction = start[~on_ground], mirrored[~on_ground]
    levels = []  # per bounce: (pixels, the radiance their mirror rays saw)
    for _ in range(effects.reflections):
        if not len(pixels):
            break
        hits = rays.closest(origin, direction, "reflection")
        seen, sub, sub_start, sub_mirrored, _, _ = shade_hits(
            rays, effects, origin, direction, hits, shadow_rays, 0, rng, False)
        levels.append((pixels, seen))
        onward = ~hits["ground"][sub]  # mirror rays that hit the tetrahedron reflect again
        pixels, origin, direction = pixels[sub[onward]], sub_start[onward], sub_mirrored[onward]
    if not levels:  # no primary ray hit a tetrahedron (the eye under the ground, say): nothing mirrors
        return value
    # Back from the deepest bounce: each tetrahedron hit mixes in what its mirror ray saw.
    out = value.copy()
    deeper = None
    for pixels, seen in reversed(levels):
        colour = np.zeros_like(out)
        colour[pixels] = seen
        if deeper is not None:
            colour[deeper[0]] = mix_reflection(colour[deeper[0]], deeper[1], False)
        deeper = (pixels, colour[pixels])
    out[deeper[0]] = mix_reflection(out[deeper[0]], deeper[1], False)
    return out


def _refract(rays, effects, value, idx, points, directions, normals, t, on_ground, shadow_rays, rng):
    """Follow refracted rays from tetrahedron hits through up to ``effects.refraction`` interfaces and mix them in.

    At each interface the face shows its own shading (what ``value`` holds for
    it, as ``shade_hits`` shades every hit), weighted by the Fresnel
    reflectance; the refracted ray (or the mirror ray, under total internal
    reflection) brings the rest. It starts off the face on the side it goes to.
    """
    keep = ~on_ground
    pixels, p, d, n, base = idx[keep], points[keep], directions[keep], normals[keep], t[keep]
    rows = None  # which rays of the level before are this level's (None: the first hits)
    levels = []  # per interface: (pixels, rows, reflectance, radiance of what the ray through it met)
    for _ in range(effects.refraction):
        if not len(pixels):
            break
        reflectance, onward, _ = dielectric(d, n, effects.ior)
        side = np.where(np.einsum("ij,ij->i", onward, n) > 0.0, 1.0, -1.0)[:, None]
        origin = lift(p, n * side, base)
        hits = rays.closest(origin, onward, "refraction")
        seen, sub, _, _, _, _ = shade_hits(rays, effects, origin, onward, hits, shadow_rays, 0, rng, False)
        levels.append((pixels, rows, reflectance, seen))
        go = sub[~hits["ground"][sub]]  # rays that met the tetrahedron again pass through that face too
        pixels, rows, d = pixels[go], go, onward[go]
        base = base[go] + hits["t"][go]
        p = origin[go] + d * hits["t"][go][:, None]
        n = hits["normal"][go]
    if not levels:
        return value
    # Back from the deepest interface: each face mixes its own shading with what came through it.
    through = levels[-1][3]
    for k in range(len(levels) - 1, 0, -1):
        _, here, reflectance, _ = levels[k]
        met = levels[k - 1][3]  # what the ray through interface k - 1 met: face k's own shading among it
        mixed = met.copy()
        mixed[here] = mix_refraction(met[here], through, reflectance, False)
        through = mixed
    out = value.copy()
    first = levels[0][0]
    out[first] = mix_refraction(value[first], through, levels[0][2], False)
    return out
