"""The tree of boxes that the BVH, the octree and the BSP (kd) tree are built as."""
from __future__ import annotations

import numpy as np

from ..kernels import walk
from ..kernels.jit import interpreted, jit
from .base import Accel


class BoxTree(Accel):
    """A tree of boxes: ``node_lo``/``node_hi`` (M, 3), ``children`` (M, A) (−1 none),
    ``node_leaf`` (M,) (leaf index, or −1 for an inner or empty node); node 0 is the
    root and every child comes after its parent. ``depth`` is the number of levels below
    the root and ``stack_depth`` the entries an ordered walk's stack may need."""

    traversed = True

    def _finish_ranges(self, lo, hi, children, leaf_a, leaf_b, refs) -> None:
        """The tree from a builder's arrays: node boxes, children, each node's item range
        [a, b) in ``refs`` (item indices) or a = −1 for an inner node."""
        self._set_tree(lo, hi, children, *interpreted(csr_leaves, len(refs))(leaf_a, leaf_b, refs, self.items))

    def _finish_tree(self, lo, hi, children, leaf_of, leaf_start, leaf_items) -> None:
        """The tree from node boxes, children, each node's leaf (−1 for inner nodes) and
        the leaves in CSR form (table rows)."""
        leaf_start = np.asarray(leaf_start, dtype=np.int64)
        # an empty leaf is never worth reaching: a childless inner node, which the walks pass by
        leaf_of = np.asarray(leaf_of, dtype=np.int64).copy()
        at = leaf_of >= 0
        empty = np.zeros(len(leaf_of), dtype=bool)
        empty[at] = leaf_start[leaf_of[at] + 1] == leaf_start[leaf_of[at]]
        leaf_of[empty] = -1
        self._set_tree(lo, hi, children, leaf_of, leaf_start, leaf_items)

    def _set_tree(self, lo, hi, children, node_leaf, leaf_start, leaf_items) -> None:
        self.node_lo = np.ascontiguousarray(lo, dtype=np.float64).reshape(-1, 3)
        self.node_hi = np.ascontiguousarray(hi, dtype=np.float64).reshape(-1, 3)
        self.children = np.ascontiguousarray(children, dtype=np.int64).reshape(len(self.node_lo), -1)
        self.node_leaf = np.ascontiguousarray(node_leaf, dtype=np.int64)
        self.leaf_start = np.ascontiguousarray(leaf_start, dtype=np.int64)
        self.leaf_items = np.ascontiguousarray(leaf_items, dtype=np.int64)
        self.depth = int(interpreted(_depth, len(self.children))(self.children))
        self.stack_depth = self.depth * (self.children.shape[1] - 1) + 2

    def _walk_record(self) -> walk.Structure:
        """A tree walked by boxes, packed a row per visit (``kernels.walk.packed_tree``);
        a row's visit stacks at most A − 1 more entries, a path has at most depth + 1
        rows (one level more than the tree's: the row of the root)."""
        tree_f, tree_i, arity = walk.packed_tree(self.node_lo, self.node_hi, self.children, self.node_leaf)
        return walk.record(walk.TREE, self.unbounded, (self.depth + 1) * (arity - 1) + 2, arity,
                           leaf_start=self.leaf_start, leaf_items=self.leaf_items, tree_f=tree_f, tree_i=tree_i)

    def describe(self) -> str:
        return (f"{super().describe()}; {len(self.node_lo)} nodes, {len(self.leaf_start) - 1} leaves, "
                f"depth {self.depth}, {len(self.leaf_items)} references")


@jit
def csr_leaves(leaf_a, leaf_b, refs, items):
    """(node_leaf (M,), leaf_start, leaf_items) from each node's range [a, b) in ``refs``
    (a = −1 for an inner node): the leaves numbered in node order, an empty range no
    leaf (−1), and the leaves' items as table rows (``items[refs[...]]``)."""
    m = leaf_a.shape[0]
    node_leaf = -np.ones(m, np.int64)
    leaves = 0
    total = 0
    for j in range(m):
        if leaf_a[j] >= 0 and leaf_b[j] > leaf_a[j]:
            node_leaf[j] = leaves
            leaves += 1
            total += leaf_b[j] - leaf_a[j]
    leaf_start = np.zeros(leaves + 1, np.int64)
    leaf_items = np.empty(total, np.int64)
    k = 0
    for j in range(m):
        if node_leaf[j] >= 0:
            for i in range(leaf_a[j], leaf_b[j]):
                leaf_items[k] = items[refs[i]]
                k += 1
            leaf_start[node_leaf[j] + 1] = k
    return node_leaf, leaf_start, leaf_items


@jit
def _depth(children):
    """Levels below the root (every child's index above its parent's)."""
    level = np.zeros(children.shape[0], np.int64)
    deepest = 0
    for j in range(children.shape[0]):
        for c in range(children.shape[1]):
            k = children[j, c]
            if k >= 0:
                level[k] = level[j] + 1
                deepest = max(deepest, level[k])
    return deepest
