"""Self-intersection: shadow rays leaving a surface (from outside and from inside, at
coordinate magnitudes 1e-3 … 1e6) must not hit it again."""
from __future__ import annotations

import numpy as np

from raycaster import shapes as S
from raycaster.meshes import Mesh
from raycaster.scene import Scene
from raycaster.shading import MESH_OFFSET, SHAPE_OFFSET

from .. import numpy_scene as NS
from .. import reference as ref
from ..numpy_scene import shadow_offset
from ..numpy_shapes import intersect
from .common import row
from .scenes import icosphere, unit_vectors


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
    offset by the kernel's rule (kernels/surface.py: along the geometric normal by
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
            hits = NS.intersect(sc, eye, d)
            k = np.nonzero(hits.prim == 0)[0]
            h = hits.subset(k)
            _, ng = NS.normals(sc, eye, d[k], h, smooth=False)
            p = eye + h.t[:, None] * d[k]
            scale = MESH_OFFSET if kind == "mesh" else SHAPE_OFFSET
            off = np.maximum(shadow_offset(eye, p, h.t, scale), sc.radius * 2.0 ** -40)
            so = p + off[:, None] * ng
            L = unit_vectors(len(k), rng)
            L = np.where((np.sum(L * ng, axis=1) < 0)[:, None], -L, L)
            if kind == "mesh":
                # The mesh alone in the same centred frame: anything blocking is itself.
                alone = Scene([prim])
                blocked = NS.occluded(alone, so + sc.centre - alone.centre, L, np.full(len(k), np.inf),
                                      np.full(len(k), -1))
            else:
                blocked = np.isfinite(intersect(sc.shapes[0], so, L))
            rays += len(k)
            fails += int(np.count_nonzero(blocked))
        rows.append(row(f"self-intersection: shadow rays from a {kind}, magnitudes 1e-3..1e6 (self-hits)",
                        rays, fails, fails / max(rays, 1)))
    return rows


def _convex(kind: str, at: np.ndarray, size: float) -> S.Shape:
    """A convex shape of the given kind and size (world units) centred near ``at``."""
    if kind == "sphere":
        return S.Sphere(at, size)
    if kind == "box":
        return S.Box(at - size * np.array([1.0, 0.7, 0.8]), at + size * np.array([0.9, 1.0, 0.6]))
    if kind == "cylinder":
        return S.Cylinder(at, size, 1.5 * size)
    if kind == "cone":
        return S.Cone(at, size, 2.0 * size)
    return S.Ellipsoid(at, size * np.array([1.0, 0.6, 0.8]))


def self_intersection_inside(full: bool) -> list[dict]:
    """Shadow rays from the inner side of convex shapes (the eye inside, the light
    behind the outward normal: the kernel then tests the shape itself), offset
    inward by the same rule, at magnitudes 1e-3 … 1e6: each must meet the far wall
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
            shape = _convex(kind, at, size)
            sc = Scene([shape, S.Sphere(-at, size)]) if mag > 1 else Scene([shape])
            eye = at - sc.centre + size * np.array([0.05, -0.3, 0.02])   # inside every shape here
            d = unit_vectors(n, rng)
            hits = NS.intersect(sc, eye, d)
            k = np.nonzero(hits.prim == 0)[0]
            h = hits.subset(k)
            _, ng = NS.normals(sc, eye, d[k], h, smooth=False)
            p = eye + h.t[:, None] * d[k]
            off = np.maximum(shadow_offset(eye, p, h.t, SHAPE_OFFSET), sc.radius * 2.0 ** -40)
            L = unit_vectors(len(k), rng)
            L = np.where((np.sum(L * ng, axis=1) > 0)[:, None], -L, L)      # into the shape
            keep = np.sum(L * ng, axis=1) < -0.1                               # not grazing
            so = (p - off[:, None] * ng)[keep]
            L = L[keep]
            t_fast = intersect(sc.shapes[0], so, L)
            t_ref, _ = ref.hit_shape(sc.shapes[0], so, L)
            rel = np.abs(t_fast - t_ref) / t_ref
            rays += len(L)
            fails += int(np.count_nonzero(~(rel <= 1e-6)))
            worst = max(worst, float(np.nanmax(rel, initial=0.0)))
        rows.append(row(f"self-intersection: shadow rays from inside a {kind}, magnitudes 1e-3..1e6 "
                        "(self-hits; worst rel t)", rays, fails, worst))
    return rows
