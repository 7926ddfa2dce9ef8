"""1. Convergence of the progressive renderer: error against its finished image at each
pass and at elapsed times."""
from __future__ import annotations

import time

from raycaster.render import render

from ..table import Table
from .config import Config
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
        render(scene, cam, W, H)  # build Embree and compile kernels outside the timing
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
    return [tab]
