"""Acceleration structures over the analytic shapes: BVH (SAH), uniform grid, octree and
BSP (an axis-aligned kd-tree), built as flat arrays that ``raycaster.kernels.walk``
walks per ray in compiled code.

A structure is built from boxes, one row per shape (``build_boxes(lo, hi, kind)``;
``build(shapes, kind)`` gathers the boxes of Shape objects first), and holds table
rows, never shapes: the walks read the shapes from the scene's ``ShapeTable``, row for
row. Rows with a non-finite box (planes) stay out of the structure and are tested on
every ray.

A structure only decides *which* shapes a ray meets, never the answer: every t comes
from the shape's own test, at equal t the lower primitive id wins, and pruning is
conservative (item boxes padded by ``REL_SLACK`` here, the walks' comparisons widened by
it), so every structure gives brute force's answer exactly.

One module per structure: ``base`` (the shared ``Accel``: items, unbounded rows,
padding, leaves in CSR form), ``tree`` (``BoxTree``, the tree of boxes of the next
three), ``bvh``, ``octree``, ``bsp``, ``grid``. The SAH builds are compiled with numba
(per-node Python builds took 16 s for the BVH and 19 s for the kd-tree at 100,000
spheres against 0.75 s and 0.8 s compiled); ``cache=True`` keeps them on disk.
"""
from __future__ import annotations

import numpy as np

from ..choices import ACCEL_CHOICES, ACCEL_KINDS
from .base import REL_SLACK, Accel, check_boxes
from .bsp import BSP
from .bvh import BVH
from .grid import Grid
from .octree import Octree
from .tree import BoxTree

__all__ = [
    "AUTO_KIND", "AUTO_MIN_SHAPES", "BSP", "BVH", "CHOICES", "KINDS", "REL_SLACK", "Accel", "BoxTree", "Grid",
    "Octree", "build", "build_boxes", "check_kind", "resolve_kind", "shape_boxes",
]

#: the structures, in the order the CLI and the panel list them, and ``auto``
KINDS, CHOICES = ACCEL_KINDS, ACCEL_CHOICES
#: ``auto`` tests every shape below this many bounded shapes, where a structure only adds
#: bookkeeping. Measured with shadows from two lights at 320×240 (best of 3, one run):
#: k spheres + a plane, none/bvh seconds: 2: 0.060/0.069, 4: 0.066/0.073, 8: 0.087/0.069,
#: 16: 0.155/0.070; the 12-shape showcase at 640×480: 0.81/0.47.
AUTO_MIN_SHAPES = 6
#: ``auto``'s structure above it (the fastest on the bench's scenes)
AUTO_KIND = "bvh"

_CLASSES = {"none": Accel, "bvh": BVH, "grid": Grid, "octree": Octree, "bsp": BSP}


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


def build_boxes(lo, hi, kind: str = "bvh") -> Accel:
    """The structure ``kind`` over boxes, one row per shape.

    Parameters
    ----------
    lo, hi : array_like (S, 3) float64
        The axis-aligned box of each shape in the scene's centred coordinates, row k for
        table row k (``Scene.shapes``' order). A row with any non-finite coordinate
        (±inf, NaN) is an unbounded shape: outside the structure, tested on every ray.
    kind : str
        ``none``, ``bvh``, ``grid``, ``octree`` or ``bsp``; ``auto`` picks by the number
        of bounded rows (``resolve_kind``).

    Returns
    -------
    Accel
        Flat arrays over table rows; ``walk_record()`` gives the compiled walks' record. Neither convexity
        nor primitive ids enter a structure: the walks read both from the table.
    """
    lo, hi = check_boxes(lo, hi)
    if kind == "auto":
        bounded = int(np.count_nonzero(np.isfinite(lo).all(axis=1) & np.isfinite(hi).all(axis=1)))
        kind = resolve_kind(kind, bounded)
    check_kind(kind)
    return _CLASSES[kind](lo, hi)


def shape_boxes(shapes) -> tuple[np.ndarray, np.ndarray]:
    """(lo (S, 3), hi (S, 3)) of ``Shape.bounds()`` (inf where unbounded)."""
    s = len(shapes)
    lo = np.empty((s, 3))
    hi = np.empty((s, 3))
    for k, sh in enumerate(shapes):
        lo[k], hi[k] = sh.bounds()
    return lo, hi


def build(shapes, kind: str = "bvh", ids=None) -> Accel:
    """``build_boxes`` over the boxes of ``shapes`` (Shape objects, centred coordinates).
    ``ids``, where given, must have one primitive id per shape; the structure holds
    shape rows and does not keep them (the walks take ids from the ``ShapeTable``)."""
    shapes = list(shapes)
    if ids is not None and np.size(ids) != len(shapes):
        raise ValueError(f"accel: {len(shapes)} shapes but {np.size(ids)} ids")
    return build_boxes(*shape_boxes(shapes), kind=kind)
