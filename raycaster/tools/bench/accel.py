"""The acceleration structures of the analytic shapes (BVH, grid, octree, BSP and none)
on uniform and clustered spheres, walked by the compiled walks (``kernels.walk``) that
rendering uses: build time from the box arrays, memory, and rays per second of a whole
image's primary rays, alone and with one shadow ray per hit, on two threads; and 1,000
spheres against one sphere covering the same area."""
from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor
from functools import partial

import numpy as np

from raycaster.accel import KINDS, build_boxes, shape_boxes
from raycaster.camera import Camera
from raycaster.kernels import walk as W
from raycaster.shapearrays import shape_table
from raycaster.shapes import Shape, Sphere

from ..table import Table
from .child import rows_in_child
from .config import Config, Skipped, verdict
from .scenes import sphere_grid
from .timing import median_time, ratio, rounds

#: the BVH over 100,000 uniform spheres, primary + shadow rays together on two threads
#: over a whole 1280×720 image: at least this many million rays per second,
TARGET_MRAYS = 3.0
TARGET_AT = (100_000, (1280, 720))
#: and 1,000 spheres within this factor of one sphere covering the same area
TARGET_SPHERES = 3.0
THREADS = 2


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


#: the contiguous pieces of an image a thread takes one at a time, per thread
PIECES = 8


class Image:
    """A whole image's primary rays from ``eye`` (directions ``d`` (W·H, 3)) and, with
    shadows, one shadow ray per hit towards the point ``light``, traced through a
    structure on ``THREADS`` threads (the walks release Python's lock; what runs between
    them is numpy over arrays). The pixels go in PIECES·THREADS contiguous pieces, each
    to the next free thread, as the renderer hands out tiles: in two halves, one thread
    sat idle while the other finished the costlier half (measured: 0.45 against 0.51 s
    of one thread on the 100,000 spheres' image)."""

    def __init__(self, eye, d, light, pool: ThreadPoolExecutor):
        self.eye = np.asarray(eye, dtype=np.float64)
        self.d = np.ascontiguousarray(d, dtype=np.float64)
        self.light = np.asarray(light, dtype=np.float64)
        self.pool = pool
        self.parts = [p for p in np.array_split(np.arange(len(self.d)), PIECES * THREADS) if len(p)]

    def _part(self, s, table, rows, shadows: bool) -> int:
        d = self.d[rows[0]:rows[-1] + 1]
        t, k = W.trace_nearest(s, table, self.eye, d)
        if not shadows:
            return len(d)
        hit = np.flatnonzero(k >= 0)
        p = self.eye + t[hit, None] * d[hit]
        to_light = self.light - p
        dist = np.sqrt(np.einsum("ij,ij->i", to_light, to_light))
        # from the hit point itself: the walk skips the convex sphere a ray leaves
        W.trace_occluded(s, table, p, to_light / dist[:, None], dist, table.ids[k[hit]])
        return len(d) + len(hit)

    def trace(self, s, table, shadows: bool) -> int:
        """Rays traced (primary, plus shadow rays with ``shadows``)."""
        return sum(self.pool.map(lambda rows: self._part(s, table, rows, shadows), self.parts))


def _camera_rays(half: float, size: tuple[int, int], step: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(eye, directions, light) of the bench's view of the spheres' cube of half-side
    ``half``: the eye outside it looking at its centre, the cube filling the image;
    every ``step``-th pixel's ray."""
    w, h = size
    eye = np.array([0.3, 0.5, 3.0]) * half
    cam = Camera(eye, -eye, (0.0, 1.0, 0.0), 0.5)
    x, y = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    d = cam.directions(w, h, x.ravel()[::step], y.ravel()[::step])
    return eye, d, np.array([1.0, 3.0, 2.0]) * half


def bench_rows(quick: bool) -> list[dict]:
    """The ``raycast bench`` section: for 10, 1,000 (and, unless ``quick``, 100,000)
    spheres, uniform and clustered, each structure's build time from the box arrays
    (``build_boxes``, as a scene of arrays calls it), the memory of its arrays, and the
    million rays per second of a whole image (1280×720, quick 320×180) of primary rays,
    then primary + one shadow ray per hit towards a point light, on two threads. The
    median of repeats, after a warm-up that compiles the walks. ``none`` traces every
    k-th pixel only on big scenes (noted in the ``rays`` column)."""
    counts = (10, 1000) if quick else (10, 1000, 100_000)
    size = (320, 180) if quick else (1280, 720)
    repeats = 3 if quick else 5
    rows = []
    with ThreadPoolExecutor(THREADS) as pool:
        for count in counts:
            for layout in ("uniform", "clustered"):
                shapes = bench_scene(count, layout)
                lo, hi = shape_boxes(shapes)
                table = shape_table(shapes)
                half = 10.0 * (count / 1000.0) ** (1.0 / 3.0)
                for kind in KINDS:
                    step = 1 if kind != "none" else max(1, int(size[0] * size[1] * count // 2e8))
                    image = Image(*_camera_rays(half, size, step), pool)
                    build_s = median_time(partial(build_boxes, lo, hi, kind), 1 if count > 1000 else repeats)
                    a = build_boxes(lo, hi, kind)
                    s, ordered = W.in_leaf_order(a.walk_record(), table)  # as Scene.compiled_walk gives them
                    primary = median_time(partial(image.trace, s, ordered, False), repeats)
                    both = median_time(partial(image.trace, s, ordered, True), repeats)
                    n_both = image.trace(s, ordered, True)
                    n = len(image.d)
                    rows.append({"scene": layout, "spheres": count, "structure": kind,
                                 "build ms": round(build_s * 1e3, 2), "memory MB": round(a.nbytes() / 1e6, 3),
                                 "rays": n if step == 1 else f"{n} (every {step}th pixel)",
                                 "primary Mrays/s": round(n / primary / 1e6, 3),
                                 "shadow rays": n_both - n,
                                 "primary + shadow Mrays/s": round(n_both / both / 1e6, 3)})
    return rows


def spheres_rows(quick: bool) -> list[dict]:
    """1,000 spheres (quick: 100) on a square grid against one sphere covering the same
    area, the BVH (``auto``'s choice) against no structure (``auto``'s for one sphere),
    a whole image of primary + shadow rays each (1280×720, quick 320×180) on two threads,
    timed in turn per round; the ratio is the median of the rounds' ratios."""
    count = 100 if quick else 1000
    w, h = (320, 180) if quick else (1280, 720)
    cam = Camera((0.0, 0.0, 10.0), (0, 0, -1), (0, 1, 0), 0.5)
    x, y = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    d = cam.directions(w, h, x.ravel(), y.ravel())
    light = np.array([3.0, 4.0, 10.0])
    r = 3.0 / (2.5 * math.ceil(math.sqrt(count)))  # the grid spans about 6 units whatever the count
    with ThreadPoolExecutor(THREADS) as pool:
        image = Image(cam.eye, d, light, pool)
        walks = {}
        for name, shapes in (("many", sphere_grid(count, r)), ("one", sphere_grid(1, r * math.sqrt(count)))):
            lo, hi = shape_boxes(shapes)
            walks[name] = (build_boxes(lo, hi, "auto").walk_record(), shape_table(shapes))
        times = rounds({name: partial(image.trace, *w_, True) for name, w_ in walks.items()},
                       3 if quick else 7)
        traced = {name: image.trace(*w_, True) for name, w_ in walks.items()}
    return [{"spheres": n, "structure": "bvh" if n > 1 else "none", "rays": traced[name],
             "ms": round(float(np.median(times[name])) * 1e3, 2),
             "Mrays/s": round(traced[name] / float(np.median(times[name])) / 1e6, 3),
             "x one sphere": round(ratio(times, "one", name), 3)}
            for name, n in (("many", count), ("one", 1))]


def povray_rows(quick: bool) -> list[dict]:
    """The BVH (``auto``'s choice) on the POV-Ray section's spheres scene (N spheres
    placed uniformly on a ground plane, a point light above; N = 100,000, quick 1,000),
    as ``load_scene`` reads it and ``Scene.compiled_walk`` builds it: the load and the
    structure's build (the second of each in the process), and a whole image (1280×720,
    quick 320×180) of primary rays and of primary + one shadow ray per hit, from the
    scene's camera on two threads."""
    import tempfile

    from raycaster.scenefile import load_scene

    from .povray import write_scenes

    count = 1000 if quick else 100_000
    w, h = (320, 180) if quick else (1280, 720)
    with tempfile.TemporaryDirectory() as folder:
        path, _ = write_scenes(count, folder, w, h)
        load_scene(path).accelerator("auto")  # the reader's and the builder's compiled code loaded
        t0 = time.perf_counter()
        scene = load_scene(path)
        t1 = time.perf_counter()
        built = scene.accelerator("auto")
        t2 = time.perf_counter()
    s, table = scene.compiled_walk("auto")
    cam = scene.camera
    x, y = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    d = cam.directions(w, h, x.ravel(), y.ravel())
    light = next(li.position for li in scene.lights if li.position is not None) - scene.centre
    repeats = 3 if quick else 5
    with ThreadPoolExecutor(THREADS) as pool:
        image = Image(cam.eye - scene.centre, d, light, pool)
        primary = median_time(partial(image.trace, s, table, False), repeats)
        both = median_time(partial(image.trace, s, table, True), repeats)
        n_both = image.trace(s, table, True)
    return [{"spheres": count, "structure": built.kind, "load ms": round((t1 - t0) * 1e3, 1),
             "build ms": round((t2 - t1) * 1e3, 1), "rays": len(d),
             "primary Mrays/s": round(len(d) / primary / 1e6, 3), "shadow rays": n_both - len(d),
             "primary + shadow Mrays/s": round(n_both / both / 1e6, 3)}]


def section_accel(cfg: Config, ctx: dict) -> list[Table]:
    """The acceleration structures of the analytic shapes through the compiled walks, as
    ``bench_rows``, ``spheres_rows`` and ``povray_rows`` report them (each in a child
    process, memory-capped), with their targets."""
    try:
        rows = rows_in_child(__name__, f"bench_rows({cfg.quick})")
        many = rows_in_child(__name__, f"spheres_rows({cfg.quick})")
        pov = rows_in_child(__name__, f"povray_rows({cfg.quick})")
    except RuntimeError as exc:
        raise Skipped(str(exc)) from None
    if not rows or not many or not pov:
        raise Skipped("bench_rows, spheres_rows or povray_rows returned nothing")
    tab = Table.from_rows("accel", "acceleration structures of the analytic shapes, compiled walks, "
                          f"{THREADS} threads", rows)
    tab.notes.append("build: build_boxes over the shapes' box arrays; a whole image's rays from outside the "
                     "spheres' cube towards it, shadow rays from each hit towards a point light")
    n, (w, h) = TARGET_AT
    what = f"target: BVH over {n:,} uniform spheres, primary + shadow rays, {THREADS} threads, {w}x{h}"
    at = [r for r in rows if r["spheres"] == n and r["scene"] == "uniform" and r["structure"] == "bvh"]
    if at and not cfg.quick:
        v = at[0]["primary + shadow Mrays/s"]
        tab.notes.append(f"{what}: {v:.2f} Mrays/s >= {TARGET_MRAYS:g} -> {verdict(v >= TARGET_MRAYS)}")
    else:
        tab.notes.append(f"{what}: not measured (a quick run stops at {max(r['spheres'] for r in rows):,} "
                         "spheres at 320x180)")
    st = Table.from_rows("accel_spheres", "N spheres against one sphere covering the same area, compiled walks, "
                         f"primary + shadow rays, {THREADS} threads", many)
    q = many[0]["x one sphere"]
    quick = " (quick run: 100 spheres at 320x180; the target is set for 1,000 at 1280x720)" if cfg.quick else ""
    st.notes.append(f"target: {many[0]['spheres']:,} spheres within {TARGET_SPHERES:g} x one sphere of the same "
                    f"area, compiled walks{quick}: {q:.2f} x -> {verdict(q <= TARGET_SPHERES)}")
    pt = Table.from_rows("accel_povray_scene", "the BVH on the POV-Ray section's spheres scene (spheres on a "
                         f"ground plane), as loaded, compiled walks, {THREADS} threads", pov)
    p = pov[0]
    what = (f"target, the same on this scene: BVH over {n:,} spheres on a ground plane, primary + shadow rays, "
            f"{THREADS} threads, {w}x{h}")
    if cfg.quick:
        pt.notes.append(f"{what}: not measured (a quick run: {p['spheres']:,} spheres at 320x180)")
    else:
        v = p["primary + shadow Mrays/s"]
        pt.notes.append(f"{what}: {v:.2f} Mrays/s >= {TARGET_MRAYS:g} -> {verdict(v >= TARGET_MRAYS)}")
    return [tab, st, pt]
