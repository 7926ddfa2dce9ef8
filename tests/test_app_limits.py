"""The viewer against the limits: a window larger than the GL texture limit is refused
at start-up in one line (exit 2) and, when the window grows past it, the message shows
and the viewer keeps rendering at the size it had; a scene path that is not UTF-8 works
(window title, panel, screenshot text). Each GL scenario runs in its own process, on
GLFW's null platform (no X server) or under a private Xvfb for the command line."""
import json
import os
import subprocess
import sys
import textwrap

import pytest
from gui.support import ROOT, SKIP, skip_or_fail

SPHERE_SCN = """\
camera 0 0 5   0 0 -1   0 1 0   0.4  0.01 100
material 0.1 0.1 0.1  0.7 0.5 0.3  0 0 0  0 0 0  0 0 0  1 1 0
sphere 0  0 0 0  1
"""

SCENARIO = textwrap.dedent("""
    import json, os, sys
    import imgui_bundle  # noqa: F401  (before glfw: its GLFW runs the null platform)
    import glfw
    from PIL import Image
    from app import viewer as V
    from raycaster import load_scene

    work = os.fsdecode(sys.argv[1].encode())
    path = os.path.join(work, os.fsdecode(b"sph\\xffere.scn"))  # not valid UTF-8
    with open(path, "w") as f:
        f.write(sys.argv[2])
    checks = {}
    scene = load_scene(path)
    V.max_window_side = lambda ctx: 100  # as a GL whose GL_MAX_TEXTURE_SIZE is 100
    try:
        V.Viewer(scene, path, width=200, height=80, null_platform=True)
        checks["startup_refused"] = "opened"
    except V.NoWindow as exc:
        print(f"no GLFW null-platform window with EGL: {exc}", file=sys.stderr)
        sys.exit(77)
    except V.WindowTooLarge as exc:
        checks["startup_refused"] = str(exc)
    shots = os.path.join(work, "shots")
    os.mkdir(shots)
    v = V.Viewer(scene, path, width=80, height=60, null_platform=True, screenshot_dir=shots)
    try:
        def settle():
            for _ in range(400):
                if not v.frame():
                    break
                v.renderer.wait(5)
        settle()
        checks["title"] = glfw.get_window_title(v.window) if hasattr(glfw, "get_window_title") else None
        v.on_framebuffer_size(v.window, 150, 60)
        settle()
        checks["grown"] = [v.message, v.message_is_error, list(v.fb_size), [v.renderer.width, v.renderer.height],
                           v.renderer.done]
        v.on_framebuffer_size(v.window, 90, 50)
        settle()
        checks["regrown"] = [list(v.fb_size), [v.renderer.width, v.renderer.height]]
        v.request_screenshot()
        settle()
        checks["shot"] = [v.message, Image.open(v.last_screenshot).text.get("raycast:scene")]
    finally:
        v.close()
    print(json.dumps(checks))
""")


@pytest.fixture(scope="module")
def checks(tmp_path_factory):
    work = str(tmp_path_factory.mktemp("app_limits"))
    env = dict(os.environ, PYTHONPATH=ROOT)
    proc = subprocess.run([sys.executable, "-c", SCENARIO, work, SPHERE_SCN], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)
    if proc.returncode == SKIP:
        skip_or_fail(proc.stderr.strip().splitlines()[-1])
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1]), work


def test_a_window_past_the_texture_limit_is_refused_at_start_up(checks):
    c, _ = checks
    assert "GL_MAX_TEXTURE_SIZE" in c["startup_refused"] and "200×80" in c["startup_refused"], c


def test_growing_past_the_limit_shows_the_message_and_keeps_the_image(checks):
    c, _ = checks
    message, is_error, fb, rendered, done = c["grown"]
    assert is_error and "GL_MAX_TEXTURE_SIZE" in message and "80×60" in message, message
    assert fb == [80, 60] and rendered == [80, 60] and done  # still rendering what it had
    assert c["regrown"] == [[90, 50], [90, 50]]  # a size that fits is taken as before


def test_a_scene_path_that_is_not_utf8_shows_and_is_recorded_escaped(checks):
    c, work = checks
    if c["title"] is not None:
        assert c["title"] == "raycast view - sph\\xffere.scn"
    message, scene_text = c["shot"]
    assert message.startswith("saved ") and scene_text == os.path.join(work, "sph\\xffere.scn")


# --------------------------------------------------------------- the command line


def _viewer(display, *argv, patch=""):
    code = f"import sys\n{patch}\nfrom app.cli import main\nsys.exit(main(sys.argv[1:]))"
    env = dict(os.environ, PYTHONPATH=ROOT, DISPLAY=display)
    return subprocess.run([sys.executable, "-c", code, *argv], cwd=ROOT, env=env, capture_output=True,
                          timeout=120)


def test_start_up_past_the_texture_limit_is_one_line_and_exit_2(display, tmp_path):
    scn = tmp_path / "s.scn"
    scn.write_text(SPHERE_SCN)
    r = _viewer(display, str(scn), "--width", "200", "--height", "80",
                patch="import app.viewer as V\nV.max_window_side = lambda ctx: 100")
    err = r.stderr.decode()
    assert r.returncode == 2, err
    line, = err.strip().splitlines()
    assert "GL_MAX_TEXTURE_SIZE" in line and "--width 200" in line and "Traceback" not in err


@pytest.mark.parametrize("size,needle", [(("40000", "100"), "MAX_IMAGE_SIDE"),
                                         (("20000", "20000"), "MAX_IMAGE_PIXELS")])
def test_sizes_past_the_image_limits_never_open_a_window(display, tmp_path, size, needle):
    r = _viewer(display, "--width", size[0], "--height", size[1])
    err = r.stderr.decode()
    assert r.returncode == 2 and needle in err and len(err.strip().splitlines()) == 1, err


def test_screenshot_of_a_scene_path_that_is_not_utf8(display, tmp_path):
    folder = os.fsencode(str(tmp_path))
    scn = os.path.join(folder, b"\xfe.scn")
    with open(scn, "w") as f:
        f.write(SPHERE_SCN)
    out = os.path.join(folder, b"shot\xfd.png")
    r = _viewer(display, os.fsdecode(scn), "--width", "64", "--height", "48", "--screenshot", os.fsdecode(out))
    assert r.returncode == 0, r.stderr.decode()
    from PIL import Image

    assert Image.open(os.fsdecode(out)).text["raycast:scene"] == os.path.join(str(tmp_path), "\\xfe.scn")
