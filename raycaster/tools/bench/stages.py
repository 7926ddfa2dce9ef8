"""Where the time of a frame of a mesh scene goes: the compiled tile kernel
(``raycaster.kernels.tile``) timed in modes that add one stage at a time, against the
same primary rays traced by a trivial loop through the same Embree binding, on one
thread and on two; and what Embree's robust mode costs.

The kernel has no clock inside it, so each stage is the difference of two whole-frame
timings: rays only (``kernels.rays.intersect_packets``: packets of the kernel's width
filled from arrays in the kernel's 4×2-pixel order, hits read back, nothing else), ids
mode (ray generation, the trace, the face and its normal, the id colour), the shaded
frame with the headlight, and with one point light with its shadow rays off and on.
Every row is ``Tracer.render_into`` on a pool of that many threads, in the
rectangles that ``render()`` hands them, into framebuffers allocated once; a last row
is ``render()`` as a user calls it (set-up and framebuffers included).
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from raycaster import embree as E
from raycaster.camera import Camera
from raycaster.kernels import rays as R
from raycaster.kernels.records import BLOCK_H, BLOCK_W, TFAR
from raycaster.render import View, render
from raycaster.scene import Scene
from raycaster.tracer import RECT, Tracer

from ..table import Table
from .config import Config
from .timing import ratio, rounds


def kernel_order_rays(cam: Camera, centre: np.ndarray, W: int, H: int) -> list[np.ndarray]:
    """The pixel-centre primary rays (float32 directions, centred), one array per
    rectangle that ``Tracer.render_into`` hands a thread, each in the order the
    kernel packs its packets (BLOCK_W × BLOCK_H pixels, row-major inside a block)."""
    out = []
    for y0 in range(0, H, RECT):
        for x0 in range(0, W, RECT):
            xs, ys = [], []
            x1, y1 = min(W, x0 + RECT), min(H, y0 + RECT)
            for by in range(y0, y1, BLOCK_H):
                for bx in range(x0, x1, BLOCK_W):
                    j, i = np.mgrid[by:min(y1, by + BLOCK_H), bx:min(x1, bx + BLOCK_W)]
                    xs.append(i.ravel())
                    ys.append(j.ravel())
            x = np.concatenate(xs) + 0.5
            y = np.concatenate(ys) + 0.5
            out.append(np.ascontiguousarray(cam.directions(W, H, x, y), dtype=np.float32))
    return out


def unrobust_scene(scene: Scene) -> E.Scene | None:
    """The scene's meshes in an Embree scene without the robust flag (the same float32
    vertices, the same build), or None where the binding cannot clear the flag."""
    lib = E.library()
    if not hasattr(lib, "rtcSetSceneFlags"):
        return None
    s = E.Scene()  # robust, as every scene of the core
    lib.rtcSetSceneFlags(s.handle, 0)  # flags are read at commit
    for m in scene.meshes:
        s.add_triangles(np.ascontiguousarray(m.vertices, dtype=np.float32), m.faces)
    s.commit()
    return s


class _RaysOnly:
    """A frame of primary rays through ``kernels.rays.intersect_packets`` (the kernel's
    width), one rectangle a task, its buffers allocated once."""

    def __init__(self, handle: int, eye32: np.ndarray, chunks: list[np.ndarray]):
        self.handle = handle
        self.fn = E.intersect_function(R.WIDTH)
        self.o = np.ascontiguousarray(eye32, dtype=np.float32).reshape(1, 3)
        self.tasks = []
        for d in chunks:
            n = len(d)
            self.tasks.append((d, np.full(n, TFAR, np.float32), E.packet_buffer(R.WIDTH)[0],
                               E.aligned_zeros(R.WIDTH, np.int32), np.empty(n, np.float32), np.empty(n, np.int32),
                               np.empty(n, np.int32), np.zeros(n, np.float32), np.zeros(n, np.float32)))

    def task(self, k: int) -> None:
        d, tfar, packet, valid, t, prim, geom, bu, bv = self.tasks[k]
        R.intersect_packets(self.fn, R.WIDTH, self.handle, packet, valid, self.o, d, tfar, t, prim, geom, bu, bv)

    def frame(self, pool: ThreadPoolExecutor) -> None:
        list(pool.map(self.task, range(len(self.tasks))))

    def hits(self) -> int:
        return int(sum(int((task[5] >= 0).sum()) for task in self.tasks))


class _Frame:
    """``Tracer.render_into`` of a view, into framebuffers allocated once."""

    def __init__(self, view: View):
        W, H = view.width, view.height
        self.mv = Tracer(view)
        self.t = np.empty((H, W), np.float64)
        self.ids = np.empty((H, W), np.int32)
        self.normals = np.empty((H, W, 3), np.float32)
        self.value = np.empty((H, W, 3), np.float32) if view.mode in ("flat", "normals", "shaded") else None
        self.rgb = None if view.mode == "depth" else np.empty((H, W, 3), np.uint8)

    def frame(self, pool: ThreadPoolExecutor) -> None:
        self.mv.render_into(pool, self.t, self.ids, self.normals, self.value, self.rgb)


def shadow_ray_count(lit: Scene, cam: Camera, W: int, H: int) -> int:
    """About how many shadow rays a frame of ``lit`` (one point light) casts: the hits
    whose viewer-facing normal faces the light (N·L > 0), from render()'s own t and
    normals (float32 normals: a lane at N·L ~ 0 may count otherwise than the kernel)."""
    res = render(lit, cam, W, H, shadows=False)
    hit = np.isfinite(res.t)
    ys, xs = np.nonzero(hit)
    d = cam.directions(W, H, xs + 0.5, ys + 0.5)
    eye = cam.eye - lit.centre
    p = eye + res.t[hit][:, None] * d
    pos = lit.lights[0].position - lit.centre
    L = pos - p
    nl = np.einsum("ij,ij->i", res.normals[hit].astype(np.float64), L)
    return int((nl > 0).sum())


def stage_table(cfg: Config, scene: Scene, lit: Scene, cam: Camera, W: int, H: int, reference=None) -> Table:
    """The stage table (see the module's docstring); medians of ``cfg.repeats`` rounds,
    every row and thread count called in turn in each round, the speed-up and the
    factor over rays only taken per round. ``reference``: (name, callable) of a peer
    tracing the same rays (Mitsuba 3's rays-only call), timed in the same rounds."""
    handle = scene.embree.handle
    eye = cam.eye - scene.centre
    eye32 = eye.astype(np.float32)
    chunks = kernel_order_rays(cam, scene.centre, W, H)
    n = W * H
    robust = _RaysOnly(handle, eye32, chunks)
    plain_scene = unrobust_scene(scene)
    plain = None if plain_scene is None else _RaysOnly(plain_scene.handle, eye32, chunks)
    rows = [("rays only: rtcIntersect8 in a trivial loop, robust scene", robust.frame)]
    if plain is not None:
        rows.append(("rays only, the same BVH without the robust flag", plain.frame))
    frames = [
        ("ids mode: + ray generation, face, normal, id colour", View(scene, cam, W, H, "ids")),
        ("shaded, headlight: + Phong, sRGB", View(scene, cam, W, H)),
        ("shaded, point light, shadows off", View(lit, cam, W, H, shadows=False)),
        ("shaded, point light, shadows on: + shadow rays (rtcOccluded8)", View(lit, cam, W, H)),
    ]
    rows += [(name, _Frame(view).frame) for name, view in frames]
    pools = {1: ThreadPoolExecutor(1), 2: ThreadPoolExecutor(2)}
    cont = {}
    for name, fn in rows:
        for k, pool in pools.items():
            cont[(name, k)] = (lambda fn=fn, pool=pool: fn(pool))
    cont[("render() as called: + View set-up, framebuffers", 2)] = lambda: render(scene, cam, W, H)
    if reference is not None:
        cont[(reference[0], 2)] = reference[1]
    try:
        times = rounds(cont, cfg.repeats)
    finally:
        for pool in pools.values():
            pool.shutdown()
    med = {key: float(np.median(ts)) * 1e3 for key, ts in times.items()}

    tab = Table("stages", f"where the time of a frame goes: the tile kernel on the {scene.triangle_count:,}-triangle "
                f"mesh at {W}x{H} ({robust.hits() / n:.0%} hit), medians of {cfg.repeats} rounds",
                ["stage", "ms 1 thread", "ms 2 threads", "2-thread speed-up", "x rays only (2 threads)",
                 "Mrays/s 2 threads"])
    first = (rows[0][0], 2)
    for name, _ in rows:
        b = med[(name, 2)]
        tab.add(name, med[(name, 1)], b, ratio(times, (name, 2), (name, 1)), ratio(times, first, (name, 2)),
                n / b / 1e3)
    name = "render() as called: + View set-up, framebuffers"
    tab.add(name, None, med[(name, 2)], None, ratio(times, first, (name, 2)), n / med[(name, 2)] / 1e3)
    if reference is not None:
        ref = (reference[0], 2)
        tab.add(reference[0] + ", rays only, its own threads", None, med[ref], None, ratio(times, first, ref),
                n / med[ref] / 1e3)
    if plain is None:
        tab.add("rays only without the robust flag: not measured (the binding cannot clear the flag)",
                None, None, None, None, None)

    def step(a: str, b: str, k: int) -> float:
        return med[(b, k)] - med[(a, k)]

    names = [r[0] for r in rows]
    rays_only, ids_row, head, off, on = names[0], names[-4], names[-3], names[-2], names[-1]
    if plain is not None:
        tab.notes.append("robust mode costs " + ", ".join(
            f"{100 * (med[(rays_only, k)] / med[(names[1], k)] - 1):+.0f} % ({step(names[1], rays_only, k):+.1f} ms) "
            f"on {k} thread{'s' if k > 1 else ''}" for k in pools) + " of the rays-only frame")
    for k in pools:
        tab.notes.append(
            f"{k} thread{'s' if k > 1 else ''}: the kernel's work around Embree {step(rays_only, ids_row, k):+.1f} ms, "
            f"shading (headlight) {step(ids_row, head, k):+.1f} ms, one point light's shading against the "
            f"headlight's {step(head, off, k):+.1f} ms, its shadow rays {step(off, on, k):+.1f} ms")
    shadow = shadow_ray_count(lit, cam, W, H)
    sh_ms = step(off, on, 2)
    tab.notes.append(f"shadow rays: about {shadow:,} a frame ({shadow / n:.0%} of the pixels), "
                     f"{shadow / sh_ms / 1e3 if sh_ms > 0 else float('nan'):.1f} Mrays/s on 2 threads over what "
                     f"they add; the lit frame traces {(n + shadow) / med[(on, 2)] / 1e3:.1f} M primary + shadow "
                     f"rays/s")
    if reference is not None:
        ref = (reference[0], 2)
        line = (f"rays only against {reference[0]} on the same rays: the robust scene's trivial loop on 2 threads "
                f"reaches {ratio(times, first, ref):.2f} x its rate")
        if plain is not None:
            line += f", without the robust flag {ratio(times, (names[1], 2), ref):.2f} x"
        tab.notes.append(line + " (the ceiling of a finished image against it)")
    xh, xs = ratio(times, first, (head, 2)), ratio(times, first, (on, 2))
    tab.notes.append(f"bound: on 2 threads the finished headlight frame takes {xh:.2f} x the rays-only frame, the "
                     f"lit one with shadows {xs:.2f} x: the share of each frame that is Embree's own primary-ray work "
                     f"is at most {1 / xh:.0%} and {1 / xs:.0%}")
    if plain_scene is not None:
        plain_scene.release()
    return tab
