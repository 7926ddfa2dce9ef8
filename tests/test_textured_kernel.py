"""The tile kernel's appearance stage against the independent oracle of the colour
rules (tests/appearance_oracle.py) on the project's textured assets: the hits (face,
Embree's barycentrics) from the scene's own intersection of the same rays, the colours
from the oracle, compared with what the kernel writes."""
import os

import appearance_oracle as oracle
import numpy as np
import pytest

from raycaster import View, render
from raycaster.scene import Light
from raycaster.scenefile import load_scene
from raycaster.tools import numpy_scene as NS
from raycaster.tools.numpy_shapes import normal

ASSETS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "assets")
FILES = ["textured-cube.glb", "textured-can.obj", "vertex-colours.ply"]
W, H = 96, 72


def _rays(view):
    j, i = np.mgrid[0:H, 0:W]
    x = (i + 0.5).ravel().astype(np.float64)
    y = (j + 0.5).ravel().astype(np.float64)
    d = view.camera.directions(W, H, x, y)
    return x, y, NS.intersect(view.scene, view.eye, d)


def _oracle_at_hits(scene, hits):
    rows = np.flatnonzero(hits.face >= 0)
    surf = oracle.surface(scene, hits.face[rows], hits.u[rows], hits.v[rows], scene.prim_material[hits.prim[rows]])
    return rows, surf


def _kept(rows, surf):
    """The hits that are not cut out, and the oracle's values there."""
    keep = ~surf.cut
    return rows[keep], oracle.Surface(*(getattr(surf, f)[keep] for f in surf.__dataclass_fields__))


@pytest.fixture(scope="module", params=FILES)
def asset(request):
    return load_scene(os.path.join(ASSETS, request.param))


def test_flat_is_the_rule_exactly(asset):
    """flat: factor × vertex colour × face colour × sRGB-encode(T), float32 of the float64."""
    view = View(asset, asset.default_camera(W, H), W, H, "flat")
    x, y, hits = _rays(view)
    s = view.trace(x, y)
    rows, surf = _oracle_at_hits(asset, hits)
    rows, surf = _kept(rows, surf)  # (what a cut-out reveals is another test's)
    assert len(rows) > 500
    np.testing.assert_array_equal(s.ids[rows], hits.prim[rows])
    got = s.value[rows].astype(np.float64)
    want = surf.flat.astype(np.float32).astype(np.float64)
    np.testing.assert_allclose(got, want, rtol=2e-7, atol=0)  # the sRGB power: libm's against numpy's
    np.testing.assert_array_equal(s.rgb[rows], np.rint(255 * np.clip(surf.flat, 0, 1)).astype(np.uint8))


def test_the_ambient_term_is_ka_times_the_surfaces_factors_exactly(asset):
    """With every light black, shaded is e + ka × vertex colour × face colour × T ·
    ambient (lit parts), B + e (unlit ones): the float64 of the rule, bit for bit."""
    asset = load_scene(os.path.join(ASSETS, asset.path.split(os.sep)[-1]))
    asset.lights = [Light("directional", (0, 0, 0), direction=(0, 0, -1))]
    asset.ambient = np.array([0.7, 0.5, 0.3])
    view = View(asset, asset.default_camera(W, H), W, H, "shaded")
    x, y, hits = _rays(view)
    s = view.trace(x, y)
    rows, surf = _kept(*_oracle_at_hits(asset, hits))
    want = np.where(surf.unlit[:, None], surf.kd + surf.e, surf.e + surf.ka * asset.ambient)
    np.testing.assert_array_equal(s.value[rows], want.astype(np.float32))


def test_a_light_adds_the_base_colour_times_n_dot_l(asset):
    """One white light along the view and no specular: lit parts add B·(N·L) (N the
    kernel's float32 normal, so to float32 accuracy)."""
    asset = load_scene(os.path.join(ASSETS, asset.path.split(os.sep)[-1]))
    asset.ambient = np.zeros(3)
    cam = asset.default_camera(W, H)
    asset.lights = [Light("directional", (1, 1, 1), direction=cam.towards)]
    asset.mat_ks[:] = 0.0
    asset.__dict__.pop("_tile_tables", None)
    view = View(asset, cam, W, H, "shaded", shadows=False)
    x, y, hits = _rays(view)
    s = view.trace(x, y)
    rows, surf = _kept(*_oracle_at_hits(asset, hits))
    nl = np.maximum(-(s.normals[rows].astype(np.float64) @ cam.towards), 0.0)
    want = np.where(surf.unlit[:, None], surf.kd + surf.e, surf.e + surf.kd * nl[:, None])
    np.testing.assert_allclose(s.value[rows], want, rtol=1e-5, atol=1e-6)


def test_without_appearance_every_part_is_the_primitives_material(asset):
    r = render(asset, asset.default_camera(W, H), W, H, "flat", appearance=False)
    hit = r.ids >= 0
    kd = asset.mat_kd[asset.prim_material[r.ids[hit]]]
    np.testing.assert_array_equal(r.value[hit], kd.astype(np.float32))
    textured = render(asset, asset.default_camera(W, H), W, H, "flat")
    assert not np.array_equal(textured.value[hit], r.value[hit])


# ------------------------------------------------------------------ analytic shapes
_SHAPES = """
camera 0 1.5 9  0 -0.15 -1  0 1 0  0.6  0.01 100
background 0 0 0
material 0.2 0.2 0.2  0.9 0.8 0.7  0 0 0  0 0 0  0 0 0  10 1 checker.png
material 0.2 0.2 0.2  0.5 0.5 0.5  0 0 0  0 0 0  0 0 0  10 1 0
sphere 0  -3 1 0  0.9
box 0  -1.2 0.2 -0.5  0.2 1.6 0.5
cylinder 0  1.2 1 0  0.6 1.6
cone 0  3 1 0  0.7 1.6
ellipsoid 0  -2 2.8 -1  1 0.5 0.6
polygon 0  4  0.5 2.4 -1  2 2.4 -1  2 3.4 -1.2  0.5 3.4 -1.2
tri 0  2.5 2.5 -1  4 2.5 -1  3.2 3.6 -1
plane 0  0 -0.2 0  0 1 0
begin 0  1.5 0 0 -0.5  0 0.8 0 3.2  0 0 1 -2  0 0 0 1
  sphere -1  0 0 0  0.6
end
sphere 1  4.5 0.4 1  0.3
"""


def _checker(path):
    from PIL import Image

    rng = np.random.default_rng(5)
    Image.fromarray(rng.integers(0, 256, (6, 8, 3), dtype=np.uint8)).save(path)


def _object_uv(scene, shape, p):
    """The rules' (u, v) of a hit point p (centred) on a raycaster.shapes object."""
    from raycaster import shapes as S

    centre = scene.centre
    if isinstance(shape, S.Transformed):
        p = (shape.inv @ (p - shape.offset).T).T
        shape, centre = shape.shape, np.zeros(3)
    if isinstance(shape, S.Sphere):
        return oracle.sphere_uv((p - shape.center) / shape.radius)
    if isinstance(shape, S.Ellipsoid):
        return oracle.sphere_uv((p - shape.center) / shape.radii)
    if isinstance(shape, S.Box):
        q = (p - shape.centre) / shape.half
        axis = np.argmax(np.abs(q), axis=1)
        return oracle.box_uv(p, shape.lo, shape.hi, axis, np.sign(q[np.arange(len(q)), axis]))
    if isinstance(shape, (S.Cylinder, S.Cone)):
        ny = np.array([normal(shape, x[None])[0, 1] for x in p])
        part = np.where(np.abs(ny) == 1.0, np.sign(ny), 0).astype(int)
        return oracle.cylinder_uv(p, shape.center, shape.radius, shape.height, part)
    if isinstance(shape, S.Triangle):
        e = np.stack([shape.v[1] - shape.v[0], shape.v[2] - shape.v[0]], axis=1)
        return np.linalg.lstsq(e, (p - shape.v[0]).T, rcond=None)[0].T
    return oracle.planar_uv(p + centre, shape.n)


def test_analytic_shapes_are_textured_in_their_own_frame(tmp_path):
    _checker(tmp_path / "checker.png")
    (tmp_path / "shapes.scn").write_text(_SHAPES)
    scene = load_scene(str(tmp_path / "shapes.scn"))
    assert scene.mat_base_tex[0] == 0 and scene.mat_base_tex[1] == -1
    w, h = 160, 90
    view = View(scene, scene.camera, w, h, "flat")
    j, i = np.mgrid[0:h, 0:w]
    x, y = (i + 0.5).ravel().astype(float), (j + 0.5).ravel().astype(float)
    d = view.camera.directions(w, h, x, y)
    hits = NS.intersect(scene, view.eye, d)
    s = view.trace(x, y)
    np.testing.assert_array_equal(s.ids, hits.prim)
    by_id = dict(zip(scene.shape_ids.tolist(), scene.shapes, strict=True))
    kinds = set()
    for pid in np.unique(hits.prim[hits.prim >= 0]):
        rows = np.flatnonzero(hits.prim == pid)
        shape = by_id[int(pid)]
        m = scene.prim_material[pid]
        if m != 0:  # the untextured sphere: its kd exactly
            np.testing.assert_array_equal(s.value[rows], np.broadcast_to(scene.mat_kd[m], (len(rows), 3)).astype(
                np.float32))
            continue
        kinds.add(type(getattr(shape, "shape", shape)).__name__)
        p = view.eye + hits.t[rows, None] * d[rows]
        uv = _object_uv(scene, shape, p)
        want = scene.mat_kd[m] * oracle.srgb_encode(oracle.texel(scene.appearance.textures, 0, uv[:, 0],
                                                                 uv[:, 1])[:, :3])
        np.testing.assert_allclose(s.value[rows], want, atol=2e-4, err_msg=type(shape).__name__)
    assert kinds == {"Sphere", "Box", "Cylinder", "Cone", "Ellipsoid", "Polygon", "Triangle", "Plane"}


def test_the_uv_mode_writes_the_interpolated_uvs_and_nan_elsewhere(asset):
    view = View(asset, asset.default_camera(W, H), W, H, "uv")
    x, y, hits = _rays(view)
    r = render(asset, view.camera, W, H, "uv")
    uv = r.array().reshape(-1, 2)
    rgb = r.rgb.reshape(-1, 3)
    rows, surf = _oracle_at_hits(asset, hits)
    cut = rows[surf.cut]
    rows, surf = _kept(rows, surf)
    np.testing.assert_array_equal(uv[rows], surf.uv.astype(np.float32))
    miss = (hits.prim < 0) & ~np.isin(np.arange(len(hits.prim)), cut)
    assert miss.any() and np.isnan(uv[miss]).all()
    have = rows[np.isfinite(surf.uv).all(axis=1)]
    want = np.rint(255 * np.mod(surf.uv[np.isfinite(surf.uv).all(axis=1)], 1.0)).astype(np.uint8)
    np.testing.assert_array_equal(rgb[have, :2], want)
    assert (rgb[have, 2] == 0).all()
    none = np.setdiff1d(rows, have)
    assert (rgb[none] == view.miss_rgb()).all() and (rgb[miss] == view.miss_rgb()).all()


def test_a_cut_out_surface_is_seen_through():
    """Where the first surface a ray meets is cut out (the oracle's rule on its texel),
    the kernel reports what lies beyond (a larger t, or a miss); elsewhere that first
    surface itself."""
    scene = load_scene(os.path.join(ASSETS, "textured-cube.glb"))
    assert scene.mat_alpha_mode.max() >= 1
    view = View(scene, scene.default_camera(W, H), W, H, "depth")
    x, y, hits = _rays(view)
    s = view.trace(x, y)
    rows, surf = _oracle_at_hits(scene, hits)
    cut = rows[surf.cut]
    kept = rows[~surf.cut]
    assert len(cut) > 20 and len(kept) > 200
    assert np.all(s.t[cut] > hits.t[cut])
    np.testing.assert_array_equal(s.t[kept], hits.t[kept])
    off = View(scene, view.camera, W, H, "depth", appearance=False).trace(x, y)
    np.testing.assert_array_equal(off.t, hits.t)  # without appearance nothing is cut out


def test_shadow_rays_pass_through_a_cut_out(tmp_path):
    import shutil

    shutil.copy(os.path.join(ASSETS, "textured-cube.glb"), tmp_path / "cube.glb")
    (tmp_path / "s.scn").write_text("""
camera 0 0.4 3.2  0 -0.1 -1  0 1 0  0.55  0.01 100
point_light 1 1 1  0 0.5 2.5  1 0 0
material 0.1 0.1 0.1  0.8 0.8 0.8  0 0 0  0 0 0  0 0 0  10 1 0
box 0  -3 -3 -1.5  3 3 -1.4
mesh -1 cube.glb
""")
    scene = load_scene(str(tmp_path / "s.scn"))
    w, h = 120, 90
    cam = scene.camera
    lit = render(scene, cam, w, h, "shaded").value
    wall = render(scene, cam, w, h, "ids").ids == 0
    scene.mat_alpha_mode[:] = 0  # the same scene with nothing cut out
    scene.__dict__.pop("_tile_tables", None)
    solid = render(scene, cam, w, h, "shaded").value
    wall &= render(scene, cam, w, h, "ids").ids == 0  # the wall seen in both: only its shadow differs
    brighter = (lit > solid + 1e-6).any(axis=2) & wall
    assert brighter.sum() > 10  # the light through the card's hole
    assert not ((lit < solid - 1e-6).any(axis=2) & wall).any()


def test_a_normal_map_tilts_the_shading_normal_as_the_rule_says():
    """The normals the kernel reports on a normal-mapped part are the oracle's tilt of the
    interpolated vertex normal (turned to face the viewer), to float32; elsewhere the
    map changes nothing."""
    scene = load_scene(os.path.join(ASSETS, "textured-cube.glb"))
    assert scene.mat_normal_tex.max() >= 0
    view = View(scene, scene.default_camera(W, H), W, H, "normals")
    x, y, hits = _rays(view)
    s = view.trace(x, y)
    plain = View(scene, view.camera, W, H, "normals", appearance=False).trace(x, y)
    rows, surf = _oracle_at_hits(scene, hits)
    rows, mat = rows[~surf.cut], surf.material[~surf.cut]
    mapped = scene.mat_normal_tex[mat] >= 0
    assert mapped.sum() > 100 and (~mapped).sum() > 100
    # the interpolated vertex normal (the model is seen from outside: it already faces the viewer)
    n = plain.normals[rows].astype(np.float64)
    d = view.camera.directions(W, H, x[rows], y[rows])
    assert (np.einsum("ij,ij->i", n, d) < 0).all()
    want = oracle.normal_mapped(scene, hits.face[rows], hits.u[rows], hits.v[rows], mat, n)
    want = np.where((np.einsum("ij,ij->i", want, d) > 0)[:, None], -want, want)
    np.testing.assert_allclose(s.normals[rows[mapped]], want[mapped], atol=2e-6)
    np.testing.assert_array_equal(s.normals[rows[~mapped]], plain.normals[rows[~mapped]])
    tilt = np.einsum("ij,ij->i", s.normals[rows[mapped]], plain.normals[rows[mapped]])
    assert (tilt < 0.9999).mean() > 0.3  # the map does tilt


def test_render_no_appearance_and_the_uv_mode_from_the_command_line(tmp_path):
    from PIL import Image

    from raycaster.cli import main

    path = os.path.join(ASSETS, "textured-can.obj")
    scene = load_scene(path)
    for flag, on in ((["--no-appearance"], False), ([], True)):
        out = tmp_path / f"can{on}.png"
        assert main(["render", path, "-o", str(out), "--width", "48", "--height", "36", *flag]) == 0
        im = Image.open(out)
        assert im.text["raycast:appearance"] == ("on" if on else "off")
        want = render(scene, scene.default_camera(48, 36), 48, 36, appearance=on).rgb
        np.testing.assert_array_equal(np.asarray(im), want)
    npy = tmp_path / "uv.npy"
    assert main(["render", path, "-o", str(npy), "--width", "48", "--height", "36", "--mode", "uv"]) == 0
    uv = np.load(npy)
    assert uv.shape == (36, 48, 2) and uv.dtype == np.float32
    assert np.isnan(uv).any() and np.isfinite(uv).any()
