"""Progressive rendering: a picture within a frame of a camera change, the exact image
shortly after.

``ProgressiveRenderer`` traces an image in passes, coarse to fine, on its own worker
threads (one per core) and writes every finished task into one numpy framebuffer:

* **Exact passes.** The first pass traces the pixels (s·m, s·n), one in every s×s
  block (s = 8; more for very large images, or where the last first pass was too
  slow to show within a frame); each later pass halves s and traces
  only the pixels of the finer lattice that no earlier pass traced. A pixel not yet
  traced shows the nearest lattice sample of the tile that wrote it (a tile does not
  wait for its neighbours' samples). After the 1×1 pass every pixel has been traced
  exactly once, by the code ``raycaster.render`` uses (the compiled mesh kernel for a
  scene of meshes only, else ``View.trace``), so the image is ``render(...).rgb`` bit
  for bit.
* **Anti-aliasing passes** (``aa=True``, modes shaded, flat, normals) add four
  jittered samples per pass (one in each quarter of the pixel) to the pixels whose
  colour or primitive id differs from a 4-neighbour's, and show the mean of their
  clamped linear colours. ids and depth values are labels and distances, not
  colours: those modes stop at the exact image.
* **Empty space.** A 64×64 tile that the projection of the scene's bounding box
  does not touch (with a two-pixel margin) is filled with the miss values without a
  ray. An unbounded shape (a plane) makes every tile non-empty.
* **Order and size of work.** Each pass cuts the image into tiles of 4,096 to
  6,144 rays (measured: smaller tasks do not scale on two threads; larger
  ones make a restart wait longer for the work in flight), handed out nearest the
  image centre first. A task traces its pass's new pixels as strided lattices (the
  first pass's every s-th pixel; later the odd lattice rows, then the even rows' odd
  columns), which the mesh kernel takes as they are, in packets of 4×2 lattice
  points; one compiled copy writes the samples and the nearest-sample fill into the
  framebuffers. Passes follow one another: a pass starts when the last task of the
  previous one is written (the next one is planned while this one is traced).
* **Generations.** ``restart`` bumps a generation: every write to the framebuffer
  and every dirty rectangle is checked against it under one lock, so work of an
  older generation never reaches ``image`` or ``poll()``. Idle workers block on a
  queue and use no CPU.

Coordinates: x is the column from the left, y the row from the top; rectangles are
(x, y, w, h) in pixels.
"""
from __future__ import annotations

import inspect
import math
import queue
import threading
import time
import weakref
from dataclasses import dataclass

import numpy as np

from . import compiling
from .camera import Camera
from .kernels.jit import jit
from .kernels.records import Lattices, lattices
from .render import View, depth_range, worker_count
from .scene import Scene
from .shading import check_mode, depth_grey, srgb_encode, to_u8

#: side of the tiles that empty-space skipping works on, in pixels; every pass's tile
#: side and every block side divides or is a multiple of it
TILE = 64
#: pixels of margin around the projected scene bounds (rounding of the projection)
MARGIN = 2.0
#: the least rays a task should carry for two threads to scale
MIN_RAYS = 4096
#: the first pass's block side grows past 8 (to 64 at most) until that pass traces at
#: most this many rays, and until one worker, at the rate it traced the last first
#: pass, would trace them in FIRST_PASS_SECONDS
COARSE_RAYS = 65536
FIRST_PASS_SECONDS = 0.015
#: anti-aliasing: passes, samples per pixel per pass, and the 8-bit contrast between
#: 4-neighbours that makes a pixel an edge (a different primitive id always does)
AA_PASSES = 4
AA_SAMPLES = 4
AA_CONTRAST = 24
AA_MODES = ("shaded", "flat", "normals")
#: the View keyword options a renderer passes through (all of View's keyword-only
#: parameters, so a new View option needs no change here)
VIEW_OPTIONS = tuple(name for name, p in inspect.signature(View.__init__).parameters.items()
                     if p.kind is inspect.Parameter.KEYWORD_ONLY)

# The four sub-pixel strata of an anti-aliasing pass: quarter (qx, qy) of the pixel.
_QX = np.array([0.0, 1.0, 0.0, 1.0])
_QY = np.array([0.0, 0.0, 1.0, 1.0])


@dataclass(frozen=True)
class ProgressStats:
    """Progress of the current generation.

    ``pass_index`` is the pass in progress (0-based; the last one when done) of
    ``passes``; ``step`` its block side in pixels (0 in an anti-aliasing pass);
    ``fraction`` the share of the pixels that need a ray (those outside the empty
    tiles) whose exact sample is in ``image``: 0 until rays are traced, 1 when the
    exact passes are done; ``rays`` the primary samples traced (shadow rays not
    counted) and ``rays_per_second`` their rate over the generation's tracing time so
    far; ``first_frame_seconds`` the tracing time from the (re)start until every pixel
    showed a sample of this generation (the end of the first pass),
    ``finished_seconds`` until ``done``; None until then. Tracing time is wall time
    less ``compile_seconds``, the seconds this process spent compiling kernels since
    the (re)start (0 when every kernel came from the cache: ``raycaster.compiling``).
    """

    generation: int
    pass_index: int
    passes: int
    step: int
    fraction: float
    rays: int
    rays_per_second: float
    first_frame_seconds: float | None
    finished_seconds: float | None
    done: bool
    compile_seconds: float = 0.0


class _Buffers:
    """The framebuffer and per-pixel buffers of one image size, kept across restarts
    at that size. ``miss[r, c]`` says that tile (r, c) holds the miss values in all
    four buffers (with ``miss_rgb`` in ``rgb``), so a restart need not fill it again."""

    def __init__(self, width: int, height: int):
        self.rgb = np.zeros((height, width, 3), np.uint8)
        self.t = np.full((height, width), np.inf)
        self.ids = np.full((height, width), -1, np.int32)
        self.normals = np.zeros((height, width, 3), np.float32)
        self.miss = np.zeros((-(-height // TILE), -(-width // TILE)), bool)
        self.miss_rgb: tuple | None = None


class _Generation:
    """Everything one (re)start owns: the view, the buffers, the pass plan, progress."""

    def __init__(self, number: int, view: View, aa: bool, buffers: _Buffers, coarse_rate: float):
        self.number = number
        self.view = view
        W, H = view.width, view.height
        self.buffers = buffers
        self.rgb, self.t, self.ids, self.normals = buffers.rgb, buffers.t, buffers.ids, buffers.normals
        s = 8
        budget = min(COARSE_RAYS, coarse_rate * FIRST_PASS_SECONDS)
        while s < TILE and W * H > budget * s * s:
            s *= 2
        self.steps = [s >> k for k in range(s.bit_length())]  # s, s/2, ..., 1
        self.aa_passes = AA_PASSES if aa and view.mode in AA_MODES else 0
        self.passes = len(self.steps) + self.aa_passes
        self.pass_index = 0
        self.pending = 0
        self.rays = 0
        self.resolved = 0
        self.coarse_busy = 0.0  # seconds the first pass's tasks spent tracing
        self.depth_lo, self.depth_hi = math.inf, -math.inf
        self.t0 = time.perf_counter()
        self.c0 = compiling.seconds()  # compile seconds of the process at the start
        self.c_first = self.c_done = 0.0  # compile seconds of this generation by t_first, t_done
        self.t_first: float | None = None
        self.t_done: float | None = None
        self.finished = False
        self.error: BaseException | None = None
        self.empty = _empty_tiles(view)                    # (ceil(H/64), ceil(W/64)) bool
        self.empty_pixels = _tile_pixels(self.empty, W, H)  # pixels of the empty tiles
        self.aa_pix = self.aa_tile = self.aa_sum = None     # set after the exact passes
        self.plans: dict = {}                              # pass -> its tasks (ProgressiveRenderer._planned)
        self.plan_lock = threading.Lock()

    def step(self) -> int:
        p = self.pass_index
        return self.steps[p] if p < len(self.steps) else 0


@dataclass
class _Task:
    gen: _Generation
    pass_index: int
    rect: tuple[int, int, int, int] | None = None   # exact pass: the tile
    lats: Lattices | None = None                    # exact pass: its lattices (``_lattices``)
    chunk: slice | None = None                      # anti-aliasing pass: edge pixels


def _regions(empty: np.ndarray, rect, width: int, height: int) -> list[tuple[int, int, int, int]]:
    """The (x0, y0, x1, y1) rectangles that cover the non-empty 64×64 tiles of ``rect``
    (a rectangle of whole tiles, cut by the image's edge): the whole rectangle, or per
    row of tiles its runs of non-empty tiles (rows with the same runs merged)."""
    x, y, w, h = rect
    tx0, ty0 = x // TILE, y // TILE
    full = ~empty[ty0:-(-(y + h) // TILE), tx0:-(-(x + w) // TILE)]
    if full.all():
        return [(x, y, x + w, y + h)]
    out: list[list[int]] = []
    last = None
    for r, row in enumerate(full):
        edges = np.flatnonzero(np.diff(np.r_[0, row.astype(np.int8), 0]))
        runs = tuple(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))
        ya, yb = (ty0 + r) * TILE, min((ty0 + r + 1) * TILE, height)
        if runs and runs == last:
            for box in out[-len(runs):]:
                box[3] = yb
        else:
            out.extend([(tx0 + a) * TILE, ya, min((tx0 + b) * TILE, width), yb] for a, b in runs)
        last = runs
    return [tuple(box) for box in out]


def _lattices(regions, step: int, first: bool) -> Lattices:
    """The ``Lattices`` (one record from here to the kernel) of the pixels (x0 + i·dx,
    y0 + j·dy), i < nx, j < ny, that a pass of block side ``step`` traces in each region
    [rx0, rx1) × [ry0, ry1) (corners on the 2·step lattice): its lattice (step·m,
    step·n) in the first pass, else the points of that lattice not on the coarser one:
    the odd rows (every column), then the even rows' odd columns. The samples come one
    lattice after another, each row-major."""
    rows = []
    s = step
    for x0, y0, x1, y1 in regions:
        if first:
            parts = [(x0, y0, s, s)]
        else:
            parts = [(x0, y0 + s, s, 2 * s), (x0 + s, y0, 2 * s, 2 * s)]
        for ox, oy, dx, dy in parts:
            nx, ny = len(range(ox, x1, dx)), len(range(oy, y1, dy))
            if nx and ny:
                rows.append((ox, oy, dx, dy, nx, ny, x0, y0, x1, y1))
    rows = np.array(rows, np.int64).reshape(-1, 10)
    return lattices(rows[:, :6], regions=rows[:, 6:])


@jit
def _scatter(lats, step, src_t, src_ids, src_n, src_rgb, t, ids, normals, rgb):  # pragma: no cover - compiled
    """Write the samples of the lattices ``lats`` (``_lattices``: ``Lattices``, the
    samples one lattice after another, each row-major) into the framebuffers. With ``step`` > 1 the
    colour of a sample fills the pixels of its region whose nearest lattice (step·m,
    step·n) point it is (a tie goes to the later point; the last point of a row or
    column also takes the pixels up to the region's edge)."""
    half = step // 2
    k = 0
    for r in range(lats.shape[0]):
        lat = lats[r]
        x0, y0, dx, dy, nx, ny = lat.x0, lat.y0, lat.dx, lat.dy, lat.nx, lat.ny
        rx0, ry0, rx1, ry1 = lat.rx0, lat.ry0, lat.rx1, lat.ry1
        for j in range(ny):
            py = y0 + j * dy
            ya = max(py - half, ry0)
            yb = ry1 if py + step >= ry1 else py + step - half
            for i in range(nx):
                px = x0 + i * dx
                t[py, px] = src_t[k]
                ids[py, px] = src_ids[k]
                for c in range(3):
                    normals[py, px, c] = src_n[k, c]
                if step == 1:
                    for c in range(3):
                        rgb[py, px, c] = src_rgb[k, c]
                else:
                    xa = max(px - half, rx0)
                    xb = rx1 if px + step >= rx1 else px + step - half
                    c0, c1, c2 = src_rgb[k, 0], src_rgb[k, 1], src_rgb[k, 2]
                    for yy in range(ya, yb):
                        for xx in range(xa, xb):
                            rgb[yy, xx, 0] = c0
                            rgb[yy, xx, 1] = c1
                            rgb[yy, xx, 2] = c2
                k += 1


def _empty_tiles(view: View) -> np.ndarray:
    """(ceil(H/64), ceil(W/64)) bool: True for tiles that no primary ray can hit
    anything in, by the projection of the scene's bounding box (conservative: an
    unbounded shape, or a box that reaches the eye's plane, makes every tile
    non-empty; a box wholly behind it every tile empty)."""
    W, H = view.width, view.height
    nty, ntx = -(-H // TILE), -(-W // TILE)
    scene = view.scene
    if scene.bounded_shape_count < len(scene.shapes):  # an unbounded shape (counted: no shape objects made)
        return np.zeros((nty, ntx), bool)
    lo, hi = scene.bounds_lo, scene.bounds_hi
    corners = np.array([[(hi if (c >> k) & 1 else lo)[k] for k in range(3)] for c in range(8)])
    # A box in front of the eye projects inside the hull of its projected corners.
    x, y, z = view.camera.project(corners, W, H)
    if not np.any(z > 0):
        return np.ones((nty, ntx), bool)
    if np.any(z <= 0):
        return np.zeros((nty, ntx), bool)
    x0, x1 = x.min() - MARGIN, x.max() + MARGIN
    y0, y1 = y.min() - MARGIN, y.max() + MARGIN
    # A tile covers image positions [c·64, c·64 + 64) × [r·64, r·64 + 64).
    edges_x = np.arange(ntx) * TILE
    edges_y = np.arange(nty) * TILE
    meet_x = (edges_x + TILE >= x0) & (edges_x <= x1)
    meet_y = (edges_y + TILE >= y0) & (edges_y <= y1)
    return ~(meet_y[:, None] & meet_x[None, :])


def _tile_pixels(tiles: np.ndarray, width: int, height: int) -> int:
    """The number of pixels of a width×height image in the 64×64 tiles marked in ``tiles``."""
    tw = np.minimum(TILE, width - np.arange(tiles.shape[1]) * TILE)
    th = np.minimum(TILE, height - np.arange(tiles.shape[0]) * TILE)
    return int((th[:, None] * tw[None, :])[tiles].sum())


def _spread(grid: np.ndarray, height: int, width: int, step: int) -> np.ndarray:
    """A height×width image from the samples ``grid`` on the lattice of pixels
    (step·m, step·n): every pixel takes its nearest lattice sample (a tie goes to the
    later one), so sample k along an axis covers the pixels [k·step − step/2,
    k·step + step/2) that lie in the image."""
    def counts(n: int) -> np.ndarray:
        return np.bincount(np.minimum((np.arange(n) + step // 2) // step, (n - 1) // step))

    return grid.repeat(counts(height), axis=0).repeat(counts(width), axis=1)


def _centre_order(rects, width: int, height: int):
    """Rectangles sorted by the distance of their centre from the image centre."""
    return sorted(rects, key=lambda r: (r[0] + 0.5 * r[2] - 0.5 * width) ** 2
                  + (r[1] + 0.5 * r[3] - 0.5 * height) ** 2)


class ProgressiveRenderer:
    """Renders ``scene`` seen by ``camera`` at width×height progressively, in the
    background from construction on (see the module docstring for the passes).

    Parameters
    ----------
    scene, camera, width, height, mode, shadows, smooth : as for ``raycaster.render``.
    aa : after the exact image, anti-aliasing passes on edge pixels (shaded, flat and
        normals modes); the image is then no longer ``render(...).rgb`` at edges.
    **view_options : further keyword options of ``raycaster.render.View``, passed
        through unchanged.

    ``image`` is the (H, W, 3) uint8 framebuffer (row 0 at the top); ``t`` (float64,
    inf at a miss), ``ids`` (int32, −1 at a miss) and ``normals`` (float32,
    viewer-facing, 0 at a miss) are the per-pixel buffers of the traced samples: a
    pixel not yet traced in this generation holds an older value; when ``done`` all
    four equal ``render(...)``'s (``image`` only without ``aa``). Call ``close()``
    (or use ``with``) to stop the worker threads.
    """

    def __init__(self, scene: Scene, camera: Camera, width: int, height: int, mode: str = "shaded", *,
                 shadows: bool = True, smooth: bool = True, aa: bool = False, **view_options):
        compiling.watch()  # the stats leave compile time out
        self._scene = scene
        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self._restart_lock = threading.Lock()
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._settings: dict = {}
        self._g: _Generation | None = None
        self._dirty: list[tuple[int, int, int, int]] = []
        self._snap: ProgressStats | None = None
        self._coarse_rate = math.inf  # rays/s of one worker in the last first pass
        self._closed = False
        self._threads: list[threading.Thread] = []
        self.restart(camera, width, height, mode=mode, shadows=shadows, smooth=smooth, aa=aa,
                     **view_options)
        ref = weakref.ref(self)
        for k in range(worker_count()):
            th = threading.Thread(target=_worker, args=(ref, self._queue), name=f"progressive-{k}", daemon=True)
            th.start()
            self._threads.append(th)
        # A renderer nobody holds any more (never closed) is collected: then its workers stop.
        self._finalizer = weakref.finalize(self, _stop_workers, self._queue, len(self._threads))

    # ------------------------------------------------------------------ public
    @property
    def image(self) -> np.ndarray:
        """The (H, W, 3) uint8 framebuffer, row 0 at the top."""
        return self._g.rgb

    @property
    def t(self) -> np.ndarray:
        return self._g.t

    @property
    def ids(self) -> np.ndarray:
        return self._g.ids

    @property
    def normals(self) -> np.ndarray:
        return self._g.normals

    @property
    def camera(self) -> Camera:
        return self._g.view.camera

    @property
    def width(self) -> int:
        return self._g.view.width

    @property
    def height(self) -> int:
        return self._g.view.height

    @property
    def mode(self) -> str:
        return self._g.view.mode

    @property
    def done(self) -> bool:
        """True once the current generation's last pass is written."""
        return self._g.finished

    @property
    def stats(self) -> ProgressStats:
        """A snapshot of the progress (never waits for a worker)."""
        return self._snap

    def poll(self) -> list[tuple[int, int, int, int]]:
        """The (x, y, w, h) rectangles of ``image`` written since the last call; never
        blocks. Raises the error of a failed task."""
        with self._lock:
            out, self._dirty = self._dirty, []
            err = self._g.error
        if err is not None:
            raise RuntimeError(f"progressive render failed: {err}") from err
        return out

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the current generation is done (or ``timeout`` seconds pass, or
        the renderer is closed); return ``done``."""
        with self._cond:
            self._cond.wait_for(lambda: self._g.finished or self._g.error is not None or self._closed,
                                timeout)
            err = self._g.error
        if err is not None:
            raise RuntimeError(f"progressive render failed: {err}") from err
        return self.done

    def restart(self, camera: Camera | None = None, width: int | None = None, height: int | None = None,
                **options) -> None:
        """Start over at the coarse pass with what changed (the camera, the size,
        ``mode``, ``aa`` or any View option); everything else stays. Work of the older
        generation is dropped."""
        with self._restart_lock:
            if self._closed:
                raise RuntimeError("restart() on a closed ProgressiveRenderer")
            unknown = sorted(set(options) - {"mode", "aa", *VIEW_OPTIONS})
            if unknown:
                raise TypeError(f"unknown option(s) {', '.join(unknown)}: a ProgressiveRenderer takes "
                                f"mode, aa, {', '.join(VIEW_OPTIONS)}")
            old = self._g
            settings = dict(self._settings, **options)
            camera = old.view.camera if camera is None else camera
            width = old.view.width if width is None else width
            height = old.view.height if height is None else height
            mode = check_mode(settings["mode"])
            view = View(self._scene, camera, width, height, mode,
                        **{k: v for k, v in settings.items() if k in VIEW_OPTIONS})
            W, H = view.width, view.height
            if old is not None and (old.view.width, old.view.height) == (W, H):
                buffers = old.buffers  # old work is dropped by the generation check
            else:
                buffers = _Buffers(W, H)
            g = _Generation(0 if old is None else old.number + 1, view, bool(settings["aa"]), buffers,
                            self._coarse_rate)
            with self._lock:
                self._g = g
                self._settings = settings
                self._dirty = []
                while True:  # queued tasks of older generations
                    try:
                        self._queue.get_nowait()
                    except queue.Empty:
                        break
                self._publish(g)
            try:
                self._fill_empty(g)
                self._advance(g, None)
            except Exception as exc:  # g has no task left to finish it: make wait() say so
                self._fail(g, exc)
                raise

    def close(self) -> None:
        """Stop the workers (work in flight is dropped) and wait for them to end."""
        with self._restart_lock:
            with self._lock:
                if self._closed:
                    return
                self._closed = True
                self._cond.notify_all()
            self._finalizer.detach()
            _stop_workers(self._queue, len(self._threads))
            for th in self._threads:
                th.join()

    def __enter__(self) -> ProgressiveRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ----------------------------------------------------------------- workers
    def _current(self, g: _Generation) -> bool:
        """Whether g's work may still be written (call with the lock held)."""
        return g is self._g and not self._closed

    def _work(self, task: _Task) -> None:
        """Do one task of the queue (on a worker thread)."""
        g = task.gen
        if g is not self._g or self._closed:
            return
        try:
            if task.rect is not None:
                last = self._exact_task(task)
            else:
                last = self._aa_task(task)
            if last:
                self._advance(g, task.pass_index)
        except Exception as exc:
            self._fail(g, exc)

    def _fail(self, g: _Generation, exc: Exception) -> None:
        """Record the error that stopped generation g: poll() and wait() raise it."""
        with self._lock:
            if self._current(g):
                g.error = exc
                self._cond.notify_all()

    def _publish(self, g: _Generation) -> None:
        """Replace the stats snapshot (lock held): readers take it without the lock."""
        if g.t_done is not None:
            now, compiled = g.t_done, g.c_done
        else:
            now, compiled = time.perf_counter(), compiling.seconds() - g.c0
        tracing = max(now - g.t0 - compiled, 0.0)
        need = g.view.width * g.view.height - g.empty_pixels
        self._snap = ProgressStats(
            generation=g.number, pass_index=min(g.pass_index, g.passes - 1), passes=g.passes,
            step=g.step(), fraction=(g.resolved - g.empty_pixels) / need if need else 1.0, rays=g.rays,
            rays_per_second=g.rays / tracing if tracing > 0 else 0.0,
            first_frame_seconds=None if g.t_first is None else max(g.t_first - g.t0 - g.c_first, 0.0),
            finished_seconds=None if g.t_done is None else max(g.t_done - g.t0 - g.c_done, 0.0), done=g.finished,
            compile_seconds=compiled)

    def _fill_empty(self, g: _Generation) -> None:
        """Write the miss values into the empty tiles that do not hold them yet (before
        any task of g exists, so only older work, which is dropped, could touch the
        buffers), one rectangle per run of such tiles in a row of tiles."""
        W, H = g.view.width, g.view.height
        buf = g.buffers
        miss = g.view.miss_rgb()
        todo = g.empty & ~buf.miss if buf.miss_rgb == tuple(miss) else g.empty
        for ty in np.flatnonzero(todo.any(axis=1)):
            runs = np.diff(np.r_[0, todo[ty].astype(np.int8), 0])
            for a, b in zip(np.flatnonzero(runs == 1), np.flatnonzero(runs == -1), strict=True):
                rows = slice(ty * TILE, min((ty + 1) * TILE, H))
                cols = slice(a * TILE, min(b * TILE, W))
                g.rgb[rows, cols] = miss
                g.t[rows, cols] = np.inf
                g.ids[rows, cols] = -1
                g.normals[rows, cols] = 0.0
        # Tiles that are not empty now will be traced: they are not known misses.
        buf.miss = g.empty.copy()
        buf.miss_rgb = tuple(miss)
        with self._lock:
            g.resolved += g.empty_pixels

    def _advance(self, g: _Generation, finished: int | None) -> None:
        """After pass ``finished`` (None at the start): its closing work, then queue the
        next pass that has work, or mark g done."""
        p = -1 if finished is None else finished
        while True:
            if p >= 0:
                self._end_pass(g, p)
            p += 1
            if p == g.passes:
                with self._lock:
                    if self._current(g):
                        g.t_done = time.perf_counter()
                        g.c_done = compiling.seconds() - g.c0
                        g.finished = True
                        self._publish(g)
                        self._cond.notify_all()
                return
            tasks, empty_rects = self._planned(g, p)
            with self._lock:
                if not self._current(g):
                    return
                g.pass_index = p
                g.pending = len(tasks)
                self._dirty.extend(empty_rects)
                for task in tasks:
                    self._queue.put(task)
                self._publish(g)
            if tasks:
                if finished is not None and p + 1 < len(g.steps):
                    # Plan the next exact pass now, while the other workers trace this
                    # one, rather than between the passes while they wait.
                    self._planned(g, p + 1)
                return

    def _planned(self, g: _Generation, p: int):
        """``_plan(g, p)``, made once: by whichever thread asks first (another that asks
        meanwhile waits for it)."""
        with g.plan_lock:
            plan = g.plans.get(p)
            if plan is None:
                plan = g.plans[p] = self._plan(g, p)
            return plan

    def _plan(self, g: _Generation, p: int):
        """The tasks of pass p, nearest the centre first, and (first pass only) the
        rectangles of the tiles that need no ray."""
        W, H = g.view.width, g.view.height
        if p >= len(g.steps):
            if p == len(g.steps):
                self._find_edges(g)
            n = len(g.aa_pix)
            chunk = MIN_RAYS // AA_SAMPLES
            return [_Task(g, p, chunk=slice(a, min(a + chunk, n))) for a in range(0, n, chunk)], []
        h = g.steps[p]
        # A whole tile holds 4,096 new samples in the first pass, 6,144 in later ones
        # (3/4 of its lattice): enough for two threads, little for a restart to wait for.
        sy = TILE * h
        sx = sy if p == 0 else 2 * sy
        tasks, empty_rects = [], []
        for y in range(0, H, sy):
            for x in range(0, W, sx):
                rect = (x, y, min(sx, W - x), min(sy, H - y))
                if g.empty[y // TILE:-(-(y + rect[3]) // TILE), x // TILE:-(-(x + rect[2]) // TILE)].all():
                    if p == 0:
                        empty_rects.append(rect)
                else:
                    tasks.append(rect)
        out = []
        for r in _centre_order(tasks, W, H):
            lats = _lattices(_regions(g.empty, r, W, H), h, p == 0)
            if len(lats):
                out.append(_Task(g, p, rect=r, lats=lats))
        return out, empty_rects

    def _exact_task(self, task: _Task) -> bool:
        """Trace one tile of an exact pass and write it; True if it closed the pass."""
        g = task.gen
        step = g.steps[task.pass_index]
        t0 = time.perf_counter()
        s = g.view.tracer.trace_lattices(task.lats)
        busy = time.perf_counter() - t0
        n = len(s.t)
        with self._lock:
            if not self._current(g):
                return False
            if task.pass_index == 0:
                g.coarse_busy += busy
            if s.rgb is None:  # depth: grey by the nearest and farthest hit so far
                hit = np.isfinite(s.t)
                if hit.any():
                    g.depth_lo = min(g.depth_lo, float(s.t[hit].min()))
                    g.depth_hi = max(g.depth_hi, float(s.t[hit].max()))
                colours = np.repeat(depth_grey(s.t, g.depth_lo, g.depth_hi)[:, None], 3, axis=1)
            else:
                colours = s.rgb
            _scatter(task.lats, step, s.t, s.ids, s.normals, colours, g.t, g.ids, g.normals, g.rgb)
            self._dirty.append(task.rect)
            g.rays += n
            g.resolved += n
            g.pending -= 1
            self._publish(g)
            return g.pending == 0

    def _end_pass(self, g: _Generation, p: int) -> None:
        """Closing work of pass p: the first-frame time; in depth mode the re-mapping of
        the whole image by the nearest and farthest hit of the samples so far."""
        if p < len(g.steps) and g.view.mode == "depth":
            step = g.steps[p]
            lattice = g.t[::step, ::step]
            lo, hi = depth_range(lattice)
            grey = depth_grey(lattice, lo, hi)
            if step > 1:
                grey = _spread(grey, g.view.height, g.view.width, step)
        else:
            grey = None
        with self._lock:
            if not self._current(g):
                return
            if grey is not None:
                g.rgb[:] = grey[..., None]
                self._dirty = [(0, 0, g.view.width, g.view.height)]
            if p == 0:
                g.t_first = time.perf_counter()
                g.c_first = compiling.seconds() - g.c0
                if g.rays and g.coarse_busy > 0:
                    self._coarse_rate = g.rays / g.coarse_busy
            self._publish(g)

    # ----------------------------------------------------------- anti-aliasing
    def _find_edges(self, g: _Generation) -> None:
        """The pixels to anti-alias: colour or id different from a 4-neighbour's, not
        in an empty tile; ordered by their 128×128 tile's distance from the centre."""
        W, H = g.view.width, g.view.height
        rgb = g.rgb.astype(np.int16)
        edge = np.zeros((H, W), bool)
        dx = (g.ids[:, 1:] != g.ids[:, :-1]) | (np.abs(rgb[:, 1:] - rgb[:, :-1]).max(axis=2) > AA_CONTRAST)
        dy = (g.ids[1:] != g.ids[:-1]) | (np.abs(rgb[1:] - rgb[:-1]).max(axis=2) > AA_CONTRAST)
        edge[:, 1:] |= dx
        edge[:, :-1] |= dx
        edge[1:] |= dy
        edge[:-1] |= dy
        edge &= ~np.repeat(np.repeat(g.empty, TILE, axis=0), TILE, axis=1)[:H, :W]
        pix = np.flatnonzero(edge)
        iy, ix = np.divmod(pix, W)
        a = 2 * TILE
        tx, ty = ix // a, iy // a
        cx = tx * a + 0.5 * np.minimum(a, W - tx * a)
        cy = ty * a + 0.5 * np.minimum(a, H - ty * a)
        tile = ty * (-(-W // a)) + tx
        order = np.lexsort((pix, tile, (cx - 0.5 * W) ** 2 + (cy - 0.5 * H) ** 2))
        g.aa_pix = pix[order]
        g.aa_tile = tile[order]
        g.aa_sum = np.zeros((len(pix), 3))

    def _aa_task(self, task: _Task) -> bool:
        """Add AA_SAMPLES jittered samples to a chunk of edge pixels; True if it closed
        the pass."""
        g = task.gen
        k = task.pass_index - len(g.steps)
        sl = task.chunk
        pix = g.aa_pix[sl]
        n = len(pix)
        iy, ix = np.divmod(pix, g.view.width)
        u = np.random.default_rng((k, sl.start)).random((n, AA_SAMPLES, 2))
        x = ix[:, None] + 0.5 * (_QX + u[..., 0])
        y = iy[:, None] + 0.5 * (_QY + u[..., 1])
        s = g.view.trace(x.ravel(), y.ravel())
        # Chunks are disjoint: only this task touches these rows of the sums.
        g.aa_sum[sl] += np.clip(s.value.astype(np.float64), 0.0, 1.0).reshape(n, AA_SAMPLES, 3).sum(axis=1)
        mean = g.aa_sum[sl] / ((k + 1) * AA_SAMPLES)
        colours = to_u8(srgb_encode(mean)) if g.view.mode == "shaded" else to_u8(mean)
        tile = g.aa_tile[sl]
        starts = np.flatnonzero(np.r_[True, tile[1:] != tile[:-1]])
        rx0 = np.minimum.reduceat(ix, starts)
        ry0 = np.minimum.reduceat(iy, starts)
        rx1 = np.maximum.reduceat(ix, starts)
        ry1 = np.maximum.reduceat(iy, starts)
        rects = [(int(a), int(b), int(c - a + 1), int(d - b + 1))
                 for a, b, c, d in zip(rx0, ry0, rx1, ry1, strict=True)]
        with self._lock:
            if not self._current(g):
                return False
            g.rgb[iy, ix] = colours
            self._dirty.extend(rects)
            g.rays += n * AA_SAMPLES
            g.pending -= 1
            self._publish(g)
            return g.pending == 0


def _worker(ref: weakref.ref, tasks: queue.SimpleQueue) -> None:
    """A worker thread: it holds its renderer only while doing a task, so that a
    renderer that nobody references is collected (and its finalizer stops the workers)."""
    while True:
        task = tasks.get()
        if task is None:
            return
        renderer = ref()
        if renderer is None:
            return
        renderer._work(task)
        del renderer, task


def _stop_workers(tasks: queue.SimpleQueue, count: int) -> None:
    for _ in range(count):
        tasks.put(None)
