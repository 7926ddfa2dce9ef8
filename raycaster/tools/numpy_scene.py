"""A scene's nearest hits, shadow rays and normals over arrays of rays, outside the tile
kernel: the tests' oracle of the kernel's stages, and what the stability suite measures
the renderer's geometry by.

Rays are in the scene's centred coordinates (world minus ``Scene.centre``). The analytic
shapes go through the compiled walk of their acceleration structure
(``Scene.compiled_walk``, ``raycaster.kernels.walk``), the meshes through Embree (the
same rtcIntersect/rtcOccluded packets as the kernel), a ray taking the nearer of both
and the lower primitive id at equal t; the normals are the numpy shapes'
(``raycaster.tools.numpy_shapes``) and the meshes' face and corner normals.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from raycaster import shapearrays as A
from raycaster.kernels import rays, walk
from raycaster.kernels.records import F32_MAX
from raycaster.meshes import EmbreeMeshes
from raycaster.scene import Scene

from .numpy_shapes import box_normal, normal, normalize


@dataclass
class Hits:
    """Nearest hits of N rays (structure of arrays).

    ``t`` float64 distance along the unit direction (inf at a miss); ``prim`` the
    primitive id (−1 at a miss); ``face`` the global mesh face index (−1 unless a mesh
    was hit) and ``u``, ``v`` Embree's barycentrics there.
    """

    t: np.ndarray
    prim: np.ndarray
    face: np.ndarray
    u: np.ndarray
    v: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        return self.prim >= 0

    def subset(self, rows: np.ndarray) -> Hits:
        """The hits of rays ``rows`` only."""
        return Hits(self.t[rows], self.prim[rows], self.face[rows], self.u[rows], self.v[rows])


def shadow_offset(o, p, t, precision_scale) -> np.ndarray:
    """Offset distance for rays leaving points p (N, 3) found from origins o at t:
    ``precision_scale`` (``kernels.records.SHAPE_OFFSET`` or ``MESH_OFFSET``) times
    max|p| + max|o| + t."""
    po = np.max(np.abs(p), axis=1)
    oo = np.max(np.abs(o), axis=-1) if np.ndim(o) == 2 else float(np.max(np.abs(o)))
    return precision_scale * (po + oo + t)


# ------------------------------------------------------------------ the meshes
def embree_intersect(emb: EmbreeMeshes, o32: np.ndarray, d32: np.ndarray, tfar: np.ndarray | None = None) -> dict:
    """Nearest mesh hit: dict with tfar, primID, geomID, u, v (Embree's outputs; primID and
    geomID −1 at a miss), in the packets the mesh kernels trace primary rays in."""
    emb.commit()
    res = rays.intersect(emb.scene, o32, d32, np.float32(1e37) if tfar is None else tfar)
    if emb.first_copy is not None:
        # Embree returns any of several meshes hit at exactly the same t; where
        # they share the triangle hit, the lowest mesh id wins (the scene format).
        hit = np.nonzero(res["primID"] >= 0)[0]
        g = emb.face_offset[res["geomID"][hit]] + res["primID"][hit]
        first = emb.first_copy[g]
        moved = first != g
        if moved.any():
            rows, first = hit[moved], first[moved]
            geom = np.searchsorted(emb.face_offset, first, side="right") - 1
            res["geomID"][rows] = geom
            res["primID"][rows] = first - emb.face_offset[geom]
    return res


def embree_occluded(emb: EmbreeMeshes, o32: np.ndarray, d32: np.ndarray, tfar: np.ndarray) -> np.ndarray:
    """True where some mesh lies on the ray before ``tfar``."""
    emb.commit()
    return rays.occluded(emb.scene, o32, d32, tfar)


# ------------------------------------------------------------------- the scene
def intersect(scene: Scene, o: np.ndarray, d: np.ndarray, accel: str = "auto") -> Hits:
    """Nearest hit (t > 0) of rays in centred coordinates over every primitive.

    ``o`` is (3,) or (N, 3) float64, ``d`` (N, 3) float64 unit. The analytic shapes
    are traced by the compiled walk through the acceleration structure ``accel``
    (raycaster.accel.CHOICES; every choice gives the same answer), the meshes by
    Embree. At equal t the lower primitive id wins.
    """
    n = len(d)
    t = np.full(n, np.inf)
    prim = np.full(n, -1, dtype=np.int32)
    if n and len(scene.shape_ids):
        structure, table = scene.compiled_walk(accel)
        t, k = walk.trace_nearest(structure, table, o, d)
        hit = k >= 0
        prim[hit] = table.ids[k[hit]]
    face = np.full(n, -1, dtype=np.int64)
    u = np.zeros(n, dtype=np.float32)
    v = np.zeros(n, dtype=np.float32)
    emb = scene.embree
    if emb is not None and n:
        o32 = np.asarray(o, dtype=np.float32)
        d32 = np.ascontiguousarray(d, dtype=np.float32)
        # Pass the analytic hits' t as the far bound, rounded up so that a mesh hit
        # at the same distance is still reported (and the id rule decides).
        tfar = np.minimum(t, F32_MAX).astype(np.float32)
        tfar = np.nextafter(tfar, np.float32(np.inf))
        res = embree_intersect(emb, o32, d32, tfar)
        pm = res["primID"]
        mhit = pm >= 0
        if mhit.any():
            idx = np.nonzero(mhit)[0]
            geom = res["geomID"][idx]
            tm = res["tfar"][idx].astype(np.float64)
            mid = scene.mesh_ids[geom]
            better = (tm < t[idx]) | ((tm == t[idx]) & (mid < prim[idx]))
            sel = idx[better]
            t[sel] = tm[better]
            prim[sel] = mid[better]
            face[sel] = emb.face_offset[geom[better]] + pm[sel]
            u[sel] = res["u"][sel]
            v[sel] = res["v"][sel]
    return Hits(t, prim, face, u, v)


def occluded(scene: Scene, o: np.ndarray, d: np.ndarray, tmax: np.ndarray, from_prim: np.ndarray,
             accel: str = "auto") -> np.ndarray:
    """Any-hit test for shadow rays: True where a primitive lies at 0 < t < tmax.

    ``from_prim`` is the primitive each ray leaves from: a convex analytic shape
    never shadows its own lit side, so it is skipped for its own rays. ``accel``
    (raycaster.accel.CHOICES) picks the structure the compiled walk finds the
    analytic shapes through.
    """
    n = len(d)
    blocked = np.zeros(n, dtype=bool)
    if n == 0:
        return blocked
    if len(scene.shape_ids):
        structure, table = scene.compiled_walk(accel)
        blocked = walk.trace_occluded(structure, table, o, d, tmax, from_prim)
    emb = scene.embree
    if emb is not None:
        rows = np.nonzero(~blocked)[0]
        if len(rows):
            o32 = np.ascontiguousarray(o[rows], dtype=np.float32)
            d32 = np.ascontiguousarray(d[rows], dtype=np.float32)
            tf = np.minimum(tmax[rows], F32_MAX).astype(np.float32)
            blocked[rows[embree_occluded(emb, o32, d32, tf)]] = True
    return blocked


def run_normals(run: A.ShapeRun, k: np.ndarray, p: np.ndarray, shift) -> np.ndarray | None:
    """The outward unit normals of a run's shapes ``k`` (its rows) at points ``p`` (one
    row each), as ``numpy_shapes.normal`` gives them on the shapes' objects; None where
    the kind has no vectorised form here (the objects are asked one by one)."""
    if not run._plain(k):  # shapes under a matrix: asked one by one
        return None
    if isinstance(run, A.Spheres):
        c = run.center[k] if shift is None else run.center[k] + shift
        return normalize(p - c)
    if isinstance(run, A.Boxes):
        lo, hi = run.lo[k], run.hi[k]
        if shift is not None:
            lo, hi = lo + shift, hi + shift
        return box_normal(p, 0.5 * (lo + hi), 0.5 * (hi - lo))
    return None


def normals(scene: Scene, o: np.ndarray, d: np.ndarray, hits: Hits, smooth: bool = True):
    """(shading normal, geometric normal) at the hits, both (N, 3) float64 unit,
    outward as the primitive defines it (not yet turned to the viewer); 0 at misses."""
    n = len(d)
    ns = np.zeros((n, 3))
    ng = np.zeros((n, 3))
    mesh_rows = np.nonzero(hits.face >= 0)[0]
    if len(mesh_rows):
        emb = scene.embree
        f = hits.face[mesh_rows]
        fn = emb.face_normals[f].astype(np.float64)
        ng[mesh_rows] = fn
        if smooth:
            cn = emb.corner_normals[f]
            u = hits.u[mesh_rows]
            v = hits.v[mesh_rows]
            w = 1.0 - u - v
            s = cn[:, 0:3] * w[:, None] + cn[:, 3:6] * u[:, None] + cn[:, 6:9] * v[:, None]
            s = s.astype(np.float64)
            ln = np.linalg.norm(s, axis=1)
            ok = ln > 0
            s[ok] /= ln[ok, None]
            s[~ok] = fn[~ok]
            ns[mesh_rows] = s
        else:
            ns[mesh_rows] = fn
    shape_rows = np.nonzero((hits.prim >= 0) & (hits.face < 0))[0]
    if len(shape_rows):
        pids = hits.prim[shape_rows]
        order = np.argsort(pids, kind="stable")
        sorted_rows = shape_rows[order]
        uniq, starts = np.unique(pids[order], return_index=True)
        ends = np.append(starts[1:], len(order))
        # shape index from primitive id, and the run each lies in (the scene's storage)
        kidx = np.searchsorted(scene.shape_ids, uniq)
        run_of = scene._row_run[kidx]
        for r in np.unique(run_of):
            sel = np.flatnonzero(run_of == r)
            run = scene._runs[r]
            rows = np.concatenate([sorted_rows[starts[i]:ends[i]] for i in sel])
            local = np.repeat(scene._row_local[kidx[sel]], ends[sel] - starts[sel])
            oo = o[rows] if o.ndim == 2 else o
            nk = run_normals(run, local, oo + hits.t[rows, None] * d[rows], scene._shift)
            if nk is not None:  # the kind's normal over all its rows at once
                ng[rows] = nk
                ns[rows] = nk
                continue
            for i in sel:
                rows = sorted_rows[starts[i]:ends[i]]
                oo = o[rows] if o.ndim == 2 else o
                p = oo + hits.t[rows, None] * d[rows]
                nk = normal(scene.shapes[int(kidx[i])], p)
                ng[rows] = nk
                ns[rows] = nk
    return ns, ng
