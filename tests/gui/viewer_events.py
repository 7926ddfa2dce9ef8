"""Scenario: the viewer's event wiring on GLFW's null platform (no X server).

One viewer session on a one-sphere scene (unit sphere at the origin, eye on +z): the
callbacks GLFW has installed on the window are fetched from GLFW and called directly,
with frames drawn in between as a real event loop would. Each check's verdict goes to
stdout as one JSON object {"check", "ok", "detail"}; the expected values are computed
here from geometry, not read back from the viewer.

Usage: viewer_events.py WORKDIR
"""
from __future__ import annotations

import ctypes
import json
import math
import os
import sys
import threading
import time
import traceback

import numpy as np

SKIP = 77
W, H = 800, 600
SPHERE_SCN = """\
camera 0 0 5   0 0 -1   0 1 0   0.4  0.01 100
background 0.1 0.1 0.1
material 0.1 0.1 0.1  0.7 0.5 0.3  0 0 0  0 0 0  0 0 0  1 1 0
sphere 0  0 0 0  1
"""
OTHER_SCN = SPHERE_SCN.replace("sphere 0  0 0 0  1", "sphere 0  3 0 0  2")


def main(workdir: str) -> int:
    import imgui_bundle  # noqa: F401  (before glfw: its GLFW 3.5.1 runs the null platform)

    # isort: split
    import glfw

    from app import orbit
    from app import viewer as viewer_mod
    from raycaster import load_scene

    scn = os.path.join(workdir, "sphere.scn")
    other = os.path.join(workdir, "other.scn")
    shots = os.path.join(workdir, "shots")
    os.makedirs(shots, exist_ok=True)
    for path, text in ((scn, SPHERE_SCN), (other, OTHER_SCN)):
        with open(path, "w") as f:
            f.write(text)
    try:
        v = viewer_mod.Viewer(load_scene(scn), scn, width=W, height=H, null_platform=True,
                              screenshot_dir=shots)
    except viewer_mod.NoWindow as exc:
        print(f"no GLFW null-platform window with EGL: {exc}", file=sys.stderr)
        return SKIP
    win = v.window

    def installed(setter):
        """The callback GLFW holds for this window (set_*_callback returns the old one)."""
        cb = setter(win, None)
        setter(win, cb)
        return cb

    key = installed(glfw.set_key_callback)
    button = installed(glfw.set_mouse_button_callback)
    cursor = installed(glfw.set_cursor_pos_callback)
    scroll = installed(glfw.set_scroll_callback)
    enter = installed(glfw.set_cursor_enter_callback)
    # pyGLFW hands back its ctypes-side wrapper for the drop callback: call it with C
    # arguments (count, char**), and restore the viewer's own function beneath it.
    drop_wrapper = glfw.set_drop_callback(win, None)
    glfw.set_drop_callback(win, drop_wrapper.__defaults__[0])

    def drop(window, paths):
        c_paths = (ctypes.c_char_p * len(paths))(*[p.encode() for p in paths])
        drop_wrapper(window, len(paths), c_paths)

    def frames(n=2):
        for _ in range(n):
            v.frame()

    def finish():
        assert v.renderer.wait(30), "render did not finish"
        frames(2)

    def generation():
        return v.renderer.stats.generation

    def press(k, mods=0, action=glfw.PRESS):
        key(win, k, 0, action, mods)
        if action == glfw.PRESS:
            key(win, k, 0, glfw.RELEASE, mods)
        frames()

    def drag(b, start, moves, mods=0):
        cursor(win, *start)
        frames()  # imgui learns whether the cursor is over the panel
        button(win, b, glfw.PRESS, mods)
        for m in moves:
            cursor(win, *m)
        g0 = generation()
        frames(1)
        restarts = generation() - g0
        button(win, b, glfw.RELEASE, mods)
        frames()
        return restarts

    def check(name, fn):
        try:
            detail = fn()
            out = {"check": name, "ok": True, "detail": detail}
        except Exception as exc:  # a failed check is reported, the others still run
            out = {"check": name, "ok": False,
                   "detail": f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"}
        print(json.dumps(out, default=str), flush=True)

    def close(a, b, tol=1e-9):
        a, b = np.asarray(a, float), np.asarray(b, float)
        assert np.allclose(a, b, atol=tol, rtol=0), f"{a} != {b}"

    enter(win, 1)  # the cursor is in the window: imgui follows the cursor callbacks
    finish()
    up = np.array([0.0, 1.0, 0.0])

    def startup():
        assert v.fb_size == (W, H), v.fb_size
        close(v.camera.eye, [0, 0, 5])
        close(v.target, [0, 0, 0])  # the axis point nearest the scene centre
        assert v.renderer.done and v.renderer.image.shape == (H, W, 3)

    def left_drag_orbits():
        cam0, tgt = v.camera, v.target.copy()
        restarts = drag(glfw.MOUSE_BUTTON_LEFT, (600, 400), [(610, 400), (625, 405), (640, 410)])
        cam = v.camera
        # Three moves between two frames: one restart (input is coalesced per frame).
        assert restarts == 1, restarts
        assert v.renderer.camera == cam
        close(np.linalg.norm(cam.eye - tgt), np.linalg.norm(cam0.eye - tgt))
        assert cam.eye[0] < -0.1, "dragging right swings the eye to the left (-x)"
        assert cam.eye[1] > 0.1, "dragging down raises the eye"
        assert cam.up @ up > 0 and abs(cam.right @ up) < 1e-12
        # 40 px right and 10 px down at a 600-px height: yaw -40k, pitch 10k, k = pi/600.
        k = math.pi / 600
        close(math.atan2(cam.eye[0], cam.eye[2]), -40 * k)
        close(math.asin(cam.eye[1] / 5.0), 10 * k)
        return cam.describe()

    def drag_to_the_pole_stops_short():
        drag(glfw.MOUSE_BUTTON_LEFT, (600, 300), [(600, 300 + 200 * i) for i in range(1, 30)])
        a = math.degrees(math.acos(v.camera.towards @ up))
        assert 180 - a >= math.degrees(orbit.POLE_MARGIN) - 1e-9, a
        assert v.camera.up @ up > 0
        return a

    def right_drag_pans():
        press(glfw.KEY_R)
        cam0, tgt0 = v.camera, v.target.copy()
        drag(glfw.MOUSE_BUTTON_RIGHT, (500, 300), [(540, 330)])
        cam = v.camera
        close(cam.eye - cam0.eye, v.target - tgt0)
        close(cam.towards, cam0.towards, 1e-15)
        # The scene follows the cursor: the old target moved by the drag in the picture.
        x, y, _ = cam.project(tgt0, W, H)
        close((x, y), (W / 2 + 40, H / 2 + 30), 1e-6)

    def shift_left_drag_pans():
        press(glfw.KEY_R)
        cam0, tgt0 = v.camera, v.target.copy()
        drag(glfw.MOUSE_BUTTON_LEFT, (500, 300), [(480, 300)], mods=glfw.MOD_SHIFT)
        close(v.camera.towards, cam0.towards, 1e-15)
        close(v.camera.eye - cam0.eye, v.target - tgt0)
        assert v.camera.eye[0] > cam0.eye[0]  # dragging left slides the eye right

    def wheel_dollies():
        press(glfw.KEY_R)
        cursor(win, 600, 400)
        frames()
        scroll(win, 0.0, 2.0)
        frames()
        close(np.linalg.norm(v.camera.eye - v.target), 5 * 0.85 ** 2)
        for _ in range(200):
            scroll(win, 0.0, 1.0)
        frames()
        d = np.linalg.norm(v.camera.eye - v.target)
        assert d >= 1e-3 * v.scene.radius * (1 - 1e-12) and v.camera.eye[2] > 0, d
        return d

    def keys_change_the_half_angle():
        press(glfw.KEY_R)
        deg0 = math.degrees(v.camera.half_angle)
        press(glfw.KEY_LEFT_BRACKET)
        close(math.degrees(v.camera.half_angle), deg0 - 1)
        press(glfw.KEY_RIGHT_BRACKET)
        key(win, glfw.KEY_RIGHT_BRACKET, 0, glfw.REPEAT, 0)  # a held key repeats
        key(win, glfw.KEY_RIGHT_BRACKET, 0, glfw.REPEAT, 0)
        frames()
        close(math.degrees(v.camera.half_angle), deg0 + 2)
        assert v.renderer.camera == v.camera
        for _ in range(120):
            key(win, glfw.KEY_RIGHT_BRACKET, 0, glfw.REPEAT, 0)
        frames()
        close(math.degrees(v.camera.half_angle), 89.0)

    def number_keys_set_the_mode():
        seen = []
        for k, mode in [(glfw.KEY_3, "normals"), (glfw.KEY_5, "ids"), (glfw.KEY_1, "shaded")]:
            press(k)
            assert v.options["mode"] == mode and v.renderer.mode == mode, (v.options, v.renderer.mode)
            seen.append(mode)
        return seen

    def f_fits_and_r_resets():
        press(glfw.KEY_R)
        for _ in range(5):
            scroll(win, 0.0, -3.0)
        frames()
        press(glfw.KEY_F)
        cam = v.camera
        # Unit sphere: bounds [-1, 1]^3, radius sqrt(3); framed in the narrower half-angle.
        ty = math.tan(cam.half_angle) * H / W
        dist = math.sqrt(3) / math.sin(math.atan(min(math.tan(cam.half_angle), ty)))
        close(cam.eye, -cam.towards * dist)
        close(v.target, [0, 0, 0])
        press(glfw.KEY_R)
        assert v.camera == v.home
        close(v.camera.eye, [0, 0, 5])

    def panel_captures_the_mouse():
        press(glfw.KEY_R)
        cam0 = v.camera
        drag(glfw.MOUSE_BUTTON_LEFT, (30, 60), [(200, 200)])
        assert v.camera == cam0, "a drag that starts on the panel must not move the camera"
        cursor(win, 600, 400)
        frames()
        scroll(win, 0.0, 1.0)
        frames()
        assert v.camera != cam0, "the wheel outside the panel dollies"

    def double_click(x, y):
        cursor(win, x, y)
        frames()
        for _ in range(2):
            button(win, glfw.MOUSE_BUTTON_LEFT, glfw.PRESS, 0)
            button(win, glfw.MOUSE_BUTTON_LEFT, glfw.RELEASE, 0)
        frames()

    def double_click_sets_the_target():
        press(glfw.KEY_R)
        finish()
        double_click(W / 2, H / 2)
        # The ray through the image centre hits the unit sphere at (0, 0, 1).
        close(v.target, [0, 0, 1], 1e-6)
        # On the background the target stays.
        double_click(10, H - 10)
        close(v.target, [0, 0, 1], 1e-6)
        assert "no surface" in v.message, v.message

    def resize_restarts_at_the_new_size():
        glfw.set_window_size(win, 640, 360)
        glfw.poll_events()  # the null platform reports the new framebuffer size
        frames(1)
        assert v.fb_size == (640, 360) and v.display.size == (640, 360), (v.fb_size, v.display.size)
        assert (v.renderer.width, v.renderer.height) == (640, 360)
        finish()
        img = v.renderer.image
        assert img.shape == (360, 640, 3)
        screen = np.frombuffer(v.ctx.screen.read(viewport=(0, 0, 640, 360), components=3, alignment=1),
                               np.uint8)
        screen = screen.reshape(360, 640, 3)[::-1]
        # Right of the panel, the window shows the finished framebuffer pixel for pixel.
        region = (slice(0, 360), slice(480, 640))
        assert np.array_equal(screen[region], img[region]), int(np.any(screen[region] != img[region], axis=2).sum())
        glfw.set_window_size(win, W, H)
        glfw.poll_events()
        finish()

    def loaded():
        """Frames until the file being opened in the background is shown."""
        for _ in range(3000):
            frames(1)
            if not v.loading:
                return
            time.sleep(0.01)
        raise AssertionError("the dropped file did not load")

    def dropping_files():
        scene0 = v.scene
        drop(win, [os.path.join(workdir, "missing.obj")])
        frames()
        loaded()
        assert v.scene is scene0 and v.message_is_error and "missing.obj" in v.message, v.message
        import trimesh

        big = os.path.join(workdir, "big.ply")
        trimesh.creation.icosphere(subdivisions=6).export(big)  # 82k triangles: a visible load
        drop(win, [big, scn])
        frames(1)
        # while it loads the current scene stays on screen and the panel says so
        assert v.loading and v.scene is scene0 and "loading" in v.message, v.message
        loaded()
        assert v.scene_path == big and v.scene.triangle_count == 81920 and not v.message_is_error
        assert "1 more dropped files ignored" in v.message, v.message
        drop(win, [other])
        frames()
        loaded()
        assert v.scene is not scene0 and v.scene_path == other and not v.message_is_error
        close(v.scene.centre, [3, 0, 0])
        finish()
        return v.message

    def f12_saves_numbered_screenshots():
        from PIL import Image

        for _ in range(2):
            press(glfw.KEY_F12)
            finish()
        names = sorted(os.listdir(shots))
        assert len(names) == 2, names
        for n in names:
            assert n.startswith("raycast-") and n.endswith(".png") and len(n.split("-")[1]) == 8, n
            im = Image.open(os.path.join(shots, n))
            assert im.size == (W, H)
            assert im.text["raycast:scene"] == os.path.abspath(other)
            assert im.text["raycast:mode"] == "shaded"
            eye, towards, upv, half = im.text["raycast:camera"].split(";")
            close([float(c) for c in eye.split(",")], v.camera.eye, 0)
            close(float(half), v.camera.half_angle, 0)
        assert v.message == f"saved {v.last_screenshot}"
        return names

    def a_failed_render_is_shown_and_the_viewer_goes_on():
        from raycaster import Scene
        from raycaster.shapes import Sphere
        from raycaster.tracer import Tracer

        def boom(tracer, lats):  # the passes' tracing fails on the workers
            raise RuntimeError("boom in the kernel")

        traced = Tracer.trace_lattices
        Tracer.trace_lattices = boom
        try:
            v._set_scene(Scene([Sphere((0, 0, 0), 1.0)]), "boom.scn", None)
            for _ in range(200):
                frames(1)
                if v.message_is_error:
                    break
                time.sleep(0.01)
            assert v.message_is_error and "boom in the kernel" in v.message, v.message
            frames()  # later frames go on without raising
        finally:
            Tracer.trace_lattices = traced
        drop(win, [scn])
        frames()
        loaded()
        finish()
        assert v.scene_path == scn and not v.message_is_error, v.message
        return v.message

    def counting_draws():
        """A counter of the frames the viewer draws from now on (v._draw wrapped)."""
        count = [0]
        drawn = v._draw

        def counted(info):
            count[0] += 1
            drawn(info)

        v._draw = counted
        return count, lambda: setattr(v, "_draw", drawn)

    def motion_over_the_picture_draws_nothing():
        press(glfw.KEY_R)
        finish()
        frames(4)  # settle
        count, undo = counting_draws()
        try:
            for k in range(20):  # no button held, over the picture: nothing changes on screen
                cursor(win, 500 + 3 * k, 300 + 2 * k)
                frames(1)
            over_picture = count[0]
            x, y, w, h = v._panel_rect
            cursor(win, x + w / 2, y + h / 2)  # over the panel: its hover highlights need frames
            frames(1)
            over_panel = count[0] - over_picture
        finally:
            undo()
        assert over_picture == 0, f"{over_picture} frames drawn for motion over the picture"
        assert over_panel >= 1
        cursor(win, 600, 400)
        frames(4)
        return {"over_picture": over_picture, "over_panel": over_panel}

    def a_compile_is_shown_with_its_seconds():
        from numba.core import event

        finish()
        frames(4)
        count, undo = counting_draws()
        try:
            event.broadcast(event.Event("numba:compile", event.EventStatus.START))  # as numba does on a cache miss
            try:
                frames(1)
                assert v._drawn.compiling_s == 0, v._drawn
                drawn = count[0]
                time.sleep(1.05)
                frames(1)  # no input: the next second alone redraws
                assert v._drawn.compiling_s == 1 and count[0] > drawn, (v._drawn.compiling_s, count[0])
            finally:
                event.broadcast(event.Event("numba:compile", event.EventStatus.END))
            frames(3)
            assert v._drawn.compiling_s is None
        finally:
            undo()

    def h_hides_and_shows_the_panel():
        press(glfw.KEY_R)
        assert v.panel_visible and v._panel_rect is not None
        press(glfw.KEY_H)
        assert not v.panel_visible and v._panel_rect is None
        cam0 = v.camera
        drag(glfw.MOUSE_BUTTON_LEFT, (30, 60), [(60, 60)])  # where the panel was: the picture now
        assert v.camera != cam0, "with the panel hidden a drag at its place orbits"
        press(glfw.KEY_H)
        assert v.panel_visible and v._panel_rect is not None
        press(glfw.KEY_R)

    def the_up_axis_rebuilds_a_mesh_view():
        import trimesh

        from raycaster import load_scene as load

        path = os.path.join(workdir, "ball.off")
        trimesh.creation.icosphere(1).export(path)
        scene = load(path)
        v._set_scene(scene, path, None)
        close(v.home.up, scene.default_camera(*v.fb_size).up)  # +Y by default
        v.set_model_up(np.array([0.0, 0.0, 1.0]))
        assert v.home == scene.default_camera(*v.fb_size, (0.0, 0.0, 1.0)) and v.camera == v.home
        close(v.world_up, v.home.up)
        assert v._panel_info().up_axis == "+Z"
        v._set_scene(scene, path, None)  # the next mesh opened keeps the chosen axis
        assert v.home == scene.default_camera(*v.fb_size, (0.0, 0.0, 1.0))
        v._set_scene(load_scene(scn), scn, None)  # a scene with a camera: no choice, its own up
        assert v._panel_info().up_axis is None and v.home == v.scene.camera
        finish()

    def escape_closes_cleanly():
        assert not glfw.window_should_close(win)
        press(glfw.KEY_ESCAPE)
        assert glfw.window_should_close(win)
        v.close()
        left = [t.name for t in threading.enumerate() if t is not threading.main_thread()]
        assert not left, left

    for fn in [startup, left_drag_orbits, drag_to_the_pole_stops_short, right_drag_pans,
               shift_left_drag_pans, wheel_dollies, keys_change_the_half_angle, number_keys_set_the_mode,
               f_fits_and_r_resets, panel_captures_the_mouse, double_click_sets_the_target,
               resize_restarts_at_the_new_size, dropping_files, f12_saves_numbered_screenshots,
               a_failed_render_is_shown_and_the_viewer_goes_on, motion_over_the_picture_draws_nothing,
               a_compile_is_shown_with_its_seconds, h_hides_and_shows_the_panel, the_up_axis_rebuilds_a_mesh_view,
               escape_closes_cleanly]:
        check(fn.__name__, fn)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
