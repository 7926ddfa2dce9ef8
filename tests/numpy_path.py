"""The numpy pipeline: the scene format's formulas over arrays of rays, stage by stage
(``raycaster.tools.numpy_scene``'s ``intersect`` and ``normals``, Phong and the id
colours below), kept as the tests' oracle of the compiled tile kernel
(``raycaster.kernels.tile``), which must give its samples bit for bit. It shares with the
kernel only the per-ray shape tests of the walks (which tests/test_accel.py and
tests/test_kernel_shapes.py check against the numpy shapes) and the specular power
(``kernels.maths.power``).
"""
from __future__ import annotations

import numpy as np

from raycaster.kernels.maths import power
from raycaster.samples import Samples
from raycaster.shading import MESH_OFFSET, SHAPE_OFFSET, srgb_encode, to_u8
from raycaster.tools import numpy_scene as NS
from raycaster.tools.numpy_scene import shadow_offset
from raycaster.tools.numpy_shapes import dot


def trace(view, x, y) -> Samples:
    """``View.trace`` of image positions (x, y), by numpy."""
    x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
    y = np.ascontiguousarray(y, dtype=np.float64).reshape(-1)
    n = len(x)
    scene = view.scene
    d = view.camera.directions(view.width, view.height, x, y)
    o = view.eye
    hits = NS.intersect(scene, o, d, accel=view.accel)
    rows = np.nonzero(hits.prim >= 0)[0]
    normals = np.zeros((n, 3), dtype=np.float32)
    value = None
    rgb = None
    ns = ng = p = None
    if len(rows):
        hr = hits.subset(rows)
        ns, ng = NS.normals(scene, o, d[rows], hr, view.smooth)
        # Turn the shading normal to face the viewer (N·V <= 0 with V the ray).
        flip = dot(ns, d[rows]) > 0
        ns[flip] *= -1.0
        normals[rows] = ns
    mode = view.mode
    if mode == "ids":
        rgb = np.empty((n, 3), np.uint8)
        rgb[:] = view.background_rgb
        rgb[rows] = id_colors(hits.prim[rows])
    elif mode in ("flat", "normals", "shaded"):
        val = np.empty((n, 3), np.float64)
        val[:] = scene.background
        if len(rows):
            if mode == "flat":
                val[rows] = scene.mat_kd[scene.prim_material[hits.prim[rows]]]
            elif mode == "normals":
                val[rows] = 0.5 * (ns + 1.0)
            else:
                p = o + hits.t[rows, None] * d[rows]
                val[rows] = phong(scene, view.lights, o, d, hits, rows, p, ns, ng, view.shadows,
                                  view.accel)
        if mode == "shaded":
            rgb = to_u8(srgb_encode(np.clip(val, 0.0, 1.0)))
        else:
            rgb = to_u8(val)
        value = val.astype(np.float32)
    return Samples(hits.t, hits.prim, normals, value, rgb)


def render_arrays(view):
    """(t, ids, normals, value, rgb) of the whole image, each (H·W, ...) row-major."""
    ys, xs = np.mgrid[0:view.height, 0:view.width] + 0.5
    return trace(view, xs.ravel(), ys.ravel())


def id_colors(ids: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 colour of primitive ids: the low 24 bits of (k + 1)·0x9E3779B1."""
    h = ((np.asarray(ids, dtype=np.int64) + 1) * 0x9E3779B1) & 0xFFFFFF
    out = np.empty(h.shape + (3,), dtype=np.uint8)
    out[..., 0] = (h >> 16) & 0xFF
    out[..., 1] = (h >> 8) & 0xFF
    out[..., 2] = h & 0xFF
    return out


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
            blocked = NS.occluded(scene, so, np.ascontiguousarray(Li), tmax, own, accel=accel)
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
