"""Stage 5 of the tile kernel: each lane's sample into the outputs, by the display mode's
rule — t, the primitive id and the viewer-facing normal for every mode; the id colour,
0.5·(N + 1) or the material's kd as float and 8 bits; in shaded mode the colour the
lights' stage summed, clamped, sRGB-encoded and made 8 bits by exact thresholds. A miss
writes the background (its 8 bits precomputed for the mode).
"""
from __future__ import annotations

import numpy as np

from . import colour
from .jit import helper
from .records import FLAT, IDS, NORMALS, SHADED, UV, has_rgb, has_value

INF = np.inf


@helper
def miss(i, out, opts):  # pragma: no cover - compiled
    """Output row i of a ray that hit nothing."""
    out.t[i] = INF
    out.ids[i] = -1
    for c in range(3):
        out.normals[i, c] = 0.0
        if opts.mode == UV:
            out.value[i, c] = np.nan
        elif has_value(opts.mode):
            out.value[i, c] = opts.background[c]
        if has_rgb(opts.mode):
            out.rgb[i, c] = opts.miss_rgb[c]


@helper
def uv_sample(i, k, pk, out, opts):  # pragma: no cover - compiled
    """The uv mode's row i: (u, v, 0) as float (NaN where the surface has none), and as 8
    bits (u mod 1, v mod 1, 0), the background's where it has none."""
    u = pk.uv[0, k]
    v = pk.uv[1, k]
    out.value[i, 0] = np.float32(u)
    out.value[i, 1] = np.float32(v)
    out.value[i, 2] = np.float32(0.0)
    if u == u and v == v:
        out.rgb[i, 0] = colour.u8(u % 1.0)
        out.rgb[i, 1] = colour.u8(v % 1.0)
        out.rgb[i, 2] = np.uint8(0)
    else:
        for c in range(3):
            out.rgb[i, c] = opts.miss_rgb[c]


@helper
def record(pk, n, out, opts):  # pragma: no cover - compiled
    """Lanes k < n into their output rows ``pk.dst[k]``: misses whole, hits finished in
    every mode but shaded, where the lane is marked as a hit (``pk.hit``) for the lights
    (its colour started by the surface stage)."""
    mode = opts.mode
    for k in range(n):
        i = pk.dst[k]
        pid = pk.pid[k]
        if pid < 0:
            miss(i, out, opts)
            continue
        out.t[i] = pk.t[k]
        out.ids[i] = pid
        for c in range(3):
            out.normals[i, c] = np.float32(pk.normal[c, k])
        if mode == IDS:
            h = ((pid + 1) * 0x9E3779B1) & 0xFFFFFF
            out.rgb[i, 0] = np.uint8((h >> 16) & 0xFF)
            out.rgb[i, 1] = np.uint8((h >> 8) & 0xFF)
            out.rgb[i, 2] = np.uint8(h & 0xFF)
        elif mode == NORMALS:
            for c in range(3):
                v = 0.5 * (pk.normal[c, k] + 1.0)
                out.value[i, c] = np.float32(v)
                out.rgb[i, c] = colour.u8(v)
        elif mode == FLAT:
            for c in range(3):
                out.value[i, c] = np.float32(pk.flat[c, k])
                out.rgb[i, c] = colour.u8(pk.flat[c, k])
        elif mode == SHADED:
            pk.hit[k] = True
        elif mode == UV:
            uv_sample(i, k, pk, out, opts)


@helper
def shaded(pk, n, out, opts):  # pragma: no cover - compiled
    """The summed colour of the lit lanes k < n into their rows: float, and 8 bits
    through sRGB."""
    for k in range(n):
        if pk.hit[k]:
            i = pk.dst[k]
            for c in range(3):
                v = pk.colour[c, k]
                out.value[i, c] = np.float32(v)
                out.rgb[i, c] = colour.srgb_u8(v, opts.thresholds, opts.guess)
