"""What every structure shares: the shapes as boxes (bounded items in the structure,
unbounded rows outside it), the padding of the item boxes, and the leaves in CSR form.

A structure holds table rows, never Shape objects: row k is shape k of the arrays it
was built from (``Scene.shapes``' order, the rows of the scene's ``ShapeTable``).
"""
from __future__ import annotations

import time

import numpy as np

#: relative slack of pruning: item boxes are padded by REL_SLACK × the scene's size, and
#: the walks widen every comparison against the best t by it, so that rounding can only
#: add shape tests, never drop one
REL_SLACK = 1e-9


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

    Attributes the walks read (``kernels.walk.structure``): ``count`` (S), ``unbounded``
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
        bounded = np.isfinite(lo).all(axis=1) & np.isfinite(hi).all(axis=1)
        self.unbounded = np.flatnonzero(~bounded)
        self.items = np.flatnonzero(bounded)  # the row of each item in the structure
        if len(self.items):
            ilo, ihi = lo[self.items], hi[self.items]
            scale = float(max(np.abs(ilo).max(), np.abs(ihi).max()) + (ihi - ilo).max())
            pad = REL_SLACK * scale + 1e-300
            self.item_lo, self.item_hi = ilo - pad, ihi + pad
            self.scale = scale
        else:
            self.item_lo = self.item_hi = np.empty((0, 3))
            self.scale = 1.0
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

    def describe(self) -> str:
        return f"{self.kind}: {len(self.items)} bounded + {len(self.unbounded)} unbounded shapes"
