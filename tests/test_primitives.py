"""The analytic primitives of the scene issue: closed-form hits and normals computed
here, each shape against its own tessellation rendered through Embree, and
transformed shapes against the same shape built directly in world coordinates."""
import math

import numpy as np
import pytest
import trimesh
from geometry import ray_grid, unit

from raycaster import Camera, Mesh, Scene, render
from raycaster.scenefile import load_scene
from raycaster.shapes import Box, Cone, Cylinder, Ellipsoid, Polygon, Sphere, Transformed, Triangle
from raycaster.tools.numpy_shapes import intersect, normal

RNG_SEED = 426


def random_rays(n, centre, spread, seed=RNG_SEED):
    """Rays from points on a sphere of radius 4·spread aimed near ``centre``."""
    rng = np.random.default_rng(seed)
    o = centre + 4 * spread * unit(rng.normal(size=(n, 3)))
    target = centre + spread * rng.uniform(-1, 1, size=(n, 3))
    return o, unit(target - o)


# ------------------------------------------------------------ closed forms

def test_box_hits_and_normals_with_corners_in_any_order():
    lo, hi = np.array([-1.0, -0.5, -2.0]), np.array([2.0, 1.5, 0.5])
    for a, b in ((lo, hi), (hi, lo), ((2.0, -0.5, 0.5), (-1.0, 1.5, -2.0))):
        box = Box(a, b)
        assert np.array_equal(box.lo, lo) and np.array_equal(box.hi, hi)
    box = Box(hi, lo)
    # rays along each axis, from both sides, through a grid of inside points
    pts = np.array([[0.3, 0.2, -0.7], [-0.9, 1.4, 0.4], [1.9, -0.4, -1.9]])
    for axis in range(3):
        for sign in (1.0, -1.0):
            d = np.zeros((len(pts), 3))
            d[:, axis] = -sign
            o = pts.copy()
            o[:, axis] = 10.0 * sign
            t = intersect(box, o, d)
            face = hi[axis] if sign > 0 else lo[axis]
            np.testing.assert_allclose(t, 10.0 * sign - face if sign > 0 else face + 10.0, rtol=1e-15)
            n = normal(box, o + t[:, None] * d)
            ref = np.zeros((len(pts), 3))
            ref[:, axis] = sign
            assert np.array_equal(n, ref)
    # from inside: the exit point; beside it: a miss; parallel to a face outside it: a miss
    t = intersect(box, np.array([0.0, 0.0, 0.0]), np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]))
    np.testing.assert_allclose(t, [2.0, 2.0])
    t = intersect(box, np.array([[3.0, 0.0, 5.0], [0.0, 1.5 + 1e-9, 5.0]]), np.array([[0.0, 0.0, -1.0]] * 2))
    assert np.all(t == np.inf)
    with pytest.raises(ValueError, match="zero extent along y"):
        Box((0, 1, 0), (1, 1, 1))


def test_box_diagonal_ray_hits_the_corner_region_like_the_slab_formula():
    box = Box((-1, -1, -1), (1, 1, 1))
    o, d = random_rays(2000, np.zeros(3), 1.2)
    t = intersect(box, o, d)
    with np.errstate(divide="ignore"):
        t1, t2 = (-1 - o) / d, (1 - o) / d
    near = np.minimum(t1, t2).max(axis=1)
    far = np.maximum(t1, t2).min(axis=1)
    ref = np.where((near <= far) & (near > 0), near, np.inf)
    assert np.isfinite(ref).sum() > 500 and np.isinf(ref).sum() > 100
    np.testing.assert_allclose(t, ref, rtol=1e-14)


def test_cylinder_side_caps_and_misses():
    c, r, h = np.array([0.5, -1.0, 0.2]), 0.8, 1.6
    cyl = Cylinder(c, r, h)
    # horizontal rays along −z hit the side at z = cz + sqrt(r² − x²)
    x = np.array([-0.7, -0.2, 0.0, 0.5, 0.79])
    y = np.array([-0.7, 0.0, 0.3, -0.79, 0.1])
    o = np.stack([c[0] + x, c[1] + y, np.full_like(x, 10.0)], axis=1)
    d = np.tile([0.0, 0.0, -1.0], (len(x), 1))
    t = intersect(cyl, o, d)
    zs = np.sqrt(r * r - x * x)
    np.testing.assert_allclose(t, 10.0 - (c[2] + zs), rtol=1e-14)
    np.testing.assert_allclose(normal(cyl, o + t[:, None] * d), np.stack([x, 0 * x, zs], 1) / r, atol=1e-14)
    # vertical rays hit the caps
    o = np.array([[c[0] + 0.3, 5.0, c[2] - 0.4], [c[0] - 0.1, -5.0, c[2] + 0.7]])
    d = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])
    t = intersect(cyl, o, d)
    np.testing.assert_allclose(t, [5.0 - (c[1] + h / 2), (c[1] - h / 2) + 5.0], rtol=1e-14)
    assert np.array_equal(normal(cyl, o + t[:, None] * d), [[0, 1, 0], [0, -1, 0]])
    # beyond the radius, above the top, and an oblique ray through the top cap into the side
    o = np.array([[c[0] + 0.81, c[1], 10.0], [c[0], c[1] + h / 2 + 0.01, 10.0]])
    assert np.all(intersect(cyl, o, np.array([[0.0, 0.0, -1.0]] * 2)) == np.inf)
    o = c + np.array([0.0, 2.0, 0.0])
    d = unit(np.array([[0.0, -1.0, 0.3]]))
    t = intersect(cyl, o, d)
    np.testing.assert_allclose(t, (2.0 - h / 2) / -d[0, 1], rtol=1e-14)  # the top cap
    inside = c + np.array([0.0, 0.0, 0.0])
    t = intersect(cyl, inside, np.array([[1.0, 0.0, 0.0]]))
    np.testing.assert_allclose(t, [r], rtol=1e-15)


def test_cone_side_base_and_apex_region():
    c, r, h = np.array([-0.3, 0.4, 1.0]), 1.2, 2.0
    cone = Cone(c, r, h)
    apex_y = c[1] + h / 2
    k = r / h
    # horizontal rays along −z at height y: radius there is k·(apex_y − y)
    y = np.array([-0.9, -0.5, 0.0, 0.6, 0.95]) + c[1]
    x = np.array([0.0, 0.3, -0.2, 0.1, 0.0])
    rho = k * (apex_y - y)
    o = np.stack([c[0] + x, y, np.full_like(x, 8.0)], axis=1)
    d = np.tile([0.0, 0.0, -1.0], (len(x), 1))
    t = intersect(cone, o, d)
    z = np.sqrt(rho * rho - x * x)
    np.testing.assert_allclose(t, 8.0 - (c[2] + z), rtol=1e-13)
    # the outward normal is the gradient of x² + z² − k²(y − apex_y)², pointing up the side
    p = o + t[:, None] * d
    grad = np.stack([x, k * k * (apex_y - y), z], axis=1)
    np.testing.assert_allclose(normal(cone, p), unit(grad), atol=1e-12)
    # a ray from below hits the base disc; a vertical ray from above hits the side where ρ = |x|
    o = np.array([[c[0] + 0.5, -10.0, c[2]], [c[0] + 0.6, 10.0, c[2]]])
    d = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]])
    t = intersect(cone, o, d)
    np.testing.assert_allclose(t, [c[1] - h / 2 + 10.0, 10.0 - (apex_y - 0.6 / k)], rtol=1e-13)
    np.testing.assert_allclose(normal(cone, o[:1] + t[:1, None] * d[:1]), [[0.0, -1.0, 0.0]])
    # above the apex, and outside the base radius: misses
    o = np.array([[c[0], apex_y + 0.01, 8.0], [c[0] + r + 0.01, c[1] - h / 2 + 1e-3, 8.0]])
    assert np.all(intersect(cone, o, np.array([[0.0, 0.0, -1.0]] * 2)) == np.inf)


def test_cone_ray_parallel_to_the_side_has_its_single_root():
    cone = Cone((0, 0, 0), 1.0, 1.0)  # apex (0, .5, 0), side slope 1
    d = unit(np.array([[1.0, -1.0, 0.0]]))  # parallel to the side line x = 0.5 − y
    o = np.array([-1.0, 0.5, 0.0])  # meets the other side line x = y − 0.5 at y = 0
    t = intersect(cone, o, d)
    p = o + t[0] * d[0]
    np.testing.assert_allclose(p, [-0.5, 0.0, 0.0], atol=1e-14)


def test_ellipsoid_hits_and_normals_against_the_quadric():
    c, rad = np.array([1.0, -2.0, 0.5]), np.array([2.0, 0.7, 1.3])
    e = Ellipsoid(c, rad)
    o, d = random_rays(3000, c, 2.0)
    t = intersect(e, o, d)
    # textbook quadratic of |(o + t d − c)/rad|² = 1, fine at this scale
    f, g = (o - c) / rad, d / rad
    A, B, C = (g * g).sum(1), 2 * (f * g).sum(1), (f * f).sum(1) - 1
    disc = B * B - 4 * A * C
    with np.errstate(invalid="ignore"):
        t0 = (-B - np.sqrt(disc)) / (2 * A)
    ref = np.where(disc >= 0, t0, np.inf)
    assert np.isfinite(ref).sum() > 800 and np.isinf(ref).sum() > 800
    np.testing.assert_allclose(t, ref, rtol=1e-10)
    hit = np.isfinite(t)
    p = o[hit] + t[hit, None] * d[hit]
    np.testing.assert_allclose(normal(e, p), unit((p - c) / rad ** 2), atol=1e-13)
    with pytest.raises(ValueError, match="positive radii"):
        Ellipsoid((0, 0, 0), (1, 0, 1))


def test_ellipsoid_far_from_the_origin_keeps_its_digits():
    # a thin ellipsoid 1e6 away seen from 10 units: the stable form gives the front face
    c = np.array([1e6, 0.0, 0.0])
    e = Ellipsoid(c, (0.5, 2.0, 1.0))
    o = c + np.array([10.0, 0.3, -0.2])
    d = np.array([[-1.0, 0.0, 0.0]])
    x = 0.5 * math.sqrt(1 - (0.3 / 2.0) ** 2 - 0.2 ** 2)
    np.testing.assert_allclose(intersect(e, o, d), [10.0 - x], rtol=1e-12)


STAR = np.array([[math.cos(math.pi / 2 + k * math.pi / 5) * (1.0 if k % 2 == 0 else 0.4),
                  math.sin(math.pi / 2 + k * math.pi / 5) * (1.0 if k % 2 == 0 else 0.4), 0.0]
                 for k in range(10)])


def in_triangle_2d(p, a, b, c):
    def side(u, v, w):
        return (v[0] - u[0]) * (w[..., 1] - u[1]) - (v[1] - u[1]) * (w[..., 0] - u[0])
    s1, s2, s3 = side(a, b, p), side(b, c, p), side(c, a, p)
    return ((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))


def test_concave_star_polygon_inside_is_the_union_of_its_pieces():
    poly = Polygon(STAR + (0.0, 0.0, -1.0))
    np.testing.assert_allclose(poly.n, [0, 0, 1])  # counter-clockwise seen from +z
    rng = np.random.default_rng(RNG_SEED)
    xy = rng.uniform(-1.1, 1.1, size=(4000, 2))
    o = np.concatenate([xy, np.full((len(xy), 1), 3.0)], axis=1)
    d = np.tile([0.0, 0.0, -1.0], (len(xy), 1))
    t = intersect(poly, o, d)
    # reference: the star is the inner pentagon (fan of triangles) plus five tip triangles
    inner = STAR[1::2, :2]
    ref = np.zeros(len(xy), bool)
    for k in range(5):
        ref |= in_triangle_2d(xy, np.zeros(2), inner[k], inner[(k + 1) % 5])
        ref |= in_triangle_2d(xy, STAR[2 * k, :2], STAR[2 * k - 1, :2], STAR[2 * k + 1, :2])
    # leave out points within a hair of an edge, where either answer is right
    edges = np.stack([STAR[:, :2], np.roll(STAR[:, :2], -1, axis=0)], axis=1)
    a, b = edges[:, 0], edges[:, 1]
    ab = b - a
    s = np.clip((((xy[:, None] - a) * ab).sum(-1)) / (ab * ab).sum(-1), 0, 1)
    dist = np.linalg.norm(xy[:, None] - (a + s[..., None] * ab), axis=-1).min(axis=1)
    far = dist > 1e-9
    assert ref.sum() > 400 and (~ref).sum() > 400
    assert np.array_equal(np.isfinite(t[far]), ref[far])
    np.testing.assert_allclose(t[ref & far], 4.0, rtol=1e-15)
    assert np.array_equal(normal(poly, o[:3]), np.tile([0.0, 0.0, 1.0], (3, 1)))


def test_self_intersecting_pentagram_follows_the_even_odd_rule():
    pts = np.array([[math.cos(math.pi / 2 + k * 4 * math.pi / 5), math.sin(math.pi / 2 + k * 4 * math.pi / 5), 0]
                    for k in range(5)])
    poly = Polygon(pts)
    o = np.array([[0.0, 0.0, 1.0], [0.0, 0.8, 1.0], [0.0, -0.9, 1.0]])
    t = intersect(poly, o, np.tile([0.0, 0.0, -1.0], (3, 1)))
    # the centre pentagon is crossed twice (outside); a tip once (inside); below the star, outside
    assert t[0] == np.inf and t[1] == 1.0 and t[2] == np.inf


def test_polygon_in_a_tilted_plane_and_its_refusals():
    # an L shape in the plane x + y + z = 1, wound counter-clockwise seen from (1, 1, 1)
    u, v = unit([1.0, -1.0, 0.0]), unit([1.0, 1.0, -2.0])
    base = np.array([1.0, 1.0, 1.0]) / 3
    L2 = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)
    poly = Polygon(base + L2[:, :1] * u + L2[:, 1:] * v)
    np.testing.assert_allclose(poly.n, unit([1.0, 1.0, 1.0]), atol=1e-15)
    pts2 = np.array([[0.5, 0.5], [1.5, 0.5], [0.5, 1.5], [1.5, 1.5], [2.5, 0.5]])
    target = base + pts2[:, :1] * u + pts2[:, 1:] * v
    o = target + 5.0 * poly.n
    t = intersect(poly, o, np.tile(-poly.n, (len(o), 1)))
    np.testing.assert_allclose(t[:3], 5.0, rtol=1e-13)
    assert np.all(t[3:] == np.inf)  # the notch of the L and beyond it
    with pytest.raises(ValueError, match="not planar"):
        Polygon([[0, 0, 0], [1, 0, 0], [1, 1, 0.01], [0, 1, 0]])
    with pytest.raises(ValueError, match="degenerate"):
        Polygon([[0, 0, 0], [1, 1, 1], [2, 2, 2]])
    with pytest.raises(ValueError, match="at least 3"):
        Polygon([[0, 0, 0], [1, 0, 0]])


ALL_SHAPES = [
    Box((-1, -0.5, -0.7), (0.8, 0.9, 0.6)),
    Cylinder((0.1, 0.2, -0.1), 0.9, 1.4),
    Cone((0.0, -0.2, 0.1), 1.0, 1.5),
    Ellipsoid((0.2, 0.0, 0.0), (1.2, 0.6, 0.9)),
    Polygon(STAR),
    Sphere((0.0, 0.1, 0.0), 1.0),
    Transformed(Cylinder((0, 0, 0), 0.5, 1.0), [[1, 0.3, 0, 0.1], [0, 1, 0, 0], [0, 0.2, 2, 0], [0, 0, 0, 1]]),
]


@pytest.mark.parametrize("shape", ALL_SHAPES, ids=lambda s: type(s).__name__ + "-" + s.kind)
def test_intersect_is_nan_free_positive_and_re_intersects(shape):
    o, d = random_rays(3000, np.zeros(3), 1.5)
    # add axis-parallel directions (zeros in d) through the centre region
    ax = np.repeat(np.eye(3), 10, axis=0) * np.repeat([1, -1] * 15, 3).reshape(30, 3)
    o = np.concatenate([o, -4.0 * ax + np.random.default_rng(1).uniform(-0.5, 0.5, (30, 3))])
    d = np.concatenate([d, ax])
    t = intersect(shape, o, d)
    assert t.dtype == np.float64 and t.shape == (len(d),)
    assert not np.isnan(t).any()
    assert np.all((t > 0) | (t == np.inf))
    hit = np.isfinite(t)
    assert hit.sum() > 150
    # the same rays with a shared (3,) origin give the same answer as per-ray origins
    np.testing.assert_array_equal(intersect(shape, o[0], d[:50]), intersect(shape, np.tile(o[0], (50, 1)), d[:50]))
    # the hit point is on the surface: a ray started a little before it hits at the remaining distance
    p = o[hit] + t[hit, None] * d[hit]
    back = 1e-3
    t2 = intersect(shape, p - back * d[hit], d[hit])
    np.testing.assert_allclose(t2, back, rtol=1e-6)
    n = normal(shape, p)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=1e-12)
    lo, hi = shape.bounds()
    assert np.all(p >= lo - 1e-9) and np.all(p <= hi + 1e-9)
    # shifted moves every hit by the offset
    off = np.array([3.0, -2.0, 1.0])
    np.testing.assert_allclose(intersect(shape.shifted(off), o + off, d), t, rtol=1e-12)
    assert shape.convex


@pytest.mark.parametrize("shape", ALL_SHAPES[:4] + ALL_SHAPES[5:], ids=lambda s: type(s).__name__)
def test_closed_shapes_have_outward_normals(shape):
    """A ray from outside enters against the outward normal (d·n < 0)."""
    o, d = random_rays(2000, np.zeros(3), 1.5, seed=7)
    t = intersect(shape, o, d)
    hit = np.isfinite(t)
    n = normal(shape, o[hit] + t[hit, None] * d[hit])
    assert np.all((n * d[hit]).sum(1) < 1e-12)


# ------------------------------------------------- against tessellations

Y_UP = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1.0]])  # z axis -> y axis


def translate(v):
    m = np.eye(4)
    m[:3, 3] = v
    return m


def tessellations():
    """(analytic shape, tessellation mesh, sagitta bound, normal angle bound in radians)."""
    out = []
    n = 256
    c = np.array([0.2, -0.1, 0.3])
    cyl = trimesh.creation.cylinder(radius=1.0, height=1.6, sections=n)
    cyl.apply_transform(translate(c) @ Y_UP)
    out.append((Cylinder(c, 1.0, 1.6), cyl, 1.0 - math.cos(math.pi / n), 2 * math.pi / n))
    cone = trimesh.creation.cone(radius=1.0, height=1.8, sections=n)
    cone.apply_transform(translate(c - (0, 0.9, 0)) @ Y_UP)
    out.append((Cone(c, 1.0, 1.8), cone, 1.0 - math.cos(math.pi / n), 2 * math.pi / n))
    rad = np.array([1.3, 0.7, 0.9])
    ico = trimesh.creation.icosphere(subdivisions=5, radius=1.0)
    sag = 1.0 - np.linalg.norm(ico.triangles_center, axis=1).min()
    ell = trimesh.Trimesh(ico.vertices * rad + c, ico.faces, process=False)
    # exact normals at a face's corners bound the facet normal's error
    en = unit((ell.vertices - c) / rad ** 2)[ell.faces]
    spread = max(np.arccos(np.clip((en[:, a] * en[:, b]).sum(1), -1, 1)).max() for a, b in ((0, 1), (1, 2), (0, 2)))
    out.append((Ellipsoid(c, rad), ell, rad.max() * sag, spread))
    box = trimesh.creation.box(bounds=[[-1, -0.6, -0.4], [0.9, 0.8, 0.7]])
    out.append((Box((0.9, 0.8, 0.7), (-1, -0.6, -0.4)), box, 0.0, 0.0))
    hexagon = np.array([[math.cos(k * math.pi / 3), 0.3, -math.sin(k * math.pi / 3)] for k in range(6)])
    fan = np.array([[0, k, k + 1] for k in range(1, 5)])
    out.append((Polygon(hexagon), trimesh.Trimesh(hexagon, fan, process=False), 0.0, 0.0))
    star_faces = [[10, 2 * k + 1, (2 * k + 3) % 10] for k in range(5)]
    star_faces += [[2 * k - 1 if k else 9, 2 * k, 2 * k + 1] for k in range(5)]
    star = trimesh.Trimesh(np.concatenate([STAR, [[0, 0, 0]]]), star_faces, process=False)
    out.append((Polygon(STAR), star, 0.0, 0.0))
    return out


@pytest.mark.parametrize("shape,tess,sagitta,angle", tessellations(),
                         ids=["cylinder", "cone", "ellipsoid", "box", "hexagon", "star"])
def test_primitive_against_its_tessellation_through_embree(shape, tess, sagitta, angle):
    W, H = 120, 90
    hits = []
    for eye in ((0.3, 1.8, 2.8), (-2.2, -1.1, 1.5)):
        cam = Camera(eye, -np.asarray(eye), (0, 1, 0), 0.45)
        a = render(Scene([shape]), cam, W, H, "normals")
        m = render(Scene([Mesh(tess.vertices, tess.faces)]), cam, W, H, "normals", smooth=False)
        d = ray_grid(cam, W, H)
        both = np.isfinite(a.t) & np.isfinite(m.t)
        # exact normals (facing the viewer) at the analytic hits
        na = a.normals.astype(np.float64)
        cos = -(na * d).sum(-1)
        # leave out silhouettes, creases (cap rims, box edges) and grazing views
        ok = both.copy()
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                nb = np.roll(np.roll(na, dy, 0), dx, 1)
                ok &= np.roll(np.roll(both, dy, 0), dx, 1) & ((na * nb).sum(-1) > math.cos(0.3))
        ok[[0, -1], :] = False
        ok[:, [0, -1]] = False
        ok &= cos > 0.25
        assert ok.sum() > 800
        # where one hits and the other misses, only at the silhouette
        assert (np.isfinite(a.t) != np.isfinite(m.t)).sum() < 0.02 * W * H
        tol = sagitta / 0.25 + 2e-6 * np.abs(a.t[ok]).max()
        assert np.abs(a.t[ok] - m.t[ok]).max() <= tol
        cosang = (na[ok] * m.normals[ok]).sum(-1)
        assert np.arccos(np.clip(cosang, -1, 1)).max() <= angle + 1e-3
        hits.append(ok.sum())
    assert min(hits) > 0


# ------------------------------------- transformed against built directly

def rot_y(deg):
    a = math.radians(deg)
    m = np.eye(4)
    m[0, 0], m[0, 2], m[2, 0], m[2, 2] = math.cos(a), math.sin(a), -math.sin(a), math.cos(a)
    return m


def test_scaled_sphere_is_the_ellipsoid():
    M = translate((1.0, -0.5, 2.0)) @ np.diag([2.0, 0.5, 1.2, 1.0])
    ts = Transformed(Sphere((0, 0, 0), 1.0), M)
    e = Ellipsoid((1.0, -0.5, 2.0), (2.0, 0.5, 1.2))
    o, d = random_rays(3000, np.array([1.0, -0.5, 2.0]), 2.0)
    t1, t2 = intersect(ts, o, d), intersect(e, o, d)
    assert np.array_equal(np.isfinite(t1), np.isfinite(t2)) and np.isfinite(t1).sum() > 500
    hit = np.isfinite(t1)
    np.testing.assert_allclose(t1[hit], t2[hit], rtol=1e-12)
    p = o[hit] + t1[hit, None] * d[hit]
    np.testing.assert_allclose(normal(ts, p), normal(e, p), atol=1e-12)
    np.testing.assert_allclose(np.array(ts.bounds()), np.array(e.bounds()), atol=1e-15)


def test_translated_and_rotated_boxes_against_boxes_built_in_world_coordinates():
    box = Box((-1.0, -0.5, -0.25), (1.0, 0.5, 0.25))
    o, d = random_rays(3000, np.array([2.0, 1.0, 0.0]), 1.5)
    # a quarter turn about y and a move: the box with x and z extents swapped, moved
    M = translate((2.0, 1.0, 0.0)) @ rot_y(90)
    M[np.abs(M) < 1e-15] = 0.0
    direct = Box((1.75, 0.5, -1.0), (2.25, 1.5, 1.0))
    tt = Transformed(box, M)
    t1, t2 = intersect(tt, o, d), intersect(direct, o, d)
    assert np.isfinite(t2).sum() > 500
    assert np.array_equal(np.isfinite(t1), np.isfinite(t2))
    hit = np.isfinite(t1)
    np.testing.assert_allclose(t1[hit], t2[hit], rtol=1e-12)
    p = o[hit] + t1[hit, None] * d[hit]
    np.testing.assert_allclose(normal(tt, p), normal(direct, p), atol=1e-12)
    # turned 30 degrees: against its twelve faces as float64 triangles in world coordinates
    M = translate((2.0, 1.0, 0.0)) @ rot_y(30)
    tt = Transformed(box, M)
    cube = trimesh.creation.box(bounds=[box.lo, box.hi])
    wv = cube.vertices @ M[:3, :3].T + M[:3, 3]
    tris = [Triangle(*wv[f]) for f in cube.faces]
    t_tri = np.min([intersect(tr, o, d) for tr in tris], axis=0)
    t1 = intersect(tt, o, d)
    assert np.array_equal(np.isfinite(t1), np.isfinite(t_tri))
    hit = np.isfinite(t1)
    np.testing.assert_allclose(t1[hit], t_tri[hit], rtol=1e-12)
    k = np.argmin([intersect(tr, o[hit], d[hit]) for tr in tris], axis=0)
    n_tri = np.array([tr.n for tr in tris])[k]
    np.testing.assert_allclose(normal(tt, o[hit] + t1[hit, None] * d[hit]), n_tri, atol=1e-9)


def test_scene_file_group_scale_renders_like_the_ellipsoid_command(tmp_path):
    grouped = tmp_path / "grouped.scn"
    grouped.write_text("camera 0 0 8  0 0 -1  0 1 0  0.4 0.01 100\n"
                       "begin -1  1 0 0 0.5   0 0.5 0 0   0 0 2 -1   0 0 0 1\n"
                       "  sphere -1  0 0 0  1.5\nend\n")
    direct = tmp_path / "direct.scn"
    direct.write_text("camera 0 0 8  0 0 -1  0 1 0  0.4 0.01 100\n"
                      "ellipsoid -1  0.5 0 -1  1.5 0.75 3\n")
    a, b = load_scene(grouped), load_scene(direct)
    assert a.prim_kind == ["sphere"] and b.prim_kind == ["ellipsoid"]
    ra = render(a, a.camera, 80, 60, "normals")
    rb = render(b, b.camera, 80, 60, "normals")
    assert np.array_equal(ra.ids, rb.ids) and (ra.ids == 0).sum() > 300
    hit = ra.ids == 0
    np.testing.assert_allclose(ra.t[hit], rb.t[hit], rtol=1e-12)
    np.testing.assert_allclose(ra.normals[hit], rb.normals[hit], atol=1e-6)


def test_rotated_cylinder_in_a_group_against_its_tessellation(tmp_path):
    """A cylinder turned onto the x axis by a group: the tessellation turned the same way."""
    scn = tmp_path / "c.scn"
    scn.write_text("begin -1  0 -1 0 0   1 0 0 0   0 0 1 0   0 0 0 1\n  cylinder -1 0 0 0  0.6 2.0\nend\n")
    scene = load_scene(scn)
    cam = Camera((1.0, 1.5, 4.0), (-1.0, -1.5, -4.0), (0, 1, 0), 0.4)
    mesh = trimesh.creation.cylinder(radius=0.6, height=2.0, sections=256)
    R = np.array([[0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]) @ Y_UP
    mesh.apply_transform(R)
    a = render(scene, cam, 100, 75, "depth")
    m = render(Scene([Mesh(mesh.vertices, mesh.faces)]), cam, 100, 75, "depth")
    both = np.isfinite(a.t) & np.isfinite(m.t)
    assert both.sum() > 1000
    assert (np.isfinite(a.t) != np.isfinite(m.t)).sum() < 0.02 * 100 * 75
    # the cylinder's axis is x: its extent along x is the height
    lo, hi = scene.bounds()
    np.testing.assert_allclose(hi - lo, [2.0, 1.2, 1.2], atol=1e-12)
    assert np.median(np.abs(a.t[both] - m.t[both])) < 1e-3


@pytest.mark.parametrize("far", [1e3, 1e6])
def test_cylinder_cone_and_ellipsoid_near_their_silhouettes_from_far_away(far):
    """Rays along −z from `far` away, grazing the side: t = far − sqrt((ρ − x)(ρ + x))."""
    y = np.array([0.0, -0.5, 0.3, 0.9])
    frac = np.array([0.5, 0.999, 0.99999, 0.9999999])
    d = np.tile([0.0, 0.0, -1.0], (len(y), 1))
    cases = [(Cylinder((0, 0, 0), 1.0, 2.0), np.ones_like(y)),
             (Cone((0, 0, 0), 1.0, 2.0), 0.5 * (1 - y)),
             (Ellipsoid((0, 0, 0), (1.0, 1.0, 1.0)), np.sqrt((1 - y) * (1 + y)))]
    for shape, rho in cases:
        x = rho * frac
        o = np.stack([x, y, np.full_like(x, far)], axis=1)
        ref = far - np.sqrt((rho - x) * (rho + x))
        np.testing.assert_allclose(intersect(shape, o, d), ref, rtol=4e-16 * 4, atol=0, err_msg=shape.kind)
