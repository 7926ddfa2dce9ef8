"""Acceleration structures over the analytic shapes: BVH (SAH), uniform grid, octree and
BSP (an axis-aligned kd-tree), all behind one interface.

``build(shapes, kind, ids)`` returns an :class:`Accel`; ``nearest(o, d)`` gives the
nearest hit of each ray and ``occluded(o, d, tmax, from_prim)`` the any-hit test of
shadow rays. Rays are in the scene's centred coordinates: ``o`` (3,) or (N, 3),
``d`` (N, 3) unit, float64.

A structure only decides *which* shapes are tested on which rays, never the answer:
every t comes from ``Shape.intersect`` on the same rays, and at equal t the lower
primitive id wins, so the result is exactly that of testing every shape
(``Scene.intersect`` / ``Scene.occluded``). Shapes with unbounded ``bounds()``
(planes) stay out of the structure and are tested on every ray.

Queries run in rounds over the arrays of active rays. In a round a compiled kernel
moves each active ray front to back through the structure (ordered stack traversal
of the trees, 3D-DDA through the grid) until it has reached ``quota`` leaves or is
done; the (ray, leaf) pairs are expanded to (ray, shape) pairs (de-duplicated where a
shape sits in several leaves) and tested grouped by shape: one ``Shape.intersect``
call per shape and round, over all its rays. The quota grows 4, 16, 64, ... so that
a ray whose hit is in its first leaves stops early while rounds (and Python-level
calls) stay few. A ray stops once the next leaf begins beyond its best t (nearest)
or once it is blocked (any-hit). Pruning is conservative: item boxes are padded and
comparisons have a relative slack, so rounding can only add tests, never drop one.

Why numba (already a dependency): the first version walked the same rounds as numpy
wavefronts, one numpy step per node level over all active rays (commit b7ee702).
Measured on the shared 2-core machine (under load, cProfile): 50,000 rays on 1,000
spheres with the BVH spent 0.53 s of 0.80 s in those steps, 0.087 s compiled; at
100,000 spheres 20,000 rays took 2.9 s (numpy) against 1.15 s, and the per-node
Python SAH builds took 16 s (BVH) and 19 s (kd-tree) against 0.75 s and 0.8 s. The
price is compiling the kernels once (about 5–8 s each for the builders on a loaded
machine; ``cache=True`` keeps them on disk, 0.5 s to load). What remains is mostly
the per-shape cost of ``Shape.intersect`` calls.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .kernels.jit import jit
from .shapes import Shape

#: the structures, in the order the CLI and the panel list them
KINDS = ("none", "bvh", "grid", "octree", "bsp")
CHOICES = ("auto",) + KINDS
#: ``auto`` tests every shape below this many bounded shapes, where a structure only adds
#: bookkeeping. Measured with shadows from two lights at 320×240 (best of 3, one run):
#: k spheres + a plane, none/bvh seconds: 2: 0.060/0.069, 4: 0.066/0.073, 8: 0.087/0.069,
#: 16: 0.155/0.070; the 12-shape showcase at 640×480: 0.81/0.47.
AUTO_MIN_SHAPES = 6
#: ``auto``'s structure above it (the fastest on the bench's scenes)
AUTO_KIND = "bvh"
_REL_SLACK = 1e-9  # relative slack on pruning comparisons and padding of item boxes


def check_kind(kind: str) -> str:
    """``kind`` if it names a choice (``auto``, ``none``, ``bvh``, ``grid``, ``octree``,
    ``bsp``), else a ValueError naming it."""
    if kind not in CHOICES:
        raise ValueError(f"unknown acceleration structure {kind!r}; choose one of {', '.join(CHOICES)}")
    return kind


def resolve_kind(kind: str, bounded_count: int) -> str:
    """The structure ``kind`` stands for on a scene with ``bounded_count`` bounded shapes."""
    check_kind(kind)
    if kind != "auto":
        return kind
    return "none" if bounded_count < AUTO_MIN_SHAPES else AUTO_KIND


def shape_boxes(shapes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lo (S, 3), hi (S, 3), bounded (S,) bool) of ``Shape.bounds()``."""
    s = len(shapes)
    lo = np.empty((s, 3))
    hi = np.empty((s, 3))
    for k, sh in enumerate(shapes):
        a, b = sh.bounds()
        lo[k] = a
        hi[k] = b
    bounded = np.all(np.isfinite(lo), axis=1) & np.all(np.isfinite(hi), axis=1)
    return lo, hi, bounded


def _slab(lo, hi, o, inv):
    """Entry and exit t of rays (o, 1/d) into boxes [lo, hi], broadcasting over leading
    axes; clipped to t >= 0. An axis where 0·inf gives NaN (the origin on a slab plane
    of a ray parallel to it) imposes no limit, which is conservative."""
    with np.errstate(invalid="ignore"):
        t0 = (lo - o) * inv
        t1 = (hi - o) * inv
    tn = np.minimum(t0, t1)
    tf = np.maximum(t0, t1)
    tn = np.where(np.isnan(tn), -np.inf, tn)
    tf = np.where(np.isnan(tf), np.inf, tf)
    tnear = np.maximum(np.max(tn, axis=-1), 0.0)
    tfar = np.min(tf, axis=-1)
    return tnear, tfar


def _inverse(d: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return 1.0 / d


@dataclass
class QueryStats:
    """What the last query cost: rays, shape tests (one ray against one shape), nodes
    or cells visited, and rounds of grouped shape tests. (Queries from several threads
    at once share one Accel and so mix their counts; the answers are unaffected.)"""

    rays: int = 0
    tests: int = 0
    visits: int = 0
    rounds: int = 0

    @property
    def tests_per_ray(self) -> float:
        return self.tests / self.rays if self.rays else 0.0


class Accel:
    """An exact acceleration structure over analytic shapes (base class: ``none``,
    which tests every shape on every ray).

    Parameters
    ----------
    shapes : the shapes, in centred coordinates.
    ids : the primitive id of each shape (ascending or not; ties go to the lower id);
        default 0..S−1.
    """

    kind = "none"
    #: whether the shapes are reached through ``_walk`` (False: all tested on all rays)
    traversed = False
    #: whether one shape may sit in several leaves (then pairs are de-duplicated)
    duplicates = False
    #: rays walked at once (the traversal state is a few hundred bytes per ray)
    CHUNK = 1 << 15
    #: leaves a ray may reach in the first round, and the growth from round to round
    FIRST_QUOTA = 4
    QUOTA_GROWTH = 4
    MAX_PAIRS = 1 << 20

    def __init__(self, shapes, ids=None):
        start = time.perf_counter()
        self.shapes: list[Shape] = list(shapes)
        s = len(self.shapes)
        self.ids = np.arange(s, dtype=np.int64) if ids is None else np.asarray(ids, dtype=np.int64).reshape(-1)
        if len(self.ids) != s:
            raise ValueError(f"accel: {s} shapes but {len(self.ids)} ids")
        self.convex = np.array([bool(sh.convex) for sh in self.shapes], dtype=bool)
        lo, hi, bounded = shape_boxes(self.shapes)
        self.unbounded = np.nonzero(~bounded)[0]
        self.items = np.nonzero(bounded)[0]  # shape index of each item in the structure
        if len(self.items):
            ilo, ihi = lo[self.items], hi[self.items]
            scale = float(np.max(np.abs(np.concatenate([ilo, ihi]))) + np.max(ihi - ilo))
            pad = _REL_SLACK * scale + 1e-300
            self.item_lo, self.item_hi = ilo - pad, ihi + pad
            self.scale = scale
        else:
            self.item_lo = self.item_hi = np.empty((0, 3))
            self.scale = 1.0
        # Leaves in CSR form: the items of leaf j are leaf_items[leaf_start[j]:leaf_start[j+1]]
        # (indices into self.shapes).
        self.leaf_start = np.zeros(1, dtype=np.int64)
        self.leaf_items = np.empty(0, dtype=np.int64)
        if len(self.items):
            self._build()
        self.build_seconds = time.perf_counter() - start
        self.stats = QueryStats()

    # --------------------------------------------------------------- building
    def _build(self) -> None:
        """Set up the structure over self.item_lo/item_hi (none for the base class)."""

    def nbytes(self) -> int:
        """Bytes held by the structure's arrays (not the shapes)."""
        return int(sum(v.nbytes for v in vars(self).values() if isinstance(v, np.ndarray)))

    def describe(self) -> str:
        return f"{self.kind}: {len(self.items)} bounded + {len(self.unbounded)} unbounded shapes"

    # --------------------------------------------------------------- queries
    def nearest(self, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest hit (t > 0) of each ray: (t (N,) float64, inf at a miss; shape index
        (N,) int64 into ``shapes``, −1 at a miss). At equal t the lower id wins."""
        o, d, per_ray = _rays(o, d)
        n = len(d)
        self.stats = QueryStats(rays=n)
        best_t = np.full(n, np.inf)
        best_k = np.full(n, -1, dtype=np.int64)
        all_rows = np.arange(n)
        for k in self.unbounded:
            self._merge(best_t, best_k, all_rows, np.full(n, k), self._test(k, o, d, per_ray, None))
        if n and len(self.items):
            if not self.traversed:
                for k in self.items:
                    self._merge(best_t, best_k, all_rows, np.full(n, k), self._test(k, o, d, per_ray, None))
            else:
                self._traverse(o, d, per_ray, all_rows, best_t, best_k, None)
        return best_t, best_k

    def occluded(self, o: np.ndarray, d: np.ndarray, tmax: np.ndarray, from_prim=None) -> np.ndarray:
        """Any-hit test: True where some shape lies at 0 < t < tmax. A convex shape whose
        id equals the ray's ``from_prim`` is skipped (it cannot shadow its own lit side)."""
        o, d, per_ray = _rays(o, d)
        n = len(d)
        self.stats = QueryStats(rays=n)
        tmax = np.broadcast_to(np.asarray(tmax, dtype=np.float64), (n,))
        skip = np.full(n, -2, dtype=np.int64) if from_prim is None else np.asarray(from_prim, np.int64).reshape(n)
        blocked = np.zeros(n, dtype=bool)
        if n == 0:
            return blocked
        order = list(self.unbounded)
        if not self.traversed:
            order += list(self.items)
        for k in order:
            rows = np.nonzero(~blocked)[0]
            if self.convex[k]:
                rows = rows[skip[rows] != self.ids[k]]
            if len(rows) == 0:
                continue
            tk = self._test(k, o, d, per_ray, rows)
            blocked[rows[tk < tmax[rows]]] = True
        if len(self.items) and self.traversed:
            rows = np.nonzero(~blocked)[0]
            if len(rows):
                self._traverse(o, d, per_ray, rows, None, None, (tmax, skip, blocked))
        return blocked

    # ------------------------------------------------------------ machinery
    def _test(self, k: int, o, d, per_ray: bool, rows) -> np.ndarray:
        """t of shape k on the rays ``rows`` (None: all), counted in the stats."""
        sh = self.shapes[k]
        if rows is None:
            self.stats.tests += len(d)
            return sh.intersect(o, d)
        self.stats.tests += len(rows)
        if len(rows) == 1:
            # numpy's matmul of a single row (Transformed.intersect's `@`) may round
            # differently from the same row among many (by an ulp): ask with two rows.
            two = np.concatenate((rows, rows))
            return sh.intersect(o[two] if per_ray else o, d[two])[:1]
        return sh.intersect(o[rows] if per_ray else o, d[rows])

    def _merge(self, best_t, best_k, rows, ks, tk) -> None:
        """Fold candidate hits (rows, shape ks, t) into the best hits: smaller t wins, at
        equal finite t the lower id (rows may repeat: all candidates are compared)."""
        tk = np.where(np.isnan(tk), np.inf, tk)
        pid = self.ids[ks]
        order = np.lexsort((pid, tk, rows))
        r = rows[order]
        first = np.ones(len(r), dtype=bool)
        first[1:] = r[1:] != r[:-1]
        sel = order[first]
        r, t, k, p = rows[sel], tk[sel], ks[sel], pid[sel]
        cur_t = best_t[r]
        cur_k = best_k[r]
        cur_p = np.where(cur_k >= 0, self.ids[np.maximum(cur_k, 0)], np.iinfo(np.int64).max)
        better = (t < cur_t) | ((t == cur_t) & (p < cur_p) & np.isfinite(t))
        best_t[r[better]] = t[better]
        best_k[r[better]] = k[better]

    def _walk(self, o: np.ndarray, d: np.ndarray, limit: np.ndarray):
        """The traversal state of rays (o (n, 3), d (n, 3)) up to ``limit`` (n,)."""
        raise NotImplementedError

    def _traverse(self, o, d, per_ray, rows, best_t, best_k, anyhit) -> None:
        """Walk the structure with rays ``rows`` and test the shapes of the leaves they
        reach, in rounds. Nearest: updates best_t/best_k. Any-hit (``anyhit`` = (tmax,
        skip, blocked)): sets blocked."""
        for a in range(0, len(rows), self.CHUNK):
            self._traverse_chunk(o, d, per_ray, rows[a:a + self.CHUNK], best_t, best_k, anyhit)

    def _traverse_chunk(self, o, d, per_ray, rows, best_t, best_k, anyhit) -> None:
        ob = np.broadcast_to(o, d.shape) if not per_ray else o
        osub = ob[rows]
        dsub = d[rows]
        onorm = np.max(np.abs(osub), axis=1)
        if anyhit is None:
            limit = best_t[rows].copy()
        else:
            tmax, skip, blocked = anyhit
            limit = tmax[rows].astype(np.float64, copy=True)
        walk = self._walk(osub, dsub, self._slacked(limit, onorm))
        seen = np.empty(0, dtype=np.int64)
        s = len(self.shapes)
        quota = self.FIRST_QUOTA
        while True:
            active = np.nonzero(~walk.done)[0]
            if len(active) == 0:
                break
            self.stats.rounds += 1
            # at most MAX_PAIRS (ray, shape) pairs per round, and leaves in the kernels'
            # output buffers (memory stays bounded however long the rays' walks)
            r, leaf, visits = walk.advance(active, self._slacked(limit, onorm),
                                           max(1, min(quota, self.MAX_PAIRS // len(active))))
            self.stats.visits += visits
            quota *= self.QUOTA_GROWTH
            if len(r) == 0:
                continue
            # (ray, leaf) -> (ray, shape) pairs
            a = self.leaf_start[leaf]
            cnt = self.leaf_start[leaf + 1] - a
            pr = np.repeat(r, cnt)
            offs = np.arange(len(pr)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            pk = self.leaf_items[np.repeat(a, cnt) + offs]
            if self.duplicates and len(pr):
                # each (ray, shape) pair once, in this round and over all rounds
                # (sorting: numpy's hash-based unique is far slower on these keys)
                key = np.sort(pr * s + pk)
                key = key[np.concatenate(([True], key[1:] != key[:-1]))]
                if len(seen):
                    at = np.minimum(np.searchsorted(seen, key), len(seen) - 1)
                    key = key[seen[at] != key]
                    seen = np.sort(np.concatenate((seen, key)))
                else:
                    seen = key
                pr, pk = key // s, key % s
            if anyhit is not None:
                keep = ~(self.convex[pk] & (self.ids[pk] == skip[rows[pr]]))
                pr, pk = pr[keep], pk[keep]
            if len(pr) == 0:
                continue
            pr, pk, tt = self._test_pairs(o, d, per_ray, rows, pr, pk)
            if anyhit is None:
                self._merge(best_t, best_k, rows[pr], pk, tt)
                limit = best_t[rows]
            else:
                hit = pr[tt < limit[pr]]
                blocked[rows[hit]] = True
                walk.done[hit] = True

    @staticmethod
    def _slacked(limit, onorm):
        return limit + _REL_SLACK * (limit + onorm) + 1e-300

    def _test_pairs(self, o, d, per_ray, rows, pr, pk):
        """Test pairs (local ray pr, shape pk), grouped by shape; returns them reordered
        with their t."""
        order = np.argsort(pk, kind="stable")
        pr, pk = pr[order], pk[order]
        cut = np.flatnonzero(pk[1:] != pk[:-1]) + 1
        starts = np.concatenate(([0], cut))
        ends = np.concatenate((cut, [len(pk)]))
        tt = np.empty(len(pk))
        g = rows[pr]
        for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
            tt[a:b] = self._test(int(pk[a]), o, d, per_ray, g[a:b])
        return pr, pk, tt


def _rays(o, d):
    d = np.asarray(d, dtype=np.float64)
    if d.ndim != 2 or d.shape[1] != 3:
        raise ValueError(f"ray directions must be (N, 3), got shape {d.shape}")
    o = np.asarray(o, dtype=np.float64)
    if o.shape == (3,):
        return o, d, False
    if o.shape != d.shape:
        raise ValueError(f"ray origins must be (3,) or {d.shape}, got shape {o.shape}")
    return o, d, True


# ==================================================================== kernels
# Compiled with numba (a dependency of the project already): the traversal of one
# round and the SAH builds. The numpy wavefront they replace (one numpy step per node
# and ray batch) spent 70–90 % of a query in its per-step bookkeeping; see the module
# docstring for the figures.


@jit(inline="always")
def _box_entry(lo, hi, j, o, inv, r):
    """Entry and exit t of ray r into box j, entry clipped to 0; an axis where 0·inf is
    NaN (origin on the slab plane of a parallel ray) imposes no limit."""
    tn = 0.0
    tf = np.inf
    for a in range(3):
        t0 = (lo[j, a] - o[r, a]) * inv[r, a]
        t1 = (hi[j, a] - o[r, a]) * inv[r, a]
        if t0 != t0 or t1 != t1:
            continue
        if t0 > t1:
            t0, t1 = t1, t0
        if t0 > tn:
            tn = t0
        if t1 < tf:
            tf = t1
    return tn, tf


@jit
def _tree_advance(node_lo, node_hi, children, node_leaf, leaf_start, o, inv, limit, snode, st, sp, done,
                  active, quota, max_pairs, out_r, out_l):
    """Move each active ray through the tree (ordered: children pushed far first) until
    it reaches ``quota`` leaves or its stack empties; the leaves go to out_r/out_l.
    The round ends early once its leaves hold ``max_pairs`` shapes (rays not yet
    moved stay as they are). Returns (leaves written, nodes visited)."""
    arity = children.shape[1]
    ct = np.empty(arity)
    cc = np.empty(arity, np.int64)
    n_out = 0
    visits = 0
    pairs = 0
    for ii in range(active.shape[0]):
        if pairs >= max_pairs:
            break
        r = active[ii]
        lim = limit[r]
        emitted = 0
        while sp[r] > 0 and emitted < quota and pairs < max_pairs:
            sp[r] -= 1
            top = sp[r]
            if st[r, top] > lim:
                continue
            node = snode[r, top]
            visits += 1
            leaf = node_leaf[node]
            if leaf >= 0:
                out_r[n_out] = r
                out_l[n_out] = leaf
                n_out += 1
                emitted += 1
                pairs += leaf_start[leaf + 1] - leaf_start[leaf]
                continue
            m = 0
            for j in range(arity):
                c = children[node, j]
                if c < 0:
                    continue
                tn, tf = _box_entry(node_lo, node_hi, c, o, inv, r)
                if tn <= tf and tn <= lim:
                    k = m
                    while k > 0 and ct[k - 1] < tn:  # descending t: the nearest last
                        ct[k] = ct[k - 1]
                        cc[k] = cc[k - 1]
                        k -= 1
                    ct[k] = tn
                    cc[k] = c
                    m += 1
            for k in range(m):
                snode[r, sp[r]] = cc[k]
                st[r, sp[r]] = ct[k]
                sp[r] += 1
        if sp[r] == 0:
            done[r] = True
    return n_out, visits


@jit
def _grid_advance(glo, h, res, leaf_start, o, inv, step, cell, tcur, tend, limit, done,
                  active, quota, max_pairs, out_r, out_l):
    """3D-DDA (Amanatides & Woo) of each active ray until it reaches ``quota`` non-empty
    cells or leaves the grid or passes its limit; the next boundary t is computed from
    the cell index each step (no drift). The round ends early once its cells hold
    ``max_pairs`` shapes. Returns (cells written, cells visited)."""
    n_out = 0
    visits = 0
    pairs = 0
    for ii in range(active.shape[0]):
        if pairs >= max_pairs:
            break
        r = active[ii]
        lim = min(limit[r], tend[r])
        emitted = 0
        while emitted < quota and pairs < max_pairs:
            if not tcur[r] <= lim:
                done[r] = True
                break
            visits += 1
            flat = (cell[r, 0] * res[1] + cell[r, 1]) * res[2] + cell[r, 2]
            if leaf_start[flat + 1] > leaf_start[flat]:
                out_r[n_out] = r
                out_l[n_out] = flat
                n_out += 1
                emitted += 1
                pairs += leaf_start[flat + 1] - leaf_start[flat]
            best = np.inf
            ax = -1
            for a in range(3):
                s = step[r, a]
                if s == 0:
                    continue
                edge = glo[a] + (cell[r, a] + (1 if s > 0 else 0)) * h[a]
                t = (edge - o[r, a]) * inv[r, a]
                if t < best:
                    best = t
                    ax = a
            if ax < 0:
                done[r] = True
                break
            cell[r, ax] += step[r, ax]
            tcur[r] = best
            if cell[r, ax] < 0 or cell[r, ax] >= res[ax]:
                done[r] = True
                break
    return n_out, visits


@jit
def _kd_advance(split_axis, split_pos, children, node_leaf, leaf_start, o, inv, limit, snode, st0, st1, sp,
                done, active, quota, max_pairs, out_r, out_l):
    """The classic kd-tree (BSP) traversal of each active ray: at an inner node the
    ray's interval [t0, t1] meets the plane at ts; it visits the near child alone if
    ts lies beyond t1 (or behind the origin), the far child alone if before t0, else
    the near child with [t0, ts] and, later, the far one with [ts, t1] (stacked). A
    ray parallel to a plane stays on its side (on the plane: the low side, which holds
    every shape touching the plane too). Stops at ``quota`` leaves, and the round once
    its leaves hold ``max_pairs`` shapes. Returns (leaves written, nodes visited)."""
    n_out = 0
    visits = 0
    pairs = 0
    for ii in range(active.shape[0]):
        if pairs >= max_pairs:
            break
        r = active[ii]
        lim = limit[r]
        emitted = 0
        while sp[r] > 0 and emitted < quota and pairs < max_pairs:
            sp[r] -= 1
            top = sp[r]
            node = snode[r, top]
            t0 = st0[r, top]
            t1 = st1[r, top]
            if t0 > lim:
                continue
            while True:
                visits += 1
                leaf = node_leaf[node]
                if leaf >= 0:
                    out_r[n_out] = r
                    out_l[n_out] = leaf
                    n_out += 1
                    emitted += 1
                    pairs += leaf_start[leaf + 1] - leaf_start[leaf]
                    break
                if children[node, 0] < 0:  # an empty leaf
                    break
                a = split_axis[node]
                p = split_pos[node]
                oa = o[r, a]
                ia = inv[r, a]
                if abs(ia) == np.inf:
                    node = children[node, 0] if oa <= p else children[node, 1]
                    continue
                below = oa < p or (oa == p and ia < 0)
                near = children[node, 0] if below else children[node, 1]
                far = children[node, 1] if below else children[node, 0]
                ts = (p - oa) * ia
                if ts > t1 or ts <= 0:
                    node = near
                elif ts < t0:
                    node = far
                else:
                    if ts <= lim:
                        snode[r, sp[r]] = far
                        st0[r, sp[r]] = ts
                        st1[r, sp[r]] = t1
                        sp[r] += 1
                    node = near
                    t1 = ts
        if sp[r] == 0:
            done[r] = True
    return n_out, visits


@jit(inline="always")
def _half_area(lo0, lo1, lo2, hi0, hi1, hi2):
    e0 = max(hi0 - lo0, 0.0)
    e1 = max(hi1 - lo1, 0.0)
    e2 = max(hi2 - lo2, 0.0)
    return e0 * e1 + e1 * e2 + e2 * e0


@jit
def _bvh_build(lo, hi, order, max_leaf, trav_cost):
    """Binary BVH by a full SAH sweep over the items presorted by centroid on each axis
    (``order`` (3, n); a split partitions the other two lists stably, so no sorting
    here); among equal costs the most even split (boxes all alike: the median).
    Returns node boxes, children (M, 2), each node's item range [a, b) in the returned
    item list (a = −1 for inner nodes) and that list."""
    n = lo.shape[0]
    P = order.copy()
    side = np.zeros(n, np.uint8)
    tmp = np.empty(n, np.int64)
    cap = 2 * n
    nlo = np.empty((cap, 3))
    nhi = np.empty((cap, 3))
    child = -np.ones((cap, 2), np.int64)
    leaf_a = -np.ones(cap, np.int64)
    leaf_b = np.zeros(cap, np.int64)
    sn = np.empty(cap, np.int64)
    sa = np.empty(cap, np.int64)
    sb = np.empty(cap, np.int64)
    left_cost = np.empty(n)
    for ax in range(3):
        nlo[0, ax] = np.inf
        nhi[0, ax] = -np.inf
    for it in range(n):
        for ax in range(3):
            nlo[0, ax] = min(nlo[0, ax], lo[it, ax])
            nhi[0, ax] = max(nhi[0, ax], hi[it, ax])
    m = 1
    top = 1
    sn[0] = 0
    sa[0] = 0
    sb[0] = n
    while top > 0:
        top -= 1
        node, a, b = sn[top], sa[top], sb[top]
        cnt = b - a
        split = -1
        best_axis = 0
        if cnt > 1:
            best = np.inf
            best_i = -1
            half = 0.5 * cnt
            for axis in range(3):
                l0 = l1 = l2 = np.inf
                h0 = h1 = h2 = -np.inf
                for i in range(cnt - 1):
                    it = P[axis, a + i]
                    l0, l1, l2 = min(l0, lo[it, 0]), min(l1, lo[it, 1]), min(l2, lo[it, 2])
                    h0, h1, h2 = max(h0, hi[it, 0]), max(h1, hi[it, 1]), max(h2, hi[it, 2])
                    left_cost[i] = _half_area(l0, l1, l2, h0, h1, h2) * (i + 1)
                l0 = l1 = l2 = np.inf
                h0 = h1 = h2 = -np.inf
                for i in range(cnt - 1, 0, -1):  # the right part is P[axis, a+i:b]
                    it = P[axis, a + i]
                    l0, l1, l2 = min(l0, lo[it, 0]), min(l1, lo[it, 1]), min(l2, lo[it, 2])
                    h0, h1, h2 = max(h0, hi[it, 0]), max(h1, hi[it, 1]), max(h2, hi[it, 2])
                    cost = left_cost[i - 1] + _half_area(l0, l1, l2, h0, h1, h2) * (cnt - i)
                    if cost < best or (cost == best and abs(i - half) < abs(best_i - half)):
                        best = cost
                        best_i = i
                        best_axis = axis
            parent = _half_area(nlo[node, 0], nlo[node, 1], nlo[node, 2], nhi[node, 0], nhi[node, 1], nhi[node, 2])
            if cnt > max_leaf or (parent > 0 and trav_cost + best / parent < cnt):
                split = best_i
        if split < 0:
            leaf_a[node] = a
            leaf_b[node] = b
            continue
        mid = a + split
        for i in range(a, b):
            side[P[best_axis, i]] = 1 if i >= mid else 0
        for ax in range(3):
            if ax == best_axis:
                continue
            k = 0
            for want in range(2):
                for i in range(a, b):
                    if side[P[ax, i]] == want:
                        tmp[k] = P[ax, i]
                        k += 1
            for i in range(cnt):
                P[ax, a + i] = tmp[i]
        for c in range(2):
            ca = a if c == 0 else mid
            cb = mid if c == 0 else b
            k = m + c
            for ax in range(3):
                nlo[k, ax] = np.inf
                nhi[k, ax] = -np.inf
            for i in range(ca, cb):
                it = P[0, i]
                for ax in range(3):
                    nlo[k, ax] = min(nlo[k, ax], lo[it, ax])
                    nhi[k, ax] = max(nhi[k, ax], hi[it, ax])
        child[node, 0] = m
        child[node, 1] = m + 1
        sn[top], sa[top], sb[top] = m + 1, mid, b
        sn[top + 1], sa[top + 1], sb[top + 1] = m, a, mid
        top += 2
        m += 2
    return nlo[:m], nhi[:m], child[:m], leaf_a[:m], leaf_b[:m], P[0].copy()


@jit
def _bsp_build(lo, hi, max_leaf, trav_cost, max_depth, bins):
    """kd-tree by binned SAH: on each axis the planes between ``bins`` equal slices of
    the node, costed from histograms of the items' box ends; an item goes to each
    closed half it touches. Returns node boxes, children (M, 2), each node's item range
    [a, b) in ``refs`` (a = −1 for inner nodes) and refs."""
    n = lo.shape[0]
    refs = np.empty(4 * n + 16, np.int64)
    for i in range(n):
        refs[i] = i
    used = n
    cap = 64
    nlo = np.empty((cap, 3))
    nhi = np.empty((cap, 3))
    child = -np.ones((cap, 2), np.int64)
    leaf_a = -np.ones(cap, np.int64)
    leaf_b = np.zeros(cap, np.int64)
    for ax in range(3):
        nlo[0, ax] = np.inf
        nhi[0, ax] = -np.inf
    for it in range(n):
        for ax in range(3):
            nlo[0, ax] = min(nlo[0, ax], lo[it, ax])
            nhi[0, ax] = max(nhi[0, ax], hi[it, ax])
    m = 1
    stack = np.empty((2 * max_depth + 4, 4), np.int64)  # node, start, count, depth
    stack[0, 0], stack[0, 1], stack[0, 2], stack[0, 3] = 0, 0, n, 0
    top = 1
    c_lo = np.empty(bins, np.int64)
    c_hi = np.empty(bins, np.int64)
    ext = np.empty(3)
    while top > 0:
        top -= 1
        node, start, cnt, depth = stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3]
        best_axis = -1
        best_plane = 0.0
        if cnt > max_leaf and depth < max_depth:
            for ax in range(3):
                ext[ax] = nhi[node, ax] - nlo[node, ax]
            parent = ext[0] * ext[1] + ext[1] * ext[2] + ext[2] * ext[0]
            best = np.inf
            for axis in range(3):
                b0 = nlo[node, axis]
                w = ext[axis] / bins
                if not w > 0:
                    continue
                c_lo[:] = 0
                c_hi[:] = 0
                for i in range(start, start + cnt):
                    it = refs[i]
                    c_lo[min(max(int((lo[it, axis] - b0) / w), 0), bins - 1)] += 1
                    c_hi[min(max(int((hi[it, axis] - b0) / w), 0), bins - 1)] += 1
                nl = 0
                ended = 0
                u = ext[(axis + 1) % 3]
                v = ext[(axis + 2) % 3]
                for k in range(1, bins):
                    nl += c_lo[k - 1]  # items starting below the plane
                    ended += c_hi[k - 1]  # items ending below it
                    nr = cnt - ended
                    xl = k * w
                    xr = ext[axis] - xl
                    cost = (xl * (u + v) + u * v) * nl + (xr * (u + v) + u * v) * nr
                    if cost < best:
                        best = cost
                        best_axis = axis
                        best_plane = b0 + xl
            if best_axis >= 0 and parent > 0 and trav_cost + best / parent >= cnt:
                best_axis = -1
        if best_axis < 0:
            leaf_a[node] = start
            leaf_b[node] = start + cnt
            continue
        if used + 2 * cnt > refs.shape[0]:
            grown = np.empty(2 * (used + 2 * cnt), np.int64)
            grown[:used] = refs[:used]
            refs = grown
        if m + 2 > nlo.shape[0]:
            cap = 2 * (m + 2)
            g_lo = np.empty((cap, 3))
            g_hi = np.empty((cap, 3))
            g_child = -np.ones((cap, 2), np.int64)
            g_a = -np.ones(cap, np.int64)
            g_b = np.zeros(cap, np.int64)
            g_lo[:m] = nlo[:m]
            g_hi[:m] = nhi[:m]
            g_child[:m] = child[:m]
            g_a[:m] = leaf_a[:m]
            g_b[:m] = leaf_b[:m]
            nlo, nhi, child, leaf_a, leaf_b = g_lo, g_hi, g_child, g_a, g_b
        for c in range(2):
            k = m + c
            s0 = used
            for i in range(start, start + cnt):
                it = refs[i]
                if (c == 0 and lo[it, best_axis] <= best_plane) or (c == 1 and hi[it, best_axis] >= best_plane):
                    refs[used] = it
                    used += 1
            for ax in range(3):
                nlo[k, ax] = nlo[node, ax]
                nhi[k, ax] = nhi[node, ax]
            if c == 0:
                nhi[k, best_axis] = best_plane
            else:
                nlo[k, best_axis] = best_plane
            stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3] = k, s0, used - s0, depth + 1
            top += 1
        child[node, 0] = m
        child[node, 1] = m + 1
        m += 2
    return nlo[:m], nhi[:m], child[:m], leaf_a[:m], leaf_b[:m], refs[:used]


# ====================================================================== trees
class _StackWalk:
    """Per-ray stacks of a tree walk that persist between rounds, seeded with the root
    for every ray whose interval meets the root's box before ``limit``. ``slots`` names
    the per-entry float arrays of the stack (entry t; for the kd-tree, t0 and t1)."""

    slots: tuple[str, ...] = ()

    def __init__(self, tree, o, d, limit, depth: int):
        n = len(d)
        self.tree = tree
        self.o = np.ascontiguousarray(o)
        self.inv = _inverse(d)
        self.snode = np.empty((n, depth), dtype=np.int64)
        self.sp = np.zeros(n, dtype=np.int64)
        tn, tf = _slab(tree.node_lo[0], tree.node_hi[0], self.o, self.inv)
        ok = (tn <= tf) & (tn <= limit)
        self.snode[ok, 0] = 0
        # a walk keeps one (tn) or two (tn, tf) entry distances per stack slot
        for name, first in zip(self.slots, (tn, tf), strict=False):
            a = np.empty((n, depth))
            a[ok, 0] = first[ok]
            setattr(self, name, a)
        self.sp[ok] = 1
        self.done = ~ok

    def _out(self, active, quota):
        return (np.empty(len(active) * quota, dtype=np.int64), np.empty(len(active) * quota, dtype=np.int64))


class _TreeWalk(_StackWalk):
    """Ordered stack traversal of a tree of boxes, per ray: children are pushed far
    first, so the nearest is visited next."""

    slots = ("st",)

    def __init__(self, tree: _BoxTree, o, d, limit):
        super().__init__(tree, o, d, limit, tree.stack_depth)

    def advance(self, active, limit, quota):
        """(rays, leaves, nodes visited) of one round (see ``_tree_advance``)."""
        t = self.tree
        out_r, out_l = self._out(active, quota)
        k, visits = _tree_advance(t.node_lo, t.node_hi, t.children, t.node_leaf, t.leaf_start, self.o, self.inv,
                                  limit, self.snode, self.st, self.sp, self.done, active, quota, t.MAX_PAIRS,
                                  out_r, out_l)
        return out_r[:k], out_l[:k], visits


class _KdWalk(_StackWalk):
    """The kd-tree walk, per ray (see ``_kd_advance``); stacks of (node, t0, t1)."""

    slots = ("st0", "st1")

    def __init__(self, tree: BSP, o, d, limit):
        super().__init__(tree, o, d, limit, tree.depth + 2)

    def advance(self, active, limit, quota):
        t = self.tree
        out_r, out_l = self._out(active, quota)
        k, visits = _kd_advance(t.split_axis, t.split_pos, t.children, t.node_leaf, t.leaf_start, self.o,
                                self.inv, limit, self.snode, self.st0, self.st1, self.sp, self.done, active,
                                quota, t.MAX_PAIRS, out_r, out_l)
        return out_r[:k], out_l[:k], visits


class _BoxTree(Accel):
    """A tree of boxes: node_lo/node_hi (M, 3), children (M, A) (−1 none), node_leaf (M,)
    (leaf index or −1); node 0 is the root."""

    traversed = True

    def _walk(self, o, d, limit):
        return _TreeWalk(self, o, d, limit)

    def _finish_ranges(self, lo, hi, children, leaf_a, leaf_b, refs) -> None:
        """The tree from a builder's arrays: node boxes, children, each node's item range
        [a, b) in ``refs`` (item indices) or a = −1 for an inner node."""
        is_leaf = leaf_a >= 0
        leaf_of = np.full(len(leaf_a), -1, dtype=np.int64)
        leaf_of[is_leaf] = np.arange(int(is_leaf.sum()))
        a, b = leaf_a[is_leaf], leaf_b[is_leaf]
        cnt = b - a
        offs = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        self._finish_tree(lo, hi, children, leaf_of, np.concatenate(([0], np.cumsum(cnt))),
                          self.items[refs[np.repeat(a, cnt) + offs]])

    def _finish_tree(self, lo, hi, children, leaf_of, leaf_start, leaf_items) -> None:
        self.node_lo = np.ascontiguousarray(lo, dtype=np.float64).reshape(-1, 3)
        self.node_hi = np.ascontiguousarray(hi, dtype=np.float64).reshape(-1, 3)
        self.children = np.ascontiguousarray(children, dtype=np.int64).reshape(len(self.node_lo), -1)
        self.leaf_start = np.asarray(leaf_start, dtype=np.int64)
        self.leaf_items = np.asarray(leaf_items, dtype=np.int64)
        # an empty leaf (one side of a kd split) is never worth reaching: a childless
        # inner node, which the traversal passes by
        leaf_of = np.asarray(leaf_of, dtype=np.int64).copy()
        at = leaf_of >= 0
        empty = np.zeros(len(leaf_of), dtype=bool)
        empty[at] = self.leaf_start[leaf_of[at] + 1] == self.leaf_start[leaf_of[at]]
        leaf_of[empty] = -1
        self.node_leaf = leaf_of
        # depth of the tree, for the size of the traversal stack
        self.depth = 0
        frontier = self.children[0]
        while True:
            frontier = frontier[frontier >= 0]
            if len(frontier) == 0:
                break
            self.depth += 1
            frontier = self.children[frontier].ravel()
        self.stack_depth = self.depth * (self.children.shape[1] - 1) + 2

    def describe(self) -> str:
        return (f"{super().describe()}; {len(self.node_lo)} nodes, {len(self.leaf_start) - 1} leaves, "
                f"depth {self.depth}, {len(self.leaf_items)} references")


class BVH(_BoxTree):
    """Bounding volume hierarchy, binary, split by the surface-area heuristic (a full
    sweep over the items sorted by centroid on each axis); a node with more than
    ``MAX_LEAF`` shapes always splits, a smaller one where SAH says the split pays."""

    kind = "bvh"
    MAX_LEAF = 4
    #: cost of a node visit relative to one shape test (a compiled box test against a
    #: numpy call per shape: traversal is cheap here)
    TRAVERSAL_COST = 0.2

    def _build(self):
        cen = self.item_lo + self.item_hi
        order = np.ascontiguousarray(np.argsort(cen, axis=0, kind="stable").T)
        self._finish_ranges(*_bvh_build(self.item_lo, self.item_hi, order, self.MAX_LEAF, self.TRAVERSAL_COST))


class Octree(_BoxTree):
    """Octree over the items' bounding cube: a node splits at its centre into eight
    while it holds more than ``MAX_LEAF`` shapes, up to ``MAX_DEPTH`` levels; a shape
    goes into every child its (padded) box touches. Built level by level, vectorised."""

    kind = "octree"
    duplicates = True
    MAX_LEAF = 2
    MAX_DEPTH = 10
    #: a split whose children hold more than this many references per shape ends there
    MAX_COPIES = 2.0

    def _build(self):
        lo, hi = self.item_lo, self.item_hi
        glo, ghi = lo.min(axis=0), hi.max(axis=0)
        c = 0.5 * (glo + ghi)
        half = 0.5 * float(np.max(ghi - glo)) * (1 + 1e-9) + 1e-300
        box_lo = [(c - half)[None]]
        box_hi = [(c + half)[None]]
        links = []  # (parent ids, octant, child ids) per level and octant
        leaf_nodes, leaves = [], []
        # the level being split: its node ids, boxes and parents' counts, and its
        # (node, item) pairs with the node as an index into the level
        ids = np.zeros(1, dtype=np.int64)
        llo, lhi = box_lo[0], box_hi[0]
        parent_cnt = np.full(1, len(lo))  # the root has no parent: no copies
        parent_refs = np.zeros(1, dtype=np.int64)
        pn = np.zeros(len(lo), dtype=np.int64)
        pi = np.arange(len(lo))
        total = 1
        depth = 0
        while len(ids):
            order = np.argsort(pn, kind="stable")
            pn, pi = pn[order], pi[order]
            cnt = np.bincount(pn, minlength=len(ids))
            start = np.concatenate(([0], np.cumsum(cnt)))
            # Once a split copies its shapes into many children (cells down to the
            # shapes' size, or shapes all straddling the centre) splitting again only
            # multiplies references: those children are leaves.
            leaf = ((cnt <= self.MAX_LEAF) | (depth >= self.MAX_DEPTH)
                    | (parent_refs > self.MAX_COPIES * parent_cnt))
            for j in np.nonzero(leaf)[0].tolist():
                leaf_nodes.append(int(ids[j]))
                leaves.append(self.items[pi[start[j]:start[j + 1]]])
            keep = ~leaf[pn]
            pn, pi = pn[keep], pi[keep]
            mid = 0.5 * (llo + lhi)
            n_lo, n_hi, n_pc, n_par, n_pn, n_pi = [], [], [], [], [], []
            made = 0
            for octant in range(8):
                bits = np.array([(octant >> k) & 1 for k in range(3)], dtype=bool)
                clo = np.where(bits, mid, llo)
                chi = np.where(bits, lhi, mid)
                touch = np.all((lo[pi] <= chi[pn]) & (hi[pi] >= clo[pn]), axis=1)
                parents = np.unique(pn[touch])
                local = np.full(len(ids), -1, dtype=np.int64)
                local[parents] = made + np.arange(len(parents))
                links.append((ids[parents], octant, total + local[parents]))
                n_lo.append(clo[parents])
                n_hi.append(chi[parents])
                n_pc.append(cnt[parents])
                n_par.append(parents)
                n_pn.append(local[pn[touch]])
                n_pi.append(pi[touch])
                made += len(parents)
            ids = total + np.arange(made)
            total += made
            llo, lhi = np.concatenate(n_lo), np.concatenate(n_hi)
            box_lo.append(llo)
            box_hi.append(lhi)
            parent_cnt = np.concatenate(n_pc)
            pn, pi = np.concatenate(n_pn), np.concatenate(n_pi)
            par = np.concatenate(n_par)  # each child's parent, as an index into the old level
            parent_refs = np.bincount(par[pn], minlength=len(cnt))[par]  # references in its siblings
            depth += 1
        children = np.full((total, 8), -1, dtype=np.int64)
        for parents, octant, kids in links:
            children[parents, octant] = kids
        leaf_of = np.full(total, -1, dtype=np.int64)
        leaf_of[np.array(leaf_nodes, dtype=np.int64)] = np.arange(len(leaf_nodes))
        leaf_start = np.concatenate(([0], np.cumsum([len(x) for x in leaves])))
        self._finish_tree(np.concatenate(box_lo), np.concatenate(box_hi), children, leaf_of, leaf_start,
                          np.concatenate(leaves))


class BSP(_BoxTree):
    """BSP tree with axis-aligned planes (a kd-tree), each plane chosen by the
    surface-area heuristic among ``BINS`` − 1 evenly spaced planes per axis of the node;
    a shape straddling a plane goes to both sides (closed half-spaces, so a shape
    touching the plane is on both). Traversed by ray intervals against the planes
    (``_kd_advance``), not by boxes."""

    kind = "bsp"
    duplicates = True
    MAX_LEAF = 1
    TRAVERSAL_COST = 0.1
    BINS = 32  # planes tried per axis and node: between this many equal slices

    def _build(self):
        max_depth = int(8 + 1.3 * math.log2(len(self.item_lo)))
        self._finish_ranges(*_bsp_build(self.item_lo, self.item_hi, self.MAX_LEAF, self.TRAVERSAL_COST,
                                        max_depth, self.BINS))
        # each inner node's plane: where its low child's box ends short of its own
        inner = np.nonzero(self.children[:, 0] >= 0)[0]
        low = self.children[inner, 0]
        self.split_axis = np.full(len(self.node_lo), -1, dtype=np.int64)
        self.split_pos = np.zeros(len(self.node_lo))
        axis = np.argmax(self.node_hi[low] < self.node_hi[inner], axis=1)
        self.split_axis[inner] = axis
        self.split_pos[inner] = self.node_hi[low, axis]

    def _walk(self, o, d, limit):
        return _KdWalk(self, o, d, limit)


# ======================================================================= grid
class _GridWalk:
    """3D-DDA through the grid's cells, per ray (see ``_grid_advance``)."""

    def __init__(self, g: Grid, o, d, limit):
        self.g = g
        self.o = np.ascontiguousarray(o)
        self.inv = _inverse(d)
        tn, tf = _slab(g.lo, g.hi, self.o, self.inv)
        self.tend = np.minimum(tf, limit)
        ok = tn <= self.tend
        self.tcur = np.where(ok, tn, 0.0)  # where the ray enters its current cell
        p = self.o + self.tcur[:, None] * d
        self.cell = np.clip(np.floor((p - g.lo) / g.h), 0, g.res - 1).astype(np.int64)
        self.step = np.where(d > 0, 1, np.where(d < 0, -1, 0)).astype(np.int64)
        self.done = ~ok

    def advance(self, active, limit, quota):
        """(rays, cells, cells visited) of one round."""
        g = self.g
        out_r = np.empty(len(active) * quota, dtype=np.int64)
        out_l = np.empty(len(active) * quota, dtype=np.int64)
        k, visits = _grid_advance(g.lo, g.h, g.res, g.leaf_start, self.o, self.inv, self.step, self.cell,
                                  self.tcur, self.tend, limit, self.done, active, quota, g.MAX_PAIRS,
                                  out_r, out_l)
        return out_r[:k], out_l[:k], visits


class Grid(Accel):
    """Uniform grid over the items' bounds, about ``DENSITY`` cells per shape (cubical
    cells, at most ``MAX_RES`` a side); a shape goes into every cell its padded box
    touches."""

    kind = "grid"
    traversed = True
    duplicates = True
    DENSITY = 8.0
    MAX_RES = 128
    MAX_REFS_PER_SHAPE = 8

    def _build(self):
        lo, hi = self.item_lo, self.item_hi
        glo, ghi = lo.min(axis=0), hi.max(axis=0)
        ext = ghi - glo
        ext = np.maximum(ext, 1e-6 * float(ext.max()) + 1e-300)
        n = len(lo)
        cell = (float(np.prod(ext)) / (self.DENSITY * n)) ** (1.0 / 3.0)
        res = np.clip(np.ceil(ext / cell), 1, self.MAX_RES).astype(np.int64)
        while True:
            h = ext / res
            i0 = np.clip(np.floor((lo - glo) / h), 0, res - 1).astype(np.int64)
            i1 = np.clip(np.floor((hi - glo) / h), 0, res - 1).astype(np.int64)
            span = i1 - i0 + 1
            cnt = span.prod(axis=1)
            # shapes large against the cells (or all alike) would be copied into
            # very many cells: coarser cells until the references stay a few per shape
            if int(cnt.sum()) <= self.MAX_REFS_PER_SHAPE * n + int(res.prod()) or res.max() == 1:
                break
            res = np.maximum(1, res * 2 // 3)
        self.lo, self.hi = glo, glo + ext
        self.res = res
        self.h = h
        item = np.repeat(np.arange(n), cnt)
        off = np.arange(len(item)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        sp = span[item]
        cz = off % sp[:, 2]
        cy = (off // sp[:, 2]) % sp[:, 1]
        cx = off // (sp[:, 2] * sp[:, 1])
        c = i0[item] + np.stack([cx, cy, cz], axis=1)
        flat = (c[:, 0] * res[1] + c[:, 1]) * res[2] + c[:, 2]
        order = np.argsort(flat, kind="stable")
        self.leaf_items = self.items[item[order]]
        counts = np.bincount(flat, minlength=int(res.prod()))
        self.leaf_start = np.concatenate(([0], np.cumsum(counts)))

    def _walk(self, o, d, limit):
        return _GridWalk(self, o, d, limit)

    def describe(self) -> str:
        filled = int(np.count_nonzero(np.diff(self.leaf_start))) if len(self.items) else 0
        return (f"{super().describe()}; {'×'.join(str(int(r)) for r in self.res) if len(self.items) else '0'} "
                f"cells ({filled} filled), {len(self.leaf_items)} references")


_CLASSES = {"none": Accel, "bvh": BVH, "grid": Grid, "octree": Octree, "bsp": BSP}


def build(shapes, kind: str = "bvh", ids=None) -> Accel:
    """The structure ``kind`` (``none``, ``bvh``, ``grid``, ``octree``, ``bsp``; ``auto``
    picks by the number of bounded shapes) over ``shapes`` with primitive ids ``ids``."""
    shapes = list(shapes)
    if kind == "auto":
        kind = resolve_kind(kind, sum(1 for s in shapes if s.bounded))
    check_kind(kind)
    return _CLASSES[kind](shapes, ids)
