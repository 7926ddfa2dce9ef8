"""The compiled per-ray walks (raycaster.kernels.walk) against brute force: identical t,
shapes and blocked flags on random scenes, lattice scenes with rays along cell and split
planes, origins inside shapes, ties, and through ``Scene``'s own structures.

The brute-force answers are computed here from the numpy shapes (``numpy_shapes.intersect``),
never from the kernels."""
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from lattice import lattice_scene_and_rays
from numba import njit
from walks import STRUCTURES, brute_nearest, brute_occluded, check_structures, random_rays

from raycaster.accel import build
from raycaster.kernels import shapes as K
from raycaster.kernels import walk as W
from raycaster.scene import Scene
from raycaster.shapearrays import shape_table
from raycaster.shapes import Box, Cone, Cylinder, Ellipsoid, Plane, Polygon, Sphere, Transformed, Triangle
from raycaster.tools import numpy_scene as NS


@pytest.mark.parametrize("seed", [0, 1])
def test_random_spheres(seed):
    rng = np.random.default_rng(seed)
    shapes = [Sphere(rng.uniform(-10, 10, 3), rng.uniform(0.1, 1.5)) for _ in range(400)]
    o, d = random_rays(rng, 3000, 12.0)
    ref_t, _ = check_structures(shapes, o, d, rng=rng)
    assert 0.2 < np.isfinite(ref_t).mean() < 1


def test_mixed_shapes_planes_and_shuffled_ids():
    rng = np.random.default_rng(3)
    shapes = []
    for c in rng.uniform(-6, 6, (160, 3)):
        r = rng.uniform(0.2, 1.0)
        shapes.append([Sphere(c, r), Box(c - r, c + 0.7 * r), Cylinder(c, r, 2 * r), Cone(c, r, 1.5 * r),
                       Ellipsoid(c, (r, 0.5 * r, 0.8 * r)),
                       Triangle(c, c + (r, 0, 0), c + (0, r, r)),
                       Polygon([c + (0, 0, 0), c + (r, 0, 0), c + (0.3 * r, 0.3 * r, 0), c + (0, r, 0)]),
                       Transformed(Sphere((0, 0, 0), r), [[1.5, 0.2, 0, c[0]], [0, 1, 0, c[1]], [0, 0.3, 0.5, c[2]],
                                                          [0, 0, 0, 1]])][len(shapes) % 8])
    shapes += [Plane((0, -7, 0), (0, 1, 0)), Plane((0, 0, 9), (0.1, 0, -1))]
    ids = rng.permutation(len(shapes))
    o, d = random_rays(rng, 3000, 8.0)
    check_structures(shapes, o, d, ids=ids, rng=rng)


def test_equal_t_goes_to_the_lower_id():
    # coincident spheres and boxes: every hit is a tie, the lower id wins
    shapes = [Sphere((x, 0, 0), 0.4) for x in range(-5, 6)] * 3 + [Box((x - .3, 1, -.3), (x + .3, 1.6, .3))
                                                                    for x in range(-5, 6)] * 2
    ids = np.random.default_rng(4).permutation(len(shapes))
    rng = np.random.default_rng(5)
    o = np.column_stack([rng.uniform(-6, 6, 2000), rng.uniform(-1, 2, 2000), np.full(2000, 5.0)])
    d = np.tile([0.0, 0.0, -1.0], (2000, 1)) + rng.normal(scale=0.05, size=(2000, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    ref_t, ref_k = check_structures(shapes, o, d, ids=ids, rng=rng)
    assert np.isfinite(ref_t).mean() > 0.2
    assert len(set(ref_k[ref_k >= 0] % 11)) == 11  # every coincident stack was hit (and tied)


def test_rays_starting_inside_shapes():
    rng = np.random.default_rng(6)
    centres = rng.uniform(-5, 5, (200, 3))
    shapes = [Sphere(c, rng.uniform(0.3, 1.0)) for c in centres[:100]] + [Box(c - 0.5, c + 0.5) for c in centres[100:]]
    o = centres[rng.integers(0, 200, 3000)] + rng.normal(scale=0.1, size=(3000, 3))
    _, d = random_rays(rng, 3000, 1.0)
    ref_t, _ = check_structures(shapes, o, d, rng=rng)
    assert np.all(np.isfinite(ref_t))


def test_rays_along_cell_and_split_planes():
    # diagonals with −0.0 components too
    shapes, o, d, rng = lattice_scene_and_rays(5000, (-1.0, -0.0, 0.0, 1.0))
    ref_t, _ = check_structures(shapes, o, d, rng=rng)
    assert np.isfinite(ref_t).mean() > 0.3


_coord = st.integers(-4, 4).map(lambda v: v * 0.5)
_shape = st.one_of(
    st.builds(lambda c, r: Sphere(c, r), st.tuples(_coord, _coord, _coord), st.sampled_from([0.25, 0.5, 1.0])),
    st.builds(lambda c, e: Box(c, (c[0] + e, c[1] + e, c[2] + 0.5)), st.tuples(_coord, _coord, _coord),
              st.sampled_from([0.5, 1.0, 3.0])),
)
_ray = st.tuples(st.tuples(_coord, _coord, _coord), st.tuples(*[st.sampled_from([-1.0, -0.5, 0.0, 0.5, 1.0])] * 3))


@given(st.lists(_shape, min_size=1, max_size=40), st.lists(_ray, min_size=1, max_size=40))
def test_lattice_scenes_property(shapes, rays):
    o = np.array([r[0] for r in rays])
    d = np.array([r[1] for r in rays])
    d[np.all(d == 0, axis=1), 2] = 1.0
    d /= np.linalg.norm(d, axis=1)[:, None]
    ids = np.arange(len(shapes))
    ref_t, ref_k = brute_nearest(shapes, ids, o, d)
    tmax = np.where(np.isfinite(ref_t), ref_t, 5.0) * 0.75 + 0.1
    ref_b = brute_occluded(shapes, ids, o, d, tmax, np.full(len(d), -1))
    table = shape_table(shapes)
    for kind in STRUCTURES:
        s = build(shapes, kind).walk_record()
        t, k = W.trace_nearest(s, table, o, d)
        np.testing.assert_array_equal(k, ref_k, err_msg=kind)
        np.testing.assert_array_equal(t, ref_t, err_msg=kind)
        np.testing.assert_array_equal(W.trace_occluded(s, table, o, d, tmax), ref_b, err_msg=kind)


def test_tmax_bounds_the_nearest_hit():
    rng = np.random.default_rng(7)
    shapes = [Sphere(rng.uniform(-5, 5, 3), 0.5) for _ in range(150)] + [Plane((0, -6, 0), (0, 1, 0))]
    o, d = random_rays(rng, 2000, 6.0)
    ref_t, ref_k = brute_nearest(shapes, np.arange(len(shapes)), o, d)
    table = shape_table(shapes)
    for kind in STRUCTURES:
        s = build(shapes, kind).walk_record()
        t, k = W.trace_nearest(s, table, o, d, np.where(np.isfinite(ref_t), ref_t, 1.0))  # inclusive
        np.testing.assert_array_equal(t[np.isfinite(ref_t)], ref_t[np.isfinite(ref_t)], err_msg=kind)
        t, k = W.trace_nearest(s, table, o, d, np.nextafter(ref_t, 0))  # just short of every hit
        assert np.all(np.isinf(t)) and np.all(k == -1), kind


def test_empty_unbounded_only_and_no_structure():
    rng = np.random.default_rng(12)
    o, d = random_rays(rng, 300, 3.0)
    empty = shape_table([])
    for kind in STRUCTURES:
        t, k = W.trace_nearest(build([], kind).walk_record(), empty, o, d)
        assert np.all(np.isinf(t)) and np.all(k == -1)
    check_structures([Plane((0, -1, 0), (0, 1, 0)), Plane((0, 0, 4), (0, 0, -1))], o, d, rng=rng)
    shapes = [Sphere(rng.uniform(-2, 2, 3), 0.5) for _ in range(20)]
    ref_t, ref_k = brute_nearest(shapes, np.arange(20), o, d)
    t, k = W.trace_nearest(W.brute_force(20), shape_table(shapes), o, d)
    np.testing.assert_array_equal(t, ref_t)
    np.testing.assert_array_equal(k, ref_k)


def test_one_origin_for_all_rays():
    rng = np.random.default_rng(13)
    shapes = [Sphere(rng.uniform(-5, 5, 3), 0.4) for _ in range(200)]
    _, d = random_rays(rng, 3000, 1.0)
    eye = np.array([0.0, 0.0, 12.0])
    ref_t, ref_k = brute_nearest(shapes, np.arange(200), eye, d)
    table = shape_table(shapes)
    for kind in STRUCTURES:
        t, k = W.trace_nearest(build(shapes, kind).walk_record(), table, eye, d)
        np.testing.assert_array_equal(k, ref_k, err_msg=kind)
        np.testing.assert_array_equal(t, ref_t, err_msg=kind)


def test_through_the_scenes_structures():
    # Scene.accelerator's structure over Scene.shapes, with the scene's ids (a mesh
    # among the primitives takes an id): the walk's hits are numpy_scene.intersect's
    from raycaster.meshes import Mesh

    rng = np.random.default_rng(14)
    prims = [Sphere(rng.uniform(-4, 4, 3), 0.6) for _ in range(60)]
    prims.insert(7, Mesh(np.array([[0, 0, 9.0], [1, 0, 9], [0, 1, 9]]), np.array([[0, 1, 2]])))
    prims.append(Plane((0, -5, 0), (0, 1, 0)))
    scene = Scene(prims)
    table = scene.table
    o, d = random_rays(rng, 2000, 5.0)
    for kind in ("bvh", "grid", "octree", "bsp", "none"):
        a = scene.accelerator(kind)
        s = W.brute_force(len(scene.shapes)) if a is None else a.walk_record()
        t, k = W.trace_nearest(s, table, o, d)
        hits = NS.intersect(scene, o, d, accel=kind)
        shape_hit = (hits.prim >= 0) & (hits.face < 0)
        np.testing.assert_array_equal(t[shape_hit], hits.t[shape_hit], err_msg=kind)
        np.testing.assert_array_equal(table.ids[k[shape_hit]], hits.prim[shape_hit], err_msg=kind)


@njit(nogil=True)
def _pixels(s, table, eye, d, light, ws):
    """A tile kernel's use: per ray the nearest hit, then a shadow ray from it."""
    lit = np.zeros(d.shape[0], np.bool_)
    for i in range(d.shape[0]):
        o = (eye[0], eye[1], eye[2])
        di = (d[i, 0], d[i, 1], d[i, 2])
        t, k = W.nearest(s, table, o, di, np.inf, ws)
        if k < 0:
            continue
        p = (o[0] + t * di[0], o[1] + t * di[1], o[2] + t * di[2])
        n = K.normal(table, k, p)
        v = (light[0] - p[0], light[1] - p[1], light[2] - p[2])
        dist = np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        L = (v[0] / dist, v[1] / dist, v[2] / dist)
        if n[0] * L[0] + n[1] * L[1] + n[2] * L[2] <= 0:
            continue
        off = 1e-9
        so = (p[0] + off * n[0], p[1] + off * n[1], p[2] + off * n[2])
        lit[i] = not W.occluded(s, table, so, L, dist, table.ids[k], ws)
    return lit


def test_a_compiled_caller_walks_with_the_records_as_arguments():
    rng = np.random.default_rng(15)
    shapes = [Sphere(rng.uniform(-4, 4, 3), 0.5) for _ in range(80)]
    table = shape_table(shapes)
    eye = np.array([0.0, 0.0, 10.0])
    light = np.array([3.0, 8.0, 6.0])
    _, d = random_rays(rng, 1500, 1.0)
    d[:, 2] = -np.abs(d[:, 2])
    results = []
    for kind in STRUCTURES:
        s = build(shapes, kind).walk_record()
        results.append(_pixels(s, table, eye, d, light, W.workspace(s)))
    for r in results[1:]:
        np.testing.assert_array_equal(r, results[0])
    assert 0 < results[0].sum() < len(d)


# ------------------------------------------------ the packed rows of a tree of boxes
@njit(error_model="numpy")
def _both_entries(lo, hi, f, o, d, out):
    """Per ray and box: box_entry on (lo, hi) and _child_entry on the packed row."""
    for i in range(d.shape[0]):
        oi = (o[i, 0], o[i, 1], o[i, 2])
        inv = (1.0 / d[i, 0], 1.0 / d[i, 1], 1.0 / d[i, 2])
        near = (0 if inv[0] >= 0 else 3, 0 if inv[1] >= 0 else 3, 0 if inv[2] >= 0 else 3)
        for j in range(lo.shape[0]):
            out[i, j, 0], out[i, j, 1] = W.box_entry(lo, hi, j, oi, inv)
            out[i, j, 2], out[i, j, 3] = W._child_entry(f, j, 0, near, oi, inv)


def test_packed_slab_test_is_box_entry_bit_for_bit():
    """The sign-selected slab test on the packed boxes (lo <= hi, NaN axes opened) gives
    box_entry's entry and exit t on the boxes as built, swapped axes, flat boxes, NaN and
    infinite sides included, for rays parallel to axes starting on the boxes' planes."""
    rng = np.random.default_rng(3)
    planes = np.array([-1.0, 0.0, 0.5, 2.0])
    lo = rng.choice(planes, (40, 3))
    hi = rng.choice(planes, (40, 3))  # some axes inverted, some flat
    lo[0, 1], hi[1, 2], lo[2, 0], hi[3, 0] = np.nan, np.nan, -np.inf, np.inf
    f = np.zeros((40, 6))
    nan = np.isnan(lo) | np.isnan(hi)
    f[:, :3] = np.where(nan, -np.inf, np.minimum(lo, hi))
    f[:, 3:] = np.where(nan, np.inf, np.maximum(lo, hi))
    o = rng.choice(planes, (600, 3))
    o[::3] += rng.uniform(-1, 1, (200, 3))
    d = rng.normal(size=(600, 3))
    d[rng.random((600, 3)) < 0.4] = 0.0
    d[np.all(d == 0, axis=1), 0] = -1.0
    d[::5] = np.where(d[::5] == 0, -0.0, d[::5])  # negative zeros: inv −inf
    d /= np.linalg.norm(d, axis=1)[:, None]
    out = np.empty((600, 40, 4))
    _both_entries(lo, hi, f, o, d, out)
    hit_old = out[..., 0] <= out[..., 1]
    hit_new = out[..., 2] <= out[..., 3]
    np.testing.assert_array_equal(hit_new, hit_old)
    np.testing.assert_array_equal(out[..., 2][hit_old], out[..., 0][hit_old])
    np.testing.assert_array_equal(out[..., 3][hit_old], out[..., 1][hit_old])


@pytest.mark.parametrize("kind", ["bvh", "octree"])
def test_packed_tree_rows_are_the_trees_nodes(kind):
    """Walked from row 0, the packed rows reach every leaf of the tree once, each child's
    box the box (lo <= hi) of a node of the tree with the same leaves below it; an empty
    child NULL with an inverted box. The BVH's rows are four-wide (two levels a row), the
    octree's its own eight."""
    rng = np.random.default_rng(4)
    shapes = [Sphere(rng.uniform(-5, 5, 3), 0.4) for _ in range(300)]
    a = build(shapes, kind)
    s = a.walk_record()
    f, refs = s.tree_f, s.tree_i
    assert f.ctypes.data % 128 == 0 and np.shares_memory(f, refs)
    arity = {"bvh": 4, "octree": 8}[kind]
    assert s.tree_arity == arity and f.shape[1] == -(-7 * arity // 8) * 8 and len(f) < len(a.node_lo)

    def leaves(n):  # the tree's leaves below node n
        if a.node_leaf[n] >= 0:
            return frozenset([int(a.node_leaf[n])])
        return frozenset().union(*[leaves(c) for c in a.children[n] if c >= 0])

    box_of = {}
    for n in range(len(a.node_lo)):
        box_of.setdefault(leaves(n), []).append(np.concatenate([np.minimum(a.node_lo[n], a.node_hi[n]),
                                                                np.maximum(a.node_lo[n], a.node_hi[n])]))
    seen = []

    def below(ref):  # the leaves below a packed reference, checking the rows on the way
        if ref < 0:
            seen.append(-1 - int(ref))
            return frozenset([-1 - int(ref)])
        found = frozenset()
        for c in range(arity):
            box, cref = f[ref, 6 * c:6 * c + 6], refs[ref, 6 * arity + c]
            if cref == W.NULL:
                np.testing.assert_array_equal(box, [np.inf] * 3 + [-np.inf] * 3)
                continue
            got = below(cref)
            assert any(np.array_equal(box, b) for b in box_of[got])
            found |= got
        return found

    assert sorted(below(0)) == sorted(seen) == list(range(len(a.leaf_start) - 1))
    assert len(W.workspace(s)[0]) >= (a.depth + 1) * (arity - 1) + 2
