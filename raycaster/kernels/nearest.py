"""Stage 2 of the tile kernel: the nearest hit of each lane, of the shapes and the meshes.

The shapes' walk (``kernels.walk.walk_lanes``, called by the driver: its code depends on
the structure's kind) leaves each lane's nearest shape t and table row; the meshes'
packet goes to Embree with the far bound of that t rounded up to float32 (``mesh_rays``),
so that a mesh hit at the same distance is still reported; ``nearest`` keeps the nearer
of both, the lower primitive id at equal t. A mesh surface cut out where it is hit (a
``MASK`` material's alpha below its cutoff) is as if absent: the ray is traced again
from just beyond it (``beyond_cut_outs``), and so are shadow rays, by nearest-hit
queries (``shadows_beyond_cut_outs``). Where meshes share a triangle (the same
float32 vertices), the face hit is replaced by its first copy, so the lowest mesh id
wins (the ``first_copy`` table).
"""
from __future__ import annotations

import numpy as np

from .. import embree as E
from .jit import helper, prefetch
from .maths import lesser
from .rays import set_ray
from .records import PW, SHADOW_TFAR_MAX, TFAR
from .texture import cut_out
from .walk import OFF

INF = np.inf
_INVALID = E.INVALID_GEOMETRY_ID


@helper
def face_of_hit(geom, prim, face_offset, first_copy):  # pragma: no cover - compiled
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
def next_up(t):  # pragma: no cover - compiled
    """Embree's far bound for a ray whose nearest shape lies at t: t clamped to F32_MAX,
    rounded to float32, then the next float32 up (a mesh hit at exactly t still counts)."""
    return np.nextafter(np.float32(lesser(t, SHADOW_TFAR_MAX)), np.float32(INF))


@helper
def end_walks(pk, n):  # pragma: no cover - compiled
    """The primary walks done: every lane passed by until a shadow ray sets it."""
    for k in range(n):
        pk.wskip[k] = OFF


@helper
def mesh_rays(pk, n, rays):  # pragma: no cover - compiled
    """Embree's packet of lanes k < n (float32, from the eye), each bounded by the
    nearest shape's t; the other lanes invalid."""
    e = rays.eye32
    for k in range(PW):
        if k < n:
            ts = pk.wt[k]
            set_ray(pk.ray, pk.ray32, PW, k, e[0], e[1], e[2], np.float32(pk.d[0, k]), np.float32(pk.d[1, k]),
                    np.float32(pk.d[2, k]), TFAR if ts == INF else next_up(ts))
            pk.ray[E.HIT_GEOM_ID * PW + k] = _INVALID
            pk.valid[k] = -1
        else:
            pk.valid[k] = 0


@helper
def prefetch_corners(pk, n, mesh):  # pragma: no cover - compiled
    """The hit faces' corner normals (36 bytes, up to two cache lines each) requested at
    once, so that their cache misses overlap."""
    for k in range(n):
        g = pk.ray[E.HIT_GEOM_ID * PW + k]
        if g != _INVALID:
            f = mesh.face_offset[g] + pk.ray[E.HIT_PRIM_ID * PW + k]
            prefetch(mesh.corner, f, 0)
            prefetch(mesh.corner, f, 8)


@helper
def nearest(pk, n, table, mesh, meshes):  # pragma: no cover - compiled
    """Lane k's nearest hit into ``pk.t``, ``pk.pid`` (−1: none), ``pk.face`` (the global
    face, −1 for a shape) and ``pk.row`` (the shape table's row, −1 for a mesh or none),
    from the walk's answer (``table`` the shapes', None without shapes) and, with
    ``meshes``, Embree's."""
    for k in range(n):
        t = pk.wt[k]
        row = pk.wk[k]
        pid = np.int64(-1)
        if table is not None:
            if row >= 0:
                pid = np.int64(table.ids[row])
        f = np.int64(-1)
        if meshes:
            g = pk.ray[E.HIT_GEOM_ID * PW + k]
            if g != _INVALID:
                fm, geom = face_of_hit(np.int64(g), np.int64(pk.ray[E.HIT_PRIM_ID * PW + k]), mesh.face_offset,
                                       mesh.first_copy)
                mid = np.int64(mesh.ids[geom])
                tm = np.float64(pk.ray32[E.RAY_TFAR * PW + k])
                if tm < t or (tm == t and mid < pid):
                    t = tm
                    pid = mid
                    f = fm
                    row = np.int64(-1)
        pk.t[k] = t
        pk.pid[k] = pid
        pk.face[k] = f
        pk.row[k] = row


#: the most cut-out surfaces a ray is traced through (beyond them, the last one is drawn)
MAX_LAYERS = 64


@helper
def hit_cut_out(k, pk, mesh, app, mats):  # pragma: no cover - compiled
    """Whether lane k's mesh hit in the primary packet is cut out (``texture.cut_out``)."""
    f, geom = face_of_hit(np.int64(pk.ray[E.HIT_GEOM_ID * PW + k]), np.int64(pk.ray[E.HIT_PRIM_ID * PW + k]),
                          mesh.face_offset, mesh.first_copy)
    return cut_out(f, np.int64(mesh.ids[geom]), pk.ray32[E.HIT_U * PW + k], pk.ray32[E.HIT_V * PW + k], app, mats)


@helper
def again_beyond(k, pk, tfar):  # pragma: no cover - compiled
    """Lane k of the primary packet set to be traced again from just beyond its hit to
    ``tfar`` (float32)."""
    pk.ray32[E.RAY_TNEAR * PW + k] = np.nextafter(pk.ray32[E.RAY_TFAR * PW + k], np.float32(INF))
    pk.ray32[E.RAY_TFAR * PW + k] = tfar
    pk.ray[E.HIT_GEOM_ID * PW + k] = _INVALID
    pk.valid[k] = -1


@helper
def beyond_cut_outs(pk, n, mesh, app, mats):  # pragma: no cover - compiled
    """Lanes k < n whose mesh hit is cut out set to be traced again from just beyond it
    to their former far bound (Embree's ``valid``); returns them."""
    count = 0
    for k in range(PW):
        pk.valid[k] = 0
        if k >= n or pk.ray[E.HIT_GEOM_ID * PW + k] == _INVALID:
            continue
        if hit_cut_out(k, pk, mesh, app, mats):
            ts = pk.wt[k]
            again_beyond(k, pk, TFAR if ts == INF else next_up(ts))
            count += 1
    return count


@helper
def shadows_as_hits(pk):  # pragma: no cover - compiled
    """The shadow packet's rays into the primary packet for a nearest-hit query (where
    a surface may be cut out, the first one met is not necessarily what blocks)."""
    s = pk.shadow32
    for k in range(PW):
        if pk.svalid[k]:
            set_ray(pk.ray, pk.ray32, PW, k, s[E.RAY_ORG_X * PW + k], s[E.RAY_ORG_Y * PW + k],
                    s[E.RAY_ORG_Z * PW + k], s[E.RAY_DIR_X * PW + k], s[E.RAY_DIR_Y * PW + k],
                    s[E.RAY_DIR_Z * PW + k], s[E.RAY_TFAR * PW + k])
            pk.ray[E.HIT_GEOM_ID * PW + k] = _INVALID
            pk.valid[k] = -1
        else:
            pk.valid[k] = 0


@helper
def shadows_beyond_cut_outs(pk, mesh, app, mats):  # pragma: no cover - compiled
    """After a nearest-hit query of shadow rays: a lane that met a surface not cut out
    is dark; one that met a cut-out surface is set to be traced again beyond it (to the
    light); returns those."""
    count = 0
    for k in range(PW):
        if not pk.valid[k]:
            continue
        pk.valid[k] = 0
        if pk.ray[E.HIT_GEOM_ID * PW + k] == _INVALID:
            continue
        if hit_cut_out(k, pk, mesh, app, mats):
            again_beyond(k, pk, pk.shadow32[E.RAY_TFAR * PW + k])
            count += 1
        else:
            pk.live[k] = False
    return count
