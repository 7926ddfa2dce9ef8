"""One kernel call per tile for every scene: ray generation, the nearest hit — the
analytic shapes through the compiled walk of their acceleration structure
(``kernels.walk``), the meshes through Embree in packets of 8 (``rtcIntersect8``: the
fastest width measured, see ``rays.WIDTH``), the nearer of both — the hit surface,
every display mode, and in shaded mode the scene format's Phong over every kind of
light with shadow rays (through the walk, then Embree's ``rtcOccluded8`` in packets of
8 for the rays no shape blocked), the clamp, sRGB and 8 bits. The GIL is released for
the whole call; Python only allocates the framebuffers and hands out tiles.

The image follows the scene format's rules, operation by operation in float64 where
they say so:

* rays as ``Camera.directions`` makes them, relative to the scene centre; float32 to
  Embree;
* the analytic shapes' t in float64 (``kernels.shapes``, the numpy shapes' formulas);
  a mesh's t the float64 of Embree's float32 distance; Embree's far bound is the
  shapes' nearest t rounded up to float32, so that a mesh hit at the same distance is
  still reported, and at equal t the lower primitive id wins;
* a shape's normal at p = eye + t·d; a mesh's shading normal interpolated in float32
  and normalised in float64 (the face normal where that is 0 or smoothing is off);
  either turned to face the viewer;
* shadow rays from the hit point offset along the geometric normal by ``SHAPE_OFFSET``
  (a shape's float64 hit) or ``MESH_OFFSET`` (Embree's float32 hit) times the
  magnitudes involved; a convex shape does not shadow its own lit side; powers by
  ``maths.raise_to``.

Where meshes share a triangle (the same float32 vertices), the face hit is replaced by
its first copy, so the lowest mesh id wins as the scene format says for equal t (the
``first_copy`` table of ``EmbreeMeshes``).

Every primary ray goes through the same code: ``render`` hands the kernel rectangles,
which it traces in 4×2-pixel packets; the progressive passes hand it strided lattices
of pixels (every s-th column of every s-th row, say), traced in packets of 4×2 lattice
points; ``TileView.trace`` (anti-aliasing samples, picks) gives image positions, traced
8 consecutive samples to a packet. A ray's answer does not depend on the other rays of
its packet (Embree's, tests/test_embree.py; the walk is per ray), so all give the same
pixels.

Compiled lazily, in variants by what a scene needs, and only those (each variant costs
seconds to compile): a scene without meshes passes no Embree function, one without
shapes no structure (the structure's kind picks the walk), and a scene of meshes whose
view casts no shadow ray no occluded function, so numba drops that code (a headlight
scene never compiles the shadow rays). The mode, the lights and whether shadows are on
are read at run time.
"""
from __future__ import annotations

import math
import threading

import numpy as np

from .. import embree as E
from ..samples import Samples
from ..shading import MESH_OFFSET, SHAPE_OFFSET, srgb_encode, to_u8
from . import colour, walk
from .camera import EYE, TX, camera_constants, column_coordinate, column_table, direction, row_coordinate
from .jit import helper, kernel, prefetch, unmanaged
from .maths import raise_to
from .rays import WIDTH, set_ray
from .shapes import normal as shape_normal

MODE_CODES = {"shaded": 0, "flat": 1, "normals": 2, "ids": 3, "depth": 4}
LIGHT_CODES = {"directional": 0, "point": 1, "spot": 2}  # an area light is a point light

#: the largest float32 far bound (Embree's rays are float32): 3e38
F32_MAX = np.float32(3.0e38)
#: the far bound of a primary ray that no shape has shortened: nextafter(3e38) in float32
TFAR = np.nextafter(F32_MAX, np.float32(np.inf))
#: the far bound of a shadow ray, clamped to float32 (3e38 in float64)
SHADOW_TFAR_MAX = float(F32_MAX)
#: the pixels of a packet of primary rays in a rectangle: BLOCK_W × BLOCK_H = WIDTH
BLOCK_W, BLOCK_H = 4, WIDTH // 4
_INVALID = E.INVALID_GEOMETRY_ID
_NO_SAMPLES = np.empty(0, np.float64)  # the x, y of lattices
_NO_LATTICES = np.empty((0, 8), np.int64)  # the lattices of samples
_PW = WIDTH
INF = np.inf


# ------------------------------------------------------------------ the kernel
# rows of ``lanes``: direction, shading normal, hit point, colour, shadow-ray offset,
# for the light at hand L, N·L and its scale, and the geometric normal of a shape hit
_D, _N, _P, _C, _OFF, _L, _NL, _SC, _G = 0, 3, 6, 9, 12, 13, 16, 17, 18
_ROWS = 21
#: the workspace's count of shadow rays (see ``workspace``)
_COUNTS = 13


def workspace():
    """The buffers of one kernel call, reused for every packet: the primary and shadow
    packets with their valid masks (aligned for Embree), the lanes' float64 values
    (``lanes``, rows above), material, hit and lit flags, image positions, output rows,
    the face hit (−1 for a shape), the primitive id hit, and the nearest shape's t and
    table row; last, the two packets seen as float32 (made here: numba's ``view`` costs
    a fifth of a second of compiling). Allocated by the caller, which keeps them alive
    for the call."""
    ray = E.packet_buffer(_PW)[0]
    shadow = E.aligned_zeros(12 * _PW, np.uint32)
    return (ray, E.aligned_zeros(_PW, np.int32),          # RTCRayHit8, valid
            shadow, E.aligned_zeros(_PW, np.int32),  # RTCRay8, valid
            np.empty((_ROWS, _PW)), np.empty(_PW, np.int64), np.zeros(_PW, np.bool_), np.zeros(_PW, np.bool_),
            np.empty(_PW), np.empty(_PW), np.empty(_PW, np.int64), np.empty(_PW, np.int64),
            np.empty(_PW, np.int64), np.zeros(1, np.int64),
            np.empty((3, _PW)), np.empty((3, _PW)), np.empty(_PW), np.full(_PW, walk.OFF, np.int64),  # walk lanes in
            np.empty(_PW), np.empty(_PW, np.int64), np.zeros(_PW, np.bool_),                          # and out
            ray.view(np.float32), shadow.view(np.float32))


@helper
def _face_of_hit(geom, prim, face_offset, first_copy):  # pragma: no cover - compiled
    """(global face, geometry) of a hit: its first copy where meshes share the triangle."""
    f = face_offset[geom] + prim
    if first_copy.shape[0]:
        first = first_copy[f]
        if first != f:
            f = first
            # its mesh: the last g with face_offset[g] <= f, by bisection (numpy's
            # searchsorted would compile four more functions)
            geom = np.int64(0)
            hi = np.int64(face_offset.shape[0])
            while hi - geom > 1:
                mid = (geom + hi) // 2
                if face_offset[mid] <= f:
                    geom = mid
                else:
                    hi = mid
    return f, geom


@helper
def _next_up(t):  # pragma: no cover - compiled
    """Embree's far bound for a ray whose nearest shape lies at t: t clamped to F32_MAX,
    rounded to float32, then the next float32 up (a mesh hit at exactly t still counts)."""
    return np.nextafter(np.float32(min(t, SHADOW_TFAR_MAX)), np.float32(INF))


@helper
def _surface(k, f, bu, bv, smooth, corner, face, lanes):  # pragma: no cover - compiled
    """A mesh hit's shading normal at lane k: the corner normals interpolated in float32,
    normalised in float64 (the face normal where that is 0, or where ``smooth`` is off)."""
    one = np.float32(1.0)
    ln = s0 = s1 = s2 = 0.0
    if smooth:
        w = one - bu - bv
        s0 = np.float64(corner[f, 0] * w + corner[f, 3] * bu + corner[f, 6] * bv)
        s1 = np.float64(corner[f, 1] * w + corner[f, 4] * bu + corner[f, 7] * bv)
        s2 = np.float64(corner[f, 2] * w + corner[f, 5] * bu + corner[f, 8] * bv)
        ln = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    if ln > 0:
        n0 = s0 / ln
        n1 = s1 / ln
        n2 = s2 / ln
    else:  # read only here: one cache miss less per hit (meshes of ~a triangle a pixel)
        n0 = np.float64(face[f, 0])
        n1 = np.float64(face[f, 1])
        n2 = np.float64(face[f, 2])
    lanes[_N, k] = n0
    lanes[_N + 1, k] = n1
    lanes[_N + 2, k] = n2


@helper
def _face_viewer(k, lanes):  # pragma: no cover - compiled
    """Turn lane k's shading normal to face the viewer (N·V <= 0, V the ray)."""
    if lanes[_N, k] * lanes[_D, k] + lanes[_N + 1, k] * lanes[_D + 1, k] + lanes[_N + 2, k] * lanes[_D + 2, k] > 0:
        for c in range(3):
            lanes[_N + c, k] = lanes[_N + c, k] * -1.0


@kernel
def trace(isect, occl, scene, pwalk, sx, sy, lats, cam, a_tab, eye32, mesh, mat, lights, opts, out, ws):
    # pragma: no cover - compiled
    """The one entry of the kernel: trace and colour samples, WIDTH to a packet. With
    samples (``sx`` not empty), the image positions sx[i], sy[i] into row i of the
    outputs, WIDTH consecutive samples to a packet; else the lattices ``lats``, rows
    (x0, y0, dx, dy, nx, ny, dst0, stride), one after another: the pixels (x0 + i·dx,
    y0 + j·dy) for i < nx, j < ny, pixel (i, j) into row dst0 + j·stride + i of the
    outputs, in packets of BLOCK_W × BLOCK_H lattice points (a rectangle of a W-pixel-wide
    image into row-major framebuffers is the lattice (x0, y0, 1, 1, w, h, y0·W + x0, W)).
    ``ws`` from ``workspace()``.

    ``isect``/``occl``: Embree's functions (None: no meshes, no shadow rays to them);
    ``pwalk``: (structure, shape table, walk workspace) for primary and shadow rays
    (None: no shapes). Passed even where no shadow ray is cast (the lights' ``casts``
    say so at run time): one compiled variant for every view of a scene's shapes.

    One entry for the three uses (one-shot images, progressive passes, samples), so that
    a scene compiles the kernel once; the packet's code is this function's body, not a
    function called per packet (a call would copy its dozens of array arguments each
    time, 6 % of a frame by perf) nor one inlined by numba (whose copy of a function's
    code cost seconds of the first render's compiling), and there is no wrapper either
    (LLVM optimises every function again in each caller that links it)."""
    # the walkers stripped under other names: numba drops the code of ``pwalk is not None``
    # at compile time only while pwalk is the argument itself, never assigned
    pwk, sx, sy, lats, cam, a_tab, eye32, mesh, mat, lights, opts, out, ws = unmanaged(
        (pwalk, sx, sy, lats, cam, a_tab, eye32, mesh, mat, lights, opts, out, ws))
    mesh_ids, face_offset, first_copy, corner, face, prim_material = mesh
    mode, smooth, off_min, eye_max, bg, miss_rgb, thresholds, guess = opts
    t_out, ids_out, n_out, value_out, rgb_out = out
    base, kd, ks, shiny, spec = mat
    kind, col, pos, ldir, atten, cos_cut, dropoff, casts = lights
    (ray, valid, shadow, svalid, lanes, mats, hit, live, px, py, dst, faces, pids, counts,
     wo, wd, wtmax, wskip, wt, wk, wblk, rf, sf) = ws
    ru = ray
    su = shadow
    eye = (cam[EYE], cam[EYE + 1], cam[EYE + 2])
    count = sx.shape[0]
    z = np.int64(0)
    for r in range(1 if count else lats.shape[0]):  # the samples, or each lattice
        if count:
            rx0 = ry0 = rdx = rdy = rw = rh = rdst = rstride = z
        else:
            rx0, ry0, rdx, rdy, rw, rh, rdst, rstride = (lats[r, 0], lats[r, 1], lats[r, 2], lats[r, 3],
                                                         lats[r, 4], lats[r, 5], lats[r, 6], lats[r, 7])
        nbx = (rw + BLOCK_W - 1) // BLOCK_W
        packets = (count + _PW - 1) // _PW if count else nbx * ((rh + BLOCK_H - 1) // BLOCK_H)
        for q in range(packets):
            if count:
                start = q * _PW
                n = min(_PW, count - start)
                for k in range(n):
                    px[k] = sx[start + k]
                    py[k] = sy[start + k]
                    dst[k] = start + k
            else:
                bx = (q % nbx) * BLOCK_W
                by = (q // nbx) * BLOCK_H
                bw = min(BLOCK_W, rw - bx)  # a block cut by the lattice's edge has fewer lanes
                bh = min(BLOCK_H, rh - by)
                n = bw * bh
                k = 0
                for j in range(by, by + bh):
                    for i in range(bx, bx + bw):
                        px[k] = (rx0 + i * rdx) + 0.5
                        py[k] = (ry0 + j * rdy) + 0.5
                        dst[k] = rdst + j * rstride + i
                        k += 1
            for k in range(_PW):
                hit[k] = False
                if k < n:
                    d0, d1, d2 = direction(column_coordinate(px[k], cam, a_tab), row_coordinate(py[k], cam), cam)
                    lanes[_D, k] = d0
                    lanes[_D + 1, k] = d1
                    lanes[_D + 2, k] = d2
                    wt[k] = INF
                    wk[k] = -1
                    if pwalk is not None:
                        for c in range(3):
                            wo[c, k] = eye[c]
                            wd[c, k] = lanes[_D + c, k]
                        wtmax[k] = INF
                        wskip[k] = walk.NEAREST
            if pwalk is not None:
                walk.walk_lanes(pwk[0], pwk[1], pwk[2], wo, wd, wtmax, wskip, np.int64(n), wt, wk, wblk)
                for k in range(n):
                    wskip[k] = walk.OFF  # the shadow rays' walks set their own lanes
            if isect is not None:
                for k in range(_PW):
                    if k < n:
                        ts = wt[k]
                        set_ray(ru, rf, _PW, k, eye32[0], eye32[1], eye32[2], np.float32(lanes[_D, k]),
                                np.float32(lanes[_D + 1, k]), np.float32(lanes[_D + 2, k]),
                                TFAR if ts == INF else _next_up(ts))
                        ru[E.HIT_GEOM_ID * _PW + k] = _INVALID
                        valid[k] = -1
                    else:
                        valid[k] = 0
                isect(valid.ctypes.data, scene, ray.ctypes.data, 0)
                if smooth:  # the hits' corner normals (36 bytes, up to two cache lines each) requested at once
                    for k in range(n):
                        g = ru[E.HIT_GEOM_ID * _PW + k]
                        if g != _INVALID:
                            f = face_offset[g] + ru[E.HIT_PRIM_ID * _PW + k]
                            prefetch(corner, f, 0)
                            prefetch(corner, f, 8)

            for k in range(n):
                i = dst[k]
                t = wt[k]
                sk = wk[k]
                pid = np.int64(-1)
                if pwalk is not None:
                    if sk >= 0:
                        pid = np.int64(pwk[1].ids[sk])
                f = np.int64(-1)
                if isect is not None:
                    g = ru[E.HIT_GEOM_ID * _PW + k]
                    if g != _INVALID:
                        fm, geom = _face_of_hit(np.int64(g), np.int64(ru[E.HIT_PRIM_ID * _PW + k]), face_offset,
                                                first_copy)
                        mid = np.int64(mesh_ids[geom])
                        tm = np.float64(rf[E.RAY_TFAR * _PW + k])
                        if tm < t or (tm == t and mid < pid):
                            t = tm
                            pid = mid
                            f = fm
                if pid < 0:
                    t_out[i] = INF
                    ids_out[i] = -1
                    for c in range(3):
                        n_out[i, c] = 0.0
                        if mode <= 2:
                            value_out[i, c] = bg[c]
                        if mode <= 3:
                            rgb_out[i, c] = miss_rgb[c]
                    continue
                t_out[i] = t
                ids_out[i] = pid
                po = 0.0
                for c in range(3):
                    p = cam[EYE + c] + t * lanes[_D + c, k]
                    lanes[_P + c, k] = p
                    po = max(po, abs(p))
                if f >= 0:
                    _surface(k, f, rf[E.HIT_U * _PW + k], rf[E.HIT_V * _PW + k], smooth, corner, face, lanes)
                    scale = MESH_OFFSET
                else:
                    scale = SHAPE_OFFSET
                    if pwalk is not None:
                        nk = shape_normal(pwk[1], sk, (lanes[_P, k], lanes[_P + 1, k], lanes[_P + 2, k]))
                        for c in range(3):
                            lanes[_N + c, k] = nk[c]
                            lanes[_G + c, k] = nk[c]
                _face_viewer(k, lanes)
                n_out[i, 0] = np.float32(lanes[_N, k])
                n_out[i, 1] = np.float32(lanes[_N + 1, k])
                n_out[i, 2] = np.float32(lanes[_N + 2, k])
                if mode == 3:
                    h = ((pid + 1) * 0x9E3779B1) & 0xFFFFFF
                    rgb_out[i, 0] = np.uint8((h >> 16) & 0xFF)
                    rgb_out[i, 1] = np.uint8((h >> 8) & 0xFF)
                    rgb_out[i, 2] = np.uint8(h & 0xFF)
                elif mode == 2:
                    for c in range(3):
                        v = 0.5 * (lanes[_N + c, k] + 1.0)
                        value_out[i, c] = np.float32(v)
                        rgb_out[i, c] = colour.u8(v)
                elif mode == 1:
                    m = prim_material[pid]
                    for c in range(3):
                        value_out[i, c] = np.float32(kd[m, c])
                        rgb_out[i, c] = colour.u8(kd[m, c])
                elif mode == 0:
                    m = prim_material[pid]
                    mats[k] = m
                    faces[k] = f
                    pids[k] = pid
                    hit[k] = True
                    for c in range(3):
                        lanes[_C + c, k] = base[m, c]
                    off = scale * (po + eye_max + t)
                    lanes[_OFF, k] = max(off, off_min)
            if mode == 0:
                # Phong, light by light in its order, into the colour rows of ``lanes`` (which
                # start at e + ka·ambient); the code of the lights is written here, not called
                # (a call per packet passed dozens of arrays) nor inlined by numba (whose
                # copy of the code cost 2 s of the first render's compiling)
                for j in range(kind.shape[0]):
                    for k in range(_PW):
                        live[k] = hit[k]
                    nshadow = 0
                    lk = kind[j]
                    for k in range(_PW):
                        svalid[k] = 0
                        if not live[k]:
                            continue
                        if lk == 0:
                            L0 = -ldir[j, 0]
                            L1 = -ldir[j, 1]
                            L2 = -ldir[j, 2]
                            dist = INF
                            scale = 1.0
                        else:
                            v0 = pos[j, 0] - lanes[_P, k]
                            v1 = pos[j, 1] - lanes[_P + 1, k]
                            v2 = pos[j, 2] - lanes[_P + 2, k]
                            dist = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
                            L0 = v0 / dist
                            L1 = v1 / dist
                            L2 = v2 / dist
                            att = atten[j, 0] + atten[j, 1] * dist + atten[j, 2] * dist * dist
                            scale = 1.0 / att if att != 0 else 1.0
                            if lk == 2:
                                cosa = -(L0 * ldir[j, 0] + L1 * ldir[j, 1] + L2 * ldir[j, 2])
                                spot = 0.0
                                if cosa >= cos_cut[j]:
                                    spot = raise_to(min(max(cosa, 0.0), 1.0), dropoff[j])
                                scale = scale * spot
                        nl = lanes[_N, k] * L0 + lanes[_N + 1, k] * L1 + lanes[_N + 2, k] * L2
                        if not nl > 0:
                            live[k] = False
                            continue
                        if lk != 0 and not (scale > 0 and dist > 0):
                            live[k] = False
                            continue
                        lanes[_L, k] = L0
                        lanes[_L + 1, k] = L1
                        lanes[_L + 2, k] = L2
                        lanes[_NL, k] = nl
                        lanes[_SC, k] = scale
                        if (occl is not None or pwalk is not None) and casts[j]:
                            f = faces[k]  # the geometric normal: the face's, or the shape's
                            if f >= 0:
                                g0 = np.float64(face[f, 0])
                                g1 = np.float64(face[f, 1])
                                g2 = np.float64(face[f, 2])
                            else:
                                g0 = lanes[_G, k]
                                g1 = lanes[_G + 1, k]
                                g2 = lanes[_G + 2, k]
                            s = g0 * L0 + g1 * L1 + g2 * L2
                            side = -1.0 if s < 0 else (1.0 if s >= 0 else np.nan)  # np.sign, with 0 -> 1
                            so = lanes[_OFF, k] * side
                            counts[0] += 1
                            wo[0, k] = lanes[_P, k] + so * g0
                            wo[1, k] = lanes[_P + 1, k] + so * g1
                            wo[2, k] = lanes[_P + 2, k] + so * g2
                            wd[0, k] = L0
                            wd[1, k] = L1
                            wd[2, k] = L2
                            wtmax[k] = dist
                            # a convex shape cannot shadow its outer side; seen from inside (the light
                            # behind the outward normal) its far wall may hide the light
                            wskip[k] = pids[k] if side > 0 else np.int64(-1)
                    if pwalk is not None:
                        walk.walk_lanes(pwk[0], pwk[1], pwk[2], wo, wd, wtmax, wskip, np.int64(_PW), wt, wk, wblk)
                    for k in range(_PW):
                        if wskip[k] == walk.OFF:
                            continue
                        wskip[k] = walk.OFF
                        if pwalk is not None:
                            if wblk[k]:
                                live[k] = False
                                continue
                        if occl is not None:
                            set_ray(su, sf, _PW, k, np.float32(wo[0, k]), np.float32(wo[1, k]), np.float32(wo[2, k]),
                                    np.float32(wd[0, k]), np.float32(wd[1, k]), np.float32(wd[2, k]),
                                    np.float32(min(wtmax[k], SHADOW_TFAR_MAX)))
                            svalid[k] = -1
                            nshadow += 1
                    if occl is not None:
                        if nshadow:
                            occl(svalid.ctypes.data, scene, shadow.ctypes.data, 0)
                            for k in range(_PW):
                                if svalid[k] and not sf[E.RAY_TFAR * _PW + k] >= 0.0:  # −inf: occluded
                                    live[k] = False
                    for k in range(_PW):
                        if not live[k]:
                            continue
                        m = mats[k]
                        nl = lanes[_NL, k]
                        e0 = kd[m, 0] * nl
                        e1 = kd[m, 1] * nl
                        e2 = kd[m, 2] * nl
                        if spec[m]:
                            # R = 2(N·L)N − L, V = −d
                            q0 = 2.0 * nl * lanes[_N, k] - lanes[_L, k]
                            q1 = 2.0 * nl * lanes[_N + 1, k] - lanes[_L + 1, k]
                            q2 = 2.0 * nl * lanes[_N + 2, k] - lanes[_L + 2, k]
                            vr = max(-lanes[_D, k] * q0 + -lanes[_D + 1, k] * q1 + -lanes[_D + 2, k] * q2, 0.0)
                            pw = raise_to(vr, shiny[m])
                            e0 = e0 + ks[m, 0] * pw
                            e1 = e1 + ks[m, 1] * pw
                            e2 = e2 + ks[m, 2] * pw
                        if kind[j] == 0:
                            lanes[_C, k] = lanes[_C, k] + col[j, 0] * e0
                            lanes[_C + 1, k] = lanes[_C + 1, k] + col[j, 1] * e1
                            lanes[_C + 2, k] = lanes[_C + 2, k] + col[j, 2] * e2
                        else:
                            sc = lanes[_SC, k]
                            lanes[_C, k] = lanes[_C, k] + (col[j, 0] * sc) * e0
                            lanes[_C + 1, k] = lanes[_C + 1, k] + (col[j, 1] * sc) * e1
                            lanes[_C + 2, k] = lanes[_C + 2, k] + (col[j, 2] * sc) * e2
                for k in range(n):
                    if hit[k]:
                        i = dst[k]
                        for c in range(3):
                            v = lanes[_C + c, k]
                            value_out[i, c] = np.float32(v)
                            rgb_out[i, c] = colour.srgb_u8(v, thresholds, guess)




# ------------------------------------------------------------------- the view
_EMPTY_F32 = np.empty((0, 3), np.float32)
_EMPTY_U8 = np.empty((0, 3), np.uint8)
#: rectangles of the one-shot render: >= 4,096 rays each for two threads to scale
RECT = 128
#: the least samples a thread's buffers of ``TileView.trace_lattices`` hold
MIN_BUFFER = 8192


def _mesh_tables(scene, emb):
    """What the kernel reads of the meshes (empty tables without meshes)."""
    material = np.ascontiguousarray(scene.prim_material, dtype=np.int64)
    if emb is None:
        return (np.empty(0, np.int32), np.zeros(1, np.int64), np.empty(0, np.int64), np.empty((0, 9), np.float32),
                np.empty((0, 3), np.float32), material)
    return (np.ascontiguousarray(scene.mesh_ids, dtype=np.int32),
            np.ascontiguousarray(emb.face_offset, dtype=np.int64),
            np.empty(0, np.int64) if emb.first_copy is None else emb.first_copy,
            emb.corner_normals, emb.face_normals, material)


def light_tables(view):
    """(tables, casts any shadow ray) of the view's lights for the kernel: no light where
    the mode has no lighting, and none that is black (Phong skips black lights). Tables
    of no light rather than None: one compiled variant for every mode."""
    lights = [lt for lt in view.lights if np.any(lt.color > 0)] if MODE_CODES[view.mode] == 0 else []
    vec = lambda name: np.array([np.zeros(3) if getattr(lt, name) is None else getattr(lt, name)  # noqa: E731
                                 for lt in lights], dtype=np.float64).reshape(-1, 3)
    casts = np.array([bool(lt.casts) and view.shadows for lt in lights], dtype=np.bool_)
    tables = (np.array([LIGHT_CODES[lt.kind] for lt in lights], dtype=np.int64),
              vec("color"), vec("position"), vec("direction"),
              np.array([lt.attenuation for lt in lights], dtype=np.float64).reshape(-1, 3),
              np.array([lt.cos_cut for lt in lights], dtype=np.float64),
              np.array([lt.dropoff for lt in lights], dtype=np.float64), casts)
    return tables, bool(casts.any())


class TileView:
    """What the kernel needs of a ``View``: the camera constants, the mesh, material and
    light tables, the Embree functions and the shapes' structure, and the calls that
    trace samples, lattices and whole images with them."""

    def __init__(self, view):
        scene = view.scene
        self.view = view
        self._local = threading.local()
        self.emb = emb = scene.embree  # None without meshes
        W, H = view.width, view.height
        self.cam = camera_constants(view.camera, W, H, view.eye)
        self.a_tab = column_table(W, self.cam[TX])
        self.eye32 = np.asarray(view.eye, dtype=np.float32)
        self.mode = MODE_CODES[view.mode]
        self.mesh = _mesh_tables(scene, emb)
        mat = np.arange(len(scene.materials))
        self.mat = (scene.mat_e[mat] + scene.mat_ka[mat] * scene.ambient,
                    np.ascontiguousarray(scene.mat_kd, dtype=np.float64),
                    np.ascontiguousarray(scene.mat_ks, dtype=np.float64),
                    np.ascontiguousarray(scene.mat_n, dtype=np.float64),
                    np.any(scene.mat_ks > 0, axis=1))
        self.lights, shadow_rays = light_tables(view)
        self.structure = self.table = None
        if scene.shapes:
            self.structure, self.table = scene.compiled_walk(view.accel)
        self.isect = E.intersect_function(WIDTH) if emb is not None else None
        self.occl = E.occluded_function(WIDTH) if emb is not None and shadow_rays else None
        bg = scene.background
        miss = to_u8(srgb_encode(np.clip(bg, 0.0, 1.0)) if view.mode == "shaded" else bg)
        self.opts = (self.mode, bool(view.smooth), float(scene.radius * 2.0 ** -40), float(np.max(np.abs(view.eye))),
                     np.asarray(bg, dtype=np.float64), miss, colour.SRGB_THRESHOLDS, colour.SRGB_GUESS)

    def _outputs(self, n):
        return (np.empty(n, np.float64), np.empty(n, np.int32), np.empty((n, 3), np.float32),
                np.empty((n, 3), np.float32) if self.mode <= 2 else None,
                np.empty((n, 3), np.uint8) if self.mode <= 3 else None)

    def _handle(self):
        return 0 if self.emb is None else self.emb.handle  # the BVH is built on first use

    def _walker(self, stack):
        """The walker argument (structure, table, the traversal stack ``stack``), None
        without shapes: one for primary and shadow rays (passed once: the kernel's
        Python entry converts each argument's two dozen arrays)."""
        if self.structure is None:
            return None
        return self.structure, self.table, stack

    def _buffers(self):
        """Fresh kernel workspace and walk stack (for one call on one thread)."""
        return workspace(), (None if self.structure is None else walk.workspace(self.structure))

    def _thread_buffers(self):
        """This thread's kernel workspace and walk stack (calls on one thread follow one
        another)."""
        found = getattr(self._local, "ws", None)
        if found is None:
            found = self._local.ws = self._buffers()
        return found

    def _args(self):
        return self.cam, self.a_tab, self.eye32, self.mesh, self.mat, self.lights, self.opts

    @staticmethod
    def _out(t, ids, normals, value, rgb):
        return (t, ids, normals, _EMPTY_F32 if value is None else value, _EMPTY_U8 if rgb is None else rgb)

    def trace(self, x: np.ndarray, y: np.ndarray) -> Samples:
        """Samples at image positions x, y (contiguous float64, pixel units): see
        ``View.trace``."""
        out = self._outputs(len(x))
        if len(x):
            ws, stack = self._buffers()
            trace(self.isect, self.occl, self._handle(), self._walker(stack), x, y, _NO_LATTICES, *self._args(),
                  self._out(*out), ws)
            return Samples(*out, shadow_rays=int(ws[_COUNTS][0]))
        return Samples(*out)

    def trace_lattices(self, lats: np.ndarray) -> Samples:
        """The samples of the lattices ``lats`` ((R, 6) int64 rows (x0, y0, dx, dy, nx,
        ny): the pixel centres (x0 + i·dx + ½, y0 + j·dy + ½), i < nx, j < ny), one after
        another, each row-major: the samples ``View.trace`` gives for those positions in
        that order, traced in packets of 4×2 lattice points.

        The arrays are this thread's buffers, reused by its next call (a progressive
        pass's task copies them into its framebuffers first): fresh ones per call cost
        page faults, and these stay in the cache for that copy."""
        counts = lats[:, 4] * lats[:, 5]
        rows = np.empty((len(lats), 8), np.int64)
        rows[:, :6] = lats
        rows[:, 6] = np.cumsum(counts) - counts  # dst0: where each lattice's samples start
        rows[:, 7] = lats[:, 4]                  # stride: a lattice row of samples
        n = int(counts.sum())
        local = self._local
        if getattr(local, "out", None) is None or len(local.out[0]) < n:
            local.out = self._outputs(max(n, MIN_BUFFER))
        out = tuple(None if a is None else a[:n] for a in local.out)
        if n:
            ws, stack = self._thread_buffers()
            trace(self.isect, self.occl, self._handle(), self._walker(stack), _NO_SAMPLES, _NO_SAMPLES, rows,
                  *self._args(),
                  self._out(*out), ws)
        return Samples(*out)

    def render_into(self, executor, t, ids, normals, value, rgb) -> None:
        """The whole image into (H, W, ...) framebuffers (``value``, ``rgb`` None where the
        mode has none), rectangles of RECT×RECT pixels on ``executor``'s threads."""
        W, H = self.view.width, self.view.height
        out = self._out(t.reshape(-1), ids.reshape(-1), normals.reshape(-1, 3),
                        None if value is None else value.reshape(-1, 3), None if rgb is None else rgb.reshape(-1, 3))
        args = self._args()
        handle = self._handle()

        def run(rect):
            x0, y0 = rect
            ws, stack = self._buffers()
            lat = np.array([[x0, y0, 1, 1, min(RECT, W - x0), min(RECT, H - y0), y0 * W + x0, W]], np.int64)
            trace(self.isect, self.occl, handle, self._walker(stack), _NO_SAMPLES, _NO_SAMPLES, lat, *args, out, ws)

        rects = [(x, y) for y in range(0, H, RECT) for x in range(0, W, RECT)]
        if len(rects) == 1:
            run(rects[0])
        else:
            list(executor.map(run, rects))
