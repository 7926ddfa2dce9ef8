"""Octree over the items' bounding cube."""
from __future__ import annotations

import numpy as np

from .tree import BoxTree


class Octree(BoxTree):
    """Octree over the items' bounding cube: a node splits at its centre into eight
    while it holds more than ``MAX_LEAF`` shapes, up to ``MAX_DEPTH`` levels; a shape
    goes into every child its (padded) box touches. Built level by level, vectorised."""

    kind = "octree"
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
        leaf_nodes, leaf_counts, leaf_items = [], [], []  # per level, the leaves in node order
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
            # Once a split copies its shapes into many children (cells down to the
            # shapes' size, or shapes all straddling the centre) splitting again only
            # multiplies references: those children are leaves.
            leaf = ((cnt <= self.MAX_LEAF) | (depth >= self.MAX_DEPTH)
                    | (parent_refs > self.MAX_COPIES * parent_cnt))
            leaf_nodes.append(ids[leaf])
            leaf_counts.append(cnt[leaf])
            keep = ~leaf[pn]
            leaf_items.append(self.items[pi[~keep]])  # grouped by node, as pn is sorted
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
        leaf_nodes = np.concatenate(leaf_nodes)
        leaf_of = np.full(total, -1, dtype=np.int64)
        leaf_of[leaf_nodes] = np.arange(len(leaf_nodes))
        leaf_start = np.concatenate(([0], np.cumsum(np.concatenate(leaf_counts))))
        self._finish_tree(np.concatenate(box_lo), np.concatenate(box_hi), children, leaf_of, leaf_start,
                          np.concatenate(leaf_items))
