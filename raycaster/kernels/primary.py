"""Stage 1 of the tile kernel: a packet's primary rays.

A packet is PW lanes: WIDTH consecutive samples (image positions given one by one), or
a BLOCK_W × BLOCK_H block of a lattice's points. Each lane gets its image position, the
output row it is written to, and its direction as ``Camera.directions`` makes it
(``kernels.camera``), and is set up for the shapes' nearest-hit walk from the eye.
"""
from __future__ import annotations

import numpy as np

from .camera import EYE, column_coordinate, direction, row_coordinate
from .jit import helper
from .maths import lesser
from .records import BLOCK_H, BLOCK_W, PW
from .walk import NEAREST

INF = np.inf


@helper
def lattice_packets(lat, r):  # pragma: no cover - compiled
    """The packets of lattice r: its points in blocks of BLOCK_W × BLOCK_H."""
    nbx = (lat[r].nx + BLOCK_W - 1) // BLOCK_W
    return nbx * ((lat[r].ny + BLOCK_H - 1) // BLOCK_H)


@helper
def lattice_packet(lat, r, q, pk):  # pragma: no cover - compiled
    """Packet q of lattice r into the lanes' positions and output rows; returns its
    lanes (a block cut by the lattice's edge has fewer)."""
    nbx = (lat[r].nx + BLOCK_W - 1) // BLOCK_W
    bx = (q % nbx) * BLOCK_W
    by = (q // nbx) * BLOCK_H
    bw = lesser(BLOCK_W, lat[r].nx - bx)
    bh = lesser(BLOCK_H, lat[r].ny - by)
    k = 0
    for j in range(by, by + bh):
        for i in range(bx, bx + bw):
            pk.x[k] = (lat[r].x0 + i * lat[r].dx) + 0.5
            pk.y[k] = (lat[r].y0 + j * lat[r].dy) + 0.5
            pk.dst[k] = lat[r].dst + j * lat[r].stride + i
            k += 1
    return bw * bh


@helper
def sample_packet(sx, sy, q, pk):  # pragma: no cover - compiled
    """Packet q of the samples (sx[i], sy[i]), sample i into output row i; returns its
    lanes."""
    start = q * PW
    n = lesser(PW, sx.shape[0] - start)
    for k in range(n):
        pk.x[k] = sx[start + k]
        pk.y[k] = sy[start + k]
        pk.dst[k] = start + k
    return n


@helper
def primary(pk, n, rays):  # pragma: no cover - compiled
    """The directions of lanes k < n, no hit yet, each lane a nearest-hit walk from the
    eye (lanes past n are passed by)."""
    cam = rays.cam
    for k in range(PW):
        pk.hit[k] = False
        if k < n:
            d0, d1, d2 = direction(column_coordinate(pk.x[k], cam, rays.a_tab), row_coordinate(pk.y[k], cam), cam)
            pk.d[0, k] = d0
            pk.d[1, k] = d1
            pk.d[2, k] = d2
            pk.wt[k] = INF
            pk.wk[k] = -1
            for c in range(3):
                pk.wo[c, k] = cam[EYE + c]
                pk.wd[c, k] = pk.d[c, k]
            pk.wtmax[k] = INF
            pk.wskip[k] = NEAREST
