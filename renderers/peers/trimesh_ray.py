"""peer-trimesh: ``trimesh.ray`` on ``scenes.sierpinski.mesh(n)``, with the Embree-backed
``ray_pyembree.RayMeshIntersector`` when it imports, else the pure-numpy ``ray_triangle`` one
(``stats["engine"]`` says which). ``intersects_first`` gives the triangle index only; ``t`` comes from
intersecting each ray with its hit triangle's plane in float64 (counted in ``readback_s``).
"""
from __future__ import annotations

import numpy as np

from scenes import Scene, sierpinski

from ..frame import HIT, MISS, Frame, Timer, cost
from ..settings import Setting, validate
from . import TRIMESH_HINT, PeerUnavailable, camera_rays, require_scene, to_frame

ENGINES = ("auto", "embree", "triangle")
SETTINGS = (Setting("engine", str, "auto", "trimesh's ray intersector (auto: Embree's if it imports)",
                    choices=ENGINES),)


def check_settings(**settings) -> dict:
    """The settings of :func:`render`, validated against :data:`SETTINGS`."""
    return validate(SETTINGS, settings, "peer-trimesh")


def render(scene: Scene, **settings) -> Frame:
    """Ray cast ``scene`` with ``trimesh.ray`` and return its Frame ("peer-trimesh").

    Parameters
    ----------
    scene : Scene
    engine : {"auto", "embree", "triangle"}
        The one setting (:data:`SETTINGS`). "auto": ``trimesh.ray.ray_pyembree``
        if it imports (needs embreex), else ``trimesh.ray.ray_triangle`` (pure
        numpy, far slower at large n).

    Setup is ``mesh_build_s`` (``scenes.sierpinski.mesh``), ``intersector_s``
    (making the intersector) and ``accel_build_s`` (a one-ray query that forces
    trimesh's lazily built structures). ``render_s`` is ``intersects_first``;
    ``readback_s`` turns triangle indices into ``t`` (ray/plane, float64),
    normals and status.
    """
    require_scene(scene)
    engine = check_settings(**settings)["engine"]
    try:
        import trimesh  # noqa: F401
    except ImportError as exc:
        raise PeerUnavailable(f"peer-trimesh needs trimesh ({exc}): {TRIMESH_HINT}") from None
    intersector_cls, name = None, None
    if engine in ("auto", "embree"):
        try:
            from trimesh.ray.ray_pyembree import RayMeshIntersector as intersector_cls
            name = "ray_pyembree"
        except ImportError as exc:
            if engine == "embree":
                raise PeerUnavailable(f"trimesh's Embree intersector needs embreex ({exc}): pip install embreex") from None
    if intersector_cls is None:
        import importlib.util

        if importlib.util.find_spec("rtree") is None:  # ray_triangle's triangle tree
            raise PeerUnavailable("trimesh's ray_triangle intersector needs rtree: pip install rtree "
                                  "(or pip install embreex for the Embree one)")
        from trimesh.ray.ray_triangle import RayMeshIntersector as intersector_cls
        name = "ray_triangle"

    setup = Timer()
    with setup("mesh_build_s"):
        mesh = sierpinski.mesh(scene.n)
    with setup("intersector_s"):
        intersector = intersector_cls(mesh)
    with setup("accel_build_s"):
        intersector.intersects_first(np.zeros((1, 3)), np.array([[1.0, 0.0, 0.0]]))  # builds the BVH/tree

    span = Timer()
    with span("rays_s"):
        eye, directions = camera_rays(scene)
        origins = np.broadcast_to(eye, directions.shape)
    with span("cast_s"):
        tri = np.asarray(intersector.intersects_first(origins, directions))
    with span("convert_s"):  # the triangle index to t (ray/plane, float64), normal and status
        hit = tri >= 0
        idx = tri[hit]
        v0 = mesh.vertices[mesh.faces[idx, 0]]
        plane_n = sierpinski.face_normals(idx)
        d = directions[hit]
        t = np.einsum("ij,ij->i", v0 - eye, plane_n) / np.einsum("ij,ij->i", d, plane_n)
        depth = np.full(len(tri), np.inf)
        depth[hit] = t
        normal = np.zeros((len(tri), 3))
        normal[hit] = plane_n
        status = np.where(hit, HIT, MISS)
        frame_args = (depth, normal, status)

    faces = mesh.faces
    stats = cost(
        setup.parts, span.parts,
        triangles=len(faces), rays=len(directions),
        scene_bytes=int(mesh.vertices.nbytes + faces.nbytes),  # trimesh's float64/int64 arrays; BVH not counted
        engine=name, threads=1,  # one intersects_first call: trimesh does not split rays over threads
        trimesh_version=trimesh.__version__,
    )
    return to_frame("peer-trimesh", scene, *frame_args, stats=stats)

