"""What every structure shares: the shapes as boxes (bounded items in the structure,
unbounded rows outside it), the padding of the item boxes, and the leaves in CSR form.

A structure holds table rows, never Shape objects: row k is shape k of the arrays it
was built from (``Scene.shapes``' order, the rows of the scene's ``ShapeTable``).
"""
from __future__ import annotations

import time

import numpy as np

from ..kernels import walk
from ..kernels.jit import interpreted, jit
from ..kernels.walk import REL_SLACK  # item boxes padded by it; the walks widen their comparisons by it


def check_boxes(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """``lo``, ``hi`` as C-contiguous float64 (S, 3) arrays, or a ValueError naming the
    shapes that do not fit."""
    lo = np.ascontiguousarray(lo, dtype=np.float64)
    hi = np.ascontiguousarray(hi, dtype=np.float64)
    if lo.ndim != 2 or lo.shape[1:] != (3,) or hi.shape != lo.shape:
        raise ValueError(f"accel: boxes must be lo (S, 3) and hi (S, 3), got {lo.shape} and {hi.shape}")
    return lo, hi


class Accel:
    """An acceleration structure over boxes (base class: ``none``, no structure: the
    walks test every row on every ray).

    Parameters
    ----------
    lo, hi : (S, 3) float64, the box of each shape (row k = table row k); a row with a
        non-finite coordinate is an unbounded shape (a plane), kept out of the structure
        and tested on every ray.

    Attributes the walks read (through ``walk_record``): ``count`` (S), ``unbounded``
    (U,) int64 rows outside the structure, ``items`` (I,) int64 rows inside it, and the
    leaves in CSR form: leaf j holds rows ``leaf_items[leaf_start[j]:leaf_start[j + 1]]``.
    ``build_seconds`` is the build's wall time.
    """

    kind = "none"
    #: whether the walks go through the structure (False: every row on every ray)
    traversed = False

    def __init__(self, lo, hi):
        start = time.perf_counter()
        lo, hi = check_boxes(lo, hi)
        self.count = len(lo)
        bounded, self.scale = interpreted(_bounded_and_scale, len(lo))(lo, hi)
        self.unbounded = np.flatnonzero(~bounded)
        self.items = np.flatnonzero(bounded)  # the row of each item in the structure
        self.item_lo, self.item_hi = interpreted(_padded, len(lo))(lo, hi, self.items, REL_SLACK * self.scale + 1e-300)
        self.leaf_start = np.zeros(1, dtype=np.int64)
        self.leaf_items = np.empty(0, dtype=np.int64)
        if len(self.items):
            self._build()
        self.build_seconds = time.perf_counter() - start

    def _build(self) -> None:
        """Set up the structure over self.item_lo/item_hi (none for the base class)."""

    def nbytes(self) -> int:
        """Bytes held by the structure's arrays."""
        return int(sum(v.nbytes for v in vars(self).values() if isinstance(v, np.ndarray)))

    def walk_record(self) -> walk.Structure:
        """The flat record the compiled walks read (``kernels.walk.Structure``): every
        row on every ray where the structure is not traversed or holds no item."""
        if not self.traversed:
            return walk.brute_force(self.count)
        if not len(self.items):
            return walk.record(walk.NONE, self.unbounded)
        return self._walk_record()

    def _walk_record(self) -> walk.Structure:
        """The record of a traversed structure holding items (each kind its own)."""
        raise NotImplementedError

    def describe(self) -> str:
        return f"{self.kind}: {len(self.items)} bounded + {len(self.unbounded)} unbounded shapes"


@jit
def _bounded_and_scale(lo, hi):
    """(bounded (S,) bool: every coordinate of the row finite, the size of the bounded
    boxes: their largest coordinate magnitude plus their largest extent; 1 for none)."""
    n = lo.shape[0]
    bounded = np.empty(n, np.bool_)
    far = 0.0
    ext = 0.0
    for i in range(n):
        ok = True
        for q in range(3):
            ok = ok and np.isfinite(lo[i, q]) and np.isfinite(hi[i, q])
        bounded[i] = ok
        if ok:
            for q in range(3):
                far = max(far, abs(lo[i, q]), abs(hi[i, q]))
                ext = max(ext, hi[i, q] - lo[i, q])
    return bounded, (far + ext) if bounded.any() else 1.0


@jit
def _padded(lo, hi, items, pad):
    """The boxes of rows ``items``, each side moved out by ``pad``."""
    out_lo = np.empty((items.shape[0], 3))
    out_hi = np.empty((items.shape[0], 3))
    for j in range(items.shape[0]):
        for q in range(3):
            out_lo[j, q] = lo[items[j], q] - pad
            out_hi[j, q] = hi[items[j], q] + pad
    return out_lo, out_hi
