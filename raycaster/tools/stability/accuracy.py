"""Accuracy against the reference tracer: whole images of meshes, every analytic
primitive and mixed scenes; rays aimed exactly at mesh edges and at analytic edges and
silhouettes; shadows through every acceleration structure; the COS 426 example scenes
(from a folder the caller names)."""
from __future__ import annotations

import glob
import math
import os
import warnings

import numpy as np

from raycaster import shapes as S
from raycaster.accel import CHOICES
from raycaster.camera import Camera
from raycaster.meshes import Mesh
from raycaster.render import render
from raycaster.scene import Light, Material, Scene
from raycaster.scenefile import load_scene

from .. import reference as ref
from ..numpy_scene import intersect
from .common import LATERAL_LIMIT, row
from .scenes import (
    analytic_primitives,
    icosphere,
    jittered_uv_sphere,
    mixed_primitives,
    orbit_camera,
    subdivided_cube,
    teapot,
    torus,
    translated,
    unit_vectors,
)


def accuracy_scenes(full: bool, cos426: str | None = None) -> list[tuple[str, Scene, Camera]]:
    """(name, scene, camera): meshes of 768–5k triangles (to 100k in full; with the
    COS 426 teapot where ``cos426`` names the example scenes' folder), every analytic
    primitive alone, and mixed scenes; cameras at oblique views."""
    meshes = [("icosphere 1k", icosphere(3)), ("icosphere 5k", icosphere(4)),
              ("jittered uv sphere 4.5k", jittered_uv_sphere(48)), ("subdivided cube 768", subdivided_cube(3)),
              ("torus 4k", torus())]
    if full:
        meshes += [("icosphere 20k", icosphere(5)), ("icosphere 82k", icosphere(6)),
                   ("jittered uv sphere 99k", jittered_uv_sphere(158))]
    tp = teapot(cos426)
    if tp is not None:
        meshes.append(("teapot 1.5k", tp))
    out = []
    for k, (name, (v, f)) in enumerate(meshes):
        sc = Scene([Mesh(v, f, name=name)])
        out.append((name, sc, orbit_camera(sc, 0.4 + 0.3 * k, 0.35, 1.9)))
    for k, (name, shape) in enumerate(analytic_primitives().items()):
        sc = Scene([shape])
        out.append((name, sc, orbit_camera(sc, 0.5 + 0.7 * k, 0.3 + 0.05 * k, 3.0)))
    prims = mixed_primitives()
    sc = Scene(prims)
    out.append(("mixed", sc, orbit_camera(sc, 0.8, 0.5, 1.6)))
    far = Scene([translated(p, (3.0e5, -2.0e5, 1.0e5)) for p in prims])
    out.append(("mixed, far from the origin", far, orbit_camera(far, 0.8, 0.5, 1.6)))
    return out


def accuracy(full: bool, cos426: str | None = None) -> tuple[list[dict], list[tuple[str, ref.Agreement]]]:
    """Rows of the accuracy figures pooled over ``accuracy_scenes``, and the
    per-scene comparisons (for the tests to look into)."""
    W, H = (128, 96) if full else (48, 36)
    per = []
    scenes = accuracy_scenes(full, cos426)
    for name, sc, cam in scenes:
        fast = render(sc, cam, W, H, "normals")
        per.append((name, ref.compare(sc, cam, W, H, fast)))
    n = 20_000 if full else 2_000
    return accuracy_rows(per) + edge_rays(scenes, n) + analytic_edge_rays(scenes, n), per


def accuracy_rows(per: list[tuple[str, ref.Agreement]]) -> list[dict]:
    ids_r = np.concatenate([a.ids_ref for _, a in per])
    ids_f = np.concatenate([a.ids_fast for _, a in per])
    rel = np.concatenate([a.rel_t for _, a in per])
    ang = np.concatenate([a.angle for _, a in per])
    mesh = np.concatenate([a.mesh for _, a in per])
    tangent = np.concatenate([a.tangent for _, a in per])
    lateral = np.concatenate([a.lateral for _, a in per])
    n = len(ids_r)
    hm = int(np.count_nonzero((ids_r >= 0) != (ids_f >= 0)))
    diff = int(np.count_nonzero(ids_r != ids_f))
    same = ~np.isnan(rel)
    m_rel = rel[same & mesh]
    a_ok = same & ~mesh & ~tangent
    a_tan = same & ~mesh & tangent
    rows = [
        row("accuracy: hit/miss disagreement (fraction; target <= 1e-4)", n, int(hm > 1e-4 * n), hm / n),
        row(f"accuracy: {diff} id-disagreeing rays, distance to an edge (float32 roundings)", n,
            int(np.count_nonzero(lateral > LATERAL_LIMIT)), lateral.max(initial=0.0)),
        row("accuracy: mesh t, median relative error (target <= 1e-6)", len(m_rel),
            int(np.median(m_rel) > 1e-6) if len(m_rel) else 0, np.median(m_rel) if len(m_rel) else 0.0),
        row("accuracy: mesh t, max relative error (target <= 1e-4)", len(m_rel),
            int(np.count_nonzero(m_rel > 1e-4)), m_rel.max(initial=0.0)),
        row("accuracy: analytic t, not near-tangent, max relative error (target <= 1e-12)",
            int(a_ok.sum()), int(np.count_nonzero(rel[a_ok] > 1e-12)), rel[a_ok].max(initial=0.0)),
        row(f"accuracy: analytic t, near-tangent (|n.V| < {ref.NEAR_TANGENT_COS:g}), max relative error",
            int(a_tan.sum()), 0, rel[a_tan].max(initial=0.0)),
        # Interpolated from Embree's float32 barycentrics: the error is their rounding
        # times how fast the vertex normals turn across a face (up to ~1e-4 rad on a
        # jittered mesh); 1e-2 rad is far beyond that and catches a wrong face,
        # corner or winding.
        row("accuracy: mesh normals, max angle error (rad; target <= 1e-2, float32 barycentrics)", len(m_rel),
            int(np.count_nonzero(~(ang[same & mesh] <= 1e-2))), ang[same & mesh].max(initial=0.0)),
        row("accuracy: analytic normals, max angle error (rad; target <= 1e-6)", int((same & ~mesh).sum()),
            int(np.count_nonzero(ang[same & ~mesh] > 1e-6)), ang[same & ~mesh].max(initial=0.0)),
    ]
    return rows


def edge_rays(scenes, n: int) -> list[dict]:
    """Rays from each mesh scene's camera aimed exactly at points on mesh edges
    (interior edges and silhouettes): the rays most likely to disagree. Every
    disagreement with the reference must lie within LATERAL_LIMIT float32 roundings
    of an edge (``reference.lateral_distance``)."""
    rng = np.random.default_rng(5)
    rays, diff, fails, worst = 0, 0, 0, 0.0
    for _, sc, cam in scenes:
        if not sc.meshes or sc.shapes:
            continue
        m = sc.meshes[0]
        face = m.faces[rng.integers(len(m.faces), size=n)]
        k = rng.integers(0, 3, n)
        a = m.vertices[face[np.arange(n), k]]
        b = m.vertices[face[np.arange(n), (k + 1) % 3]]
        target = a + rng.uniform(0, 1, (n, 1)) * (b - a)
        eye = cam.eye - sc.centre
        _, _, nbad, nfail, lat_max = _aim(sc, eye, target)
        fails += nfail
        worst = max(worst, lat_max)
        rays += n
        diff += nbad
    return [row(f"accuracy: rays aimed at mesh edges, {diff} disagree: distance to an edge (float32 roundings)",
                rays, fails, worst)]


def _boundary_points(shape, eye: np.ndarray, n: int, rng) -> np.ndarray | None:
    """n random points on the edges and silhouette of an analytic shape seen from
    ``eye`` (centred coordinates): sphere-like shapes their silhouette, boxes their
    edges, cylinders and cones their rims (and the apex), polygons their edges."""
    u = rng.uniform(0, 1, (n, 1))
    if isinstance(shape, S.Sphere):
        return _silhouette(eye, np.diag([shape.radius] * 3 + [1.0]) + _tr(shape.center), n, rng)
    if isinstance(shape, S.Ellipsoid):
        return _silhouette(eye, np.diag(list(shape.radii) + [1.0]) + _tr(shape.center), n, rng)
    if isinstance(shape, S.Transformed) and isinstance(shape.shape, S.Sphere) and not shape.shape.center.any():
        return _silhouette(eye, shape.matrix @ np.diag([shape.shape.radius] * 3 + [1.0]), n, rng)
    if isinstance(shape, S.Box):
        corner = rng.integers(0, 2, (n, 3)).astype(float)
        axis = rng.integers(0, 3, n)
        corner[np.arange(n), axis] = u[:, 0]
        return shape.lo + corner * (shape.hi - shape.lo)
    if isinstance(shape, (S.Cylinder, S.Cone)):
        a = rng.uniform(0, 2 * math.pi, n)
        y = np.full(n, -0.5 * shape.height)
        if isinstance(shape, S.Cylinder):
            y[rng.uniform(size=n) < 0.5] *= -1.0
        p = shape.center + np.c_[shape.radius * np.cos(a), y, shape.radius * np.sin(a)]
        if isinstance(shape, S.Cone):
            p[: n // 10] = shape.center + (0.0, 0.5 * shape.height, 0.0)
        return p
    if isinstance(shape, (S.Polygon, S.Triangle)):
        ring = shape.vertices if isinstance(shape, S.Polygon) else shape.v
        k = rng.integers(0, len(ring), n)
        return ring[k] + u * (ring[(k + 1) % len(ring)] - ring[k])
    return None


def _tr(c) -> np.ndarray:
    """A 4×4 with only the translation c (to add to a linear 4×4 with a 0 corner)."""
    M = np.zeros((4, 4))
    M[:3, 3] = c
    return M


def _silhouette(eye: np.ndarray, M: np.ndarray, n: int, rng) -> np.ndarray:
    """Points of the silhouette, seen from ``eye``, of the unit sphere under the affine
    map M (object -> centred coordinates): in object space the silhouette of the
    unit sphere from e is the circle of centre e/|e|² and radius √(|e|² − 1)/|e|."""
    A, b = M[:3, :3], M[:3, 3]
    e = np.linalg.solve(A, eye - b)
    L2 = e @ e
    w = unit_vectors(n, rng)
    w -= np.outer(w @ e, e) / L2
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    q = e / L2 + math.sqrt(L2 - 1.0) / math.sqrt(L2) * w
    return q @ A.T + b


def _aim(sc, eye, target):
    """Rays from ``eye`` at ``target`` points (centred coordinates) through the fast path
    and the reference: (fast hits, reference trace, rays that disagree, of those the
    ones farther than LATERAL_LIMIT from an edge, the largest such distance)."""
    d = target - eye
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    fast = intersect(sc, eye, d)
    want = ref.trace(sc, eye, d)
    bad = np.nonzero(fast.prim.astype(np.int64) != want.ids)[0]
    if not len(bad):
        return fast, want, 0, 0, 0.0
    tt = np.fmin(fast.t[bad], want.t[bad])
    lat = ref.lateral_distance(sc, eye, d[bad], fast.prim[bad].astype(np.int64),
                               ref.U32 * (np.linalg.norm(eye) + tt))
    return fast, want, len(bad), int(np.count_nonzero(lat > LATERAL_LIMIT)), float(lat.max())


def analytic_edge_rays(scenes, n: int) -> list[dict]:
    """Rays from each analytic primitive's camera aimed exactly at points of its
    edges and silhouette: disagreements with the reference must lie within
    LATERAL_LIMIT float32 roundings of the edge, and where both hit, t must agree (a
    ray entering through a rim that slipped past it would hit the far wall)."""
    rng = np.random.default_rng(12)
    rays, diff, fails, worst = 0, 0, 0, 0.0
    worst_t = 0.0
    for _, sc, cam in scenes:
        if sc.meshes or len(sc.shapes) != 1:
            continue
        eye = cam.eye - sc.centre
        target = _boundary_points(sc.shapes[0], eye, n, rng)
        if target is None:
            continue
        fast, want, nbad, nfail, lat_max = _aim(sc, eye, target)
        fails += nfail
        worst = max(worst, lat_max)
        both = (fast.prim >= 0) & (want.ids >= 0)
        worst_t = max(worst_t, float((np.abs(fast.t[both] - want.t[both]) / want.t[both]).max(initial=0.0)))
        rays += n
        diff += nbad
    return [row(f"accuracy: rays at analytic edges and silhouettes, {diff} disagree: distance to an edge "
                "(float32 roundings)", rays, fails, worst),
            row("accuracy: rays at analytic edges and silhouettes, max relative t difference where both hit "
                "(<= 1e-6)", rays, int(worst_t > 1e-6), worst_t)]


def shadows(full: bool) -> list[dict]:
    """The mixed scene under one directional light, rendered shaded with shadow rays
    through every acceleration structure: each pixel lit or in shadow as the
    reference says (``reference.lit``), except within LATERAL_LIMIT float32 roundings
    of a shadow's edge or a terminator."""
    W, H = (128, 96) if full else (48, 36)
    towards_light = np.array([0.4, 1.0, 0.6]) / np.linalg.norm([0.4, 1.0, 0.6])
    prims = mixed_primitives()
    for p in prims:
        p.material = 0
    sc = Scene(prims, [Material(ka=0.0, kd=1.0, ks=0.0)], [Light("directional", 1.0, direction=-towards_light)],
               ambient=0.0)
    cam = orbit_camera(sc, 0.8, 0.5, 1.6)
    o, d = ref.camera_rays(cam, W, H, *ref.pixel_positions(W, H), sc.centre)
    ids_r, lit_r = ref.lit(sc, o, d, towards_light)

    def answer(oo, dd):
        ids, lit = ref.lit(sc, oo, dd, towards_light)
        return 2 * ids + lit

    rows = []
    for kind in CHOICES:
        res = render(sc, cam, W, H, "shaded", shadows=True, smooth=False, accel=kind)
        ids_f = res.ids.reshape(-1).astype(np.int64)
        lit_f = res.value.reshape(-1, 3)[:, 0] > 0
        bad = np.nonzero((ids_f != ids_r) | (lit_f != lit_r))[0]
        lat = np.zeros(0)
        if len(bad):
            t = np.where(np.isfinite(res.t.reshape(-1)[bad]), res.t.reshape(-1)[bad], 0.0)
            lat = ref.lateral_distance(sc, o, d[bad], 2 * ids_f[bad] + lit_f[bad],
                                       ref.U32 * (np.linalg.norm(o) + t), answer=answer)
        rows.append(row(f"shadows (accel {kind}): {len(bad)} pixels differ from the reference's lit/shadowed; "
                        "distance to an edge (float32 roundings)", W * H,
                        int(np.count_nonzero(lat > LATERAL_LIMIT)), lat.max(initial=0.0)))
    return rows


def cos426_accuracy(full: bool, folder: str | None = None) -> list[dict]:
    """Every COS 426 example scene (the ``.scn`` files in ``folder``) with its own
    camera against the reference (no rows where no folder is given or it holds no
    scene): id disagreements within LATERAL_LIMIT float32 roundings of an edge, t on
    meshes within 1e-4 and on analytic shapes (not near-tangent) within 1e-12."""
    paths = sorted(glob.glob(os.path.join(folder, "*.scn"))) if folder else []
    if not paths:
        return []
    W, H = (160, 120) if full else (48, 36)
    rays = far = bad_mesh = bad_shape = 0
    worst_lat = worst_mesh = worst_shape = 0.0
    for path in paths:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sc = load_scene(path)
        a = ref.compare(sc, sc.camera, W, H, render(sc, sc.camera, W, H, "normals"))
        ok = ~np.isnan(a.rel_t)
        m, s = a.rel_t[ok & a.mesh], a.rel_t[ok & ~a.mesh & ~a.tangent]
        rays += a.rays
        far += int(np.count_nonzero(a.lateral > LATERAL_LIMIT))
        bad_mesh += int(np.count_nonzero(m > 1e-4))
        bad_shape += int(np.count_nonzero(s > 1e-12))
        worst_lat = max(worst_lat, a.lateral.max(initial=0.0))
        worst_mesh = max(worst_mesh, m.max(initial=0.0))
        worst_shape = max(worst_shape, s.max(initial=0.0))
    n = len(paths)
    return [row(f"COS 426 scenes ({n}): id disagreements, distance to an edge (float32 roundings)", rays, far,
                worst_lat),
            row(f"COS 426 scenes ({n}): mesh t, max relative error (<= 1e-4)", rays, bad_mesh, worst_mesh),
            row(f"COS 426 scenes ({n}): analytic t, not near-tangent, max relative error (<= 1e-12)", rays,
                bad_shape, worst_shape)]
