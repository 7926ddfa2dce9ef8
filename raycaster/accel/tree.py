"""The tree of boxes that the BVH, the octree and the BSP (kd) tree are built as."""
from __future__ import annotations

import numpy as np

from .base import Accel


class BoxTree(Accel):
    """A tree of boxes: ``node_lo``/``node_hi`` (M, 3), ``children`` (M, A) (−1 none),
    ``node_leaf`` (M,) (leaf index, or −1 for an inner or empty node); node 0 is the
    root. ``depth`` is the number of levels below the root and ``stack_depth`` the
    entries an ordered walk's stack may need."""

    traversed = True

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
        # inner node, which the walks pass by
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
