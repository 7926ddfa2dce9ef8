"""Ctrl-C at any moment: the ``raycast`` script (and ``python -m raycaster`` once it
runs) ends with exit status 130 and at most the one line ``raycast: interrupted``, no
traceback, any previous output intact and no temporary left; the viewer likewise.

Each case runs the real program in its own process and sends SIGINT at a moment found
by what the process does, not by guessing times: after fixed delays (start-up imports
take most of a second), once numpy's library is mapped (inside the imports), and at
markers that a probe script prints as it enters loading, rendering and saving. The
probe is the script itself (``app.cli.main``) with those functions wrapped.
"""
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
SCRIPT = os.path.join(os.path.dirname(sys.executable), "raycast")
LINE = "raycast: interrupted"
FIRST_RUN = "raycast: notice: compiling the kernels for this scene, first run only"

pytestmark = pytest.mark.skipif(os.name != "posix", reason="SIGINT to a child process is POSIX")

# Many spheres and lights with shadows at a large size: seconds of rendering, far longer than start-up.
SLOW_SCN = "camera 0 0 12  0 0 -1  0 1 0  0.6  0.01 100\n" \
           "material 0.1 0.1 0.1  0.7 0.5 0.3  0.3 0.3 0.3  0 0 0  0 0 0  20 1 0\n" \
           "point_light 1 1 1  4 6 8  1 0 0\n" \
           "dir_light 0.5 0.5 0.5  -1 -1 -1\n" + "".join(  # a shadow ray each for 64 lights: seconds to render
               f"point_light 0.02 0.02 0.02  {i % 8 - 4} {i // 8 + 3} 9  1 0 0\n" for i in range(64)) + "".join(
               f"sphere 0  {x * 0.5 - 6:.2f} {y * 0.5 - 4:.2f} {(x * 7 + y * 3) % 5 * -0.5:.2f}  0.3\n"
               for x in range(25) for y in range(17))

PROBE = textwrap.dedent("""
    import os, sys, time

    import app.cli as cli  # installs the handler: this file's name starts with "raycast"
    import raycaster.images, raycaster.render, raycaster.scenefile  # the package loads them lazily

    images, render_mod, scenefile = (sys.modules[f"raycaster.{m}"] for m in ("images", "render", "scenefile"))

    def say(what):
        os.write(2, (what + "\\n").encode())

    real_load, real_render, real_write = scenefile.load_scene, render_mod.render, images.write_file

    def load_scene(*a, **k):
        say("LOADING")
        if os.environ.get("PROBE_SWALLOW"):
            try:  # what trimesh does around its optional imports and in its loaders
                say("SWALLOWING")
                time.sleep(60)
            except BaseException:
                pass
        return real_load(*a, **k)

    def render(*a, **k):
        say("RENDERING")
        return real_render(*a, **k)

    def write_file(path, write, **k):
        def slow(f):  # half the file written, then a slow disk
            f.write(b"\\x89PNG half")
            f.flush()
            say("SAVING")
            time.sleep(60)
            write(f)
        return real_write(path, slow, **k)

    scenefile.load_scene, render_mod.render = load_scene, render
    images.write_file = write_file
    sys.exit(cli.main())
""")

MARKERS = ("LOADING", "SWALLOWING", "RENDERING", "SAVING")


@pytest.fixture(scope="module")
def slow_scene(tmp_path_factory):
    p = tmp_path_factory.mktemp("interrupts") / "slow.scn"
    p.write_text(SLOW_SCN)
    return str(p)


@pytest.fixture(scope="module")
def big_mesh(tmp_path_factory):
    """An .obj that takes trimesh a while to parse (loading happens inside trimesh, which
    catches BaseException in places: an interrupt must not be lost there)."""
    import numpy as np

    folder = tmp_path_factory.mktemp("mesh")
    n = 300
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    verts = np.c_[u.ravel(), v.ravel(), 0.1 * np.sin(7 * u.ravel()) * np.cos(5 * v.ravel())]
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.r_[np.c_[a, b, c], np.c_[a, c, d]] + 1
    p = folder / "grid.obj"
    with open(p, "w") as f:
        f.write("".join(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in verts))
        f.write("".join(f"f {i} {j} {k}\n" for i, j, k in faces))
    return str(p)


def start(argv, cwd, env=None):
    full = dict(os.environ, PYTHONPATH=ROOT, **(env or {}))
    return subprocess.Popen(argv, cwd=cwd, env=full, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def interrupt(proc, timeout=60.0):
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, err.decode("utf-8", "replace")


def check_interrupted(code, err, markers=()):
    # a first run's notice that the kernels compile may come before (an empty kernel cache)
    lines = [x for x in err.splitlines() if x not in markers and not x.startswith(FIRST_RUN)]
    assert code == 130, f"exit status {code}, stderr:\n{err}"
    assert "Traceback" not in err, err
    assert lines in ([], [LINE]), f"at most the one line {LINE!r}, got:\n{err}"


def no_temporaries(folder):
    return [n for n in os.listdir(folder) if n.startswith(".raycast-")]


def render_argv(scene, out):
    return [SCRIPT, "render", scene, "-o", str(out), "--width", "2400", "--height", "1800"]


@pytest.fixture(autouse=True)
def _script_installed():
    if not os.path.exists(SCRIPT):
        pytest.skip(f"the raycast script is not installed beside {sys.executable}")


@pytest.mark.parametrize("delay", [0.3, 1.0, 2.0])
def test_ctrl_c_after_a_delay(slow_scene, tmp_path, delay):
    out = tmp_path / "out.png"
    out.write_bytes(b"the previous image")
    proc = start(render_argv(slow_scene, out), str(tmp_path))
    time.sleep(delay)
    if proc.poll() is not None:
        pytest.fail(f"the render ended ({proc.returncode}) before {delay} s: the scene is not slow enough")
    check_interrupted(*interrupt(proc))
    assert out.read_bytes() == b"the previous image" and not no_temporaries(tmp_path)


def _wait_for_mapped(proc, library, timeout=60.0):
    """Wait until ``library`` is mapped into the process (it is importing it now)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            with open(f"/proc/{proc.pid}/maps") as f:
                if library in f.read():
                    return
        except OSError:
            pass
        time.sleep(0.002)
    pytest.fail(f"{library} was never loaded")


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs /proc")
def test_ctrl_c_during_the_start_up_imports(slow_scene, tmp_path):
    proc = start(render_argv(slow_scene, tmp_path / "out.png"), str(tmp_path))
    _wait_for_mapped(proc, "_multiarray_umath")  # numpy is being imported: numba, trimesh ... still to come
    check_interrupted(*interrupt(proc))
    assert os.listdir(tmp_path) == []


def _run_probe_until(marker, argv, cwd, env=None):
    probe = os.path.join(cwd, "raycast_probe.py")
    with open(probe, "w") as f:
        f.write(PROBE)
    proc = start([sys.executable, probe, *argv], cwd, env)
    seen = b""
    deadline = time.monotonic() + 120
    while marker.encode() not in seen:
        chunk = os.read(proc.stderr.fileno(), 4096)
        if not chunk or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"{marker} never came; stderr:\n{seen.decode(errors='replace')}")
        seen += chunk
    code, err = interrupt(proc)
    return code, seen.decode("utf-8", "replace") + err


def test_ctrl_c_while_a_mesh_loads(big_mesh, tmp_path):
    out = tmp_path / "out.png"
    code, err = _run_probe_until("LOADING", ["render", big_mesh, "-o", str(out)], str(tmp_path))
    check_interrupted(code, err, MARKERS)
    assert not out.exists() and not no_temporaries(tmp_path)


def test_ctrl_c_is_not_lost_in_a_library_that_catches_base_exception(slow_scene, tmp_path):
    # trimesh wraps its optional imports and parts of its loaders in ``except
    # BaseException``: a KeyboardInterrupt raised there would vanish and the command run on.
    out = tmp_path / "out.png"
    code, err = _run_probe_until("SWALLOWING", ["render", slow_scene, "-o", str(out)], str(tmp_path),
                                 env={"PROBE_SWALLOW": "1"})
    check_interrupted(code, err, MARKERS)
    assert not out.exists()


def test_ctrl_c_while_rendering(slow_scene, tmp_path):
    out = tmp_path / "out.png"
    out.write_bytes(b"the previous image")
    code, err = _run_probe_until("RENDERING", ["render", slow_scene, "-o", str(out), "--width", "2400",
                                               "--height", "1800"], str(tmp_path))
    check_interrupted(code, err, MARKERS)
    assert out.read_bytes() == b"the previous image" and not no_temporaries(tmp_path)


@pytest.mark.parametrize("ext", ["png", "npy"])
def test_ctrl_c_while_saving_keeps_the_old_file_and_leaves_no_temporary(slow_scene, tmp_path, ext):
    out = tmp_path / f"out.{ext}"
    out.write_bytes(b"the previous image")
    code, err = _run_probe_until("SAVING", ["render", slow_scene, "-o", str(out), "--width", "64", "--height", "48"],
                                 str(tmp_path))
    check_interrupted(code, err, MARKERS)
    assert out.read_bytes() == b"the previous image"
    assert sorted(os.listdir(tmp_path)) == ["out." + ext, "raycast_probe.py"]


def test_python_m_raycaster_once_running(slow_scene, tmp_path):
    out = tmp_path / "out.png"
    proc = start([sys.executable, "-m", "raycaster", *render_argv(slow_scene, out)[1:]], str(tmp_path))
    time.sleep(2.0)  # past the import of the package, which Python does before running __main__
    if proc.poll() is not None:
        pytest.fail(f"the render ended ({proc.returncode}) before 2 s: the scene is not slow enough")
    check_interrupted(*interrupt(proc))
    assert not out.exists() and not no_temporaries(tmp_path)


# -------------------------------------------------------------------------- viewer


@pytest.mark.parametrize("when", ["loading", "window"])
def test_ctrl_c_in_the_viewer(display, slow_scene, big_mesh, tmp_path, when):
    from gui.xserver import find_window

    scene = big_mesh if when == "loading" else slow_scene
    proc = start([SCRIPT, scene, "--width", "320", "--height", "200"], str(tmp_path), env={"DISPLAY": display})
    if when == "loading":
        _wait_for_mapped(proc, "_multiarray_umath")
        time.sleep(0.5)  # into the imports and the mesh's parsing, before any window
    else:
        find_window(display, "raycast view", timeout=60)  # the window is up, the image refining
    check_interrupted(*interrupt(proc))
    assert os.listdir(tmp_path) == []
