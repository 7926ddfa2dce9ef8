"""Degenerate input: bad triangles, NaN and inf rays, extreme half-angles."""
from __future__ import annotations

import math
import warnings

import numpy as np

from raycaster import shapes as S
from raycaster.camera import Camera
from raycaster.meshes import Mesh
from raycaster.render import render
from raycaster.scene import Scene

from .. import reference as ref
from ..numpy_scene import intersect
from .common import LATERAL_LIMIT, row
from .scenes import icosphere, mixed_primitives, orbit_camera, unit_vectors


def degenerate_mesh() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, faces, which faces are good): an icosphere with bad triangles put in
    front of it — zero-area (three equal points), a repeated vertex index, two
    vertices at one place, exactly collinear points, a NaN vertex and an inf vertex —
    eight of each."""
    v, f = icosphere(2)
    extra_v, extra_f = [], []
    base = len(v)
    rng = np.random.default_rng(9)
    for k in range(48):
        # dyadic, so that "collinear" is exact in float64
        c = np.round(np.array([rng.uniform(-0.8, 0.8), rng.uniform(-0.8, 0.8), 1.2]) * 64) / 64
        kind = k % 6
        if kind == 0:
            pts = [c, c, c]
        elif kind == 1:
            pts = [c, c + (0.3, 0.0, 0.0), c + (0.0, 0.3, 0.0)]
        elif kind == 2:
            pts = [c - (0.25, 0.125, 0.0), c, c + (0.25, 0.125, 0.0)]
        elif kind == 3:
            pts = [c, c + (np.nan, 0.0, 0.0), c + (0.0, 0.3, 0.0)]
        elif kind == 5:
            pts = [c, c + (0.25, 0.0, 0.0), c + (0.25, 0.0, 0.0)]    # two vertices at one place
        else:
            pts = [c, c + (np.inf, 0.0, 0.0), c + (0.0, 0.3, 0.0)]
        i = base + len(extra_v)
        extra_v.extend(pts)
        extra_f.append((i, i + 1, i + 1) if kind == 1 else (i, i + 1, i + 2))
    V = np.concatenate([v, np.array(extra_v)])
    F = np.concatenate([f, np.array(extra_f)])
    good = np.zeros(len(F), dtype=bool)
    good[:len(f)] = True
    return V, F, good


def _nan_in(res) -> int:
    count = int(np.count_nonzero(np.isnan(res.t)) + np.count_nonzero(np.isnan(res.normals)))
    if res.value is not None:
        count += int(np.count_nonzero(np.isnan(res.value)))
    return count


def degenerate(full: bool) -> list[dict]:
    """Degenerate triangles are never hit and leave no NaN; NaN and inf rays miss
    without NaN; cameras with Θ at 0.01° and 89.9° render without NaN and agree with
    the reference."""
    W, H = (96, 72) if full else (48, 36)
    rows = []
    V, F, good = degenerate_mesh()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sc = Scene([Mesh(V, F, name="degenerate"), S.Triangle((-0.5, -1.5, 1.0), (0.0, -1.5, 1.0), (0.5, -1.5, 1.0))])
    clean = Scene([Mesh(V[:F[good].max() + 1], F[good], name="good"),
                   S.Triangle((-0.5, -1.5, 1.0), (0.0, -1.5, 1.0), (0.5, -1.5, 1.0))])
    cam = Camera((0.0, 0.0, 4.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0), 0.5)
    fails = 0
    for mode in ("shaded", "normals", "depth", "ids"):
        fails += _nan_in(render(sc, cam, W, H, mode))
    fast = render(sc, cam, W, H, "normals")
    # The reference over the good triangles only: any hit on a bad one shows as a
    # disagreement far from every edge.
    agree = ref.compare(clean, cam, W, H, fast)
    fails += int(np.count_nonzero(agree.lateral > LATERAL_LIMIT))
    rows.append(row("degenerate triangles (zero-area, duplicate vertices, collinear, NaN, inf): NaN or hits",
                    W * H, fails, agree.lateral.max(initial=0.0)))

    mixed = Scene(mixed_primitives())
    rng = np.random.default_rng(10)
    n = 4000
    o = rng.normal(size=(n, 3))
    d = unit_vectors(n, rng)
    bad = rng.integers(0, 4, n)
    d[bad == 0, 0] = np.nan
    d[bad == 1, 1] = np.inf
    o[bad == 2, 2] = np.nan
    o[bad == 3, 0] = -np.inf
    with np.errstate(all="ignore"):
        h = intersect(mixed, o, d)
    fails = int(np.count_nonzero(h.prim >= 0) + np.count_nonzero(np.isnan(h.t)))
    rows.append(row("NaN and inf rays: hits or NaN t", n, fails, 0.0))

    for deg in (0.01, 89.9):
        fails = 0
        sc = mixed
        cam = orbit_camera(sc, 0.8, 0.5, 1.6, math.radians(deg))
        for mode in ("shaded", "normals", "depth"):
            fails += _nan_in(render(sc, cam, W, H, mode))
        fast = render(sc, cam, W, H, "normals")
        agree = ref.compare(sc, cam, W, H, fast)
        fails += int(np.count_nonzero(agree.lateral > LATERAL_LIMIT))
        rows.append(row(f"camera half-angle {deg:g} deg: NaN, disagreements beyond an edge rounding", W * H, fails,
                        agree.lateral.max(initial=0.0)))
    return rows
