"""Offset and scale: the same scene moved far from the origin or scaled must give the
same ids and t scaled alike."""
from __future__ import annotations

import numpy as np

from raycaster import shapes as S
from raycaster.camera import Camera
from raycaster.meshes import Mesh
from raycaster.render import render
from raycaster.scene import Scene

from .. import reference as ref
from .common import row
from .scenes import icosphere, translated


def _dyadic_primitives() -> list:
    """A mixed scene whose every coordinate is a short dyadic fraction, so that moving
    it by 1e3 … 1e7 is exact in float64 and only the fast path's own rounding shows."""
    v, f = icosphere(3)
    v = np.round(v * 2.0 ** 16) / 2.0 ** 16 * 0.75 + (-1.25, 0.0, 0.0)
    M = np.eye(4)
    M[:3, :3] = [[0.5, 0.25, 0.0], [-0.125, 0.375, 0.0], [0.0, 0.0, 0.25]]
    M[:3, 3] = (1.25, 1.0, -0.5)
    return [
        Mesh(v, f, name="icosphere"),
        S.Sphere((1.25, 0.25, 0.0), 0.625),
        S.Box((-0.5, -1.0, -0.5), (0.5, -0.5, 0.5)),
        S.Cylinder((0.0, 0.75, 0.0), 0.375, 0.5),
        S.Cone((0.25, -0.25, 1.0), 0.5, 0.75),
        S.Ellipsoid((-0.5, 0.75, 0.75), (0.5, 0.25, 0.375)),
        S.Polygon([(-2.0, 1.0, -1.0), (-1.0, 1.0, -1.0), (-1.5, 1.5, -1.0), (-1.0, 2.0, -1.0), (-2.0, 2.0, -1.0)]),
        S.Triangle((1.0, -1.0, -1.0), (2.0, -1.0, -1.0), (1.5, 0.0, -1.25)),
        S.Transformed(S.Sphere((0.0, 0.0, 0.0), 1.0), M),
        S.Plane((0.0, -1.5, 0.0), (0.0, 1.0, 0.0)),
    ]


def _scaled(p, s: float):
    """A primitive scaled by s about the origin, from its parameters."""
    if isinstance(p, Mesh):
        return Mesh(p.vertices * s, p.faces, name=p.name)
    if isinstance(p, S.Sphere):
        return S.Sphere(p.center * s, p.radius * s)
    if isinstance(p, S.Box):
        return S.Box(p.lo * s, p.hi * s)
    if isinstance(p, S.Cylinder):
        return S.Cylinder(p.center * s, p.radius * s, p.height * s)
    if isinstance(p, S.Cone):
        return S.Cone(p.center * s, p.radius * s, p.height * s)
    if isinstance(p, S.Ellipsoid):
        return S.Ellipsoid(p.center * s, p.radii * s)
    if isinstance(p, S.Polygon):
        return S.Polygon(p.vertices * s)
    if isinstance(p, S.Triangle):
        return S.Triangle(*(p.v * s))
    if isinstance(p, S.Plane):
        return S.Plane(p.point * s, p.n)
    if isinstance(p, S.Transformed):
        M = p.matrix.copy()
        M[:3, :] *= s
        return S.Transformed(p.shape, M)
    raise TypeError(type(p).__name__)


def invariance(full: bool) -> list[dict]:
    """The same scene and camera translated by 1e3, 1e5, 1e7 and scaled by 1e-4 … 1e4:
    ids the same except <= 0.01 % of pixels, t scaled by the same factor."""
    W, H = (200, 150) if full else (64, 48)
    base_prims = _dyadic_primitives()
    eye, towards, up, half = np.array([0.5, 1.5, 6.0]), (0.0, -0.25, -1.0), (0.0, 1.0, 0.0), 0.4

    def run(prims, eye):
        sc = Scene(prims)
        return sc, render(sc, Camera(eye, towards, up, half), W, H, "normals")

    sc0, base = run(base_prims, eye)
    mesh = np.isin(base.ids, sc0.mesh_ids)
    _, d = ref.camera_rays(Camera(eye, towards, up, half), W, H, *ref.pixel_positions(W, H), sc0.centre)
    cos_inc = np.abs(np.sum(base.normals.reshape(-1, 3) * d, axis=1)).reshape(H, W)
    tangent = cos_inc < ref.NEAR_TANGENT_COS
    # Embree's float32 t has a relative error of a few u32/|n·V|: at oblique rays that
    # exceeds 1e-6, so there the bound is 8·u32/|n·V|.
    mesh_limit = np.maximum(1e-6, 8 * ref.U32 / np.maximum(cos_inc, 1e-300))
    rows = []
    worst = {"mesh": 0.0, "analytic": 0.0}
    bad = {"mesh": 0, "analytic": 0}
    counts = {"mesh": 0, "analytic": 0}
    cases = [(f"translated by {o:g}", 1.0, o * np.array([1.0, -1.0, 0.5])) for o in (1e3, 1e5, 1e7)]
    cases += [(f"scaled by {s:g}", s, np.zeros(3)) for s in (1e-4, 1e-2, 1e2, 1e4)]
    for name, s, off in cases:
        prims = [translated(_scaled(p, s), off) if s != 1.0 else translated(p, off) for p in base_prims]
        _, res = run(prims, eye * s + off)
        differ = int(np.count_nonzero(res.ids != base.ids))
        allowed = int(1e-4 * W * H)
        rows.append(row(f"invariance: {name}, pixels whose id changed (fraction; <= 1e-4)", W * H,
                        max(0, differ - allowed), differ / (W * H)))
        same = (res.ids == base.ids) & (base.ids >= 0)
        with np.errstate(invalid="ignore"):
            rel = np.abs(res.t / s - base.t) / base.t
        for kind, sel, limit in (("mesh", same & mesh, mesh_limit), ("analytic", same & ~mesh & ~tangent, 1e-12)):
            counts[kind] += int(sel.sum())
            bad[kind] += int(np.count_nonzero((rel > limit)[sel]))
            worst[kind] = max(worst[kind], float(rel[sel].max(initial=0.0)))
    rows.append(row("invariance: mesh t, relative change (<= 1e-6; oblique rays <= 8 u32/|n.V|)", counts["mesh"],
                    bad["mesh"], worst["mesh"]))
    rows.append(row("invariance: analytic t, not near-tangent, relative change (<= 1e-12)",
                    counts["analytic"], bad["analytic"], worst["analytic"]))
    return rows
