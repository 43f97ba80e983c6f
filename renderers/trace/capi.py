"""Embree 4's C API from Python: the library embreex itself loads, and the C handles inside embreex's objects.

:mod:`.embree` uses it to hand a mesh to Embree with one memcpy per array;
:mod:`.kernel` to hand our compiled code the scene and Embree's query
functions, so both work on the very scene embreex built and queries.
"""
from __future__ import annotations

import ctypes
import functools
import gc
import glob
import os

RTC_GEOMETRY_TYPE_TRIANGLE, RTC_BUFFER_TYPE_INDEX, RTC_BUFFER_TYPE_VERTEX = 0, 0, 1
RTC_FORMAT_UINT3, RTC_FORMAT_FLOAT3 = 0x5003, 0x9003
# Offsets of the C fields in embreex's EmbreeScene / EmbreeDevice objects
# (rtcore_scene.pxd: scene_i, is_committed, device; rtcore.pxd: device), each
# checked before use: the scene's device field must be the device object it
# holds, and Embree must agree that the scene belongs to that device.
_SCENE_PTR_OFFSET, _SCENE_DEVICE_OFFSET, _DEVICE_PTR_OFFSET = 16, 32, 16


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
        "rtcGetSceneDevice": (p, [p]),
        "rtcNewGeometry": (p, [p, ctypes.c_int]),
        "rtcSetNewGeometryBuffer": (p, [p, ctypes.c_int, ctypes.c_uint, ctypes.c_int, ctypes.c_size_t, ctypes.c_size_t]),
        "rtcCommitGeometry": (None, [p]),
        "rtcAttachGeometry": (ctypes.c_uint, [p, p]),
        "rtcReleaseGeometry": (None, [p]),
        "rtcGetDeviceError": (ctypes.c_int, [p]),
        "rtcSetDeviceMemoryMonitorFunction": (None, [p, p, p]),
    }
    for name, (restype, argtypes) in signatures.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = restype, argtypes
    return lib


def c_handles(scene, device):
    """(RTCScene, RTCDevice) of embreex objects, or None if the layout is not the one expected."""
    lib = embree_lib()
    if lib is None or ctypes.c_void_p.from_address(id(scene) + _SCENE_DEVICE_OFFSET).value != id(device):
        return None
    scene_ptr = ctypes.c_void_p.from_address(id(scene) + _SCENE_PTR_OFFSET).value
    device_ptr = ctypes.c_void_p.from_address(id(device) + _DEVICE_PTR_OFFSET).value
    if not scene_ptr or not device_ptr or lib.rtcGetSceneDevice(scene_ptr) != device_ptr:
        return None
    return scene_ptr, device_ptr


def scene_pointer(scene):
    """The RTCScene inside an embreex ``EmbreeScene`` (its device found among what it holds), or None."""
    from embreex import rtcore

    for held in gc.get_referents(scene):
        if isinstance(held, rtcore.EmbreeDevice):
            handles = c_handles(scene, held)
            return None if handles is None else handles[0]
    return None


def function_pointer(name: str):
    """The address of Embree's C function ``name`` in embreex's library, or None."""
    lib = embree_lib()
    return None if lib is None else ctypes.cast(getattr(lib, name), ctypes.c_void_p).value
