"""Embree queries over arrays of rays, in packets: the nearest hit and the any-hit
test. ``Scene.intersect``/``Scene.occluded`` (tests and tools) trace meshes through them
(``WIDTH`` lanes, as the tile kernel's primary and shadow rays), and the tests compare
the widths with them.

Lane k of a packet of width N holds ray ``start + k``; a packet is traced with the
``valid`` lanes of the rays that exist. Each call takes the Embree function of its
width as an argument (see ``raycaster.embree``).
"""
from __future__ import annotations

import numpy as np

from .. import embree as E
from .jit import helper, jit, kernel, unmanaged
from .maths import lesser

#: the width of every packet of primary and shadow rays. Measured on this project's
#: 2-core AVX-512 machine, one thread, the 1M-triangle bench mesh at 1280×720 (medians
#: of 7): rtcIntersect8 on 4×2-pixel packets 118 ms, rtcIntersect4 on 2×2 120 ms,
#: rtcIntersect16 on 4×4 139 ms, rtcIntersect1 134 ms (embreex's own loop 135 ms).
WIDTH = 8


@helper
def set_ray(u, f, n, k, o0, o1, o2, d0, d1, d2, tfar):  # pragma: no cover - compiled
    """Lane k of a packet of width n: origin o, direction d (float32), t in [0, tfar],
    every mask bit (a nearest-hit query also sets the lane's HIT_GEOM_ID invalid)."""
    f[E.RAY_ORG_X * n + k] = o0
    f[E.RAY_ORG_Y * n + k] = o1
    f[E.RAY_ORG_Z * n + k] = o2
    f[E.RAY_TNEAR * n + k] = 0.0
    f[E.RAY_DIR_X * n + k] = d0
    f[E.RAY_DIR_Y * n + k] = d1
    f[E.RAY_DIR_Z * n + k] = d2
    f[E.RAY_TIME * n + k] = 0.0
    f[E.RAY_TFAR * n + k] = tfar
    u[E.RAY_MASK * n + k] = 0xFFFFFFFF
    u[E.RAY_ID * n + k] = k
    u[E.RAY_FLAGS * n + k] = 0


@helper
def _fill(u, f, n, valid, start, o, d, tfar):  # pragma: no cover - compiled
    """The packet of rays start, start + 1, ... (the lanes past the last ray invalid)."""
    per_ray = o.shape[0] > 1
    count = d.shape[0]
    for k in range(n):
        i = start + k
        if i < count:
            r = i if per_ray else 0
            set_ray(u, f, n, k, o[r, 0], o[r, 1], o[r, 2], d[i, 0], d[i, 1], d[i, 2], tfar[i])
            u[E.HIT_GEOM_ID * n + k] = E.INVALID_GEOMETRY_ID
            valid[k] = -1
        else:
            valid[k] = 0


@helper
def _read_hits(u, f, n, start, t, prim, geom, bu, bv):  # pragma: no cover - compiled
    for k in range(lesser(n, t.shape[0] - start)):
        i = start + k
        g = u[E.HIT_GEOM_ID * n + k]
        t[i] = f[E.RAY_TFAR * n + k]
        if g == E.INVALID_GEOMETRY_ID:
            prim[i] = -1
            geom[i] = -1
        else:
            prim[i] = np.int32(u[E.HIT_PRIM_ID * n + k])
            geom[i] = np.int32(g)
            bu[i] = f[E.HIT_U * n + k]
            bv[i] = f[E.HIT_V * n + k]


@kernel
def intersect_packets(fn, n, scene, packet, valid, o, d, tfar, t, prim, geom, bu, bv):  # pragma: no cover
    """Nearest hits of rays (o (1, 3) or (N, 3), d (N, 3), tfar (N,), float32) in
    packets of width n (4, 8, 16) through ``fn`` = rtcIntersect{n}, with the caller's
    aligned ``packet`` (embree.packet_buffer) and ``valid`` (n int32): t (tfar where
    nothing is hit), prim and geom (−1 at a miss), barycentrics bu, bv."""
    packet, valid, o, d, tfar, t, prim, geom, bu, bv = unmanaged((packet, valid, o, d, tfar, t, prim, geom, bu, bv))
    f = packet.view(np.float32)
    for start in range(0, d.shape[0], n):
        _fill(packet, f, n, valid, start, o, d, tfar)
        fn(valid.ctypes.data, scene, packet.ctypes.data, 0)
        _read_hits(packet, f, n, start, t, prim, geom, bu, bv)


@jit
def intersect_single(fn, scene, packet, o, d, tfar, t, prim, geom, bu, bv):  # pragma: no cover - compiled
    """As ``intersect_packets``, one ray at a time through ``fn`` = rtcIntersect1."""
    packet, o, d, tfar, t, prim, geom, bu, bv = unmanaged((packet, o, d, tfar, t, prim, geom, bu, bv))
    f = packet.view(np.float32)
    valid = np.zeros(1, np.int32)
    for start in range(d.shape[0]):
        _fill(packet, f, 1, valid, start, o, d, tfar)
        fn(scene, packet.ctypes.data, 0)
        _read_hits(packet, f, 1, start, t, prim, geom, bu, bv)


@kernel
def occluded_packets(fn, n, scene, packet, valid, o, d, tfar, blocked):  # pragma: no cover - compiled
    """Any-hit test in packets of width n through ``fn`` = rtcOccluded{n}: blocked[i]
    where something lies on ray i within [0, tfar[i]] (its tfar turns −inf)."""
    packet, valid, o, d, tfar, blocked = unmanaged((packet, valid, o, d, tfar, blocked))
    f = packet.view(np.float32)
    for start in range(0, d.shape[0], n):
        _fill(packet, f, n, valid, start, o, d, tfar)
        fn(valid.ctypes.data, scene, packet.ctypes.data, 0)
        for k in range(lesser(n, d.shape[0] - start)):
            blocked[start + k] = not f[E.RAY_TFAR * n + k] >= 0.0


@jit
def occluded_single(fn, scene, packet, o, d, tfar, blocked):  # pragma: no cover - compiled
    """As ``occluded_packets``, one ray at a time through ``fn`` = rtcOccluded1."""
    packet, o, d, tfar, blocked = unmanaged((packet, o, d, tfar, blocked))
    f = packet.view(np.float32)
    valid = np.zeros(1, np.int32)
    for start in range(d.shape[0]):
        _fill(packet, f, 1, valid, start, o, d, tfar)
        fn(scene, packet.ctypes.data, 0)
        blocked[start] = not f[E.RAY_TFAR] >= 0.0


def _prepare(o, d, tfar):
    d = np.ascontiguousarray(d, dtype=np.float32).reshape(-1, 3)
    o = np.ascontiguousarray(o, dtype=np.float32).reshape(-1, 3)
    if len(o) not in (1, len(d)):
        raise ValueError(f"{len(o)} origins for {len(d)} directions")
    tfar = np.ascontiguousarray(np.broadcast_to(np.asarray(tfar, dtype=np.float32), (len(d),)))
    return o, d, tfar


def intersect(scene, o, d, tfar, width: int = WIDTH) -> dict:
    """Nearest hits of rays in an ``embree.Scene`` (committed): ``o`` (3,) or (N, 3),
    ``d`` (N, 3), ``tfar`` (N,) or a scalar, cast to float32. A dict of tfar (float32,
    tfar where nothing is hit), primID and geomID (int32, −1 at a miss), u, v."""
    o, d, tfar = _prepare(o, d, tfar)
    n = len(d)
    t = np.empty(n, np.float32)
    prim = np.empty(n, np.int32)
    geom = np.empty(n, np.int32)
    bu = np.zeros(n, np.float32)
    bv = np.zeros(n, np.float32)
    if n:
        fn = E.intersect_function(width)
        packet, _ = E.packet_buffer(width)
        if width == 1:
            intersect_single(fn, scene.handle, packet, o, d, tfar, t, prim, geom, bu, bv)
        else:
            intersect_packets(fn, width, scene.handle, packet, E.aligned_zeros(width, np.int32),
                              o, d, tfar, t, prim, geom, bu, bv)
    return {"tfar": t, "primID": prim, "geomID": geom, "u": bu, "v": bv}


def occluded(scene, o, d, tfar, width: int = WIDTH) -> np.ndarray:
    """(N,) bool: something lies on the ray within [0, tfar] (arguments as ``intersect``)."""
    o, d, tfar = _prepare(o, d, tfar)
    blocked = np.zeros(len(d), bool)
    if len(d):
        fn = E.occluded_function(width)
        packet, _ = E.packet_buffer(width)
        if width == 1:
            occluded_single(fn, scene.handle, packet, o, d, tfar, blocked)
        else:
            occluded_packets(fn, width, scene.handle, packet, E.aligned_zeros(width, np.int32), o, d, tfar, blocked)
    return blocked
