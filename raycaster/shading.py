"""GetColor: the display modes and the COS 426 Phong illumination (the scene format).

All colour maths is float64 on the hit pixels only; 8-bit values are
``rint(255·clamp(c, 0, 1))`` (round half to even).
"""
from __future__ import annotations

import numpy as np

from .shapes import dot

MODES = ("shaded", "flat", "normals", "depth", "ids")

# Shadow-ray origins are offset along the geometric normal by an amount that scales
# with the magnitudes involved (Ray Tracing Gems ch. 6): the error of a hit point is
# a few ulps of |origin| + |point| + t in the precision that computed it.
MESH_OFFSET = 2.0 ** -16    # hits computed by Embree in float32 (2^7 float32 ulps)
SHAPE_OFFSET = 2.0 ** -40   # hits computed here in float64 (2^12 float64 ulps)


def check_mode(mode: str) -> str:
    if mode not in MODES:
        raise ValueError(f"unknown display mode {mode!r}: choose one of {', '.join(MODES)}")
    return mode


def to_u8(c: np.ndarray) -> np.ndarray:
    """float colour -> uint8 as rint(255·clamp(c, 0, 1))."""
    return np.rint(255.0 * np.clip(c, 0.0, 1.0)).astype(np.uint8)


def srgb_encode(c: np.ndarray) -> np.ndarray:
    """Linear [0, 1] -> sRGB-encoded [0, 1]."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(np.maximum(c, 0.0031308), 1.0 / 2.4) - 0.055)


def id_colors(ids: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 colour of primitive ids: the low 24 bits of (k + 1)·0x9E3779B1."""
    h = ((np.asarray(ids, dtype=np.int64) + 1) * 0x9E3779B1) & 0xFFFFFF
    out = np.empty(h.shape + (3,), dtype=np.uint8)
    out[..., 0] = (h >> 16) & 0xFF
    out[..., 1] = (h >> 8) & 0xFF
    out[..., 2] = h & 0xFF
    return out


def depth_grey(t: np.ndarray, tmin: float, tmax: float) -> np.ndarray:
    """uint8 grey of depth: rint(255·(tmax − t)/(tmax − tmin)) at hits (255 where
    tmax = tmin), 0 at misses (t = inf)."""
    hit = np.isfinite(t)
    g = np.zeros(t.shape, dtype=np.uint8)
    if tmax > tmin:
        g[hit] = np.rint(255.0 * (tmax - t[hit]) / (tmax - tmin)).astype(np.uint8)
    else:
        g[hit] = 255
    return g


def shadow_offset(o, p, t, precision_scale) -> np.ndarray:
    """Offset distance for rays leaving points p (N, 3) found from origins o at t."""
    po = np.max(np.abs(p), axis=1)
    oo = np.max(np.abs(o), axis=-1) if np.ndim(o) == 2 else float(np.max(np.abs(o)))
    return precision_scale * (po + oo + t)


def phong(scene, lights, o, d, hits, rows, p, n, ng, shadows: bool, accel: str = "auto") -> np.ndarray:
    """COS 426 Phong colour (len(rows), 3) float64 at the hit rows.

    ``lights`` are resolved lights in centred coordinates: tuples (kind, colour,
    position or None, unit direction of travel or None, attenuation, cos cutoff,
    dropoff, casts shadows). ``n`` is the viewer-facing shading normal, ``ng`` the
    geometric normal, ``p`` the hit points, all for ``rows``. Shadow rays go through the
    acceleration structure ``accel`` (raycaster.accel.CHOICES). Powers go through
    ``kernels.maths.power`` (the compiled kernels' own function: whole exponents by squaring,
    others by the C library's ``pow``), as the compiled kernels take them.
    """
    from .kernels.maths import power

    prim = hits.prim[rows]
    mat = scene.prim_material[prim]
    dd = d[rows]
    view = -dd
    color = scene.mat_e[mat] + scene.mat_ka[mat] * scene.ambient
    kd = scene.mat_kd[mat]
    ks = scene.mat_ks[mat]
    shiny = scene.mat_n[mat]
    has_spec = np.any(ks > 0, axis=1)
    any_spec = bool(has_spec.any())
    t = hits.t[rows]
    oo = o[rows] if np.ndim(o) == 2 else o
    is_mesh = hits.face[rows] >= 0
    off = shadow_offset(oo, p, t, np.where(is_mesh, MESH_OFFSET, SHAPE_OFFSET))
    off = np.maximum(off, scene.radius * 2.0 ** -40)
    for kind, lcol, lpos, ldir, atten, cos_cut, dropoff, casts in lights:
        if not np.any(lcol > 0):
            continue
        if kind == "directional":
            L = np.broadcast_to(-ldir, p.shape)
            dist = None
            scale = None
        else:
            vec = lpos - p
            dist = np.sqrt(dot(vec, vec))
            with np.errstate(invalid="ignore", divide="ignore"):
                L = vec / dist[:, None]
            ca, la, qa = atten
            att = ca + la * dist + qa * dist * dist
            scale = np.where(att != 0, 1.0 / np.where(att != 0, att, 1.0), 1.0)
            if kind == "spot":
                cosa = -dot(L, ldir)
                inside = cosa >= cos_cut
                spot = np.where(inside, power(np.clip(cosa, 0.0, 1.0), dropoff), 0.0)
                scale = scale * spot
        nl = dot(n, L)
        active = nl > 0
        if scale is not None:
            active &= scale > 0
        if dist is not None:
            active &= dist > 0
        idx = np.nonzero(active)[0]
        if len(idx) == 0:
            continue
        if shadows and casts:
            Li = L[idx]
            side = np.sign(dot(ng[idx], Li))
            side[side == 0] = 1.0
            so = p[idx] + (off[idx] * side)[:, None] * ng[idx]
            tmax = np.full(len(idx), np.inf) if dist is None else dist[idx]
            # A convex shape cannot shadow its outer side, but seen from inside (the
            # light behind the outward normal) its far wall may hide the light: there
            # the ray must test its own shape too (a planar one it never meets).
            own = np.where(side > 0, prim[idx], -1)
            blocked = scene.occluded(so, np.ascontiguousarray(Li), tmax, own, accel=accel)
            idx = idx[~blocked]
            if len(idx) == 0:
                continue
        nli = nl[idx]
        contrib = kd[idx] * nli[:, None]
        if any_spec:
            sp = idx[has_spec[idx]]
            if len(sp):
                nls = nl[sp]
                R = 2.0 * nls[:, None] * n[sp] - L[sp]
                vr = np.maximum(dot(view[sp], R), 0.0)
                spec = ks[sp] * power(vr, shiny[sp])[:, None]
                contrib[np.searchsorted(idx, sp)] += spec
        w = lcol if scale is None else lcol * scale[idx, None]
        color[idx] += w * contrib
    return color
