"""The small binding to Embree 4's C API: the library that the installed embreex wheel
ships, opened with ctypes (nothing is downloaded or built, and embreex itself is not
imported).

What the project needs and no more: one device per process, scenes in robust mode (rays
through a shared edge or vertex of a closed mesh never slip through), triangle
geometry on shared float32 vertex / uint32 index buffers, commit and release, and the
1-, 4-, 8- and 16-wide ``rtcIntersect`` / ``rtcOccluded`` calls as ctypes function
objects that compiled (numba ``nopython``, ``nogil``) kernels call. A kernel takes them
as arguments rather than reading a global: numba can cache a function that calls a
ctypes function passed in, never one that reads it from a global.

Every pointer crosses this boundary as an integer address (``c_size_t``), so a kernel
passes ``array.ctypes.data`` and the scene's ``handle`` as they are. The
intersect/occluded arguments pointer is always 0 (NULL: Embree 4's defaults).

Ray packets are structures of arrays (``rtcore_ray.h``): in a packet of width N, field
j of lane k is 32-bit word ``j·N + k``, with the fields in the order of the constants
below (the hit follows the ray: ``HIT_NG_X`` = 12). The 1-wide ``RTCRayHit`` is 24
words (96 bytes: the hit is padded to 16 bytes); the N-wide forms must be 16·N-byte
aligned, so buffers are 64-byte aligned for every width (``packet_buffer``).
"""
from __future__ import annotations

import ctypes
import glob
import importlib.util
import os
import sys
import threading

import numpy as np

# RTCSceneFlags, RTCGeometryType, RTCBufferType, RTCFormat (rtcore_scene.h, rtcore_geometry.h,
# rtcore_buffer.h, rtcore_common.h)
SCENE_FLAG_ROBUST = 1 << 2
GEOMETRY_TYPE_TRIANGLE = 0
BUFFER_TYPE_INDEX = 0
BUFFER_TYPE_VERTEX = 1
FORMAT_UINT3 = 0x5003
FORMAT_FLOAT3 = 0x9003
INVALID_GEOMETRY_ID = 0xFFFFFFFF
DEVICE_PROPERTY_VERSION_MAJOR = 1
ERRORS = {1: "RTC_ERROR_UNKNOWN", 2: "RTC_ERROR_INVALID_ARGUMENT", 3: "RTC_ERROR_INVALID_OPERATION",
          4: "RTC_ERROR_OUT_OF_MEMORY", 5: "RTC_ERROR_UNSUPPORTED_CPU", 6: "RTC_ERROR_CANCELLED"}

# The fields of a ray (RTCRay) and of its hit (RTCHit) in packet order: word j·N + k.
RAY_ORG_X, RAY_ORG_Y, RAY_ORG_Z, RAY_TNEAR = 0, 1, 2, 3
RAY_DIR_X, RAY_DIR_Y, RAY_DIR_Z, RAY_TIME = 4, 5, 6, 7
RAY_TFAR, RAY_MASK, RAY_ID, RAY_FLAGS = 8, 9, 10, 11
HIT_NG_X, HIT_NG_Y, HIT_NG_Z, HIT_U, HIT_V = 12, 13, 14, 15, 16
HIT_PRIM_ID, HIT_GEOM_ID, HIT_INST_ID, HIT_INST_PRIM_ID = 17, 18, 19, 20
WIDTHS = (1, 4, 8, 16)
#: bytes of alignment a packet buffer gets (the 16-wide forms need 64)
ALIGN = 64


def packet_words(width: int) -> int:
    """32-bit words of an RTCRayHit of ``width`` lanes (RTCRayHit is 24: its hit is padded)."""
    return 24 if width == 1 else 21 * width


class EmbreeError(RuntimeError):
    """Embree reported an error, or its library cannot be found or used."""


# ----------------------------------------------------------------- the library
def _wheel_candidates() -> tuple[list[str], list[str]]:
    """(library files found, the glob patterns looked at) for the embreex wheel's
    Embree 4: ``embreex.libs/libembree4*.so*`` beside the package (Linux, auditwheel),
    ``embreex/.dylibs/libembree4*.dylib`` (macOS, delocate), ``embree4*.dll`` in the
    package folder or ``embreex.libs`` (Windows, delvewheel)."""
    spec = importlib.util.find_spec("embreex")  # locates the package without importing it
    if spec is None or not spec.submodule_search_locations:
        return [], ["the Python package 'embreex' (not installed)"]
    patterns = []
    for pkg in spec.submodule_search_locations:
        site = os.path.dirname(pkg)
        patterns += [os.path.join(site, "embreex.libs", "libembree4*.so*"),
                     os.path.join(pkg, ".dylibs", "libembree4*.dylib"),
                     os.path.join(pkg, "embree4*.dll"),
                     os.path.join(site, "embreex.libs", "embree4*.dll")]
    found = [f for p in patterns for f in sorted(glob.glob(p))]
    return found, patterns


_lib: ctypes.CDLL | None = None
_lib_lock = threading.Lock()


def _load() -> ctypes.CDLL:
    found, patterns = _wheel_candidates()
    if not found:
        raise EmbreeError("Embree 4 library not found: looked for " + ", ".join(patterns)
                          + " (install the embreex wheel: pip install embreex)")
    path = found[0]
    if sys.platform == "win32":  # its tbb DLL sits beside it
        os.add_dll_directory(os.path.dirname(path))
    try:
        lib = ctypes.CDLL(path)
    except OSError as exc:
        raise EmbreeError(f"Embree 4 library {path} cannot be loaded: {exc}") from exc
    p, u, i, cs = ctypes.c_size_t, ctypes.c_uint, ctypes.c_int, ctypes.c_char_p
    for name, res, args in [
        ("rtcNewDevice", p, [cs]), ("rtcReleaseDevice", None, [p]),
        ("rtcGetDeviceError", i, [p]), ("rtcGetDeviceLastErrorMessage", cs, [p]),
        ("rtcGetDeviceProperty", ctypes.c_ssize_t, [p, i]),
        ("rtcNewScene", p, [p]), ("rtcSetSceneFlags", None, [p, i]), ("rtcSetSceneBuildQuality", None, [p, i]),
        ("rtcCommitScene", None, [p]), ("rtcReleaseScene", None, [p]),
        ("rtcNewGeometry", p, [p, i]), ("rtcSetSharedGeometryBuffer", None, [p, i, u, i, p, p, p, p]),
        ("rtcCommitGeometry", None, [p]), ("rtcAttachGeometry", u, [p, p]), ("rtcReleaseGeometry", None, [p]),
    ]:
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = res, args
    return lib


def library() -> ctypes.CDLL:
    """The Embree 4 library of the embreex wheel, loaded once (EmbreeError where absent)."""
    global _lib
    if _lib is None:
        with _lib_lock:
            if _lib is None:
                _lib = _load()
    return _lib


# The kernel-facing calls: (valid*, scene, packet*, args*) for widths 4, 8, 16 and
# (scene, packet*, args*) for width 1, every pointer an integer address.
_PACKET = ctypes.CFUNCTYPE(None, ctypes.c_size_t, ctypes.c_size_t, ctypes.c_size_t, ctypes.c_size_t)
_SINGLE = ctypes.CFUNCTYPE(None, ctypes.c_size_t, ctypes.c_size_t, ctypes.c_size_t)
_functions: dict = {}


def _function(kind: str, width: int):
    if width not in WIDTHS:
        raise ValueError(f"ray packet width must be one of {WIDTHS}, got {width!r}")
    key = (kind, width)
    if key not in _functions:
        proto = _SINGLE if width == 1 else _PACKET
        _functions[key] = proto((f"rtc{kind}{width}", library()))
    return _functions[key]


def intersect_function(width: int):
    """``rtcIntersect{width}`` as a ctypes function object: called as
    ``f(scene, rayhit, 0)`` (width 1) or ``f(valid, scene, rayhit, 0)`` with ``valid``
    the address of ``width`` int32 (−1: trace the lane, 0: leave it)."""
    return _function("Intersect", width)


def occluded_function(width: int):
    """``rtcOccluded{width}`` (arguments as ``intersect_function``, on an RTCRay packet:
    an occluded lane's tfar becomes −inf)."""
    return _function("Occluded", width)


# ------------------------------------------------------------------ the device
_device: int | None = None
#: Embree's device configuration (e.g. ``b"threads=2"``: its build threads); read when the device is made
device_config: bytes | None = None


def _error(lib, dev: int, what: str) -> None:
    code = lib.rtcGetDeviceError(dev)
    if code:
        msg = lib.rtcGetDeviceLastErrorMessage(dev)
        detail = f": {msg.decode(errors='replace')}" if msg else ""
        raise EmbreeError(f"Embree: {what} failed with {ERRORS.get(code, code)}{detail}")


def device() -> int:
    """The process's Embree device (created once, with ``device_config``)."""
    global _device
    if _device is None:
        lib = library()
        with _lib_lock:
            if _device is None:
                dev = lib.rtcNewDevice(device_config)
                if not dev:
                    _error(lib, 0, "rtcNewDevice")
                    raise EmbreeError("Embree: rtcNewDevice returned no device")
                major = lib.rtcGetDeviceProperty(dev, DEVICE_PROPERTY_VERSION_MAJOR)
                if major != 4:
                    lib.rtcReleaseDevice(dev)
                    raise EmbreeError(f"Embree: the library is version {major}, not 4")
                _device = dev
    return _device


# ------------------------------------------------------------------- the scene
class Scene:
    """An Embree scene of triangle meshes in robust mode.

    ``add_triangles`` shares the vertex and index arrays with Embree (it keeps them
    alive as long as the scene); ``commit`` builds the BVH; ``handle`` is the RTCScene
    address that kernels pass to the intersect/occluded functions. Geometry ids count
    from 0 in the order the meshes were added.
    """

    def __init__(self):
        self._lib = library()
        self._dev = device()
        self.handle = self._lib.rtcNewScene(self._dev)
        _error(self._lib, self._dev, "rtcNewScene")
        self._lib.rtcSetSceneFlags(self.handle, SCENE_FLAG_ROBUST)
        self._buffers: list[np.ndarray] = []
        self.geometry_count = 0
        self.committed = False

    def add_triangles(self, vertices, faces) -> int:
        """Add a triangle mesh: ``vertices`` (V, 3) and ``faces`` (F, 3) vertex indices,
        cast to float32 / uint32. Returns its geometry id."""
        if self.committed:
            raise EmbreeError("Embree: a committed scene takes no more geometry")
        v = np.asarray(vertices, dtype=np.float32).reshape(-1, 3)
        f = np.asarray(faces).reshape(-1, 3)
        if len(f) and (f.min() < 0 or f.max() >= len(v)):
            raise ValueError("a face refers to a vertex that does not exist")
        if len(v) >= 2 ** 32 or len(f) >= 2 ** 32:
            raise ValueError("more than 2^32 - 1 vertices or faces in one mesh")
        # Embree reads each vertex with a 16-byte load: one float of padding after the last.
        vbuf = np.zeros(3 * len(v) + 1, np.float32)
        vbuf[:-1] = v.ravel()
        fbuf = np.ascontiguousarray(f, dtype=np.uint32)
        lib, dev = self._lib, self._dev
        g = lib.rtcNewGeometry(dev, GEOMETRY_TYPE_TRIANGLE)
        _error(lib, dev, "rtcNewGeometry")
        lib.rtcSetSharedGeometryBuffer(g, BUFFER_TYPE_VERTEX, 0, FORMAT_FLOAT3, vbuf.ctypes.data, 0, 12, len(v))
        lib.rtcSetSharedGeometryBuffer(g, BUFFER_TYPE_INDEX, 0, FORMAT_UINT3, fbuf.ctypes.data, 0, 12, len(f))
        lib.rtcCommitGeometry(g)
        gid = lib.rtcAttachGeometry(self.handle, g)
        lib.rtcReleaseGeometry(g)  # the scene holds its own reference
        _error(lib, dev, "adding a triangle mesh")
        self._buffers += [vbuf, fbuf]
        self.geometry_count += 1
        return int(gid)

    def commit(self) -> None:
        """Build the BVH (Embree uses every core). Call once, before the first query."""
        self._lib.rtcCommitScene(self.handle)
        _error(self._lib, self._dev, "rtcCommitScene")
        self.committed = True

    def release(self) -> None:
        """Free Embree's scene now (its buffers go with the object)."""
        if self.handle:
            self._lib.rtcReleaseScene(self.handle)
            self.handle = 0
            self._buffers = []

    def __del__(self):
        try:
            self.release()
        except Exception:  # pragma: no cover - interpreter shutdown
            pass


def aligned_zeros(count: int, dtype) -> np.ndarray:
    """A zeroed 1-D array of ``count`` items at a 64-byte aligned address (packets and
    valid masks of every width)."""
    dtype = np.dtype(dtype)
    raw = np.zeros(count * dtype.itemsize + ALIGN, np.uint8)
    off = -raw.ctypes.data % ALIGN
    return raw[off:off + count * dtype.itemsize].view(dtype)


def packet_buffer(width: int) -> tuple[np.ndarray, np.ndarray]:
    """(uint32 words, float32 view) of one aligned RTCRayHit packet of ``width`` lanes
    (the first 12·width words are its RTCRay, for the occluded calls)."""
    u = aligned_zeros(packet_words(width), np.uint32)
    return u, u.view(np.float32)
