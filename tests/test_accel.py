"""Acceleration structures against brute force: identical ids and t (nearest hit) and
identical blocked flags (any-hit) on random scenes, degenerate scenes and whole renders,
each structure walked by the compiled walks of ``raycaster.kernels.walk``.

The reference answers are computed here by testing every shape on every ray with the
numpy shapes (tests/walks.py: ``brute_nearest``, ``numpy_shapes.intersect``) or by the
core's own brute force (``accel="none"``), never by the structures themselves.
"""
from __future__ import annotations

import numpy as np
import pytest
from lattice import lattice_scene_and_rays
from walks import brute_nearest, check_structures, random_rays

from raycaster import accel
from raycaster.accel import build, build_boxes, shape_boxes
from raycaster.kernels import walk as W
from raycaster.render import render
from raycaster.scene import Light, Scene
from raycaster.shapearrays import shape_table
from raycaster.shapes import Box, Cone, Cylinder, Ellipsoid, Plane, Polygon, Sphere, Transformed, Triangle
from raycaster.tools import numpy_scene as NS

STRUCTURES = ("bvh", "grid", "octree", "bsp")


def _nearest(a, table, o, d):
    """(t, shape row) of the compiled walk through structure ``a``."""
    return W.trace_nearest(a.walk_record(), table, o, d)


def _check_nearest(shapes, o, d):
    """Every structure gives the brute-force nearest hits (ids = shape indices)."""
    ref_t, ref_k = brute_nearest(shapes, np.arange(len(shapes)), o, d)
    table = shape_table(shapes)
    for kind in STRUCTURES:
        t, k = _nearest(build(shapes, kind), table, o, d)
        np.testing.assert_array_equal(k, ref_k, err_msg=f"{kind}: shape index")
        np.testing.assert_array_equal(t, ref_t, err_msg=f"{kind}: t")


def _check(shapes, o, d, ids=None, rng=None, kinds=STRUCTURES):
    """Every structure gives the brute-force nearest hits and any-hit flags (some rays
    blocked, some not)."""
    return check_structures(shapes, o, d, ids, rng, kinds, mixed=True)


# ------------------------------------------------------------ random scenes
@pytest.mark.parametrize("seed", range(4))
def test_random_spheres_match_brute_force(seed):
    rng = np.random.default_rng(seed)
    s = 150
    shapes = [Sphere(rng.uniform(-10, 10, 3), rng.uniform(0.05, 2.0)) for _ in range(s)]
    o, d = random_rays(rng, 3000, 12.0)
    ref_t, _ = _check(shapes, o, d, rng=rng)
    assert np.isfinite(ref_t).mean() > 0.3


def _mixed_shapes(rng, count):
    out = []
    for i in range(count):
        c = rng.uniform(-8, 8, 3)
        r = rng.uniform(0.2, 1.5)
        kind = i % 8
        if kind == 0:
            out.append(Sphere(c, r))
        elif kind == 1:
            out.append(Box(c - r, c + rng.uniform(0.2, 1.5, 3)))
        elif kind == 2:
            out.append(Cylinder(c, r, rng.uniform(0.5, 3)))
        elif kind == 3:
            out.append(Cone(c, r, rng.uniform(0.5, 3)))
        elif kind == 4:
            out.append(Ellipsoid(c, rng.uniform(0.2, 2.0, 3)))
        elif kind == 5:
            out.append(Triangle(c, c + rng.normal(size=3), c + rng.normal(size=3)))
        elif kind == 6:
            out.append(Polygon([c, c + [r, 0, 0], c + [r, r, 0], c + [0, r, 0]]))
        else:
            q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            m = np.eye(4)
            m[:3, :3] = q * rng.uniform(0.3, 1.5, 3)
            m[:3, 3] = c
            out.append(Transformed(Box(-np.ones(3), np.ones(3)), m))
    return out


@pytest.mark.parametrize("seed", range(3))
def test_mixed_shapes_and_planes_with_shuffled_ids(seed):
    rng = np.random.default_rng(100 + seed)
    shapes = _mixed_shapes(rng, 120)
    shapes.append(Plane((0, -9, 0), (0, 1, 0)))  # unbounded: tested on every ray
    shapes.append(Plane((0, 0, -9), (0.2, 0.1, 1)))
    ids = rng.permutation(len(shapes)) * 3 + 5  # ids need not follow the list order
    o, d = random_rays(rng, 3000, 10.0)
    _check(shapes, o, d, ids=ids, rng=rng)


def test_equal_t_goes_to_the_lower_id():
    # The same sphere three times, with ids 7, 2, 9: every hit must report id 2's shape.
    rng = np.random.default_rng(5)
    c = np.array([0.5, 0.0, 0.0])
    shapes = [Sphere(c, 2.0), Sphere(c, 2.0), Sphere(c, 2.0)]
    shapes += [Sphere(rng.uniform(-6, 6, 3), 0.5) for _ in range(60)]
    ids = np.array([7, 2, 9] + list(range(20, 80)))
    o, d = random_rays(rng, 2000, 6.0)
    ref_t, ref_k = _check(shapes, o, d, ids=ids, rng=rng)
    on_twins = np.isin(ref_k, [0, 1, 2])
    assert on_twins.sum() > 50 and np.all(ref_k[on_twins] == 1)


# ----------------------------------------------------------- degenerate cases
def test_all_shapes_in_one_cell():
    # 200 tiny spheres about one point, and a few far away to give the grid extent.
    rng = np.random.default_rng(7)
    shapes = [Sphere(rng.normal(scale=1e-3, size=3), 1e-3) for _ in range(200)]
    shapes += [Sphere((10, 10, 10), 0.5), Sphere((-10, -10, -10), 0.5)]
    o, _ = random_rays(rng, 2000, 8.0)
    aim = rng.normal(scale=1.5e-3, size=(2000, 3))
    d = aim - o
    d /= np.linalg.norm(d, axis=1)[:, None]
    ref_t, _ = _check(shapes, o, d, rng=rng)
    assert np.isfinite(ref_t).mean() > 0.3


def test_coincident_shapes_build_small_trees():
    # Shapes all alike cannot be separated: trees must stop, not recurse forever.
    shapes = [Sphere((0, 0, 0), 1.0) for _ in range(300)]
    for kind in STRUCTURES:
        a = build(shapes, kind)
        assert len(a.leaf_items) <= 9 * len(shapes), kind
    rng = np.random.default_rng(8)
    o, d = random_rays(rng, 500, 3.0)
    _check(shapes, o, d, rng=rng)


def test_one_huge_shape_among_small_ones():
    rng = np.random.default_rng(9)
    shapes = [Sphere(rng.uniform(-5, 5, 3), rng.uniform(0.1, 0.4)) for _ in range(300)]
    shapes.insert(37, Sphere((0.3, -0.2, 0.1), 50.0))
    shapes.append(Box((-40, -40, -40), (40, -30, 40)))
    o, d = random_rays(rng, 3000, 6.0)  # every origin inside the huge sphere
    ref_t, ref_k = _check(shapes, o, d, rng=rng)
    assert np.all(np.isfinite(ref_t)) and (ref_k == 37).any() and (ref_k != 37).any()


def test_rays_starting_inside_shapes():
    rng = np.random.default_rng(10)
    centres = rng.uniform(-6, 6, (200, 3))
    shapes = [Sphere(c, 0.8) for c in centres]
    # each ray starts at (or very near) a sphere's centre
    o = centres[rng.integers(0, 200, 4000)] + rng.normal(scale=0.1, size=(4000, 3))
    _, d = random_rays(rng, 4000, 1.0)
    ref_t, _ = _check(shapes, o, d, rng=rng)
    assert np.all(np.isfinite(ref_t))


def test_rays_along_cell_boundaries():
    # Spheres and boxes on a lattice whose planes are the grid's cell planes; rays run
    # along those planes (axis-aligned directions, coordinates exactly on boundaries)
    # and along the octree's and kd-tree's planes.
    shapes, o, d, rng = lattice_scene_and_rays(6000)
    ref_t, _ = _check(shapes, o, d, rng=rng)
    assert np.isfinite(ref_t).mean() > 0.3


def test_empty_and_unbounded_only():
    rng = np.random.default_rng(12)
    o, d = random_rays(rng, 200, 3.0)
    for kind in STRUCTURES:
        t, k = _nearest(build([], kind), shape_table([]), o, d)
        assert np.all(np.isinf(t)) and np.all(k == -1)
    _check_nearest([Plane((0, -1, 0), (0, 1, 0)), Plane((0, 0, 4), (0, 0, -1))], o, d)


def test_non_finite_rows_are_outside_the_structure():
    # build_boxes over arrays: a row with any inf or NaN is an unbounded shape, tested on
    # every ray outside the structure; the others are the structure's items
    rng = np.random.default_rng(23)
    shapes = [Sphere(rng.uniform(-5, 5, 3), 0.5) for _ in range(60)]
    shapes[10:10] = [Plane((0, -6, 0), (0, 1, 0))]
    shapes.append(Plane((0, 0, -7), (0, 0, 1)))
    lo, hi = shape_boxes(shapes)
    assert not np.isfinite(lo[10]).all() and not np.isfinite(hi[-1]).all()
    lo[30, 1] = np.nan  # a sphere whose box is unknown: tested on every ray too
    o, d = random_rays(rng, 2000, 6.0)
    ref_t, ref_k = brute_nearest(shapes, np.arange(len(shapes)), o, d)
    assert np.isin([10, 30, len(shapes) - 1], ref_k).all()
    table = shape_table(shapes)
    for kind in STRUCTURES:
        a = build_boxes(lo, hi, kind)
        np.testing.assert_array_equal(a.unbounded, [10, 30, len(shapes) - 1])
        assert a.count == len(shapes) and len(a.items) == len(shapes) - 3
        t, k = _nearest(a, table, o, d)
        np.testing.assert_array_equal(k, ref_k, err_msg=kind)
        np.testing.assert_array_equal(t, ref_t, err_msg=kind)
    assert build_boxes(lo, hi, "auto").kind == accel.AUTO_KIND
    assert build_boxes(lo[5:11], hi[5:11], "auto").kind == "none"  # 5 bounded rows and a plane
    assert build_boxes(lo[4:11], hi[4:11], "auto").kind == accel.AUTO_KIND  # 6 and a plane
    assert build_boxes(np.empty((0, 3)), np.empty((0, 3)), "auto").kind == "none"


def test_one_origin_for_all_rays():
    rng = np.random.default_rng(13)
    shapes = [Sphere(rng.uniform(-5, 5, 3), 0.4) for _ in range(200)]
    eye = np.array([0.0, 0.0, 12.0])
    _, d = random_rays(rng, 3000, 1.0)
    _check_nearest(shapes, eye, d)


def _leaf_boxes(a):
    """(lo, hi, shape count) of each non-empty leaf (grid cell) of structure ``a``."""
    counts = np.diff(a.leaf_start)
    if isinstance(a, accel.Grid):
        cells = np.flatnonzero(counts)
        lo = a.lo + np.stack(np.unravel_index(cells, tuple(a.res)), axis=1) * a.h
        return lo, lo + a.h, counts[cells]
    nodes = np.flatnonzero(a.node_leaf >= 0)
    return a.node_lo[nodes], a.node_hi[nodes], counts[a.node_leaf[nodes]]


def test_structures_prune():
    # Not a timing: a walk tests only the shapes of the leaves a ray reaches (below),
    # and the leaves a whole ray crosses hold far fewer shapes than brute force tests.
    rng = np.random.default_rng(14)
    shapes = [Sphere(rng.uniform(-10, 10, 3), 0.3) for _ in range(1000)]
    o, d = random_rays(rng, 2000, 10.0)
    for kind in STRUCTURES:
        lo, hi, count = _leaf_boxes(build(shapes, kind))
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / d[:, None]
            ta = (lo[None] - o[:, None]) * inv
            tb = (hi[None] - o[:, None]) * inv
        crossed = np.nanmax(np.minimum(ta, tb), axis=2).clip(0) <= np.nanmin(np.maximum(ta, tb), axis=2)
        per_ray = (crossed * count).sum(axis=1)
        assert per_ray.mean() < 20, (kind, per_ray.mean())


def test_walks_test_only_the_shapes_of_the_leaves_they_reach():
    # Each structure built from the true boxes but one shape's moved 1,000 units down x:
    # rays running up x through the shape's true place never meet it (it sits in leaves
    # they never reach), while every other shape is found as before.
    rng = np.random.default_rng(22)
    shapes = [Sphere(rng.uniform(-6, 6, 3), rng.uniform(0.3, 0.8)) for _ in range(200)]
    o, d = random_rays(rng, 3000, 8.0)
    d[:, 0] = np.abs(d[:, 0])
    table = shape_table(shapes)
    ref_t, ref_k = brute_nearest(shapes, np.arange(200), o, d)
    moved = int(np.bincount(ref_k[ref_k >= 0]).argmax())
    lo, hi = shape_boxes(shapes)
    lo[moved, 0] -= 1000.0
    hi[moved, 0] -= 1000.0
    others = ref_k != moved
    assert (~others).sum() > 10
    for kind in STRUCTURES:
        t, k = _nearest(build_boxes(lo, hi, kind), table, o, d)
        assert not np.any(k == moved), kind
        np.testing.assert_array_equal(k[others], ref_k[others], err_msg=kind)
        np.testing.assert_array_equal(t[others], ref_t[others], err_msg=kind)


def test_choices_and_errors():
    assert accel.CHOICES == ("auto", "none", "bvh", "grid", "octree", "bsp")
    assert accel.resolve_kind("auto", 3) == "none"
    assert accel.resolve_kind("auto", 5000) == accel.AUTO_KIND
    # the measured crossover: 6 bounded shapes and more go through the BVH
    assert accel.resolve_kind("auto", 5) == "none" and accel.resolve_kind("auto", 6) == "bvh"
    with pytest.raises(ValueError, match="kdtree"):
        build([Sphere((0, 0, 0), 1)], "kdtree")
    with pytest.raises(ValueError, match="ids"):
        build([Sphere((0, 0, 0), 1)], "bvh", ids=[1, 2])
    with pytest.raises(ValueError, match=r"lo \(S, 3\) and hi \(S, 3\)"):
        build_boxes(np.zeros((4, 3)), np.ones((4, 2)))
    with pytest.raises(ValueError, match="octtree"):
        build_boxes(np.zeros((4, 3)), np.ones((4, 3)), "octtree")


# ------------------------------------------------------------------- scenes
def _thousand_spheres() -> Scene:
    rng = np.random.default_rng(2026)
    prims = [Sphere(rng.uniform(-10, 10, 3), rng.uniform(0.2, 0.6), material=int(rng.integers(0, 2)))
             for _ in range(1000)]
    prims.append(Plane((0, -11, 0), (0, 1, 0)))
    from raycaster.scene import Material

    mats = [Material(kd=(0.8, 0.3, 0.2), ks=(0.3, 0.3, 0.3), n=20), Material(kd=(0.2, 0.5, 0.8))]
    lights = [Light("point", (0.7, 0.7, 0.7), position=(4, 30, 12)),
              Light("directional", (0.5, 0.5, 0.5), direction=(-1, -2, -0.5))]
    return Scene(prims, mats, lights)


def test_scene_queries_match_core_loops():
    scene = _thousand_spheres()
    rng = np.random.default_rng(15)
    o, d = random_rays(rng, 3000, 10.0)
    ref = NS.intersect(scene, o, d, accel="none")
    tmax = rng.uniform(0, 30, 3000)
    ref_b = NS.occluded(scene, o, d, tmax, ref.prim, accel="none")
    for kind in accel.CHOICES:
        h = NS.intersect(scene, o, d, accel=kind)
        np.testing.assert_array_equal(h.prim, ref.prim)
        np.testing.assert_array_equal(h.t, ref.t)
        np.testing.assert_array_equal(NS.occluded(scene, o, d, tmax, ref.prim, accel=kind), ref_b)


def test_thousand_spheres_render_identically_with_every_choice():
    scene = _thousand_spheres()
    W, H = 320, 240
    cam = scene.default_camera(W, H)
    ref = render(scene, cam, W, H, "shaded", accel="none")
    unshadowed = render(scene, cam, W, H, "shaded", shadows=False, accel="none")
    # shadows are really cast, so the comparison below says something
    assert np.mean(np.any(ref.rgb != unshadowed.rgb, axis=2)) > 0.05
    ref_depth = render(scene, cam, W, H, "depth", accel="none")
    ref_ids = render(scene, cam, W, H, "ids", accel="none")
    for kind in accel.CHOICES[2:] + ("auto",):
        r = render(scene, cam, W, H, "shaded", accel=kind)
        np.testing.assert_array_equal(r.rgb, ref.rgb, err_msg=kind)
        np.testing.assert_array_equal(r.value, ref.value, err_msg=kind)
        np.testing.assert_array_equal(r.ids, ref.ids, err_msg=kind)
        np.testing.assert_array_equal(r.t, ref.t, err_msg=kind)
        rd = render(scene, cam, W, H, "depth", accel=kind)
        np.testing.assert_array_equal(rd.rgb, ref_depth.rgb, err_msg=kind)
        np.testing.assert_array_equal(rd.t, ref_depth.t, err_msg=kind)
        ri = render(scene, cam, W, H, "ids", accel=kind)
        np.testing.assert_array_equal(ri.ids, ref_ids.ids, err_msg=kind)
        np.testing.assert_array_equal(ri.rgb, ref_ids.rgb, err_msg=kind)


def test_primary_rays_through_a_structure_render_identically():
    # Primary rays go through the structure on a scene of a few hundred shapes too.
    rng = np.random.default_rng(16)
    prims = [Sphere(rng.uniform(-6, 6, 3), rng.uniform(0.2, 0.8)) for _ in range(300)]
    prims += [Box((-2, -2, -2), (-1, 1, 0)), Plane((0, -7, 0), (0, 1, 0))]
    scene = Scene(prims)
    cam = scene.default_camera(160, 120)
    ref = render(scene, cam, 160, 120, "shaded", accel="none")
    for kind in STRUCTURES:
        r = render(scene, cam, 160, 120, "shaded", accel=kind)
        np.testing.assert_array_equal(r.ids, ref.ids, err_msg=kind)
        np.testing.assert_array_equal(r.t, ref.t, err_msg=kind)
        np.testing.assert_array_equal(r.rgb, ref.rgb, err_msg=kind)


def test_sparse_samples_and_picks_match_brute_force():
    # Scattered samples and single rays (picking) go through the structure.
    from raycaster.render import View

    scene = _thousand_spheres()
    W, H = 640, 480
    cam = scene.default_camera(W, H)
    rng = np.random.default_rng(17)
    x = rng.uniform(0, W, 300)
    y = rng.uniform(0, H, 300)
    d = cam.directions(W, H, x, y)
    ref = NS.intersect(scene, cam.eye - scene.centre, d, accel="none")
    assert (ref.prim >= 0).mean() > 0.3
    for kind in ("auto",) + STRUCTURES:
        view = View(scene, cam, W, H, "ids", accel=kind)
        s = view.trace(x, y)
        np.testing.assert_array_equal(s.ids, ref.prim, err_msg=kind)
        np.testing.assert_array_equal(s.t, ref.t, err_msg=kind)
        for i in range(0, 300, 60):
            one = view.trace(x[i:i + 1], y[i:i + 1])
            assert one.ids[0] == ref.prim[i] and one.t[0] == ref.t[i]


def test_cli_and_progressive_renderer_take_the_choice(tmp_path):
    from raycaster import cli
    from raycaster.progressive import ProgressiveRenderer

    out = {}
    for kind in ("none", "bvh", "grid"):
        path = tmp_path / f"{kind}.npy"
        assert cli.main(["render", "-o", str(path), "--width", "64", "--height", "48", "--mode", "shaded",
                         "--accel", kind]) == 0
        out[kind] = np.load(path)
    np.testing.assert_array_equal(out["bvh"], out["none"])
    np.testing.assert_array_equal(out["grid"], out["none"])
    with pytest.raises(SystemExit):
        cli.main(["render", "-o", str(tmp_path / "x.png"), "--accel", "kdtree"])

    rng = np.random.default_rng(18)
    scene = Scene([Sphere(rng.uniform(-5, 5, 3), 0.6) for _ in range(120)])
    cam = scene.default_camera(64, 48)
    ref = render(scene, cam, 64, 48, accel="none")
    with ProgressiveRenderer(scene, cam, 64, 48, accel="octree") as pr:
        assert pr.wait(60)
        np.testing.assert_array_equal(pr.image, ref.rgb)
        pr.restart(accel="bsp")
        assert pr.wait(60)
        np.testing.assert_array_equal(pr.ids, ref.ids)
        np.testing.assert_array_equal(pr.t, ref.t)


def test_empty_kd_leaves_and_far_shadow_rays():
    # Two separated clusters: kd splits leave empty halves; shadow rays cross them.
    rng = np.random.default_rng(19)
    shapes = [Sphere(rng.normal(scale=0.5, size=3) + c, 0.1) for c in ((-20, 0, 0), (20, 0, 0)) for _ in range(150)]
    o = rng.uniform(-25, 25, (3000, 3))
    target = np.where(rng.random((3000, 1)) < 0.5, -20.0, 20.0) * np.array([1.0, 0, 0]) + rng.normal(
        scale=0.5, size=(3000, 3))
    d = target - o
    d /= np.linalg.norm(d, axis=1)[:, None]
    _check(shapes, o, d, rng=rng)

def test_rays_go_through_the_chosen_structure(monkeypatch):
    # Every walk a render makes (primary and shadow rays) is through the structure asked for.
    rng = np.random.default_rng(21)
    shapes = [Sphere(rng.uniform(-3, 3, 3), 0.3) for _ in range(40)] + [Plane((0, -4, 0), (0, 1, 0))]
    scene = Scene(shapes, lights=[Light("directional", (1, 1, 1), direction=(-1, -2, -1))])
    asked = []
    real = scene.compiled_walk

    def spy(kind="auto"):
        asked.append(kind)
        return real(kind)

    monkeypatch.setattr(scene, "compiled_walk", spy)
    for kind in STRUCTURES:
        asked.clear()
        render(scene, scene.default_camera(48, 36), 48, 36, "shaded", accel=kind)
        assert asked and set(asked) == {kind}, (kind, set(asked))


def test_small_structures_are_built_by_the_same_code_interpreted():
    """Below kernels.jit.SMALL items the builders run as plain Python (no compile for a
    small scene): the same arrays as the compiled builders give."""
    from raycaster.accel import base, bvh, tree
    from raycaster.kernels.jit import SMALL, interpreted

    rng = np.random.default_rng(5)
    lo = rng.uniform(-5, 5, (SMALL - 1, 3))
    hi = lo + rng.uniform(0.01, 2.0, lo.shape)
    assert interpreted(bvh._bvh_build, len(lo)) is bvh._bvh_build.py_func
    assert interpreted(bvh._bvh_build, SMALL) is bvh._bvh_build
    for fn, args in ((bvh._bvh_build, (lo, hi, 4, 4.0, 32)), (base._bounded_and_scale, (lo, hi)),
                     (base._padded, (lo, hi, np.arange(len(lo))[::2].copy(), 1e-9))):
        a, b = fn.py_func(*args), fn(*args)
        a, b = (a, b) if isinstance(a, tuple) else ((a,), (b,))
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y, err_msg=fn.__name__)
    nlo, nhi, child, leaf_a, leaf_b, order = bvh._bvh_build(lo, hi, 4, 4.0, 32)
    assert len(nlo) > 3  # a real tree, not one leaf
    items = np.arange(len(lo))
    args = (leaf_a, leaf_b, order, items)
    for x, y in zip(tree.csr_leaves.py_func(*args), tree.csr_leaves(*args), strict=True):
        np.testing.assert_array_equal(x, y)
    assert tree._depth.py_func(child) == tree._depth(child) > 1
