"""Illumination against the scene format's Phong formula evaluated here, each kind of
light, shadows of known occluders, no shadow acne far from the origin, and the
switches that turn shadows off."""
import math

import numpy as np
import pytest
import trimesh
from geometry import ray_grid, sphere_t, unit

from raycaster import Camera, Light, Material, Mesh, Scene, View, render
from raycaster.cli import main as cli_main
from raycaster.shapes import Box, Plane, Sphere

W, H = 64, 48


def plane_t(o, d, p0, n):
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((p0 - o) @ n) / (d @ n)
    return np.where(t > 0, t, np.inf)


def phong(mat: Material, ambient, p, N, V, lights):
    """The scene format: I = e + ka·ambient + Σ I_L (kd (N·L) + ks max(V·R, 0)^n) over N·L > 0.

    ``lights`` are (I_L (..., 3) per point, L (..., 3) unit towards the light)."""
    intensity = mat.e + mat.ka * ambient + np.zeros(p.shape)
    for IL, L in lights:
        nl = (N * L).sum(-1)
        R = 2 * nl[..., None] * N - L
        vr = np.maximum((V * R).sum(-1), 0.0)
        term = mat.kd * nl[..., None] + mat.ks * (vr ** mat.n)[..., None]
        intensity += np.where((nl > 0)[..., None], IL * term, 0.0)
    return intensity


def point_light(colour, pos, atten, p):
    """(I_L, L) of a point light: colour / (ca + la·d + qa·d²), or the colour where that is 0."""
    vec = pos - p
    dist = np.linalg.norm(vec, axis=-1)
    ca, la, qa = atten
    a = ca + la * dist + qa * dist * dist
    scale = np.where(a != 0, 1.0 / np.where(a != 0, a, 1.0), 1.0)
    return np.asarray(colour) * scale[..., None], vec / dist[..., None]


MAT = Material(ka=(0.3, 0.2, 0.1), kd=(0.6, 0.5, 0.4), ks=(0.5, 0.6, 0.7), e=(0.02, 0.01, 0.0), n=17.0)
AMB = np.array([0.2, 0.25, 0.3])

FLOOR_CAM = Camera((0.2, -0.1, 4.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0), 0.6)


def floor_points(cam=FLOOR_CAM):
    """Hit points, normals and view vectors of the plane z = 0 seen by ``cam``."""
    d = ray_grid(cam, W, H)
    t = plane_t(cam.eye, d, np.zeros(3), np.array([0.0, 0.0, 1.0]))
    p = cam.eye + t[..., None] * d
    N = np.broadcast_to([0.0, 0.0, 1.0], p.shape)
    return p, N, -d


def floor_scene(lights, extra=()):
    return Scene([Plane((0, 0, 0), (0, 0, 1), 0), *extra], [MAT], lights, FLOOR_CAM, ambient=AMB)


def check(res, ref, mask=None):
    v = res.value.astype(np.float64)
    if mask is None:
        mask = np.ones(v.shape[:2], bool)
    np.testing.assert_allclose(v[mask], ref[mask], rtol=2e-6, atol=2e-7)


# ------------------------------------------------------ each light kind

def test_directional_light_on_a_sphere_diffuse_specular_ambient_emission():
    c, r = np.array([0.1, 0.2, -0.3]), 1.1
    ldir = unit([-1.0, -0.6, -0.8])
    col = np.array([0.9, 0.8, 0.7])
    cam = Camera((0.0, 0.0, 5.0), (0, 0, -1), (0, 1, 0), 0.45)
    scene = Scene([Sphere(c, r, 0)], [MAT], [Light("directional", col, direction=ldir)], cam, ambient=AMB)
    res = render(scene, cam, W, H, "shaded")
    d = ray_grid(cam, W, H)
    t = sphere_t(cam.eye, d, c, r)
    hit = np.isfinite(t)
    p = cam.eye + np.where(hit, t, 0)[..., None] * d
    N = (p - c) / r
    ref = phong(MAT, AMB, p, N, -d, [(col, np.broadcast_to(-ldir, p.shape))])
    nl = (N * -ldir).sum(-1)
    assert (hit & (nl > 0.1)).sum() > 300 and (hit & (nl < -0.1)).sum() > 50  # lit and unlit sides
    check(res, ref, hit)
    # the unlit side gets exactly e + ka·ambient: neither term of a light with N·L <= 0
    dark = hit & (nl <= 0)
    np.testing.assert_allclose(res.value[dark], np.broadcast_to(MAT.e + MAT.ka * AMB, (dark.sum(), 3)), rtol=1e-6)
    # and the 8-bit image is the sRGB encoding of the clamped value
    ref8 = np.clip(ref[hit], 0, 1)
    srgb = np.where(ref8 <= 0.0031308, 12.92 * ref8, 1.055 * ref8 ** (1 / 2.4) - 0.055)
    assert np.abs(res.rgb[hit].astype(int) - np.rint(255 * srgb)).max() <= 1


@pytest.mark.parametrize("atten", [(0.5, 0.3, 0.2), (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)])
def test_point_light_attenuation(atten):
    pos, col = np.array([0.5, 0.3, 1.5]), np.array([1.0, 0.9, 0.6])
    res = render(floor_scene([Light("point", col, position=pos, attenuation=atten)]), FLOOR_CAM, W, H)
    p, N, V = floor_points()
    ref = phong(MAT, AMB, p, N, V, [point_light(col, pos, atten, p)])
    check(res, ref)


def test_spot_light_cutoff_and_dropoff():
    pos, col = np.array([0.3, 0.0, 2.0]), np.array([1.0, 1.0, 0.8])
    sdir = unit([0.3, 0.2, -1.0])
    cutoff, dropoff, atten = 0.35, 3.0, (1.0, 0.1, 0.0)
    light = Light("spot", col, position=pos, direction=sdir, attenuation=atten, cutoff=cutoff, dropoff=dropoff)
    res = render(floor_scene([light]), FLOOR_CAM, W, H)
    p, N, V = floor_points()
    IL, L = point_light(col, pos, atten, p)
    cosa = (unit(p - pos) * sdir).sum(-1)
    inside = cosa >= math.cos(cutoff)
    IL = IL * np.where(inside, cosa ** dropoff, 0.0)[..., None]
    ref = phong(MAT, AMB, p, N, V, [(IL, L)])
    assert inside.sum() > 200 and (~inside).sum() > 200
    edge = np.abs(cosa - math.cos(cutoff)) < 1e-9
    check(res, ref, ~edge)
    # outside the cone only ambient and emission remain
    out = ~inside & ~edge
    np.testing.assert_allclose(res.value[out], np.broadcast_to(MAT.e + MAT.ka * AMB, (out.sum(), 3)), rtol=1e-6)


def test_area_light_is_a_point_light_at_its_centre():
    pos, col, atten = np.array([-0.4, 0.5, 1.2]), np.array([0.7, 0.8, 0.9]), (0.2, 0.5, 0.1)
    area = Light("area", col, position=pos, direction=(0, 0, -1), radius=0.5, attenuation=atten)
    res = render(floor_scene([area]), FLOOR_CAM, W, H)
    p, N, V = floor_points()
    check(res, phong(MAT, AMB, p, N, V, [point_light(col, pos, atten, p)]))


def test_several_lights_add_and_the_far_side_of_a_plane_faces_the_viewer():
    lights = [Light("directional", (0.5, 0.4, 0.3), direction=(0.2, 0.1, -1.0)),
              Light("point", (0.6, 0.6, 0.6), position=(0.3, 0.2, 1.0), attenuation=(1, 0, 0.5)),
              Light("point", (5.0, 5.0, 5.0), position=(0.0, 0.0, -1.0))]  # behind the floor: nothing
    res = render(floor_scene(lights), FLOOR_CAM, W, H)
    p, N, V = floor_points()
    ref = phong(MAT, AMB, p, N, V, [(np.array([0.5, 0.4, 0.3]), np.broadcast_to(-unit([0.2, 0.1, -1.0]), p.shape)),
                                    point_light((0.6, 0.6, 0.6), np.array([0.3, 0.2, 1.0]), (1, 0, 0.5), p)])
    check(res, ref)
    # seen from below (the normal turned to the viewer), lit by a light below
    cam = Camera((0.1, 0.0, -3.0), (0, 0, 1), (0, 1, 0), 0.6)
    below = Light("point", (0.8, 0.8, 0.8), position=(0.2, 0.1, -1.0))
    scene = Scene([Plane((0, 0, 0), (0, 0, 1), 0)], [MAT], [below], cam, ambient=AMB)
    res = render(scene, cam, W, H)
    p, _, V = floor_points(cam)
    N = np.broadcast_to([0.0, 0.0, -1.0], p.shape)
    check(res, phong(MAT, AMB, p, N, V, [point_light((0.8, 0.8, 0.8), np.array([0.2, 0.1, -1.0]), (1, 0, 0), p)]))


# ------------------------------------------------------------ shadows

def segment_hits_sphere(p, q, c, r):
    """Distance from the centre to each segment p→q, minus r (< 0: the segment enters)."""
    pq = q - p
    s = np.clip(((c - p) * pq).sum(-1) / (pq * pq).sum(-1), 0, 1)
    return np.linalg.norm(p + s[..., None] * pq - c, axis=-1) - r


def segment_hits_box(p, q, lo, hi):
    """True where the segment p→q passes through the box (slab test in the test)."""
    d = q - p
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - p) / d, (hi - p) / d
    near = np.nanmax(np.minimum(t1, t2), axis=-1)
    far = np.nanmin(np.maximum(t1, t2), axis=-1)
    return (near <= far) & (far > 0) & (near < 1)


@pytest.mark.parametrize("occluder", ["sphere", "box", "mesh"])
def test_shadow_of_a_known_occluder_and_shadows_off(occluder):
    pos, col = np.array([0.4, 0.3, 3.0]), np.array([0.9, 0.9, 0.9])
    light = Light("point", col, position=pos)
    p, N, V = floor_points()
    c, r = np.array([0.1, 0.0, 1.0]), 0.45
    lo, hi = np.array([-0.3, -0.4, 0.8]), np.array([0.4, 0.2, 1.2])
    if occluder == "sphere":
        extra = Sphere(c, r, 0)
        margin = segment_hits_sphere(p, pos, c, r)
        shadow, edge = margin < 0, np.abs(margin) < 1e-3
    else:
        if occluder == "box":
            extra = Box(lo, hi, 0)
        else:
            cube = trimesh.creation.box(bounds=[lo, hi])
            extra = Mesh(cube.vertices, cube.faces, None, 0)
        shadow = segment_hits_box(p, pos, lo, hi)
        grown = segment_hits_box(p, pos, lo - 1e-3, hi + 1e-3)
        shrunk = segment_hits_box(p, pos, lo + 1e-3, hi - 1e-3)
        edge = grown != shrunk
    scene = floor_scene([light], [extra])
    res = render(scene, FLOOR_CAM, W, H)
    floor = res.ids == 0
    assert (floor & shadow).sum() > 50 and (floor & ~shadow).sum() > 300
    lit = phong(MAT, AMB, p, N, V, [point_light(col, pos, (1, 0, 0), p)])
    ref = np.where(shadow[..., None], MAT.e + MAT.ka * AMB, lit)
    check(res, ref, floor & ~edge)
    off = render(scene, FLOOR_CAM, W, H, shadows=False)
    check(off, lit, floor)


def test_cli_no_shadows(tmp_path):
    scn = tmp_path / "shadow.scn"
    scn.write_text("camera 0.2 -0.1 4  0 0 -1  0 1 0  0.6  0.01 100\n"
                   "material 0 0 0  1 1 1  0 0 0  0 0 0  0 0 0  1 1 0\n"
                   "point_light 1 1 1  0.4 0.3 3  1 0 0\n"
                   "plane 0  0 0 0  0 0 1\nsphere 0  0.1 0 1  0.45\n")
    on, off = tmp_path / "on.npy", tmp_path / "off.npy"
    assert cli_main(["render", str(scn), "-o", str(on), "--width", str(W), "--height", str(H)]) == 0
    assert cli_main(["render", str(scn), "-o", str(off), "--width", str(W), "--height", str(H), "--no-shadows"]) == 0
    a, b = np.load(on), np.load(off)
    p, N, V = floor_points()
    c = np.array([0.1, 0.0, 1.0])
    shadow = segment_hits_sphere(p, np.array([0.4, 0.3, 3.0]), c, 0.45) < -1e-3
    shadow &= ~np.isfinite(sphere_t(FLOOR_CAM.eye, ray_grid(FLOOR_CAM, W, H), c, 0.45))  # floor seen
    assert shadow.sum() > 50
    assert np.all(a[shadow] == 0) and np.all(b[shadow] > 0.05)


def shadow_rays(scene) -> int:
    """The shadow rays the tile kernel casts for every pixel of FLOOR_CAM's image."""
    ys, xs = np.mgrid[0:H, 0:W] + 0.5
    return View(scene, FLOOR_CAM, W, H).trace(xs.ravel(), ys.ravel()).shadow_rays


@pytest.mark.parametrize("light", [
    Light("point", (1, 1, 1), position=(0, 0, -2)),                             # behind: N·L < 0
    Light("directional", (1, 1, 1), direction=(0, 1, 0)),                       # grazing: N·L = 0
    Light("spot", (1, 1, 1), position=(0, 0, 2), direction=(1, 0, 0), cutoff=0.2),  # the cone misses
    Light("directional", (0, 0, 0), direction=(0, 0, -1)),                      # zero intensity
], ids=["behind", "grazing", "outside-cone", "black"])
def test_no_shadow_ray_for_a_light_that_contributes_nothing(light):
    assert shadow_rays(floor_scene([light])) == 0
    res = render(floor_scene([light]), FLOOR_CAM, W, H)
    floor = res.ids == 0
    np.testing.assert_allclose(res.value[floor], np.broadcast_to(MAT.e + MAT.ka * AMB, (floor.sum(), 3)), rtol=1e-6)
    lit = Light("directional", (1, 1, 1), direction=(0, 0, -1))
    assert shadow_rays(floor_scene([lit])) > W * H / 2  # the counter does count


# ----------------------------------------------------------- no acne

def icosphere_mesh(centre, r):
    ico = trimesh.creation.icosphere(subdivisions=3, radius=r)
    return Mesh(ico.vertices + centre, ico.faces, None, 0)


def ground_mesh(centre, half):
    v = centre + np.array([[-half, 0, -half], [half, 0, -half], [half, 0, half], [-half, 0, half]])
    return Mesh(v, [[0, 2, 1], [0, 3, 2]], None, 0)


@pytest.mark.parametrize("far", [1e4, 1e6])
@pytest.mark.parametrize("kind", ["sphere", "plane", "mesh-sphere", "mesh-ground"])
def test_no_self_shadowed_pixel_far_from_the_origin(far, kind):
    centre = np.array([far, 0.5 * far, -0.25 * far])
    prim = {"sphere": lambda: Sphere(centre, 1.0, 0),
            "plane": lambda: Plane(centre, (0.1, 1.0, 0.05), 0),
            "mesh-sphere": lambda: icosphere_mesh(centre, 1.0),
            "mesh-ground": lambda: ground_mesh(centre, 4.0)}[kind]()
    lights = [Light("directional", (0.8, 0.8, 0.8), direction=(-0.3, -1.0, -0.5)),
              Light("point", (0.6, 0.6, 0.6), position=centre + (1.5, 3.0, 2.0))]
    cam = Camera(centre + (0.5, 2.0, 4.5), (-0.1, -0.4, -1.0), (0, 1, 0), 0.5)
    scene = Scene([prim], [MAT], lights, cam, ambient=AMB)
    # Face normals: with interpolated ones a face turned just away from a light can
    # have N·L > 0 and is then rightly shadowed by the mesh (the shadow terminator).
    on = render(scene, cam, W, H, smooth=False)
    off = render(scene, cam, W, H, shadows=False, smooth=False)
    hit = on.ids == 0
    assert hit.sum() > 0.1 * W * H
    # nothing else is in the scene: every pixel with shadows is the pixel without
    assert np.array_equal(on.value[hit], off.value[hit])


@pytest.mark.parametrize("far", [1e4, 1e6])
def test_shadows_do_not_leak_far_from_the_origin(far):
    centre = np.array([far, -far, 0.5 * far])
    light = Light("directional", (1, 1, 1), direction=(0, -1, 0))
    ball = Sphere(centre + (0, 2.0, 0), 0.5, 0)
    cube = trimesh.creation.box(bounds=[(-0.4, 1.6, -2.4), (0.4, 2.4, -1.6)])
    cube_mesh = Mesh(cube.vertices + centre, cube.faces, None, 0)
    cam = Camera(centre + (0, 0.8, 4.0), (0, -0.25, -1.0), (0, 1, 0), 0.6)
    for ground in (Plane(centre, (0, 1, 0), 0), ground_mesh(centre, 5.0)):
        scene = Scene([ground, ball, cube_mesh], [MAT], [light], cam, ambient=AMB)
        res = render(scene, cam, W, H)
        # the ground under the ball (a disc of radius 0.5) and the cube (0.8 square) is dark
        d = ray_grid(cam, W, H)
        t = plane_t(cam.eye - centre, d, np.zeros(3), np.array([0.0, 1.0, 0.0]))
        p = (cam.eye - centre) + t[..., None] * d
        under_ball = np.hypot(p[..., 0], p[..., 2]) < 0.45
        under_cube = (np.abs(p[..., 0]) < 0.35) & (np.abs(p[..., 2] + 2.0) < 0.35)
        clear = np.hypot(p[..., 0], p[..., 2]) > 0.55
        clear &= ~((np.abs(p[..., 0]) < 0.45) & (np.abs(p[..., 2] + 2.0) < 0.45))
        g = res.ids == 0
        for dark in (under_ball, under_cube):
            assert (g & dark).sum() > 5
            base = np.broadcast_to(MAT.ka * AMB + MAT.e, ((g & dark).sum(), 3))
            np.testing.assert_allclose(res.value[g & dark], base, rtol=1e-6)
        assert np.all(res.value[g & clear][:, 0] > (MAT.ka * AMB + MAT.e)[0] + 0.3)


@pytest.mark.parametrize("dome", ["sphere", "box"])
def test_inside_a_closed_shape_an_outside_light_is_hidden(dome):
    """A convex shape never shadows its own outer side, but seen from inside it does
    hide a light outside: its far wall lies between the point and the light."""
    shell = Sphere((0, 0, 0), 5.0, 0) if dome == "sphere" else Box((-5, -5, -5), (5, 5, 5), 0)
    cam = Camera((0.0, 0.0, 0.0), (0, 0, -1), (0, 1, 0), 0.5)
    outside = Light("point", (1, 1, 1), position=(0.5, 0.3, 20.0))
    inside = Light("point", (1, 1, 1), position=(0.5, 0.3, 2.0))
    dark = render(Scene([shell], [MAT], [outside], cam, ambient=AMB), cam, W, H)
    assert np.all(dark.ids == 0)
    np.testing.assert_allclose(dark.value.reshape(-1, 3), np.broadcast_to(MAT.e + MAT.ka * AMB, (W * H, 3)),
                               rtol=1e-6)
    # a light inside the shell lights its inner wall, without shadows from it
    lit = render(Scene([shell], [MAT], [inside], cam, ambient=AMB), cam, W, H)
    free = render(Scene([shell], [MAT], [inside], cam, ambient=AMB), cam, W, H, shadows=False)
    assert np.array_equal(lit.value, free.value) and np.all(lit.value[..., 0] > 0.1)
