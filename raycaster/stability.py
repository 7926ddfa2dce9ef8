"""Accuracy and numerical stability of the fast path: the checks behind
``raycast bench --stability`` and tests/test_stability.py, tests/test_accuracy.py.

Every check returns rows ``{"test", "rays", "failures", "worst_error"}``: how many
rays it cast, how many failed its criterion (0 is a pass) and the worst error it
measured, in the unit its name says. ``report(full=False)`` runs the reduced counts
of CI, ``report(full=True)`` the full counts. The answers are independent of the
fast path: the reference tracer (``raycaster.reference``), exact arithmetic
(``fractions``), or geometry known by construction (a ray from inside a closed mesh
must hit it).
"""
from __future__ import annotations

import math
import os
import warnings
from decimal import Decimal, getcontext
from fractions import Fraction

import numpy as np

from . import reference as ref
from . import shapes as S
from .camera import Camera
from .accel import CHOICES
from .meshes import Mesh, load_mesh_file
from .render import render
from .scene import Hits, Light, Material, Scene
from .shading import MESH_OFFSET, SHAPE_OFFSET, shadow_offset

EPS64 = 2.0 ** -53
#: a disagreeing ray must pass within this many float32 roundings of its
#: coordinates, U32·(|eye| + t), of an edge or silhouette (reference.lateral_distance)
LATERAL_LIMIT = 1.0
HERE = os.path.dirname(os.path.abspath(__file__))
COS426 = os.path.join(os.path.dirname(os.path.dirname(HERE)), "shared", "scenes", "cos426")
TEAPOT = os.path.join(COS426, "teapot.off")


def row(test: str, rays: int, failures: int, worst_error: float) -> dict:
    """One line of the report."""
    return {"test": test, "rays": int(rays), "failures": int(failures), "worst_error": float(worst_error)}


# ------------------------------------------------------------------ test meshes
def icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """A unit icosphere: 20·4^s triangles, closed, outward."""
    import trimesh

    m = trimesh.creation.icosphere(subdivisions)
    return np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)


def jittered_uv_sphere(count: int = 48, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A closed UV sphere whose vertices are moved radially by up to ±5 % at random."""
    import trimesh

    m = trimesh.creation.uv_sphere(radius=1.0, count=[count, count])
    rng = np.random.default_rng(seed)
    v = np.asarray(m.vertices, np.float64) * rng.uniform(0.95, 1.05, (len(m.vertices), 1))
    return v, np.asarray(m.faces, np.int64)


def subdivided_cube(times: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """The cube [−1, 1]³ with each face split 4^times ways (many coplanar edges)."""
    import trimesh

    m = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    for _ in range(times):
        m = m.subdivide()
    return np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)


def torus() -> tuple[np.ndarray, np.ndarray]:
    """A closed, non-convex torus (major radius 1, minor 0.35)."""
    import trimesh

    m = trimesh.creation.torus(1.0, 0.35, major_sections=64, minor_sections=32)
    return np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)


def teapot() -> tuple[np.ndarray, np.ndarray] | None:
    """The COS 426 teapot (closed) from ../shared, or None where it is absent."""
    if not os.path.isfile(TEAPOT):
        return None
    v, f, _ = load_mesh_file(TEAPOT)
    return v, f


def winding_number(v: np.ndarray, f: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Generalised winding number of points p (N, 3) for a closed mesh: the sum of the
    triangles' solid angles over 4π (Van Oosterom & Strackee); 1 inside, 0 outside."""
    out = np.zeros(len(p))
    tri = v[f]
    for s in range(0, len(p), 256):
        a = tri[None, :, 0, :] - p[s:s + 256, None, :]
        b = tri[None, :, 1, :] - p[s:s + 256, None, :]
        c = tri[None, :, 2, :] - p[s:s + 256, None, :]
        la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
        num = np.sum(a * np.cross(b, c), axis=2)
        den = (la * lb * lc + np.sum(a * b, axis=2) * lc + np.sum(a * c, axis=2) * lb
               + np.sum(b * c, axis=2) * la)
        out[s:s + 256] = np.sum(2.0 * np.arctan2(num, den), axis=1) / (4.0 * math.pi)
    return out


def interior_points(v: np.ndarray, f: np.ndarray, n: int, rng) -> np.ndarray:
    """n random points uniform over the inside of a closed mesh (winding number > 0.5)."""
    lo, hi = v.min(axis=0), v.max(axis=0)
    got = []
    total = 0
    while total < n:
        p = rng.uniform(lo, hi, (4 * n, 3))
        p = p[winding_number(v, f, p) > 0.5]
        got.append(p)
        total += len(p)
    return np.concatenate(got)[:n]


def unit_vectors(n: int, rng) -> np.ndarray:
    d = rng.normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


# ------------------------------------------------------------------- accuracy
def analytic_primitives() -> dict[str, S.Shape]:
    """One of each analytic primitive, about unit size near the origin."""
    rot = np.eye(4)
    c, s = math.cos(0.6), math.sin(0.6)
    rot[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag([1.2, 0.5, 0.8])
    rot[:3, 3] = (0.1, -0.2, 0.05)
    return {
        "sphere": S.Sphere((0.1, -0.05, 0.0), 0.9),
        "plane": S.Plane((0.0, -0.3, 0.0), (0.1, 1.0, 0.2)),
        "triangle": S.Triangle((-1.0, -0.8, 0.1), (1.1, -0.6, -0.2), (0.0, 0.9, 0.3)),
        "box": S.Box((-0.7, -0.5, -0.6), (0.6, 0.8, 0.5)),
        "cylinder": S.Cylinder((0.0, 0.0, 0.0), 0.6, 1.4),
        "cone": S.Cone((0.0, 0.0, 0.0), 0.7, 1.5),
        "ellipsoid": S.Ellipsoid((0.0, 0.0, 0.0), (1.0, 0.6, 0.4)),
        "polygon": S.Polygon([(-1, -1, 0), (1, -1, 0.2), (0.2, 0, 0.12), (1, 1, 0.2), (-1, 1, 0)]),
        "transformed sphere": S.Transformed(S.Sphere((0.0, 0.0, 0.0), 1.0), rot),
    }


def accuracy_scenes(full: bool) -> list[tuple[str, Scene, Camera]]:
    """(name, scene, camera): meshes of 768–5k triangles (to 100k in full), every
    analytic primitive alone, and mixed scenes; cameras at oblique views."""
    meshes = [("icosphere 1k", icosphere(3)), ("icosphere 5k", icosphere(4)),
              ("jittered uv sphere 4.5k", jittered_uv_sphere(48)), ("subdivided cube 768", subdivided_cube(3)),
              ("torus 4k", torus())]
    if full:
        meshes += [("icosphere 20k", icosphere(5)), ("icosphere 82k", icosphere(6)),
                   ("jittered uv sphere 99k", jittered_uv_sphere(158))]
    tp = teapot()
    if tp is not None:
        meshes.append(("teapot 1.5k", tp))
    out = []
    for k, (name, (v, f)) in enumerate(meshes):
        sc = Scene([Mesh(v, f, name=name)])
        out.append((name, sc, _orbit_camera(sc, 0.4 + 0.3 * k, 0.35, 1.9)))
    for k, (name, shape) in enumerate(analytic_primitives().items()):
        sc = Scene([shape])
        out.append((name, sc, _orbit_camera(sc, 0.5 + 0.7 * k, 0.3 + 0.05 * k, 3.0)))
    prims = mixed_primitives()
    sc = Scene(prims)
    out.append(("mixed", sc, _orbit_camera(sc, 0.8, 0.5, 1.6)))
    far = Scene([_translated(p, (3.0e5, -2.0e5, 1.0e5)) for p in prims])
    out.append(("mixed, far from the origin", far, _orbit_camera(far, 0.8, 0.5, 1.6)))
    return out


def mixed_primitives() -> list:
    """A 5k-triangle icosphere, every bounded analytic primitive at 0.4 scale around
    it, and a floor plane."""
    v, f = icosphere(4)
    prims = [Mesh(0.6 * v + (0.5, 0.2, 0.3), f, name="icosphere")] + [
        _moved(s, (1.6 * math.cos(k), 0.4 * math.sin(2 * k), 1.6 * math.sin(k)))
        for k, s in enumerate(analytic_primitives().values()) if not isinstance(s, S.Plane)]
    prims.append(S.Plane((0.0, -1.2, 0.0), (0.0, 1.0, 0.0)))
    return prims


def _moved(p, offset):
    """A primitive scaled by 0.4 about the origin and moved by offset (world units)."""
    if isinstance(p, Mesh):
        return Mesh(p.vertices + offset, p.faces, name=p.name)
    M = np.diag([0.4, 0.4, 0.4, 1.0])
    M[:3, 3] = offset
    if isinstance(p, S.Plane):
        return S.Plane(p.point + offset, p.n)
    return S.Transformed(p, M) if not isinstance(p, S.Transformed) else S.Transformed(p.shape, M @ p.matrix)


def _translated(p, offset):
    """A primitive moved by offset (world units)."""
    if isinstance(p, Mesh):
        return Mesh(p.vertices + offset, p.faces, name=p.name)
    return p.shifted(np.asarray(offset, dtype=np.float64))


def _orbit_camera(scene: Scene, azimuth: float, elevation: float, distance: float,
                  half_angle: float = 0.45) -> Camera:
    """A camera on a sphere of ``distance``·radius about the scene's centre, looking at it."""
    r = scene.radius * distance
    w = np.array([math.cos(elevation) * math.sin(azimuth), math.sin(elevation),
                  math.cos(elevation) * math.cos(azimuth)])
    return Camera(scene.centre + r * w, -w, (0.0, 1.0, 0.0), half_angle)


def accuracy(full: bool) -> tuple[list[dict], list[tuple[str, ref.Agreement]]]:
    """Rows of the accuracy figures pooled over ``accuracy_scenes``, and the
    per-scene comparisons (for the tests to look into)."""
    W, H = (128, 96) if full else (48, 36)
    per = []
    scenes = accuracy_scenes(full)
    for name, sc, cam in scenes:
        fast = render(sc, cam, W, H, "normals")
        per.append((name, ref.compare(sc, cam, W, H, fast)))
    n = 20_000 if full else 2_000
    return accuracy_rows(per) + edge_rays(scenes, n) + analytic_edge_rays(scenes, n), per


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
    fast = sc.intersect(eye, d)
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
    cam = _orbit_camera(sc, 0.8, 0.5, 1.6)
    o, d = ref.camera_rays(cam, W, H, *ref.pixel_positions(W, H), sc.centre)
    ids_r, lit_r = ref.lit(sc, o, d, towards_light)

    def answer(oo, dd):
        i, l = ref.lit(sc, oo, dd, towards_light)
        return 2 * i + l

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


def cos426_accuracy(full: bool, folder: str = COS426) -> list[dict]:
    """Every COS 426 example scene of ../shared with its own camera against the
    reference (no rows where the folder is absent): id disagreements within
    LATERAL_LIMIT float32 roundings of an edge, t on meshes within 1e-4 and on
    analytic shapes (not near-tangent) within 1e-12."""
    import glob

    from .scenefile import load_scene

    paths = sorted(glob.glob(os.path.join(folder, "*.scn")))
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


# -------------------------------------------------------------- watertightness
def watertight_meshes() -> list[tuple[str, tuple[np.ndarray, np.ndarray]]]:
    out = [("icosphere 5k", icosphere(4)), ("jittered uv sphere 4.5k", jittered_uv_sphere(48)),
           ("subdivided cube 768", subdivided_cube(3))]
    tp = teapot()
    if tp is not None:
        out.append(("teapot", tp))
    return out


def watertightness(full: bool) -> list[dict]:
    """Random rays from points inside closed meshes must all hit (at unit scale and
    moved to 1.5e5 from the origin); rays aimed exactly at vertices are counted in
    their own rows."""
    rng = np.random.default_rng(6)
    n_rays = 1_000_000 if full else 25_000
    n_vertex = 100_000 if full else 5_000
    rows = []
    for name, (v, f) in watertight_meshes():
        inside = interior_points(v, f, 1000 if full else 100, rng)
        for far in (0.0, 1.5e5):
            off = far * np.array([0.6, 0.0, 0.8])
            sc = Scene([Mesh(v + off, f, name=name)])
            where = "unit scale" if far == 0 else "at 1.5e5"
            p = inside[rng.integers(len(inside), size=n_rays)] + off - sc.centre
            miss = _misses(sc, p, unit_vectors(n_rays, rng))
            rows.append(row(f"watertight: {name}, {where}, random rays from inside (misses)", n_rays, miss,
                            miss / n_rays))
            p = inside[rng.integers(len(inside), size=n_vertex)] + off - sc.centre
            target = v[rng.integers(len(v), size=n_vertex)] + off - sc.centre
            d = target - p
            miss = _misses(sc, p, d / np.linalg.norm(d, axis=1, keepdims=True))
            rows.append(row(f"watertight: {name}, {where}, rays from inside aimed at vertices (misses)",
                            n_vertex, miss, miss / n_vertex))
            if name.startswith("icosphere"):
                # From outside, aimed at a vertex at least ~6 degrees off the tangent
                # plane (inside the vertex's cone of incidence): must hit.
                vi = rng.integers(len(v), size=n_vertex)
                nrm = v[vi] / np.linalg.norm(v[vi], axis=1, keepdims=True)
                u = unit_vectors(n_vertex, rng)
                u -= np.sum(u * nrm, axis=1, keepdims=True) * nrm
                u /= np.linalg.norm(u, axis=1, keepdims=True)
                back = nrm * rng.uniform(0.1, 1.0, (n_vertex, 1)) + u * rng.uniform(0.0, 0.4, (n_vertex, 1))
                target = v[vi] + off - sc.centre
                eye = target + 2.0 * back / np.linalg.norm(back, axis=1, keepdims=True)
                miss = _misses(sc, eye, (target - eye) / np.linalg.norm(target - eye, axis=1, keepdims=True))
                rows.append(row(f"watertight: {name}, {where}, rays from outside aimed at vertices (misses)",
                                n_vertex, miss, miss / n_vertex))
    return rows


def shared_edges(full: bool) -> list[dict]:
    """Pairs of analytic triangles (``tri`` primitives) sharing an edge, and rays
    from random origins through random points of that edge from a side where the
    two triangles lie on either side of it: each ray must hit one of them, at
    t = |p − o|."""
    rng = np.random.default_rng(11)
    pairs, per = (200, 5_000) if full else (20, 2_000)
    misses, worst = 0, 0.0
    for _ in range(pairs):
        a, b, c, e = rng.uniform(-1, 1, (4, 3))
        sc = Scene([S.Triangle(a, b, c), S.Triangle(b, a, e)])
        a, b, c, e = (x - sc.centre for x in (a, b, c, e))
        o = rng.uniform(-3, 3, (per, 3))
        p = a + rng.uniform(0, 1, (per, 1)) * (b - a)
        n = np.cross(a - o, b - o)
        across = np.sign(np.sum(n * (c - o), axis=1)) != np.sign(np.sum(n * (e - o), axis=1))
        o, p = o[across], p[across]
        d = (p - o) / np.linalg.norm(p - o, axis=1, keepdims=True)
        h = sc.intersect(o, d)
        misses += int(np.count_nonzero(h.prim < 0))
        hit = h.prim >= 0
        want = np.linalg.norm(p - o, axis=1)
        worst = max(worst, float((np.abs(h.t[hit] - want[hit]) / want[hit]).max(initial=0.0)))
    return [row("watertight: analytic triangles sharing an edge, rays through it (misses; worst rel t)",
                pairs * per, misses, worst)]


def _misses(scene: Scene, o: np.ndarray, d: np.ndarray, chunk: int = 1 << 17) -> int:
    count = 0
    for s in range(0, len(d), chunk):
        count += int(np.count_nonzero(scene.intersect(o[s:s + chunk], d[s:s + chunk]).prim < 0))
    return count


# ---------------------------------------------------------- offset and scale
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
        prims = [_translated(_scaled(p, s), off) if s != 1.0 else _translated(p, off) for p in base_prims]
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


# ------------------------------------------------------- far and tangent spheres
def _exact_sphere(o, d, c, r):
    """(discriminant margin Δ/a ≈ r² − distance², nearest positive root or None) of
    |o + t·d − c| = r, exact in rational arithmetic (the root to 40 digits)."""
    F = [Fraction(float(x)) for x in o]
    D = [Fraction(float(x)) for x in d]
    C = [Fraction(float(x)) for x in c]
    R = Fraction(float(r))
    f = [a - b for a, b in zip(F, C)]
    a = sum(x * x for x in D)
    b = sum(x * y for x, y in zip(f, D))
    cc = sum(x * x for x in f) - R * R
    disc = b * b - a * cc
    margin = disc / a
    if disc < 0:
        return margin, None
    getcontext().prec = 40
    sq = (Decimal(disc.numerator) / Decimal(disc.denominator)).sqrt()
    bd = Decimal(b.numerator) / Decimal(b.denominator)
    ad = Decimal(a.numerator) / Decimal(a.denominator)
    for t in ((-bd - sq) / ad, (-bd + sq) / ad):
        if t > 0:
            return margin, float(t)
    return margin, None


def _round_shapes(c: np.ndarray, r: float) -> dict[str, S.Shape]:
    """The same sphere three ways: a Sphere, an Ellipsoid with equal radii and a unit
    sphere under a uniform scale."""
    M = np.diag([r, r, r, 1.0])
    M[:3, 3] = c
    return {"sphere": S.Sphere(c, r), "ellipsoid": S.Ellipsoid(c, (r, r, r)),
            "transformed sphere": S.Transformed(S.Sphere((0.0, 0.0, 0.0), 1.0), M)}


def far_spheres(full: bool) -> list[dict]:
    """Spheres (also as ellipsoids and transformed unit spheres) at distance/radius up
    to 1e6 and rays grazing their silhouette, against the exact discriminant: no false
    miss where Δ > 1e-9·r² (and no false hit where Δ < −1e-9·r²), and t within
    16·ε·(|f|·r/√Δ + t) of the exact root."""
    rng = np.random.default_rng(7)
    n = 20_000 if full else 1_500
    kinds = list(_round_shapes(np.zeros(3), 1.0))
    false = dict.fromkeys(kinds, 0)
    bad_t = dict.fromkeys(kinds, 0)
    worst = dict.fromkeys(kinds, 0.0)
    hits = dict.fromkeys(kinds, 0)
    for _ in range(n):
        r = 10.0 ** rng.uniform(-3, 3)
        rho = 10.0 ** rng.uniform(0.3, 6)
        o = rng.normal(size=3) * r * 10.0 ** rng.uniform(-1, 2)
        w = unit_vectors(1, rng)[0]
        c = o + rho * r * w
        e = np.cross(w, unit_vectors(1, rng)[0])
        e /= np.linalg.norm(e)
        u = rng.uniform()
        if u < 0.4:
            s = 1.0 - 10.0 ** -rng.uniform(0, 12)
        elif u < 0.8:
            s = 1.0 + 10.0 ** -rng.uniform(0, 12)
        else:
            s = rng.uniform(0, 1)
        d = c + s * r * e - o
        d /= np.linalg.norm(d)
        margin, t_exact = _exact_sphere(o, d, c, r)
        tol = 1e-9 * r * r
        for kind, shape in _round_shapes(c, r).items():
            t = float(shape.intersect(o, d[None])[0])
            if t_exact is not None and margin > tol and not math.isfinite(t):
                false[kind] += 1
            elif margin < -tol and math.isfinite(t):
                false[kind] += 1
            if t_exact is not None and math.isfinite(t) and margin > 0:
                hits[kind] += 1
                fl = float(np.linalg.norm(o - c))
                ratio = abs(t - t_exact) / (16 * EPS64 * (fl * r / math.sqrt(float(margin)) + t_exact))
                worst[kind] = max(worst[kind], ratio)
                bad_t[kind] += ratio > 1.0
    rows = []
    for kind in kinds:
        rows.append(row(f"far/tangent {kind}s: false misses or hits vs the exact discriminant", n, false[kind],
                        false[kind] / n))
        rows.append(row(f"far/tangent {kind}s: t error over the bound 16eps(|f|r/sqrtD + t)", hits[kind],
                        bad_t[kind], worst[kind]))
    return rows


# ------------------------------------------------------------------- grazing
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
            speck = int(np.count_nonzero(_speckles(ids_f) & ~_speckles(ids_r)))
            rays += W * H
            fails += nan + holes + speck
            worst = max(worst, agree.lateral.max(initial=0.0))
        rows.append(row(f"grazing 90..0.01 deg: {name}: NaN, holes, speckles (worst edge distance)", rays,
                        fails, worst))
    return rows


def _speckles(ids: np.ndarray) -> np.ndarray:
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


# ---------------------------------------------------------- self-intersection
def _self_hit_scene(kind: str, mag: float, v, f):
    """(scene, the primitive, its centre in centred coordinates, its size) with
    coordinates of magnitude ``mag``: up to 1 the object has that size at the origin;
    beyond, a unit object sits ``mag`` from the scene's centre, kept there by a
    companion sphere on the other side."""
    size, at = (mag, np.zeros(3)) if mag <= 1 else (1.0, np.array([mag, 0.0, 0.0]))
    if kind == "sphere":
        prim = S.Sphere(at, size)
    elif kind == "plane":
        prim = S.Plane(at, (0.2, 1.0, 0.1))
    else:
        prim = Mesh(v * size + at, f, name="icosphere")
    if mag > 1:
        sc = Scene([prim, S.Sphere(-at, size)])
    elif kind == "plane":
        sc = Scene([prim, S.Sphere(at - (0.0, 2.0 * size, 0.0), size)])
    else:
        sc = Scene([prim])
    return sc, prim, at - sc.centre, size


def self_intersection(full: bool) -> list[dict]:
    """Shadow rays leaving points on a sphere, a plane and a convex mesh at coordinate
    magnitudes 1e-3 … 1e6 towards random directions on the outer side, from origins
    offset by shading.phong's rule (along the geometric normal by
    max(k·(|p| + |o| + t), radius·2⁻⁴⁰), k = MESH_OFFSET or SHAPE_OFFSET): none may
    hit the surface it leaves (all three are convex: any hit is a self-hit)."""
    rng = np.random.default_rng(8)
    n = 200_000 if full else 10_000
    v, f = icosphere(3)
    rows = []
    for kind in ("sphere", "plane", "mesh"):
        rays = fails = 0
        for mag in (1e-3, 1e-1, 1e1, 1e3, 1e6):
            sc, prim, c, size = _self_hit_scene(kind, mag, v, f)
            eye = c + 3.0 * size * np.array([0.3, 0.8, 0.5])
            aim = c + 0.9 * size * rng.uniform(-1, 1, (n, 3))
            d = aim - eye
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            hits = sc.intersect(eye, d)
            k = np.nonzero(hits.prim == 0)[0]
            h = Hits(hits.t[k], hits.prim[k], hits.face[k], hits.u[k], hits.v[k])
            _, ng = sc.normals(eye, d[k], h, smooth=False)
            p = eye + h.t[:, None] * d[k]
            scale = MESH_OFFSET if kind == "mesh" else SHAPE_OFFSET
            off = np.maximum(shadow_offset(eye, p, h.t, scale), sc.radius * 2.0 ** -40)
            so = p + off[:, None] * ng
            L = unit_vectors(len(k), rng)
            L = np.where((np.sum(L * ng, axis=1) < 0)[:, None], -L, L)
            if kind == "mesh":
                # The mesh alone in the same centred frame: anything blocking is itself.
                alone = Scene([prim])
                blocked = alone.occluded(so + sc.centre - alone.centre, L, np.full(len(k), np.inf),
                                         np.full(len(k), -1))
            else:
                blocked = np.isfinite(sc.shapes[0].intersect(so, L))
            rays += len(k)
            fails += int(np.count_nonzero(blocked))
        rows.append(row(f"self-intersection: shadow rays from a {kind}, magnitudes 1e-3..1e6 (self-hits)",
                        rays, fails, fails / max(rays, 1)))
    return rows


def self_intersection_inside(full: bool) -> list[dict]:
    """Shadow rays from the inner side of convex shapes (the eye inside, the light
    behind the outward normal: shading.phong then tests the shape itself), offset
    inward by phong's rule, at magnitudes 1e-3 … 1e6: each must meet the far wall
    where the reference, from the same origin, does (|Δt| <= 1e-6·t), not its own
    near wall."""
    rng = np.random.default_rng(13)
    n = 50_000 if full else 4_000
    rows = []
    for kind in ("sphere", "box", "cylinder", "cone", "ellipsoid"):
        rays = fails = 0
        worst = 0.0
        for mag in (1e-3, 1e-1, 1e1, 1e3, 1e6):
            size, at = (mag, np.zeros(3)) if mag <= 1 else (1.0, np.array([mag, 0.0, 0.0]))
            shape = {"sphere": lambda: S.Sphere(at, size),
                     "box": lambda: S.Box(at - size * np.array([1.0, 0.7, 0.8]), at + size * np.array([0.9, 1.0, 0.6])),
                     "cylinder": lambda: S.Cylinder(at, size, 1.5 * size),
                     "cone": lambda: S.Cone(at, size, 2.0 * size),
                     "ellipsoid": lambda: S.Ellipsoid(at, size * np.array([1.0, 0.6, 0.8]))}[kind]()
            sc = Scene([shape, S.Sphere(-at, size)]) if mag > 1 else Scene([shape])
            eye = at - sc.centre + size * np.array([0.05, -0.3, 0.02])   # inside every shape here
            d = unit_vectors(n, rng)
            hits = sc.intersect(eye, d)
            k = np.nonzero(hits.prim == 0)[0]
            h = Hits(hits.t[k], hits.prim[k], hits.face[k], hits.u[k], hits.v[k])
            _, ng = sc.normals(eye, d[k], h, smooth=False)
            p = eye + h.t[:, None] * d[k]
            off = np.maximum(shadow_offset(eye, p, h.t, SHAPE_OFFSET), sc.radius * 2.0 ** -40)
            L = unit_vectors(len(k), rng)
            L = np.where((np.sum(L * ng, axis=1) > 0)[:, None], -L, L)      # into the shape
            keep = np.sum(L * ng, axis=1) < -0.1                               # not grazing
            so = (p - off[:, None] * ng)[keep]
            L = L[keep]
            t_fast = sc.shapes[0].intersect(so, L)
            t_ref, _ = ref.hit_shape(sc.shapes[0], so, L)
            rel = np.abs(t_fast - t_ref) / t_ref
            rays += len(L)
            fails += int(np.count_nonzero(~(rel <= 1e-6)))
            worst = max(worst, float(np.nanmax(rel, initial=0.0)))
        rows.append(row(f"self-intersection: shadow rays from inside a {kind}, magnitudes 1e-3..1e6 "
                        "(self-hits; worst rel t)", rays, fails, worst))
    return rows


# ----------------------------------------------------------- degenerate input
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
        h = mixed.intersect(o, d)
    fails = int(np.count_nonzero(h.prim >= 0) + np.count_nonzero(np.isnan(h.t)))
    rows.append(row("NaN and inf rays: hits or NaN t", n, fails, 0.0))

    for deg in (0.01, 89.9):
        fails = 0
        sc = mixed
        cam = _orbit_camera(sc, 0.8, 0.5, 1.6, math.radians(deg))
        for mode in ("shaded", "normals", "depth"):
            fails += _nan_in(render(sc, cam, W, H, mode))
        fast = render(sc, cam, W, H, "normals")
        agree = ref.compare(sc, cam, W, H, fast)
        fails += int(np.count_nonzero(agree.lateral > LATERAL_LIMIT))
        rows.append(row(f"camera half-angle {deg:g} deg: NaN, disagreements beyond an edge rounding", W * H, fails,
                        agree.lateral.max(initial=0.0)))
    return rows


# --------------------------------------------------------------------- report
CHECKS = (accuracy, cos426_accuracy, shadows, watertightness, shared_edges, invariance, far_spheres, grazing, self_intersection,
          self_intersection_inside, degenerate)


def report(full: bool = False) -> list[dict]:
    """Every check's rows: reduced counts (CI) or, with ``full``, the full counts."""
    rows = []
    for check in CHECKS:
        out = check(full)
        rows.extend(out[0] if check is accuracy else out)
    return rows


def print_table(rows: list[dict], file=None) -> None:
    """One table: test, rays, failures, worst error."""
    width = max(len(r["test"]) for r in rows)
    print(f"{'test':<{width}}  {'rays':>9}  {'failures':>8}  worst error", file=file)
    for r in rows:
        print(f"{r['test']:<{width}}  {r['rays']:>9}  {r['failures']:>8}  {r['worst_error']:.3g}", file=file)
    bad = sum(1 for r in rows if r["failures"])
    print(f"{len(rows)} checks, {bad} with failures", file=file)
