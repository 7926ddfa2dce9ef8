"""The analytic primitives compiled: one small intersection function per primitive and
ray, the normal at a hit, and the dispatch over a flat table of a scene's shapes.

Each function is ``raycaster.shapes``' numpy formula for one ray, operation for
operation in the same order, in float64 and without fastmath, so its t (and normal) is
that of ``Shape.intersect`` (``Shape.normal``) bit for bit: the sphere in the
cancellation-free form of Ray Tracing Gems ch. 7 (roots c/q and q, ``copysign`` so
that b = 0 is no special case), cylinder and cone rims widened by the same slack so
that no ray slips between side and cap, the watertight triangle (Woop, Benthin & Wald),
polygons by the even-odd rule. A miss is ``inf``; a hit t > 0.

Rays are 3-tuples of float64, ``o`` the origin and ``d`` the unit direction, in the
scene's centred coordinates, as everywhere in the core.

The table (``ShapeTable``, built by numpy: ``raycaster.shapearrays.shape_table``,
``Scene.table``) is what a kernel needs of ``Scene.shapes``, row k for shape k:

* ``kind`` (S,) int8: the primitive's code (``SPHERE`` ... ``POLYGON``); for a
  transformed shape the code of the shape inside;
* ``params`` (S, PARAMS) float64: the primitive's numbers, as its object keeps them
  (columns below, unused ones 0);
* ``xform`` (S,) int32: the row of a transformed shape in ``transforms``, else −1;
* ``transforms`` (X, 3, 4) float64: [inverse of the linear part | the translation],
  applied as ``Transformed`` does: inverse · (o − translation);
* ``vstart`` (S + 1,) int64 and ``verts`` (V, 2) float64: a polygon's vertices
  projected to the plane of its two kept axes, rows vstart[k]:vstart[k + 1];
* ``ids`` (S,) int64 primitive ids (ties go to the lower), ``material`` (S,) int64
  (the scene's material rows, the default resolved), ``convex`` (S,) bool.

``params`` columns by kind::

    SPHERE     centre(0:3) radius(3)
    PLANE      point(0:3) normal(3:6)
    TRIANGLE   v0(0:3) v1(3:6) v2(6:9) normal(9:12) degenerate(12)
    BOX        lo(0:3) hi(3:6) centre(6:9) half-size(9:12)
    CYLINDER   centre(0:3) radius(3) height(4)
    CONE       apex(0:3) r/h(3) height(4) radius(5) cos of the half-angle(6)
    ELLIPSOID  centre(0:3) semi-axes(3:6)
    POLYGON    normal(0:3) origin(3:6) the two kept axes(6, 7)
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .jit import helper, jit
from .maths import greater, lesser

#: the decorator of the per-ray functions: IEEE division (x/0 is ±inf or NaN, as numpy
#: computes it, not Python's ZeroDivisionError), and no reference counting. They
#: allocate nothing and return only numbers, so their arrays need no counts; with counts,
#: every call receiving the table (a tuple of arrays) pays an atomic increment and
#: decrement per array (numba's pruning leaves them in branching functions), which cost
#: two thirds of a walk's time. Called only from compiled code, so without the wrapper
#: through which Python calls a function (``jit.helper``).
kernel = jit(error_model="numpy", _nrt=False, no_cpython_wrapper=True)
#: the same, inlined by numba into the caller: the dispatch over the table, whose
#: arguments (the table's arrays, passed by value) cost more to pass than a sphere test
inline = jit(error_model="numpy", _nrt=False, inline="always")
#: the same compiled once and inlined by LLVM where it is called (``forceinline``): a
#: function with one or two callers, each of which would otherwise pass the table's
#: arrays at every call
llvm_inline = helper(error_model="numpy")
#: the loops over arrays of rays, called from Python
array_kernel = jit(error_model="numpy")

SPHERE, PLANE, TRIANGLE, BOX, CYLINDER, CONE, ELLIPSOID, POLYGON = range(8)
#: the float64 numbers of a table row
PARAMS = 13
INF = np.inf


class ShapeTable(NamedTuple):
    """The shapes of a scene as flat arrays (the module docstring lists them)."""

    kind: np.ndarray
    params: np.ndarray
    xform: np.ndarray
    transforms: np.ndarray
    vstart: np.ndarray
    verts: np.ndarray
    ids: np.ndarray
    material: np.ndarray
    convex: np.ndarray


def permuted(table: ShapeTable, order: np.ndarray) -> ShapeTable:
    """The table whose row i is row order[i] of ``table`` (``order`` a permutation of its
    rows): the same shapes, ids and materials, a polygon's vertices moved with its row."""
    order = np.asarray(order, dtype=np.int64)
    counts = table.vstart[order + 1] - table.vstart[order]
    vstart = np.zeros(len(order) + 1, np.int64)
    np.cumsum(counts, out=vstart[1:])
    # each new row's vertex rows, old numbering: the start of its run plus 0..count−1
    src = np.repeat(table.vstart[order] - vstart[:-1], counts) + np.arange(vstart[-1])
    return ShapeTable(kind=table.kind[order], params=np.ascontiguousarray(table.params[order]),
                      xform=table.xform[order], transforms=table.transforms, vstart=vstart,
                      verts=np.ascontiguousarray(table.verts[src].reshape(-1, 2)), ids=table.ids[order],
                      material=table.material[order], convex=table.convex[order])


# ------------------------------------------------------ numpy's little helpers
@kernel
def fmin(a, b):  # pragma: no cover - compiled
    """numpy.fmin: the smaller, a NaN ignored."""
    if a != a:
        return b
    if b != b:
        return a
    return a if a < b else b


@kernel
def fmax(a, b):  # pragma: no cover - compiled
    """numpy.fmax: the larger, a NaN ignored."""
    if a != a:
        return b
    if b != b:
        return a
    return a if a > b else b


@kernel
def nearest_positive(t0, t1):  # pragma: no cover - compiled
    """The smaller root that is > 0, else inf (NaN counts as a miss)."""
    lo = fmin(t0, t1)
    hi = fmax(t0, t1)
    if lo > 0:
        return lo
    if hi > 0:
        return hi
    return INF


@kernel
def quadratic_roots(a, b, c, disc):  # pragma: no cover - compiled
    """Both roots of a·t² − 2b·t + c = 0 given disc = b² − a·c: q = b + copysign(√disc, b),
    roots q/a and c/q (a negative disc is taken as 0, a NaN stays NaN)."""
    q = b + math.copysign(math.sqrt(0.0 if disc < 0.0 else disc), b)
    return q / a, c / q


@kernel
def rim_slack(fmax_, t):  # pragma: no cover - compiled
    """4 ulps of max|f| + |t|: how far a computed point f + t·d may lie from the true one."""
    return 2.0 ** -50 * (fmax_ + abs(t))


@kernel
def positive(t, ok):  # pragma: no cover - compiled
    """t where ok and t > 0, else inf."""
    return t if ok and t > 0 else INF


@kernel
def dot(a, b):  # pragma: no cover - compiled
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel
def sub(a, b):  # pragma: no cover - compiled
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@kernel
def unit(v):  # pragma: no cover - compiled
    """v / |v| (shapes.normalize)."""
    n = math.sqrt(dot(v, v))
    return (v[0] / n, v[1] / n, v[2] / n)


# ------------------------------------------------------- one function a shape
@kernel
def sphere(c, r, o, d):  # pragma: no cover - compiled
    """Ray Tracing Gems ch. 7: f = o − c, b = −f·d, D = r² − |f + b·d|²,
    q = b + copysign(√D, b); the roots are c/q and q (c = |f|² − r²)."""
    f = sub(o, c)
    b = -dot(f, d)
    fd = (f[0] + b * d[0], f[1] + b * d[1], f[2] + b * d[2])
    r2 = r * r
    disc = r2 - dot(fd, fd)
    if not disc >= 0.0:
        return INF
    q = b + math.copysign(math.sqrt(disc), b)
    cc = dot(f, f) - r2
    return nearest_positive(cc / q, q)


@kernel
def plane(p, n, o, d):  # pragma: no cover - compiled
    """t = (p − o)·n / d·n, where positive."""
    t = dot(sub(p, o), n) / dot(d, n)
    return t if t > 0 else INF


@kernel
def triangle(v0, v1, v2, o, d):  # pragma: no cover - compiled
    """Watertight (Woop, Benthin & Wald, JCGT 2013): shear the vertices so that the ray
    runs along +z from the origin, then the 2-D edge functions u, v, w; two triangles
    sharing an edge compute it from the same sheared vertices with opposite signs."""
    kz = 0
    if abs(d[1]) > abs(d[kz]):
        kz = 1
    if abs(d[2]) > abs(d[kz]):
        kz = 2
    kx = (kz + 1) % 3
    ky = (kx + 1) % 3
    dz = d[kz]
    if dz < 0:  # keep the winding
        kx, ky = ky, kx
    sx = d[kx] / dz
    sy = d[ky] / dz
    sz = 1.0 / dz
    a = sub(v0, o)
    b = sub(v1, o)
    c = sub(v2, o)
    ax = a[kx] - sx * a[kz]
    ay = a[ky] - sy * a[kz]
    az = sz * a[kz]
    bx = b[kx] - sx * b[kz]
    by = b[ky] - sy * b[kz]
    bz = sz * b[kz]
    cx = c[kx] - sx * c[kz]
    cy = c[ky] - sy * c[kz]
    cz = sz * c[kz]
    u = cx * by - cy * bx
    v = ax * cy - ay * cx
    w = bx * ay - by * ax
    det = u + v + w
    t = (u * az + v * bz + w * cz) / det
    inside = (u >= 0 and v >= 0 and w >= 0) or (u <= 0 and v <= 0 and w <= 0)
    return t if inside and det != 0 and t > 0 else INF


@kernel
def box(lo, hi, o, d):  # pragma: no cover - compiled
    """Slabs: the latest entry and the earliest exit over the three axes; a ray parallel
    to a slab is inside it for all t or for none."""
    tnear = -INF
    tfar = INF
    for k in range(3):
        ok = o[k]
        dk = d[k]
        if dk == 0:
            inside = ok >= lo[k] and ok <= hi[k]
            lo_k = -INF if inside else INF
            hi_k = INF if inside else -INF
        else:
            t1 = (lo[k] - ok) / dk
            t2 = (hi[k] - ok) / dk
            lo_k = fmin(t1, t2)
            hi_k = fmax(t1, t2)
        tnear = greater(tnear, lo_k)
        tfar = lesser(tfar, hi_k)
    t = tnear if tnear > 0 else tfar
    return positive(t, tnear <= tfar)


@kernel
def cylinder(c, r, height, o, d):  # pragma: no cover - compiled
    """Axis along y: the side as the 2-D circle problem in x, z (disc = a·r² − (f × d)²,
    a = dx² + dz², no cancellation), the caps as the planes y = ±h/2, both with the
    rim widened by ``rim_slack``."""
    fx, fy, fz = sub(o, c)
    dx, dy, dz = d
    h2 = 0.5 * height
    a = dx * dx + dz * dz
    b = -(fx * dx + fz * dz)
    cross = fx * dz - fz * dx
    disc = a * r * r - cross * cross
    cc = fx * fx + fz * fz - r * r
    t0, t1 = quadratic_roots(a, b, cc, disc)
    side_ok = disc >= 0 and a > 0
    fm = greater(greater(abs(fx), abs(fy)), abs(fz))
    best = INF
    best = lesser(best, positive(t0, side_ok and abs(fy + t0 * dy) <= h2 + rim_slack(fm, t0)))
    best = lesser(best, positive(t1, side_ok and abs(fy + t1 * dy) <= h2 + rim_slack(fm, t1)))
    for y in (-h2, h2):
        t = (y - fy) / dy
        x = fx + t * dx
        z = fz + t * dz
        rim = r + rim_slack(fm, t)
        best = lesser(best, positive(t, x * x + z * z <= rim * rim))
    return best


@kernel
def cone(apex, k, h, r, o, d):  # pragma: no cover - compiled
    """Axis along y, apex above a base disc of radius r (k = r/h): x² + z² = k²·y² for
    −h ≤ y ≤ 0 about the apex; the discriminant from cross terms of f and d (stable far
    away); a ray parallel to the side has the single root c/q."""
    fx, fy, fz = sub(o, apex)
    dx, dy, dz = d
    k2 = k * k
    a = dx * dx + dz * dz - k2 * dy * dy
    b = -(fx * dx + fz * dz - k2 * fy * dy)
    cc = fx * fx + fz * fz - k2 * fy * fy
    xy = fx * dy - fy * dx
    yz = fy * dz - fz * dy
    zx = fz * dx - fx * dz
    disc = k2 * (xy * xy + yz * yz) - zx * zx
    t0, t1 = quadratic_roots(a, b, cc, disc)
    fm = greater(greater(abs(fx), abs(fy)), abs(fz))
    best = INF
    for t in (t0, t1):
        y = fy + t * dy
        best = lesser(best, positive(t, disc >= 0 and y <= 0 and y >= -h - rim_slack(fm, t)))
    t = (-h - fy) / dy
    x = fx + t * dx
    z = fz + t * dz
    rim = r + rim_slack(fm, t)
    return lesser(best, positive(t, x * x + z * z <= rim * rim))


@kernel
def ellipsoid(c, radii, o, d):  # pragma: no cover - compiled
    """The unit sphere after scaling by 1/radii: the scaled direction renormalised there
    (length s), the sphere's roots, t scaled back by 1/s."""
    f = ((o[0] - c[0]) / radii[0], (o[1] - c[1]) / radii[1], (o[2] - c[2]) / radii[2])
    dd = (d[0] / radii[0], d[1] / radii[1], d[2] / radii[2])
    s = math.sqrt(dot(dd, dd))
    u = (dd[0] / s, dd[1] / s, dd[2] / s)
    b = -dot(f, u)
    fd = (f[0] + b * u[0], f[1] + b * u[1], f[2] + b * u[2])
    disc = 1.0 - dot(fd, fd)
    t0, t1 = quadratic_roots(1.0, b, dot(f, f) - 1.0, disc)
    if not disc >= 0:
        return INF
    return nearest_positive(t0, t1) / s


@kernel
def polygon(n, origin, ax0, ax1, verts, a, b, o, d):  # pragma: no cover - compiled
    """The plane through ``origin`` with normal n, then the even-odd rule in the plane of
    axes ax0, ax1: a crossing per edge (rows a..b−1 of ``verts``, closed) to the right of
    the hit point along a line of constant ax1."""
    t = dot(sub(origin, o), n) / dot(d, n)
    tt = t if abs(t) < INF else 0.0
    px = o[ax0] + tt * d[ax0]
    py = o[ax1] + tt * d[ax1]
    inside = False
    for i in range(a, b):
        j = i + 1 if i + 1 < b else a
        vx = verts[i, 0]
        vy = verts[i, 1]
        wx = verts[j, 0]
        wy = verts[j, 1]
        if (vy > py) != (wy > py):
            xi = vx + (py - vy) * (wx - vx) / (wy - vy)
            if px < xi:
                inside = not inside
    return positive(t, inside and abs(t) < INF)


# ------------------------------------------------------------- the normals
@kernel
def sphere_normal(c, p):  # pragma: no cover - compiled
    return unit(sub(p, c))


@kernel
def box_normal(centre, half, p):  # pragma: no cover - compiled
    """The axis normal of the face nearest to p relative to the half-size, outward."""
    q0 = (p[0] - centre[0]) / half[0]
    q1 = (p[1] - centre[1]) / half[1]
    q2 = (p[2] - centre[2]) / half[2]
    axis, sel = 0, q0
    if abs(q1) > abs(sel):
        axis, sel = 1, q1
    if abs(q2) > abs(sel):
        axis, sel = 2, q2
    s = 1.0 if sel >= 0 else -1.0
    if axis == 0:
        return (s, 0.0, 0.0)
    if axis == 1:
        return (0.0, s, 0.0)
    return (0.0, 0.0, s)


@kernel
def cylinder_normal(c, r, height, p):  # pragma: no cover - compiled
    """Radial on the side, ±y on a cap: whichever surface p is nearer to."""
    q0, q1, q2 = sub(p, c)
    rho = math.sqrt(q0 * q0 + q2 * q2)
    side_dist = abs(rho - r)
    cap_dist = abs(abs(q1) - 0.5 * height)
    if cap_dist <= side_dist or rho == 0:
        return (0.0, 1.0 if q1 >= 0 else -1.0, 0.0)
    return (q0 / rho, 0.0, q2 / rho)


@kernel
def cone_normal(apex, k, h, cos, p):  # pragma: no cover - compiled
    """(x, k·ρ, z) normalised on the side ((0, 1, 0) at the apex), −y on the base:
    whichever surface p is nearer to."""
    q0, q1, q2 = sub(p, apex)
    rho = math.sqrt(q0 * q0 + q2 * q2)
    side_dist = abs(rho + k * q1) * cos
    cap_dist = abs(q1 + h)
    if cap_dist <= side_dist:
        return (0.0, -1.0, 0.0)
    if rho == 0:
        return unit((0.0, 1.0, 0.0))
    return unit((q0, k * rho, q2))


@kernel
def ellipsoid_normal(c, radii, p):  # pragma: no cover - compiled
    """(p − c)/radii², normalised."""
    return unit(((p[0] - c[0]) / (radii[0] * radii[0]), (p[1] - c[1]) / (radii[1] * radii[1]),
                 (p[2] - c[2]) / (radii[2] * radii[2])))


# -------------------------------------------------------------- dispatch
@kernel
def _v3(P, k, i):  # pragma: no cover - compiled
    """(P[k, i], P[k, i + 1], P[k, i + 2]); called with i an int64, not a literal (numba
    compiles a function again for each literal argument)."""
    return (P[k, i], P[k, i + 1], P[k, i + 2])


@inline
def base_hit(table, k, o, d):  # pragma: no cover - compiled
    """t of shape k's own primitive (its transform not applied) on the ray (o, d)."""
    P = table.params
    kind = table.kind[k]
    if kind == SPHERE:
        return sphere(_v3(P, k, np.int64(0)), P[k, 3], o, d)
    if kind == BOX:
        return box(_v3(P, k, np.int64(0)), _v3(P, k, np.int64(3)), o, d)
    if kind == PLANE:
        return plane(_v3(P, k, np.int64(0)), _v3(P, k, np.int64(3)), o, d)
    if kind == TRIANGLE:
        if P[k, 12] != 0.0:  # degenerate: no area, never hit
            return INF
        return triangle(_v3(P, k, np.int64(0)), _v3(P, k, np.int64(3)), _v3(P, k, np.int64(6)), o, d)
    if kind == CYLINDER:
        return cylinder(_v3(P, k, np.int64(0)), P[k, 3], P[k, 4], o, d)
    if kind == CONE:
        return cone(_v3(P, k, np.int64(0)), P[k, 3], P[k, 4], P[k, 5], o, d)
    if kind == ELLIPSOID:
        return ellipsoid(_v3(P, k, np.int64(0)), _v3(P, k, np.int64(3)), o, d)
    if kind == POLYGON:
        return polygon(_v3(P, k, np.int64(0)), _v3(P, k, np.int64(3)), np.int64(P[k, 6]), np.int64(P[k, 7]),
                       table.verts,
                       table.vstart[k], table.vstart[k + 1], o, d)
    return INF


@kernel
def _apply(M, x, v):  # pragma: no cover - compiled
    """The linear part of transform x (its inverse, as stored) applied to v."""
    return (v[0] * M[x, 0, 0] + v[1] * M[x, 0, 1] + v[2] * M[x, 0, 2],
            v[0] * M[x, 1, 0] + v[1] * M[x, 1, 1] + v[2] * M[x, 1, 2],
            v[0] * M[x, 2, 0] + v[1] * M[x, 2, 1] + v[2] * M[x, 2, 2])


@kernel
def _apply_transpose(M, x, v):  # pragma: no cover - compiled
    """The transpose of transform x's stored inverse (the normal matrix) applied to v."""
    return (v[0] * M[x, 0, 0] + v[1] * M[x, 1, 0] + v[2] * M[x, 2, 0],
            v[0] * M[x, 0, 1] + v[1] * M[x, 1, 1] + v[2] * M[x, 2, 1],
            v[0] * M[x, 0, 2] + v[1] * M[x, 1, 2] + v[2] * M[x, 2, 2])


@kernel
def _to_object(M, x, p):  # pragma: no cover - compiled
    """A point into transform x's object space: inverse · (p − translation)."""
    return _apply(M, x, (p[0] - M[x, 0, 3], p[1] - M[x, 1, 3], p[2] - M[x, 2, 3]))


@inline
def hit(table, k, o, d):  # pragma: no cover - compiled
    """t > 0 of the nearest hit of shape k of ``table`` on the ray (o, d) (unit d), inf
    at a miss. A transformed shape is intersected in object space: the ray by the
    inverse transform, its direction renormalised there, t scaled back to world units."""
    x = table.xform[k]
    if x < 0:  # one call of the dispatch, inlined once (t / 1.0 is t, bit for bit)
        oo = o
        du = d
        scale = 1.0
    else:
        M = table.transforms
        dd = _apply(M, x, d)
        scale = math.sqrt(dot(dd, dd))
        oo = _to_object(M, x, o)
        du = (dd[0] / scale, dd[1] / scale, dd[2] / scale)
    return base_hit(table, k, oo, du) / scale


@llvm_inline
def base_normal(table, k, p):  # pragma: no cover - compiled
    """The unit outward normal of shape k's own primitive at a point p on it."""
    P = table.params
    kind = table.kind[k]
    if kind == SPHERE:
        return sphere_normal(_v3(P, k, np.int64(0)), p)
    if kind == BOX:
        return box_normal(_v3(P, k, np.int64(6)), _v3(P, k, np.int64(9)), p)
    if kind == CYLINDER:
        return cylinder_normal(_v3(P, k, np.int64(0)), P[k, 3], P[k, 4], p)
    if kind == CONE:
        return cone_normal(_v3(P, k, np.int64(0)), P[k, 3], P[k, 4], P[k, 6], p)
    if kind == ELLIPSOID:
        return ellipsoid_normal(_v3(P, k, np.int64(0)), _v3(P, k, np.int64(3)), p)
    if kind == TRIANGLE:
        return _v3(P, k, np.int64(9))
    return _v3(P, k, np.int64(0)) if kind == POLYGON else _v3(P, k, np.int64(3))  # polygon, plane


@llvm_inline
def normal(table, k, p):  # pragma: no cover - compiled
    """The unit outward normal (n0, n1, n2) of shape k at the hit point p = o + t·d (as
    ``Scene.normals`` computes it); a transformed shape's by the inverse transpose."""
    x = table.xform[k]
    if x < 0:
        return base_normal(table, k, p)
    M = table.transforms
    return unit(_apply_transpose(M, x, base_normal(table, k, _to_object(M, x, p))))


# ------------------------------------------------------ texture coordinates
@kernel
def _sphere_uv(n0, n1, n2):  # pragma: no cover - compiled
    """(u, v) of the unit sphere's normal n: θ = acos(−n_y), φ = atan2(−n_z, n_x) + π,
    u = φ/2π, v = θ/π."""
    theta = math.acos(lesser(greater(-n1, -1.0), 1.0))
    phi = math.atan2(-n2, n0) + math.pi
    return phi / (2.0 * math.pi), theta / math.pi


@kernel
def _round_uv(d, r, h, ny):  # pragma: no cover - compiled
    """(u, v) of a cylinder's or cone's point at d from its centre (radius r, height
    h): the side by φ as the sphere and by height; a cap (ny = ±1, the normal's y) over
    the square of side 2r, the top seen with −z up, the bottom with +z up."""
    if ny == 0.0:
        return (math.atan2(-d[2], d[0]) + math.pi) / (2.0 * math.pi), (d[1] + h / 2.0) / h
    x = (d[0] + r) / (2.0 * r)
    z = (d[2] + r) / (2.0 * r)
    return x, (1.0 - z if ny > 0 else z)


@kernel
def _box_uv(P, k, p, n):  # pragma: no cover - compiled
    """(u, v) of a box's point on the face of outward normal n: the face [0, 1]², u to
    the right and v up seen from outside (side faces y up; the top seen with −z up, the
    bottom with +z up)."""
    x = (p[0] - P[k, 0]) / (P[k, 3] - P[k, 0])
    y = (p[1] - P[k, 1]) / (P[k, 4] - P[k, 1])
    z = (p[2] - P[k, 2]) / (P[k, 5] - P[k, 2])
    if n[0] != 0.0:
        return (1.0 - z if n[0] > 0 else z), y
    if n[2] != 0.0:
        return (x if n[2] > 0 else 1.0 - x), y
    return x, (1.0 - z if n[1] > 0 else z)


@kernel
def _planar_uv(n, p):  # pragma: no cover - compiled
    """(u, v) in scene units along the two axes other than the normal's largest
    component (the first at a tie), in axis order."""
    a0, a1, a2 = abs(n[0]), abs(n[1]), abs(n[2])
    if a0 >= a1 and a0 >= a2:
        return p[1], p[2]
    if a1 >= a2:
        return p[0], p[2]
    return p[0], p[1]


@kernel
def _triangle_uv(P, k, p):  # pragma: no cover - compiled
    """(b1, b2): the barycentric weights of corners 1 and 2 at p."""
    e1 = (P[k, 3] - P[k, 0], P[k, 4] - P[k, 1], P[k, 5] - P[k, 2])
    e2 = (P[k, 6] - P[k, 0], P[k, 7] - P[k, 1], P[k, 8] - P[k, 2])
    q = (p[0] - P[k, 0], p[1] - P[k, 1], p[2] - P[k, 2])
    d11, d12, d22 = dot(e1, e1), dot(e1, e2), dot(e2, e2)
    dq1, dq2 = dot(q, e1), dot(q, e2)
    den = d11 * d22 - d12 * d12
    return (d22 * dq1 - d12 * dq2) / den, (d11 * dq2 - d12 * dq1) / den


@kernel
def base_uv(table, k, p, centre):  # pragma: no cover - compiled
    """(u, v) of shape k's own primitive at a point p on it, in the primitive's frame
    (``centre`` added where that frame is the scene's: the plane and polygon count in
    scene units)."""
    P = table.params
    kind = table.kind[k]
    if kind == SPHERE:
        r = P[k, 3]
        return _sphere_uv((p[0] - P[k, 0]) / r, (p[1] - P[k, 1]) / r, (p[2] - P[k, 2]) / r)
    if kind == ELLIPSOID:
        return _sphere_uv((p[0] - P[k, 0]) / P[k, 3], (p[1] - P[k, 1]) / P[k, 4], (p[2] - P[k, 2]) / P[k, 5])
    if kind == BOX:
        return _box_uv(P, k, p, base_normal(table, k, p))
    if kind == CYLINDER:
        return _round_uv(sub(p, _v3(P, k, np.int64(0))), P[k, 3], P[k, 4], base_normal(table, k, p)[1])
    if kind == CONE:
        h = P[k, 4]
        c = (P[k, 0], P[k, 1] - 0.5 * h, P[k, 2])
        ny = -1.0 if base_normal(table, k, p)[1] == -1.0 else 0.0
        return _round_uv(sub(p, c), P[k, 5], h, ny)
    if kind == TRIANGLE:
        return _triangle_uv(P, k, p)
    q = (p[0] + centre[0], p[1] + centre[1], p[2] + centre[2])
    return _planar_uv(base_normal(table, k, p), q)


@llvm_inline
def uv(table, k, p, centre):  # pragma: no cover - compiled
    """Texture coordinates (u, v) of shape k at the hit point p (centred coordinates),
    in its own frame: a transformed shape's after the inverse of its transform."""
    x = table.xform[k]
    if x < 0:
        return base_uv(table, k, p, centre)
    return base_uv(table, k, _to_object(table.transforms, x, p), (0.0, 0.0, 0.0))


# ------------------------------------------------------ over arrays of rays
@array_kernel
def hits(table, k, o, d, out):  # pragma: no cover - compiled
    """t of shape k on rays (o[i or 0], d[i]) into out[i] (for tests and tools)."""
    per_ray = o.shape[0] == d.shape[0]
    for i in range(d.shape[0]):
        j = i if per_ray else 0
        out[i] = hit(table, k, (o[j, 0], o[j, 1], o[j, 2]), (d[i, 0], d[i, 1], d[i, 2]))


@array_kernel
def normals(table, k, p, out):  # pragma: no cover - compiled
    """The normals of shape k at points p (N, 3) into out (N, 3) (for tests and tools)."""
    for i in range(p.shape[0]):
        n = normal(table, k, (p[i, 0], p[i, 1], p[i, 2]))
        out[i, 0] = n[0]
        out[i, 1] = n[1]
        out[i, 2] = n[2]


def intersect(table: ShapeTable, k: int, o: np.ndarray, d: np.ndarray) -> np.ndarray:
    """``Shape.intersect`` of shape k through the compiled functions: o (3,) or (N, 3),
    d (N, 3) unit, float64; returns t (N,)."""
    d = np.ascontiguousarray(d, dtype=np.float64).reshape(-1, 3)
    o = np.ascontiguousarray(o, dtype=np.float64).reshape(-1, 3)
    out = np.empty(len(d))
    hits(table, np.int64(k), o, d, out)
    return out


def normal_at(table: ShapeTable, k: int, p: np.ndarray) -> np.ndarray:
    """``Shape.normal`` of shape k at points p (N, 3) through the compiled functions."""
    p = np.ascontiguousarray(p, dtype=np.float64).reshape(-1, 3)
    out = np.empty(p.shape)
    normals(table, np.int64(k), p, out)
    return out
