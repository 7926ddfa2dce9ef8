"""The ray-casting pipeline: rays for a set of image positions -> nearest hits ->
colours, and the one-shot ``render`` over tiles on a thread pool.

``View`` holds everything that depends on the scene, the camera, the image size and
the options but not on the pixels (the eye in centred coordinates, the lights resolved
for this camera); ``View.trace`` does one batch of samples. The progressive renderer
uses the same ``View.trace``, so its finished image is the one-shot image bit for bit.

Every scene is traced by one compiled kernel per tile (``raycaster.kernels.tile``: rays,
the analytic shapes through their acceleration structure and the meshes through Embree
in packets, the surface, every mode and light, shadow rays): ``View.tracer``.
"""
from __future__ import annotations

import functools
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .accel import check_kind as check_accel
from .camera import Camera
from .limits import image_size
from .samples import Samples
from .scene import Scene
from .shading import check_mode, depth_grey, srgb_encode, to_u8

#: tiles of the one-shot render: >= 64×64 so that two threads scale (performance notes)
TILE = 128

_POOL: ThreadPoolExecutor | None = None


def worker_count() -> int:
    return max(1, os.cpu_count() or 1)


def pool() -> ThreadPoolExecutor:
    """The process-wide pool for one-shot renders, sized to the cores."""
    global _POOL
    if _POOL is None:
        _POOL = ThreadPoolExecutor(max_workers=worker_count(), thread_name_prefix="raycast")
    return _POOL


class ResolvedLight(NamedTuple):
    """A light as a view sees it, in the scene's centred coordinates: ``kind``
    ('directional', 'point' or 'spot'; an area light shades as a point light at its
    centre), ``color``, ``position`` (None for a directional light), ``direction`` (unit,
    the way the light travels; a headlight's is the camera's), ``attenuation`` (ca, la,
    qa), ``cos_cut`` (the cosine of a spot's cutoff, −1 otherwise), ``dropoff`` and
    ``casts`` (whether it casts shadow rays)."""

    kind: str
    color: np.ndarray
    position: np.ndarray | None
    direction: np.ndarray | None
    attenuation: tuple[float, float, float]
    cos_cut: float
    dropoff: float
    casts: bool


class View:
    """A scene seen by a camera at a W×H image size with the render options.

    Parameters
    ----------
    scene, camera, width, height : what is seen, from where, at what size.
    mode : display mode (``shaded``, ``flat``, ``normals``, ``depth``, ``ids``).
    shadows : cast shadow rays in ``shaded`` mode.
    smooth : interpolated vertex normals on meshes (else face normals).
    accel : the acceleration structure the compiled walk traces primary and shadow
        rays over the analytic shapes through (raycaster.accel.CHOICES; every choice
        gives the same image).
    """

    def __init__(self, scene: Scene, camera: Camera, width: int, height: int, mode: str = "shaded", *,
                 shadows: bool = True, smooth: bool = True, accel: str = "auto"):
        width, height = image_size(width, height)  # whole numbers within raycaster.limits, else Type/ValueError
        if not isinstance(camera, Camera):
            raise TypeError("camera must be a raycaster.Camera")
        self.scene = scene
        self.camera = camera
        self.width = width
        self.height = height
        self.mode = check_mode(mode)
        self.shadows = bool(shadows)
        self.smooth = bool(smooth)
        self.accel = check_accel(accel)
        self.eye = camera.eye - scene.centre  # float64, centred
        self.lights = self._resolve_lights()
        self.background_rgb = to_u8(srgb_encode(scene.background) if mode == "shaded" else scene.background)
        from .kernels.tile import TileView

        #: the compiled tracer of this view (``raycaster.kernels.tile.TileView``): every
        #: sample, lattice and whole image of the view goes through it
        self.tracer = TileView(self)

    # ------------------------------------------------------------- set-up
    @functools.cached_property
    def rects(self) -> np.ndarray:
        """(S, 4) [x0, x1, y0, y1] image-position rectangles that contain each shape's
        projection (conservative: from the projected corners of its bounding box, with
        a pixel of margin); the whole image for a shape that straddles the eye's plane
        or is unbounded, and an empty rectangle for a shape wholly behind the eye."""
        shapes = self.scene.shapes
        s = len(shapes)
        rects = np.empty((s, 4))
        full = np.array([-np.inf, np.inf, -np.inf, np.inf])
        if s == 0:
            return rects
        lo = np.array([sh.bounds()[0] for sh in shapes])
        hi = np.array([sh.bounds()[1] for sh in shapes])
        finite = np.all(np.isfinite(lo), axis=1) & np.all(np.isfinite(hi), axis=1)
        cam = self.camera
        corners = np.empty((s, 8, 3))
        for c in range(8):
            for k in range(3):
                corners[:, c, k] = np.where((c >> k) & 1, hi[:, k], lo[:, k])
        rel = np.where(finite[:, None, None], corners, 0.0) - self.eye
        z = rel @ cam.towards
        tx, ty = cam.tan_half_angles(self.width, self.height)
        # A box within a relative hair of the eye's plane counts as straddling it.
        zeps = 1e-9 * (np.max(np.abs(rel), axis=(1, 2)) + 1e-300)
        front = z > zeps[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            a = (rel @ cam.right) / (z * tx)
            b = (rel @ cam.up) / (z * ty)
        x = (a + 1.0) * 0.5 * self.width
        y = (1.0 - b) * 0.5 * self.height
        rects[:, 0] = x.min(axis=1) - 1.0
        rects[:, 1] = x.max(axis=1) + 1.0
        rects[:, 2] = y.min(axis=1) - 1.0
        rects[:, 3] = y.max(axis=1) + 1.0
        all_front = front.all(axis=1)
        none_front = ~front.any(axis=1) & finite
        straddle = ~all_front | ~finite
        rects[straddle] = full
        rects[none_front] = np.array([np.inf, -np.inf, np.inf, -np.inf])  # never hit by a primary ray
        return rects

    def _resolve_lights(self):
        out = []
        centre = self.scene.centre
        for light in self.scene.lights:
            ldir = self.camera.towards if light.follows_camera else light.direction
            pos = None if light.position is None else light.position - centre
            kind = "point" if light.kind == "area" else light.kind
            cos_cut = math.cos(min(light.cutoff, math.pi)) if kind == "spot" else -1.0
            out.append(ResolvedLight(kind, light.color, pos, ldir, light.attenuation, cos_cut, light.dropoff,
                                     light.casts_shadows and not light.follows_camera))
        return out

    # ------------------------------------------------------------- tracing
    def candidates(self, x: np.ndarray, y: np.ndarray, bbox=None):
        """The (shape index, sample rows or None) pairs that screen-space culling would
        test for samples at image positions x, y: only shapes whose screen rectangle
        meets the samples'. Tracing does not cull (the compiled walk finds the shapes
        per ray); the bench counts the work culling alone would skip."""
        r = self.rects
        if len(r) == 0:
            return []
        if bbox is None:
            bbox = (x.min(), x.max(), y.min(), y.max())
        x0, x1, y0, y1 = bbox
        meet = (r[:, 0] <= x1) & (r[:, 1] >= x0) & (r[:, 2] <= y1) & (r[:, 3] >= y0)
        out = []
        for k in np.nonzero(meet)[0]:
            rx0, rx1, ry0, ry1 = r[k]
            if rx0 <= x0 and rx1 >= x1 and ry0 <= y0 and ry1 >= y1:
                out.append((int(k), None))
            else:
                inside = (x >= rx0) & (x <= rx1) & (y >= ry0) & (y <= ry1)
                out.append((int(k), np.nonzero(inside)[0]))
        return out

    def trace(self, x: np.ndarray, y: np.ndarray, bbox=None) -> Samples:
        """Trace samples at image positions (x, y) in pixel units (pixel centres at
        i + 0.5, j + 0.5). ``bbox``, the samples' (x0, x1, y0, y1), is accepted from
        callers that know it and not needed: the walk finds the shapes per ray."""
        x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
        y = np.ascontiguousarray(y, dtype=np.float64).reshape(-1)
        return self.tracer.trace(x, y)

    def miss_rgb(self) -> np.ndarray:
        """The colour of a pixel that no ray hits in this mode."""
        return np.zeros(3, np.uint8) if self.mode == "depth" else self.background_rgb


@dataclass
class RenderResult:
    """A finished image and its per-pixel buffers (row 0 at the top).

    rgb (H, W, 3) uint8; t (H, W) float64 (inf at a miss); ids (H, W) int32 (−1 at a
    miss); normals (H, W, 3) float32 (viewer-facing unit normal, 0 at a miss);
    ``value`` the float colour before clamping (flat, normals, shaded; else None).
    """

    rgb: np.ndarray
    t: np.ndarray
    ids: np.ndarray
    normals: np.ndarray
    mode: str
    value: np.ndarray | None = None

    def array(self) -> np.ndarray:
        """The mode's ``.npy`` array (the scene format, display modes)."""
        if self.mode == "depth":
            return self.t
        if self.mode == "ids":
            return self.ids
        if self.mode == "normals":
            return self.normals
        return self.value


def tiles(width: int, height: int, size: int = TILE):
    """(x, y, w, h) tiles covering a W×H image, row-major."""
    return [(x, y, min(size, width - x), min(size, height - y))
            for y in range(0, height, size) for x in range(0, width, size)]


def depth_range(t: np.ndarray) -> tuple[float, float]:
    hit = np.isfinite(t)
    if not hit.any():
        return 0.0, 0.0
    return float(t[hit].min()), float(t[hit].max())


def render(scene: Scene, camera: Camera, width: int, height: int, mode: str = "shaded", *,
           shadows: bool = True, smooth: bool = True, accel: str = "auto") -> RenderResult:
    """Ray-cast a whole image (the scene format's conventions), tiles on a thread pool.
    ``accel`` picks the structure for shadow rays (raycaster.accel.CHOICES)."""
    view = View(scene, camera, width, height, mode, shadows=shadows, smooth=smooth, accel=accel)
    W, H = view.width, view.height
    rgb = np.empty((H, W, 3), np.uint8)
    t = np.empty((H, W), np.float64)
    ids = np.empty((H, W), np.int32)
    normals = np.empty((H, W, 3), np.float32)
    value = np.empty((H, W, 3), np.float32) if mode in ("flat", "normals", "shaded") else None

    view.tracer.render_into(pool(), t, ids, normals, value, None if mode == "depth" else rgb)
    if mode == "depth":
        lo, hi = depth_range(t)
        g = depth_grey(t, lo, hi)
        rgb[:] = g[..., None]
    return RenderResult(rgb, t, ids, normals, mode, value)
