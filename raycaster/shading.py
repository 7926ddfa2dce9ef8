"""GetColor's constants and array helpers: the display modes, the shadow-ray offsets,
8 bits as ``rint(255·clamp(c, 0, 1))`` (round half to even), sRGB, the id colours
and the depth grey. The per-pixel colour itself (Phong with every light and its
shadow rays) is computed in the tile kernel, ``raycaster.kernels.tile``.
"""
from __future__ import annotations

import numpy as np

MODES = ("shaded", "flat", "normals", "depth", "ids")

# Shadow-ray origins are offset along the geometric normal by an amount that scales
# with the magnitudes involved (Ray Tracing Gems ch. 6): the error of a hit point is
# a few ulps of |origin| + |point| + t in the precision that computed it.
MESH_OFFSET = 2.0 ** -16    # hits computed by Embree in float32 (2^7 float32 ulps)
SHAPE_OFFSET = 2.0 ** -40   # hits computed here in float64 (2^12 float64 ulps)


def check_mode(mode: str) -> str:
    if mode not in MODES:
        raise ValueError(f"unknown display mode {mode!r}: choose one of {', '.join(MODES)}")
    return mode


def to_u8(c: np.ndarray) -> np.ndarray:
    """float colour -> uint8 as rint(255·clamp(c, 0, 1))."""
    return np.rint(255.0 * np.clip(c, 0.0, 1.0)).astype(np.uint8)


def srgb_encode(c: np.ndarray) -> np.ndarray:
    """Linear [0, 1] -> sRGB-encoded [0, 1]."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(np.maximum(c, 0.0031308), 1.0 / 2.4) - 0.055)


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
