"""GetColor's constants and array helpers: the display modes, the shadow-ray offsets,
8 bits as ``rint(255·clamp(c, 0, 1))`` (round half to even), sRGB, the id colours
and the depth grey. The per-pixel colour itself (Phong with every light and its
shadow rays) is computed in the tile kernel, ``raycaster.kernels.tile``; the 8 bits, sRGB and the
shadow-ray offsets are defined beside it (``kernels.colour``, ``kernels.records``).
"""
from __future__ import annotations

import numpy as np

from .kernels.colour import srgb_encode, to_u8  # noqa: F401 (the kernels' tables are made of them)
from .kernels.records import MESH_OFFSET, SHAPE_OFFSET  # noqa: F401 (the shadow-ray offsets)

MODES = ("shaded", "flat", "normals", "depth", "ids", "uv")


def check_mode(mode: str) -> str:
    if mode not in MODES:
        raise ValueError(f"unknown display mode {mode!r}: choose one of {', '.join(MODES)}")
    return mode


def id_colors(ids: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 colour of primitive ids: the low 24 bits of (k + 1)·0x9E3779B1."""
    h = ((np.asarray(ids, dtype=np.int64) + 1) * 0x9E3779B1) & 0xFFFFFF
    out = np.empty(h.shape + (3,), dtype=np.uint8)
    out[..., 0] = (h >> 16) & 0xFF
    out[..., 1] = (h >> 8) & 0xFF
    out[..., 2] = h & 0xFF
    return out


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


def shadow_offset(o, p, t, precision_scale) -> np.ndarray:
    """Offset distance for rays leaving points p (N, 3) found from origins o at t."""
    po = np.max(np.abs(p), axis=1)
    oo = np.max(np.abs(o), axis=-1) if np.ndim(o) == 2 else float(np.max(np.abs(o)))
    return precision_scale * (po + oo + t)
