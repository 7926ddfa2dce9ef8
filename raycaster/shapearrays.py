"""Runs of analytic shapes held as arrays: what the scene reader makes of many
primitives of one kind in a row, and what ``Scene`` stores instead of one Python
object per shape.

A run is n shapes of one kind, in world coordinates, with one material index each
(the scene's material rows, −1 for the default) and, for the shapes of ``begin``
groups, their groups' 4×4 matrices (object -> world): one shared by the whole run, or
one a shape (``ShapeRun.matrices`` and each shape's row of them, ``group``), so that a
group around every shape is still one run. Every array
operation here is the float64 operation of the matching ``raycaster.shapes`` class,
element for element, so that

* ``bounds(shift)`` is ``Shape.bounds()`` of each shape moved by ``shift``;
* ``table(shift)`` is what ``shape_table`` makes of those moved shapes;
* ``shape(k, shift)`` is the moved shape k as its ``raycaster.shapes`` object, made
  only when something asks for it

bit for bit (tests/test_shape_arrays.py checks each kind). ``shift`` None means no
move at all (world coordinates), which is not the same as adding zeros: x + 0.0 turns
−0.0 into +0.0.

A run that breaks a rule of its kind (a zero radius, a box of zero extent) is refused
by ``check`` with a ``ShapeError`` naming the first bad shape.
"""
from __future__ import annotations

import numpy as np

from . import shapes as S
from .kernels import shapes as K


# ------------------------------------------- the kernels' table of shape objects
def _row(shape: S.Shape) -> tuple[int, list]:
    """(kind code, parameter list) of a base (untransformed) shape."""
    if isinstance(shape, S.Sphere):
        return K.SPHERE, [*shape.center, shape.radius]
    if isinstance(shape, S.Plane):
        return K.PLANE, [*shape.point, *shape.n]
    if isinstance(shape, S.Triangle):
        return K.TRIANGLE, [*shape.v.reshape(-1), *shape.n, 1.0 if shape.degenerate else 0.0]
    if isinstance(shape, S.Box):
        return K.BOX, [*shape.lo, *shape.hi, *shape.centre, *shape.half]
    if isinstance(shape, S.Cylinder):
        return K.CYLINDER, [*shape.center, shape.radius, shape.height]
    if isinstance(shape, S.Cone):
        return K.CONE, [*shape.apex, shape.k, shape.height, shape.radius, shape._cos]
    if isinstance(shape, S.Ellipsoid):
        return K.ELLIPSOID, [*shape.center, *shape.radii]
    if isinstance(shape, S.Polygon):
        return K.POLYGON, [*shape.n, *shape.origin, float(shape._axes[0]), float(shape._axes[1])]
    raise TypeError(f"no compiled intersection for {type(shape).__name__}")


def shape_table(shapes, ids=None, material=None) -> K.ShapeTable:
    """The table of ``shapes`` (in centred coordinates, as ``Scene.shapes``) with
    primitive ids ``ids`` (default 0..S−1) and material rows ``material`` (default 0)."""
    shapes = list(shapes)
    n = len(shapes)
    kind = np.zeros(n, np.int8)
    params = np.zeros((n, K.PARAMS))
    xform = np.full(n, -1, np.int32)
    transforms = []
    vstart = np.zeros(n + 1, np.int64)
    verts = []
    for k, sh in enumerate(shapes):
        base = sh
        if isinstance(sh, S.Transformed):
            base = sh.shape
            if isinstance(base, S.Transformed):
                raise TypeError("a transformed shape inside a transformed shape: compose the matrices")
            xform[k] = len(transforms)
            transforms.append(np.concatenate([sh.inv, sh.offset[:, None]], axis=1))
        code, row = _row(base)
        kind[k] = code
        params[k, :len(row)] = row
        count = 0
        if code == K.POLYGON:
            verts.append(np.asarray(base._2d, dtype=np.float64))
            count = len(base._2d)
        vstart[k + 1] = vstart[k] + count
    return K.ShapeTable(
        kind=kind, params=params, xform=xform,
        transforms=np.ascontiguousarray(np.array(transforms, dtype=np.float64).reshape(-1, 3, 4)),
        vstart=vstart,
        verts=np.ascontiguousarray(np.concatenate(verts) if verts else np.empty((0, 2))),
        ids=np.arange(n, dtype=np.int64) if ids is None else np.ascontiguousarray(ids, dtype=np.int64).reshape(n),
        material=(np.zeros(n, np.int64) if material is None
                  else np.ascontiguousarray(material, dtype=np.int64).reshape(n)),
        convex=np.array([bool(s.convex) for s in shapes], dtype=np.bool_))


class ShapeError(ValueError):
    """A shape that cannot be made; ``index`` is its row in its run (or its primitive
    id, where ``Scene`` raises it)."""

    def __init__(self, message: str, index: int):
        super().__init__(message)
        self.index = int(index)


_CORNERS = np.array([[(c >> k) & 1 for k in range(3)] for c in range(8)], bool)


def _first(bad: np.ndarray) -> int | None:
    k = np.flatnonzero(bad)
    return int(k[0]) if len(k) else None


class ShapeRun:
    """n shapes of one kind (subclasses: one a kind).

    A run's shapes are in world coordinates, or in the object space of a ``begin``
    group's matrix: ``matrix`` one 4x4 matrix for every shape, or (G, 4, 4) matrices
    with ``group`` (n,) the row of each shape's (−1: none, world coordinates).
    ``matrices`` is then (G, 4, 4) (None where no shape has one) and ``group`` (n,)."""

    kind = "shape"
    code = -1
    convex = True

    #: the primitive ids of the run's shapes, increasing, where the run's shapes are not
    #: consecutive primitives (None: ``Scene`` numbers them in turn)
    ids = None

    def __init__(self, material, matrix=None, group=None):
        self.material = np.ascontiguousarray(material, dtype=np.int64).reshape(-1)
        n = len(self.material)
        self.matrices = None
        self.group = None
        if matrix is not None:
            M = np.asarray(matrix, dtype=np.float64)
            if group is None:
                M = M.reshape(4, 4)
                if not np.array_equal(M, np.eye(4)):  # as shapes.transformed: the identity is no transform
                    self.matrices, self.group = M[None], np.zeros(n, np.int64)
            else:
                self.matrices = np.ascontiguousarray(M).reshape(-1, 4, 4)
                self.group = np.ascontiguousarray(group, dtype=np.int64).reshape(n)
                if not (self.group >= 0).any():
                    self.matrices = self.group = None
        self._inv = None

    def __len__(self) -> int:
        return len(self.material)

    @property
    def matrix(self) -> np.ndarray | None:
        """The one matrix of every shape (None where none has one, or they differ)."""
        if self.matrices is None or len(self.matrices) != 1 or not (self.group == 0).all():
            return None
        return self.matrices[0]

    # -- to be given by a kind
    def _base_bounds(self, shift):
        """(lo, hi) of the base shapes (object coordinates), moved by ``shift``."""
        raise NotImplementedError

    def _base_rows(self, shift) -> np.ndarray:
        """(n, PARAMS) table rows of the base shapes moved by ``shift``."""
        raise NotImplementedError

    def _base_shape(self, k: int, shift) -> S.Shape:
        raise NotImplementedError

    def _base_check(self) -> None:
        """ShapeError for the first base shape its class would refuse."""

    # -- the transform
    @property
    def inverse(self) -> np.ndarray:
        """(G, 3, 3): the inverses of the matrices' linear parts (``Transformed.inv``)."""
        if self._inv is None:
            self._inv = np.linalg.inv(self.matrices[:, :3, :3])
        return self._inv

    def _offset(self, shift) -> np.ndarray:
        """(G, 3): the translations of the (moved) transforms, as ``Transformed.shifted`` makes them."""
        t = self.matrices[:, :3, 3].copy()
        if shift is not None:
            t += shift
        return t

    def check(self) -> None:
        """ShapeError (its ``index`` the row) if a shape breaks its kind's rules or its
        matrix is one ``shapes.Transformed`` refuses."""
        self._base_check()
        if self.matrices is not None and len(self):
            M = self.matrices
            with np.errstate(all="ignore"):
                bad = ~np.isfinite(M).all(axis=(1, 2)) | ~(np.abs(np.linalg.det(M[:, :3, :3])) >= 1e-300)
            rows = np.flatnonzero((self.group >= 0) & bad[np.maximum(self.group, 0)])
            if len(rows):
                k = int(rows[0])
                raise ShapeError(_message(lambda: S.Transformed(self._base_shape(k, None), M[self.group[k]])), k)

    # -- what Scene asks
    def bounds(self, shift=None) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi), each (n, 3): ``Shape.bounds()`` of every shape moved by ``shift``."""
        if self.matrices is None:
            return self._base_bounds(shift)
        lo, hi = self._base_bounds(None)
        corners = np.where(_CORNERS, hi[:, None, :], lo[:, None, :])  # corner c takes hi on axis k where bit k of c
        g = np.maximum(self.group, 0)
        if len(self.matrices) == 1:
            n = len(lo)
            w = (corners.reshape(-1, 3) @ self.matrices[0, :3, :3].T).reshape(n, 8, 3) + self._offset(shift)[0]
        else:
            linear_t = np.ascontiguousarray(self.matrices[:, :3, :3].transpose(0, 2, 1))
            w = np.matmul(corners, linear_t[g]) + self._offset(shift)[g][:, None, :]
        wlo, whi = w.min(axis=1), w.max(axis=1)
        plain = self.group < 0
        if plain.any():
            plo, phi = self._base_bounds(shift)
            wlo[plain], whi[plain] = plo[plain], phi[plain]
        return wlo, whi

    def table(self, shift) -> dict:
        """The run's part of a ``kernels.shapes.ShapeTable``, moved by ``shift``:
        kind, params, xform (rows of the run's own ``transforms``), transforms,
        vcount and verts (no polygon here), convex."""
        n = len(self)
        params = np.zeros((n, K.PARAMS))
        if self.matrices is None:
            rows = self._base_rows(shift)
            xform = np.full(n, -1, np.int32)
            transforms = np.empty((0, 3, 4))
        else:
            rows = self._base_rows(None)
            plain = self.group < 0
            if plain.any():
                rows[plain] = self._base_rows(shift)[plain]
            xform = self.group.astype(np.int32)
            transforms = np.concatenate([self.inverse, self._offset(shift)[:, :, None]], axis=2)
        params[:, :rows.shape[1]] = rows
        return dict(kind=np.full(n, self.code, np.int8), params=params, xform=xform, transforms=transforms,
                    vcount=np.zeros(n, np.int64), verts=np.empty((0, 2)), convex=np.full(n, self.convex))

    def shape(self, k: int, shift=None) -> S.Shape:
        """Shape k moved by ``shift`` as its ``raycaster.shapes`` object."""
        if self.matrices is None or self.group[k] < 0:
            return self._base_shape(k, shift)
        M = self.matrices[self.group[k]].copy()
        if shift is not None:
            M[:3, 3] += shift
        return S.Transformed(self._base_shape(k, None), M)

    def _plain(self, k) -> bool:
        """Whether shapes ``k`` are all without a matrix."""
        return self.matrices is None or bool((self.group[k] < 0).all())

    def kinds(self) -> list[str]:
        return [self.kind] * len(self)


def _join(run: ShapeRun, runs) -> ShapeRun:
    """``run`` (made of ``runs``' arrays) with their ids, matrices and inverses."""
    run.ids = np.concatenate([r.ids for r in runs])
    if runs[0].matrices is not None:
        base = np.cumsum([0] + [len(r.matrices) for r in runs[:-1]])
        run.matrices = np.concatenate([r.matrices for r in runs])
        run.group = np.concatenate([np.where(r.group >= 0, r.group + b, -1) for r, b in zip(runs, base, strict=True)])
        if all(r._inv is not None for r in runs):
            run._inv = np.concatenate([r._inv for r in runs])
    return run


def _moved(x: np.ndarray, shift) -> np.ndarray:
    return x if shift is None else x + shift


class Spheres(ShapeRun):
    """``center`` (n, 3), ``radius`` (n,)."""

    kind = "sphere"
    code = K.SPHERE

    def __init__(self, center, radius, material, matrix=None, group=None):
        super().__init__(material, matrix, group)
        self.center = np.ascontiguousarray(center, dtype=np.float64).reshape(-1, 3)
        self.radius = np.ascontiguousarray(radius, dtype=np.float64).reshape(-1)

    @classmethod
    def joined(cls, runs):
        return _join(cls(np.concatenate([r.center for r in runs]), np.concatenate([r.radius for r in runs]),
                         np.concatenate([r.material for r in runs])), runs)

    def _base_check(self):
        bad = _first(~(np.isfinite(self.center).all(axis=1) & np.isfinite(self.radius) & (self.radius > 0)))
        if bad is not None:
            raise ShapeError(_message(lambda: self._base_shape(bad, None)), bad)

    def _base_bounds(self, shift):
        c = _moved(self.center, shift)
        r = self.radius[:, None]
        return c - r, c + r

    def _base_rows(self, shift):
        return np.column_stack([_moved(self.center, shift), self.radius])

    def _base_shape(self, k, shift):
        return S.Sphere(_moved(self.center[k], shift), self.radius[k], self.material[k])


class Boxes(ShapeRun):
    """``lo``, ``hi`` (n, 3): the min and max of the two corners."""

    kind = "box"
    code = K.BOX

    def __init__(self, a, b, material, matrix=None, group=None):
        super().__init__(material, matrix, group)
        a = np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 3)
        b = np.ascontiguousarray(b, dtype=np.float64).reshape(-1, 3)
        self._corners = (a, b)
        self.lo = np.minimum(a, b)
        self.hi = np.maximum(a, b)

    @classmethod
    def joined(cls, runs):
        return _join(cls(np.concatenate([r._corners[0] for r in runs]), np.concatenate([r._corners[1] for r in runs]),
                         np.concatenate([r.material for r in runs])), runs)

    def _base_check(self):
        a, b = self._corners
        bad = _first(~(np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
                       & (self.hi > self.lo).all(axis=1)))
        if bad is not None:
            raise ShapeError(_message(lambda: S.Box(a[bad], b[bad], self.material[bad])), bad)

    def check_moved(self, shift) -> None:
        """ShapeError for the first box whose extent the move rounds away."""
        if shift is None:
            return
        lo, hi = self.lo + shift, self.hi + shift
        bad = _first(~(hi > lo).all(axis=1) & (self.group < 0 if self.matrices is not None else True))
        if bad is not None:
            raise ShapeError(_message(lambda: S.Box(lo[bad], hi[bad])), bad)

    def _base_bounds(self, shift):
        return _moved(self.lo, shift), _moved(self.hi, shift)

    def _base_rows(self, shift):
        lo, hi = _moved(self.lo, shift), _moved(self.hi, shift)
        return np.column_stack([lo, hi, 0.5 * (lo + hi), 0.5 * (hi - lo)])

    def _base_shape(self, k, shift):
        return S.Box(_moved(self.lo[k], shift), _moved(self.hi[k], shift), self.material[k])


class _Upright(ShapeRun):
    """A cylinder or cone: ``center`` (n, 3), ``radius``, ``height`` (n,)."""

    cls = S.Shape

    def __init__(self, center, radius, height, material, matrix=None, group=None):
        super().__init__(material, matrix, group)
        self.center = np.ascontiguousarray(center, dtype=np.float64).reshape(-1, 3)
        self.radius = np.ascontiguousarray(radius, dtype=np.float64).reshape(-1)
        self.height = np.ascontiguousarray(height, dtype=np.float64).reshape(-1)

    @classmethod
    def joined(cls, runs):
        return _join(cls(np.concatenate([r.center for r in runs]), np.concatenate([r.radius for r in runs]),
                         np.concatenate([r.height for r in runs]), np.concatenate([r.material for r in runs]),
                         ), runs)

    def _base_check(self):
        ok = np.isfinite(self.center).all(axis=1)
        for v in (self.radius, self.height):
            ok &= np.isfinite(v) & (v > 0)
        bad = _first(~ok)
        if bad is not None:
            raise ShapeError(_message(lambda: self._base_shape(bad, None)), bad)

    def _base_bounds(self, shift):
        c = _moved(self.center, shift)
        e = np.column_stack([self.radius, 0.5 * self.height, self.radius])
        return c - e, c + e

    def _base_shape(self, k, shift):
        return self.cls(_moved(self.center[k], shift), self.radius[k], self.height[k], self.material[k])


class Cylinders(_Upright):
    kind = "cylinder"
    code = K.CYLINDER
    cls = S.Cylinder

    def _base_rows(self, shift):
        return np.column_stack([_moved(self.center, shift), self.radius, self.height])


class Cones(_Upright):
    kind = "cone"
    code = K.CONE
    cls = S.Cone

    def _base_rows(self, shift):
        c = _moved(self.center, shift)
        up = np.zeros((len(self), 3))
        up[:, 1] = 0.5 * self.height
        apex = c + up
        h, r = self.height, self.radius
        return np.column_stack([apex, r / h, h, r, h / np.hypot(h, r)])


class Ellipsoids(ShapeRun):
    """``center``, ``radii`` (n, 3)."""

    kind = "ellipsoid"
    code = K.ELLIPSOID

    def __init__(self, center, radii, material, matrix=None, group=None):
        super().__init__(material, matrix, group)
        self.center = np.ascontiguousarray(center, dtype=np.float64).reshape(-1, 3)
        self.radii = np.ascontiguousarray(radii, dtype=np.float64).reshape(-1, 3)

    @classmethod
    def joined(cls, runs):
        return _join(cls(np.concatenate([r.center for r in runs]), np.concatenate([r.radii for r in runs]),
                         np.concatenate([r.material for r in runs])), runs)

    def _base_check(self):
        ok = np.isfinite(self.center).all(axis=1) & np.isfinite(self.radii).all(axis=1) & (self.radii > 0).all(axis=1)
        bad = _first(~ok)
        if bad is not None:
            raise ShapeError(_message(lambda: self._base_shape(bad, None)), bad)

    def _base_bounds(self, shift):
        c = _moved(self.center, shift)
        return c - self.radii, c + self.radii

    def _base_rows(self, shift):
        return np.column_stack([_moved(self.center, shift), self.radii])

    def _base_shape(self, k, shift):
        return S.Ellipsoid(_moved(self.center[k], shift), self.radii[k], self.material[k])


class Triangles(ShapeRun):
    """``v`` (n, 3, 3): the vertices, in world coordinates (a group's matrix is applied
    to the vertices when they are read, as for a single triangle)."""

    kind = "tri"
    code = K.TRIANGLE

    def __init__(self, v, material):
        super().__init__(material, None)
        self.v = np.ascontiguousarray(v, dtype=np.float64).reshape(-1, 3, 3)

    @classmethod
    def joined(cls, runs):
        return _join(cls(np.concatenate([r.v for r in runs]), np.concatenate([r.material for r in runs])), runs)

    def _base_check(self):
        bad = _first(~np.isfinite(self.v).all(axis=(1, 2)))
        if bad is not None:
            raise ShapeError("triangle has a non-finite vertex", bad)

    def _base_bounds(self, shift):
        v = _moved(self.v, shift)
        # vertex by vertex (the order of v.min(axis=1), which is slow along rows of 3)
        a, b, c = v[:, 0], v[:, 1], v[:, 2]
        return np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)

    def _base_rows(self, shift):
        v = _moved(self.v, shift)
        n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        nn = np.sqrt(np.vecdot(n, n))  # BLAS's dot, as np.linalg.norm of each row
        ok = nn > 0
        unit = np.zeros_like(n)
        unit[ok] = n[ok] / nn[ok, None]
        return np.column_stack([v.reshape(-1, 9), unit, (~ok).astype(np.float64)])

    def _base_shape(self, k, shift):
        v = self.v[k]
        if shift is not None:
            return S.Triangle(v[0] + shift, v[1] + shift, v[2] + shift, self.material[k])
        return S.Triangle(v[0], v[1], v[2], self.material[k])


class Objects(ShapeRun):
    """Shapes given as ``raycaster.shapes`` objects (planes, polygons, and any shape a
    caller makes): the objects themselves, moved one by one."""

    kind = "object"

    def __init__(self, shapes):
        shapes = list(shapes)
        super().__init__([s.material for s in shapes], None)
        self.objects = shapes
        self._moved: dict = {}

    def moved(self, shift) -> list[S.Shape]:
        key = None if shift is None else tuple(np.asarray(shift).tolist())
        if key not in self._moved:
            if shift is None:
                self._moved[key] = self.objects
            else:
                out = []
                for k, s in enumerate(self.objects):
                    try:
                        out.append(s.shifted(shift))
                    except ValueError as exc:
                        raise ShapeError(str(exc), k) from None
                self._moved[key] = out
        return self._moved[key]

    def bounds(self, shift=None):
        n = len(self.objects)
        lo = np.empty((n, 3))
        hi = np.empty((n, 3))
        for k, s in enumerate(self.moved(shift)):
            lo[k], hi[k] = s.bounds()
        return lo, hi

    def table(self, shift):
        t = shape_table(self.moved(shift))
        return dict(kind=t.kind, params=t.params, xform=t.xform, transforms=t.transforms,
                    vcount=np.diff(t.vstart), verts=t.verts, convex=t.convex)

    def shape(self, k, shift=None):
        return self.moved(shift)[k]

    def kinds(self):
        return [s.kind for s in self.objects]


def merged(items: list) -> list:
    """``items`` (primitives in id order) with each stretch of adjacent runs of one
    class under the same matrix (or none) joined into one run, where their ids follow
    on (a group per shape, or blocks cut by other commands, otherwise leave many small
    runs). Other items are left as they are."""
    out, stretch = [], []

    def close():
        if len(stretch) == 1:
            out.append(stretch[0])
        elif stretch:
            out.append(type(stretch[0]).joined(stretch))
        stretch.clear()

    for item in items:
        if stretch and _joins(stretch[-1], item):
            stretch.append(item)
            continue
        close()
        if isinstance(item, ShapeRun) and not isinstance(item, Objects):
            stretch.append(item)
        else:
            out.append(item)
    close()
    return out


def _joins(a: ShapeRun, b) -> bool:
    if type(b) is not type(a) or isinstance(a, Objects) or not len(a) or not len(b):
        return False
    if (a.matrices is None) != (b.matrices is None):
        return False
    return a.ids is not None and b.ids is not None and b.ids[0] > a.ids[-1]


def _message(make) -> str:
    """The ValueError a shape's class gives for a bad shape (made by ``make``)."""
    try:
        make()
    except ValueError as exc:
        return str(exc)
    return "invalid shape"


def table(runs, shift, ids, material, order=None) -> K.ShapeTable:
    """The ``kernels.shapes.ShapeTable`` of ``runs`` moved by ``shift``, their shapes in
    order (or, given ``order``, row k the shape ``order[k]`` of that order), with
    primitive ids ``ids`` and material rows ``material`` (one each, in the table's order)."""
    parts = [r.table(shift) for r in runs]
    if not parts:
        return shape_table([])
    xforms, offset = [], 0
    for p in parts:
        x = p["xform"].copy()
        x[x >= 0] += offset
        xforms.append(x)
        offset += len(p["transforms"])

    def cat(name):
        return np.concatenate([p[name] for p in parts])

    kind, params, xform, convex = cat("kind"), cat("params"), np.concatenate(xforms), cat("convex")
    vcount, verts = cat("vcount"), cat("verts").reshape(-1, 2)
    if order is not None:
        first = np.zeros(len(vcount) + 1, np.int64)
        np.cumsum(vcount, out=first[1:])
        kind, params, xform, convex, vcount = kind[order], params[order], xform[order], convex[order], vcount[order]
        # each row's polygon vertices, gathered in the new order
        starts = first[order]
        offsets = np.repeat(starts - np.concatenate([[0], np.cumsum(vcount)[:-1]]), vcount)
        verts = verts[np.arange(int(vcount.sum())) + offsets]
    vstart = np.zeros(len(vcount) + 1, np.int64)
    np.cumsum(vcount, out=vstart[1:])
    n = len(vcount)
    return K.ShapeTable(
        kind=np.ascontiguousarray(kind, dtype=np.int8),
        params=np.ascontiguousarray(params),
        xform=np.ascontiguousarray(xform, dtype=np.int32),
        transforms=np.ascontiguousarray(cat("transforms").reshape(-1, 3, 4)),
        vstart=vstart,
        verts=np.ascontiguousarray(verts),
        ids=np.ascontiguousarray(ids, dtype=np.int64).reshape(n),
        material=np.ascontiguousarray(material, dtype=np.int64).reshape(n),
        convex=np.ascontiguousarray(convex, dtype=np.bool_))
