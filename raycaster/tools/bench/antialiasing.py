"""3. Anti-aliasing: samples per pixel against error versus a high-sample reference."""
from __future__ import annotations

import math
import time
from functools import partial

import numpy as np

from raycaster.render import View, render

from ..table import Table
from .config import Config, Skipped
from .scenes import image_error, progressive_module, showcase
from .timing import median_time


def _supersample(view, spp: int, seed: int) -> np.ndarray:
    """The (H, W, 3) uint8 image of the mean clamped linear colour of spp jittered
    samples per pixel (k×k strata, k = √spp), sRGB-encoded like a shaded pixel."""
    from raycaster.render import pool
    from raycaster.shading import srgb_encode, to_u8

    W, H = view.width, view.height
    k = int(round(math.sqrt(spp)))
    rng = np.random.default_rng(seed)
    jitter = rng.random((k * k, 2))
    sx = (np.arange(k * k) % k + jitter[:, 0]) / k
    sy = (np.arange(k * k) // k + jitter[:, 1]) / k
    acc = np.zeros((H, W, 3))

    def band(y0):
        y1 = min(H, y0 + 16)
        ys, xs = np.mgrid[y0:y1, 0:W]
        out = np.zeros((y1 - y0, W, 3))
        for a, b in zip(sx, sy, strict=True):
            s = view.trace((xs + a).ravel(), (ys + b).ravel())
            out += np.clip(s.value.reshape(y1 - y0, W, 3), 0.0, 1.0)
        acc[y0:y1] = out

    list(pool().map(band, range(0, H, 16)))
    return to_u8(srgb_encode(acc / (k * k)))


def section_aa(cfg: Config, ctx: dict) -> list[Table]:
    """3. Samples per pixel against error versus a high-sample reference."""
    W, H = cfg.aa_size
    scene = showcase()
    cam = scene.camera_or_default(W, H)
    view = View(scene, cam, W, H, "shaded")
    ref = _supersample(view, cfg.aa_reference, seed=99)
    tab = Table("antialiasing", f"anti-aliasing on showcase.scn at {W}x{H} against {cfg.aa_reference} "
                "stratified jittered samples per pixel", ["method", "spp", "ms", "RMSE (8-bit)", "wrong px %"])
    curve = []
    one = render(scene, cam, W, H)
    ms = median_time(partial(render, scene, cam, W, H), cfg.repeats) * 1e3
    rmse, wrong = image_error(one.rgb, ref)
    tab.add("pixel centres (render)", 1, ms, rmse, 100 * wrong)
    curve.append((1, ms, rmse))
    for spp in cfg.aa_spp:
        if spp == 1:
            continue
        t0 = time.perf_counter()
        img = _supersample(view, spp, seed=spp)
        ms = (time.perf_counter() - t0) * 1e3
        rmse, wrong = image_error(img, ref)
        tab.add("stratified jitter", spp, ms, rmse, 100 * wrong)
        curve.append((spp, ms, rmse))
    try:
        prog = progressive_module()
    except Skipped as exc:
        tab.notes.append(f"progressive aa: skipped: {exc}")
    else:
        t0 = time.perf_counter()
        with prog.ProgressiveRenderer(scene, cam, W, H, aa=True) as pr:
            pr.wait()
            ms = (time.perf_counter() - t0) * 1e3
            rmse, wrong = image_error(pr.image, ref)
        tab.add("progressive aa=True (edges only)", None, ms, rmse, 100 * wrong)
    tab.notes.append("ms: one run per row; the reference is itself a finite sample (its own noise is in every row)")
    ctx["plots"]["aa"] = curve
    return [tab]
