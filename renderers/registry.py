"""One table of every renderer (:data:`TECHNIQUES`, a :class:`Technique` record each), and the one call that
dispatches to them. Each method is a module (ours are packages) with ``SETTINGS`` (declared as data,
``renderers.settings.Setting``), ``check_settings(**settings) -> dict`` (raising ``ValueError`` that says what
to pass) and ``render(scene, **settings) -> Frame``; ours, the exact reference and the peers sit in the same
table, so the sweep, ``check`` and the report measure ours and theirs alike.
"""
from __future__ import annotations

import importlib
import time
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from scenes import Scene
from scenes.sierpinski import MAX_LEVEL, check_level

@runtime_checkable
class TechniqueModule(Protocol):
    """The face every technique's module shows (ours, the reference and each peer alike)."""

    SETTINGS: tuple

    def check_settings(self, **settings) -> dict:
        """The settings with their defaults filled in; ValueError naming what to pass."""

    def render(self, scene: Scene, **settings):
        """One frame of ``scene``: a ``renderers.frame.Frame``."""


@runtime_checkable
class KeptRenderer(Protocol):
    """What :func:`open` returns: a renderer kept for one level and set of effects (``renderers.kept``)."""

    method: str
    n: int

    def render(self, camera):
        """The Frame of ``camera``, drawn with what is held."""

    def close(self) -> None:
        """Free what it holds; a closed renderer refuses to draw."""


@dataclass(frozen=True)
class Technique:
    """One renderer's record: everything the registry's lists, the command line, the sweep and the report know
    of it, said once.

    ``kind``: ``"ours"``, ``"reference"`` (the exact intersector) or ``"peer"`` (what a user would pick
    instead, standing beside ``peer_of``); ``mesh``: it builds the level-n mesh (4 * 4**n triangles), so memory
    bounds it; ``gl``: it needs an OpenGL context; ``kept``: its module has an ``open`` that keeps a level's
    setup between frames (the camera path measures those; the rest are served one-shot); ``differs``: for a peer,
    what it does differently from ours, said beside every ratio; ``module``: where its ``SETTINGS``,
    ``check_settings`` and ``render`` live; ``tolerance``: what ``compare.checks`` holds its frames to (one of
    :data:`TOLERANCE_KINDS`); ``budget_setting``: the setting tuned to the error budget before a run that asks for
    it (``"match": true``); ``multisample``: the setting that turns multisampling on (on by default), so its
    error is judged on coverage; ``ours_beside``: the settings ours runs at beside this peer in the sweep's peers
    group (trace on one thread beside trimesh's one call); ``effects_reference``: every other technique's effects
    are judged against its frames (one of ours: :data:`EFFECTS_REFERENCE`).
    """

    name: str
    module: str
    kind: str
    peer_of: str | None = None
    mesh: bool = False
    gl: bool = False
    kept: bool = False
    differs: str = ""
    tolerance: str = "float32 rays"
    budget_setting: str | None = None
    multisample: str | None = None
    ours_beside: dict | None = None
    effects_reference: bool = False

    @property
    def cost_per(self) -> str:
        """What its cost grows with: ``"triangle"`` for a mesh technique (4 * 4**n of them), else ``"level"``."""
        return "triangle" if self.mesh else "level"


# Raster snaps edges to its sub-pixel grid, march stops within eps footprints, everything else casts float32 rays.
TOLERANCE_KINDS = ("float32 rays", "snapped raster", "march eps")


TECHNIQUES = (
    Technique("raster", "renderers.raster", "ours", mesh=True, gl=True, kept=True, tolerance="snapped raster"),
    Technique("trace", "renderers.trace", "ours", mesh=True, kept=True, effects_reference=True),
    Technique("march", "renderers.march", "ours", gl=True, kept=True, tolerance="march eps", budget_setting="eps"),
    Technique("exact", "renderers.exact", "reference"),
    Technique("peer-trimesh", "renderers.peers.trimesh_ray", "peer", "trace", mesh=True, ours_beside={"threads": 1},
              differs=(
        "one intersects_first call on one thread (ours: a thread per core); every pixel's ray (ours: only the rays "
        "that meet the set's bounding sphere); float64 rays, t from a float64 ray/plane (ours: float32 Embree "
        "rays); the same Embree underneath")),
    Technique("peer-pyrender", "renderers.peers.pyrender_raster", "peer", "raster", mesh=True, gl=True,
              multisample="multisample", differs=(
        "depth only: no normal buffer (ours writes face normals); 24-bit depth (ours float32 reversed-Z); draw and "
        "readback in one call; 4x MSAA unless multisample=False (ours: one sample a pixel)")),
    Technique("peer-numpy-march", "renderers.peers.numpy_march", "peer", "march", differs=(
        "float64 numpy on one thread (ours: float32 GLSL on llvmpipe's threads); same DE and rules")),
    Technique("peer-glsl-march", "renderers.peers.glsl_march", "peer", "march", gl=True, differs=(
        "the same DE in a plain full-screen GLSL sphere tracer with six-sample normals")),
    Technique("peer-open3d", "renderers.peers.open3d_ray", "peer", "trace", mesh=True, kept=True, differs=(
        "Open3D's RaycastingScene (Embree inside) on its own threads; normals from the hit triangle's winding; the "
        "same float32 rays, every pixel's (ours: only those that meet the bounding sphere)")),
    Technique("peer-mitsuba", "renderers.peers.mitsuba_ray", "peer", "trace", mesh=True, kept=True, differs=(
        "Mitsuba 3's ray_intersect, Dr.Jit's LLVM JIT on its threads (the kernel compiled in setup); the geometric "
        "normal; the same float32 rays, every pixel's (ours: only those that meet the bounding sphere)")),
    Technique("peer-numba-march", "renderers.peers.numba_march", "peer", "march", kept=True, differs=(
        "the numpy marcher's rules compiled by numba, float64, a prange over pixels (ours: float32 GLSL, a tighter "
        "bound, relaxed steps, packets); the same DE and hit rule")),
    # VTK makes its own GL context, in a child process, but needs EGL all the same.
    Technique("peer-vtk", "renderers.peers.vtk_raster", "peer", "raster", mesh=True, gl=True, kept=True, differs=(
        "VTK's offscreen EGL window in a child process (ours: moderngl in this one); 24-bit depth (ours float32 "
        "reversed-Z); normals from per-triangle colour codes; arrays pickled back outside the span")),
)
# The lists every caller reads, each derived from the records above.
OURS = tuple(t.name for t in TECHNIQUES if t.kind == "ours")
REFERENCE = next(t.name for t in TECHNIQUES if t.kind == "reference")
PEERS = tuple(t.name for t in TECHNIQUES if t.kind == "peer")
EFFECTS_REFERENCE = next(t.name for t in TECHNIQUES if t.effects_reference)
METHODS = OURS + (REFERENCE,) + PEERS
PEER_OF = {t.name: t.peer_of for t in TECHNIQUES if t.kind == "peer"}
MESH_METHODS = tuple(t.name for t in TECHNIQUES if t.mesh)
GL_METHODS = tuple(t.name for t in TECHNIQUES if t.gl)
KEPT_PEERS = tuple(t.name for t in TECHNIQUES if t.kind == "peer" and t.kept)
PEER_DIFFERENCES = {t.name: t.differs for t in TECHNIQUES if t.kind == "peer"}
_RECORDS = {t.name: t for t in TECHNIQUES}


def technique(method: str) -> Technique:
    """``method``'s record; ValueError naming the choices otherwise."""
    if method not in _RECORDS:
        raise ValueError(f"unknown method {method!r}: use one of {', '.join(METHODS)}")
    return _RECORDS[method]


def module(method: str):
    """The module that implements ``method``; ValueError naming the choices otherwise."""
    return importlib.import_module(technique(method).module)


def clear_method_caches() -> list[str]:
    """Call ``clear_caches()`` of every method module loaded that has one (what it compiled or holds between
    renders: numba's kernel, Dr.Jit's kernels); the names of those called."""
    import sys

    called = []
    for name in (t.module for t in TECHNIQUES):
        hook = getattr(sys.modules.get(name), "clear_caches", None)
        if hook is not None:
            hook()
            called.append(f"{name}.clear_caches")
    return called


def declaration(method: str) -> tuple:
    """``method``'s settings declaration: a tuple of ``renderers.settings.Setting``."""
    return module(method).SETTINGS


def check_settings(method: str, **settings) -> dict:
    """``method``'s settings with its defaults filled in, validated by the method itself.

    ValueError names an unknown setting (and the known ones) or a value that
    does not fit its declaration.
    """
    return module(method).check_settings(**settings)


# How each of ours draws each effect of ``scenes.effects`` (the feature
# matrix's cells): "native" (the technique's own pass does it), "extra rays" /
# "extra pass" (what it costs), "approximation" (a different quantity, measured
# against the reference), "mesh copies" (memory per copy), "not built" (a way
# exists, the cell says which and what it would cost; this project has not
# built it) or "not possible" with the reason no way exists. Each renderer
# module declares its own ``EFFECTS``.
EFFECT_KINDS = ("native", "extra rays", "extra pass", "approximation", "mesh copies", "not built", "not possible")
# The kinds a technique does not draw (it leaves the effect out, or refuses it).
UNDRAWN_KINDS = ("not built", "not possible")


def draws(kind: str) -> bool:
    """Whether a cell of this kind is drawn (not "not built" nor "not possible")."""
    return kind not in UNDRAWN_KINDS


def effect_support(method: str) -> dict:
    """``{effect: (kind, how)}`` for ``method``; methods without effects answer "not possible" for each."""
    from scenes.effects import NAMES

    table = getattr(module(method), "EFFECTS", None)
    if table is None:
        return {name: ("not possible", f"{method} draws the bare scene only") for name in NAMES}
    return table


def drawable_effects(method: str, effects):
    """``(effects method can draw, {effect: why not} for those it cannot)``; the light itself must be drawable."""
    if effects is None:
        return None, {}
    support = effect_support(method)
    if not draws(support["light"][0]):
        check_effects(method, effects)  # raises: the method draws no lit scene at all
    skipped = {name: support[name][1] for name in effects.names() if not draws(support[name][0])}
    return effects.without(skipped), skipped


def check_effects(method: str, effects) -> None:
    """Refuse an effect ``method`` cannot draw, saying why and who can."""
    if effects is None:
        return
    support = effect_support(method)
    kind, why = support["light"]
    if kind == "not possible":
        able = [m for m in OURS if effect_support(m)["light"][0] != "not possible"]
        raise ValueError(f"{method} cannot draw --effects {effects.describe()} ({why}: no light, ground or effects): "
                         f"leave out --effects, or use --method {' or '.join(able)}")
    for name in effects.names():
        kind, why = support[name]
        if not draws(kind):
            able = [m for m in OURS if draws(effect_support(m)[name][0])]
            built = " (not built here)" if kind == "not built" else ""
            instead = f"use --method {' or '.join(able)}" if able else f"no technique draws it yet: leave {name} out"
            raise ValueError(f"{method} cannot draw {name}{built}: {why}; {instead}")


def check_feasible(method: str, scene: Scene, **settings) -> None:
    """Refuse, before any work, what ``method`` cannot do here: too big a mesh, no GL, settings this scene rules out.

    Raises ``renderers.meshes.MeshTooLarge`` or ``renderers.gl.GLUnavailable``
    (both say what to do instead) or ValueError (an unknown method, or settings
    that do not fit the scene, from the method's own ``check_scene``).
    """
    implementation = module(method)
    if scene.n > MAX_LEVEL:  # Scene refuses this already; kept for duck-typed scenes
        raise ValueError(f"n must be at most {MAX_LEVEL}, got {scene.n}")
    check_effects(method, getattr(scene, "effects", None))
    if hasattr(implementation, "check_scene"):
        implementation.check_scene(scene, **check_settings(method, **settings))
    if method in MESH_METHODS:
        from .meshes import check_fits

        check_fits(scene.n)
    if method in GL_METHODS:
        from . import gl

        gl.context()


def open(method: str, n: int, effects=None, **settings):  # noqa: A001 (renderers.open, like io.open)
    """A renderer of ``method`` kept for level ``n`` (and ``effects``): see :mod:`renderers.kept`.

    Its ``render(camera) -> Frame`` reuses what it built; ``close()`` (or a
    ``with`` block) frees it. A method whose module has no ``open`` of its own
    is served one-shot (:class:`renderers.kept.OneShot`: setup on every frame).
    """
    from .kept import OneShot

    implementation = module(method)
    checked = check_settings(method, **settings)
    check_effects(method, effects)
    check_level(n)
    opener = getattr(implementation, "open", None)
    if opener is None:
        return OneShot(method, n, effects, checked, implementation)
    return opener(n, effects, **checked)


def render(method: str, scene: Scene, **settings):
    """Render ``scene`` with ``method`` (one of :data:`METHODS`) and return its Frame.

    The one-shot call: a renderer opened for the scene's level and effects,
    drawing its camera once, then closed (:func:`open`). ``stats["call_s"]`` is this whole call, open to close, as a
    user times it (a kept renderer's is its one frame's call).
    """
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a scenes.Scene, got {type(scene).__name__}")
    start = time.perf_counter()
    with open(method, scene.n, scene.effects, **settings) as kept:
        frame = kept.render(scene.camera)
    frame.stats["call_s"] = time.perf_counter() - start
    return frame


def work_estimate(method: str, scene: Scene, **settings) -> str:
    """What a frame of ``scene`` will take, in words, where it can be said before the work: the mesh a mesh method
    builds (triangles, memory), depth of field's lens samples (camera rays, or raster's draws) and trace's per-hit
    sample rays (with the time at their measured rate); "" otherwise."""
    from scenes.sierpinski import build_peak_bytes, counts

    parts = []
    if method in MESH_METHODS:
        parts.append(f"a {counts(scene.n)['triangles']:,}-triangle mesh (about "
                     f"{build_peak_bytes(scene.n) / 2**30:.2g} GiB)")
    effects = getattr(scene, "effects", None)
    if effects is not None and effects.dof and method in OURS and settings.get("dof_method") != "blur":
        cam = scene.camera
        rays = cam.width * cam.height * effects.lens_samples
        work = f"{effects.lens_samples + 1} draws of the scene" if method == "raster" else f"{rays:,} camera rays"
        parts.append(f"{effects.lens_samples} lens samples a pixel ({work})")
    if method == "trace" and scene.effects is not None:
        from .trace.common import SAMPLE_RAYS_PER_S, sample_rays

        rays = sample_rays(scene, **settings)
        if rays:
            parts.append(f"up to {rays:,} sample rays (about {rays / SAMPLE_RAYS_PER_S:.0f} s at "
                         f"{SAMPLE_RAYS_PER_S / 1e6:.0f} M rays a second on two cores)")
    return ", ".join(parts)


def render_each(methods, scene: Scene, settings: dict | None = None, progress=None) -> dict:
    """Render ``scene`` with each method in turn: ``{method: Frame}``.

    ``settings`` maps a method to its settings; ``progress(method, frame)`` is
    called before each render (``frame`` None) and after it.
    """
    settings = settings or {}
    frames = {}
    for method in methods:
        if progress:
            progress(method, None)
        frames[method] = render(method, scene, **settings.get(method, {}))
        if progress:
            progress(method, frames[method])
    return frames
