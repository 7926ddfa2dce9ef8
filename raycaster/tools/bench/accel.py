"""The acceleration structures of the analytic shapes (BVH, grid, octree, BSP and none)
on uniform and clustered spheres: build time, memory, tests and visits per ray, rays
per second, with and without shadow rays."""
from __future__ import annotations

import time

import numpy as np

from raycaster.accel import KINDS, build
from raycaster.shapes import Shape, Sphere

from ..table import Table
from .child import rows_in_child
from .config import Config, Skipped


def bench_scene(count: int, layout: str, seed: int = 0) -> list[Shape]:
    """``count`` spheres in a cube of side 20·(count/1000)^(1/3) (constant density):
    ``uniform`` (radius 0.3, uniform centres) or ``clustered`` (nine in ten in eight
    tight clusters of radius-0.1 spheres, the rest uniform: the classic case where a
    uniform grid sized by count and bounds puts most shapes into a few cells)."""
    rng = np.random.default_rng(seed)
    half = 10.0 * (count / 1000.0) ** (1.0 / 3.0)
    if layout == "uniform":
        centres = rng.uniform(-half, half, (count, 3))
        radii = np.full(count, 0.3)
    elif layout == "clustered":
        k = count * 9 // 10
        seeds = rng.uniform(-0.8 * half, 0.8 * half, (8, 3))
        centres = np.concatenate([seeds[rng.integers(0, 8, k)] + rng.normal(scale=half / 40, size=(k, 3)),
                                  rng.uniform(-half, half, (count - k, 3))])
        radii = np.concatenate([np.full(k, 0.1), np.full(count - k, 0.3)])
    else:
        raise ValueError(f"unknown layout {layout!r}: uniform or clustered")
    return [Sphere(c, r) for c, r in zip(centres, radii, strict=True)]


def bench_rows(quick: bool) -> list[dict]:
    """The ``raycast bench`` section: for 10, 1,000 (and, unless ``quick``, 100,000)
    spheres, uniform and clustered, each structure's build time (bounds gathered through
    the Shape interface included), memory of its arrays, and per ray the shape tests,
    nodes (or cells) visited and rays per second, for nearest-hit rays alone and with
    one shadow ray per hit towards a point light. Rays come from a point outside the
    spheres' cube towards uniform points inside it. One timing per row, after a
    warm-up that compiles the kernels. ``none`` gets fewer rays on big scenes (noted
    in the ``rays`` column)."""
    counts = (10, 1000) if quick else (10, 1000, 100_000)
    n_rays = 4000 if quick else 20_000
    warm = bench_scene(50, "uniform")
    for kind in KINDS:
        build(warm, kind).nearest(np.zeros(3), np.array([[0.0, 0.0, 1.0]]))
    rows = []
    for count in counts:
        for layout in ("uniform", "clustered"):
            shapes = bench_scene(count, layout)
            half = 10.0 * (count / 1000.0) ** (1.0 / 3.0)
            rng = np.random.default_rng(1)
            eye = np.array([0.3, 0.5, 3.0]) * half
            light = np.array([1.0, 3.0, 2.0]) * half
            for kind in KINDS:
                n = n_rays if kind != "none" else int(min(n_rays, max(200, 4e7 // (count * 20))))
                d = rng.uniform(-half, half, (n, 3)) - eye
                d /= np.linalg.norm(d, axis=1)[:, None]
                a = build(shapes, kind)
                t0 = time.perf_counter()
                t, k = a.nearest(eye, d)
                t_near = time.perf_counter() - t0
                near = a.stats
                hit = np.isfinite(t)
                p = eye + t[hit, None] * d[hit]
                to_light = light - p
                dist = np.sqrt(np.einsum("ij,ij->i", to_light, to_light))
                to_light /= dist[:, None]
                t0 = time.perf_counter()
                a.occluded(p, to_light, dist, k[hit])
                t_shadow = time.perf_counter() - t0
                shadow = a.stats
                common = {"scene": layout, "spheres": count, "structure": kind,
                          "build ms": round(a.build_seconds * 1e3, 2), "memory MB": round(a.nbytes() / 1e6, 3)}
                for shadows, rays, secs, tests, visits in (
                        (False, n, t_near, near.tests, near.visits),
                        (True, n + int(hit.sum()), t_near + t_shadow, near.tests + shadow.tests,
                         near.visits + shadow.visits)):
                    rows.append(dict(common, shadows=shadows, rays=rays,
                                     **{"tests/ray": round(tests / rays, 2), "visits/ray": round(visits / rays, 2),
                                        "rays/s": round(rays / secs) if secs > 0 else None}))
    return rows


def section_accel(cfg: Config, ctx: dict) -> list[Table]:
    """The acceleration structures of the analytic shapes, as
    ``bench_rows`` reports them (in a child process, memory-capped)."""
    try:
        rows = rows_in_child(__name__, f"bench_rows({cfg.quick})")
    except RuntimeError as exc:
        raise Skipped(str(exc)) from None
    if not rows:
        raise Skipped("bench_rows returned nothing")
    return [Table.from_rows("accel", "acceleration structures of the analytic shapes", rows)]
