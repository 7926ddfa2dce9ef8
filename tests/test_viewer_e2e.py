"""End to end: the real viewer under a private Xvfb, driven by xdotool like a user.

A drag orbits and two wheel notches dolly; F12 saves a screenshot; that file equals
``raycaster.render`` of the camera recorded in it, at its size, and the camera is where
the geometry of an orbit and a dolly puts it; the window (read with xwd) shows the
same pixels; Esc quits cleanly. And ``--screenshot PATH`` saves the finished image and exits 0.
"""
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from gui.support import ROOT, skip_or_fail
from gui.xserver import find_window, grab_window, xdotool

W, H = 640, 400
PANEL_RIGHT = 480  # the panel (at scale 1) ends left of this column
SCENE = os.path.join(ROOT, "assets", "showcase.scn")


def wait_for(predicate, what: str, proc: subprocess.Popen, timeout: float = 60.0):
    deadline = time.monotonic() + timeout
    while not predicate():
        if proc.poll() is not None:
            raise AssertionError(f"the viewer exited ({proc.returncode}) while waiting for {what}:\n"
                                 + proc.stderr.read())
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


def png_written(folder):
    """The one PNG in ``folder`` once it is completely written, else None."""
    from PIL import Image

    names = [n for n in os.listdir(folder) if n.endswith(".png")]
    if not names:
        return None
    try:
        im = Image.open(os.path.join(folder, names[0]))
        im.load()
        return im
    except (OSError, SyntaxError):  # still being written
        return None


def parse_camera(text: str):
    from raycaster import Camera

    eye, towards, up, half = text.split(";")
    vec = lambda s: np.array([float(c) for c in s.split(",")])  # noqa: E731
    return Camera(vec(eye), vec(towards), vec(up), float(half))


def test_screenshot_option_saves_the_finished_image_and_exits(display, tmp_path):
    from PIL import Image

    import raycaster

    out = tmp_path / "shot.png"
    out.write_bytes(b"an older file that the named path replaces")
    env = dict(os.environ, DISPLAY=display, PYTHONPATH=ROOT)
    proc = subprocess.run([sys.executable, "-m", "app", SCENE, "--screenshot", str(out), "--width", "160",
                           "--height", "100", "--mode", "normals"], cwd=str(tmp_path), env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    im = Image.open(out)
    assert im.size == (160, 100) and im.text["raycast:mode"] == "normals"
    scene = raycaster.load_scene(SCENE)
    cam = parse_camera(im.text["raycast:camera"])
    for name in ("eye", "towards", "up"):  # the scene's camera, to the last bits of a re-normalisation
        assert getattr(cam, name) == pytest.approx(getattr(scene.camera, name), abs=1e-15)
    assert cam.half_angle == scene.camera.half_angle
    ref = raycaster.render(scene, cam, 160, 100, "normals").rgb
    assert np.array_equal(np.asarray(im.convert("RGB")), ref)


def test_drag_wheel_screenshot_and_quit(display, tmp_path):
    import raycaster
    from app import orbit

    env = dict(os.environ, DISPLAY=display, PYTHONPATH=ROOT)
    proc = subprocess.Popen([sys.executable, "-m", "app", SCENE, "--width", str(W), "--height", str(H),
                             "--screenshot-dir", str(tmp_path)], cwd=str(tmp_path), env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        try:
            win = find_window(display, "raycast view")
        except TimeoutError:
            proc.kill()
            out, err = proc.communicate()
            if "OpenGL" in err or "window" in err:
                skip_or_fail(f"the viewer cannot open a window under Xvfb: {err.strip()}")
            raise
        # A left drag in the picture, right of the panel: 60 px right, 30 px down.
        xdotool(display, "mousemove", "--window", win, "540", "200")
        time.sleep(0.2)  # a frame or two: imgui sees the cursor is not on the panel
        xdotool(display, "mousedown", "1")
        for k in range(1, 7):
            xdotool(display, "mousemove", "--window", win, str(540 + 10 * k), str(200 + 5 * k))
            time.sleep(0.03)
        xdotool(display, "mouseup", "1")
        time.sleep(0.1)
        xdotool(display, "click", "4")  # a wheel notch towards the target
        time.sleep(0.1)
        xdotool(display, "click", "4")
        time.sleep(0.1)
        xdotool(display, "key", "F12")
        wait_for(lambda: png_written(tmp_path), "the screenshot", proc)
        (name,) = [n for n in os.listdir(tmp_path) if n.endswith(".png")]
        assert name.startswith("raycast-") and len(name) == len("raycast-YYYYMMDD-HHMMSS.png")
        shot = png_written(tmp_path)
        rgb = np.asarray(shot.convert("RGB"))
        assert shot.size == (W, H)
        assert shot.text["raycast:scene"] == SCENE and shot.text["raycast:mode"] == "shaded"
        cam = parse_camera(shot.text["raycast:camera"])

        scene = raycaster.load_scene(SCENE)
        home = scene.camera
        # The drag orbited about the default target and the wheel dollied towards it:
        # the target stays on the view axis, at 0.85² of its first distance.
        target = home.eye + home.towards * float((scene.centre - home.eye) @ home.towards)
        d0 = np.linalg.norm(home.eye - target)
        rel = target - cam.eye
        assert np.linalg.norm(rel) == pytest.approx(d0 * orbit.DOLLY_STEP ** 2, rel=1e-9)
        assert rel / np.linalg.norm(rel) == pytest.approx(cam.towards, abs=1e-9)
        assert cam.half_angle == home.half_angle
        assert (cam.eye - home.eye) @ home.right < -0.1 * d0  # dragged right: the eye swung left
        assert cam.eye[1] > home.eye[1]  # dragged down: the eye rose
        assert cam.up @ home.up > 0

        # The file is the core's image of the camera it records, at its size.
        ref = raycaster.render(scene, cam, W, H).rgb
        assert np.array_equal(rgb, ref), int(np.any(rgb != ref, axis=2).sum())

        # The window shows the same pixels (right of the panel), read back from the X server
        # (the frame that shows the finished image is swapped just after the file is saved).
        region = (slice(0, H), slice(PANEL_RIGHT, W))
        deadline = time.monotonic() + 10
        while True:
            screen = grab_window(display, win)
            assert screen.shape == (H, W, 3)
            if np.array_equal(screen[region], ref[region]) or time.monotonic() > deadline:
                break
            time.sleep(0.1)
        assert np.array_equal(screen[region], ref[region]), int(np.any(screen[region] != ref[region], axis=2).sum())

        xdotool(display, "key", "Escape")
        out, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, err
        assert "Traceback" not in err and "Error" not in err, err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
