"""Analytic primitives as objects: each shape's parameters in float64, checked when it
is made (a ValueError names what is wrong), and what the scene asks of it:

* ``bounds()``: the axis-aligned box (lo, hi) around it (``inf`` where unbounded).
* ``shifted(offset)``: the same shape moved by ``offset`` (the scene re-centres every
  shape on its own centre once, so that far-away scenes keep their digits).

The renderer intersects the shapes through the kernels' table of their parameters
(``raycaster.shapearrays``, ``raycaster.kernels.shapes``); their intersection and normal
in numpy, the kernels' oracle, is ``raycaster.tools.numpy_shapes``. All coordinates given
to a shape are the scene's centred coordinates.
"""
from __future__ import annotations

import numpy as np

from .camera import vec3

INF = np.inf


def _fmt(v) -> str:
    """A vector for messages: (1, 2.5, -3)."""
    return "(" + ", ".join(f"{float(x):.6g}" for x in np.asarray(v).reshape(-1)) + ")"


class Shape:
    """Base class of the analytic primitives."""

    kind = "shape"
    #: a convex (or planar) shape cannot shadow itself: a ray leaving its surface
    #: on the lit side never meets it again, so shadow rays skip it.
    convex = True

    def __init__(self, material: int = -1):
        self.material = int(material)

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
    """A sphere of radius r about a centre c."""

    kind = "sphere"

    def __init__(self, center, radius: float, material: int = -1):
        super().__init__(material)
        self.center = np.asarray(center, dtype=np.float64).reshape(3)
        self.radius = float(radius)
        if not np.all(np.isfinite(self.center)) or not np.isfinite(self.radius) or self.radius <= 0:
            raise ValueError(f"sphere needs a finite centre and a positive radius, got {_fmt(self.center)}, {radius}")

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

    def bounds(self):
        return self.v.min(axis=0), self.v.max(axis=0)

    def shifted(self, offset):
        return Triangle(self.v[0] + offset, self.v[1] + offset, self.v[2] + offset, self.material)


class Transformed(Shape):
    """A shape under an affine 4×4 transform (object -> world), intersected in object
    space: ``inv`` takes the ray there, ``normal_matrix`` (the inverse transpose) the
    normal back. A scaled sphere is an ellipsoid.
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


def _positive(value, name: str, kind: str) -> float:
    """``value`` as a positive finite float, or a ValueError naming the shape's parameter."""
    v = float(value)
    if not (np.isfinite(v) and v > 0):
        raise ValueError(f"{kind} needs a positive finite {name}, got {v:g}")
    return v


class Box(Shape):
    """An axis-aligned box spanning the min and max of two corners given in any order
    (``centre`` and ``half``, its half sizes, kept for the normal)."""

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

    def bounds(self):
        return self.lo.copy(), self.hi.copy()

    def shifted(self, offset):
        return Box(self.lo + offset, self.hi + offset, self.material)


class Cylinder(Shape):
    """A capped cylinder: axis along y through ``center``, radius r, spanning cy ± h/2."""

    kind = "cylinder"

    def __init__(self, center, radius: float, height: float, material: int = -1):
        super().__init__(material)
        self.center = vec3(center, "cylinder centre")
        self.radius = _positive(radius, "radius", "cylinder")
        self.height = _positive(height, "height", "cylinder")

    def bounds(self):
        e = np.array([self.radius, 0.5 * self.height, self.radius])
        return self.center - e, self.center + e

    def shifted(self, offset):
        return Cylinder(self.center + offset, self.radius, self.height, self.material)


class Cone(Shape):
    """A cone: axis along y, base disc of radius r at cy − h/2 (capped), apex at cy + h/2;
    ``k`` = r/h, so that the side is x² + z² = k²·y² for −h ≤ y ≤ 0 in apex coordinates."""

    kind = "cone"

    def __init__(self, center, radius: float, height: float, material: int = -1):
        super().__init__(material)
        self.center = vec3(center, "cone centre")
        self.radius = _positive(radius, "radius", "cone")
        self.height = _positive(height, "height", "cone")
        self.apex = self.center + np.array([0.0, 0.5 * self.height, 0.0])
        self.k = self.radius / self.height
        self._cos = self.height / np.hypot(self.height, self.radius)  # cos of the half-angle

    def bounds(self):
        e = np.array([self.radius, 0.5 * self.height, self.radius])
        return self.center - e, self.center + e

    def shifted(self, offset):
        return Cone(self.center + offset, self.radius, self.height, self.material)


class Ellipsoid(Shape):
    """An axis-aligned ellipsoid with semi-axes ``radii`` about ``center`` (the unit
    sphere scaled by ``radii``)."""

    kind = "ellipsoid"

    def __init__(self, center, radii, material: int = -1):
        super().__init__(material)
        self.center = vec3(center, "ellipsoid centre")
        self.radii = vec3(radii, "ellipsoid radii")
        if np.any(self.radii <= 0):
            raise ValueError(f"ellipsoid needs positive radii, got {_fmt(self.radii)}")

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

    def bounds(self):
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    def shifted(self, offset):
        return Polygon(self.vertices + offset, self.material)
