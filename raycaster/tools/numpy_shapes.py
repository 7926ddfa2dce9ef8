"""The analytic shapes intersected in numpy: the oracle the compiled per-ray functions
(``raycaster.kernels.shapes``) are checked against bit for bit, and what the stability
suite measures the shapes by.

Every ``raycaster.shapes`` object answers two questions here (pbrt's Shape interface,
made numpy), both in float64 and in the scene's centred coordinates:

* ``intersect(shape, o, d)``: the nearest t > 0 along each ray, ``inf`` where it
  misses; ``o`` is (3,) or (N, 3), ``d`` is (N, 3) of unit directions.
* ``normal(shape, p)``: the exact unit outward normal at surface points p (N, 3).

The shapes themselves (their parameters, checks, bounds and moves) live in the core;
the independent reference (``raycaster.tools.reference``) shares none of this.
"""
from __future__ import annotations

import numpy as np

from raycaster import shapes as S

INF = np.inf


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product of (..., 3) arrays (broadcasting), without einsum."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def normalize(v: np.ndarray) -> np.ndarray:
    """v / |v| row by row (NaN where |v| is 0)."""
    n = np.sqrt(dot(v, v))
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / n[..., None]


def nearest_positive(t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
    """The smaller of two roots that is > 0, else inf (NaN counts as a miss)."""
    lo = np.fmin(t0, t1)
    hi = np.fmax(t0, t1)
    return np.where(lo > 0, lo, np.where(hi > 0, hi, INF))


def intersect(shape: S.Shape, o: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The nearest t > 0 of each ray on ``shape`` (inf at a miss): o (3,) or (N, 3), d (N, 3) unit."""
    return _of(_INTERSECT, shape, "intersection")(shape, o, d)


def normal(shape: S.Shape, p: np.ndarray) -> np.ndarray:
    """The unit outward normal of ``shape`` at its surface points p (N, 3)."""
    return _of(_NORMAL, shape, "normal")(shape, p)


def _of(table: dict, shape: S.Shape, what: str):
    """The function of ``table`` for ``shape``'s class or the nearest base class that has one."""
    for cls in type(shape).__mro__:
        if cls in table:
            return table[cls]
    raise TypeError(f"no numpy {what} for {type(shape).__name__}")


# ------------------------------------------------------------------ the sphere
def _sphere(s: S.Sphere, o, d):
    # Ray Tracing Gems ch. 7: with f = o − c and unit d, b = −f·d, D = r² − |f + b·d|²,
    # q = b + copysign(√D, b), and the roots are c/q and q (c = |f|² − r²)
    f = o - s.center
    b = -dot(f, d)
    fd = f + b[..., None] * d
    r2 = s.radius * s.radius
    disc = r2 - dot(fd, fd)
    hit = disc >= 0.0
    q = b + np.copysign(np.sqrt(np.where(hit, disc, 0.0)), b)
    c = dot(f, f) - r2
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = c / q
    t = nearest_positive(t0, q)
    return np.where(hit, t, INF)


def _sphere_normal(s: S.Sphere, p):
    return normalize(p - s.center)


# --------------------------------------------------------- planes and triangles
def _plane(s: S.Plane, o, d):
    denom = dot(d, s.n)
    num = dot(s.point - o, s.n)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / denom
    return np.where(t > 0, t, INF)


def _flat_normal(s, p):
    """A plane's, a triangle's or a polygon's normal: the same everywhere."""
    return np.broadcast_to(s.n, p.shape).copy()


def _triangle(s: S.Triangle, o, d):
    # Watertight, in float64 (Woop, Benthin & Wald, JCGT 2013): shear the vertices
    # so that the ray runs along +z from the origin, then take the 2-D edge
    # functions. Two triangles sharing an edge compute its function from the same
    # two sheared vertices, with exactly opposite signs, so a ray through the edge
    # meets at least one of them (Möller–Trumbore let about 3 % of such rays
    # through: tests/test_stability.py::test_triangles_sharing_an_edge_have_no_crack).
    if s.degenerate:
        return np.full(d.shape[:-1], INF)
    kz = np.argmax(np.abs(d), axis=-1)[..., None]
    kx = (kz + 1) % 3
    ky = (kx + 1) % 3
    dz = np.take_along_axis(d, kz, -1)
    kx, ky = np.where(dz < 0, ky, kx), np.where(dz < 0, kx, ky)  # keep the winding
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        sx = np.take_along_axis(d, kx, -1) / dz
        sy = np.take_along_axis(d, ky, -1) / dz
        sz = 1.0 / dz
        xs, ys, zs = [], [], []
        for vk in s.v:
            p = np.broadcast_to(vk - o, d.shape)
            pz = np.take_along_axis(p, kz, -1)
            xs.append((np.take_along_axis(p, kx, -1) - sx * pz)[..., 0])
            ys.append((np.take_along_axis(p, ky, -1) - sy * pz)[..., 0])
            zs.append((sz * pz)[..., 0])
        (ax, bx, cx), (ay, by, cy), (az, bz, cz) = xs, ys, zs
        u = cx * by - cy * bx
        v = ax * cy - ay * cx
        w = bx * ay - by * ax
        det = u + v + w
        t = (u * az + v * bz + w * cz) / det
    inside = ((u >= 0) & (v >= 0) & (w >= 0)) | ((u <= 0) & (v <= 0) & (w <= 0))
    return np.where(inside & (det != 0) & (t > 0), t, INF)


# ------------------------------------------------------------------ transforms
def _apply(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    """A·v for each row of v (..., 3): three scaled columns, single-threaded (a BLAS
    matmul here is slower on (N, 3) arrays and spins threads inside the workers)."""
    return v[..., 0, None] * A[:, 0] + v[..., 1, None] * A[:, 1] + v[..., 2, None] * A[:, 2]


def _transformed(s: S.Transformed, o, d):
    # in object space: the ray by the inverse transform, t kept in world units along
    # the unit world direction
    oo = _apply(s.inv, o - s.offset)
    dd = _apply(s.inv, d)
    scale = np.sqrt(dot(dd, dd))
    t_obj = intersect(s.shape, oo, dd / scale[..., None])
    return t_obj / scale


def _transformed_normal(s: S.Transformed, p):
    # the object's normal by the inverse transpose
    po = _apply(s.inv, p - s.offset)
    return normalize(_apply(s.normal_matrix, normal(s.shape, po)))


# ------------------------------------------------------------------ the quadrics
def _quadratic_roots(a, b, c, disc):
    """Both roots of a·t² − 2b·t + c = 0 given disc = b² − a·c ≥ 0, without
    cancellation: q = b + copysign(√disc, b), roots q/a and c/q (a may be 0: one root)."""
    q = b + np.copysign(np.sqrt(np.maximum(disc, 0.0)), b)
    with np.errstate(divide="ignore", invalid="ignore"):
        return q / a, c / q


def _rim_slack(fmax: np.ndarray, t: np.ndarray) -> np.ndarray:
    """How far a computed point f + t·d may lie from the true one: 4 ulps of
    max|f| + |t|. The side and cap tests of a cylinder or cone both widen their rim
    by it, so that a ray entering through the rim always meets one of them (without
    it, rounding could reject both and the ray would hit the far wall instead)."""
    return 2.0 ** -50 * (fmax + np.abs(t))


def _finite_or_inf(t: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """t where ok and t > 0 (NaN never passes), else inf."""
    return np.where(ok & (t > 0), t, INF)


def box_normal(p: np.ndarray, centre, half) -> np.ndarray:
    """The outward normal of the box of ``centre`` and ``half`` (its half sizes) at points
    p on it: the axis along which p lies farthest out, in units of the half size."""
    q = (p - centre) / half
    axis = np.argmax(np.abs(q), axis=-1)
    n = np.zeros(p.shape)
    sel = np.take_along_axis(q, axis[..., None], axis=-1)
    np.put_along_axis(n, axis[..., None], np.where(sel >= 0, 1.0, -1.0), axis=-1)
    return n


def _box(s: S.Box, o, d):
    # by slabs
    tnear = tfar = None
    for k in range(3):  # one slab at a time, on 1-D components (4× faster than (N, 3))
        ok, dk = o[..., k], d[..., k]
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (s.lo[k] - ok) / dk
            t2 = (s.hi[k] - ok) / dk
        lo_k, hi_k = np.fmin(t1, t2), np.fmax(t1, t2)
        par = dk == 0
        if par.any():  # parallel to the slab: inside it for all t or for none
            inside = (ok >= s.lo[k]) & (ok <= s.hi[k])
            lo_k = np.where(par, np.where(inside, -INF, INF), lo_k)
            hi_k = np.where(par, np.where(inside, INF, -INF), hi_k)
        tnear = lo_k if tnear is None else np.maximum(tnear, lo_k)
        tfar = hi_k if tfar is None else np.minimum(tfar, hi_k)
    t = np.where(tnear > 0, tnear, tfar)
    return _finite_or_inf(t, tnear <= tfar)


def _box_normal(s: S.Box, p):
    # the axis normal of the face the point is nearest to (relative to the half size)
    return box_normal(p, s.centre, s.half)


def _cylinder(s: S.Cylinder, o, d):
    # the side as the 2-D circle problem in x, z in the cancellation-free form
    # (disc = a·r² − (f × d)², with a = dx² + dz²); the caps as the planes y = cy ± h/2
    f = o - s.center
    fx, fy, fz = f[..., 0], f[..., 1], f[..., 2]
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    r, h2 = s.radius, 0.5 * s.height
    a = dx * dx + dz * dz
    b = -(fx * dx + fz * dz)
    cross = fx * dz - fz * dx
    disc = a * r * r - cross * cross
    c = fx * fx + fz * fz - r * r
    t0, t1 = _quadratic_roots(a, b, c, disc)
    side_ok = (disc >= 0) & (a > 0)
    best = np.full(np.broadcast_shapes(fx.shape, dx.shape), INF)
    fmax = np.maximum(np.maximum(np.abs(fx), np.abs(fy)), np.abs(fz))
    with np.errstate(invalid="ignore", over="ignore"):
        for t in (t0, t1):
            ok = side_ok & (np.abs(fy + t * dy) <= h2 + _rim_slack(fmax, t))
            best = np.minimum(best, _finite_or_inf(t, ok))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for y in (-h2, h2):
            t = (y - fy) / dy
            x, z = fx + t * dx, fz + t * dz
            best = np.minimum(best, _finite_or_inf(t, x * x + z * z <= (r + _rim_slack(fmax, t)) ** 2))
    return best


def _cylinder_normal(s: S.Cylinder, p):
    q = p - s.center
    rho = np.sqrt(q[..., 0] ** 2 + q[..., 2] ** 2)
    side_dist = np.abs(rho - s.radius)
    cap_dist = np.abs(np.abs(q[..., 1]) - 0.5 * s.height)
    n = np.zeros(p.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        n[..., 0] = q[..., 0] / rho
        n[..., 2] = q[..., 2] / rho
    cap = (cap_dist <= side_dist) | (rho == 0)
    n[cap] = 0.0
    n[..., 1] = np.where(cap, np.where(q[..., 1] >= 0, 1.0, -1.0), 0.0)
    return n


def _cone(s: S.Cone, o, d):
    # with f = o − apex and k = r/h the side is x² + z² = k²·y² for −h ≤ y ≤ 0 (apex
    # coordinates); a ray parallel to the side (a = 0) has the single root c/q
    f = o - s.apex
    fx, fy, fz = f[..., 0], f[..., 1], f[..., 2]
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    k2, h = s.k * s.k, s.height
    a = dx * dx + dz * dz - k2 * dy * dy
    b = -(fx * dx + fz * dz - k2 * fy * dy)
    c = fx * fx + fz * fz - k2 * fy * fy
    # b² − a·c by the Lagrange identity of the form diag(1, −k², 1): cross terms
    # of f and d only, so no cancellation of |f|²-sized terms far from the cone
    xy, yz, zx = fx * dy - fy * dx, fy * dz - fz * dy, fz * dx - fx * dz
    disc = k2 * (xy * xy + yz * yz) - zx * zx
    t0, t1 = _quadratic_roots(a, b, c, disc)
    best = np.full(np.broadcast_shapes(fx.shape, dx.shape), INF)
    fmax = np.maximum(np.maximum(np.abs(fx), np.abs(fy)), np.abs(fz))
    with np.errstate(invalid="ignore", over="ignore"):
        for t in (t0, t1):
            y = fy + t * dy
            slack = _rim_slack(fmax, t)
            best = np.minimum(best, _finite_or_inf(t, (disc >= 0) & (y <= 0) & (y >= -h - slack)))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = (-h - fy) / dy
        x, z = fx + t * dx, fz + t * dz
        rim = (s.radius + _rim_slack(fmax, t)) ** 2
    best = np.minimum(best, _finite_or_inf(t, x * x + z * z <= rim))
    return best


def _cone_normal(s: S.Cone, p):
    q = p - s.apex
    rho = np.sqrt(q[..., 0] ** 2 + q[..., 2] ** 2)
    # distances to the side (along its normal) and to the base plane
    side_dist = np.abs(rho + s.k * q[..., 1]) * s._cos
    cap_dist = np.abs(q[..., 1] + s.height)
    n = np.stack([q[..., 0], s.k * rho, q[..., 2]], axis=-1)
    n[rho == 0] = (0.0, 1.0, 0.0)  # the apex
    n = normalize(n)
    n[cap_dist <= side_dist] = (0.0, -1.0, 0.0)
    return n


def _ellipsoid(s: S.Ellipsoid, o, d):
    # the unit sphere after scaling by 1/radii (the direction renormalised there and t
    # scaled back to world units), in the sphere's cancellation-free form
    f = (o - s.center) / s.radii
    dd = d / s.radii
    sc = np.sqrt(dot(dd, dd))
    u = dd / sc[..., None]
    b = -dot(f, u)
    fd = f + b[..., None] * u
    disc = 1.0 - dot(fd, fd)
    t0, t1 = _quadratic_roots(1.0, b, dot(f, f) - 1.0, disc)
    return np.where(disc >= 0, nearest_positive(t0, t1), INF) / sc


def _ellipsoid_normal(s: S.Ellipsoid, p):
    return normalize((p - s.center) / (s.radii * s.radii))


def _polygon(s: S.Polygon, o, d):
    # the plane's t, then inside by the even-odd rule in the polygon's 2-D projection
    denom = dot(d, s.n)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = dot(s.origin - o, s.n) / denom
    p = o + np.where(np.isfinite(t), t, 0.0)[..., None] * d
    px, py = p[..., s._axes[0]], p[..., s._axes[1]]
    inside = np.zeros(px.shape, dtype=bool)
    a = s._2d
    b = np.roll(a, -1, axis=0)
    for (ax, ay), (bx, by) in zip(a, b, strict=True):
        crosses = (ay > py) != (by > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            xi = ax + (py - ay) * (bx - ax) / (by - ay)
        inside ^= crosses & (px < xi)
    return _finite_or_inf(t, inside & np.isfinite(t))


_INTERSECT = {S.Sphere: _sphere, S.Plane: _plane, S.Triangle: _triangle, S.Transformed: _transformed,
              S.Box: _box, S.Cylinder: _cylinder, S.Cone: _cone, S.Ellipsoid: _ellipsoid, S.Polygon: _polygon}
_NORMAL = {S.Sphere: _sphere_normal, S.Plane: _flat_normal, S.Triangle: _flat_normal,
           S.Transformed: _transformed_normal, S.Box: _box_normal, S.Cylinder: _cylinder_normal,
           S.Cone: _cone_normal, S.Ellipsoid: _ellipsoid_normal, S.Polygon: _flat_normal}
