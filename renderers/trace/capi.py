"""Embree 4's C API from Python, on the library embreex itself loads: an Embree scene of our own
(:class:`Scene`), which :mod:`.embree` builds, and Embree's query functions for :mod:`.kernel`
(:func:`function_pointer`).
"""
from __future__ import annotations

import ctypes
import functools
import glob
import os

import numpy as np

RTC_GEOMETRY_TYPE_TRIANGLE, RTC_BUFFER_TYPE_INDEX, RTC_BUFFER_TYPE_VERTEX = 0, 0, 1
RTC_FORMAT_UINT3, RTC_FORMAT_FLOAT3 = 0x5003, 0x9003
RTC_SCENE_FLAG_ROBUST = 1 << 2
FLOAT3_BYTES = UINT3_BYTES = 12


@functools.lru_cache(maxsize=1)
def embree_lib():
    """ctypes handle on embreex's own libembree4, or None if it cannot be found."""
    import embreex

    libs = sorted(glob.glob(os.path.join(os.path.dirname(embreex.__file__), os.pardir, "embreex.libs", "libembree4*")))
    try:
        lib = ctypes.CDLL(libs[0]) if libs else ctypes.CDLL("libembree4.so.4")
    except OSError:
        return None
    p = ctypes.c_void_p
    signatures = {
        "rtcNewDevice": (p, [ctypes.c_char_p]),
        "rtcReleaseDevice": (None, [p]),
        "rtcGetDeviceError": (ctypes.c_int, [p]),
        "rtcSetDeviceMemoryMonitorFunction": (None, [p, p, p]),
        "rtcNewScene": (p, [p]),
        "rtcSetSceneFlags": (None, [p, ctypes.c_int]),
        "rtcCommitScene": (None, [p]),
        "rtcReleaseScene": (None, [p]),
        "rtcNewGeometry": (p, [p, ctypes.c_int]),
        "rtcSetNewGeometryBuffer": (p, [p, ctypes.c_int, ctypes.c_uint, ctypes.c_int, ctypes.c_size_t, ctypes.c_size_t]),
        "rtcCommitGeometry": (None, [p]),
        "rtcAttachGeometry": (ctypes.c_uint, [p, p]),
        "rtcReleaseGeometry": (None, [p]),
    }
    try:
        for name, (restype, argtypes) in signatures.items():
            fn = getattr(lib, name)
            fn.restype, fn.argtypes = restype, argtypes
    except AttributeError:  # a library that is not Embree 4's
        return None
    return lib


def function_pointer(name: str):
    """The address of Embree's C function ``name`` in embreex's library, or None."""
    lib = embree_lib()
    return None if lib is None else ctypes.cast(getattr(lib, name), ctypes.c_void_p).value


class Scene:
    """An Embree device and scene made through Embree's C API, released with :meth:`close`.

    ``device`` and ``scene`` are the RTCDevice and RTCScene. :meth:`add_mesh`
    hands one indexed mesh over, :meth:`commit` builds the BVH, after which
    the scene is queried (and never changed). Use :meth:`new`.

    embreex's objects give no handle on the RTCScene and RTCDevice inside them (no attribute, capsule or C-API
    export), so the scene our compiled code casts into (:mod:`.kernel`) and Embree's memory monitor counts is
    made here, through Embree's own calls, as embreex makes its own: a device of the default configuration
    (``rtcNewDevice(NULL)``), a scene with the robust flag (what ``EmbreeScene`` sets), one static triangle
    mesh. Same geometry, flags and build, so the same BVH and the same hits as embreex's scene of the arrays.
    """

    def __init__(self, lib, device: int, scene: int):
        self.lib, self.device, self.scene = lib, device, scene
        self._buffers = None  # (vertex buffer, index buffer, vertices, faces) once the mesh is in

    @classmethod
    def new(cls) -> Scene | None:
        """An empty robust scene on a fresh device, or None where Embree's library or a device cannot be had."""
        lib = embree_lib()
        device = lib.rtcNewDevice(None) if lib is not None else None
        if not device:
            return None
        scene = lib.rtcNewScene(device)
        if not scene:
            lib.rtcReleaseDevice(device)
            return None
        lib.rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST)
        return cls(lib, device, scene)

    def ok(self) -> bool:
        """Whether Embree has reported no error on this device since the last call (it clears on reading)."""
        return self.lib.rtcGetDeviceError(self.device) == 0

    def add_mesh(self, vertices: np.ndarray, faces: np.ndarray) -> bool:
        """Hand the indexed mesh to Embree with one memmove per array; False where Embree refused it.

        Embree allocates its own (padded) vertex and index buffers
        (``rtcSetNewGeometryBuffer``), so the arrays may go once this returns.
        The geometry is the one embreex's ``TriangleMesh`` makes (a static
        triangle mesh, float3 vertices, uint3 indices).
        """
        vertices = np.ascontiguousarray(vertices, dtype=np.float32).reshape(-1, 3)
        faces = np.ascontiguousarray(faces, dtype=np.int32 if faces.dtype == np.int32 else np.uint32).reshape(-1, 3)
        lib = self.lib
        geometry = lib.rtcNewGeometry(self.device, RTC_GEOMETRY_TYPE_TRIANGLE)
        if not geometry:
            return False
        try:
            vbuf = lib.rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, FLOAT3_BYTES,
                                               len(vertices))
            ibuf = lib.rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, UINT3_BYTES,
                                               len(faces))
            if not vbuf or not ibuf:
                return False
            ctypes.memmove(vbuf, vertices.ctypes.data, vertices.nbytes)
            ctypes.memmove(ibuf, faces.ctypes.data, faces.nbytes)
            lib.rtcCommitGeometry(geometry)
            lib.rtcAttachGeometry(self.scene, geometry)
        finally:
            lib.rtcReleaseGeometry(geometry)  # the scene holds its own reference
        if not self.ok():
            return False
        self._buffers = (vbuf, ibuf, len(vertices), len(faces))
        return True

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The mesh as Embree holds it: (V, 3) float32 and (F, 3) int32 views of its own buffers (valid while
        this scene is open)."""
        vbuf, ibuf, count_v, count_f = self._buffers
        vertices = np.ctypeslib.as_array(ctypes.cast(vbuf, ctypes.POINTER(ctypes.c_float)), (count_v, 3))
        faces = np.ctypeslib.as_array(ctypes.cast(ibuf, ctypes.POINTER(ctypes.c_int32)), (count_f, 3))
        return vertices, faces

    def commit(self) -> bool:
        """Build the BVH (``rtcCommitScene``); False where Embree reported an error."""
        self.lib.rtcCommitScene(self.scene)
        return self.ok()

    def watch(self, monitor: int | None, counter) -> None:
        """Attach the RTCMemoryMonitorFunction ``monitor`` counting into ``counter`` to the device (None detaches)."""
        self.lib.rtcSetDeviceMemoryMonitorFunction(self.device, monitor, None if monitor is None else
                                                   ctypes.byref(counter))

    def close(self) -> None:
        """Release the scene, then its device (each once)."""
        if self.scene:
            self.lib.rtcReleaseScene(self.scene)
            self.scene = None
        if self.device:
            self.lib.rtcReleaseDevice(self.device)
            self.device = None

    def __del__(self):
        self.close()
