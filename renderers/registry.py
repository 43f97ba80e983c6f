"""One table of every renderer, and the one call that dispatches to them.

Each method is a module (ours are packages) with ``SETTINGS`` (its settings
declared as data, ``renderers.settings.Setting``), ``check_settings(**settings)
-> dict`` (validated against that declaration, raising ``ValueError`` that
says what to pass) and ``render(scene, **settings) -> Frame``. Ours, the exact
reference and the peers sit in the same table, so the sweep, ``check`` and the
report measure ours and theirs alike.
"""
from __future__ import annotations

import importlib

from scenes import Scene
from scenes.sierpinski import MAX_LEVEL, check_level

OURS = ("raster", "trace", "march")
REFERENCE = "exact"
PEERS = ("peer-trimesh", "peer-pyrender", "peer-numpy-march", "peer-glsl-march", "peer-open3d", "peer-mitsuba",
         "peer-numba-march", "peer-vtk")
METHODS = OURS + (REFERENCE,) + PEERS
# Which of ours each peer stands beside.
PEER_OF = {"peer-trimesh": "trace", "peer-pyrender": "raster", "peer-numpy-march": "march",
           "peer-glsl-march": "march", "peer-open3d": "trace", "peer-mitsuba": "trace",
           "peer-numba-march": "march", "peer-vtk": "raster"}
# Methods that build the level-n mesh (4 * 4**n triangles) and so are bounded by memory.
MESH_METHODS = ("raster", "trace", "peer-trimesh", "peer-pyrender", "peer-open3d", "peer-mitsuba", "peer-vtk")
# Methods that need an OpenGL context (peer-vtk makes its own, in a child process, but needs EGL all the same).
GL_METHODS = ("raster", "march", "peer-pyrender", "peer-glsl-march", "peer-vtk")

_MODULES = {
    "raster": "renderers.raster", "trace": "renderers.trace", "march": "renderers.march",
    "exact": "renderers.exact", "peer-trimesh": "renderers.peers.trimesh_ray",
    "peer-pyrender": "renderers.peers.pyrender_raster", "peer-numpy-march": "renderers.peers.numpy_march",
    "peer-glsl-march": "renderers.peers.glsl_march", "peer-open3d": "renderers.peers.open3d_ray",
    "peer-mitsuba": "renderers.peers.mitsuba_ray", "peer-numba-march": "renderers.peers.numba_march",
    "peer-vtk": "renderers.peers.vtk_raster",
}


def module(method: str):
    """The module that implements ``method``; ValueError naming the choices otherwise."""
    if method not in _MODULES:
        raise ValueError(f"unknown method {method!r}: use one of {', '.join(METHODS)}")
    return importlib.import_module(_MODULES[method])


def clear_method_caches() -> list[str]:
    """Call ``clear_caches()`` of every method module loaded that has one (what it compiled or holds between
    renders: numba's kernel, Dr.Jit's kernels); the names of those called."""
    import sys

    called = []
    for name in _MODULES.values():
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
            raise ValueError(f"{method} cannot draw {name}{built}: {why}; use --method {' or '.join(able)}")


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
    drawing its camera once, then closed (:func:`open`).
    """
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a scenes.Scene, got {type(scene).__name__}")
    with open(method, scene.n, scene.effects, **settings) as kept:
        return kept.render(scene.camera)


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
