"""Bounding volume hierarchy: binary, each split by the surface-area heuristic."""
from __future__ import annotations

import numpy as np

from ..kernels.jit import jit
from .tree import BoxTree


class BVH(BoxTree):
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
