"""The seeds' lighting and space effects: what the lit scene holds, never how it is drawn. A bare
:class:`~scenes.Scene` (``effects=None``) is the tetrahedron under the fixed directional ``LIGHT``, the scene
every cross-check judges; an :class:`Effects` makes it the seeds' scene. Each renderer says which effects it
can draw and at what kind of cost (its ``EFFECTS`` table, read through ``renderers.registry.effect_support``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from .sierpinski import CIRCUMRADIUS

# The ground square: horizontal, just under the tetrahedron's lowest edge
# (y = -1), so no face touches it and its shadow starts a little off the edge.
GROUND_Y = -1.05
GROUND_ALBEDO = np.array([0.55, 0.56, 0.6])
# Half the side of the ground square around a single tetrahedron (wide enough
# for every shadow the lights cast, small enough that sky shows behind it, as
# in seed 001's picture); grids of copies get a square this much wider than the grid.
GROUND_HALF = 4.0
# Centre-to-centre distance of the copies' grid (x and z): the tetrahedron's
# bounding box is 2 wide, so neighbours are 1 apart.
REPEAT_SPACING = 3.0
MAX_COPIES = 4096  # a 64 x 64 grid
# Point lights, in order: ``lights=k`` uses the first k. Above and in front of
# the default view, so shadows fall behind the tetrahedron onto the ground.
LIGHT_POSITIONS = np.array([[3.0, 5.0, 2.5], [-2.5, 4.5, 3.5], [3.5, 4.0, -3.0], [-3.0, 5.5, -2.5]])
# Radiant intensity: E = I cos(theta) / d**2. The faces the picture view sees
# are turned about 60 degrees from the first light, 6.3 away: they get about
# 0.8 of full white, and the ground under the tetrahedron just reaches it.
LIGHT_INTENSITY = 60.0
MAX_LIGHTS = len(LIGHT_POSITIONS)
# Soft shadows: the first light becomes a sphere of this radius (trace samples
# it with shadow rays, the reference); march's penumbra sharpness k follows
# from it (``penumbra_k``).
LIGHT_RADIUS = 0.3
# Ambient occlusion looks this far from the surface (all techniques alike).
AO_RADIUS = 0.5
MAX_REFLECTIONS = 6
# Refraction: the same depth range as reflections (interfaces a ray passes through), and the tetrahedron's
# index of refraction within that of air (1) and diamond-like glass (3): past it Fresnel reflects nearly all.
MAX_REFRACTIONS = 6
DEFAULT_IOR = 1.5
MAX_IOR = 3.0
# Depth of field: a thin lens of radius ``aperture`` focused on the plane ``focus`` along the view axis, seen
# through ``lens_samples`` points of it (renderers.samplers.lens_points). The aperture at most half the scene's
# size, the focus in front of the eye, the samples as many as a frame can afford. An aperture below
# MIN_APERTURE, float32's smallest normal number, rounds to 0 when compiled into a shader, which drops the lens
# from the program (a lens of 1e-9 is kept: a point lens, the pinhole); a focus past MAX_FOCUS is past any eye's
# reach (--eye is within 1e6).
MIN_APERTURE = float(np.finfo(np.float32).tiny)
MAX_APERTURE = 1.0
MAX_FOCUS = 1e6
DEFAULT_LENS_SAMPLES = 16
MAX_LENS_SAMPLES = 256

# The effects ``--effects`` names, in the order they are described.
# Every effect's name as --effects spells it, with its help; NAMES (their order) is read off it.
_HELP = {
    "light": "point light + ground (implied by every other effect)",
    "lights": "lights:K, K point lights (1..4)",
    "shadows": "hard shadows",
    "soft-shadows": "soft shadows (area light / penumbra)",
    "ao": "ambient occlusion",
    "glow": "glow around the object (a missed ray's closest approach)",
    "orbit-trap": "orbit-trap colouring (the folded hit point)",
    "reflections": "reflections:D, mirror rays up to depth D (0..6)",
    "refraction": f"refraction:D[@IOR], a transparent tetrahedron, rays through up to D interfaces (0..6), index of "
                  f"refraction IOR (1..{MAX_IOR:g}, {DEFAULT_IOR} if left out)",
    "dof": f"dof:A@F[xS], depth of field: a thin lens of radius A ({MIN_APERTURE:.3g}..{MAX_APERTURE:g}) focused at "
           f"distance F along the view axis, S lens samples a pixel (1..{MAX_LENS_SAMPLES}, {DEFAULT_LENS_SAMPLES} if left out); "
           f"e.g. dof:0.15@5.7x16",
    "repeat": "repeat:C, C copies on a square grid (1, 4, 9, ... up to 4096)",
}
NAMES = tuple(_HELP)
# The effects that are on or off, each an Effects field of its own (--effects name: field).
FLAGS = {"ao": "ao", "glow": "glow", "orbit-trap": "orbit_trap"}


@dataclass(frozen=True)
class Effects:
    """The lit scene: point lights, ground, and the effects switched on.

    Point lights with Lambert's cosine law and inverse-square falloff (seed 001), a ground square under the
    tetrahedron, and whichever effects are switched on. Only what the scene needs: up to four point lights,
    one ground square, a ``copies``-tile grid of the tetrahedron, no materials beyond two albedos and one
    reflectivity.

    Parameters
    ----------
    lights : int
        Point lights (the first ``lights`` of ``LIGHT_POSITIONS``), 1..4.
    shadows : {"off", "hard", "soft"}
        Hard shadows from every light, or soft shadows from the first (a
        sphere light of radius ``LIGHT_RADIUS``), hard from the others.
    ao : bool
        Ambient occlusion scales the ambient term.
    glow : bool
        Rays that miss glow with how close they came (the mesh methods sphere-trace the DE along them).
    orbit_trap : bool
        Colour from the folded point's coordinates (the mesh methods fold their hit points).
    reflections : int
        Mirror-ray depth, 0..6: the tetrahedron reflects ``REFLECTIVITY`` of
        what it mirrors; the ground does not reflect (seed 001's scene).
    refraction : int
        Interfaces a ray may pass through, 0..6 (0: opaque): the tetrahedron
        becomes a dielectric of index ``ior`` (see ``scenes.lighting.dielectric``).
        Not with reflections (the tetrahedron has one material).
    ior : float
        Index of refraction of the tetrahedron, 1..``MAX_IOR``.
    aperture : float
        Thin-lens radius, world units; 0 is the pinhole camera (no depth of field).
    focus : float
        Distance of the plane in focus along the view axis (with ``aperture`` > 0).
    lens_samples : int
        Lens points a pixel (``renderers.samplers.lens_points``), 1..``MAX_LENS_SAMPLES``.
    copies : int
        Tetrahedra on a square grid of ``REPEAT_SPACING`` (1, 4, 9, ...).
    """

    lights: int = 1
    shadows: str = "off"
    ao: bool = False
    glow: bool = False
    orbit_trap: bool = False
    reflections: int = 0
    refraction: int = 0
    ior: float = DEFAULT_IOR
    aperture: float = 0.0
    focus: float = 1.0
    lens_samples: int = DEFAULT_LENS_SAMPLES
    copies: int = 1

    def __post_init__(self):
        if isinstance(self.lights, bool) or not isinstance(self.lights, (int, np.integer)) \
                or not 1 <= self.lights <= MAX_LIGHTS:
            raise ValueError(f"lights must be a whole number from 1 to {MAX_LIGHTS}, got {self.lights!r}")
        if self.shadows not in ("off", "hard", "soft"):
            raise ValueError(f"shadows must be 'off', 'hard' or 'soft', got {self.shadows!r}")
        for name in FLAGS.values():
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if isinstance(self.reflections, bool) or not isinstance(self.reflections, (int, np.integer)) \
                or not 0 <= self.reflections <= MAX_REFLECTIONS:
            raise ValueError(f"reflection depth must be a whole number from 0 to {MAX_REFLECTIONS}, "
                             f"got {self.reflections!r}")
        if isinstance(self.refraction, bool) or not isinstance(self.refraction, (int, np.integer)) \
                or not 0 <= self.refraction <= MAX_REFRACTIONS:
            raise ValueError(f"refraction depth must be a whole number from 0 to {MAX_REFRACTIONS}, "
                             f"got {self.refraction!r}")
        if self.refraction and self.reflections:
            raise ValueError("pass reflections or refraction, not both: the tetrahedron is a mirror or a dielectric")
        _check_real("ior", self.ior, 1.0, MAX_IOR, "e.g. 1.5 (glass)")
        _check_real("aperture", self.aperture, 0.0, MAX_APERTURE, "e.g. 0.15, or 0 for no depth of field")
        if 0.0 < self.aperture < MIN_APERTURE:
            raise ValueError(f"aperture {self.aperture!r} is below {MIN_APERTURE:.3g}, float32's smallest normal "
                             "number (a shader would draw it as 0): pass e.g. 0.15, or 0 for no depth of field")
        if self.aperture > 0.0:
            _check_real("focus", self.focus, 0.0, MAX_FOCUS, "a distance in front of the eye, e.g. 5.7", open_low=True)
        if isinstance(self.lens_samples, bool) or not isinstance(self.lens_samples, (int, np.integer)) \
                or not 1 <= self.lens_samples <= MAX_LENS_SAMPLES:
            raise ValueError(f"lens samples must be a whole number from 1 to {MAX_LENS_SAMPLES}, "
                             f"got {self.lens_samples!r}")
        side = math.isqrt(self.copies) if isinstance(self.copies, (int, np.integer)) and self.copies > 0 else 0
        if isinstance(self.copies, bool) or side < 1 or side * side != self.copies or self.copies > MAX_COPIES:
            raise ValueError(f"copies must be a square number from 1 to {MAX_COPIES} (1, 4, 9, 16, ...), "
                             f"got {self.copies!r}")

    @property
    def dof(self) -> bool:
        """Whether the camera is a thin lens (depth of field) rather than a pinhole."""
        return self.aperture > 0.0

    @property
    def side(self) -> int:
        """Copies along each axis of the grid."""
        return math.isqrt(self.copies)

    def light_positions(self) -> np.ndarray:
        """(lights, 3) float64 world positions."""
        return LIGHT_POSITIONS[: self.lights].copy()

    def switched_on(self) -> list[str]:
        """The effect names (as ``--effects`` spells them) this scene has beyond the light."""
        on = []
        if self.lights > 1:
            on.append(f"lights:{self.lights}")
        if self.shadows == "hard":
            on.append("shadows")
        if self.shadows == "soft":
            on.append("soft-shadows")
        on += [name for name, field in FLAGS.items() if getattr(self, field)]
        if self.reflections:
            on.append(f"reflections:{self.reflections}")
        if self.refraction:
            on.append(f"refraction:{self.refraction}@{self.ior!r}")
        if self.dof:
            on.append(f"dof:{self.aperture!r}@{self.focus!r}x{self.lens_samples}")
        if self.copies > 1:
            on.append(f"repeat:{self.copies}")
        return on

    def names(self) -> list[str]:
        """The effects switched on, by name alone (``repeat``, not ``repeat:16``)."""
        return [on.partition(":")[0] for on in self.switched_on()]

    def describe(self) -> str:
        """``light`` plus the effects on, comma-separated: what ``parse`` reads back."""
        return ",".join(["light"] + self.switched_on())

    def without(self, names) -> Effects:
        """These effects with the named ones (``--effects`` spelling, no values) switched off."""
        off = {"lights": {"lights": 1}, "shadows": {"shadows": "off"}, "soft-shadows": {"shadows": "off"},
               **{name: {field: False} for name, field in FLAGS.items()}, "reflections": {"reflections": 0}, "refraction": {"refraction": 0, "ior": DEFAULT_IOR},
               "dof": {"aperture": 0.0, "focus": 1.0, "lens_samples": DEFAULT_LENS_SAMPLES}, "repeat": {"copies": 1}}
        values = self.as_dict()
        for name in names:
            values.update(off[name])
        return Effects(**values)

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _check_real(name: str, value, low: float, high: float, hint: str, open_low: bool = False) -> None:
    """Refuse a ``name`` that is not a finite real in [low, high] (low excluded with ``open_low``)."""
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool) \
        and math.isfinite(value) and (value > low if open_low else value >= low) and value <= high
    if not ok:
        bounds = f"({low:g}, {high:g}]" if open_low else f"[{low:g}, {high:g}]"
        raise ValueError(f"{name} must be a number in {bounds}, got {value!r}: pass {hint}")


def tile_offsets(copies: int) -> np.ndarray:
    """(copies, 3) float64 offsets of the grid's tetrahedra, centred on the origin, on the ground's plane."""
    side = math.isqrt(copies)
    ticks = (np.arange(side) - (side - 1) / 2.0) * REPEAT_SPACING
    gx, gz = np.meshgrid(ticks, ticks, indexing="ij")
    return np.stack([gx.ravel(), np.zeros(copies), gz.ravel()], axis=1)


def ground_half(copies: int = 1) -> float:
    """Half the side of the ground square under a grid of ``copies``."""
    return GROUND_HALF + (math.isqrt(copies) - 1) / 2.0 * REPEAT_SPACING


def ground_triangles(copies: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The ground square as two upward-facing triangles: float32 (4, 3) vertices, int32 (2, 3) faces."""
    h = ground_half(copies)
    vertices = np.array([[-h, GROUND_Y, -h], [h, GROUND_Y, -h], [h, GROUND_Y, h], [-h, GROUND_Y, h]], dtype=np.float32)
    faces = np.array([[0, 2, 1], [0, 3, 2]], dtype=np.int32)  # counter-clockwise seen from above
    return vertices, faces


def ground_distance(points, copies: int = 1) -> np.ndarray:
    """Exact unsigned distance from points (..., 3) to the ground square."""
    p = np.asarray(points, dtype=np.float64)
    h = ground_half(copies)
    dx = np.maximum(np.abs(p[..., 0]) - h, 0.0)
    dz = np.maximum(np.abs(p[..., 2]) - h, 0.0)
    return np.sqrt(dx * dx + (p[..., 1] - GROUND_Y) ** 2 + dz * dz)


def penumbra_k() -> float:
    """March's soft-shadow sharpness from the sphere light seen from the origin.

    The penumbra factor ``min(k h / t)`` reaches 1 where the shadow ray clears
    the occluder by the light's angular radius, ``h / t = LIGHT_RADIUS / d``.
    """
    return float(np.linalg.norm(LIGHT_POSITIONS[0]) / LIGHT_RADIUS)


def scene_radius(copies: int = 1) -> float:
    """Radius about the origin holding every copy of the tetrahedron."""
    return CIRCUMRADIUS + (math.isqrt(copies) - 1) / 2.0 * REPEAT_SPACING * math.sqrt(2.0)


def parse(text: str) -> Effects:
    """Read ``--effects`` text, e.g. ``"shadows,ao,reflections:2"``.

    Names: ``light`` (point light + ground, implied by every other name),
    ``lights:K``, ``shadows``, ``soft-shadows``, ``ao``, ``glow``,
    ``orbit-trap``, ``reflections[:D]`` (D 0..6, 1 if left out),
    ``refraction[:D[@IOR]]`` (D 0..6, 1 if left out), ``dof:A@F[xS]``,
    ``repeat:C``. Raises ValueError naming the bad part and the names.
    """
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"effects must be a comma-separated list of {', '.join(NAMES)}")
    values: dict = {}
    seen = set()
    for part in (p.strip() for p in text.split(",")):
        name, _, arg = part.partition(":")
        if name not in NAMES:
            # Names only: with every effect's syntax the line grew past 800 characters (--help gives each one's).
            raise ValueError(f"unknown effect {part[:40]!r}: use {', '.join(NAMES)} (--help says each one's value)")
        if name in seen:
            raise ValueError(f"effect {name!r} is named twice in {text!r}: name each effect once")
        seen.add(name)
        needs = name in ("lights", "reflections", "repeat", "refraction", "dof")
        if arg and not needs:
            raise ValueError(f"effect {name!r} takes no value, got {part!r}")
        if needs and not arg and name not in ("reflections", "refraction"):
            raise ValueError(f"effect {name!r} needs a value: {_HELP[name]}")
        if name == "dof":
            values.update(_lens(arg))
        elif name == "refraction":
            depth, _, ior = arg.partition("@")
            values["refraction"] = _whole(name, depth) if depth else 1
            if ior:
                values["ior"] = _real(name, ior)
        elif needs:
            number = _whole(name, arg) if arg else 1
            values[{"lights": "lights", "reflections": "reflections", "repeat": "copies"}[name]] = number
        elif name in ("shadows", "soft-shadows"):
            if values.get("shadows", "off") != "off":
                raise ValueError("pass shadows or soft-shadows, not both")
            values["shadows"] = "hard" if name == "shadows" else "soft"
        elif name in FLAGS:
            values[FLAGS[name]] = True
    return Effects(**values)


def _whole(name: str, text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"effect {name!r} needs a whole number ({_HELP[name]}), got {text!r}") from None


def _real(name: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"effect {name!r} needs a number ({_HELP[name]}), got {text!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"effect {name!r} needs a finite number ({_HELP[name]}), got {text!r}")
    return value


def _lens(arg: str) -> dict:
    """``A@F[xS]`` as the thin lens's aperture, focus and lens samples."""
    aperture, at, rest = arg.partition("@")
    focus, x, samples = rest.partition("x")
    if not at or not aperture or not focus or (x and not samples):
        raise ValueError(f"effect 'dof' needs A@F[xS]: {_HELP['dof']}; got {arg!r}")
    out = {"aperture": _real("dof", aperture), "focus": _real("dof", focus)}
    if out["aperture"] <= 0.0:
        raise ValueError(f"effect 'dof' needs an aperture above 0 ({_HELP['dof']}), got {aperture!r}")
    if samples:
        out["lens_samples"] = _whole("dof", samples)
    return out
