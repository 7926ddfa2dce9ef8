"""The primary ray of an image position, operation for operation as
``Camera.directions`` computes it (so the kernels' rays are ``Camera.directions``' bit
for bit), relative to the scene centre.

The per-view constants are one float64 array ``cam`` (``camera_constants``) and the
column table ``a_tab``: the horizontal coordinate of every pixel centre, looked up
instead of divided per ray.
"""
from __future__ import annotations

import math

import numpy as np

from .jit import helper, kernel

# the entries of ``cam``
W, H, TX, TY = 0, 1, 2, 3
RIGHT, UP, TOWARDS, EYE = 4, 7, 10, 13


def camera_constants(camera, width: int, height: int, eye) -> np.ndarray:
    """(16,) float64: W, H, tan Θ, tan Θy, right, up, towards, and the eye in the
    scene's centred coordinates."""
    tx, ty = camera.tan_half_angles(width, height)
    return np.concatenate([[float(width), float(height), tx, ty], camera.right, camera.up,
                           camera.towards, np.asarray(eye, dtype=np.float64)])


def column_table(width: int, tx: float) -> np.ndarray:
    """(W,) float64: Camera.directions' horizontal coordinate a = (2x/W − 1)·tanΘ at
    the pixel centres x = i + 0.5, by the same operations."""
    x = np.arange(width, dtype=np.float64) + 0.5
    return (2.0 * x / float(width) - 1.0) * tx


@helper
def row_coordinate(y, cam):  # pragma: no cover - compiled
    """b = (1 − 2y/H)·tanΘy of an image row position y."""
    return (1.0 - 2.0 * y / cam[H]) * cam[TY]


@helper
def column_coordinate(x, cam, a_tab):  # pragma: no cover - compiled
    """a = (2x/W − 1)·tanΘ of an image column position x (by table at pixel centres)."""
    if x >= 0.0 and x < cam[W] and x == math.floor(x) + 0.5:
        return a_tab[np.int64(x)]
    return (2.0 * x / cam[W] - 1.0) * cam[TX]


@helper
def direction(a, b, cam):  # pragma: no cover - compiled
    """The unit direction (d0, d1, d2) of view-plane coordinates a, b (the basis is
    orthonormal, so |D|² = 1 + a² + b²)."""
    inv = 1.0 / math.sqrt(1.0 + a * a + b * b)
    d0 = (cam[TOWARDS] + a * cam[RIGHT] + b * cam[UP]) * inv
    d1 = (cam[TOWARDS + 1] + a * cam[RIGHT + 1] + b * cam[UP + 1]) * inv
    d2 = (cam[TOWARDS + 2] + a * cam[RIGHT + 2] + b * cam[UP + 2]) * inv
    return d0, d1, d2


@kernel
def directions(x, y, cam, a_tab, out, out32):  # pragma: no cover - compiled
    """The directions of samples (x[i], y[i]) into (N, 3) float64 ``out`` and their
    float32 cast ``out32`` (for tests and tools; the tile kernel makes its own)."""
    for i in range(len(x)):
        d0, d1, d2 = direction(column_coordinate(x[i], cam, a_tab), row_coordinate(y[i], cam), cam)
        out[i, 0] = d0
        out[i, 1] = d1
        out[i, 2] = d2
        out32[i, 0] = np.float32(d0)
        out32[i, 1] = np.float32(d1)
        out32[i, 2] = np.float32(d2)
