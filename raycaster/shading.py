"""GetColor's constants and array helpers: the display modes, the shadow-ray offsets,
8 bits as ``rint(255·clamp(c, 0, 1))`` (round half to even), sRGB and the depth grey.
The per-pixel colour itself (Phong with every light and its
shadow rays) is computed in the tile kernel, ``raycaster.kernels.tile``; the 8 bits, sRGB and the
shadow-ray offsets are defined beside it (``kernels.colour``, ``kernels.records``).
"""
from __future__ import annotations

import numpy as np

from .choices import MODES
from .kernels.colour import srgb_encode, to_u8  # noqa: F401 (the kernels' tables are made of them)
from .kernels.records import MESH_OFFSET, SHAPE_OFFSET  # noqa: F401 (the shadow-ray offsets)


def check_mode(mode: str) -> str:
    if mode not in MODES:
        raise ValueError(f"unknown display mode {mode!r}: choose one of {', '.join(MODES)}")
    return mode


def depth_grey(t: np.ndarray, tmin: float, tmax: float) -> np.ndarray:
    """uint8 grey of depth: rint(255·(tmax − t)/(tmax − tmin)) at hits (255 where
    tmax = tmin), 0 at misses (t = inf)."""
    hit = np.isfinite(t)
    g = np.zeros(t.shape, dtype=np.uint8)
    if tmax > tmin:
        g[hit] = np.rint(255.0 * (tmax - t[hit]) / (tmax - tmin)).astype(np.uint8)
    else:
        g[hit] = 255
    return g
