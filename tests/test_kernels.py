"""The compiled tile kernel (raycaster/kernels) against the numpy pipeline.

The numpy pipeline (tests/numpy_path.py: numpy_scene's intersect and normals, Phong over
arrays) is a separate implementation of the same scene-format formulas; the kernel must
give the same samples bit for bit, in every mode, with every kind of light and shadows
on and off, for jittered positions as well as pixel centres, for scenes of meshes, of
analytic shapes and of both, through every acceleration structure.
"""
import json
import math
import os
import subprocess
import sys

import numpy as np
import numpy_path
import pytest
import trimesh
from numba import njit, typeof

from raycaster import Camera, Light, Material, Mesh, Scene, View, render
from raycaster.kernels import camera as kcamera
from raycaster.kernels import colour, maths
from raycaster.scene import headlight
from raycaster.shading import srgb_encode, to_u8
from raycaster.shapes import Box, Cone, Cylinder, Ellipsoid, Plane, Polygon, Sphere, Transformed, Triangle

MODES = ("shaded", "flat", "normals", "ids", "depth")
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

LIGHTS = {
    "directional": lambda: [headlight(), Light("directional", (0.3, 0.5, 0.2), direction=(1, -2, -1),
                                               casts_shadows=False)],
    "shadowing": lambda: [Light("directional", (0.7, 0.6, 0.5), direction=(-1, -2, -1.5)),
                          Light("directional", (0.2, 0.3, 0.4), direction=(2, -1, -1))],
    "point": lambda: [Light("point", (0.8, 0.7, 0.6), position=(1.0, 2.0, 3.0), attenuation=(1, 0.1, 0.05))],
    "spot": lambda: [Light("spot", (0.9, 0.9, 0.9), position=(2.0, 1.0, 3.0), direction=(-0.5, -0.3, -1.0),
                           cutoff=0.5, dropoff=2.0, attenuation=(0.5, 0.2, 0.0))],
    "area": lambda: [Light("area", (0.6, 0.5, 0.4), position=(-2.0, 1.5, 2.0), direction=(0, 0, -1), radius=0.5)],
    "all": lambda: [headlight(), Light("point", (0.5, 0.5, 0.5), position=(0.5, 2.5, 1.0)),
                    Light("spot", (0.9, 0.8, 0.7), position=(2.5, 2.0, 2.0), direction=(0.0, -1.0, -0.5),
                          cutoff=0.7, dropoff=5.0),
                    Light("directional", (0.0, 0.0, 0.0), direction=(0, -1, 0)),  # black: skipped
                    Light("area", (0.3, 0.3, 0.3), position=(-1.5, 0.0, 2.5), direction=(0, 0, -1), radius=0.2)],
}


def _meshes(far: float = 0.0) -> list:
    ico = trimesh.creation.icosphere(subdivisions=3)
    tor = trimesh.creation.torus(1.0, 0.3)
    return [Mesh(ico.vertices + far, ico.faces), Mesh(tor.vertices + (2.0 + far, far, far), tor.faces, material=0)]


_MATERIALS = [Material(ks=(0.9, 0.2, 0.0), n=37.5), Material(ks=(0.0, 0.0, 0.0))]


def _scene(far: float = 0.0, lights: str = "directional") -> Scene:
    """An icosphere and a torus beside it (so each shadows the other under most lights),
    materials with and without a specular term, a coloured background."""
    return Scene(_meshes(far), _MATERIALS, LIGHTS[lights](), None, (0.1, 0.2, 0.3), (0.3, 0.3, 0.3))


def front_camera(scene: Scene, W: int, H: int) -> Camera:
    """The scene seen from +z (towards −z, up +y, half-angle 0.5), its bounding sphere
    fitting both half-angles: the view these tests' scenes are laid out for."""
    half_y = math.atan(math.tan(0.5) * H / W)
    return Camera(scene.centre + (0.0, 0.0, scene.radius / math.sin(min(0.5, half_y))), (0, 0, -1), (0, 1, 0), 0.5)


class _numpy_path:  # noqa: N801 - reads like the View it stands for
    """The numpy pipeline's samples of a view."""

    def __init__(self, view: View):
        self.view = view

    def trace(self, x, y):
        return numpy_path.trace(self.view, x, y)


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
def test_samples_equal_the_numpy_path(mode, smooth):
    scene = _scene(lights="all")
    cam = front_camera(scene, 97, 61).replace(towards=(0.1, -0.2, -1.0))
    view = View(scene, cam, 97, 61, mode, smooth=smooth)
    rng = np.random.default_rng(7)
    x = rng.uniform(0, 97, 5000)
    y = rng.uniform(0, 61, 5000)
    a = view.trace(x, y)
    assert (a.ids == 0).sum() > 300 and (a.ids == 1).sum() > 300 and (a.ids < 0).sum() > 500
    _same(a, _numpy_path(view).trace(x, y))


@pytest.mark.parametrize("lights", sorted(LIGHTS))
@pytest.mark.parametrize("shadows", [True, False])
def test_every_light_kind_with_and_without_shadows_equals_the_numpy_path(lights, shadows):
    scene = _scene(lights=lights)
    W, H = 120, 70
    cam = Camera(scene.centre + (0.5, 2.5, 5.0), (-0.1, -0.45, -1.0), (0, 1, 0), 0.55)
    view = View(scene, cam, W, H, shadows=shadows)
    ys, xs = np.mgrid[0:H, 0:W] + 0.5
    x, y = xs.ravel(), ys.ravel()
    a = view.trace(x, y)
    b = _numpy_path(view).trace(x, y)
    _same(a, b)
    hit = a.ids >= 0
    assert hit.sum() > 2000
    # the lights reach some hits and (but for the headlight) not others: the test means something
    base = scene.mat_e + scene.mat_ka * scene.ambient
    dark = np.all(a.value[hit] == base[scene.prim_material[a.ids[hit]]].astype(np.float32), axis=1)
    assert not dark.all() and (dark.any() or lights == "all")
    if shadows and lights != "directional":  # these lights cast shadow rays: some land in shadow
        lit = render(scene, cam, W, H, shadows=False).value.reshape(-1, 3)
        assert np.any(np.any(lit[hit] != a.value[hit], axis=1))


@pytest.mark.parametrize("mode, size", [(m, (83, 45)) for m in MODES] + [("shaded", (300, 130))])
def test_render_equals_the_numpy_path_far_from_origin(mode, size, monkeypatch):
    W, H = size  # 300×130: rectangles of 128 and a short last column and row, blocks cut at the edges
    scene = _scene(far=1e4, lights="all")
    cam = front_camera(scene, W, H).replace(towards=(-0.1, 0.1, -1.0))
    fast = render(scene, cam, W, H, mode)
    slow = numpy_path.render_arrays(View(scene, cam, W, H, mode))
    _same_image(fast, slow)


def _same_image(fast, slow):
    """A RenderResult against the numpy pipeline's samples of every pixel (row-major)."""
    H, W = fast.t.shape
    for name in ("rgb", "t", "ids", "normals", "value"):
        x, y = getattr(fast, name), getattr(slow, name)
        if name == "rgb" and fast.mode == "depth":
            continue  # the grey of the whole image: render's, from t
        assert (x is None and y is None) or np.array_equal(x.reshape(H * W, -1), y.reshape(H * W, -1)), name


def _shapes(far: float = 0.0) -> list:
    """Every analytic primitive, around the meshes of ``_scene`` (which they shadow and are
    shadowed by): a ground plane, a sphere, box, cylinder, cone, ellipsoid, a triangle, a
    concave polygon, a transformed (rotated, squashed) sphere, and a sphere at exactly
    the icosphere's place (equal t: the lower id must win)."""
    f = np.array([far, far, far])
    c, s_ = math.cos(0.6), math.sin(0.6)
    M = np.array([[c, 0, s_, 0.8], [0, 0.5, 0, -0.6], [-s_, 0, c, -0.9], [0, 0, 0, 1.0]])
    M[:3, 3] += f
    return [Plane(f + (0, -1.2, 0), (0, 1, 0), material=1),
            Sphere(f + (-1.6, 0.0, 0.4), 0.55, material=0),
            Box(f + (0.8, -1.2, -1.5), f + (1.6, -0.2, -0.7)),
            Cylinder(f + (-0.9, -0.7, -1.2), 0.35, 1.0, material=0),
            Cone(f + (2.6, -0.6, -0.8), 0.45, 1.2),
            Ellipsoid(f + (-2.4, -0.5, -1.0), (0.3, 0.6, 0.4), material=0),
            Triangle(f + (-3, -1, -2.5), f + (3, -1, -2.5), f + (0, 2.5, -2.6)),
            Polygon([f + v for v in [(-1, 1.3, 0.2), (0, 1.1, 0.2), (1, 1.3, 0.2), (0.4, 1.9, 0.2),
                                     (0, 1.5, 0.2), (-0.4, 1.9, 0.2)]], material=1),
            Transformed(Sphere((0, 0, 0), 0.5, material=0), M),
            Sphere(f, 1.0)]


def _mixed(far: float = 0.0, lights: str = "all", meshes: bool = True) -> Scene:
    """``_scene``'s meshes (or none) and ``_shapes``, the lights ``lights``."""
    return Scene((_meshes(far) if meshes else []) + _shapes(far), _MATERIALS, LIGHTS[lights](), None,
                 (0.1, 0.2, 0.3), (0.3, 0.3, 0.3))


@pytest.mark.parametrize("meshes", [True, False], ids=["mixed", "shapes"])
@pytest.mark.parametrize("lights", sorted(LIGHTS))
def test_scenes_with_shapes_equal_the_numpy_path_with_every_light(meshes, lights):
    scene = _mixed(lights=lights, meshes=meshes)
    W, H = 110, 70
    cam = Camera(scene.centre + (0.4, 2.0, 6.5), (-0.05, -0.3, -1.0), (0, 1, 0), 0.6)
    for shadows in (True, False):
        view = View(scene, cam, W, H, shadows=shadows)
        ys, xs = np.mgrid[0:H, 0:W] + 0.5
        a = view.trace(xs.ravel(), ys.ravel())
        _same(a, numpy_path.trace(view, xs.ravel(), ys.ravel()))
        # the test means something: most primitives are seen
        assert len(np.unique(a.ids[a.ids >= 0])) >= (9 if meshes else 7)


@pytest.mark.parametrize("accel", ["none", "bvh", "grid", "octree", "bsp"])
@pytest.mark.parametrize("mode", MODES)
def test_mixed_scene_far_from_origin_every_mode_and_structure(mode, accel):
    scene = _mixed(far=1e4, lights="all")
    W, H = 150, 90  # rectangles of 128: a short last column and row
    cam = front_camera(scene, W, H).replace(towards=(-0.1, 0.1, -1.0))
    _same_image(render(scene, cam, W, H, mode, accel=accel), numpy_path.render_arrays(View(scene, cam, W, H, mode,
                                                                                             accel=accel)))
    rng = np.random.default_rng(3)
    x, y = rng.uniform(0, W, 3000), rng.uniform(0, H, 3000)
    view = View(scene, cam, W, H, mode, accel=accel)
    _same(view.trace(x, y), numpy_path.trace(view, x, y))


def test_a_mesh_and_a_sphere_through_each_other_the_nearer_wins():
    """A sphere and an icosphere cutting through it (the corners outside, the faces'
    middles inside): each is nearer somewhere; the kernel's nearest is the numpy
    pipeline's, whichever comes first in the scene."""
    ico = trimesh.creation.icosphere(subdivisions=1)
    for first in ("mesh", "sphere"):
        prims = [Mesh(ico.vertices * 1.03, ico.faces), Sphere((0, 0, 0), 1.0, material=0)]
        if first == "sphere":
            prims.reverse()
        scene = Scene(prims, [Material(kd=(1, 0, 0))], [headlight()])
        view = View(scene, scene.default_camera(90, 90), 90, 90, "ids")
        ys, xs = np.mgrid[0:90, 0:90] + 0.5
        a = view.trace(xs.ravel(), ys.ravel())
        _same(a, numpy_path.trace(view, xs.ravel(), ys.ravel()))
        assert {0, 1} <= set(np.unique(a.ids).tolist())


def test_coincident_meshes_lowest_id_wins_in_the_kernel():
    ico = trimesh.creation.icosphere(subdivisions=2)
    mats = [Material(kd=(1, 0, 0)), Material(kd=(0, 1, 0))]
    scene = Scene([Mesh(ico.vertices, ico.faces, material=1), Mesh(ico.vertices, ico.faces, material=0),
                   Mesh(ico.vertices * 0.5, ico.faces)], mats, [headlight()])
    cam = scene.default_camera(64, 48)
    res = render(scene, cam, 64, 48, "flat")
    hit = res.ids >= 0
    assert hit.sum() > 500 and np.all(res.ids[hit] == 0)
    assert np.all(res.rgb[hit] == (0, 255, 0))


@njit
def _srgb_all(c, thresholds, guess):
    out = np.empty(len(c), np.uint8)
    for i in range(len(c)):
        out[i] = colour.srgb_u8(c[i], thresholds, guess)
    return out


def test_srgb_table_is_the_formula():
    # Every threshold and its neighbouring doubles, and a dense sweep of [−0.1, 1.1].
    thr = colour.SRGB_THRESHOLDS[1:-1]
    c = np.concatenate([thr, np.nextafter(thr, -np.inf), np.nextafter(thr, np.inf),
                        np.linspace(-0.1, 1.1, 200_001), [0.0, 1.0, 2.0, -1.0, np.inf, -np.inf]])
    want = to_u8(srgb_encode(np.clip(c, 0.0, 1.0)))
    got = _srgb_all(c, colour.SRGB_THRESHOLDS, colour.SRGB_GUESS)
    assert np.array_equal(got, want)
    # the formula never decreases, so thresholds describe it completely
    assert np.all(np.diff(want[3 * len(thr):-6].astype(int)) >= 0)
    # NaN (never a hit's colour) stays inside the table: 0, as rint(NaN) casts on x86
    assert _srgb_all(np.array([np.nan]), colour.SRGB_THRESHOLDS, colour.SRGB_GUESS)[0] == 0


def _by_squaring(x: float, e: int) -> float:
    r, b = 1.0, x
    while e:
        if e & 1:
            r = r * b
        e >>= 1
        if e:
            b = b * b
    return r


def test_power_squares_whole_exponents_and_calls_pow_for_others():
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.random(20000), [0.0, 1.0, 0.5, 1.0000001]])
    for n in (0.0, 1.0, 2.0, 3.0, 10.0, 17.0, 100.0, maths.SQUARING_MAX):
        got = maths.power(x, n)
        assert got.dtype == np.float64 and got.shape == x.shape
        assert np.array_equal(got, [_by_squaring(v, int(n)) for v in x])
        exact = np.array([math.pow(v, n) for v in x])  # pow: correctly rounded or nearly
        assert np.all(np.abs(got - exact) <= max(n, 1.0) * np.spacing(exact))  # n − 1 roundings at most
    for n in (37.5, 0.3, -2.0, maths.SQUARING_MAX + 1.0):
        with np.errstate(divide="ignore", over="ignore"):
            assert np.array_equal(maths.power(x, n), [math.pow(v, n) if v or n >= 0 else np.inf for v in x])
    assert maths.power(np.zeros(1), 0.0)[0] == 1.0  # 0**0 is 1, as pow
    assert np.isnan(maths.power([np.nan], 10.0)[0]) and maths.power([np.inf], 10.0)[0] == np.inf
    assert maths.power(np.zeros(0), 2.0).shape == (0,)
    assert np.array_equal(maths.power([[2.0], [3.0]], [1.0, 2.0]), [[2.0, 4.0], [3.0, 9.0]])


def test_pixel_centres_match_camera_directions():
    cam = Camera((0.3, -0.2, 4.0), (0.05, 0.1, -1.0), (0.0, 1.0, 0.2), 0.6)
    # pixel centres (looked up by column), jittered and outside positions (computed)
    x = np.concatenate([np.arange(0.5, 64, 1.0), [0.0, 3.7, 63.99, 64.5, -0.5, 1e300]]).repeat(3)
    y = np.tile([0.5, 17.25, 47.5], len(x) // 3)
    out = np.empty((len(x), 3))
    out32 = np.empty((len(x), 3), np.float32)
    consts = kcamera.camera_constants(cam, 64, 48, np.zeros(3))
    kcamera.directions(x, y, consts, kcamera.column_table(64, consts[kcamera.TX]), out, out32)
    with np.errstate(over="ignore"):  # the 1e300 position overflows a² in both
        want = cam.directions(64, 48, x, y)
    assert np.array_equal(out, want) and np.array_equal(out32, want.astype(np.float32))


def _run(code: str, env: dict | None = None, cwd: str = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600,
                          env=env, cwd=cwd)


def test_import_compiles_nothing_and_a_headlight_scene_compiles_no_shadow_rays():
    code = """
import sys, numpy as np, trimesh
import raycaster
assert 'raycaster.kernels.tile' not in sys.modules and 'raycaster.embree' not in sys.modules
from raycaster import Mesh, Scene, render
from raycaster.scene import headlight
from raycaster.kernels import tile as mesh
from raycaster.kernels.records import lattices
assert not mesh.trace.signatures
ico = trimesh.creation.icosphere(2)
scene = Scene([Mesh(ico.vertices, ico.faces)], [], [headlight()])
render(scene, scene.default_camera(40, 30), 40, 30)
view = raycaster.View(scene, scene.default_camera(40, 30), 40, 30)
view.trace(np.array([3.5]), np.array([2.5]))                          # samples, and
view.tracer.trace_lattices(lattices([[0, 0, 8, 8, 5, 4]]))  # lattices: the same variant
print([str(s[1]) for s in mesh.trace.signatures])
"""
    r = _run(code)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split("\n")[0] == "['none']"  # one variant, its occluded function None: no shadow-ray code


_RENDER = """
import numpy as np, trimesh, raycaster.kernels.tile as m
assert m.__file__.startswith(%r), m.__file__
from raycaster import Mesh, Scene, render
from raycaster.kernels import maths
ico = trimesh.creation.icosphere(1)
scene = Scene([Mesh(ico.vertices, ico.faces)])
res = render(scene, scene.default_camera(16, 12), 16, 12, "ids")
assert (res.ids == 0).sum() > 20
print(maths.power(np.array([2.0]), 3.0)[0])
"""


def _read_only_copy(tmp_path):
    import shutil

    src = tmp_path / "site"
    shutil.copytree(os.path.join(ROOT, "raycaster"), src / "raycaster",
                    ignore=shutil.ignore_patterns("__pycache__", "tools"))
    for folder, _, _ in os.walk(src):
        os.chmod(folder, 0o555)
    return src


def _cache_files(folder):
    return [f for _, _, files in os.walk(folder) for f in files if f.endswith((".nbi", ".nbc"))]


def test_a_read_only_install_caches_in_numba_cache_dir(tmp_path):
    src = _read_only_copy(tmp_path)
    cache = tmp_path / "cache"
    env = dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=str(cache))
    try:
        r = _run(_RENDER % str(src), env, cwd=str(tmp_path))
    finally:
        for folder, _, _ in os.walk(src):
            os.chmod(folder, 0o755)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "8.0" and "Traceback" not in r.stderr
    assert any(f.startswith("tile.trace-") for f in _cache_files(cache))
    assert not _cache_files(src)


def test_with_no_writable_cache_folder_the_kernels_compile_without_a_cache(tmp_path):
    # numba looks only at NUMBA_CACHE_DIR here, and that cannot be made (its parent is a
    # file): no folder to cache in, whoever runs the test
    blocker = tmp_path / "file"
    blocker.write_text("")
    env = dict(os.environ, NUMBA_CACHE_LOCATOR_CLASSES="UserProvidedCacheLocator",
               NUMBA_CACHE_DIR=str(blocker / "numba"))
    r = _run(_RENDER % ROOT, env)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "8.0" and "Traceback" not in r.stderr


_STAMP = """
from raycaster.kernels import jit, shapes, tile
loc = tile.trace._cache._impl._locator
assert isinstance(loc, jit._PackageStamp) and isinstance(shapes.sphere._cache._impl._locator, jit._PackageStamp)
assert loc.get_source_stamp() == jit.package_stamp()
print(jit.package_stamp().hex())
"""


def test_the_kernels_cache_is_keyed_by_the_whole_package(tmp_path):
    # numba checks a cached function against its own file only: the tile kernel must not
    # keep its machine code when a callee's module (kernels/shapes.py) changes
    import shutil

    src = tmp_path / "site"
    shutil.copytree(os.path.join(ROOT, "raycaster"), src / "raycaster", ignore=shutil.ignore_patterns("__pycache__"))
    env = dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=str(tmp_path / "cache"))

    def stamp():
        r = _run(_STAMP, env, cwd=str(tmp_path))
        assert r.returncode == 0, r.stderr
        return r.stdout.strip()

    before = stamp()
    assert stamp() == before  # the same sources, the same stamp: the cache is reused
    (src / "raycaster" / "tools" / "table.py").write_text("# not a kernel\n", encoding="utf-8")
    assert stamp() == before  # tools/ holds no kernel
    with open(src / "raycaster" / "kernels" / "shapes.py", "a", encoding="utf-8") as f:
        f.write("\n# an edit of a callee's module\n")
    assert stamp() != before


#: the start of a script that lists in ``here`` the functions numba compiles in its process
_COMPILES = """
from numba.core import event
here = []
class Compiles(event.Listener):
    def on_start(self, e): here.append(e.data["dispatcher"].py_func.__name__)
    def on_end(self, e): pass
event.register("numba:compile", Compiles())
"""

_TWO_CORES = _COMPILES + """
import json, numpy as np, trimesh
from numba import typeof
from raycaster import Camera, Mesh, Scene, View, render
from raycaster.kernels import tile
from raycaster.kernels.records import NO_LATTICES, NO_SAMPLES
from raycaster.scene import Light
from raycaster.shapes import Plane, Sphere

ico = trimesh.creation.icosphere(1)
scene = Scene([Sphere((0, 0, 0), 1.0), Plane((0, -1, 0), (0, 1, 0)), Mesh(ico.vertices + (2.5, 0, 0), ico.faces)],
              [], [Light("point", (1, 1, 1), position=(0, 5, 5))])
cam = Camera((1, 1, 8), (0, 0, -1), (0, 1, 0), 0.5)
rgb = render(scene, cam, 48, 32).rgb
tr = View(scene, cam, 48, 32).tracer
pk, walker = tr._buffers()
out = tr._out(*tr._outputs(4))
calls = tile.calls(walker, tr.table, tr.app, NO_SAMPLES, NO_LATTICES, tr.tables, out, pk)
wrong = [fn.py_func.__name__ for fn, ex in calls if fn.signatures != [tuple(typeof(a) for a in ex)]]
print(json.dumps({"here": here, "callees": [fn.py_func.__name__ for fn, _ in calls], "wrong": wrong,
                  "rgb": int(rgb.astype(np.int64).sum())}))
"""


def test_a_cold_variant_compiles_its_callees_on_two_processes_and_a_warm_one_nothing(tmp_path):
    """From an empty cache the driver's callees are split between this process and a
    second one (some are never compiled here, yet each ends up compiled with the very
    types ``trace`` calls it with: ``tile.calls`` is that list); the next process loads
    the variant and compiles nothing, and both draw the same image."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    cold = _run(_TWO_CORES, env)
    assert cold.returncode == 0, cold.stderr
    a = json.loads(cold.stdout.splitlines()[-1])
    assert a["wrong"] == []
    callees = set(a["callees"])
    assert "walk_lanes" in callees and "surface" in callees
    assert "trace" in a["here"]
    elsewhere = callees - set(a["here"])
    assert elsewhere and elsewhere != callees  # both processes compiled a share
    warm = _run(_TWO_CORES, env)
    assert warm.returncode == 0, warm.stderr
    b = json.loads(warm.stdout.splitlines()[-1])
    assert b["here"] == []
    assert b["rgb"] == a["rgb"]


_LEAN = _COMPILES + """
import json, sys, numpy as np, trimesh
from raycaster import Camera, Mesh, Scene, render
from raycaster.kernels import jit, surface, tile
from raycaster.scene import Light
from raycaster.shapes import Box, Sphere

shapes = [Sphere((x, 0, 0), 0.4) for x in range(-2, 3)] + [Box((-3, -1.5, -1), (3, -1, 1))]
ico = trimesh.creation.icosphere(1)
extra = [Mesh(ico.vertices * 0.5 + (0, 1.2, 0), ico.faces)] if sys.argv[1] == "mesh" else []
scene = Scene(shapes + extra, [], [Light("point", (1, 1, 1), position=(0, 5, 5))])
rgb = render(scene, Camera((1, 1, 8), (0, 0, -1), (0, 1, 0), 0.5), 48, 32).rgb
lib = next(iter(surface.surface.overloads.values())).library
drv = next(iter(tile.trace.overloads.values())).library
name = next(iter(surface.surface.overloads.values())).fndesc.llvm_func_name
print(json.dumps({"lean": jit.LEAN, "kinds": [lib._raycast_kind, drv._raycast_kind],
                  "machine_code": lib.codegen._engine.is_symbol_defined(name), "here": here,
                  "rgb": rgb.astype(np.int64).ravel().tolist()}))
"""


def test_helpers_get_no_machine_code_and_link_from_the_cache_into_a_new_variant(tmp_path):
    """A helper (only ever LLVM-inlined into its callers) is compiled without machine code
    of its own and cached as LLVM bitcode; a later process compiling another variant of
    the driver links the cached helpers (compiling only what that variant adds) and draws
    what a process compiling everything from nothing draws."""
    first = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "shared"))
    a = _run(_LEAN.replace("sys.argv[1]", "'mesh'"), first)
    assert a.returncode == 0, a.stderr
    a = json.loads(a.stdout.splitlines()[-1])
    assert a["lean"] and a["kinds"] == ["helper", "driver"] and not a["machine_code"]
    b = _run(_LEAN.replace("sys.argv[1]", "'shapes'"), first)  # another variant: no Embree
    c = _run(_LEAN.replace("sys.argv[1]", "'shapes'"), dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "fresh")))
    assert b.returncode == 0 and c.returncode == 0, b.stderr + c.stderr
    b, c = json.loads(b.stdout.splitlines()[-1]), json.loads(c.stdout.splitlines()[-1])
    assert "trace" in b["here"] and "surface" not in b["here"] and "record" not in b["here"]
    assert b["rgb"] == c["rgb"] and len(set(b["rgb"])) > 2


def test_the_example_records_have_the_types_of_a_real_view():
    """The shared callees compiled ahead of the scene (``tracer.start_compiling``) are
    those a real view's kernel calls: the example records type as a view's do."""
    from raycaster.tracer import example_records

    ico = trimesh.creation.icosphere(1)
    scene = Scene([Sphere((0, 0, 0), 1.0), Mesh(ico.vertices + (2.5, 0, 0), ico.faces)], [],
                  [Light("point", (1, 1, 1), position=(0, 5, 5))])
    tr = View(scene, scene.default_camera(16, 12), 16, 12, "flat").tracer
    table, _, tables, out, pk = example_records()
    assert typeof(tables) == typeof(tr.tables) and typeof(table) == typeof(tr.table)
    assert typeof(pk) == typeof(tr._buffers()[0])
    assert typeof(out) == typeof(tr._out(*tr._outputs(4)))


def test_lattices_have_one_type_however_they_are_made():
    """Every way the renderers make lattices (a rectangle with a scalar dst and stride, a
    progressive pass's strided lattices with their regions, none) gives the same numba
    type: a read-only field would be another type, and another variant of the driver to
    compile (the viewer compiled it twice)."""
    from raycaster.kernels.records import NO_LATTICES, lattices

    made = [lattices([[0, 0, 1, 1, 16, 16]], dst=3 * 640, stride=640),
            lattices([[0, 0, 4, 4, 4, 4], [2, 2, 4, 4, 3, 3]], regions=[[0, 0, 16, 16], [2, 2, 14, 14]]),
            lattices([[0, 0, 1, 1, 16, 16]]), NO_LATTICES]
    assert len({typeof(lat) for lat in made}) == 1
    assert all(lat.flags.writeable and lat.flags.c_contiguous and lat.dtype == made[0].dtype for lat in made)
