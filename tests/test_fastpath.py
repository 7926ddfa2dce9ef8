"""The fused mesh kernels (raycaster/fastpath.py) against the general numpy path.

The general path (View.trace with the fast path switched off) is an independent
implementation of the same SCN-FORMAT.md formulas; the fast path must give the same
samples bit for bit, in every mode, for jittered positions as well as pixel centres.
"""
import numpy as np
import pytest
import trimesh
from numba import njit

from raycaster import Camera, Light, Material, Mesh, Scene, View, render
from raycaster import fastpath
from raycaster.scene import headlight
from raycaster.shading import srgb_encode, to_u8
from raycaster.shapes import Sphere

MODES = ("shaded", "flat", "normals", "ids", "depth")


def _scene(far: float = 0.0) -> Scene:
    ico = trimesh.creation.icosphere(subdivisions=3)
    tor = trimesh.creation.torus(1.0, 0.3)
    # Two meshes with different materials (one without specular), a coloured
    # background, the headlight and a second directional light that casts no shadow.
    return Scene(
        [Mesh(ico.vertices + far, ico.faces), Mesh(tor.vertices + (2.5 + far, far, far), tor.faces, material=0)],
        [Material(ks=(0.9, 0.2, 0.0), n=37.5), Material(ks=(0.0, 0.0, 0.0))],
        [headlight(), Light("directional", (0.3, 0.5, 0.2), direction=(1, -2, -1), casts_shadows=False)],
        None, (0.1, 0.2, 0.3), (0.3, 0.3, 0.3))


def _general(view: View) -> View:
    slow = View(view.scene, view.camera, view.width, view.height, view.mode,
                shadows=view.shadows, smooth=view.smooth)
    slow._fast = None
    return slow


def _same(a, b):
    for name in ("t", "ids", "normals", "value", "rgb"):
        x, y = getattr(a, name), getattr(b, name)
        if x is None or y is None:
            assert x is None and y is None, name
            continue
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert np.array_equal(x, y), f"{name}: {(x != y).sum()} values differ"


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("smooth", [True, False])
def test_samples_equal_general_path(mode, smooth):
    scene = _scene()
    cam = scene.default_camera(97, 61).replace(towards=(0.1, -0.2, -1.0))
    view = View(scene, cam, 97, 61, mode, smooth=smooth)
    assert view._fast is not None
    rng = np.random.default_rng(7)
    x = rng.uniform(0, 97, 5000)
    y = rng.uniform(0, 61, 5000)
    a = view.trace(x, y)
    assert (a.ids >= 0).sum() > 500 and (a.ids < 0).sum() > 500
    _same(a, _general(view).trace(x, y))


@pytest.mark.parametrize("mode, size", [(m, (83, 45)) for m in MODES] + [("shaded", (300, 130))])
def test_render_equals_general_path_far_from_origin(mode, size, monkeypatch):
    import sys

    W, H = size  # 300×130: three bands of rows (55, 55, 20), the last one short
    scene = _scene(far=1e4)
    cam = scene.default_camera(W, H).replace(towards=(-0.1, 0.1, -1.0))
    fast = render(scene, cam, W, H, mode)
    monkeypatch.setattr(sys.modules["raycaster.render"], "_fast_view", lambda view: None)
    slow = render(scene, cam, W, H, mode)
    for name in ("rgb", "t", "ids", "normals", "value"):
        x, y = getattr(fast, name), getattr(slow, name)
        assert (x is None and y is None) or np.array_equal(x, y), name


def test_only_mesh_scenes_without_shadow_rays_take_the_fast_path():
    scene = _scene()
    cam = scene.default_camera(32, 24)
    assert View(scene, cam, 32, 24)._fast is not None
    lit = Scene(scene.meshes, scene.materials[:-1], [Light("directional", (1, 1, 1), direction=(0, 0, -1))])
    assert View(lit, cam, 32, 24)._fast is None             # a shadow-casting light
    assert View(lit, cam, 32, 24, shadows=False)._fast is not None
    assert View(lit, cam, 32, 24, "normals")._fast is not None
    point = Scene(scene.meshes, scene.materials[:-1], [Light("point", (1, 1, 1), position=(0, 0, 5), casts_shadows=False)])
    assert View(point, cam, 32, 24)._fast is None           # not a directional light
    mixed = Scene(list(scene.meshes) + [Sphere((0, 0, 0), 0.5)], scene.materials[:-1], [headlight()])
    assert View(mixed, cam, 32, 24)._fast is None           # an analytic shape


@njit
def _srgb_all(c, thresholds, guess):
    out = np.empty(len(c), np.uint8)
    for i in range(len(c)):
        out[i] = fastpath.srgb_u8(c[i], thresholds, guess)
    return out


def test_srgb_table_is_the_formula():
    # Every threshold and its neighbouring doubles, and a dense sweep of [−0.1, 1.1].
    thr = fastpath.SRGB_THRESHOLDS[1:-1]
    c = np.concatenate([thr, np.nextafter(thr, -np.inf), np.nextafter(thr, np.inf),
                        np.linspace(-0.1, 1.1, 200_001), [0.0, 1.0, 2.0, -1.0, np.inf, -np.inf]])
    want = to_u8(srgb_encode(np.clip(c, 0.0, 1.0)))
    got = _srgb_all(c, fastpath.SRGB_THRESHOLDS, fastpath._SRGB_GUESS)
    assert np.array_equal(got, want)
    # the formula never decreases, so thresholds describe it completely
    assert np.all(np.diff(want[3 * len(thr):-6].astype(int)) >= 0)
    # NaN (never a hit's colour) stays inside the table: 0, as rint(NaN) casts on x86
    assert _srgb_all(np.array([np.nan]), fastpath.SRGB_THRESHOLDS, fastpath._SRGB_GUESS)[0] == 0


def test_pixel_centres_match_camera_directions():
    cam = Camera((0.3, -0.2, 4.0), (0.05, 0.1, -1.0), (0.0, 1.0, 0.2), 0.6)
    # pixel centres (looked up by column), jittered and outside positions (computed)
    x = np.concatenate([np.arange(0.5, 64, 1.0), [0.0, 3.7, 63.99, 64.5, -0.5, 1e300]]).repeat(3)
    y = np.tile([0.5, 17.25, 47.5], len(x) // 3)
    out = np.empty((len(x), 3))
    out32 = np.empty((len(x), 3), np.float32)
    tx, ty = cam.tan_half_angles(64, 48)
    fastpath._directions(x, y, 64.0, 48.0, tx, ty, np.stack([cam.right, cam.up, cam.towards]),
                         fastpath.column_table(64, tx), out, out32)
    with np.errstate(over="ignore"):  # the 1e300 position overflows a² in both
        want = cam.directions(64, 48, x, y)
    assert np.array_equal(out, want) and np.array_equal(out32, want.astype(np.float32))
