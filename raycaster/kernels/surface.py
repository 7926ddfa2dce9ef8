"""Stage 3 of the tile kernel: the surface at each lane's hit — the point, the shading
and geometric normals, the shadow rays' offset.

A shape's normal at p = eye + t·d (``kernels.shapes.normal``, in float64); a mesh's
shading normal interpolated in float32 from its corner normals with Embree's
barycentrics and normalised in float64 (the face normal where that is 0 or smoothing
is off), its geometric normal the face's; either shading normal turned to face the
viewer. Shadow rays leave the point offset along the geometric normal by
``SHAPE_OFFSET`` (a shape's float64 hit) or ``MESH_OFFSET`` (Embree's float32 hit) times
the magnitudes involved, at least ``Options.off_min``.

Then the surface's appearance (``kernels.texture``): the material (a mesh part's own,
else the primitive's), and with the view's appearance on a mesh hit's texture
coordinates, vertex and face colours and texels (a shape's texture coordinates in its
own frame, ``kernels.shapes.uv``), giving the base colour B, the flat mode's colour and
the colour the lights' sum starts from.
"""
from __future__ import annotations

import math

import numpy as np

from .. import embree as E
from .camera import EYE
from .jit import helper
from .maths import greater
from .records import MESH_OFFSET, PW, SHAPE_OFFSET
from .shapes import normal as shape_normal
from .shapes import uv as shape_uv
from .texture import colours, material_of, mesh_appearance, plain, textured


@helper
def mesh_normal(k, f, bu, bv, smooth, mesh, pk):  # pragma: no cover - compiled
    """A mesh hit's shading normal at lane k: the corner normals interpolated in float32,
    normalised in float64 (the face normal where that is 0, or where ``smooth`` is off)."""
    corner = mesh.corner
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
        n0 = np.float64(mesh.face[f, 0])
        n1 = np.float64(mesh.face[f, 1])
        n2 = np.float64(mesh.face[f, 2])
    pk.normal[0, k] = n0
    pk.normal[1, k] = n1
    pk.normal[2, k] = n2


@helper
def face_viewer(k, pk):  # pragma: no cover - compiled
    """Turn lane k's shading normal to face the viewer (N·V <= 0, V the ray)."""
    nv = pk.normal[0, k] * pk.d[0, k] + pk.normal[1, k] * pk.d[1, k] + pk.normal[2, k] * pk.d[2, k]
    if nv > 0:
        for c in range(3):
            pk.normal[c, k] = pk.normal[c, k] * -1.0


@helper
def surface(pk, n, rays, table, mesh, mats, app, opts):  # pragma: no cover - compiled
    """The surface of every hit lane k < n (``pk.pid[k]`` >= 0): ``pk.p``, ``pk.normal``
    (facing the viewer), ``pk.geometric`` (a shape's; a mesh's is its face normal,
    read where a shadow ray needs it), ``pk.offset``, and its appearance:
    ``pk.material``, ``pk.kd``, ``pk.flat``, ``pk.colour``, ``pk.unlit``, ``pk.uv``.
    ``table`` (the shapes') and ``app`` (the appearance) None where the view has none."""
    cam = rays.cam
    for k in range(n):
        if pk.pid[k] < 0:
            continue
        t = pk.t[k]
        po = 0.0
        for c in range(3):
            p = cam[EYE + c] + t * pk.d[c, k]
            pk.p[c, k] = p
            po = greater(po, abs(p))
        f = pk.face[k]
        if f >= 0:
            mesh_normal(k, f, pk.ray32[E.HIT_U * PW + k], pk.ray32[E.HIT_V * PW + k], opts.smooth, mesh, pk)
            scale = MESH_OFFSET
        else:
            scale = SHAPE_OFFSET
            if table is not None:
                nk = shape_normal(table, pk.row[k], (pk.p[0, k], pk.p[1, k], pk.p[2, k]))
                for c in range(3):
                    pk.normal[c, k] = nk[c]
                    pk.geometric[c, k] = nk[c]
        off = scale * (po + opts.eye_max + t)
        pk.offset[k] = greater(off, opts.off_min)
        if app is not None:
            drawn(k, f, pk.pid[k], table, mats, app, pk)
        else:
            plain(k, np.int64(mats.of_prim[pk.pid[k]]), mats, pk)
        face_viewer(k, pk)


@helper
def drawn(k, f, pid, table, mats, app, pk):  # pragma: no cover - compiled
    """Lane k's appearance: the material of its hit (a mesh part's own, else primitive
    pid's), a mesh's UVs, colours, texels and normal map, a shape's texture in its own
    frame (``table`` the shapes', None without shapes)."""
    m = material_of(f, pid, app, mats)
    if f >= 0:
        mesh_appearance(k, f, m, pk.ray32[E.HIT_U * PW + k], pk.ray32[E.HIT_V * PW + k], app, mats, pk)
        return
    if table is not None:
        if textured(m, mats):
            u, v = shape_uv(table, pk.row[k], (pk.p[0, k], pk.p[1, k], pk.p[2, k]),
                            (app.centre[0], app.centre[1], app.centre[2]))
            colours(k, np.int64(-1), m, u, v, 0.0, 0.0, 0.0, app, mats, pk)
            return
    plain(k, m, mats, pk)
