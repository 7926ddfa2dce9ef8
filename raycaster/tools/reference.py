"""An independent float64 reference tracer, written for clarity, used to measure error.

It shares no ray or intersection code with the fast path or its numpy oracle
(``camera.directions``, the kernels, ``tools.numpy_shapes``, ``tools.numpy_scene``,
Embree): it reads only the
primitives' parameters and the mesh arrays, and

* makes its own primary rays from the scene format's formula, normalising D directly;
* finds the nearest hit by brute force over every primitive: every mesh triangle
  with the watertight ray/triangle test of Woop, Benthin and Wald (JCGT 2013) in
  float64, and every analytic shape from its parameters;
* reports t (float64 distance along the unit direction), the primitive id (lower id
  wins at equal t) and the outward geometric and shading normals.

Coordinates are the scene's centred coordinates (world minus ``scene.centre``), as
in the fast path, so that both see the same float64 numbers. Every intersector here
takes directions that need not be unit (t is in units of the direction given), so
that a transformed shape is intersected in object space with the same t.

The mesh brute force is vectorised over (ray, triangle) pairs in chunks. To stay fast
it only skips pairs that cannot meet: a chunk of rays is bounded by a ball around
its origins and a cone around its directions, each triangle by a ball, and a
triangle whose ball lies outside the chunk's cone is not tested (a conservative cull
with generous slack, never an approximation of the hit itself).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: float32 unit roundoff (half an ulp at 1): the scale of Embree's rounding
U32 = 2.0 ** -24

_RAY_CHUNK = 64           # rays per culling chunk
_PAIR_BLOCK = 1 << 19     # (ray, triangle) pairs evaluated at once


# ----------------------------------------------------------------------------- rays
def camera_basis(camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(towards, right, up) of the scene format: right = normalize(towards × up),
    up = right × towards, from the camera's towards and up vectors."""
    towards = np.asarray(camera.towards, dtype=np.float64)
    towards = towards / np.linalg.norm(towards)
    right = np.cross(towards, np.asarray(camera.up, dtype=np.float64))
    right = right / np.linalg.norm(right)
    up = np.cross(right, towards)
    return towards, right, up


def camera_rays(camera, width: int, height: int, x, y, centre) -> tuple[np.ndarray, np.ndarray]:
    """Primary rays through image positions (x, y) in pixel units (pixel (i, j) has its
    centre at (i + 0.5, j + 0.5)): (origin (3,), unit directions (N, 3)), both float64
    and in centred coordinates (world minus ``centre``).

    D = towards + (2x/W − 1)·tanΘ·right + (1 − 2y/H)·tanΘy·up, V = D/|D|.
    """
    x = np.asarray(x, dtype=np.float64).reshape(-1)
    y = np.asarray(y, dtype=np.float64).reshape(-1)
    towards, right, up = camera_basis(camera)
    tan_x = math.tan(camera.half_angle)
    tan_y = tan_x * height / width
    D = (towards[None, :]
         + ((2.0 * x / width - 1.0) * tan_x)[:, None] * right[None, :]
         + ((1.0 - 2.0 * y / height) * tan_y)[:, None] * up[None, :])
    V = D / np.linalg.norm(D, axis=1, keepdims=True)
    origin = np.asarray(camera.eye, dtype=np.float64) - np.asarray(centre, dtype=np.float64)
    return origin, V


def pixel_positions(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Image positions of every pixel centre, row-major (row 0 at the top)."""
    X, Y = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    return X.ravel(), Y.ravel()


# ------------------------------------------------------------------ small helpers
def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sum(a * b, axis=-1)


def _unit(v: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _nearest(t: np.ndarray, n: np.ndarray, t_new: np.ndarray, n_new: np.ndarray):
    """Keep the smaller positive t (and its normal); NaN and t <= 0 never win."""
    better = (t_new > 0) & (t_new < t)
    return np.where(better, t_new, t), np.where(better[:, None], n_new, n)


def _ball_roots(f: np.ndarray, d: np.ndarray, r: float):
    """Both parameters t where |f + t·d| = r (f, d of shape (N, k), any |d| > 0), in
    increasing order, NaN where the line misses the ball.

    With u = d/|d| and p = f + b·u the closest point to the centre (b = −f·u), the
    half-chord is h = √((r − |p|)(r + |p|)); the root of larger magnitude is
    b + copysign(h, b), the other is (|f| − r)(|f| + r) / that, free of cancellation.
    """
    L = np.linalg.norm(d, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = d / L[:, None]
        b = -_dot(f, u)
        p = f + b[:, None] * u
        pl = np.linalg.norm(p, axis=-1)
        h = np.sqrt((r - pl) * (r + pl))          # NaN where the line misses
        fl = np.linalg.norm(f, axis=-1)
        big = b + np.copysign(h, b)
        small = (fl - r) * (fl + r) / big
        t0 = np.fmin(big, small) / L
        t1 = np.fmax(big, small) / L
    miss = ~(h >= 0)
    t0[miss] = np.nan
    t1[miss] = np.nan
    return t0, t1


def _quadratic(a: np.ndarray, b_half: np.ndarray, c: np.ndarray):
    """Both real roots of a·t² + 2·b_half·t + c = 0 (NaN where none), written as
    q = −(b_half + copysign(√Δ, b_half)), roots q/a and c/q; a = 0 leaves the linear
    root c/q (the other is ±inf)."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        disc = b_half * b_half - a * c
        q = -(b_half + np.copysign(np.sqrt(disc), b_half))
        return q / a, c / q


# ------------------------------------------------------------- analytic shapes
def _hit_sphere(center, radius, o, d):
    f = o - center
    t0, t1 = _ball_roots(f, d, radius)
    t = np.where(t0 > 0, t0, np.where(t1 > 0, t1, np.inf))
    p = f + np.where(np.isfinite(t), t, 0.0)[:, None] * d
    return t, _unit(p)


def _hit_ellipsoid(center, radii, o, d):
    # The unit sphere in coordinates scaled by 1/radii: the same t.
    f = (o - center) / radii
    t0, t1 = _ball_roots(f, d / radii, 1.0)
    t = np.where(t0 > 0, t0, np.where(t1 > 0, t1, np.inf))
    p = (o - center) + np.where(np.isfinite(t), t, 0.0)[:, None] * d
    return t, _unit(p / (radii * radii))


def _hit_plane(point, normal, o, d):
    normal = _unit(np.asarray(normal, dtype=np.float64))
    with np.errstate(invalid="ignore", divide="ignore"):
        t = _dot(point - o, normal) / _dot(d, normal)
    t = np.where(t > 0, t, np.inf)
    t[~np.isfinite(t)] = np.inf
    return t, np.broadcast_to(normal, d.shape)


def _hit_box(lo, hi, o, d):
    """Slabs. The normal is the entry face's (or, from inside, the exit face's)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        ta = (lo - o) / d
        tb = (hi - o) / d
    # A ray parallel to a slab (d_k = 0) is inside it for every t or for none.
    parallel = d == 0
    within = (o >= lo) & (o <= hi)
    t_in = np.where(parallel, np.where(within, -np.inf, np.inf), np.minimum(ta, tb))
    t_out = np.where(parallel, np.where(within, np.inf, -np.inf), np.maximum(ta, tb))
    k_in = np.argmax(t_in, axis=1)
    k_out = np.argmin(t_out, axis=1)
    rows = np.arange(len(d))
    near = t_in[rows, k_in]
    far = t_out[rows, k_out]
    hit = (near <= far) & (far > 0)
    entering = near > 0
    t = np.where(hit, np.where(entering, near, far), np.inf)
    k = np.where(entering, k_in, k_out)
    sign = np.sign(d[rows, k]) * np.where(entering, -1.0, 1.0)
    n = np.zeros_like(d)
    n[rows, k] = sign
    return t, n


def _rim(f: np.ndarray, t: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The rounding of a computed point f + t·d (8 ulps of |f| + |t·d|): cylinder and
    cone rims are widened by it on both their faces, so that a ray entering through a
    rim meets one of them instead of slipping in to the far wall."""
    with np.errstate(invalid="ignore", over="ignore"):
        return 2.0 ** -49 * (np.abs(f).max(axis=1) + np.abs(t) * np.abs(d).max(axis=1))


def _hit_cylinder(center, radius, height, o, d):
    f = o - center
    h2 = 0.5 * height
    n_rays = len(d)
    t = np.full(n_rays, np.inf)
    nrm = np.zeros((n_rays, 3))
    # the side: the circle problem in x, z
    t0, t1 = _ball_roots(f[:, [0, 2]], d[:, [0, 2]], radius)
    for ts in (t0, t1):
        y = f[:, 1] + ts * d[:, 1]
        ts = np.where(np.abs(y) <= h2 + _rim(f, ts, d), ts, np.nan)
        p = f + np.nan_to_num(ts)[:, None] * d
        side_n = _unit(p * np.array([1.0, 0.0, 1.0]))
        t, nrm = _nearest(t, nrm, ts, side_n)
    # the caps y = ±h/2
    with np.errstate(invalid="ignore", divide="ignore"):
        for y, ny in ((-h2, -1.0), (h2, 1.0)):
            tc = (y - f[:, 1]) / d[:, 1]
            x = f[:, 0] + tc * d[:, 0]
            z = f[:, 2] + tc * d[:, 2]
            tc = np.where(x * x + z * z <= (radius + _rim(f, tc, d)) ** 2, tc, np.nan)
            t, nrm = _nearest(t, nrm, tc, np.broadcast_to([0.0, ny, 0.0], d.shape))
    return t, nrm


def _hit_cone(center, radius, height, o, d):
    """Side: X² + Z² = k²(h/2 − Y)², −h/2 ≤ Y ≤ h/2 (Y = y − cy, k = r/h); base cap
    at Y = −h/2. Outward normal ∝ the gradient (X, k²(h/2 − Y), Z)."""
    f = o - center
    k2 = (radius / height) ** 2
    top = 0.5 * height
    n_rays = len(d)
    t = np.full(n_rays, np.inf)
    nrm = np.zeros((n_rays, 3))
    g = top - f[:, 1]                      # h/2 − Y at t = 0; decreases by d_y per unit t
    a = d[:, 0] ** 2 + d[:, 2] ** 2 - k2 * d[:, 1] ** 2
    b_half = f[:, 0] * d[:, 0] + f[:, 2] * d[:, 2] + k2 * g * d[:, 1]
    c = f[:, 0] ** 2 + f[:, 2] ** 2 - k2 * g * g
    for ts in _quadratic(a, b_half, c):
        Y = f[:, 1] + ts * d[:, 1]
        ts = np.where((Y >= -top - _rim(f, ts, d)) & (Y <= top), ts, np.nan)
        p = f + np.nan_to_num(ts, posinf=0.0, neginf=0.0)[:, None] * d
        grad = np.stack([p[:, 0], k2 * (top - p[:, 1]), p[:, 2]], axis=1)
        t, nrm = _nearest(t, nrm, ts, _unit(grad))
    with np.errstate(invalid="ignore", divide="ignore"):
        tc = (-top - f[:, 1]) / d[:, 1]
        x = f[:, 0] + tc * d[:, 0]
        z = f[:, 2] + tc * d[:, 2]
    tc = np.where(x * x + z * z <= (radius + _rim(f, tc, d)) ** 2, tc, np.nan)
    t, nrm = _nearest(t, nrm, tc, np.broadcast_to([0.0, -1.0, 0.0], d.shape))
    return t, nrm


def _hit_polygon(vertices, normal, o, d):
    """The plane through the vertices' mean, then the even-odd crossing rule in the
    2-D projection that drops the normal's dominant axis."""
    normal = _unit(np.asarray(normal, dtype=np.float64))
    t, _ = _hit_plane(vertices.mean(axis=0), normal, o, d)
    p = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d
    keep = [k for k in range(3) if k != int(np.argmax(np.abs(normal)))]
    px, py = p[:, keep[0]], p[:, keep[1]]
    inside = np.zeros(len(d), dtype=bool)
    ring = vertices[:, keep]
    for (ax, ay), (bx, by) in zip(ring, np.roll(ring, -1, axis=0), strict=True):
        if ay == by:  # a horizontal edge is never crossed by the rule below
            continue
        straddles = (ay > py) != (by > py)
        x_cross = ax + (py - ay) * (bx - ax) / (by - ay)
        inside ^= straddles & (px < x_cross)
    return np.where(inside, t, np.inf), np.broadcast_to(normal, d.shape)


def _hit_triangle_shape(v, o, d):
    t, _, _, fn = watertight(np.asarray(v, dtype=np.float64)[None], o, d)
    return t, fn


def _hit_transformed(shape, matrix, o, d):
    """In object space: o' = A⁻¹(o − b), d' = A⁻¹d keep the same t; normals by A⁻ᵀ."""
    M = np.asarray(matrix, dtype=np.float64)
    Ainv = np.linalg.inv(M[:3, :3])
    t, n_obj = hit_shape(shape, (o - M[:3, 3]) @ Ainv.T, d @ Ainv.T)
    return t, _unit(n_obj @ Ainv)


def hit_shape(shape, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest t > 0 (inf at a miss) and the outward unit normal there of one analytic
    shape, read from its parameters (see the module docstring). ``o`` is (3,) or
    (N, 3), ``d`` (N, 3), any length."""
    d = np.asarray(d, dtype=np.float64)
    o = np.broadcast_to(np.asarray(o, dtype=np.float64), d.shape)
    kind = type(shape).__name__
    if kind == "Sphere":
        return _hit_sphere(shape.center, shape.radius, o, d)
    if kind == "Ellipsoid":
        return _hit_ellipsoid(shape.center, shape.radii, o, d)
    if kind == "Plane":
        return _hit_plane(shape.point, shape.n, o, d)
    if kind == "Box":
        return _hit_box(shape.lo, shape.hi, o, d)
    if kind == "Cylinder":
        return _hit_cylinder(shape.center, shape.radius, shape.height, o, d)
    if kind == "Cone":
        return _hit_cone(shape.center, shape.radius, shape.height, o, d)
    if kind == "Polygon":
        return _hit_polygon(shape.vertices, shape.n, o, d)
    if kind == "Triangle":
        return _hit_triangle_shape(shape.v, o, d)
    if kind == "Transformed":
        return _hit_transformed(shape.shape, shape.matrix, o, d)
    raise TypeError(f"the reference tracer does not know the shape {kind}")


# ---------------------------------------------------------------- triangles
def _shear(d: np.ndarray):
    """Per-ray constants of the watertight test: the axis permutation (kx, ky, kz),
    kz the dominant axis of d (kx, ky swapped where d_kz < 0 to keep the winding),
    and the shear Sx = d_kx/d_kz, Sy = d_ky/d_kz, Sz = 1/d_kz."""
    kz = np.argmax(np.abs(d), axis=1)
    kx = (kz + 1) % 3
    ky = (kx + 1) % 3
    rows = np.arange(len(d))
    dz = d[rows, kz]
    flip = dz < 0
    kx, ky = np.where(flip, ky, kx), np.where(flip, kx, ky)
    with np.errstate(invalid="ignore", divide="ignore"):
        return kx, ky, kz, d[rows, kx] / dz, d[rows, ky] / dz, 1.0 / dz


def _woop_block(tri, o, shear):
    """Watertight test of every ray (R) against every triangle (T) of a block:
    (t, u, v, w) of shape (R, T) with t = inf where there is no hit, and barycentric
    weights u, v, w of the triangle's vertices 0, 1, 2."""
    kx, ky, kz, Sx, Sy, Sz = shear
    rows = np.arange(len(o))
    ox, oy, oz = o[rows, kx][:, None], o[rows, ky][:, None], o[rows, kz][:, None]
    xs, ys, zs = [], [], []
    for k in range(3):
        col = tri[:, k, :].T                 # (3, T): vertex k's coordinates by axis
        Pz = col[kz] - oz                    # (R, T): vertex k relative to the origin
        xs.append((col[kx] - ox) - Sx[:, None] * Pz)
        ys.append((col[ky] - oy) - Sy[:, None] * Pz)
        zs.append(Sz[:, None] * Pz)
    (Ax, Bx, Cx), (Ay, By, Cy), (Az, Bz, Cz) = xs, ys, zs
    U = Cx * By - Cy * Bx
    V = Ax * Cy - Ay * Cx
    W = Bx * Ay - By * Ax
    inside = ((U >= 0) & (V >= 0) & (W >= 0)) | ((U <= 0) & (V <= 0) & (W <= 0))
    det = U + V + W
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (U * Az + V * Bz + W * Cz) / det
        hit = inside & (det != 0) & (t > 0) & np.isfinite(t)
        return np.where(hit, t, np.inf), U / det, V / det, W / det


def coherent_order(d: np.ndarray) -> np.ndarray:
    """An order of rays that puts similar directions together: the Morton (Z-order)
    code of the unit directions quantised to 2⁷ steps per axis."""
    q = np.clip(((np.nan_to_num(d) + 1.0) * 64.0).astype(np.int64), 0, 127)
    code = np.zeros(len(d), dtype=np.int64)
    for bit in range(7):
        for axis in range(3):
            code |= ((q[:, axis] >> bit) & 1) << (3 * bit + axis)
    return np.argsort(code, kind="stable")


def _cone_of(o: np.ndarray, d: np.ndarray):
    """A ball (centre, radius) around the origins and a cone (unit axis, half-angle)
    around the unit directions of a chunk of rays; half-angle π where none fits."""
    oc = o.mean(axis=0)
    ro = float(np.max(np.linalg.norm(o - oc, axis=1)))
    axis = d.mean(axis=0)
    la = np.linalg.norm(axis)
    if not la > 0.1:
        return oc, ro, axis, math.pi
    axis = axis / la
    cos_min = float(np.min(d @ axis))
    return oc, ro, axis, math.acos(max(-1.0, min(1.0, cos_min)))


def watertight(tri: np.ndarray, o: np.ndarray, d: np.ndarray):
    """Nearest hit of rays over triangles (T, 3, 3) by brute force, watertight
    (Woop, Benthin & Wald 2013) in float64, two-sided.

    Returns (t (N,), face (N,) int64, barycentrics (N, 3), face normal (N, 3)):
    t = inf and face = −1 at a miss; at equal t the lower face index wins; the face
    normal is the unit (v1 − v0) × (v2 − v0). Triangles with a non-finite vertex or
    no area are never hit.
    """
    d = np.asarray(d, dtype=np.float64)
    N = len(d)
    o = np.ascontiguousarray(np.broadcast_to(np.asarray(o, dtype=np.float64), d.shape))
    tri = np.asarray(tri, dtype=np.float64)
    good = np.all(np.isfinite(tri), axis=(1, 2))
    with np.errstate(invalid="ignore", over="ignore"):
        fn_all = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        area = np.linalg.norm(fn_all, axis=1)
    good &= (area > 0) & np.isfinite(area)
    ids = np.nonzero(good)[0]
    tri = tri[ids]
    centroid = tri.mean(axis=1)
    rt = np.max(np.linalg.norm(tri - centroid[:, None, :], axis=2), axis=1)
    best_t = np.full(N, np.inf)
    best_f = np.full(N, -1, dtype=np.int64)
    bary = np.zeros((N, 3))
    ok_ray = np.all(np.isfinite(d), axis=1) & np.all(np.isfinite(o), axis=1)
    ok_ray &= np.linalg.norm(d, axis=1) > 0
    order = coherent_order(d)
    order = order[ok_ray[order]]
    for start in range(0, len(order), _RAY_CHUNK):
        r = np.sort(order[start:start + _RAY_CHUNK])
        if len(r) == 0 or len(tri) == 0:
            continue
        dr = d[r] / np.linalg.norm(d[r], axis=1, keepdims=True)
        oc, ro, axis, half = _cone_of(o[r], dr)
        cand = np.arange(len(tri))
        if half < 0.5 * math.pi:
            w = centroid - oc
            dist = np.linalg.norm(w, axis=1)
            reach = (rt + ro) * (1.0 + 1e-6) + 1e-9 * (dist + np.abs(oc).max() + 1.0)
            with np.errstate(invalid="ignore", divide="ignore"):
                ang = np.arccos(np.clip((w @ axis) / dist, -1.0, 1.0))
                spread = np.arcsin(np.clip(reach / dist, 0.0, 1.0))
            cand = np.nonzero((dist <= reach) | (ang <= half + spread + 1e-6))[0]
        if len(cand) == 0:
            continue
        shear = _shear(d[r])
        step = max(1, _PAIR_BLOCK // len(r))
        for c0 in range(0, len(cand), step):
            c = cand[c0:c0 + step]
            t, u, v, w = _woop_block(tri[c], o[r], shear)
            j = np.argmin(t, axis=1)          # first (lowest index) among equal t
            rows = np.arange(len(r))
            tj = t[rows, j]
            better = tj < best_t[r]
            sel = r[better]
            best_t[sel] = tj[better]
            best_f[sel] = ids[c[j[better]]]
            bary[sel] = np.stack([u[rows, j], v[rows, j], w[rows, j]], axis=1)[better]
    fn = np.zeros((N, 3))
    hit = best_f >= 0
    fn[hit] = fn_all[best_f[hit]] / area[best_f[hit], None]
    return best_t, best_f, bary, fn


def vertex_normals(mesh) -> np.ndarray:
    """(V, 3) unit vertex normals of a mesh (``.vertices``, ``.faces``,
    ``.file_normals``): the file's where it has them, else (the scene format's rule) the
    angle-weighted sum of the adjacent faces' unit normals, the corner angle taken
    as atan2(|a × b|, a·b)."""
    if getattr(mesh, "file_normals", None) is not None:
        return np.asarray(mesh.file_normals, dtype=np.float64)
    tri = mesh.vertices[mesh.faces]
    fn = _unit(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))
    out = np.zeros_like(mesh.vertices, dtype=np.float64)
    for k in range(3):
        a = tri[:, (k + 1) % 3] - tri[:, k]
        b = tri[:, (k + 2) % 3] - tri[:, k]
        angle = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), _dot(a, b))
        np.add.at(out, mesh.faces[:, k], fn * angle[:, None])
    return _unit(out)


# -------------------------------------------------------------------- the scene
@dataclass
class RefHits:
    """Reference hits of N rays: ``t`` float64 (inf at a miss), ``ids`` int64 primitive
    id (−1 at a miss), ``geometric`` and ``shading`` outward unit normals (N, 3)
    float64 (0 at a miss; not turned to the viewer)."""

    t: np.ndarray
    ids: np.ndarray
    geometric: np.ndarray
    shading: np.ndarray


def trace(scene, o: np.ndarray, d: np.ndarray, smooth: bool = True) -> RefHits:
    """Nearest hits of rays in centred coordinates over every primitive of ``scene``.

    ``o`` is (3,) or (N, 3), ``d`` (N, 3) (normalised here). ``smooth`` interpolates
    the mesh's vertex normals (the file's, or angle-weighted) with the barycentrics,
    else the shading normal of a mesh is its face normal.
    """
    d = np.asarray(d, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
    N = len(d)
    o = np.broadcast_to(np.asarray(o, dtype=np.float64), d.shape)
    prims = [(int(pid), "shape", s) for pid, s in zip(scene.shape_ids, scene.shapes, strict=True)]
    prims += [(int(pid), "mesh", m) for pid, m in zip(scene.mesh_ids, scene.meshes, strict=True)]
    prims.sort(key=lambda p: p[0])
    t = np.full(N, np.inf)
    ids = np.full(N, -1, dtype=np.int64)
    ng = np.zeros((N, 3))
    ns = np.zeros((N, 3))
    for pid, kind, prim in prims:
        if kind == "shape":
            tk, nk = hit_shape(prim, o, d)
            sk = nk
        else:
            tri = prim.vertices[prim.faces]
            tk, face, bary, nk = watertight(tri, o, d)
            sk = nk
            hit = face >= 0
            if smooth and hit.any():
                vn = vertex_normals(prim)[prim.faces[face[hit]]]      # (h, 3, 3)
                s = np.einsum("hk,hkc->hc", bary[hit], vn)
                ls = np.linalg.norm(s, axis=1)
                s = np.where(ls[:, None] > 0, s / np.where(ls > 0, ls, 1.0)[:, None], nk[hit])
                sk = nk.copy()
                sk[hit] = s
        better = tk < t        # strict: at equal t the earlier (lower) id stays
        t[better] = tk[better]
        ids[better] = pid
        ng[better] = nk[better]
        ns[better] = sk[better]
    return RefHits(t, ids, ng, ns)


@dataclass
class ReferenceImage:
    """A reference render: ``t`` (H, W) float64 (inf at a miss), ``ids`` (H, W) int32
    (−1 at a miss), ``normals`` (H, W, 3) float64 shading normal turned to face the
    viewer (N·V ≤ 0; 0 at a miss), ``geometric`` (H, W, 3) outward geometric normal."""

    t: np.ndarray
    ids: np.ndarray
    normals: np.ndarray
    geometric: np.ndarray


def render(scene, camera, width: int, height: int, smooth: bool = True) -> ReferenceImage:
    """Reference t, ids and normals of a W×H image (the scene format's conventions)."""
    o, d = camera_rays(camera, width, height, *pixel_positions(width, height), scene.centre)
    h = trace(scene, o, d, smooth)
    n = h.shading.copy()
    n[_dot(n, d) > 0] *= -1.0
    return ReferenceImage(h.t.reshape(height, width), h.ids.reshape(height, width).astype(np.int32),
                          n.reshape(height, width, 3), h.geometric.reshape(height, width, 3))


# ------------------------------------------------------------- backward error
def perpendicular_frame(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (N, 3) each, orthogonal to each other and to the unit d."""
    helper = np.where((np.abs(d[:, 0]) < 0.9)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    e1 = _unit(np.cross(d, helper))
    return e1, np.cross(d, e1)


def lit(scene, o: np.ndarray, d: np.ndarray, towards_light: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ids, lit) of primary rays under one directional light: ``lit`` where the ray
    hits a surface whose face normal, turned to the viewer, faces the unit vector
    ``towards_light`` (N·L > 0) and a shadow ray towards the light meets nothing.

    The shadow ray leaves the hit point moved along the geometric normal, to the
    light's side, by 2⁻³⁰·(|p| + |o| + t): far beyond float64 rounding, far below any
    feature of the test scenes."""
    d = np.asarray(d, dtype=np.float64)
    o = np.broadcast_to(np.asarray(o, dtype=np.float64), d.shape)
    h = trace(scene, o, d, smooth=False)
    hit = h.ids >= 0
    n = np.where((_dot(h.shading, d) > 0)[:, None], -h.shading, h.shading)
    facing = hit & (_dot(n, towards_light) > 0)
    k = np.nonzero(facing)[0]
    p = o[k] + h.t[k, None] * d[k]
    ng = h.geometric[k]
    side = np.where(_dot(ng, towards_light) >= 0, 1.0, -1.0)
    off = 2.0 ** -30 * (np.abs(p).max(axis=1) + np.abs(o[k]).max(axis=1) + h.t[k])
    shadow = trace(scene, p + (side * off)[:, None] * ng, np.broadcast_to(towards_light, p.shape))
    out = np.zeros(len(d), dtype=bool)
    out[k] = ~np.isfinite(shadow.t)
    return h.ids, out


def lateral_distance(scene, o: np.ndarray, d: np.ndarray, want_ids: np.ndarray, scale: np.ndarray,
                     ladder=tuple(2.0 ** (k / 2) for k in range(-12, 25)), answer=None) -> np.ndarray:
    """How far a ray must be moved sideways for the reference to agree with an answer.

    For each ray (o, d) (centred, d unit) and wanted answer — by default the
    primitive id (−1 = a miss) — the smallest δ = scale·ladder[k] such that the
    reference, with the ray's origin moved by δ in one of eight directions
    perpendicular to d, gives ``want_ids``. ``answer(o, d)`` may replace the
    reference's ids with another per-ray answer (e.g. an id and a lit flag as one
    integer). The result is in units of ``scale`` (inf where no step of the ladder
    agrees). A ray that must be moved by less than a float32 rounding of its
    coordinates to agree passes within that distance of an edge, a silhouette or a
    shadow's edge: its disagreement is rounding, not a crack.
    """
    if answer is None:
        def answer(oo, dd):
            return trace(scene, oo, dd).ids
    d = np.asarray(d, dtype=np.float64)
    n = len(d)
    o = np.broadcast_to(np.asarray(o, dtype=np.float64), d.shape)
    e1, e2 = perpendicular_frame(d)
    angles = np.arange(8) * (math.pi / 4)
    dirs = np.cos(angles)[None, :, None] * e1[:, None, :] + np.sin(angles)[None, :, None] * e2[:, None, :]
    out = np.full(n, np.inf)
    todo = np.arange(n)
    for step in ladder:
        if len(todo) == 0:
            break
        shift = (scale[todo] * step)[:, None, None] * dirs[todo]          # (m, 8, 3)
        oo = (o[todo][:, None, :] + shift).reshape(-1, 3)
        dd = np.repeat(d[todo], 8, axis=0)
        got = answer(oo, dd).reshape(-1, 8)
        agree = np.any(got == want_ids[todo][:, None], axis=1)
        out[todo[agree]] = step
        todo = todo[~agree]
    return out


# ---------------------------------------------------------------- comparison
#: rays whose incidence cosine |n·V| is below this are near-tangent: their t is
#: ill-conditioned (its error grows like 1/cos), so they are counted apart
NEAR_TANGENT_COS = 1e-3


@dataclass
class Agreement:
    """The fast path against the reference on one image (all arrays per pixel, flat).

    ``ids_ref``/``ids_fast`` primitive ids (−1 at a miss); ``rel_t`` |t_fast − t_ref|
    / t_ref where both hit the same primitive (NaN elsewhere); ``angle`` the angle in
    radians between the two viewer-facing shading normals there; ``mesh`` whether the
    reference hit is a mesh; ``tangent`` whether the ray is near-tangent
    (|n·V| < NEAR_TANGENT_COS); ``disagree`` the flat indices of pixels whose ids
    differ and ``lateral`` their lateral distance (``lateral_distance``) in units of
    a float32 rounding of their coordinates, U32·(|eye| + t).
    """

    ids_ref: np.ndarray
    ids_fast: np.ndarray
    rel_t: np.ndarray
    angle: np.ndarray
    mesh: np.ndarray
    tangent: np.ndarray
    disagree: np.ndarray
    lateral: np.ndarray

    @property
    def rays(self) -> int:
        return len(self.ids_ref)

    @property
    def hit_miss_disagreements(self) -> int:
        return int(np.count_nonzero((self.ids_ref >= 0) != (self.ids_fast >= 0)))


def normal_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in radians between unit vectors (…, 3), accurate near 0 (2·asin(|a−b|/2))."""
    a = _unit(np.asarray(a, dtype=np.float64))
    b = _unit(np.asarray(b, dtype=np.float64))
    return 2.0 * np.arcsin(np.clip(0.5 * np.linalg.norm(a - b, axis=-1), 0.0, 1.0))


def compare(scene, camera, width: int, height: int, fast, smooth: bool = True) -> Agreement:
    """Compare a fast render ``fast`` (anything with ``t``, ``ids``, ``normals`` of a
    W×H image, e.g. ``raycaster.render.RenderResult``) with the reference."""
    ref = render(scene, camera, width, height, smooth)
    ids_r = ref.ids.reshape(-1).astype(np.int64)
    ids_f = np.asarray(fast.ids).reshape(-1).astype(np.int64)
    t_r = ref.t.reshape(-1)
    t_f = np.asarray(fast.t, dtype=np.float64).reshape(-1)
    same = (ids_r == ids_f) & (ids_r >= 0)
    rel = np.full(len(ids_r), np.nan)
    rel[same] = np.abs(t_f[same] - t_r[same]) / t_r[same]
    angle = np.full(len(ids_r), np.nan)
    nf = np.asarray(fast.normals, dtype=np.float64).reshape(-1, 3)
    angle[same] = normal_angle(nf[same], ref.normals.reshape(-1, 3)[same])
    o, d = camera_rays(camera, width, height, *pixel_positions(width, height), scene.centre)
    cos_inc = np.abs(_dot(ref.geometric.reshape(-1, 3), d))
    mesh = np.isin(ids_r, np.asarray(scene.mesh_ids, dtype=np.int64)) & (ids_r >= 0)
    disagree = np.nonzero(ids_r != ids_f)[0]
    lateral = np.zeros(0)
    if len(disagree):
        tt = np.fmin(t_r[disagree], t_f[disagree])
        scale = U32 * (np.linalg.norm(o) + tt)
        lateral = lateral_distance(scene, o, d[disagree], ids_f[disagree], scale)
    return Agreement(ids_r, ids_f, rel, angle, mesh, (ids_r >= 0) & (cos_inc < NEAR_TANGENT_COS),
                     disagree, lateral)
