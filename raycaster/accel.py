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

Traversal is a wavefront over arrays of active rays: each step moves every active ray
one node (trees) or one cell (grid) on, in numpy; leaves reached are collected as
(ray, leaf, entry t) pairs and, after a round, tested grouped by shape (one
``Shape.intersect`` call per shape and round, over all its rays). Round r lets each
ray collect up to 2**r leaves, front to back, so that a ray whose hit is in its first
leaves stops early while the number of rounds (and of Python-level calls) stays
logarithmic. A ray stops once the next leaf begins beyond its best t (nearest) or once
it is blocked (any-hit). Pruning is conservative: item boxes are padded and the
comparison has a relative slack, so that rounding can only add tests, never drop one.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .shapes import Shape

#: the structures, in the order the CLI and the panel list them
KINDS = ("none", "bvh", "grid", "octree", "bsp")
CHOICES = ("auto",) + KINDS
#: ``auto`` tests every shape below this many bounded shapes (a structure only adds
#: bookkeeping there: see ``raycast bench``)
AUTO_MIN_SHAPES = 16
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
    """What the last query cost: rays, shape tests (one ray against one shape),
    traversal steps (numpy iterations) and rounds of grouped shape tests."""

    rays: int = 0
    tests: int = 0
    steps: int = 0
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
        m = len(rows)
        onorm = np.max(np.abs(osub), axis=1)
        if anyhit is None:
            limit = best_t[rows].copy()
        else:
            tmax, skip, blocked = anyhit
            limit = tmax[rows].astype(np.float64, copy=True)
        walk = self._walk(osub, dsub, self._slacked(limit, onorm))
        seen = np.empty(0, dtype=np.int64)
        s = len(self.shapes)
        quota = 1
        while True:
            active = np.nonzero(~walk.done)[0]
            if len(active) == 0:
                break
            self.stats.rounds += 1
            count = np.zeros(m, dtype=np.int64)
            er, el = [], []
            stepping = active
            lim = self._slacked(limit, onorm)
            while len(stepping):
                self.stats.steps += 1
                r, leaf = walk.step(stepping, lim[stepping])
                if len(r):
                    er.append(r)
                    el.append(leaf)
                    count[r] += 1
                stepping = stepping[~walk.done[stepping] & (count[stepping] < quota)]
            quota *= 2
            if not er:
                continue
            r = np.concatenate(er)
            leaf = np.concatenate(el)
            # (ray, leaf) -> (ray, shape) pairs
            a = self.leaf_start[leaf]
            cnt = self.leaf_start[leaf + 1] - a
            pr = np.repeat(r, cnt)
            offs = np.arange(len(pr)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            pk = self.leaf_items[np.repeat(a, cnt) + offs]
            if self.duplicates:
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
        for a, b in zip(starts.tolist(), ends.tolist()):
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


# ====================================================================== trees
class _TreeWalk:
    """Ordered stack traversal of a tree of boxes, one node per active ray and step:
    children are pushed far first, so the nearest is visited next."""

    def __init__(self, tree: "_BoxTree", o, d, limit):
        n = len(d)
        self.tree = tree
        self.o = o
        self.inv = _inverse(d)
        depth = tree.stack_depth
        self.node = np.empty((n, depth), dtype=np.int64)
        self.t = np.empty((n, depth))
        self.sp = np.zeros(n, dtype=np.int64)
        tn, tf = _slab(tree.node_lo[0], tree.node_hi[0], o, self.inv)
        ok = (tn <= tf) & (tn <= limit)
        self.node[ok, 0] = 0
        self.t[ok, 0] = tn[ok]
        self.sp[ok] = 1
        self.done = ~ok

    def step(self, rows, limit):
        tree = self.tree
        rows_in = rows
        sp = self.sp[rows] - 1
        node = self.node[rows, sp]
        tn = self.t[rows, sp]
        self.sp[rows] = sp
        keep = tn <= limit
        rows, node, sp, limit = rows[keep], node[keep], sp[keep], limit[keep]
        leaf = tree.node_leaf[node]
        at_leaf = leaf >= 0
        out_r, out_l = rows[at_leaf], leaf[at_leaf]
        inner = ~at_leaf
        if inner.any():
            rows, node, sp, limit = rows[inner], node[inner], sp[inner], limit[inner]
            ch = tree.children[node]  # (m, A), −1 for none
            valid = ch >= 0
            c = np.maximum(ch, 0)
            o = self.o[rows][:, None, :]
            inv = self.inv[rows][:, None, :]
            ctn, ctf = _slab(tree.node_lo[c], tree.node_hi[c], o, inv)
            ok = valid & (ctn <= ctf) & (ctn <= limit[:, None])
            key = np.where(ok, ctn, -np.inf)
            order = np.argsort(-key, axis=1, kind="stable")  # far first, nearest last, misses after
            for j in range(ch.shape[1]):
                col = order[:, j]
                okj = ok[np.arange(len(rows)), col]
                if not okj.any():
                    continue
                rr = rows[okj]
                pos = sp[okj]
                self.node[rr, pos] = c[okj, col[okj]]
                self.t[rr, pos] = ctn[okj, col[okj]]
                sp[okj] += 1
            self.sp[rows] = sp
        self.done[rows_in[self.sp[rows_in] == 0]] = True
        return out_r, out_l


class _BoxTree(Accel):
    """A tree of boxes: node_lo/node_hi (M, 3), children (M, A) (−1 none), node_leaf (M,)
    (leaf index or −1); node 0 is the root."""

    traversed = True

    def _walk(self, o, d, limit):
        return _TreeWalk(self, o, d, limit)

    def _finish_tree(self, lo, hi, children, leaf_of, leaves) -> None:
        self.node_lo = np.asarray(lo, dtype=np.float64).reshape(-1, 3)
        self.node_hi = np.asarray(hi, dtype=np.float64).reshape(-1, 3)
        self.children = np.asarray(children, dtype=np.int64).reshape(len(self.node_lo), -1)
        self.node_leaf = np.asarray(leaf_of, dtype=np.int64)
        counts = np.array([len(x) for x in leaves], dtype=np.int64)
        self.leaf_start = np.concatenate(([0], np.cumsum(counts)))
        self.leaf_items = (np.concatenate(leaves) if leaves else np.empty(0)).astype(np.int64)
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


def _area(lo, hi):
    e = np.maximum(hi - lo, 0.0)
    return e[..., 0] * e[..., 1] + e[..., 1] * e[..., 2] + e[..., 2] * e[..., 0]


class BVH(_BoxTree):
    """Bounding volume hierarchy, binary, split by the surface-area heuristic (a full
    sweep over the items sorted by centroid on each axis); leaves of at most
    ``MAX_LEAF`` shapes, fewer where SAH says a split does not pay."""

    kind = "bvh"
    MAX_LEAF = 4
    #: cost of a node visit relative to one shape test
    TRAVERSAL_COST = 0.5

    def _build(self):
        lo, hi = self.item_lo, self.item_hi
        cen = 0.5 * (lo + hi)
        n = len(lo)
        perm = np.arange(n)
        nodes_lo, nodes_hi, children, leaf_of, leaves = [], [], [], [], []

        def new_node(a, b):
            idx = perm[a:b]
            nodes_lo.append(lo[idx].min(axis=0))
            nodes_hi.append(hi[idx].max(axis=0))
            children.append([-1, -1])
            leaf_of.append(-1)
            return len(nodes_lo) - 1

        work = [(new_node(0, n), 0, n)]
        while work:
            m, a, b = work.pop()
            cnt = b - a
            split = None
            if cnt > 1:
                idx = perm[a:b]
                parent_area = _area(nodes_lo[m], nodes_hi[m])
                best = (np.inf, -1, -1, None)
                for axis in range(3):
                    srt = idx[np.argsort(cen[idx, axis], kind="stable")]
                    l_lo = np.minimum.accumulate(lo[srt], axis=0)[:-1]
                    l_hi = np.maximum.accumulate(hi[srt], axis=0)[:-1]
                    r_lo = np.minimum.accumulate(lo[srt][::-1], axis=0)[::-1][1:]
                    r_hi = np.maximum.accumulate(hi[srt][::-1], axis=0)[::-1][1:]
                    left_n = np.arange(1, cnt)
                    cost = _area(l_lo, l_hi) * left_n + _area(r_lo, r_hi) * (cnt - left_n)
                    # among equal costs the most even split (boxes all alike: the median)
                    tie = np.flatnonzero(cost <= cost.min())
                    i = int(tie[np.argmin(np.abs(tie - (cnt - 2) / 2.0))])
                    if cost[i] < best[0]:
                        best = (float(cost[i]), axis, i, srt)
                cost = self.TRAVERSAL_COST + best[0] / parent_area if parent_area > 0 else float(cnt)
                if cnt > self.MAX_LEAF or cost < cnt:
                    split = best
            if split is None:
                leaf_of[m] = len(leaves)
                leaves.append(self.items[perm[a:b]])
                continue
            _, axis, i, srt = split
            perm[a:b] = srt
            mid = a + i + 1
            left = new_node(a, mid)
            right = new_node(mid, b)
            children[m] = [left, right]
            work.append((right, mid, b))
            work.append((left, a, mid))
        self._finish_tree(nodes_lo, nodes_hi, children, leaf_of, leaves)


class Octree(_BoxTree):
    """Octree over the items' bounding cube: a node splits at its centre into eight
    while it holds more than ``MAX_LEAF`` shapes, up to ``MAX_DEPTH`` levels; a shape
    goes into every child its (padded) box touches. Built level by level, vectorised."""

    kind = "octree"
    duplicates = True
    MAX_LEAF = 8
    MAX_DEPTH = 10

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
        parent_cnt = np.full(1, -1)
        pn = np.zeros(len(lo), dtype=np.int64)
        pi = np.arange(len(lo))
        total = 1
        depth = 0
        while len(ids):
            order = np.argsort(pn, kind="stable")
            pn, pi = pn[order], pi[order]
            cnt = np.bincount(pn, minlength=len(ids))
            start = np.concatenate(([0], np.cumsum(cnt)))
            # A child holding all of its parent's shapes (shapes about one point, or all
            # straddling the centre) would split the same way again: it is a leaf.
            leaf = (cnt <= self.MAX_LEAF) | (depth >= self.MAX_DEPTH) | (cnt == parent_cnt)
            for j in np.nonzero(leaf)[0].tolist():
                leaf_nodes.append(int(ids[j]))
                leaves.append(self.items[pi[start[j]:start[j + 1]]])
            keep = ~leaf[pn]
            pn, pi = pn[keep], pi[keep]
            mid = 0.5 * (llo + lhi)
            n_lo, n_hi, n_pc, n_pn, n_pi = [], [], [], [], []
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
            depth += 1
        children = np.full((total, 8), -1, dtype=np.int64)
        for parents, octant, kids in links:
            children[parents, octant] = kids
        leaf_of = np.full(total, -1, dtype=np.int64)
        leaf_of[np.array(leaf_nodes, dtype=np.int64)] = np.arange(len(leaf_nodes))
        self._finish_tree(np.concatenate(box_lo), np.concatenate(box_hi), children, leaf_of, leaves)


class BSP(_BoxTree):
    """BSP tree with axis-aligned planes (a kd-tree), planes chosen by the surface-area
    heuristic among the shapes' box faces; a shape straddling a plane goes to both sides
    (closed half-spaces, so a shape touching the plane is on both)."""

    kind = "bsp"
    duplicates = True
    MAX_LEAF = 4
    TRAVERSAL_COST = 0.5
    MAX_CANDIDATES = 64  # planes tried per axis and node (evenly among the box faces)

    def _build(self):
        lo, hi = self.item_lo, self.item_hi
        n = len(lo)
        max_depth = int(8 + 1.3 * math.log2(max(n, 1)))
        nodes_lo = [lo.min(axis=0)]
        nodes_hi = [hi.max(axis=0)]
        children = [[-1, -1]]
        leaf_of = [-1]
        leaves = []
        work = [(0, np.arange(n), 0)]
        while work:
            m, idx, depth = work.pop()
            cnt = len(idx)
            best = None
            if cnt > self.MAX_LEAF and depth < max_depth:
                blo, bhi = nodes_lo[m], nodes_hi[m]
                parent_area = _area(blo, bhi)
                best_cost = np.inf
                for axis in range(3):
                    a_lo = np.sort(lo[idx, axis])
                    a_hi = np.sort(hi[idx, axis])
                    cand = np.unique(np.concatenate((a_lo, a_hi)))
                    cand = cand[(cand > blo[axis]) & (cand < bhi[axis])]
                    if len(cand) == 0:
                        continue
                    if len(cand) > self.MAX_CANDIDATES:
                        cand = cand[np.linspace(0, len(cand) - 1, self.MAX_CANDIDATES).astype(np.int64)]
                    nl = np.searchsorted(a_lo, cand, side="right")
                    nr = cnt - np.searchsorted(a_hi, cand, side="left")
                    l_hi = np.tile(bhi, (len(cand), 1))
                    l_hi[:, axis] = cand
                    r_lo = np.tile(blo, (len(cand), 1))
                    r_lo[:, axis] = cand
                    cost = _area(blo, l_hi) * nl + _area(r_lo, bhi) * nr
                    i = int(np.argmin(cost))
                    if cost[i] < best_cost:
                        best_cost = float(cost[i])
                        best = (axis, float(cand[i]))
                if best is not None and parent_area > 0:
                    if self.TRAVERSAL_COST + best_cost / parent_area >= cnt:
                        best = None
            if best is None:
                leaf_of[m] = len(leaves)
                leaves.append(self.items[idx])
                continue
            axis, plane = best
            left = idx[lo[idx, axis] <= plane]
            right = idx[hi[idx, axis] >= plane]
            lhi = nodes_hi[m].copy()
            lhi[axis] = plane
            rlo = nodes_lo[m].copy()
            rlo[axis] = plane
            ids = []
            for clo, chi, part in ((nodes_lo[m], lhi, left), (rlo, nodes_hi[m], right)):
                nodes_lo.append(clo)
                nodes_hi.append(chi)
                children.append([-1, -1])
                leaf_of.append(-1)
                ids.append(len(nodes_lo) - 1)
                work.append((ids[-1], part, depth + 1))
            children[m] = ids
        self._finish_tree(nodes_lo, nodes_hi, children, leaf_of, leaves)


# ======================================================================= grid
class _GridWalk:
    """3D-DDA (Amanatides & Woo) through the grid's cells, one cell per active ray and
    step; the next-boundary t is recomputed from the cell index each step (no drift)."""

    def __init__(self, g: "Grid", o, d, limit):
        self.g = g
        self.o = o
        self.inv = _inverse(d)
        tn, tf = _slab(g.lo, g.hi, o, self.inv)
        self.tend = np.minimum(tf, limit)
        ok = tn <= self.tend
        self.tcur = np.where(ok, tn, 0.0)  # where the ray enters its current cell
        p = o + self.tcur[:, None] * d
        self.cell = np.clip(np.floor((p - g.lo) / g.h), 0, g.res - 1).astype(np.int64)
        self.step_dir = np.where(d > 0, 1, np.where(d < 0, -1, 0)).astype(np.int64)
        self.done = ~ok

    def step(self, rows, limit):
        g = self.g
        near = self.tcur[rows] <= limit
        self.done[rows[~near]] = True
        rows, limit = rows[near], limit[near]
        cell = self.cell[rows]
        flat = (cell[:, 0] * g.res[1] + cell[:, 1]) * g.res[2] + cell[:, 2]
        nonempty = g.leaf_start[flat + 1] > g.leaf_start[flat]
        out_r, out_l = rows[nonempty], flat[nonempty]
        # the next boundary on each axis, then move to the nearest
        sd = self.step_dir[rows]
        edge = g.lo + (cell + (sd > 0)) * g.h
        with np.errstate(invalid="ignore"):
            tnext = (edge - self.o[rows]) * self.inv[rows]
        tnext = np.where(sd == 0, np.inf, tnext)
        axis = np.argmin(tnext, axis=1)
        i = np.arange(len(rows))
        t_enter = tnext[i, axis]
        cell[i, axis] += sd[i, axis]
        self.cell[rows] = cell
        self.tcur[rows] = t_enter
        inside = np.all((cell >= 0) & (cell < g.res), axis=1)
        stop = ~inside | ~(t_enter <= np.minimum(self.tend[rows], limit))
        self.done[rows[stop]] = True
        return out_r, out_l


class Grid(Accel):
    """Uniform grid over the items' bounds, about ``DENSITY`` cells per shape (cubical
    cells, at most ``MAX_RES`` a side); a shape goes into every cell its padded box
    touches."""

    kind = "grid"
    traversed = True
    duplicates = True
    DENSITY = 2.0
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
        cells = int(self.res.prod()) if len(self.items) else 0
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
