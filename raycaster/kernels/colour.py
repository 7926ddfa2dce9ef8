"""Colour in the kernels: 8 bits as ``rint(255·clamp(c, 0, 1))``, and sRGB by a table
of the formula's exact 8-bit thresholds.
"""
from __future__ import annotations

import numpy as np

from .jit import helper
from .maths import greater, lesser


def to_u8(c: np.ndarray) -> np.ndarray:
    """float colour -> uint8 as rint(255·clamp(c, 0, 1))."""
    return np.rint(255.0 * np.clip(c, 0.0, 1.0)).astype(np.uint8)


def srgb_encode(c: np.ndarray) -> np.ndarray:
    """Linear [0, 1] -> sRGB-encoded [0, 1]."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(np.maximum(c, 0.0031308), 1.0 / 2.4) - 0.055)


def _srgb_thresholds() -> np.ndarray:
    """(257,) float64: entry k (1..255) is the least float64 c whose shaded 8-bit value
    ``to_u8(srgb_encode(clip(c, 0, 1)))`` is at least k, found by bisection on the bit
    patterns of the non-negative doubles with the functions above; entry 0 is
    −inf and entry 256 +inf (sentinels). The table lookup is therefore that formula
    exactly, given that it never decreases (tests/test_kernels.py checks)."""
    k = np.arange(1, 256)
    lo = np.full(255, np.float64(0.0).view(np.int64))
    hi = np.full(255, np.float64(1.0).view(np.int64))
    while np.any(hi - lo > 1):
        mid = (lo + hi) // 2
        ok = to_u8(srgb_encode(np.clip(mid.view(np.float64), 0.0, 1.0))) >= k
        hi = np.where(ok, mid, hi)
        lo = np.where(ok, lo, mid)
    return np.concatenate([[-np.inf], hi.view(np.float64), [np.inf]])


#: bins of [0, 1] for the first guess of the sRGB lookup: fine enough that a bin
#: holds at most one threshold (the steepest step, 1/(12.92·255), is wider than 1/4096)
BINS = 4096
SRGB_THRESHOLDS = _srgb_thresholds()
SRGB_GUESS = (np.searchsorted(SRGB_THRESHOLDS, np.arange(BINS + 1) / BINS, side="right") - 1).astype(np.uint8)


@helper
def srgb_u8(c, thresholds, guess):  # pragma: no cover - compiled
    """``to_u8(srgb_encode(clip(c, 0, 1)))`` of a float64 linear colour, by table."""
    c = lesser(greater(c, 0.0), 1.0)
    if c != c:  # NaN: the formula gives 0 (rint(NaN) casts to 0); keeps the index in bounds
        c = 0.0
    k = np.int64(guess[np.int64(c * 4096.0)])
    while c >= thresholds[k + 1]:
        k += 1
    return np.uint8(k)


@helper
def u8(c):  # pragma: no cover - compiled
    """``to_u8(c)`` of one float64."""
    return np.uint8(np.rint(255.0 * lesser(greater(c, 0.0), 1.0)))
