"""The surface's appearance in the tile kernel: a mesh hit's texture coordinates,
colours and texels, and from them the base colour and what each mode writes.

The rules, in float64, operation by operation:

* interpolation with Embree's barycentrics (b1, b2; b0 = 1 − b1 − b2):
  b0·x0 + b1·x1 + b2·x2 of the corners' UVs and vertex colours;
* the texel T of a slot at (u, v) (v up): the slot's ``KHR_texture_transform`` applied
  in glTF's UV space (u, 1 − v), then bilinear in linear colour over the four texels
  around (x, y) = (u·W − ½, (1 − v)·H − ½), texel (i, j) centred at ((i + ½)/W,
  1 − (j + ½)/H), each index wrapped by the slot's mode (repeat, clamp to edge,
  mirrored repeat), colour decoded by the 8-bit sRGB table, alpha a / 255;
* B = factor × vertex colour × face colour × T; ka × vertex colour × face colour × T
  for the ambient term; e × the emissive texel; the flat mode's factor × vertex
  colour × face colour × sRGB-encode(T). A missing piece is 1 and is not multiplied
  in at all, so an untextured material's values are its own, exactly.
"""
from __future__ import annotations

import math

import numpy as np

from .jit import helper
from .maths import greater, lesser

REPEAT, CLAMP, MIRROR = 0, 1, 2
#: ``texel``'s ``decode``: a colour (through the sRGB table) or data; passed as np.int64
#: (numba compiles a function again for each literal value it is called with)
DATA, COLOUR = 0, 1


@helper
def wrap(i, n, mode):  # pragma: no cover - compiled
    """Texel index i (any integer) onto 0 … n − 1 by the wrap mode."""
    if i >= 0 and i < n:  # inside the image: every mode leaves it (no division)
        return i
    if mode == CLAMP:
        return lesser(greater(i, 0), n - 1)
    if mode == MIRROR:
        m = i % (2 * n)
        return m if m < n else 2 * n - 1 - m
    return i % n


@helper
def texel(app, slot, u, v, decode):  # pragma: no cover - compiled
    """(r, g, b, a) of texture slot ``slot`` at (u, v): colour through the sRGB table
    where ``decode`` is ``COLOUR``, else v / 255 (``DATA``); alpha a / 255."""
    A = app.slot_xform
    gv = 1.0 - v
    tu = A[slot, 0, 0] * u + A[slot, 0, 1] * gv + A[slot, 0, 2]
    tv = A[slot, 1, 0] * u + A[slot, 1, 1] * gv + A[slot, 1, 2]
    v = 1.0 - tv
    img = app.slot_image[slot]
    w = app.img_size[img, 0]
    h = app.img_size[img, 1]
    start = app.img_offset[img]
    x = tu * w - 0.5
    y = (1.0 - v) * h - 0.5
    xf = math.floor(x)
    yf = math.floor(y)
    fx = x - xf
    fy = y - yf
    i0 = np.int64(xf)
    j0 = np.int64(yf)
    ws = np.int64(app.slot_wrap[slot, 0])
    wt = np.int64(app.slot_wrap[slot, 1])
    data = app.img_data
    r = g = b = a = 0.0
    for q in range(4):
        di = q & 1
        dj = q >> 1
        wgt = (fx if di else 1.0 - fx) * (fy if dj else 1.0 - fy)
        p = start + 4 * (wrap(j0 + dj, h, wt) * w + wrap(i0 + di, w, ws))
        if decode:
            r += wgt * app.srgb[data[p]]
            g += wgt * app.srgb[data[p + 1]]
            b += wgt * app.srgb[data[p + 2]]
        else:
            r += wgt * (data[p] / 255.0)
            g += wgt * (data[p + 1] / 255.0)
            b += wgt * (data[p + 2] / 255.0)
        a += wgt * (data[p + 3] / 255.0)
    return r, g, b, a


@helper
def srgb_encode(c):  # pragma: no cover - compiled
    """Linear [0, 1] -> sRGB-encoded [0, 1], the formula."""
    if c <= 0.0031308:
        return 12.92 * c
    return 1.055 * abs(c) ** (1.0 / 2.4) - 0.055


@helper
def _corner(a, f, col, width, b0, b1, b2):  # pragma: no cover - compiled
    """Column ``col`` of face f's three corners (rows of ``width``) interpolated."""
    return b0 * a[f, col] + b1 * a[f, width + col] + b2 * a[f, 2 * width + col]


@helper
def material_of(f, pid, app, mats):  # pragma: no cover - compiled
    """The material of a hit on global face f (−1: a shape) of primitive pid: the face's
    part's own, else the primitive's."""
    if f >= 0 and app.face_material.shape[0]:
        own = app.face_material[f]
        if own >= 0:
            return np.int64(own)
    return np.int64(mats.of_prim[pid])


@helper
def plain(k, m, mats, pk):  # pragma: no cover - compiled
    """Lane k's colours from material m alone (no texture, no vertex or face colour)."""
    pk.material[k] = m
    for c in range(3):
        pk.kd[c, k] = mats.rows[m].kd[c]
        pk.flat[c, k] = mats.rows[m].kd[c]
        pk.colour[c, k] = mats.rows[m].base[c]
    pk.unlit[k] = False
    pk.uv[0, k] = np.nan
    pk.uv[1, k] = np.nan


@helper
def mesh_appearance(k, f, m, bu, bv, app, mats, pk):  # pragma: no cover - compiled
    """Lane k's hit on face f (barycentrics bu, bv, float32) in material m: its UV
    interpolated, then ``colours`` and the normal map."""
    pk.material[k] = m
    b1 = np.float64(bu)
    b2 = np.float64(bv)
    b0 = 1.0 - b1 - b2
    u = v = np.nan
    if app.corner_uv.shape[0]:
        u = _corner(app.corner_uv, f, np.int64(0), np.int64(2), b0, b1, b2)
        v = _corner(app.corner_uv, f, np.int64(1), np.int64(2), b0, b1, b2)
    colours(k, f, m, u, v, b0, b1, b2, app, mats, pk)
    if mats.rows[m].normal_tex >= 0 and app.corner_tangent.shape[0] and u == u and v == v:
        normal_mapped(k, f, m, u, v, b0, b1, b2, app, mats, pk)


@helper
def normal_mapped(k, f, m, u, v, b0, b1, b2, app, mats, pk):  # pragma: no cover - compiled
    """Lane k's shading normal N tilted by material m's normal map at (u, v): the texel
    read as data (v/255·2 − 1), x and y times the map's scale, in the frame (T, B, N):
    T the interpolated tangent made orthogonal to N, B = w·(N × T), w the sign of the
    interpolated handedness (1 where it is 0); unchanged where T lies along N."""
    x, y, z, _ = texel(app, mats.rows[m].normal_tex, u, v, np.int64(DATA))
    s = mats.rows[m].normal_scale
    x = (x * 2.0 - 1.0) * s
    y = (y * 2.0 - 1.0) * s
    z = z * 2.0 - 1.0
    n0, n1, n2 = pk.normal[0, k], pk.normal[1, k], pk.normal[2, k]
    ln = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    n0, n1, n2 = n0 / ln, n1 / ln, n2 / ln
    g = app.corner_tangent
    g0 = b0 * np.float64(g[f, 0]) + b1 * np.float64(g[f, 4]) + b2 * np.float64(g[f, 8])
    g1 = b0 * np.float64(g[f, 1]) + b1 * np.float64(g[f, 5]) + b2 * np.float64(g[f, 9])
    g2 = b0 * np.float64(g[f, 2]) + b1 * np.float64(g[f, 6]) + b2 * np.float64(g[f, 10])
    gw = b0 * np.float64(g[f, 3]) + b1 * np.float64(g[f, 7]) + b2 * np.float64(g[f, 11])
    d = n0 * g0 + n1 * g1 + n2 * g2
    t0, t1, t2 = g0 - n0 * d, g1 - n1 * d, g2 - n2 * d
    lt = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    if not lt > 0:
        return
    t0, t1, t2 = t0 / lt, t1 / lt, t2 / lt
    w = -1.0 if gw < 0 else 1.0
    c0 = w * (n1 * t2 - n2 * t1)
    c1 = w * (n2 * t0 - n0 * t2)
    c2 = w * (n0 * t1 - n1 * t0)
    m0 = x * t0 + y * c0 + z * n0
    m1 = x * t1 + y * c1 + z * n1
    m2 = x * t2 + y * c2 + z * n2
    lm = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
    if lm > 0:
        pk.normal[0, k] = m0 / lm
        pk.normal[1, k] = m1 / lm
        pk.normal[2, k] = m2 / lm


@helper
def colours(k, f, m, u, v, b0, b1, b2, app, mats, pk):  # pragma: no cover - compiled
    """Lane k's surface in material m at texture coordinates (u, v) (NaN: none): B
    (``pk.kd``), the flat colour, and the colour its lighting starts from
    (``pk.colour``: e + ka·ambient with the surface's factors; B + e where the material
    is unlit). On a mesh's face f (>= 0) with barycentrics b0, b1, b2, its vertex and
    face colours too."""
    pk.material[k] = m
    pk.uv[0, k] = u
    pk.uv[1, k] = v
    has_uv = u == u and v == v
    slot = mats.rows[m].base_tex
    textured = slot >= 0 and has_uv
    t0 = t1 = t2 = 1.0
    if textured:
        t0, t1, t2, _ = texel(app, slot, u, v, np.int64(COLOUR))
    eslot = mats.rows[m].emissive_tex
    e0, e1, e2 = mats.rows[m].e[0], mats.rows[m].e[1], mats.rows[m].e[2]
    if eslot >= 0 and has_uv:
        x0, x1, x2, _ = texel(app, eslot, u, v, np.int64(COLOUR))
        e0, e1, e2 = e0 * x0, e1 * x1, e2 * x2
    texs = (t0, t1, t2)
    es = (e0, e1, e2)
    vertex = f >= 0 and app.corner_colour.shape[0] > 0
    face = f >= 0 and app.face_colour.shape[0] > 0
    for c in range(3):
        col = mats.rows[m].kd[c]
        amb = mats.rows[m].ka[c]
        if vertex:
            vc = _corner(app.corner_colour, f, c, np.int64(4), b0, b1, b2)
            col = col * vc
            amb = amb * vc
        if face:
            col = col * app.face_colour[f, c]
            amb = amb * app.face_colour[f, c]
        flat = col
        if textured:
            flat = col * srgb_encode(texs[c])
            col = col * texs[c]
            amb = amb * texs[c]
        pk.kd[c, k] = col
        pk.flat[c, k] = flat
        pk.colour[c, k] = col + es[c] if mats.rows[m].unlit else es[c] + amb * app.ambient[c]
    pk.unlit[k] = mats.rows[m].unlit


@helper
def textured(m, mats):  # pragma: no cover - compiled
    """Whether material m has a texture to draw on a shape."""
    return mats.rows[m].base_tex >= 0 or mats.rows[m].emissive_tex >= 0


@helper
def cut_out(f, pid, bu, bv, app, mats):  # pragma: no cover - compiled
    """Whether a hit on global face f of mesh primitive pid (barycentrics bu, bv) is cut
    out: its material is a cut-out one and the alpha there (the factor's × the vertex
    colour's × the face colour's × the texel's) is below its cutoff."""
    m = material_of(f, pid, app, mats)
    if not mats.rows[m].cut_out:
        return False
    b1 = np.float64(bu)
    b2 = np.float64(bv)
    b0 = 1.0 - b1 - b2
    a = mats.rows[m].alpha
    if app.corner_colour.shape[0]:
        a = a * _corner(app.corner_colour, f, np.int64(3), np.int64(4), b0, b1, b2)
    if app.face_colour.shape[0]:
        a = a * app.face_colour[f, 3]
    slot = mats.rows[m].base_tex
    if slot >= 0 and app.corner_uv.shape[0]:
        u = _corner(app.corner_uv, f, np.int64(0), np.int64(2), b0, b1, b2)
        v = _corner(app.corner_uv, f, np.int64(1), np.int64(2), b0, b1, b2)
        if u == u and v == v:
            a = a * texel(app, slot, u, v, np.int64(COLOUR))[3]
    return a < mats.rows[m].cutoff
