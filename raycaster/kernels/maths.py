"""``power``: x**y by the C library's ``pow``, for the kernels and the numpy path alike.

numpy's ``power`` is not the C library's on every machine: on CPUs with AVX-512 numpy
evaluates it with its own vector code, which differs from ``pow`` in the last bit for
about one value in twenty (measured: 106,000 of 2,000,000 values in [0, 1) for
exponents 3 to 100; up to 0.69 ulp from the exact value against 0.51 for ``pow``). A
compiled kernel can only call ``pow``, so the numpy path raises to powers through
``power`` too, and both give the same colours on every machine.
"""
from __future__ import annotations

import math

import numpy as np

from .jit import jit


@jit
def _power(x, y, out):  # pragma: no cover - compiled
    for i in range(len(x)):
        out[i] = math.pow(x[i], y[i])


def power(x, y) -> np.ndarray:
    """x**y elementwise (broadcasting) in float64 by the C library's ``pow``."""
    x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    out = np.empty(x.shape)
    if out.size:
        _power(np.ascontiguousarray(x).reshape(-1), np.ascontiguousarray(y).reshape(-1), out.reshape(-1))
    return out
