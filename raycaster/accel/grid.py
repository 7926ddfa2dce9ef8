"""Uniform grid of cubical cells over the items' bounds."""
from __future__ import annotations

import numpy as np

from ..kernels import walk
from .base import Accel


class Grid(Accel):
    """Uniform grid over the items' bounds, about ``DENSITY`` cells per shape (cubical
    cells, at most ``MAX_RES`` a side); a shape goes into every cell its padded box
    touches. ``lo``, ``hi``, ``h`` (3,): the grid's bounds and cell size, ``res`` (3,)
    cells per axis; cell (i, j, k) is leaf (i·res1 + j)·res2 + k."""

    kind = "grid"
    traversed = True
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

    def _walk_record(self) -> walk.Structure:
        """A grid walked cell by cell (3D-DDA)."""
        return walk.record(walk.GRID, self.unbounded, leaf_start=self.leaf_start, leaf_items=self.leaf_items,
                           grid_lo=self.lo, grid_hi=self.hi, grid_h=self.h, grid_res=self.res)

    def describe(self) -> str:
        filled = int(np.count_nonzero(np.diff(self.leaf_start))) if len(self.items) else 0
        return (f"{super().describe()}; {'×'.join(str(int(r)) for r in self.res) if len(self.items) else '0'} "
                f"cells ({filled} filled), {len(self.leaf_items)} references")
