"""1. Convergence of the progressive renderer: error against its finished image at each
pass and at elapsed times, and its speed targets on the bench's mesh (the first pass
within a frame, the finished image; medians of restarts)."""
from __future__ import annotations

import time

import numpy as np

from raycaster.render import View, render

from ..table import Table
from .config import TARGET_COARSE_MS, TARGET_PROGRESSIVE_MS, Config, verdict
from .scenes import image_error, mesh_camera, progressive_module, showcase


def section_convergence(cfg: Config, ctx: dict) -> list[Table]:
    """1. Error against the finished image at each pass and at elapsed times."""
    prog = progressive_module()
    W, H = cfg.converge_size
    tab = Table("convergence", f"progressive renderer at {W}x{H}: error against its finished image",
                ["scene", "ms", "pass", "block", "done %", "RMSE (8-bit)", "wrong px %"])
    curves = {}
    mesh = ctx["peer_scene"]
    for name, scene, cam in (("mesh", mesh, mesh_camera(mesh)), ("showcase.scn", showcase(), None)):
        cam = cam or scene.camera_or_default(W, H)
        # build Embree and compile the kernels (render()'s and View.trace's) outside the timing
        render(scene, cam, W, H)
        View(scene, cam, W, H).trace(np.array([0.5]), np.array([0.5]))
        snaps = []
        t0 = time.perf_counter()
        with prog.ProgressiveRenderer(scene, cam, W, H) as pr:
            last = None
            while True:
                st = pr.stats
                key = (st.pass_index, int(st.fraction * 10))  # each pass, and each tenth done
                if key != last or st.done:
                    snaps.append((time.perf_counter() - t0, st.pass_index, st.step, st.fraction, pr.image.copy()))
                    last = key
                if st.done:
                    break
                time.sleep(0.001)
            final = pr.image.copy()
            finished = pr.stats.finished_seconds
        curve = []
        for el, p, step, frac, img in snaps:
            rmse, wrong = image_error(img, final)
            curve.append((el * 1e3, rmse, wrong))
            tab.add(name, el * 1e3, p, step or "aa", 100 * frac, rmse, 100 * wrong)
        tab.notes.append(f"{name}: finished in {finished * 1e3:.1f} ms (renderer's own clock)")
        curves[name] = curve
    ctx["plots"]["convergence"] = curves
    restart_targets(cfg, prog, mesh, mesh_camera(mesh), W, H, tab.notes)
    return [tab]


def restart_targets(cfg: Config, prog, scene, cam, W: int, H: int, notes: list[str]) -> None:
    """The first full-frame pass and the finished image after a restart (the renderer
    already running, as when the camera moves), medians of ``cfg.repeats`` restarts,
    and their target lines."""
    first, finished, one_shot = [], [], []
    with prog.ProgressiveRenderer(scene, cam, W, H) as pr:
        pr.wait()
        for _ in range(cfg.repeats):
            pr.restart(cam)
            pr.wait()
            st = pr.stats
            first.append(st.first_frame_seconds)
            finished.append(st.finished_seconds)
            t0 = time.perf_counter()  # the one-shot image in the same round, the renderer idle
            render(scene, cam, W, H)
            one_shot.append(time.perf_counter() - t0)
    f_ms = float(np.median(first)) * 1e3
    d_ms = float(np.median(finished)) * 1e3
    ratio = float(np.median(np.asarray(finished) / np.asarray(one_shot)))
    notes.append(f"progressive after a restart: finished image {d_ms:.1f} ms, {ratio:.2f} x render()'s "
                 f"{float(np.median(one_shot)) * 1e3:.1f} ms for the same image (per round, medians)")
    what = f"the {scene.triangle_count:,}-triangle mesh at {W}x{H}, medians of {cfg.repeats} restarts"
    notes.append(f"target: progressive first coarse pass within one {TARGET_COARSE_MS:.0f} ms frame ({what}): "
                 f"{f_ms:.1f} ms -> {verdict(f_ms <= TARGET_COARSE_MS)}")
    notes.append(f"target: progressive finished image <= {TARGET_PROGRESSIVE_MS:.0f} ms ({what}): {d_ms:.1f} ms -> "
                 f"{verdict(d_ms <= TARGET_PROGRESSIVE_MS)}")
