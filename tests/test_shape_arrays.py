"""Runs of shapes as arrays (raycaster.shapearrays) against the shape objects they stand
for (raycaster.shapes), bit for bit: bounds, the kernels' table rows, the objects made on
demand, the numpy oracle's normals of a run (raycaster.tools.numpy_scene) against its
objects' (raycaster.tools.numpy_shapes); and a Scene built from runs against one built
from the same shapes as objects."""
from __future__ import annotations

import numpy as np
import pytest

from raycaster import shapearrays as A
from raycaster import shapes as S
from raycaster.scene import Scene
from raycaster.shapearrays import shape_table
from raycaster.tools import numpy_scene as NS
from raycaster.tools.numpy_shapes import normal

RNG = np.random.default_rng(7)
N = 50


def _matrix():
    M = np.eye(4)
    M[:3, :3] = RNG.normal(size=(3, 3)) + 2 * np.eye(3)
    M[:3, 3] = RNG.normal(size=3) * 10
    return M


def _runs(matrix=None, group=None):
    """(run, the same shapes as objects in world coordinates) for every kind: with
    ``matrix`` (4, 4) in its object space, or with ``matrix`` (G, 4, 4) and ``group``
    each shape in the object space of its row (−1: none)."""
    c = RNG.normal(size=(N, 3)) * 100 - 0.0
    c[0] = (-0.0, 0.0, -0.0)
    r = RNG.uniform(0.1, 3, N)
    h = RNG.uniform(0.1, 3, N)
    a, b = c, c + RNG.choice([-1, 1], (N, 3)) * RNG.uniform(0.1, 2, (N, 3))
    m = RNG.integers(-1, 3, N)
    radii = RNG.uniform(0.1, 3, (N, 3))

    def world(shape, k):
        if matrix is None:
            return shape
        if group is None:
            return S.Transformed(shape, matrix)
        return shape if group[k] < 0 else S.Transformed(shape, matrix[group[k]])

    g = {} if group is None else {"group": group}
    out = [
        (A.Spheres(c, r, m, matrix, **g), [world(S.Sphere(c[k], r[k], m[k]), k) for k in range(N)]),
        (A.Boxes(a, b, m, matrix, **g), [world(S.Box(a[k], b[k], m[k]), k) for k in range(N)]),
        (A.Cylinders(c, r, h, m, matrix, **g), [world(S.Cylinder(c[k], r[k], h[k], m[k]), k) for k in range(N)]),
        (A.Cones(c, r, h, m, matrix, **g), [world(S.Cone(c[k], r[k], h[k], m[k]), k) for k in range(N)]),
        (A.Ellipsoids(c, radii, m, matrix, **g), [world(S.Ellipsoid(c[k], radii[k], m[k]), k) for k in range(N)]),
    ]
    if matrix is None:
        v = RNG.normal(size=(N, 3, 3)) * 50
        v[1] = v[1, 0]  # a degenerate one
        out.append((A.Triangles(v, m), [S.Triangle(*v[k], m[k]) for k in range(N)]))
    return out


def _same(a, b):
    assert np.shape(a) == np.shape(b)
    np.testing.assert_array_equal(a, b)
    assert np.array_equal(np.signbit(a), np.signbit(b))


@pytest.mark.parametrize("transformed", ["plain", "in a group", "a group each"])
@pytest.mark.parametrize("shift", [None, "zero", "far"])
def test_a_run_is_its_shapes_bit_for_bit(transformed, shift):
    matrix = group = None
    if transformed == "in a group":
        matrix = _matrix()
    elif transformed == "a group each":
        matrix = np.array([_matrix() for _ in range(7)])
        group = RNG.integers(-1, 7, N)  # some in none
    offset = {None: None, "zero": np.zeros(3), "far": np.array([-1234.5678, 0.1, 98765.4321])}[shift]
    for run, objects in _runs(matrix, group):
        run.check()
        moved = objects if offset is None else [o.shifted(offset) for o in objects]
        lo, hi = run.bounds(offset)
        for k, o in enumerate(moved):
            olo, ohi = o.bounds()
            _same(lo[k], olo)
            _same(hi[k], ohi)
            made = run.shape(k, offset)
            assert type(made) is type(o) and made.kind == o.kind and made.material == o.material
        table = A.table([run], offset, np.arange(N), np.zeros(N))
        ref = shape_table(moved)
        for name in ("kind", "params", "convex"):
            _same(getattr(table, name), getattr(ref, name))
        _same(table.transforms[table.xform[table.xform >= 0]], ref.transforms[ref.xform[ref.xform >= 0]])
        _same(table.xform >= 0, ref.xform >= 0)
        made_table = shape_table([run.shape(k, offset) for k in range(N)])
        _same(made_table.params, ref.params)
        p = RNG.normal(size=(N, 3))
        normals = NS.run_normals(run, np.arange(N), p, offset)
        if normals is not None:
            for k, o in enumerate(moved):
                _same(normals[k], normal(o, p[k:k + 1])[0])


@pytest.mark.parametrize("bad,words", [
    (lambda: A.Spheres([[0, 0, 0], [1, 1, 1]], [1, 0], [0, 0]), "positive radius"),
    (lambda: A.Boxes([[0, 0, 0]], [[1, 0, 1]], [0]), "zero extent"),
    (lambda: A.Cylinders([[0, 0, 0]] * 3, [1, 1, 1], [1, 1, -1], [0] * 3), "height"),
    (lambda: A.Ellipsoids([[0, 0, 0]], [[1, 0, 1]], [0]), "positive radii"),
    (lambda: A.Triangles([[[0, 0, 0], [1, 0, 0], [0, np.inf, 0]]], [0]), "non-finite"),
])
def test_a_run_refuses_what_its_shapes_refuse_and_names_the_row(bad, words):
    with pytest.raises(A.ShapeError) as info:
        bad().check()
    assert words in str(info.value)


def test_a_scene_of_runs_is_the_scene_of_its_shapes():
    runs = _runs()
    prims, objects = [], []
    for run, objs in runs:
        prims.append(run)
        objects += objs
    prims.insert(2, S.Plane((0, -200, 0), (0, 1, 0), 1))
    objects.insert(2 * N, S.Plane((0, -200, 0), (0, 1, 0), 1))
    mats = [None, None, None]
    from raycaster.scene import Material

    mats = [Material(), Material(kd=(1, 0, 0)), Material(kd=(0, 1, 0))]
    a = Scene(prims, mats)
    b = Scene(objects, mats)
    assert a.primitive_count == b.primitive_count == len(objects)
    assert a.prim_kind == b.prim_kind
    _same(a.prim_material, b.prim_material)
    _same(a.shape_ids, b.shape_ids)
    _same(a.centre, b.centre)
    assert a.bounded_shape_count == b.bounded_shape_count
    for name in ("kind", "params", "ids", "material", "convex", "vstart", "verts"):
        _same(getattr(a.table, name), getattr(b.table, name))
    _same(a.table.transforms[a.table.xform[a.table.xform >= 0]],
          b.table.transforms[b.table.xform[b.table.xform >= 0]])
    lo_a, hi_a = a.shape_boxes()
    lo_b, hi_b = b.shape_boxes()
    _same(lo_a, lo_b)
    _same(hi_a, hi_b)
    assert len(a.shapes) == len(b.shapes)
    for k in (0, N - 1, 2 * N, 3 * N + 5, len(objects) - 1):
        assert type(a.shapes[k]) is type(b.shapes[k])
        _same(shape_table([a.shapes[k]]).params, shape_table([b.shapes[k]]).params)
    # the nearest hits and their normals
    o = np.zeros(3) + 300.0
    d = RNG.normal(size=(2000, 3))
    d = -np.abs(d) / np.linalg.norm(d, axis=1)[:, None]
    ha, hb = NS.intersect(a, o, d), NS.intersect(b, o, d)
    _same(ha.t, hb.t)
    _same(ha.prim, hb.prim)
    assert (ha.prim >= 0).sum() > 100
    for x, y in zip(NS.normals(a, o, d, ha), NS.normals(b, o, d, hb), strict=True):
        _same(x, y)


def test_shapes_are_made_only_when_asked_for():
    c = RNG.normal(size=(1000, 3))
    scene = Scene([A.Spheres(c, np.ones(1000), np.zeros(1000, np.int64) - 1)])
    assert len(scene.shapes) == 1000 and not scene.shapes._made
    scene.compiled_walk("bvh")
    NS.intersect(scene, np.array([0.0, 0.0, 50.0]), np.array([[0.0, 0.0, -1.0]]))
    assert not scene.shapes._made
    s = scene.shapes[-1]
    assert isinstance(s, S.Sphere) and list(scene.shapes._made) == [999]
    assert scene.shapes[999] is s
