"""The numerical stress suite at CI counts (``raycaster.tools.stability``; the full counts
run in ``raycast bench --stability``), the clear errors for what cannot be rendered,
and hypothesis properties over random cameras and primitives checked against the
reference tracer and closed forms."""
import math
import warnings

import numpy as np
import pytest
from conftest import COS426
from hypothesis import given, settings
from hypothesis import strategies as hs

from raycaster import shapes as S
from raycaster.camera import Camera
from raycaster.meshes import Mesh, MeshError
from raycaster.render import render
from raycaster.scene import Scene
from raycaster.tools import numpy_scene as NS
from raycaster.tools import reference as ref
from raycaster.tools import stability as st
from raycaster.tools.numpy_shapes import intersect


def failing(rows):
    return [r for r in rows if r["failures"]]


def test_watertight_random_rays_never_miss():
    rows = st.watertightness(False, COS426)
    random_rows = [r for r in rows if "random rays" in r["test"]]
    assert len(random_rows) >= 6 and sum(r["rays"] for r in random_rows) >= 150_000
    assert failing(random_rows) == []
    outside = [r for r in rows if "from outside aimed at vertices" in r["test"]]
    assert outside and failing(outside) == []
    # Rays from inside aimed exactly at a vertex are reported apart: Embree's robust
    # mode leaves vertex-sized holes (a known limitation; see the report).
    vertex = [r for r in rows if "from inside aimed at vertices" in r["test"]]
    assert vertex and all(r["worst_error"] < 0.02 for r in vertex)


def test_triangles_sharing_an_edge_have_no_crack():
    """Core fix: the triangle's intersection was Möller–Trumbore, which let about 3 % of rays
    through the shared edge of two triangles pass between them."""
    (r,) = st.shared_edges(False)
    assert r["rays"] >= 20_000
    assert r["failures"] == 0
    assert r["worst_error"] <= 1e-9      # random, some oblique, incidences


@pytest.mark.parametrize("kind", ["cylinder", "cone"])
def test_rays_entering_through_a_rim_meet_it(kind):
    """Core fix: a ray entering a cylinder or cone exactly through a rim point used to
    slip past both the cap and the side by rounding and hit the far wall. Rays from
    random eyes through random rim points that enter the solid there must hit at
    t = |rim point − eye|."""
    rng = np.random.default_rng(21)
    shape = S.Cylinder((0.2, -0.1, 0.3), 0.8, 1.5) if kind == "cylinder" else S.Cone((0.2, -0.1, 0.3), 0.8, 1.5)
    n = 20_000
    a = rng.uniform(0, 2 * math.pi, n)
    y = np.where(rng.uniform(size=n) < 0.5, -0.75, 0.75) if kind == "cylinder" else np.full(n, -0.75)
    rim = shape.center + np.c_[0.8 * np.cos(a), y, 0.8 * np.sin(a)]
    eye = shape.center + 4.0 * st.unit_vectors(n, rng)
    d = (rim - eye) / np.linalg.norm(rim - eye, axis=1, keepdims=True)

    def inside(p):
        q = p - shape.center
        rho = np.hypot(q[:, 0], q[:, 2])
        if kind == "cylinder":
            return (rho < 0.8) & (np.abs(q[:, 1]) < 0.75)
        return (q[:, 1] > -0.75) & (rho < 0.8 * (0.75 - q[:, 1]) / 1.5)

    enters = inside(rim + 1e-6 * d) & ~inside(rim - 1e-6 * d)
    assert enters.sum() > 1_500
    t = intersect(shape, eye[enters], d[enters])
    want = np.linalg.norm(rim - eye, axis=1)[enters]
    np.testing.assert_allclose(t, want, rtol=1e-9)


def test_coincident_meshes_lower_id_wins():
    """Core fix (found by the hypothesis test below): Embree returned any of several
    meshes that share the triangle hit; SCN-FORMAT.md says the lower id wins. A mesh,
    a far one, and two copies of parts of the first, behind a sphere on one side."""
    v, f = st.icosphere(2)
    sc = Scene([S.Sphere((-0.5, 0, 0.6), 0.3), Mesh(v, f, name="a"), Mesh(v + 5.0, f, name="far"),
                Mesh(v, f[::2], name="half copy"), Mesh(v, f, name="copy")])
    cam = Camera((0.2, 0.3, 3.0), (0, -0.1, -1), (0, 1, 0), 0.5)
    res = render(sc, cam, 48, 36, "ids")
    a = ref.compare(sc, cam, 48, 36, res)
    assert set(np.unique(res.ids)) == {-1, 0, 1}
    assert len(a.disagree) == 0


def test_winding_number_tells_inside_from_outside():
    v, f = st.icosphere(3)
    w = st.winding_number(v, f, np.array([[0.0, 0.0, 0.0], [0.5, 0.3, -0.2], [1.5, 0.0, 0.0], [0.0, 3.0, 0.0]]))
    np.testing.assert_allclose(w, [1.0, 1.0, 0.0, 0.0], atol=1e-9)


def test_offset_and_scale_invariance():
    rows = st.invariance(False)
    assert failing(rows) == []
    assert len([r for r in rows if "translated" in r["test"]]) == 3
    assert len([r for r in rows if "scaled" in r["test"]]) == 4


def test_far_and_tangent_spheres_against_exact_discriminants():
    rows = st.far_spheres(False)
    assert failing(rows) == []
    assert rows[0]["rays"] >= 1000


def test_exact_sphere_discriminant_by_hand():
    # o = 0, d = +x, sphere at (10, 1 − 2⁻³⁰, 0) radius 1: margin r² − dist² = 2·2⁻³⁰ − 2⁻⁶⁰
    margin, t = st.exact_sphere(np.zeros(3), np.array([1.0, 0, 0]), np.array([10.0, 1 - 2.0 ** -30, 0]), 1.0)
    assert margin == 2 * 2.0 ** -30 - 2.0 ** -60
    assert t == pytest.approx(10.0 - math.sqrt(float(margin)), rel=1e-15)


def test_grazing_planes_and_quads():
    assert failing(st.grazing(False)) == []


def test_speckle_finder():
    ids = np.zeros((5, 5), int)
    ids[2, 2] = 3
    ids[0, 0] = 4       # on the border: not judged
    assert np.argwhere(st.speckles(ids)).tolist() == [[2, 2]]


def test_no_self_intersection_of_shadow_rays():
    rows = st.self_intersection(False)
    assert failing(rows) == []
    assert all(r["rays"] > 10_000 for r in rows)


def test_no_self_intersection_from_inside_convex_shapes():
    """Shadow rays leaving the inner wall (the light behind the outward normal) test
    the shape itself: they must reach the far wall where the reference does (without
    the offset about a quarter of them hit their own wall)."""
    rows = st.self_intersection_inside(False)
    assert len(rows) == 5 and failing(rows) == []
    assert all(r["rays"] > 10_000 and r["worst_error"] <= 1e-6 for r in rows)


def test_degenerate_input():
    assert failing(st.degenerate(False)) == []


def test_degenerate_triangles_are_dropped_and_never_hit():
    V, F, good = st.degenerate_mesh()
    with pytest.warns(UserWarning, match="dropped"):
        m = Mesh(V, F, name="soup")
    assert m.triangle_count == good.sum()
    sc = Scene([m])
    o = np.array([0.0, 0.0, 4.0]) - sc.centre
    # rays at the bad triangles' own points, from in front
    bad_pts = V[F[~good]].reshape(-1, 3)
    bad_pts = bad_pts[np.all(np.isfinite(bad_pts), axis=1)]
    d = bad_pts - sc.centre - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    h = NS.intersect(sc, o, d)
    want = ref.trace(Scene([Mesh(V[:F[good].max() + 1], F[good])]), o, d)
    np.testing.assert_array_equal(h.prim >= 0, want.ids >= 0)
    np.testing.assert_allclose(h.t[h.prim >= 0], want.t[h.prim >= 0], rtol=1e-5)


def test_nan_and_inf_image_positions_miss_in_every_mode():
    from raycaster.render import View

    sc = Scene(st.mixed_primitives())
    cam = st.orbit_camera(sc, 0.8, 0.5, 1.6)
    x = np.array([np.nan, np.inf, -np.inf, 10.0, 24.0])
    y = np.array([5.0, 5.0, np.nan, np.inf, 18.0])
    for mode in ("shaded", "flat", "normals", "depth", "ids"):
        with np.errstate(all="ignore"):
            s = View(sc, cam, 48, 36, mode).trace(x, y)
        np.testing.assert_array_equal(s.ids[:4], -1)
        assert s.ids[4] >= 0                     # the centre of the image sees the scene
        assert not np.isnan(s.t).any() and not np.isnan(s.normals).any()
        assert s.value is None or not np.isnan(s.value).any()


def test_what_cannot_be_rendered_is_a_clear_error():
    nan_tri = np.array([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]], float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(MeshError, match="soup.off.*no usable triangles"):
            Mesh(nan_tri, [(0, 1, 2)], name="soup.off")
    with pytest.raises(ValueError, match="non-finite"):
        S.Triangle(*nan_tri)
    with pytest.raises(ValueError, match="positive radius"):
        S.Sphere((0, 0, 0), -1.0)
    for deg in (0.0, 90.0, float("nan")):
        with pytest.raises(ValueError, match="half-angle"):
            Camera((0, 0, 0), (0, 0, -1), (0, 1, 0), math.radians(deg))


def test_report_rows_and_table(capsys):
    rows = [st.row("a check", 10, 0, 0.5), st.row("another check", 20, 2, 1e-9)]
    st.print_table(rows)
    out = capsys.readouterr().out
    assert "another check" in out and "2 checks, 1 with failures" in out
    assert set(rows[0]) == {"test", "rays", "failures", "worst_error"}


# ------------------------------------------------------------- hypothesis
unit = hs.floats(-1.0, 1.0)
vec = hs.tuples(unit, unit, unit).map(np.array)


@hs.composite
def primitives(draw):
    kind = draw(hs.sampled_from(["sphere", "box", "cylinder", "cone", "ellipsoid", "triangle", "mesh",
                                 "transformed", "plane", "polygon"]))
    c = draw(vec) * 0.5
    size = draw(hs.floats(0.2, 1.0))
    if kind == "plane":
        return S.Plane(c - (0.0, 1.0, 0.0), draw(vec) + (0.0, 2.0, 0.0))
    if kind == "polygon":
        k = draw(hs.integers(3, 7))
        ang = np.sort(np.array(draw(hs.lists(hs.floats(0, 2 * math.pi), min_size=k, max_size=k, unique=True))))
        rad = np.array(draw(hs.lists(hs.floats(0.3, 1.0), min_size=k, max_size=k)))
        ring = np.c_[rad * np.cos(ang), rad * np.sin(ang), np.zeros(k)] * size + c
        try:
            return S.Polygon(ring)
        except ValueError:  # too thin
            return S.Sphere(c, size)
    if kind == "sphere":
        return S.Sphere(c, size)
    if kind == "box":
        return S.Box(c - size * 0.7, c + size * np.array([0.5, 0.9, 0.3]))
    if kind == "cylinder":
        return S.Cylinder(c, size * 0.6, size * 1.3)
    if kind == "cone":
        return S.Cone(c, size * 0.7, size * 1.2)
    if kind == "ellipsoid":
        return S.Ellipsoid(c, size * np.array([1.0, 0.5, 0.7]))
    if kind == "triangle":
        v = [c + size * draw(vec) for _ in range(3)]
        tri = S.Triangle(*v)
        if tri.degenerate:
            return S.Sphere(c, size)
        return tri
    if kind == "mesh":
        v, f = st.icosphere(2)
        return Mesh(v * size + c, f, name="icosphere")
    M = np.eye(4)
    M[:3, :3] = np.diag([1.0, 0.5, 0.8]) + 0.3 * np.array([[0, 1, 0], [-1, 0, 0.5], [0, -0.5, 0]])
    M[:3, 3] = c
    return S.Transformed(S.Sphere((0, 0, 0), size), M)


@hs.composite
def cameras(draw):
    az = draw(hs.floats(0, 2 * math.pi))
    el = draw(hs.floats(-1.4, 1.4))
    dist = draw(hs.floats(0.05, 30.0))  # the eye may be inside a primitive
    half = draw(hs.floats(math.radians(1.0), math.radians(80.0)))
    w = np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])
    jitter = draw(vec) * 0.05
    return Camera(dist * w, -w + jitter, (0.0, 1.0, 0.0), half)


@settings(max_examples=40)
@given(prims=hs.lists(primitives(), min_size=1, max_size=3), camera=cameras(),
       far=hs.sampled_from([0.0, 1e3, 3e5, 1e7]))
def test_random_scenes_agree_with_the_reference(prims, camera, far):
    offset = far * np.array([1.0, -0.5, 0.25])
    sc = Scene([st.translated(p, offset) for p in prims])
    camera = camera.replace(eye=camera.eye * max(1.0, sc.radius) + sc.centre)
    W, H = 16, 12
    fast = render(sc, camera, W, H, "normals")
    assert not np.isnan(fast.t).any() and not np.isnan(fast.normals).any()
    a = ref.compare(sc, camera, W, H, fast)
    assert np.all(a.lateral <= st.LATERAL_LIMIT)
    ok = ~np.isnan(a.rel_t)
    if (ok & a.mesh).any():
        assert a.rel_t[ok & a.mesh].max() <= 1e-4
    sel = ok & ~a.mesh & ~a.tangent
    if sel.any():
        assert a.rel_t[sel].max() <= 1e-10


@settings(max_examples=40)
@given(c=vec, r=hs.floats(1e-3, 1e3), far=hs.floats(0.0, 6.0), seed=hs.integers(0, 2 ** 31))
def test_rays_from_inside_a_sphere_hit_it_on_the_surface(c, r, far, seed):
    """From any point inside, every ray meets the sphere, at a point whose distance
    from the centre is r to within a few ulps of the coordinates."""
    centre = c * 10.0 ** far
    rng = np.random.default_rng(seed)
    p = centre + r * 0.9 * rng.uniform(-1, 1, (64, 3)) / math.sqrt(3)
    d = st.unit_vectors(64, rng)
    sph = S.Sphere(centre, r)
    t = intersect(sph, p, d)
    assert np.all(np.isfinite(t)) and np.all(t > 0)
    q = p + t[:, None] * d
    scale = np.abs(centre).max() + r
    np.testing.assert_allclose(np.linalg.norm(q - centre, axis=1), r, atol=64 * 2.0 ** -52 * scale)
