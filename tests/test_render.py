"""The core: nearest hits, display modes and their pixel values, checked against
answers computed independently in the tests (closed forms, the scene format's formulas)."""
import math

import numpy as np
import pytest
import trimesh
from geometry import ray_grid, sphere_t

from raycaster import Camera, Light, Material, Mesh, Scene, render
from raycaster.scene import headlight
from raycaster.shapes import Plane, Sphere, Triangle

CAM = Camera((0.3, 0.2, 6.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0), 0.45)
W, H = 96, 72


def test_sphere_depth_and_normals_match_closed_form():
    c, r = np.array([0.2, -0.1, 0.0]), 1.3
    scene = Scene([Sphere(c, r, -1)])
    res = render(scene, CAM, W, H, "normals")
    d = ray_grid(CAM, W, H)
    t_ref = sphere_t(CAM.eye, d, c, r)
    assert np.array_equal(np.isfinite(res.t), np.isfinite(t_ref))
    hit = np.isfinite(t_ref)
    np.testing.assert_allclose(res.t[hit], t_ref[hit], rtol=1e-12)
    n_ref = (CAM.eye + t_ref[..., None] * d - c) / r
    np.testing.assert_allclose(res.normals[hit], n_ref[hit], atol=1e-6)
    assert np.all(res.ids[hit] == 0) and np.all(res.ids[~hit] == -1)
    assert np.all(res.t[~hit] == np.inf) and np.all(res.normals[~hit] == 0)
    # the normals image is 0.5·(N + 1), and the background where missed
    rgb_ref = np.rint(255 * np.clip(0.5 * (n_ref + 1), 0, 1))
    assert np.abs(res.rgb[hit].astype(int) - rgb_ref[hit]).max() <= 1
    assert np.all(res.rgb[~hit] == 0)
    # the .npy of normals mode is N itself (float32)
    arr = res.array()
    assert arr.dtype == np.float32 and arr.shape == (H, W, 3)


def test_plane_depth_matches_closed_form_and_faces_viewer():
    p0, n = np.array([0.0, -1.0, 0.0]), np.array([0.0, 1.0, 0.0])
    cam = Camera((0, 1, 5), (0, -0.3, -1), (0, 1, 0), 0.5)
    res = render(Scene([Plane(p0, n, -1)]), cam, W, H, "depth")
    d = ray_grid(cam, W, H)
    denom = d @ n
    with np.errstate(divide="ignore"):
        t_ref = ((p0 - cam.eye) @ n) / denom
    t_ref = np.where(t_ref > 0, t_ref, np.inf)
    assert np.array_equal(np.isfinite(res.t), np.isfinite(t_ref))
    hit = np.isfinite(t_ref)
    assert hit.sum() > 0 and (~hit).sum() > 0
    np.testing.assert_allclose(res.t[hit], t_ref[hit], rtol=1e-13)
    # depth grey: rint(255·(tmax − t)/(tmax − tmin)), black at a miss
    lo, hi = t_ref[hit].min(), t_ref[hit].max()
    g = np.rint(255 * (hi - t_ref[hit]) / (hi - lo))
    assert np.abs(res.rgb[hit][:, 0].astype(int) - g).max() <= 0
    assert np.all(res.rgb[~hit] == 0)
    assert res.array().dtype == np.float64 and np.all(np.isinf(res.array()[~hit]))
    # seen from above, the normal is +y (already facing the viewer)
    np.testing.assert_allclose(res.normals[hit], np.broadcast_to(n, res.normals[hit].shape), atol=0)


def test_plane_seen_from_below_turns_its_normal_to_the_viewer():
    cam = Camera((0, -3, 5), (0, 0.2, -1), (0, 1, 0), 0.5)
    res = render(Scene([Plane((0, 0, 0), (0, 1, 0), -1)]), cam, 32, 24, "normals")
    hit = res.ids >= 0
    assert hit.any()
    assert np.all(res.normals[hit][:, 1] == -1)


def test_triangle_hits_match_a_linear_solve():
    v = np.array([[-1.0, -1.0, 0.5], [1.5, -0.5, -0.5], [0.0, 1.2, 0.0]])
    res = render(Scene([Triangle(v[0], v[1], v[2], -1)]), CAM, W, H, "ids")
    d = ray_grid(CAM, W, H).reshape(-1, 3)
    # eye + t d = v0 + a (v1 − v0) + b (v2 − v0), solved per ray in the test
    A = np.stack([np.broadcast_to(v[1] - v[0], d.shape), np.broadcast_to(v[2] - v[0], d.shape), -d], axis=2)
    sol = np.linalg.solve(A, np.broadcast_to(CAM.eye - v[0], d.shape)[..., None])[..., 0]
    a, b, t = sol.T
    inside = (a >= 0) & (b >= 0) & (a + b <= 1) & (t > 0)
    margin = np.minimum(np.minimum(a, b), 1 - a - b)
    clear = np.abs(margin) > 1e-9  # leave rays exactly on an edge to either answer
    got = (res.ids.reshape(-1) == 0)
    assert np.array_equal(got[clear], inside[clear])
    np.testing.assert_allclose(res.t.reshape(-1)[inside & clear], t[inside & clear], rtol=1e-12)
    # ids colour of id 0: low 24 bits of 0x9E3779B1 = 0x3779B1
    assert tuple(res.rgb.reshape(-1, 3)[np.nonzero(inside & clear)[0][0]]) == (0x37, 0x79, 0xB1)


def box_t(eye, d, lo, hi):
    """Slab-method entry distance, written out in the test."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - eye) / d
        t2 = (hi - eye) / d
    tn = np.nanmax(np.minimum(t1, t2), axis=-1)
    tf = np.nanmin(np.maximum(t1, t2), axis=-1)
    return np.where((tn <= tf) & (tn > 0), tn, np.inf)


def test_mesh_cube_depth_matches_the_analytic_box():
    box = trimesh.creation.box(extents=(2.0, 1.5, 1.0))
    box.apply_translation((0.1, 0.2, -0.3))
    lo, hi = box.bounds
    scene = Scene([Mesh(box.vertices, box.faces, None, -1)])
    cam = Camera((2.5, 3.0, 4.0), -np.array([2.5, 3.0, 4.0]), (0, 1, 0), 0.4)
    res = render(scene, cam, W, H, "depth")
    d = ray_grid(cam, W, H)
    t_ref = box_t(cam.eye, d, lo, hi)
    hit_ref = np.isfinite(t_ref)
    hit = np.isfinite(res.t)
    # hit/miss agrees except possibly along the silhouette
    assert (hit != hit_ref).sum() <= 0.01 * hit_ref.sum()
    both = hit & hit_ref
    np.testing.assert_allclose(res.t[both], t_ref[both], rtol=2e-6)


def test_sphere_against_its_tessellation():
    c, r = np.array([0.0, 0.0, 0.0]), 1.0
    ico = trimesh.creation.icosphere(subdivisions=5, radius=r)
    analytic = render(Scene([Sphere(c, r, -1)]), CAM, W, H, "normals")
    mesh = render(Scene([Mesh(ico.vertices, ico.faces, None, -1)]), CAM, W, H, "normals")
    both = (analytic.ids >= 0) & (mesh.ids >= 0)
    assert both.sum() > 0.9 * (analytic.ids >= 0).sum()
    # the mesh's hit points lie between the sphere and its inscribed facets: the sag of
    # subdivision 5 (edge ≈ 0.034 r) is r·(1 − cos(edge/2)) ≈ 1.5e-4 r
    d = ray_grid(CAM, W, H)
    p = CAM.eye + mesh.t[..., None] * d
    rad = np.linalg.norm(p[both] - c, axis=-1)
    tri = ico.vertices[ico.faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    plane_dist = np.abs((fn * tri[:, 0]).sum(-1)) / np.linalg.norm(fn, axis=1)
    assert 1 - plane_dist.min() < 4e-4
    assert rad.max() < r * (1 + 1e-6) and rad.min() > plane_dist.min() - 1e-6
    assert np.all(mesh.t[both] >= analytic.t[both] - 1e-6)
    # interpolated vertex normals against the exact normal at the mesh's own hit point:
    # within about half the angle an edge spans (≈ 2°)
    exact = p[both] / rad[:, None]
    ang = np.degrees(np.arccos(np.clip((mesh.normals[both] * exact).sum(-1), -1, 1)))
    assert ang.max() < 1.0 and np.median(ang) < 0.1


def test_plane_and_triangle_against_their_tessellations():
    cam = Camera((0.2, 2, 5), (0, -0.4, -1), (0, 1, 0), 0.5)
    plane = render(Scene([Plane((0, -1, 0), (0, 1, 0), -1)]), cam, W, H, "depth")
    quad = Mesh([[-1e3, -1, -1e3], [1e3, -1, -1e3], [1e3, -1, 1e3], [-1e3, -1, 1e3]], [[0, 2, 1], [0, 3, 2]])
    mesh = render(Scene([quad]), cam, W, H, "depth")
    both = (plane.ids >= 0) & (mesh.ids >= 0)
    assert both.sum() > 0.3 * W * H
    np.testing.assert_allclose(mesh.t[both], plane.t[both], rtol=1e-5)

    v = [[-1, -1, 0], [1, -0.8, 0.3], [0.1, 1, -0.2]]
    tri = render(Scene([Triangle(*v, -1)]), CAM, W, H, "depth")
    tmesh = render(Scene([Mesh(v, [[0, 1, 2]])]), CAM, W, H, "depth")
    assert (tri.ids != tmesh.ids).sum() <= 2 * (W + H) * 0.05  # a few edge pixels at most
    both = (tri.ids >= 0) & (tmesh.ids >= 0)
    np.testing.assert_allclose(tmesh.t[both], tri.t[both], rtol=1e-6)


def test_equal_t_lower_id_wins_and_nearest_hit_over_meshes_and_shapes():
    s0 = Sphere((0, 0, 0), 1.0, -1)
    s1 = Sphere((0, 0, 0), 1.0, -1)
    res = render(Scene([s0, s1]), CAM, 32, 24, "ids")
    assert set(np.unique(res.ids)) == {-1, 0}
    # a mesh in front of a sphere and a sphere in front of a mesh
    back = trimesh.creation.box(extents=(4, 4, 0.1))
    back.apply_translation((0, 0, -2))
    scene = Scene([Mesh(back.vertices, back.faces), Sphere((0, 0, 0), 1.0)])
    res = render(scene, CAM, W, H, "ids")
    d = ray_grid(CAM, W, H)
    ts = sphere_t(CAM.eye, d, np.zeros(3), 1.0)
    assert np.all(res.ids[np.isfinite(ts)] == 1)
    assert (res.ids == 0).sum() > 0
    front = trimesh.creation.box(extents=(0.5, 0.5, 0.1))
    front.apply_translation((0, 0, 2))
    scene = Scene([Sphere((0, 0, 0), 1.0), Mesh(front.vertices, front.faces)])
    res = render(scene, CAM, W, H, "ids")
    tb = box_t(CAM.eye, d, np.array([-0.25, -0.25, 1.95]), np.array([0.25, 0.25, 2.05]))
    with np.errstate(invalid="ignore"):  # inf − inf where both miss
        inner = np.isfinite(tb) & (np.abs(res.t - tb) < 1e-5)
    assert inner.sum() > 10 and np.all(res.ids[inner] == 1)


def test_a_small_sphere_covers_exactly_the_pixels_its_closed_form_hits():
    scene = Scene([Sphere((1.5, 1.0, 0.0), 0.2, -1), Plane((0, -50, 0), (0, 1, 0))])
    res = render(scene, CAM, 200, 150, "ids")
    t_ref = sphere_t(CAM.eye, ray_grid(CAM, 200, 150), np.array([1.5, 1.0, 0.0]), 0.2)
    hit = np.isfinite(t_ref) & (t_ref > 0)
    assert 0 < hit.sum() < 2000  # a small part of the 30,000 pixels
    np.testing.assert_array_equal(res.ids == 0, hit)  # no silhouette ray of this view is within rounding
    np.testing.assert_allclose(res.t[hit], t_ref[hit], rtol=1e-12)
    assert scene._embree is None  # no meshes: Embree never built


def test_a_sphere_around_the_eye_covers_the_whole_image():
    scene = Scene([Sphere(CAM.eye + 0.1, 3.0, -1)])
    res = render(scene, CAM, 40, 30, "depth")
    d = ray_grid(CAM, 40, 30)
    t_ref = sphere_t(CAM.eye, d, CAM.eye + 0.1, 3.0)
    assert np.all(res.ids == 0)
    np.testing.assert_allclose(res.t, t_ref, rtol=1e-12)
    # depth with one t everywhere... here a range: grey spans 0..255
    assert res.rgb.max() == 255 and res.rgb.min() == 0


def test_flat_mode_is_kd_and_background_elsewhere():
    mats = [Material(kd=(0.25, 0.5, 1.0)), Material(kd=(0.9, 0.1, 0.3))]
    scene = Scene([Sphere((-1, 0, 0), 0.8, 0), Sphere((1, 0, 0), 0.8, 1)], mats, background=(0.2, 0.4, 0.6))
    res = render(scene, CAM, W, H, "flat")
    for k, m in enumerate(mats):
        assert np.all(res.rgb[res.ids == k] == np.rint(255 * m.kd))
        np.testing.assert_array_equal(res.array()[res.ids == k], np.float32(m.kd)[None].repeat((res.ids == k).sum(), 0))
    assert np.all(res.rgb[res.ids < 0] == np.rint(255 * np.array([0.2, 0.4, 0.6])))


def srgb(c):
    c = np.clip(c, 0, 1)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


def test_shaded_mesh_with_headlight_matches_the_phong_formula():
    ico = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    scene = Scene([Mesh(ico.vertices, ico.faces)], [], [headlight()], None, ambient=(0.3, 0.3, 0.3))
    cam = scene.default_camera(W, H)
    res = render(scene, cam, W, H, "shaded", smooth=True)
    hit = res.ids >= 0
    d = ray_grid(cam, W, H)
    N = res.normals.astype(np.float64)
    L = -cam.towards
    nl = (N * L).sum(-1)
    R = 2 * nl[..., None] * N - L
    vr = np.maximum((-d * R).sum(-1), 0)
    intensity = 0.2 * 0.3 + np.where(nl > 0, 0.5 * nl + 0.5 * vr ** 10, 0.0)
    expect = np.rint(255 * srgb(intensity))
    diff = np.abs(res.rgb[..., 0].astype(int) - expect)
    assert diff[hit].max() <= 1  # N is float32 in the result
    np.testing.assert_allclose(res.value[hit][:, 0], intensity[hit], atol=1e-5)
    assert np.all(res.rgb[~hit] == 0)


def test_shaded_point_light_and_shadow_of_a_known_occluder():
    # a plane lit from straight above by a point light, a sphere between them
    light = Light("point", (1, 1, 1), position=(0, 4, 0), attenuation=(1, 0, 0))
    mat = Material(ka=(0, 0, 0), kd=(1, 1, 1), ks=(0, 0, 0))
    scene = Scene([Plane((0, 0, 0), (0, 1, 0), 0), Sphere((0, 2, 0), 0.5, 0)], [mat], [light])
    cam = Camera((0, 6, 6), (0, -1, -1), (0, 1, 0), 0.5)
    lit = render(scene, cam, W, H, "shaded", shadows=False)
    sh = render(scene, cam, W, H, "shaded", shadows=True)
    d = ray_grid(cam, W, H)
    plane = lit.ids == 0
    p = cam.eye + lit.t[..., None] * d
    # shadow: the segment from p to the light meets the sphere
    to_light = np.array([0, 4, 0]) - p
    dist = np.linalg.norm(to_light, axis=-1)
    Ld = to_light / dist[..., None]
    ts = sphere_t(p, Ld, np.array([0, 2, 0]), 0.5)
    shadowed = plane & (ts < dist)
    assert shadowed.sum() > 20
    assert np.all(sh.value[shadowed] == 0)
    # unshadowed plane pixels: I = kd·(N·L), N = +y
    free = plane & ~shadowed & (np.abs(ts - dist) > 1e-3)
    intensity = Ld[..., 1]
    np.testing.assert_allclose(sh.value[free][:, 0], intensity[free], atol=1e-6)
    np.testing.assert_allclose(lit.value[plane][:, 0], intensity[plane], atol=1e-6)


@pytest.mark.parametrize("mode", ["shaded", "flat", "normals", "depth", "ids"])
def test_every_field_is_filled_in_every_mode(mode):
    ico = trimesh.creation.icosphere(2, radius=0.5)
    scene = Scene([Sphere((-1, 0, 0), 0.7), Mesh(ico.vertices + (1, 0, 0), ico.faces), Plane((0, -1, 0), (0, 1, 0))])
    res = render(scene, CAM, 33, 17, mode)
    assert res.rgb.shape == (17, 33, 3) and res.rgb.dtype == np.uint8
    assert res.t.dtype == np.float64 and res.ids.dtype == np.int32 and res.normals.dtype == np.float32
    assert set(np.unique(res.ids)) <= {-1, 0, 1, 2} and {0, 1, 2} <= set(np.unique(res.ids))
    hit = res.ids >= 0
    np.testing.assert_allclose(np.linalg.norm(res.normals[hit], axis=-1), 1, atol=1e-6)
    assert np.all(np.isinf(res.t[~hit])) and np.all(np.isfinite(res.t[hit]))
    d = ray_grid(CAM, 33, 17)
    assert np.all((res.normals[hit] * d[hit]).sum(-1) <= 1e-6)
    assert not np.isnan(res.array()).any() if res.array().dtype.kind == "f" else True


def test_ids_colours_follow_the_hash():
    spheres = [Sphere((x, 0, 0), 0.3) for x in np.linspace(-2, 2, 5)]
    res = render(Scene(spheres), CAM, W, H, "ids")
    for k in range(5):
        h = ((k + 1) * 0x9E3779B1) % (1 << 24)
        want = (h >> 16 & 255, h >> 8 & 255, h & 255)
        assert np.all(res.rgb[res.ids == k] == want)


def test_empty_scene_and_default_cameras():
    scene = Scene([])
    res = render(scene, CAM, 8, 6, "shaded")
    assert np.all(res.ids == -1)
    s = Scene([Sphere((1, 2, 3), 2.0)])
    cam = s.default_camera(400, 100)
    # a three-quarter view: from the front (+z), 35 degrees to the right (+x), 25 above (+y)
    az, el = math.radians(35.0), math.radians(25.0)
    d = np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])
    np.testing.assert_allclose(cam.towards, -d)
    # the bounding sphere (radius = half the box diagonal) fits the smaller half-angle exactly
    r = math.sqrt(3) * 2.0
    thy = math.atan(math.tan(0.5) * 100 / 400)
    np.testing.assert_allclose(cam.eye, np.array([1, 2, 3]) + d * r / math.sin(thy))
    c = s.cos426_default_camera()
    np.testing.assert_allclose(c.eye, (1, 2, 3 + 3 * r))
    assert c.half_angle == 0.25
