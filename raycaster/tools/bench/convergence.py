"""1. Convergence of the progressive renderer: error against its finished image at each
pass and at elapsed times, and its speed targets: on the bench's mesh (the first pass
within a frame, the finished image; medians of restarts), on the showcase (finished
at 1280×720; and orbited, the finest pass complete before each next turn)."""
from __future__ import annotations

import math
import time

import numpy as np

from raycaster.render import View, render

from ..table import Table
from .config import (
    ORBIT_DEGREES,
    ORBIT_PERIOD_MS,
    ORBIT_SIZE,
    TARGET_COARSE_MS,
    TARGET_ORBIT_BLOCK,
    TARGET_PROGRESSIVE_MS,
    TARGET_SHOWCASE_MS,
    Config,
    verdict,
)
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
        # build Embree and compile the kernels (render()'s, View.trace's and the passes') outside the timing
        render(scene, cam, W, H)
        View(scene, cam, W, H).trace(np.array([0.5]), np.array([0.5]))
        with prog.ProgressiveRenderer(scene, cam, W, H) as warm:
            warm.wait()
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
    sc = showcase()
    showcase_targets(cfg, prog, sc, tab.notes)
    orbit_target(cfg, prog, sc, tab.notes)
    return [tab]


def showcase_targets(cfg: Config, prog, scene, notes: list[str]) -> None:
    """The showcase finished at 1280×720 (1280×720 whatever the run's size): the
    progressive renderer's finished image after a restart and ``render()``, medians of
    ``cfg.repeats`` rounds."""
    W, H = 1280, 720
    cam = scene.camera_or_default(W, H)
    render(scene, cam, W, H)  # compiled and built outside the timing
    _, finished, one_shot = restart_rounds(prog, scene, cam, W, H, cfg.repeats)
    d_ms = float(np.median(finished)) * 1e3
    r_ms = float(np.median(one_shot)) * 1e3
    notes.append(f"showcase.scn at {W}x{H}: progressive finished image {d_ms:.1f} ms (anti-aliasing included), "
                 f"render() {r_ms:.1f} ms (medians of {cfg.repeats})")
    notes.append(f"target: showcase.scn finished at {W}x{H} <= {TARGET_SHOWCASE_MS:.0f} ms: {d_ms:.1f} ms -> "
                 f"{verdict(d_ms <= TARGET_SHOWCASE_MS)}")


def turned(camera, centre: np.ndarray, degrees: float):
    """``camera`` orbited about the vertical (+y) axis through ``centre`` by ``degrees``."""
    a = math.radians(degrees)
    c, s = math.cos(a), math.sin(a)
    R = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return camera.replace(eye=centre + R @ (camera.eye - centre), towards=R @ camera.towards, up=R @ camera.up)


def finest_complete(stats) -> int | None:
    """The block side of the finest pass complete over the whole image (1 once every
    pixel is exact), None before the first pass has ended."""
    if stats.done or stats.step == 0:
        return 1
    if stats.pass_index == 0:
        return None
    return 2 * stats.step  # the passes halve the block side


def orbit_target(cfg: Config, prog, scene, notes: list[str]) -> None:
    """The showcase orbited at ORBIT_SIZE, ORBIT_DEGREES every ORBIT_PERIOD_MS (the
    first-pass budget unchanged): the finest pass complete just before each next turn,
    median and worst of the turns; once alone, once with the viewer's drawing beside it
    (``drawing.WindowLoad``: a frame every DISPLAY_PERIOD_MS while the image changes,
    as the viewer draws at most once per display refresh)."""
    from .drawing import WindowLoad

    W, H = ORBIT_SIZE
    load, why = WindowLoad.open(W, H)
    runs = [("alone", None)] + ([("with the viewer's drawing", load)] if load is not None else [])
    medians = {}
    try:
        for label, window in runs:
            blocks, frames = _orbit(cfg, prog, scene, window)
            sizes = np.array([64 if b is None else b for b in blocks])  # not even the first pass: as bad as it gets
            med = medians[label] = float(np.median(sizes))
            hist = ", ".join(f"{b if b else 'none'}: {blocks.count(b)}"
                             for b in sorted(set(blocks), key=lambda b: b or 1e9))
            drawn = f", {frames} frames drawn" if window is not None else ""
            notes.append(f"showcase.scn orbited at {W}x{H} {label}, {ORBIT_DEGREES:g} degree every "
                         f"{ORBIT_PERIOD_MS:g} ms, {len(blocks)} turns{drawn}: the finest pass complete before each "
                         f"next turn has blocks of {med:g} px (median; turns by block: {hist})")
    finally:
        if load is not None:
            load.release()
    if load is None:
        notes.append(f"the orbit was measured without the viewer's drawing: {why}")
    med = medians[runs[-1][0]]
    notes.append(f"target: showcase.scn orbited ({runs[-1][0]}), finest complete pass <= {TARGET_ORBIT_BLOCK} px "
                 f"blocks: {med:g} px -> {verdict(med <= TARGET_ORBIT_BLOCK)}")


#: the viewer draws at most once per display refresh (60 Hz)
DISPLAY_PERIOD_MS = 1000.0 / 60.0


def _orbit(cfg: Config, prog, scene, window) -> tuple[list, int]:
    """One orbit: (the finest complete pass before each turn, frames drawn)."""
    W, H = ORBIT_SIZE
    cam = scene.camera_or_default(W, H)
    period = ORBIT_PERIOD_MS / 1e3
    frame_s = DISPLAY_PERIOD_MS / 1e3
    turns = 30 if cfg.quick else 120
    blocks = []
    frames = 0
    with prog.ProgressiveRenderer(scene, cam, W, H) as pr:
        pr.wait()
        pr.poll()
        t_next = time.perf_counter()
        for k in range(1, turns + 1):
            pr.restart(turned(cam, scene.centre, k * ORBIT_DEGREES))
            t_turn = t_next
            t_next += period
            while True:  # the viewer's frames within the turn
                t_frame = min(t_turn + frame_s, t_next)
                time.sleep(max(0.0, t_frame - time.perf_counter()))
                rects = pr.poll()  # as the viewer does each frame
                if window is not None and rects:
                    window.frame(pr.image, rects)
                    frames += 1
                if t_frame >= t_next:
                    break
                t_turn = t_frame
            blocks.append(finest_complete(pr.stats))
    return blocks, frames


def restart_rounds(prog, scene, cam, W: int, H: int, repeats: int) -> tuple[list, list, list]:
    """``repeats`` rounds of a restart of a running renderer (as when the camera moves)
    and then ``render()`` of the same image with the renderer idle: (first-pass seconds,
    finished seconds, one-shot seconds) per round."""
    first, finished, one_shot = [], [], []
    with prog.ProgressiveRenderer(scene, cam, W, H) as pr:
        pr.wait()
        for _ in range(repeats):
            pr.restart(cam)
            pr.wait()
            st = pr.stats
            first.append(st.first_frame_seconds)
            finished.append(st.finished_seconds)
            t0 = time.perf_counter()
            render(scene, cam, W, H)
            one_shot.append(time.perf_counter() - t0)
    return first, finished, one_shot


def restart_targets(cfg: Config, prog, scene, cam, W: int, H: int, notes: list[str]) -> None:
    """The first full-frame pass and the finished image after a restart (the renderer
    already running, as when the camera moves), medians of ``cfg.repeats`` restarts,
    and their target lines."""
    first, finished, one_shot = restart_rounds(prog, scene, cam, W, H, cfg.repeats)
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
