"""Watertightness: rays from inside closed meshes (near the origin and far from it) and
through edges shared by two analytic triangles must all hit."""
from __future__ import annotations

import numpy as np

from raycaster import shapes as S
from raycaster.meshes import Mesh
from raycaster.scene import Scene

from ..numpy_scene import intersect
from .common import row
from .scenes import icosphere, interior_points, jittered_uv_sphere, subdivided_cube, teapot, unit_vectors


def watertight_meshes(cos426: str | None = None) -> list[tuple[str, tuple[np.ndarray, np.ndarray]]]:
    """Closed meshes: an icosphere, a jittered UV sphere, a subdivided cube and, where
    ``cos426`` names the COS 426 example scenes' folder, its teapot."""
    out = [("icosphere 5k", icosphere(4)), ("jittered uv sphere 4.5k", jittered_uv_sphere(48)),
           ("subdivided cube 768", subdivided_cube(3))]
    tp = teapot(cos426)
    if tp is not None:
        out.append(("teapot", tp))
    return out


def watertightness(full: bool, cos426: str | None = None) -> list[dict]:
    """Random rays from points inside closed meshes must all hit (at unit scale and
    moved to 1.5e5 from the origin); rays aimed exactly at vertices are counted in
    their own rows."""
    rng = np.random.default_rng(6)
    n_rays = 1_000_000 if full else 25_000
    n_vertex = 100_000 if full else 5_000
    rows = []
    for name, (v, f) in watertight_meshes(cos426):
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
        h = intersect(sc, o, d)
        misses += int(np.count_nonzero(h.prim < 0))
        hit = h.prim >= 0
        want = np.linalg.norm(p - o, axis=1)
        worst = max(worst, float((np.abs(h.t[hit] - want[hit]) / want[hit]).max(initial=0.0)))
    return [row("watertight: analytic triangles sharing an edge, rays through it (misses; worst rel t)",
                pairs * per, misses, worst)]


def _misses(scene: Scene, o: np.ndarray, d: np.ndarray, chunk: int = 1 << 17) -> int:
    count = 0
    for s in range(0, len(d), chunk):
        count += int(np.count_nonzero(intersect(scene, o[s:s + chunk], d[s:s + chunk]).prim < 0))
    return count
