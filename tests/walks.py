"""Brute force over the numpy shapes (``raycaster.tools.numpy_shapes.intersect`` of every
shape on every ray, never the kernels or the structures) and the check that every
structure's compiled walk gives its answers: shared by the tests of the structures
(test_accel.py) and of the walks (test_kernel_walk.py)."""
import numpy as np

from raycaster.accel import build
from raycaster.kernels import walk as W
from raycaster.shapearrays import shape_table
from raycaster.tools.numpy_shapes import intersect

#: every choice of structure, brute force's own walk (``none``) included
STRUCTURES = ("none", "bvh", "grid", "octree", "bsp")


def brute_nearest(shapes, ids, o, d):
    """Every shape on every ray: (the smallest t, the row of the lowest id at that t),
    (inf, −1) at a miss."""
    n = len(d)
    if not shapes:
        return np.full(n, np.inf), np.full(n, -1)
    T = np.array([intersect(s, o, d) for s in shapes])  # (S, N)
    T = np.where(np.isnan(T), np.inf, T)
    ids = np.asarray(ids)
    best = T.min(axis=0)
    cand = np.where((T == best[None]) & np.isfinite(best)[None], ids[:, None], np.iinfo(np.int64).max)
    return best, np.where(np.isfinite(best), np.argmin(cand, axis=0), -1)


def brute_occluded(shapes, ids, o, d, tmax, from_prim):
    """Whether some shape lies at t < tmax on each ray, a convex shape whose id is the
    ray's ``from_prim`` passed by."""
    blocked = np.zeros(len(d), dtype=bool)
    for s, pid in zip(shapes, ids, strict=True):
        hit = intersect(s, o, d) < tmax
        if s.convex:
            hit &= from_prim != pid
        blocked |= hit
    return blocked


def random_rays(rng, n, spread, origin_spread=None):
    """n rays: origins uniform in a cube of half-side ``origin_spread`` (``spread``), unit
    directions uniform on the sphere."""
    o = rng.uniform(-1, 1, (n, 3)) * (spread if origin_spread is None else origin_spread)
    d = rng.normal(size=(n, 3))
    return o, d / np.linalg.norm(d, axis=1)[:, None]


def check_structures(shapes, o, d, ids=None, rng=None, kinds=STRUCTURES, mixed=False):
    """Every structure's compiled walk gives brute force's nearest hits (t and shape)
    and any-hit flags, with tmax around the hits (some short of them, some beyond) and
    from_prim mixed; ``mixed``: the rays' flags must be neither all blocked nor none.
    Returns brute force's (t, shape row)."""
    ids = np.arange(len(shapes)) if ids is None else np.asarray(ids)
    rng = np.random.default_rng(0) if rng is None else rng
    ref_t, ref_k = brute_nearest(shapes, ids, o, d)
    finite = ref_t[np.isfinite(ref_t)]
    scale = float(finite.max()) if len(finite) else 1.0
    tmax = np.where(rng.random(len(d)) < 0.5, ref_t * rng.uniform(0.5, 1.5, len(d)), rng.uniform(0, 2 * scale, len(d)))
    tmax = np.where(np.isfinite(tmax), tmax, np.inf)
    from_prim = np.where(rng.random(len(d)) < 0.5, ids[np.maximum(ref_k, 0)], -1)
    ref_b = brute_occluded(shapes, ids, o, d, tmax, from_prim)
    if mixed:
        assert ref_b.any() and not ref_b.all()
    table = shape_table(shapes, ids)
    ref_id = np.where(ref_k >= 0, ids[np.maximum(ref_k, 0)], -1)
    for kind in kinds:
        s = build(shapes, kind, ids).walk_record()
        t, k = W.trace_nearest(s, table, o, d)
        np.testing.assert_array_equal(k, ref_k, err_msg=f"{kind}: shape")
        np.testing.assert_array_equal(t, ref_t, err_msg=f"{kind}: t")
        b = W.trace_occluded(s, table, o, d, tmax, from_prim)
        np.testing.assert_array_equal(b, ref_b, err_msg=f"{kind}: occluded")
        # the rows in the walk's order (as Scene.compiled_walk gives them): the same t, ids, flags
        s2, table2 = W.in_leaf_order(s, table)
        t, k = W.trace_nearest(s2, table2, o, d)
        np.testing.assert_array_equal(np.where(k >= 0, table2.ids[np.maximum(k, 0)], -1), ref_id,
                                      err_msg=f"{kind} in leaf order: id")
        np.testing.assert_array_equal(t, ref_t, err_msg=f"{kind} in leaf order: t")
        b = W.trace_occluded(s2, table2, o, d, tmax, from_prim)
        np.testing.assert_array_equal(b, ref_b, err_msg=f"{kind} in leaf order: occluded")
    return ref_t, ref_k
