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

INF = np.inf


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product of (..., 3) arrays (broadcasting), without einsum."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def normalize(v: np.ndarray) -> np.ndarray:
    n = np.sqrt(dot(v, v))
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / n[..., None]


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

    def shifted(self, offset: np.ndarray) -> "Shape":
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
            raise ValueError(f"sphere needs a finite centre and a positive radius, got {tuple(self.center)}, {radius}")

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
            raise ValueError(f"plane needs a finite point and a non-zero normal, got {tuple(self.point)}, {tuple(n)}")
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
        # Möller–Trumbore in float64.
        if self.degenerate:
            return np.full(d.shape[:-1], INF)
        e1, e2 = self.e1, self.e2
        pvec = np.cross(d, e2)
        det = dot(pvec, e1)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            tvec = o - self.v[0]
            u = dot(tvec, pvec) * inv
            qvec = np.cross(tvec, e1)
            v = dot(d, qvec) * inv
            t = dot(qvec, e2) * inv
        ok = (det != 0) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        return np.where(ok, t, INF)

    def normal(self, p):
        return np.broadcast_to(self.n, p.shape).copy()

    def bounds(self):
        return self.v.min(axis=0), self.v.max(axis=0)

    def shifted(self, offset):
        return Triangle(self.v[0] + offset, self.v[1] + offset, self.v[2] + offset, self.material)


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
        oo = (o - self.offset) @ self.inv.T
        dd = d @ self.inv.T
        scale = np.sqrt(dot(dd, dd))
        t_obj = self.shape.intersect(oo, dd / scale[..., None])
        return t_obj / scale

    def normal(self, p):
        po = (p - self.offset) @ self.inv.T
        return normalize(self.shape.normal(po) @ self.normal_matrix.T)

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
