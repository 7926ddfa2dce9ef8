"""Analytic primitives: each a vectorised, float64 ``intersect(origins, dirs) -> t``.

Every shape answers the same four questions (pbrt's Shape interface, made numpy):

* ``intersect(o, d)``: the nearest t > 0 along each ray, ``inf`` where it misses;
  ``o`` is (3,) or (N, 3), ``d`` is (N, 3) of unit directions, both float64.
* ``normal(p)``: the exact unit outward normal at surface points p (N, 3).
* ``bounds()``: the axis-aligned box (lo, hi) around it (``inf`` where unbounded).
* ``shifted(offset)``: the same shape moved by ``offset`` (the scene re-centres every
  shape on its own centre once, so that far-away scenes keep their digits).

All coordinates given to a shape are the scene's centred coordinates.
"""
from __future__ import annotations

import numpy as np

from .camera import vec3

INF = np.inf


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product of (..., 3) arrays (broadcasting), without einsum."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def normalize(v: np.ndarray) -> np.ndarray:
    n = np.sqrt(dot(v, v))
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / n[..., None]


def _fmt(v) -> str:
    """A vector for messages: (1, 2.5, -3)."""
    return "(" + ", ".join(f"{float(x):.6g}" for x in np.asarray(v).reshape(-1)) + ")"


def nearest_positive(t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
    """The smaller of two roots that is > 0, else inf (NaN counts as a miss)."""
    lo = np.fmin(t0, t1)
    hi = np.fmax(t0, t1)
    return np.where(lo > 0, lo, np.where(hi > 0, hi, INF))


class Shape:
    """Base class of the analytic primitives."""

    kind = "shape"
    #: a convex (or planar) shape cannot shadow itself: a ray leaving its surface
    #: on the lit side never meets it again, so shadow rays skip it.
    convex = True

    def __init__(self, material: int = -1):
        self.material = int(material)

    def intersect(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def normal(self, p: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def shifted(self, offset: np.ndarray) -> Shape:
        raise NotImplementedError

    @property
    def bounded(self) -> bool:
        lo, hi = self.bounds()
        return bool(np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(material={self.material})"


class Sphere(Shape):
    """A sphere of radius r about a centre c.

    Intersection in the cancellation-free form of Ray Tracing Gems ch. 7: with
    f = o − c and unit d, b = −f·d, D = r² − |f + b·d|², q = b + copysign(√D, b),
    and the roots are c/q and q (c = |f|² − r²).
    """

    kind = "sphere"

    def __init__(self, center, radius: float, material: int = -1):
        super().__init__(material)
        self.center = np.asarray(center, dtype=np.float64).reshape(3)
        self.radius = float(radius)
        if not np.all(np.isfinite(self.center)) or not np.isfinite(self.radius) or self.radius <= 0:
            raise ValueError(f"sphere needs a finite centre and a positive radius, got {_fmt(self.center)}, {radius}")

    def intersect(self, o, d):
        f = o - self.center
        b = -dot(f, d)
        fd = f + b[..., None] * d
        r2 = self.radius * self.radius
        disc = r2 - dot(fd, fd)
        hit = disc >= 0.0
        q = b + np.copysign(np.sqrt(np.where(hit, disc, 0.0)), b)
        c = dot(f, f) - r2
        with np.errstate(divide="ignore", invalid="ignore"):
            t0 = c / q
        t = nearest_positive(t0, q)
        return np.where(hit, t, INF)

    def normal(self, p):
        return normalize(p - self.center)

    def bounds(self):
        r = np.full(3, self.radius)
        return self.center - r, self.center + r

    def shifted(self, offset):
        return Sphere(self.center + offset, self.radius, self.material)


class Plane(Shape):
    """The infinite plane through ``point`` with unit normal ``normal``."""

    kind = "plane"

    def __init__(self, point, normal, material: int = -1):
        super().__init__(material)
        self.point = np.asarray(point, dtype=np.float64).reshape(3)
        n = np.asarray(normal, dtype=np.float64).reshape(3)
        nn = np.linalg.norm(n)
        if not np.isfinite(nn) or nn == 0 or not np.all(np.isfinite(self.point)):
            raise ValueError(f"plane needs a finite point and a non-zero normal, got {_fmt(self.point)}, {_fmt(n)}")
        self.n = n / nn

    def intersect(self, o, d):
        denom = dot(d, self.n)
        num = dot(self.point - o, self.n)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num / denom
        return np.where(t > 0, t, INF)

    def normal(self, p):
        return np.broadcast_to(self.n, p.shape).copy()

    def bounds(self):
        return np.full(3, -INF), np.full(3, INF)

    def shifted(self, offset):
        return Plane(self.point + offset, self.n, self.material)


class Triangle(Shape):
    """A single triangle (v0, v1, v2); its normal follows the winding, (v1−v0)×(v2−v0)."""

    kind = "tri"

    def __init__(self, v0, v1, v2, material: int = -1):
        super().__init__(material)
        self.v = np.array([v0, v1, v2], dtype=np.float64).reshape(3, 3)
        if not np.all(np.isfinite(self.v)):
            raise ValueError("triangle has a non-finite vertex")
        self.e1 = self.v[1] - self.v[0]
        self.e2 = self.v[2] - self.v[0]
        n = np.cross(self.e1, self.e2)
        nn = np.linalg.norm(n)
        self.degenerate = not nn > 0
        self.n = n / nn if nn > 0 else np.zeros(3)

    def intersect(self, o, d):
        # Watertight, in float64 (Woop, Benthin & Wald, JCGT 2013): shear the vertices
        # so that the ray runs along +z from the origin, then take the 2-D edge
        # functions. Two triangles sharing an edge compute its function from the same
        # two sheared vertices, with exactly opposite signs, so a ray through the edge
        # meets at least one of them (Möller–Trumbore let about 3 % of such rays
        # through: tests/test_stability.py::test_triangles_sharing_an_edge_have_no_crack).
        if self.degenerate:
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
            for vk in self.v:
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

    def normal(self, p):
        return np.broadcast_to(self.n, p.shape).copy()

    def bounds(self):
        return self.v.min(axis=0), self.v.max(axis=0)

    def shifted(self, offset):
        return Triangle(self.v[0] + offset, self.v[1] + offset, self.v[2] + offset, self.material)


def _apply(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    """A·v for each row of v (..., 3): three scaled columns, single-threaded (a BLAS
    matmul here is slower on (N, 3) arrays and spins threads inside the workers)."""
    return v[..., 0, None] * A[:, 0] + v[..., 1, None] * A[:, 1] + v[..., 2, None] * A[:, 2]


class Transformed(Shape):
    """A shape under an affine 4×4 transform (object -> world), intersected in object
    space: the ray by the inverse transform, the normal by the inverse transpose, and t
    kept in world units along the unit world direction. A scaled sphere is an ellipsoid.
    """

    def __init__(self, shape: Shape, matrix):
        super().__init__(shape.material)
        M = np.asarray(matrix, dtype=np.float64).reshape(4, 4)
        if not np.all(np.isfinite(M)):
            raise ValueError("transform has a non-finite entry")
        A = M[:3, :3]
        if abs(np.linalg.det(A)) < 1e-300:
            raise ValueError("transform is singular (it flattens the shape)")
        self.shape = shape
        self.kind = shape.kind
        self.convex = shape.convex
        self.matrix = M
        self.linear = A
        self.offset = M[:3, 3].copy()
        self.inv = np.linalg.inv(A)
        self.normal_matrix = self.inv.T

    def intersect(self, o, d):
        oo = _apply(self.inv, o - self.offset)
        dd = _apply(self.inv, d)
        scale = np.sqrt(dot(dd, dd))
        t_obj = self.shape.intersect(oo, dd / scale[..., None])
        return t_obj / scale

    def normal(self, p):
        po = _apply(self.inv, p - self.offset)
        return normalize(_apply(self.normal_matrix, self.shape.normal(po)))

    def bounds(self):
        lo, hi = self.shape.bounds()
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            return np.full(3, -INF), np.full(3, INF)
        corners = np.array([[(hi if (c >> k) & 1 else lo)[k] for k in range(3)] for c in range(8)])
        w = corners @ self.linear.T + self.offset
        return w.min(axis=0), w.max(axis=0)

    def shifted(self, offset):
        M = self.matrix.copy()
        M[:3, 3] += offset
        return Transformed(self.shape, M)


def transformed(shape: Shape, matrix) -> Shape:
    """``shape`` under ``matrix``: the shape itself for the identity, else Transformed."""
    M = np.asarray(matrix, dtype=np.float64).reshape(4, 4)
    if np.array_equal(M, np.eye(4)):
        return shape
    return Transformed(shape, M)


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


def _positive(value, name: str, kind: str) -> float:
    """``value`` as a positive finite float, or a ValueError naming the shape's parameter."""
    v = float(value)
    if not (np.isfinite(v) and v > 0):
        raise ValueError(f"{kind} needs a positive finite {name}, got {v:g}")
    return v


def box_normal(p: np.ndarray, centre, half) -> np.ndarray:
    """The outward normal of the box of ``centre`` and ``half`` (its half sizes) at points
    p on it: the axis along which p lies farthest out, in units of the half size."""
    q = (p - centre) / half
    axis = np.argmax(np.abs(q), axis=-1)
    n = np.zeros(p.shape)
    sel = np.take_along_axis(q, axis[..., None], axis=-1)
    np.put_along_axis(n, axis[..., None], np.where(sel >= 0, 1.0, -1.0), axis=-1)
    return n


class Box(Shape):
    """An axis-aligned box spanning the min and max of two corners given in any order.

    Intersection by slabs; the normal at a surface point is the axis normal of the
    face the point is nearest to (relative to the half-size), pointing outward.
    """

    kind = "box"

    def __init__(self, lo, hi, material: int = -1):
        super().__init__(material)
        a = vec3(lo, "box corner")
        b = vec3(hi, "box corner")
        self.lo = np.minimum(a, b)
        self.hi = np.maximum(a, b)
        if np.any(self.hi <= self.lo):
            axis = "xyz"[int(np.argmax(self.hi <= self.lo))]
            raise ValueError(f"box has zero extent along {axis}: corners {_fmt(a)}, {_fmt(b)}")
        self.centre = 0.5 * (self.lo + self.hi)
        self.half = 0.5 * (self.hi - self.lo)

    def intersect(self, o, d):
        tnear = tfar = None
        for k in range(3):  # one slab at a time, on 1-D components (4× faster than (N, 3))
            ok, dk = o[..., k], d[..., k]
            with np.errstate(divide="ignore", invalid="ignore"):
                t1 = (self.lo[k] - ok) / dk
                t2 = (self.hi[k] - ok) / dk
            lo_k, hi_k = np.fmin(t1, t2), np.fmax(t1, t2)
            par = dk == 0
            if par.any():  # parallel to the slab: inside it for all t or for none
                inside = (ok >= self.lo[k]) & (ok <= self.hi[k])
                lo_k = np.where(par, np.where(inside, -INF, INF), lo_k)
                hi_k = np.where(par, np.where(inside, INF, -INF), hi_k)
            tnear = lo_k if tnear is None else np.maximum(tnear, lo_k)
            tfar = hi_k if tfar is None else np.minimum(tfar, hi_k)
        t = np.where(tnear > 0, tnear, tfar)
        return _finite_or_inf(t, tnear <= tfar)

    def normal(self, p):
        return box_normal(p, self.centre, self.half)

    def bounds(self):
        return self.lo.copy(), self.hi.copy()

    def shifted(self, offset):
        return Box(self.lo + offset, self.hi + offset, self.material)


class Cylinder(Shape):
    """A capped cylinder: axis along y through ``center``, radius r, spanning cy ± h/2.

    The side is the 2-D circle problem in x, z in the cancellation-free form
    (disc = a·r² − (f × d)², with a = dx² + dz²); the caps are the planes y = cy ± h/2.
    """

    kind = "cylinder"

    def __init__(self, center, radius: float, height: float, material: int = -1):
        super().__init__(material)
        self.center = vec3(center, "cylinder centre")
        self.radius = _positive(radius, "radius", "cylinder")
        self.height = _positive(height, "height", "cylinder")

    def intersect(self, o, d):
        f = o - self.center
        fx, fy, fz = f[..., 0], f[..., 1], f[..., 2]
        dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
        r, h2 = self.radius, 0.5 * self.height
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

    def normal(self, p):
        q = p - self.center
        rho = np.sqrt(q[..., 0] ** 2 + q[..., 2] ** 2)
        side_dist = np.abs(rho - self.radius)
        cap_dist = np.abs(np.abs(q[..., 1]) - 0.5 * self.height)
        n = np.zeros(p.shape)
        with np.errstate(divide="ignore", invalid="ignore"):
            n[..., 0] = q[..., 0] / rho
            n[..., 2] = q[..., 2] / rho
        cap = (cap_dist <= side_dist) | (rho == 0)
        n[cap] = 0.0
        n[..., 1] = np.where(cap, np.where(q[..., 1] >= 0, 1.0, -1.0), 0.0)
        return n

    def bounds(self):
        e = np.array([self.radius, 0.5 * self.height, self.radius])
        return self.center - e, self.center + e

    def shifted(self, offset):
        return Cylinder(self.center + offset, self.radius, self.height, self.material)


class Cone(Shape):
    """A cone: axis along y, base disc of radius r at cy − h/2 (capped), apex at cy + h/2.

    With f = o − apex and k = r/h the side is x² + z² = k²·y² for −h ≤ y ≤ 0 (apex
    coordinates); a ray parallel to the side (a = 0) has the single root c/q. The
    discriminant is formed from cross terms of f and d (stable far from the cone).
    """

    kind = "cone"

    def __init__(self, center, radius: float, height: float, material: int = -1):
        super().__init__(material)
        self.center = vec3(center, "cone centre")
        self.radius = _positive(radius, "radius", "cone")
        self.height = _positive(height, "height", "cone")
        self.apex = self.center + np.array([0.0, 0.5 * self.height, 0.0])
        self.k = self.radius / self.height
        self._cos = self.height / np.hypot(self.height, self.radius)  # cos of the half-angle

    def intersect(self, o, d):
        f = o - self.apex
        fx, fy, fz = f[..., 0], f[..., 1], f[..., 2]
        dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
        k2, h = self.k * self.k, self.height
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
            rim = (self.radius + _rim_slack(fmax, t)) ** 2
        best = np.minimum(best, _finite_or_inf(t, x * x + z * z <= rim))
        return best

    def normal(self, p):
        q = p - self.apex
        rho = np.sqrt(q[..., 0] ** 2 + q[..., 2] ** 2)
        # distances to the side (along its normal) and to the base plane
        side_dist = np.abs(rho + self.k * q[..., 1]) * self._cos
        cap_dist = np.abs(q[..., 1] + self.height)
        n = np.stack([q[..., 0], self.k * rho, q[..., 2]], axis=-1)
        n[rho == 0] = (0.0, 1.0, 0.0)  # the apex
        n = normalize(n)
        n[cap_dist <= side_dist] = (0.0, -1.0, 0.0)
        return n

    def bounds(self):
        e = np.array([self.radius, 0.5 * self.height, self.radius])
        return self.center - e, self.center + e

    def shifted(self, offset):
        return Cone(self.center + offset, self.radius, self.height, self.material)


class Ellipsoid(Shape):
    """An axis-aligned ellipsoid with semi-axes ``radii`` about ``center``.

    Intersected as the unit sphere after scaling by 1/radii (the ray direction is
    renormalised there and t scaled back to world units), with the sphere's
    cancellation-free form; the normal is (p − c)/radii², normalised.
    """

    kind = "ellipsoid"

    def __init__(self, center, radii, material: int = -1):
        super().__init__(material)
        self.center = vec3(center, "ellipsoid centre")
        self.radii = vec3(radii, "ellipsoid radii")
        if np.any(self.radii <= 0):
            raise ValueError(f"ellipsoid needs positive radii, got {_fmt(self.radii)}")

    def intersect(self, o, d):
        f = (o - self.center) / self.radii
        dd = d / self.radii
        s = np.sqrt(dot(dd, dd))
        u = dd / s[..., None]
        b = -dot(f, u)
        fd = f + b[..., None] * u
        disc = 1.0 - dot(fd, fd)
        t0, t1 = _quadratic_roots(1.0, b, dot(f, f) - 1.0, disc)
        return np.where(disc >= 0, nearest_positive(t0, t1), INF) / s

    def normal(self, p):
        return normalize((p - self.center) / (self.radii * self.radii))

    def bounds(self):
        return self.center - self.radii, self.center + self.radii

    def shifted(self, offset):
        return Ellipsoid(self.center + offset, self.radii, self.material)


class Polygon(Shape):
    """A planar polygon (convex or concave), inside by the even-odd rule.

    ``vertices`` (n, 3), n ≥ 3, in order; the unit normal ``n`` follows the winding
    (Newell's method: counter-clockwise seen from the side it points to). A polygon
    whose vertices leave its plane by more than 1e-5 of its size, or with no area, is
    refused with a ValueError.
    """

    kind = "polygon"
    #: largest distance of a vertex from the plane, relative to the polygon's size
    #: (lenient enough for coordinates written with six significant digits)
    PLANAR_TOLERANCE = 1e-5

    def __init__(self, vertices, material: int = -1):
        super().__init__(material)
        v = np.asarray(vertices, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3:
            raise ValueError(f"polygon needs at least 3 vertices of 3 numbers, got shape {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError("polygon has a non-finite vertex")
        self.vertices = v
        rel = v - v.mean(axis=0)
        nxt = np.roll(rel, -1, axis=0)
        newell = np.cross(rel, nxt).sum(axis=0)
        area2 = np.linalg.norm(newell)
        size = float(np.max(np.ptp(v, axis=0)))
        if not area2 > 1e-12 * size * size:
            raise ValueError("polygon is degenerate: its vertices enclose no area")
        self.n = newell / area2
        off = np.abs(rel @ self.n)
        if off.max() > self.PLANAR_TOLERANCE * size:
            k = int(np.argmax(off))
            raise ValueError(f"polygon is not planar: vertex {k + 1} {_fmt(v[k])} is {off[k]:.3g} "
                             f"off the polygon's plane")
        self.origin = v.mean(axis=0)
        # Project to 2-D by dropping the normal's dominant axis.
        drop = int(np.argmax(np.abs(self.n)))
        self._axes = [k for k in range(3) if k != drop]
        self._2d = v[:, self._axes]

    def intersect(self, o, d):
        denom = dot(d, self.n)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = dot(self.origin - o, self.n) / denom
        p = o + np.where(np.isfinite(t), t, 0.0)[..., None] * d
        px, py = p[..., self._axes[0]], p[..., self._axes[1]]
        inside = np.zeros(px.shape, dtype=bool)
        a = self._2d
        b = np.roll(a, -1, axis=0)
        for (ax, ay), (bx, by) in zip(a, b, strict=True):
            crosses = (ay > py) != (by > py)
            with np.errstate(divide="ignore", invalid="ignore"):
                xi = ax + (py - ay) * (bx - ax) / (by - ay)
            inside ^= crosses & (px < xi)
        return _finite_or_inf(t, inside & np.isfinite(t))

    def normal(self, p):
        return np.broadcast_to(self.n, p.shape).copy()

    def bounds(self):
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    def shifted(self, offset):
        return Polygon(self.vertices + offset, self.material)
