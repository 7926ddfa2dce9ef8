"""The reference tracer against closed forms computed here: it is the yardstick of
the accuracy figures, so it is checked on its own, without the fast path."""
import ast
import math
import os
from fractions import Fraction

import numpy as np
import pytest

from raycaster import shapes as S
from raycaster.camera import Camera
from raycaster.meshes import Mesh
from raycaster.scene import Scene
from raycaster.tools import reference as ref

HERE = os.path.dirname(os.path.abspath(__file__))


def rays_towards(o, targets):
    d = np.asarray(targets, float) - np.asarray(o, float)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_shares_no_code_with_the_fast_path():
    tree = ast.parse(open(os.path.join(HERE, "..", "raycaster", "tools", "reference.py")).read())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            imported.add(node.module or "")
        elif isinstance(node, ast.Import):
            imported.update(a.name for a in node.names)
    assert imported <= {"__future__", "math", "dataclasses", "numpy"}, imported


def test_camera_rays_follow_the_formula():
    cam = Camera((1.0, 2.0, 3.0), (0.2, -0.1, -1.0), (0.0, 1.0, 0.3), 0.6)
    W, H = 7, 5
    o, d = ref.camera_rays(cam, W, H, *ref.pixel_positions(W, H), centre=(1.0, 0.0, 0.0))
    np.testing.assert_array_equal(o, [0.0, 2.0, 3.0])
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-15)
    # The centre pixel of an odd image looks along towards; the top-left corner pixel
    # has a·tanΘ = −(1 − 1/W)·tanΘ along right and b = (1 − 1/H)·tanΘy along up.
    t = np.array([0.2, -0.1, -1.0]) / np.linalg.norm([0.2, -0.1, -1.0])
    np.testing.assert_allclose(d[(H // 2) * W + W // 2], t, atol=1e-15)
    r = np.cross(t, [0.0, 1.0, 0.3])
    r /= np.linalg.norm(r)
    u = np.cross(r, t)
    tx = math.tan(0.6)
    D = t - (1 - 1 / W) * tx * r + (1 - 1 / H) * tx * H / W * u
    np.testing.assert_allclose(d[0], D / np.linalg.norm(D), atol=1e-15)


def test_sphere_t_and_normal_closed_form():
    c, r = np.array([0.3, -0.2, -5.0]), 1.5
    rng = np.random.default_rng(0)
    o = np.zeros(3)
    d = rays_towards(o, c + rng.uniform(-1, 1, (200, 3)))
    t, n = ref.hit_shape(S.Sphere(c, r), o, d)
    b = d @ c
    disc = b * b - (c @ c - r * r)
    want = np.where(disc >= 0, b - np.sqrt(np.maximum(disc, 0)), np.inf)
    np.testing.assert_allclose(t, want, rtol=1e-13)
    hit = np.isfinite(want)
    np.testing.assert_allclose(n[hit], ((d[hit] * want[hit, None]) - c) / r, atol=1e-12)


def test_box_cylinder_cone_axis_rays():
    o = np.array([[0.1, 0.05, 5.0], [0.1, 9.0, 0.05], [3.0, -0.2, 0.0], [0.0, 0.2, 0.0]])
    d = np.array([[0.0, 0.0, -1.0], [0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    t, n = ref.hit_shape(S.Box((-1, -2, -3), (1, 2, 3)), o, d)
    np.testing.assert_allclose(t, [2.0, 7.0, 2.0, 1.0])  # the last starts inside
    np.testing.assert_allclose(n, [[0, 0, 1], [0, 1, 0], [1, 0, 0], [1, 0, 0]])
    # cylinder r 0.5, y in [-1, 1]: side from +x, cap from +y
    t, n = ref.hit_shape(S.Cylinder((0, 0, 0), 0.5, 2.0), o[1:3], d[1:3])
    np.testing.assert_allclose(t, [8.0, 3.0 - math.sqrt(0.25)])
    np.testing.assert_allclose(n, [[0, 1, 0], [1, 0, 0]])
    # cone r 1, h 2 about the origin: radius at y is (1 − y)/2; from +x at y = −0.2
    t, n = ref.hit_shape(S.Cone((0, 0, 0), 1.0, 2.0), o[2:3], d[2:3])
    np.testing.assert_allclose(t, [3.0 - 0.6])
    np.testing.assert_allclose(n, [[2 / math.sqrt(5), 1 / math.sqrt(5), 0]])
    # base cap from below
    t, n = ref.hit_shape(S.Cone((0, 0, 0), 1.0, 2.0), np.array([0.1, -5.0, 0.1]), np.array([[0.0, 1.0, 0.0]]))
    np.testing.assert_allclose(t, [4.0])
    np.testing.assert_allclose(n, [[0, -1, 0]])


def test_ellipsoid_and_transformed_sphere_agree_with_scaling():
    radii = np.array([2.0, 0.5, 1.0])
    M = np.diag([2.0, 0.5, 1.0, 1.0])
    rng = np.random.default_rng(1)
    o = np.array([0.3, 0.2, 6.0])
    d = rays_towards(o, rng.uniform(-1.5, 1.5, (300, 3)) * [1, 0.4, 0])
    t1, n1 = ref.hit_shape(S.Ellipsoid((0, 0, 0), radii), o, d)
    t2, n2 = ref.hit_shape(S.Transformed(S.Sphere((0, 0, 0), 1.0), M), o, d)
    # closed form: |(o + t d)/radii| = 1
    a = np.sum((d / radii) ** 2, axis=1)
    b = np.sum(o / radii * d / radii, axis=1)
    c = np.sum((o / radii) ** 2) - 1
    disc = b * b - a * c
    want = np.where(disc >= 0, (-b - np.sqrt(np.maximum(disc, 0))) / a, np.inf)
    np.testing.assert_allclose(t1, want, rtol=1e-12)
    np.testing.assert_allclose(t2, want, rtol=1e-12)
    hit = np.isfinite(want)
    p = o + want[hit, None] * d[hit]
    g = p / radii ** 2
    np.testing.assert_allclose(n1[hit], g / np.linalg.norm(g, axis=1, keepdims=True), atol=1e-12)
    np.testing.assert_allclose(n2[hit], n1[hit], atol=1e-12)


def test_concave_polygon_even_odd():
    # An L shape in z = 0: the notch [0, 1] x [0, 1] is outside.
    L = S.Polygon([(-1, -1, 0), (1, -1, 0), (1, 0, 0), (0, 0, 0), (0, 1, 0), (-1, 1, 0)])
    pts = np.array([(-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5), (1.5, 0.0), (0.25, 0.75)])
    o = np.c_[pts, np.full(len(pts), 2.0)]
    t, _ = ref.hit_shape(L, o, np.tile([0.0, 0.0, -1.0], (len(pts), 1)))
    np.testing.assert_array_equal(t, [2.0, 2.0, 2.0, np.inf, np.inf, np.inf])


def test_plane_and_parallel_rays():
    t, n = ref.hit_shape(S.Plane((0, 1, 0), (0, 2, 0)), np.zeros(3),
                         np.array([[0, 1, 0], [1, 0, 0], [0, -1, 0], [0, 0.6, 0.8]], float))
    np.testing.assert_allclose(t, [1.0, np.inf, np.inf, 1 / 0.6])
    np.testing.assert_allclose(n, np.tile([0, 1, 0], (4, 1)))


def test_watertight_shared_edges_and_vertex_fans():
    """Rays exactly through shared edges and the shared vertex of a fan hit, in a
    closed form that needs no rounding argument: every such ray meets at least one
    of the triangles."""
    k = 12
    ang = np.arange(k) * 2 * np.pi / k
    rim = np.c_[np.cos(ang), np.sin(ang), np.zeros(k)]
    tri = np.array([[np.zeros(3), rim[i], rim[(i + 1) % k]] for i in range(k)])
    rng = np.random.default_rng(2)
    o = rng.uniform(-3, 3, (2000, 3))
    o[:, 2] = rng.choice([-1.0, 1.0], 2000) * rng.uniform(0.5, 4.0, 2000)
    # targets: the centre vertex, and points on the spokes
    spoke = rng.integers(k, size=2000)
    s = rng.uniform(0, 1, (2000, 1))
    targets = np.where(rng.uniform(size=(2000, 1)) < 0.3, 0.0, s * rim[spoke])
    t, face, bary, fn = ref.watertight(tri, o, rays_towards(o, targets))
    assert np.all(face >= 0)
    np.testing.assert_allclose(t, np.linalg.norm(targets - o, axis=1), rtol=1e-12)
    np.testing.assert_allclose(bary.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.abs(fn[:, 2]), 1.0)


def _signed_volume(p, q, org, D):
    """The signed volume of (p − org, q − org, D), exactly (Fractions in, Fraction out)."""
    a = [p[k] - org[k] for k in range(3)]
    b = [q[k] - org[k] for k in range(3)]
    return (a[1] * b[2] - a[2] * b[1]) * D[0] + (a[2] * b[0] - a[0] * b[2]) * D[1] + \
        (a[0] * b[1] - a[1] * b[0]) * D[2]


def test_watertight_matches_exact_barycentrics():
    """Random rays and triangles: hit or miss as the exact rational barycentric signs
    say, wherever the ray is not within 1e-9 of an edge."""
    rng = np.random.default_rng(3)
    tri = rng.uniform(-1, 1, (1, 3, 3))
    o = rng.uniform(-1, 1, (400, 3)) + [0, 0, 3]
    d = rays_towards(o, rng.uniform(-1, 1, (400, 3)))
    t, face, _, _ = ref.watertight(tri, o, d)
    A, B, C = ([Fraction(float(x)) for x in v] for v in tri[0])
    checked = 0
    for i in range(len(d)):
        org = [Fraction(float(x)) for x in o[i]]
        D = [Fraction(float(x)) for x in d[i]]
        w = [_signed_volume(B, C, org, D), _signed_volume(C, A, org, D), _signed_volume(A, B, org, D)]
        if min(abs(x) for x in w) < 1e-9:
            continue
        inside = all(x > 0 for x in w) or all(x < 0 for x in w)
        if inside:
            # the plane's t, exactly: n·(A − org) / n·D
            e1 = [B[k] - A[k] for k in range(3)]
            e2 = [C[k] - A[k] for k in range(3)]
            n = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]]
            tt = sum(n[k] * (A[k] - org[k]) for k in range(3)) / sum(n[k] * D[k] for k in range(3))
            inside = tt > 0
            if inside:
                assert t[i] == pytest.approx(float(tt), rel=1e-12)
        assert (face[i] == 0) == inside
        checked += 1
    assert checked > 350


def test_bad_triangles_and_rays_never_hit():
    tri = np.array([
        [[0, 0, 0], [0, 0, 0], [0, 0, 0]],           # a point
        [[0, 0, 0], [1, 1, 0], [2, 2, 0]],           # collinear
        [[0, 0, 0], [np.nan, 1, 0], [0, 1, 0]],
        [[0, 0, 0], [np.inf, 1, 0], [0, 1, 0]],
        [[-1, -1, 0], [1, -1, 0], [0, 1, 0]],        # a good one
    ], float)
    o = np.array([[0.0, 0.0, 1.0], [np.nan, 0, 1], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    d = np.array([[0.0, 0.0, -1.0], [0, 0, -1], [np.nan, 0, -1], [0.0, 0.0, 0.0]])
    t, face, _, _ = ref.watertight(tri, o, d)
    np.testing.assert_array_equal(face, [4, -1, -1, -1])
    np.testing.assert_array_equal(t, [1.0, np.inf, np.inf, np.inf])


def test_trace_lower_id_wins_ties_and_mesh_normals():
    v = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], float)
    sc = Scene([Mesh(v, [(0, 1, 2)]), S.Triangle(*v), S.Sphere((5, 0, 0), 1.0)])
    h = ref.trace(sc, np.array([0.0, 0.0, 3.0]) - sc.centre, np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]))
    np.testing.assert_array_equal(h.ids, [0, -1])
    np.testing.assert_allclose(h.t, [3.0, np.inf])
    np.testing.assert_allclose(h.geometric[0], [0, 0, 1])


def test_lateral_distance_measures_a_silhouette_gap():
    """A ray passing 3 units of `scale` outside a sphere's silhouette must be moved by
    about 3 (within the ladder's factor √2) to hit it."""
    sc = Scene([S.Sphere((0, 0, 0), 1.0)])
    scale = np.full(4, 1e-9)
    gap = np.array([3.0, 10.0, 100.0, 0.3]) * 1e-9
    o = np.c_[1.0 + gap, np.zeros(4), np.full(4, 5.0)]
    d = np.tile([0.0, 0.0, -1.0], (4, 1))
    got = ref.lateral_distance(sc, o, d, np.zeros(4, np.int64), scale)
    assert np.all(got >= gap / scale * (1 - 1e-6))
    assert np.all(got <= gap / scale * math.sqrt(2) * 1.0001 + 2 ** -6)


def test_angle_weighted_vertex_normals_of_a_cube_point_along_the_diagonals():
    """Each corner of a cube sees three faces through a right angle in all (however
    each face is split in two): its angle-weighted normal is the corner's diagonal."""
    import trimesh

    m = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    mesh = Mesh(np.asarray(m.vertices), np.asarray(m.faces))
    n = ref.vertex_normals(mesh)
    np.testing.assert_allclose(n, np.sign(mesh.vertices) / math.sqrt(3), atol=1e-15)
