"""Bounding volume hierarchy: binary, each split by the binned surface-area heuristic."""
from __future__ import annotations

import numpy as np

from ..kernels.jit import interpreted, jit
from .tree import BoxTree


class BVH(BoxTree):
    """Bounding volume hierarchy, binary, split by the surface-area heuristic over
    ``BINS`` equal slices of the centroids' extent on each axis; a node with more than
    ``MAX_LEAF`` shapes always splits, a smaller one where SAH says the split pays.
    Shapes whose centroids coincide are split in halves by count."""

    kind = "bvh"
    MAX_LEAF = 8
    #: cost of a node visit relative to one shape test in the SAH. Measured through the
    #: compiled walk (100,000 spheres, primary + shadow rays per CPU second): 0.2 with
    #: leaves of one shape, 0.75 (a cube of spheres) and 4.10 (spheres on a ground
    #: plane) Mrays/s; 4 with leaves up to 8: 0.81 and 4.27, and a quarter of the nodes.
    #: Against the four-wide walk (kernels.walk), one thread, 640×360, min of 3,
    #: alternating in one process: 2 instead of 4 takes the cube of 100,000 spheres from
    #: 0.340 to 0.307 s, of 1,000 from 0.073 to 0.067 s, the ground plane's 100,000 from
    #: 0.099 to 0.095 s (leaves of up to 4 and cost 2: 0.304, 0.067, 0.099)
    TRAVERSAL_COST = 2.0
    BINS = 32

    def _build(self):
        build = interpreted(_bvh_build, len(self.item_lo))
        self._finish_ranges(*build(self.item_lo, self.item_hi, self.MAX_LEAF, self.TRAVERSAL_COST, self.BINS))


@jit(inline="always")
def _half_area(lo0, lo1, lo2, hi0, hi1, hi2):
    e0 = max(hi0 - lo0, 0.0)
    e1 = max(hi1 - lo1, 0.0)
    e2 = max(hi2 - lo2, 0.0)
    return e0 * e1 + e1 * e2 + e2 * e0


@jit(error_model="numpy")
def _bvh_build(lo, hi, max_leaf, trav_cost, bins):
    """Binary BVH by binned SAH, top-down with a stack.

    The items' boxes and centroids are copied and kept in node order: a node's items
    are the rows [a, b), partitioned in place when it splits, so that every pass reads
    them in sequence. Per node, one pass finds the centroids' extent and one bins the
    centroids on each axis (count and box per bin); a sweep over the bins costs the
    planes between them, a third pass partitions the rows, and the children's boxes are
    unions of bins. Returns node boxes (M, 3) twice, children (M, 2) (−1 for leaves),
    each node's item range [a, b) in the returned item order (a = −1 for inner nodes)
    and that order."""
    n = lo.shape[0]
    cap = 2 * n
    nlo = np.empty((cap, 3))
    nhi = np.empty((cap, 3))
    child = -np.ones((cap, 2), np.int64)
    leaf_a = -np.ones(cap, np.int64)
    leaf_b = np.zeros(cap, np.int64)
    order = np.arange(n)
    blo = lo.copy()
    bhi = hi.copy()
    cen = np.empty((n, 3))
    for i in range(n):
        for q in range(3):
            cen[i, q] = lo[i, q] + hi[i, q]
    bin_n = np.zeros((3, bins), np.int64)
    bin_lo = np.empty((3, bins, 3))
    bin_hi = np.empty((3, bins, 3))
    right_a = np.empty(bins)
    right_n = np.empty(bins, np.int64)
    cmin = np.empty(3)
    scale = np.empty(3)
    for q in range(3):
        nlo[0, q] = np.inf
        nhi[0, q] = -np.inf
    for i in range(n):
        for q in range(3):
            nlo[0, q] = min(nlo[0, q], lo[i, q])
            nhi[0, q] = max(nhi[0, q], hi[i, q])
    stack = np.empty((128, 3), np.int64)  # node, a, b; a node's box is set when its parent splits
    stack[0, 0], stack[0, 1], stack[0, 2] = 0, 0, n
    top = 1
    m = 1
    while top > 0:
        top -= 1
        node, a, b = stack[top, 0], stack[top, 1], stack[top, 2]
        cnt = b - a
        if cnt <= 1:
            leaf_a[node] = a
            leaf_b[node] = b
            continue
        c0l = c1l = c2l = np.inf
        c0h = c1h = c2h = -np.inf
        for i in range(a, b):
            c0l, c0h = min(c0l, cen[i, 0]), max(c0h, cen[i, 0])
            c1l, c1h = min(c1l, cen[i, 1]), max(c1h, cen[i, 1])
            c2l, c2h = min(c2l, cen[i, 2]), max(c2h, cen[i, 2])
        cmin[0], cmin[1], cmin[2] = c0l, c1l, c2l
        nb = min(bins, 2 * cnt)  # a small node: fewer bins, each costing as much as an item
        scale[0] = nb * (1 - 1e-9) / (c0h - c0l) if c0h > c0l else 0.0
        scale[1] = nb * (1 - 1e-9) / (c1h - c1l) if c1h > c1l else 0.0
        scale[2] = nb * (1 - 1e-9) / (c2h - c2l) if c2h > c2l else 0.0
        best = np.inf
        best_k = -1
        best_ax = 0
        if scale[0] > 0 or scale[1] > 0 or scale[2] > 0:
            for ax in range(3):
                for k in range(nb):
                    bin_n[ax, k] = 0
                    for q in range(3):
                        bin_lo[ax, k, q] = np.inf
                        bin_hi[ax, k, q] = -np.inf
            for i in range(a, b):
                l0, l1, l2 = blo[i, 0], blo[i, 1], blo[i, 2]
                h0, h1, h2 = bhi[i, 0], bhi[i, 1], bhi[i, 2]
                for ax in range(3):
                    k = min(int((cen[i, ax] - cmin[ax]) * scale[ax]), nb - 1)
                    bin_n[ax, k] += 1
                    bin_lo[ax, k, 0] = min(bin_lo[ax, k, 0], l0)
                    bin_lo[ax, k, 1] = min(bin_lo[ax, k, 1], l1)
                    bin_lo[ax, k, 2] = min(bin_lo[ax, k, 2], l2)
                    bin_hi[ax, k, 0] = max(bin_hi[ax, k, 0], h0)
                    bin_hi[ax, k, 1] = max(bin_hi[ax, k, 1], h1)
                    bin_hi[ax, k, 2] = max(bin_hi[ax, k, 2], h2)
            for ax in range(3):
                if scale[ax] == 0.0:
                    continue
                r0l = r1l = r2l = np.inf
                r0h = r1h = r2h = -np.inf
                rn = 0
                for k in range(nb - 1, 0, -1):  # bins k.. right of the plane before bin k
                    rn += bin_n[ax, k]
                    r0l, r0h = min(r0l, bin_lo[ax, k, 0]), max(r0h, bin_hi[ax, k, 0])
                    r1l, r1h = min(r1l, bin_lo[ax, k, 1]), max(r1h, bin_hi[ax, k, 1])
                    r2l, r2h = min(r2l, bin_lo[ax, k, 2]), max(r2h, bin_hi[ax, k, 2])
                    right_n[k] = rn
                    right_a[k] = _half_area(r0l, r1l, r2l, r0h, r1h, r2h)
                l0l = l1l = l2l = np.inf
                l0h = l1h = l2h = -np.inf
                ln = 0
                for k in range(1, nb):
                    ln += bin_n[ax, k - 1]
                    l0l, l0h = min(l0l, bin_lo[ax, k - 1, 0]), max(l0h, bin_hi[ax, k - 1, 0])
                    l1l, l1h = min(l1l, bin_lo[ax, k - 1, 1]), max(l1h, bin_hi[ax, k - 1, 1])
                    l2l, l2h = min(l2l, bin_lo[ax, k - 1, 2]), max(l2h, bin_hi[ax, k - 1, 2])
                    if ln == 0 or right_n[k] == 0:
                        continue
                    cost = _half_area(l0l, l1l, l2l, l0h, l1h, l2h) * ln + right_a[k] * right_n[k]
                    if cost < best:
                        best = cost
                        best_k = k
                        best_ax = ax
        parent = _half_area(nlo[node, 0], nlo[node, 1], nlo[node, 2], nhi[node, 0], nhi[node, 1], nhi[node, 2])
        if best_k > 0:
            if not (cnt > max_leaf or (parent > 0 and trav_cost + best / parent < cnt)):
                leaf_a[node] = a
                leaf_b[node] = b
                continue
            # partition [a, b): the items of bins below best_k first
            ax = best_ax
            i = a
            j = b - 1
            while i <= j:
                if min(int((cen[i, ax] - cmin[ax]) * scale[ax]), nb - 1) < best_k:
                    i += 1
                else:
                    order[i], order[j] = order[j], order[i]
                    for q in range(3):
                        blo[i, q], blo[j, q] = blo[j, q], blo[i, q]
                        bhi[i, q], bhi[j, q] = bhi[j, q], bhi[i, q]
                        cen[i, q], cen[j, q] = cen[j, q], cen[i, q]
                    j -= 1
            mid = i
            for c in range(2):  # the children's boxes: unions of their bins
                for q in range(3):
                    nlo[m + c, q] = np.inf
                    nhi[m + c, q] = -np.inf
                for k in range(0 if c == 0 else best_k, best_k if c == 0 else nb):
                    for q in range(3):
                        nlo[m + c, q] = min(nlo[m + c, q], bin_lo[ax, k, q])
                        nhi[m + c, q] = max(nhi[m + c, q], bin_hi[ax, k, q])
        elif cnt > max_leaf:  # every centroid the same: halves by count
            mid = a + cnt // 2
            for c in range(2):
                for q in range(3):
                    nlo[m + c, q] = np.inf
                    nhi[m + c, q] = -np.inf
                for i in range(a if c == 0 else mid, mid if c == 0 else b):
                    for q in range(3):
                        nlo[m + c, q] = min(nlo[m + c, q], blo[i, q])
                        nhi[m + c, q] = max(nhi[m + c, q], bhi[i, q])
        else:
            leaf_a[node] = a
            leaf_b[node] = b
            continue
        child[node, 0] = m
        child[node, 1] = m + 1
        if top + 2 > stack.shape[0]:
            grown = np.empty((2 * stack.shape[0], 3), np.int64)
            for r in range(top):  # a loop, not a slice copy: that compiles a shape-mismatch error path
                for q in range(3):
                    grown[r, q] = stack[r, q]
            stack = grown
        stack[top, 0], stack[top, 1], stack[top, 2] = m + 1, mid, b
        stack[top + 1, 0], stack[top + 1, 1], stack[top + 1, 2] = m, a, mid
        top += 2
        m += 2
    return nlo[:m], nhi[:m], child[:m], leaf_a[:m], leaf_b[:m], order
