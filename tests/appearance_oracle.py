"""An independent oracle of the colour rules (docs/scene-format.md, "Colours and
textures"), in plain numpy, written from the rules: it imports nothing from raycaster
but the one sRGB table the rules name (``raycaster.textures.SRGB_TO_LINEAR``, itself
checked against the formula in tests/test_appearance.py) and reads the appearance
tables as plain arrays.

Inputs are the scene's tables — ``Scene.appearance`` (``face_material``,
``corner_uv``, ``corner_colour``, ``face_colour``, ``corner_tangent``, ``textures``)
and the material arrays (``mat_ka``, ``mat_kd``, ``mat_e``, ``mat_alpha``,
``mat_alpha_mode``, ``mat_cutoff``, ``mat_unlit``, ``mat_base_tex``,
``mat_emissive_tex``, ``mat_normal_tex``, ``mat_normal_scale``) — and per hit the
global face index, Embree's barycentrics (b1, b2: the weights of corners 1 and 2;
corner 0 has 1 − b1 − b2) and the primitive's own material (``prim_material``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from raycaster.textures import SRGB_TO_LINEAR


def srgb_encode(c: np.ndarray) -> np.ndarray:
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.abs(c) ** (1 / 2.4) - 0.055)


# ------------------------------------------------------------------ the texel
def wrap(i: np.ndarray, n: int, mode: int) -> np.ndarray:
    """Texel index ``i`` (any integer) onto 0 … n−1: 0 repeat, 1 clamp to edge, 2 mirrored repeat."""
    i = np.asarray(i, np.int64)
    if mode == 0:
        return np.mod(i, n)
    if mode == 1:
        return np.clip(i, 0, n - 1)
    m = np.mod(i, 2 * n)
    return np.where(m < n, m, 2 * n - 1 - m)


def transform_uv(xform: np.ndarray, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A slot's 2×3 map applied in glTF's UV space (v down): (u, 1 − v) -> A -> back."""
    gu, gv = u, 1.0 - v
    a = np.asarray(xform, np.float64)
    tu = a[0, 0] * gu + a[0, 1] * gv + a[0, 2]
    tv = a[1, 0] * gu + a[1, 1] * gv + a[1, 2]
    return tu, 1.0 - tv


def image(tables, k: int) -> np.ndarray:
    w, h = (int(x) for x in tables.img_size[k])
    start = int(tables.img_offset[k])
    return tables.img_data[start:start + 4 * w * h].reshape(h, w, 4)


def texel(tables, slot: int, u, v, decode: bool = True) -> np.ndarray:
    """(N, 4) the texel of ``slot`` at (u, v) (v up): bilinear over the four texels
    around the point, texel (i, j) centred at ((i + ½)/W, 1 − (j + ½)/H), each wrapped
    by the slot's modes; colour channels through the sRGB table where ``decode``
    (else v/255, a normal map's data), alpha a/255."""
    u = np.atleast_1d(np.asarray(u, np.float64))
    v = np.atleast_1d(np.asarray(v, np.float64))
    u, v = transform_uv(tables.slot_xform[slot], u, v)
    img = image(tables, int(tables.slot_image[slot]))
    h, w = img.shape[:2]
    ws, wt = (int(x) for x in tables.slot_wrap[slot])
    x = u * w - 0.5
    y = (1.0 - v) * h - 0.5
    i0, j0 = np.floor(x), np.floor(y)
    fx, fy = x - i0, y - j0
    i0, j0 = i0.astype(np.int64), j0.astype(np.int64)
    out = np.zeros((len(u), 4))
    for di, dj, wgt in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        px = img[wrap(j0 + dj, h, wt), wrap(i0 + di, w, ws)]
        rgb = SRGB_TO_LINEAR[px[:, :3]] if decode else px[:, :3] / 255.0
        out[:, :3] += wgt[:, None] * rgb
        out[:, 3] += wgt * (px[:, 3] / 255.0)
    return out


# ------------------------------------------------------------------ the surface
def corners(a: np.ndarray, face: np.ndarray, b1: np.ndarray, b2: np.ndarray, width: int) -> np.ndarray:
    c = a[face].reshape(len(face), 3, width)
    b0 = 1.0 - b1 - b2
    return b0[:, None] * c[:, 0] + b1[:, None] * c[:, 1] + b2[:, None] * c[:, 2]


@dataclass
class Surface:
    """What the rules give at N hits."""

    material: np.ndarray  # (N,) the scene material used
    uv: np.ndarray  # (N, 2), NaN where the part has none
    base: np.ndarray  # (N, 4) B: factor × vertex colour × face colour × T (RGB and alpha)
    flat: np.ndarray  # (N, 3) factor × vertex colour × face colour × sRGB-encode(T)
    ka: np.ndarray  # (N, 3) ka × vertex colour × face colour × T
    kd: np.ndarray  # (N, 3) = B's RGB
    e: np.ndarray  # (N, 3) e × emissive texel
    unlit: np.ndarray  # (N,) bool
    cut: np.ndarray  # (N,) bool: a cut-out texel (MASK and alpha < cutoff): as if absent


def surface(scene, face, b1, b2, prim_material) -> Surface:
    """The rules at hits on meshes: ``face`` (N,) global face indices, ``b1``, ``b2``
    barycentrics, ``prim_material`` (N,) the hit primitive's own material."""
    app = scene.appearance
    face = np.asarray(face, np.int64)
    b1 = np.asarray(b1, np.float64)
    b2 = np.asarray(b2, np.float64)
    n = len(face)
    mat = np.asarray(prim_material, np.int64).copy()
    if app.face_material is not None:
        own = app.face_material[face]
        mat = np.where(own >= 0, own, mat)
    uv = np.full((n, 2), np.nan) if app.corner_uv is None else corners(app.corner_uv, face, b1, b2, 2)
    vc = np.ones((n, 4)) if app.corner_colour is None else corners(app.corner_colour, face, b1, b2, 4)
    fc = np.ones((n, 4)) if app.face_colour is None else app.face_colour[face]
    tex = np.ones((n, 4))
    textured = np.zeros(n, bool)
    for k in range(n):
        slot = int(scene.mat_base_tex[mat[k]])
        if slot >= 0 and np.all(np.isfinite(uv[k])):
            tex[k] = texel(app.textures, slot, uv[k, 0], uv[k, 1])[0]
            textured[k] = True
    etex = np.ones((n, 3))
    for k in range(n):
        slot = int(scene.mat_emissive_tex[mat[k]])
        if slot >= 0 and np.all(np.isfinite(uv[k])):
            etex[k] = texel(app.textures, slot, uv[k, 0], uv[k, 1])[0, :3]
    factor = np.c_[scene.mat_kd[mat], scene.mat_alpha[mat]]
    colour = factor * vc * fc
    base = colour * tex
    # an absent texture is 1 and not encoded: an untextured kd stays exactly kd
    flat = np.where(textured[:, None], colour[:, :3] * srgb_encode(tex[:, :3]), colour[:, :3])
    ka = scene.mat_ka[mat] * vc[:, :3] * fc[:, :3] * tex[:, :3]
    cut = (scene.mat_alpha_mode[mat] == 1) & (base[:, 3] < scene.mat_cutoff[mat])
    return Surface(mat, uv, base, flat, ka, base[:, :3].copy(), scene.mat_e[mat] * etex,
                   scene.mat_unlit[mat].astype(bool), cut)


def uv_mode(uv: np.ndarray) -> np.ndarray:
    """The ``uv`` mode's colour: (u mod 1, v mod 1, 0); NaN stays NaN (the PNG writes the miss colour)."""
    return np.c_[np.mod(uv[:, 0], 1.0), np.mod(uv[:, 1], 1.0), np.zeros(len(uv))]


def normal_mapped(scene, face, b1, b2, material, shading_normal) -> np.ndarray:
    """(N, 3) the shading normal tilted by the material's normal map: the map's texel
    read as data (v/255·2 − 1, not sRGB-decoded, bilinear like a colour), x and y times
    ``normal_scale``, in the frame (T, B, N): N the unit shading normal, T the
    interpolated tangent made orthogonal to N, B = w·(N × T), w the sign of the
    interpolated handedness; unchanged where the material has no normal map."""
    app = scene.appearance
    face = np.asarray(face, np.int64)
    b1, b2 = np.asarray(b1, np.float64), np.asarray(b2, np.float64)
    out = np.array(shading_normal, np.float64, copy=True)
    uv = corners(app.corner_uv, face, b1, b2, 2)
    tg = corners(app.corner_tangent.astype(np.float64), face, b1, b2, 4)
    for k in range(len(face)):
        slot = int(scene.mat_normal_tex[material[k]])
        if slot < 0 or not np.all(np.isfinite(uv[k])):
            continue
        t = texel(app.textures, slot, uv[k, 0], uv[k, 1], decode=False)[0, :3] * 2.0 - 1.0
        s = scene.mat_normal_scale[material[k]]
        t = t * np.array([s, s, 1.0])
        nrm = out[k] / np.linalg.norm(out[k])
        tan = tg[k, :3] - nrm * np.dot(nrm, tg[k, :3])
        if np.linalg.norm(tan) == 0:
            continue
        tan /= np.linalg.norm(tan)
        bit = np.sign(tg[k, 3] or 1.0) * np.cross(nrm, tan)
        m = t[0] * tan + t[1] * bit + t[2] * nrm
        out[k] = m / np.linalg.norm(m)
    return out


# ------------------------------------------------------------------ analytic shapes (in their own frame)
def sphere_uv(n: np.ndarray) -> np.ndarray:
    """Sphere and ellipsoid, by the unit normal n of the unit sphere:
    θ = acos(−n_y), φ = atan2(−n_z, n_x) + π, u = φ/2π, v = θ/π."""
    n = np.atleast_2d(np.asarray(n, np.float64))
    theta = np.arccos(np.clip(-n[:, 1], -1.0, 1.0))
    phi = np.arctan2(-n[:, 2], n[:, 0]) + np.pi
    return np.c_[phi / (2 * np.pi), theta / np.pi]


def box_uv(p: np.ndarray, lo: np.ndarray, hi: np.ndarray, axis: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """Each face [0, 1]², u to the right and v up seen from outside (side faces y up;
    the top +y face seen with −z up, the bottom −y face with +z up). ``axis``, ``sign``:
    the face's normal (0, 1, 2 for x, y, z; ±1)."""
    p = np.atleast_2d(np.asarray(p, np.float64))
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    q = (p - lo) / (hi - lo)  # 0 … 1 along each axis
    x, y, z = q[:, 0], q[:, 1], q[:, 2]
    axis, sign = np.broadcast_to(axis, len(p)), np.broadcast_to(sign, len(p))
    u = np.select([(axis == 0) & (sign > 0), axis == 0, (axis == 2) & (sign > 0), axis == 2],
                  [1 - z, z, x, 1 - x], x)
    v = np.select([axis != 1, sign > 0], [y, 1 - z], z)
    return np.c_[u, v]


def cylinder_uv(p: np.ndarray, centre: np.ndarray, r: float, h: float, part: np.ndarray) -> np.ndarray:
    """Cylinder and cone: ``part`` 0 the side (u by φ as the sphere, from the radial
    direction; v = (y − (cy − h/2))/h), 1 the top cap, −1 the bottom cap (the square
    of side 2r around the axis, as the box's top and bottom faces)."""
    p = np.atleast_2d(np.asarray(p, np.float64))
    d = p - np.asarray(centre, np.float64)
    phi = np.arctan2(-d[:, 2], d[:, 0]) + np.pi
    side = np.c_[phi / (2 * np.pi), (d[:, 1] + h / 2) / h]
    x = (d[:, 0] + r) / (2 * r)
    z = (d[:, 2] + r) / (2 * r)
    top = np.c_[x, 1 - z]
    bottom = np.c_[x, z]
    part = np.broadcast_to(part, len(p))[:, None]
    return np.where(part == 0, side, np.where(part > 0, top, bottom))


def planar_uv(p: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Plane and polygon: in scene units along the two axes other than the normal's
    largest component (the first such axis at a tie), in increasing order (x before
    y before z); the texture repeats every unit."""
    p = np.atleast_2d(np.asarray(p, np.float64))
    k = int(np.argmax(np.abs(np.asarray(normal, np.float64))))
    a, b = [i for i in range(3) if i != k]
    return np.c_[p[:, a], p[:, b]]


def analytic_uv(scene, k: int, p: np.ndarray, b: tuple[float, float] | None = None) -> np.ndarray:
    """(2,) the UV of the scene's analytic shape k (``scene.shapes[k]``, centred
    coordinates) at the point ``p`` on it (centred coordinates), by the rules: in the
    shape's own frame (a group's inverse matrix applied; a plane or polygon outside a
    group in world units, the centre added back); ``b`` the barycentrics (b1, b2) of a
    ``tri``. Written from the shapes' parameters, not from the kernels."""
    shape = scene.shapes[k]
    q = np.asarray(p, np.float64)
    if hasattr(shape, "inv") and hasattr(shape, "shape"):  # under a group: its own frame
        q = shape.inv @ (q - shape.offset)
        shape = shape.shape
    elif shape.kind in ("plane", "polygon"):
        q = q + scene.centre
    kind = shape.kind
    if kind == "sphere":
        return sphere_uv((q - shape.center) / shape.radius)[0]
    if kind == "ellipsoid":
        n = (q - shape.center) / shape.radii
        return sphere_uv(n / np.linalg.norm(n))[0]
    if kind == "box":
        d = (q - shape.centre) / shape.half
        axis = int(np.argmax(np.abs(d)))
        return box_uv(q, shape.lo, shape.hi, axis, np.sign(d[axis]))[0]
    if kind in ("cylinder", "cone"):
        d = q - shape.center
        h, r = shape.height, shape.radius
        radial = np.hypot(d[0], d[2])
        if kind == "cylinder":
            on_cap = abs(abs(d[1]) - h / 2) < abs(radial - r)
            part = int(np.sign(d[1])) if on_cap else 0
        else:  # a cone has its base cap only; its side narrows to the apex
            side_r = r * (h / 2 - d[1]) / h
            part = -1 if abs(d[1] + h / 2) < abs(radial - side_r) else 0
        return cylinder_uv(q, shape.center, r, h, part)[0]
    if kind in ("plane", "polygon"):
        return planar_uv(q, shape.n)[0]
    if kind == "tri":
        return np.asarray(b, np.float64)
    raise ValueError(f"no UV rule for {kind}")
