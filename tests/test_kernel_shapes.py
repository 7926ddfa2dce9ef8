"""The compiled per-ray primitives (raycaster.kernels.shapes) against the numpy shapes
(raycaster.tools.numpy_shapes) bit for bit: t and normals on many rays per primitive — from outside
and inside, grazing silhouettes, through rims, edges and vertices, along the axes, from
a million units away — and the shape table built from a scene."""
import numpy as np
import pytest
from numba import njit

from raycaster import shapes as S
from raycaster.kernels import shapes as K
from raycaster.scene import Material, Scene
from raycaster.shapearrays import shape_table
from raycaster.tools.numpy_shapes import intersect, normal

STAR = [(np.cos(a) * r, np.sin(a) * r, 0.1) for a, r in
        zip(np.linspace(0, 2 * np.pi, 10, endpoint=False), [1.0, 0.4] * 5, strict=True)]
PENTAGRAM = [(np.cos(a), np.sin(a), 0.0) for a in np.arange(5) * 4 * np.pi / 5]
SQUARE = [(-1.0, -1.0, 0.2), (1.0, -1.0, 0.3), (1.0, 1.0, 0.4), (-1.0, 1.0, 0.3)]
SHEAR = [[1, 0.3, 0, 0.1], [0, 1, 0, 0], [0, 0.2, 2, 0], [0, 0, 0, 1]]


def _rot(axis, deg):
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    i, j = [k for k in range(3) if k != axis]
    m = np.eye(4)
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


def _affine(*parts):
    m = np.eye(4)
    for p in parts:
        m = m @ p
    return m


def _scale(x, y, z):
    return np.diag([x, y, z, 1.0])


def _move(x, y, z):
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


SHAPES = {
    "sphere": S.Sphere((0.0, 0.1, 0.0), 1.0),
    "small sphere": S.Sphere((0.3, -0.2, 0.1), 1e-3),
    "far sphere": S.Sphere((1e6, -2e5, 3e5), 2.5),
    "plane": S.Plane((0.0, -1.0, 0.0), (0.1, 1.0, 0.2)),
    "axis plane": S.Plane((0.0, 0.0, 0.5), (0.0, 0.0, -1.0)),
    "triangle": S.Triangle((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 1.0)),
    "degenerate triangle": S.Triangle((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (2.0, 2.0, 2.0)),
    "box": S.Box((-1.0, -0.5, -0.7), (0.8, 0.9, 0.6)),
    "inverted box": S.Box((2.0, 1.5, 0.5), (-1.0, -0.5, -2.0)),
    "cylinder": S.Cylinder((0.1, 0.2, -0.1), 0.9, 1.4),
    "cone": S.Cone((0.0, -0.2, 0.1), 1.0, 1.5),
    "flat cone": S.Cone((0.2, 0.0, 0.0), 2.0, 0.3),
    "ellipsoid": S.Ellipsoid((0.2, 0.0, 0.0), (1.2, 0.6, 0.9)),
    "convex polygon": S.Polygon(SQUARE),
    "concave polygon": S.Polygon(STAR),
    "pentagram": S.Polygon(PENTAGRAM),
    "sheared cylinder": S.Transformed(S.Cylinder((0, 0, 0), 0.5, 1.0), SHEAR),
    "scaled sphere": S.Transformed(S.Sphere((0, 0, 0), 1.0), _affine(_move(0.1, 0, 0), _scale(2, 1, 0.5))),
    "rotated box": S.Transformed(S.Box((-1, -0.5, -0.3), (1, 0.5, 0.3)), _affine(_rot(1, 30), _rot(0, 20))),
    "rotated cone": S.Transformed(S.Cone((0, 0, 0), 0.6, 1.2), _affine(_move(0, 0.2, 0), _rot(2, 50))),
    "mirrored ellipsoid": S.Transformed(S.Ellipsoid((0, 0, 0), (1, 0.5, 0.3)), _scale(-1, 1, 1)),
    "tilted polygon": S.Transformed(S.Polygon(STAR), _affine(_rot(0, 70), _scale(1.5, 1, 1))),
    "tilted triangle": S.Transformed(S.Triangle((0, 0, 0), (1, 0, 0), (0, 1, 0)), _rot(1, 40)),
    "tilted plane": S.Transformed(S.Plane((0, 0, 0), (0, 1, 0)), _affine(_move(0, -0.5, 0), _rot(2, 10))),
}


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _special_points(shape):
    """Points on rims, edges, vertices and silhouettes of ``shape`` (object space for a
    transformed one, mapped to world)."""
    rng = np.random.default_rng(5)
    base = shape.shape if isinstance(shape, S.Transformed) else shape
    n = 200
    a = rng.uniform(0, 2 * np.pi, n)
    pts = []
    if isinstance(base, S.Box):
        lo, hi = base.lo, base.hi
        for fixed in ((0, 1), (1, 2), (0, 2)):  # edges: two coordinates at a bound
            p = rng.uniform(lo, hi, (n, 3))
            for k in fixed:
                p[:, k] = np.where(rng.random(n) < 0.5, lo[k], hi[k])
            pts.append(p)
        pts.append(np.where(rng.random((n, 3)) < 0.5, lo, hi))  # vertices
    elif isinstance(base, S.Cylinder):
        c, r, h = base.center, base.radius, base.height
        y = np.where(rng.random(n) < 0.5, -0.5 * h, 0.5 * h)
        pts.append(c + np.stack([r * np.cos(a), y, r * np.sin(a)], 1))  # the rims
        pts.append(c + np.stack([r * np.cos(a), rng.uniform(-0.5, 0.5, n) * h, r * np.sin(a)], 1))
    elif isinstance(base, S.Cone):
        c, r, h = base.center, base.radius, base.height
        pts.append(c + np.stack([r * np.cos(a), np.full(n, -0.5 * h), r * np.sin(a)], 1))  # the base rim
        pts.append(np.repeat(base.apex[None], 20, axis=0))
    elif isinstance(base, (S.Polygon, S.Triangle)):
        v = base.vertices if isinstance(base, S.Polygon) else base.v
        w = np.roll(v, -1, axis=0)
        i = rng.integers(0, len(v), n)
        f = rng.random(n)[:, None]
        pts.append(v[i] + f * (w[i] - v[i]))  # edges
        pts.append(v)
    elif isinstance(base, (S.Sphere, S.Ellipsoid)):
        c = base.center
        radii = np.full(3, base.radius) if isinstance(base, S.Sphere) else base.radii
        pts.append(c + radii * _unit(rng.normal(size=(n, 3))))
    if not pts:
        return np.empty((0, 3))
    p = np.concatenate(pts)
    if isinstance(shape, S.Transformed):
        p = p @ shape.linear.T + shape.offset
    return p


def _centre_and_size(shape):
    lo, hi = shape.bounds()
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        return np.zeros(3), 2.0
    return 0.5 * (lo + hi), float(np.max(hi - lo))


def _rays(shape, seed=0):
    """(o (N, 3), d (N, 3)): from outside towards the shape and its special points, from
    inside its bounds, grazing its silhouette, along the axes, from a million units away."""
    rng = np.random.default_rng(seed)
    c, size = _centre_and_size(shape)
    n = 1500
    os_, ds = [], []
    # from a shell around the shape towards points in its bounds
    o = c + 2.5 * size * _unit(rng.normal(size=(n, 3)))
    target = c + 0.6 * size * rng.uniform(-1, 1, (n, 3))
    os_.append(o)
    ds.append(_unit(target - o))
    # from inside the bounds, any way
    os_.append(c + 0.5 * size * rng.uniform(-1, 1, (n, 3)))
    ds.append(_unit(rng.normal(size=(n, 3))))
    # towards rims, edges and vertices, from near and from 1e6 away
    sp = _special_points(shape)
    for dist in (3.0 * size, 1e6):
        o = sp + dist * _unit(rng.normal(size=sp.shape))
        os_.append(o)
        ds.append(_unit(sp - o))
    # grazing: tangent to a sphere around the centre at the shape's size, nudged by ulps
    u = _unit(rng.normal(size=(n, 3)))
    dd = _unit(np.cross(u, rng.normal(size=(n, 3))))
    radius = 0.5 * size * rng.choice([1.0, 1 + 1e-15, 1 - 1e-15, 0.999, 0.5], n)
    os_.append(c + radius[:, None] * u - 4 * size * dd)
    ds.append(dd)
    if isinstance(shape, S.Sphere):  # its own silhouette exactly
        os_.append(shape.center + shape.radius * u - 4 * size * dd)
        ds.append(dd)
    # along the axes (zero components in d), through the centre region
    ax = np.repeat(np.eye(3), 40, axis=0) * rng.choice([-1.0, 1.0], (120, 1))
    os_.append(c - 3 * size * ax + 0.5 * size * rng.uniform(-1, 1, (120, 3)))
    ds.append(ax)
    return np.concatenate(os_), np.concatenate(ds)


def _bits(x):
    return np.ascontiguousarray(x, dtype=np.float64).view(np.int64)


@pytest.fixture(scope="module")
def table():
    return shape_table(list(SHAPES.values()))


@pytest.mark.parametrize("k, name", list(enumerate(SHAPES)))
def test_compiled_t_is_numpys_bit_for_bit(table, k, name):
    shape = SHAPES[name]
    o, d = _rays(shape, seed=k)
    ref = intersect(shape, o, d)
    got = K.intersect(table, k, o, d)
    np.testing.assert_array_equal(_bits(got), _bits(ref), err_msg=name)
    if name != "degenerate triangle":
        assert np.isfinite(ref).sum() > 100, name  # the rays do test the shape
    # one origin shared by every ray
    np.testing.assert_array_equal(_bits(K.intersect(table, k, o[0], d[:300])), _bits(intersect(shape, o[0], d[:300])))


@pytest.mark.parametrize("k, name", list(enumerate(SHAPES)))
def test_compiled_normals_are_numpys_bit_for_bit(table, k, name):
    shape = SHAPES[name]
    o, d = _rays(shape, seed=100 + k)
    t = intersect(shape, o, d)
    hit = np.isfinite(t)
    p = o[hit] + t[hit, None] * d[hit]  # as numpy_scene.normals makes the points
    # and points near rims and edges, where the closed shapes choose between faces
    p = np.concatenate([p, _special_points(shape)])
    np.testing.assert_array_equal(_bits(K.normal_at(table, k, p)), _bits(normal(shape, p)), err_msg=name)


def test_sphere_roots_are_the_cancellation_free_ones():
    # Far along the ray the textbook (−b ± √D) form loses the near root; the compiled
    # sphere keeps it to a few ulps, like the numpy one, from 1e6 away.
    s = S.Sphere((0.0, 0.0, 0.0), 1.0)
    tab = shape_table([s])
    o = np.array([[0.0, 0.0, 1e6], [0.3, 0.4, 1e6]])
    d = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, -1.0]])
    t = K.intersect(tab, 0, o, d)
    np.testing.assert_allclose(t, [1e6 - 1.0, 1e6 - np.sqrt(1 - 0.25)], rtol=0, atol=1e-9)
    # a ray from inside meets the far wall: t = q, the positive root
    assert K.intersect(tab, 0, np.zeros(3), d[:1])[0] == 1.0


def test_axis_parallel_rays_divide_as_numpy_does():
    # zero direction components: x/0 is ±inf or NaN as in numpy, never an exception
    shapes = [S.Box((-1, -1, -1), (1, 1, 1)), S.Cylinder((0, 0, 0), 1, 2), S.Cone((0, 0, 0), 1, 2),
              S.Triangle((0, 0, 0), (1, 0, 0), (0, 1, 0)), S.Polygon(SQUARE), S.Plane((0, 0, 0), (0, 1, 0))]
    tab = shape_table(shapes)
    o = np.array([[0.5, 0.2, -4.0], [-4, 0.3, 0.1], [0.1, -4, 0.2], [1.0, 0.0, -3.0], [0.2, 0.2, 0.0]])
    d = np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [1.0, 0, 0]])
    for k, s in enumerate(shapes):
        np.testing.assert_array_equal(_bits(K.intersect(tab, k, o, d)), _bits(intersect(s, o, d)))


def test_table_layout():
    shapes = list(SHAPES.values())
    tab = shape_table(shapes, ids=np.arange(len(shapes))[::-1], material=np.arange(len(shapes)) % 3)
    assert tab.kind.dtype == np.int8 and tab.params.shape == (len(shapes), K.PARAMS)
    assert tab.ids[0] == len(shapes) - 1 and tab.material[4] == 1
    transformed = [k for k, s in enumerate(shapes) if isinstance(s, S.Transformed)]
    assert np.array_equal(np.nonzero(tab.xform >= 0)[0], transformed)
    assert tab.transforms.shape == (len(transformed), 3, 4)
    k = transformed[0]
    np.testing.assert_array_equal(tab.transforms[tab.xform[k], :, :3], shapes[k].inv)
    np.testing.assert_array_equal(tab.transforms[tab.xform[k], :, 3], shapes[k].offset)
    star = list(SHAPES).index("concave polygon")
    assert tab.kind[star] == K.POLYGON
    np.testing.assert_array_equal(tab.verts[tab.vstart[star]:tab.vstart[star + 1]], shapes[star]._2d)
    assert tab.vstart[-1] == len(tab.verts)
    tilted = list(SHAPES).index("tilted polygon")  # a transformed polygon keeps its inner vertices
    assert tab.kind[tilted] == K.POLYGON and tab.vstart[tilted + 1] - tab.vstart[tilted] == len(STAR)
    with pytest.raises(TypeError, match="transformed shape inside"):
        shape_table([S.Transformed(S.Transformed(S.Sphere((0, 0, 0), 1), SHEAR), SHEAR)])
    with pytest.raises(TypeError, match="no compiled intersection"):
        shape_table([S.Shape()])


def test_scene_table_has_the_scenes_ids_and_materials():
    from raycaster.meshes import Mesh

    mesh = Mesh(np.array([[0, 0, 3.0], [1, 0, 3], [0, 1, 3]]), np.array([[0, 1, 2]]))
    scene = Scene([S.Sphere((0, 0, 0), 1, material=1), mesh, S.Box((2, 2, 2), (3, 3, 3)),
                   S.Transformed(S.Sphere((0, 0, 0), 1, material=0), _move(5, 0, 0))],
                  materials=[Material(), Material()])
    tab = scene.table
    np.testing.assert_array_equal(tab.ids, [0, 2, 3])
    np.testing.assert_array_equal(tab.material, [1, 2, 0])  # −1: the default material, last
    # the shapes as the scene keeps them: centred
    o = np.array([[0.0, 0.0, -10.0]]) - scene.centre
    d = np.array([[0.0, 0.0, 1.0]])
    assert K.intersect(tab, 0, o, d)[0] == intersect(scene.shapes[0], o, d)[0]


@njit(nogil=True)
def _nearest_of_all(table, o, d):
    best, row = np.inf, -1
    for k in range(table.kind.shape[0]):
        t = K.hit(table, k, (o[0], o[1], o[2]), (d[0], d[1], d[2]))
        if t < best:
            best, row = t, k
    return best, row


def test_a_compiled_caller_takes_the_table_as_an_argument():
    # what a tile kernel does: hit() per ray and shape, the table passed in
    shapes = [S.Sphere((0, 0, 5.0), 1.0), S.Box((-1, -1, 2), (1, 1, 3)), S.Plane((0, 0, 10), (0, 0, 1))]
    tab = shape_table(shapes)
    t, k = _nearest_of_all(tab, np.zeros(3), np.array([0.0, 0.0, 1.0]))
    assert (t, k) == (2.0, 1)
