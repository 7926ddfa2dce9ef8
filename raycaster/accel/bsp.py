"""BSP tree with axis-aligned planes (a kd-tree), each plane by the binned surface-area
heuristic."""
from __future__ import annotations

import math

import numpy as np

from ..kernels import walk
from ..kernels.jit import jit
from .tree import BoxTree


class BSP(BoxTree):
    """BSP tree with axis-aligned planes (a kd-tree), each plane chosen by the
    surface-area heuristic among ``BINS`` − 1 evenly spaced planes per axis of the node;
    a shape straddling a plane goes to both sides (closed half-spaces, so a shape
    touching the plane is on both). Walked by ray intervals against the planes
    (``split_axis``, ``split_pos`` (M,): an inner node's plane), not by boxes."""

    kind = "bsp"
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

    def _walk_record(self) -> walk.Structure:
        """A kd-tree walked by ray intervals against its planes."""
        return walk.record(walk.KD, self.unbounded, self.depth + 2, leaf_start=self.leaf_start,
                           leaf_items=self.leaf_items, node_lo=self.node_lo, node_hi=self.node_hi,
                           children=self.children, node_leaf=self.node_leaf, split_axis=self.split_axis,
                           split_pos=self.split_pos)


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
