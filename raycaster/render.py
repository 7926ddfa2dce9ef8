"""The ray-casting pipeline: rays for a set of image positions -> nearest hits ->
colours, and the one-shot ``render`` over tiles on a thread pool.

``View`` holds everything that depends on the scene, the camera, the image size and
the options but not on the pixels (the eye in centred coordinates, the lights resolved
for this camera) and ``View.tracer``, which traces it; ``View.trace`` does one batch of
samples. ``render()`` and the progressive renderer trace through the same tracer, so the
progressive renderer's finished image is the one-shot image bit for bit.

Every scene is traced by one compiled kernel per tile (``raycaster.kernels.tile``: rays,
the analytic shapes through their acceleration structure and the meshes through Embree
in packets, the surface, every mode and light, shadow rays), through ``View.tracer``
(``raycaster.tracer``).
"""
from __future__ import annotations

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

_POOL: ThreadPoolExecutor | None = None
_THREADS: int | None = None  # None: one per core


def worker_count() -> int:
    """Threads of the render pool and of each new progressive renderer."""
    return _THREADS or max(1, os.cpu_count() or 1)


def set_threads(n: int | None) -> None:
    """Render on ``n`` threads from now on (None: one per core), e.g. so that a
    machine's worker processes × their threads = its cores."""
    global _THREADS, _POOL
    _THREADS = None if n is None else max(1, int(n))
    if _POOL is not None:
        _POOL.shutdown(wait=False)
        _POOL = None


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
    appearance : draw the meshes' own appearance (their parts' materials, vertex and
        face colours, textures); False draws every part in its primitive's material.
    """

    def __init__(self, scene: Scene, camera: Camera, width: int, height: int, mode: str = "shaded", *,
                 shadows: bool = True, smooth: bool = True, accel: str = "auto", appearance: bool = True):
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
        self.appearance = bool(appearance)
        self.eye = camera.eye - scene.centre  # float64, centred
        self.lights = self._resolve_lights()
        self.background_rgb = to_u8(srgb_encode(scene.background) if mode == "shaded" else scene.background)
        from .tracer import Tracer

        #: the compiled tracer of this view (``raycaster.tracer.Tracer``): every sample,
        #: lattice and whole image of the view goes through it
        self.tracer = Tracer(self)

    # ------------------------------------------------------------- set-up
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
    def trace(self, x: np.ndarray, y: np.ndarray) -> Samples:
        """Trace samples at image positions (x, y) in pixel units (pixel centres at
        i + 0.5, j + 0.5), through the view's compiled tracer."""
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
    ``value`` the float colour before clamping (flat, normals, shaded; else None); in
    uv mode (u, v, 0), NaN at a miss or where the surface has no texture coordinates.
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
        if self.mode == "uv":
            return self.value[..., :2]
        return self.value


def depth_range(t: np.ndarray) -> tuple[float, float]:
    hit = np.isfinite(t)
    if not hit.any():
        return 0.0, 0.0
    return float(t[hit].min()), float(t[hit].max())


def render(scene: Scene, camera: Camera, width: int, height: int, mode: str = "shaded", *,
           shadows: bool = True, smooth: bool = True, accel: str = "auto", appearance: bool = True) -> RenderResult:
    """Ray-cast a whole image (the scene format's conventions), tiles on a thread pool.
    ``accel`` picks the structure the analytic shapes' primary and shadow rays go through
    (raycaster.accel.CHOICES; every choice gives the same image); ``appearance`` False
    draws every mesh part in its primitive's material."""
    view = View(scene, camera, width, height, mode, shadows=shadows, smooth=smooth, accel=accel,
                appearance=appearance)
    W, H = view.width, view.height
    rgb = np.empty((H, W, 3), np.uint8)
    t = np.empty((H, W), np.float64)
    ids = np.empty((H, W), np.int32)
    normals = np.empty((H, W, 3), np.float32)
    value = np.empty((H, W, 3), np.float32) if mode in ("flat", "normals", "shaded", "uv") else None

    view.tracer.render_into(pool(), t, ids, normals, value, None if mode == "depth" else rgb)
    if mode == "depth":
        lo, hi = depth_range(t)
        g = depth_grey(t, lo, hi)
        rgb[:] = g[..., None]
    return RenderResult(rgb, t, ids, normals, mode, value)
