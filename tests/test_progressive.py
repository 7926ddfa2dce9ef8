"""ProgressiveRenderer: the finished image is the one-shot render bit for bit, every
pixel is traced once, empty tiles cast no ray, restarts never leak an older
generation, idle workers use no CPU, anti-aliasing approaches a supersampled image."""
import math
import os
import random
import threading
import time

import numpy as np
import pytest
from conftest import ASSETS

import raycaster
from raycaster import Camera, Light, Material, Mesh, ProgressiveRenderer, Scene, render
from raycaster.kernels.records import Lattices, lattice_count, lattices
from raycaster.progressive import MARGIN, TILE
from raycaster.render import View, worker_count
from raycaster.shading import srgb_encode, to_u8
from raycaster.shapes import Plane, Sphere
from raycaster.tools.bench.scenes import bumpy_sphere
from raycaster.tracer import Tracer

SHOWCASE = os.path.join(ASSETS, "showcase.scn")


def lattice_positions(lats: Lattices) -> tuple[np.ndarray, np.ndarray]:
    """The image positions (pixel centres) of the lattices ``lats``, one after another,
    each row-major."""
    xs, ys = [], []
    for x0, y0, dx, dy, nx, ny in zip(*(lats[f].tolist() for f in ("x0", "y0", "dx", "dy", "nx", "ny")), strict=True):
        xs.append(np.tile(x0 + dx * np.arange(nx) + 0.5, ny))
        ys.append(np.repeat(y0 + dy * np.arange(ny) + 0.5, nx))
    return np.concatenate(xs), np.concatenate(ys)


def cube(lo, hi, material=-1) -> Mesh:
    """An axis-aligned box as 12 outward-wound triangles."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[(hi if (c >> k) & 1 else lo)[k] for k in range(3)] for c in range(8)])
    f = [[0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4],
         [2, 6, 7], [2, 7, 3], [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5]]
    return Mesh(v, f, material=material, name="cube")


@pytest.fixture(scope="module")
def showcase():
    return raycaster.load_scene(SHOWCASE)


@pytest.fixture(scope="module")
def knot():
    """A bare mesh (headlight): View.trace takes the compiled mesh kernel here."""
    return raycaster.load_scene(os.path.join(ASSETS, "torusknot.ply"))


@pytest.fixture(scope="module")
def island():
    """A mesh and an analytic shape, no plane: a bounded scene, so some tiles are empty."""
    mats = [Material(kd=(0.9, 0.2, 0.1)), Material(kd=(0.1, 0.6, 0.9), ks=(0.5, 0.5, 0.5), n=30)]
    prims = [cube((-1.0, -0.5, -0.5), (0.0, 0.5, 0.5), 0), Sphere((0.6, 0.2, 0.3), 0.45, 1)]
    return Scene(prims, mats, background=(0.2, 0.25, 0.3), ambient=(0.1, 0.1, 0.1))


@pytest.fixture(scope="module")
def mesh_island():
    """The island with a mesh in place of its sphere: meshes only (the compiled kernel)."""
    mats = [Material(kd=(0.9, 0.2, 0.1)), Material(kd=(0.1, 0.6, 0.9), ks=(0.5, 0.5, 0.5), n=30)]
    prims = [cube((-1.0, -0.5, -0.5), (0.0, 0.5, 0.5), 0), sphere_mesh((0.6, 0.2, 0.3), 0.45, 1)]
    return Scene(prims, mats, background=(0.2, 0.25, 0.3), ambient=(0.1, 0.1, 0.1))


def sphere_mesh(centre, radius, material=-1, triangles=2000) -> Mesh:
    """A latitude-longitude sphere of about ``triangles`` triangles."""
    v, f = bumpy_sphere(triangles)
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    return Mesh(np.asarray(centre) + radius * v, f, material=material, name="sphere")


def cameras(scene: Scene):
    """Three views: the scene's own (or a fitted one), an oblique one with a narrower
    field, and one with the eye inside the scene's bounds."""
    c = scene.camera or scene.default_camera(4, 3)
    side = Camera(scene.centre + scene.radius * np.array([2.5, 1.2, 1.5]),
                  -np.array([2.5, 1.2, 1.5]), (0, 1, 0), 0.3)
    inside = Camera(scene.centre + np.array([0.05, 0.1, 0.2]) * scene.radius, (0.3, -0.2, -1.0),
                    (0, 1, 0), 0.7)
    return [c, side, inside]


def assert_same(pr: ProgressiveRenderer, ref) -> None:
    np.testing.assert_array_equal(pr.image, ref.rgb)
    np.testing.assert_array_equal(pr.t, ref.t)
    np.testing.assert_array_equal(pr.ids, ref.ids)
    np.testing.assert_array_equal(pr.normals, ref.normals)


class TraceRecorder:
    """Wraps View.trace and the mesh kernel's lattice entry (the exact passes of a scene
    of meshes only) to record every image position traced."""

    def __init__(self, monkeypatch, delay=None):
        self.calls = []
        self.delay = delay
        orig = View.trace
        orig_lattices = Tracer.trace_lattices

        def trace(view, x, y):
            self.calls.append((np.array(x, float).ravel(), np.array(y, float).ravel()))
            if self.delay is not None:
                time.sleep(self.delay())
            return orig(view, x, y)

        def trace_lattices(mesh_view, lats):
            self.calls.append(lattice_positions(lats))
            if self.delay is not None:
                time.sleep(self.delay())
            return orig_lattices(mesh_view, lats)

        monkeypatch.setattr(View, "trace", trace)
        monkeypatch.setattr(Tracer, "trace_lattices", trace_lattices)

    def positions(self):
        if not self.calls:
            return np.zeros(0), np.zeros(0)
        return np.concatenate([c[0] for c in self.calls]), np.concatenate([c[1] for c in self.calls])


# ---------------------------------------------------------------- bit-identity
@pytest.mark.parametrize("mode", raycaster.MODES)
@pytest.mark.parametrize("size", [(1, 1), (37, 23), (130, 67)])
def test_finished_image_is_the_one_shot_render(showcase, island, knot, mode, size):
    W, H = size
    for scene in (showcase, island, knot):
        cams = cameras(scene)
        refs = [render(scene, c, W, H, mode) for c in cams]
        with ProgressiveRenderer(scene, cams[0], W, H, mode) as pr:
            for k, c in enumerate(cams):
                if k:
                    pr.restart(camera=c)
                assert pr.wait(60)
                assert_same(pr, refs[k])


SHADOWING = {
    "point": Light("point", (0.9, 0.8, 0.7), position=(0.8, 2.5, 1.5), attenuation=(1.0, 0.1, 0.02)),
    "spot": Light("spot", (1.0, 1.0, 0.9), position=(-0.5, 3.0, 1.0), direction=(0.2, -1.0, -0.3),
                  cutoff=0.6, dropoff=4.0),
    "area": Light("area", (0.8, 0.8, 0.8), position=(1.5, 2.0, -1.0), direction=(-1, -1, 0.5), radius=0.4),
}


@pytest.mark.parametrize("light", sorted(SHADOWING))
def test_finished_image_with_shadow_casting_lights_is_the_one_shot_render(knot, light):
    """Meshes only, lit by a light that casts shadow rays: the progressive passes and
    render() trace the same kernel (shadow packets included) to the same pixels."""
    ground = Mesh([[-4, -1.2, -4], [4, -1.2, -4], [4, -1.2, 4], [-4, -1.2, 4]], [[0, 2, 1], [0, 3, 2]], material=0)
    m = knot.meshes[0]
    shape = Mesh(m.vertices / np.abs(m.vertices).max(), m.faces, material=1)
    mats = [Material(kd=(0.7, 0.7, 0.6), ks=(0, 0, 0)), Material(kd=(0.2, 0.4, 0.8), ks=(0.6, 0.6, 0.6), n=25)]
    scene = Scene([ground, shape], mats, [SHADOWING[light]], None, (0.05, 0.05, 0.1), (0.1, 0.1, 0.1))
    cam = Camera((0.5, 2.0, 4.0), (-0.1, -0.45, -1.0), (0, 1, 0), 0.55)
    W, H = 130, 67
    ref = render(scene, cam, W, H)
    free = render(scene, cam, W, H, shadows=False)
    floor = ref.ids == 0
    assert np.any(np.any(ref.rgb[floor] != free.rgb[floor], axis=-1))  # a shadow on the ground
    with ProgressiveRenderer(scene, cam, W, H) as pr:
        assert pr.wait(60)
        assert_same(pr, ref)
        pr.restart(camera=cam.replace(half_angle=0.4), shadows=False)
        assert pr.wait(60)
        assert_same(pr, render(scene, cam.replace(half_angle=0.4), W, H, shadows=False))


def test_restart_changes_size_mode_and_options(showcase):
    cam = showcase.camera
    settings = dict(mode="shaded", shadows=True, smooth=True)
    with ProgressiveRenderer(showcase, cam, 40, 30) as pr:
        pr.wait(60)
        for (W, H), opts in [((65, 33), dict(mode="depth")), ((65, 33), dict(mode="shaded", shadows=False)),
                             ((17, 70), dict(mode="normals", smooth=False)),
                             ((31, 29), dict(mode="shaded", shadows=True, accel="none"))]:
            pr.restart(width=W, height=H, **opts)
            assert pr.wait(60)
            assert pr.image.shape == (H, W, 3)
            settings.update(opts)  # what is not given again stays
            assert_same(pr, render(showcase, cam, W, H, **settings))


def test_bad_options_are_refused_and_change_nothing(showcase):
    with ProgressiveRenderer(showcase, showcase.camera, 24, 16) as pr:
        pr.wait(60)
        before = pr.image.copy()
        with pytest.raises(TypeError, match="colour"):
            pr.restart(colour=1)
        with pytest.raises(ValueError, match="display mode"):
            pr.restart(mode="wireframe")
        with pytest.raises(ValueError, match="width must be at least 1"):
            pr.restart(width=0)
        with pytest.raises(ValueError, match="nonsense"):  # View's options pass through
            pr.restart(accel="nonsense")
        assert pr.done and pr.mode == "shaded" and (pr.width, pr.height) == (24, 16)
        np.testing.assert_array_equal(pr.image, before)


def test_coarse_pass_shows_the_block_corner_samples(showcase, monkeypatch):
    """After the first pass (one tile at this size) every pixel shows the exact sample
    of the nearest pixel (8·m, 8·n) inside the image (ties go down and right)."""
    W, H = 130, 67
    ref = render(showcase, showcase.camera, W, H)
    gate = threading.Event()
    orig = Tracer.trace_lattices
    first = []

    def trace_lattices(tracer, lats):
        if first:
            gate.wait(30)
        first.append(lattice_count(lats))
        return orig(tracer, lats)

    monkeypatch.setattr(Tracer, "trace_lattices", trace_lattices)
    pr = ProgressiveRenderer(showcase, showcase.camera, W, H)
    try:
        for _ in range(3000):
            if pr.stats.first_frame_seconds is not None:
                break
            time.sleep(0.005)
        assert pr.stats.first_frame_seconds is not None
        assert first[0] == math.ceil(W / 8) * math.ceil(H / 8)
        def nearest(n):
            lattice = np.arange(0, n, 8)[::-1]  # reversed: argmin picks the later one at a tie
            return lattice[np.argmin(np.abs(np.arange(n)[:, None] - lattice), axis=1)]

        np.testing.assert_array_equal(pr.image, ref.rgb[nearest(H)[:, None], nearest(W)[None, :]])
        assert not pr.done
    finally:
        gate.set()
        pr.wait(60)
        pr.close()
    np.testing.assert_array_equal(pr.image, ref.rgb)


def test_a_slow_first_pass_makes_the_next_one_coarser(island, monkeypatch):
    """At 20 ms per trace call a first pass of 8×8 blocks cannot show within
    FIRST_PASS_SECONDS: the restart takes larger blocks, and still ends exact."""
    W, H = 130, 67
    cam = island.default_camera(W, H)
    TraceRecorder(monkeypatch, delay=lambda: 0.02)
    with ProgressiveRenderer(island, cam, W, H, "normals") as pr:
        assert pr.wait(60)
        assert pr.stats.passes == 4  # 8, 4, 2, 1
        pr.restart(camera=cam.replace(half_angle=0.45))
        assert pr.wait(60)
        assert pr.stats.passes >= 5  # 16 (or more), 8, 4, 2, 1
        monkeypatch.undo()
        assert_same(pr, render(island, cam.replace(half_angle=0.45), W, H, "normals"))


# ------------------------------------------------------------------ ray counts
@pytest.mark.parametrize("which", ["showcase", "knot"])
def test_every_pixel_is_traced_exactly_once(which, request, monkeypatch):
    """Through View.trace (analytic shapes) and through the mesh kernel's lattices
    (meshes only)."""
    scene = request.getfixturevalue(which)
    W, H = 203, 131  # odd, not a multiple of any tile or block
    cam = scene.camera or scene.default_camera(W, H)
    cam = cam.replace(half_angle=0.5 * cam.half_angle)  # the scene's box covers every tile
    ref = render(scene, cam, W, H, "normals")
    rec = TraceRecorder(monkeypatch)
    with ProgressiveRenderer(scene, cam, W, H, "normals") as pr:
        assert pr.wait(60)
        assert_same(pr, ref)
        x, y = rec.positions()
        assert pr.stats.rays == W * H
    assert len(x) == W * H
    # every position is a pixel centre, and every pixel centre appears once
    assert np.all(x % 1 == 0.5) and np.all(y % 1 == 0.5)
    flat = (y - 0.5).astype(int) * W + (x - 0.5).astype(int)
    np.testing.assert_array_equal(np.sort(flat), np.arange(W * H))


@pytest.mark.parametrize("which", ["island", "mesh_island"])
def test_empty_tiles_cast_no_ray(which, request, monkeypatch):
    island = request.getfixturevalue(which)
    W, H = 320, 200
    cam = Camera(island.centre + np.array([2.5, 1.0, 5.0]), (-0.1, -0.1, -1.0), (0, 1, 0), 0.5)
    ref = render(island, cam, W, H, "flat")
    rec = TraceRecorder(monkeypatch)
    with ProgressiveRenderer(island, cam, W, H, "flat") as pr:
        assert pr.wait(60)
        np.testing.assert_array_equal(pr.image, ref.rgb)
    x, y = rec.positions()
    # The tiles the projection of the scene's bounding box touches, by Camera.project.
    lo, hi = island.bounds()
    corners = np.array([[(hi if (c >> k) & 1 else lo)[k] for k in range(3)] for c in range(8)])
    px, py, pz = cam.project(corners, W, H)
    assert np.all(pz > 0)
    x0, x1, y0, y1 = px.min() - MARGIN, px.max() + MARGIN, py.min() - MARGIN, py.max() + MARGIN
    tiles = {(tx, ty) for ty in range(math.ceil(H / TILE)) for tx in range(math.ceil(W / TILE))
             if tx * TILE <= x1 and (tx + 1) * TILE >= x0 and ty * TILE <= y1 and (ty + 1) * TILE >= y0}
    all_tiles = math.ceil(H / TILE) * math.ceil(W / TILE)
    assert 0 < len(tiles) <= all_tiles // 2  # the test means something
    touched = set(zip((x // TILE).astype(int).tolist(), (y // TILE).astype(int).tolist(), strict=True))
    assert touched == tiles
    expected = sum(min(TILE, W - tx * TILE) * min(TILE, H - ty * TILE) for tx, ty in tiles)
    assert len(x) == expected
    # and every hit pixel lies in a traced tile
    hy, hx = np.nonzero(ref.ids >= 0)
    assert set(zip((hx // TILE).tolist(), (hy // TILE).tolist(), strict=True)) <= touched


def test_restarts_that_move_the_empty_tiles_stay_exact(island):
    """Empty tiles keep their miss values across restarts at one size; tiles that turn
    empty, and a mode with another miss colour, are filled again."""
    W, H = 320, 200
    base = island.centre + np.array([0.0, 0.0, 6.0])
    views = [(dx, mode, finish) for dx, mode, finish in
             [(-2.0, "shaded", True), (2.0, "shaded", False), (2.0, "flat", True), (-2.0, "flat", True),
              (-1.0, "flat", False),
              (3.0, "depth", True), (-3.0, "shaded", True), (0.0, "ids", True)]]
    with ProgressiveRenderer(island, Camera(base, (0, 0, -1), (0, 1, 0), 0.5), W, H) as pr:
        pr.wait(60)
        for dx, mode, finish in views:
            cam = Camera(base + np.array([dx, 0.0, 0.0]), (0, 0, -1), (0, 1, 0), 0.5)
            pr.restart(camera=cam, mode=mode)
            if finish:
                assert pr.wait(60)
                assert_same(pr, render(island, cam, W, H, mode))


def test_nothing_in_view_casts_no_ray(island, monkeypatch):
    cam = Camera(island.centre + np.array([0.0, 0.0, 5.0]), (0, 0, 1), (0, 1, 0), 0.5)  # looking away
    rec = TraceRecorder(monkeypatch)
    with ProgressiveRenderer(island, cam, 100, 70, "shaded") as pr:
        assert pr.wait(60)
        assert pr.stats.rays == 0
        expected = to_u8(srgb_encode(island.background))
        assert np.all(pr.image == expected)
        assert np.all(np.isinf(pr.t)) and np.all(pr.ids == -1)
    assert rec.calls == []


# ------------------------------------------------------------------ generations
def two_sphere_scene(meshes=False):
    """A green sphere (flat: (0, 255, 0)) and, far behind the eye of camera B, a red one
    (analytic spheres, or meshes: the compiled kernel's path)."""
    mats = [Material(kd=(0.0, 1.0, 0.0)), Material(kd=(1.0, 0.0, 0.0))]
    kind = sphere_mesh if meshes else Sphere
    return Scene([kind((0, 0, 0), 10.0, 0), kind((0, 0, 40), 3.0, 1)], mats)


@pytest.mark.parametrize("meshes", [False, True])
def test_restart_mid_pass_never_leaks_an_old_generation(meshes, monkeypatch):
    """Generation A (normals mode) never produces pure green; generation B (flat, the
    eye facing the green sphere from close by) is pure green in every pixel of every
    pass. After restart(B): every rectangle poll() reports is green, and a pixel that
    changed since the restart is green."""
    scene = two_sphere_scene(meshes)
    W, H = 200, 72  # two tiles in the last pass: both workers write
    cam_a = Camera((0, 0, 60), (0, 0, -1), (0, 1, 0), 0.3)
    cam_b = Camera((0, 0, -13), (0, 0, 1), (0, 1, 0), 0.3)
    green = np.array([0, 255, 0], np.uint8)
    assert np.all(render(scene, cam_b, W, H, "flat").rgb == green)
    ref_a = render(scene, cam_a, W, H, "normals").rgb
    assert not np.any(np.all(ref_a == green, axis=-1))
    rng = random.Random(4)
    TraceRecorder(monkeypatch, delay=lambda: rng.uniform(0.0, 0.002))
    with ProgressiveRenderer(scene, cam_a, W, H, "normals") as pr:
        for _ in range(40):
            pr.restart(camera=cam_a, mode="normals")
            time.sleep(rng.uniform(0.0, 0.012))
            pr.restart(camera=cam_b, mode="flat")
            snapshot = pr.image.copy()
            covered = np.zeros((H, W), bool)
            while True:
                finished = pr.done
                for x, y, w, h in pr.poll():
                    assert 0 <= x and 0 <= y and x + w <= W and y + h <= H and w > 0 and h > 0
                    covered[y:y + h, x:x + w] = True
                img = pr.image.copy()
                is_green = np.all(img == green, axis=-1)
                assert np.all(is_green[covered])
                assert np.all(is_green | (~covered & np.all(img == snapshot, axis=-1)))
                if finished:
                    break
                time.sleep(rng.uniform(0.0, 0.003))
            assert covered.all()
            assert np.all(pr.image == green)
        assert pr.stats.generation == 80


# ---------------------------------------------------------------- threads, CPU
def test_idle_workers_use_no_cpu(showcase):
    with ProgressiveRenderer(showcase, showcase.camera, 64, 48) as pr:
        assert pr.wait(60)
        workers = [t for t in threading.enumerate() if t.name.startswith("progressive-")]
        time.sleep(0.05)
        c0 = time.process_time()
        time.sleep(0.5)
        used = time.process_time() - c0
        assert workers and all(t.is_alive() for t in workers)
    # idle measures ~1e-4 s here; a worker polling its queue every 0.5 ms costs ~0.02 s
    assert used < 0.01, f"{used:.4f} s of CPU in 0.5 s of idling"


def test_close_stops_the_workers_mid_render(showcase):
    before = set(threading.enumerate())
    pr = ProgressiveRenderer(showcase, showcase.camera, 320, 240)
    mine = [t for t in threading.enumerate() if t not in before and t.name.startswith("progressive-")]
    assert len(mine) == worker_count()
    pr.close()
    assert not any(t.is_alive() for t in mine)
    pr.poll()
    with pytest.raises(RuntimeError, match="closed"):
        pr.restart()


def test_poll_covers_the_image_and_stats_add_up(island):
    W, H = 150, 97
    cam = island.default_camera(W, H)
    with ProgressiveRenderer(island, cam, W, H, "depth") as pr:
        covered = np.zeros((H, W), bool)
        while True:
            finished = pr.done
            st = pr.stats
            assert 0.0 <= st.fraction <= 1.0 and st.pass_index < st.passes
            for x, y, w, h in pr.poll():
                covered[y:y + h, x:x + w] = True
            if finished:
                break
            time.sleep(0.001)
        assert covered.all()
        st = pr.stats
        ref = render(island, cam, W, H, "depth")
        assert st.done and st.fraction == 1.0 and st.pass_index == st.passes - 1 == 3
        assert st.rays == pr.stats.rays > 0 and st.rays_per_second > 0
        assert 0 < st.first_frame_seconds <= st.finished_seconds
        assert pr.poll() == []
        assert_same(pr, ref)
        pr.restart(camera=cam.replace(half_angle=0.4))
        assert pr.stats.generation == 1
        assert pr.wait(60)
        assert_same(pr, render(island, cam.replace(half_angle=0.4), W, H, "depth"))


# -------------------------------------------------------------- anti-aliasing
@pytest.mark.parametrize("mode", ["shaded", "flat"])
def test_aa_converges_towards_a_supersampled_image(mode):
    """The reference averages an 8×8 grid of samples per pixel: the one-shot render at
    8× the size (its pixel centres are those sub-pixel positions), clamped linear
    colours averaged, then encoded as render() encodes."""
    mats = [Material(kd=(0.9, 0.9, 0.9)), Material(kd=(0.1, 0.2, 0.9)), Material(kd=(0.9, 0.3, 0.1))]
    scene = Scene([Plane((0, -1, 0), (0, 1, 0), 0), Sphere((0, 0, 0), 1.0, 1),
                   cube((0.9, -1.0, -0.8), (1.7, -0.2, 0.0), 2)], mats, background=(0.0, 0.0, 0.0))
    W, H, k = 48, 36, 8
    cam = Camera((0.3, 1.5, 4.5), (-0.05, -0.35, -1.0), (0, 1, 0), 0.45)
    exact = render(scene, cam, W, H, mode)
    fine = render(scene, cam, W * k, H * k, mode)
    mean = np.clip(fine.value.astype(np.float64), 0, 1).reshape(H, k, W, k, 3).mean(axis=(1, 3))
    ref = to_u8(srgb_encode(mean) if mode == "shaded" else mean).astype(float)
    with ProgressiveRenderer(scene, cam, W, H, mode, aa=True) as pr:
        assert pr.wait(60)
        aa = pr.image.astype(float)
        assert pr.stats.passes == 8
        np.testing.assert_array_equal(pr.ids, exact.ids)
    one = exact.rgb.astype(float)
    changed = np.any(aa != one, axis=-1)
    # Only pixels with a 4-neighbour of another colour or primitive are touched.
    diff = np.zeros((H, W), bool)
    dx = np.any(one[:, 1:] != one[:, :-1], axis=-1) | (exact.ids[:, 1:] != exact.ids[:, :-1])
    dy = np.any(one[1:] != one[:-1], axis=-1) | (exact.ids[1:] != exact.ids[:-1])
    diff[:, 1:] |= dx
    diff[:, :-1] |= dx
    diff[1:] |= dy
    diff[:-1] |= dy
    assert changed.any() and not np.any(changed & ~diff)
    err_one = np.abs(one - ref).mean()
    err_aa = np.abs(aa - ref).mean()
    assert err_aa < 0.5 * err_one, (err_aa, err_one)
    # and at the silhouettes the worst pixel is much nearer the reference
    assert np.abs(aa - ref)[changed].max() < np.abs(one - ref)[changed].max()


def test_a_failing_task_is_reported_by_wait_and_poll(island, monkeypatch):
    def trace(view, x, y=None):
        raise FloatingPointError("trace broke")

    monkeypatch.setattr(View, "trace", trace)
    monkeypatch.setattr(Tracer, "trace_lattices", trace)
    with ProgressiveRenderer(island, island.default_camera(64, 48), 64, 48) as pr:
        with pytest.raises(RuntimeError, match="trace broke"):
            pr.wait(60)
        with pytest.raises(RuntimeError, match="trace broke"):
            pr.poll()
        assert not pr.done


@pytest.mark.parametrize("mode", raycaster.MODES)
def test_mesh_lattices_are_view_trace_bit_for_bit(knot, mode):
    """The mesh kernel's lattice entry gives the samples View.trace gives for the same
    positions in the same order (strided lattices, cut packets, a second call reusing
    the thread's buffers)."""
    W, H = 130, 67
    view = View(knot, knot.default_camera(W, H), W, H, mode)
    rows = np.array([[0, 0, 8, 8, 17, 9], [3, 5, 1, 2, 13, 7], [40, 1, 2, 2, 5, 33], [129, 66, 1, 1, 1, 1]],
                    np.int64)
    for part in (lattices(rows), lattices(rows[1:3])):
        got = view.tracer.trace_lattices(part)
        want = view.trace(*lattice_positions(part))
        for name in ("t", "ids", "normals", "value", "rgb"):
            a, b = getattr(got, name), getattr(want, name)
            assert (a is None) == (b is None), name
            if a is not None:
                np.testing.assert_array_equal(a, b, err_msg=name)
