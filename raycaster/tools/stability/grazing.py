"""Grazing rays: a plane and a quad seen from 90° down to 0.01° elevation, without
NaN, holes or speckles."""
from __future__ import annotations

import math

import numpy as np

from raycaster import shapes as S
from raycaster.camera import Camera
from raycaster.meshes import Mesh
from raycaster.render import render
from raycaster.scene import Scene

from .. import reference as ref
from .common import LATERAL_LIMIT, row


def grazing_targets() -> list[tuple[str, list]]:
    """A plane and a quad (as a polygon, a two-triangle mesh and two triangles), in
    y = 0, the quad spanning [−20, 20] in x and z (large, so that grazing rays meet it)."""
    q = 20.0 * np.array([(-1.0, 0.0, -1.0), (1.0, 0.0, -1.0), (1.0, 0.0, 1.0), (-1.0, 0.0, 1.0)])
    return [
        ("plane", [S.Plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))]),
        ("polygon quad", [S.Polygon(q[::-1])]),
        ("two-triangle mesh quad", [Mesh(q, [(0, 2, 1), (0, 3, 2)], name="quad")]),
        ("two-triangle quad", [S.Triangle(q[0], q[2], q[1]), S.Triangle(q[0], q[3], q[2])]),
    ]


def grazing(full: bool) -> list[dict]:
    """Each target seen from 90° down to 0.01° elevation: no NaN, no hole (a ray that
    the reference says hits and the fast path misses, farther than a float32
    rounding from an edge) and no speckle (a pixel whose id differs from all eight
    neighbours where the reference's does not)."""
    W, H = (160, 120) if full else (64, 48)
    rows = []
    for name, prims in grazing_targets():
        sc = Scene(prims)
        rays = fails = 0
        worst = 0.0
        for elev in (90.0, 30.0, 10.0, 1.0, 0.1, 0.01):
            e = math.radians(elev)
            w = np.array([0.3 * math.cos(e), math.sin(e), math.cos(e)])
            w /= np.linalg.norm(w)
            up = (0.0, 0.0, -1.0) if elev == 90.0 else (0.0, 1.0, 0.0)
            cam = Camera(2.5 * w, -w, up, 0.45)
            fast = render(sc, cam, W, H, "normals")
            agree = ref.compare(sc, cam, W, H, fast)
            ids_f = fast.ids
            ids_r = agree.ids_ref.reshape(H, W)
            nan = int(np.count_nonzero(np.isnan(fast.t)) + np.count_nonzero(np.isnan(fast.normals).any(axis=2)))
            holes = int(np.count_nonzero(agree.lateral > LATERAL_LIMIT))
            speck = int(np.count_nonzero(speckles(ids_f) & ~speckles(ids_r)))
            rays += W * H
            fails += nan + holes + speck
            worst = max(worst, agree.lateral.max(initial=0.0))
        rows.append(row(f"grazing 90..0.01 deg: {name}: NaN, holes, speckles (worst edge distance)", rays,
                        fails, worst))
    return rows


def speckles(ids: np.ndarray) -> np.ndarray:
    """Interior pixels whose id differs from all eight neighbours'."""
    c = ids[1:-1, 1:-1]
    lone = np.ones(c.shape, dtype=bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dx or dy:
                lone &= ids[1 + dy:ids.shape[0] - 1 + dy, 1 + dx:ids.shape[1] - 1 + dx] != c
    out = np.zeros(ids.shape, dtype=bool)
    out[1:-1, 1:-1] = lone
    return out
