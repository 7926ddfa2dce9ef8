"""A first run says that it compiles: ``raycast render`` prints one notice on a cold
kernel cache and nothing on a warm one; compile episodes are seen through numba's
events; the progressive renderer's figures leave compile time out and its progress is
0 until rays are traced."""
import os
import shutil
import subprocess
import sys
import threading
import time

import numpy as np
from conftest import ROOT
from numba import njit
from numba.core import event

from raycaster import Camera, ProgressiveRenderer, Scene, compiling
from raycaster.render import View
from raycaster.shapes import Sphere

SCENE = """camera 0 0 5  0 0 -1  0 1 0  0.5  0.01 100
material 0.1 0.1 0.1  0.8 0.3 0.2  0.2 0.2 0.2  0 0 0  0 0 0  10 1 0
point_light 1 1 1  2 2 3  1 0 0
sphere 0  0 0 0  1
"""


def _render(src, env, out):
    return subprocess.run([sys.executable, "-m", "raycaster", "render", str(src.parent / "one.scn"), "-o", str(out),
                           "--width", "16", "--height", "12"], env=env, cwd=str(src.parent), capture_output=True,
                          text=True, timeout=600)


def test_a_cold_cache_prints_the_notice_once_and_a_warm_one_nothing(tmp_path):
    # A copy of the package with no __pycache__ of its own and an empty NUMBA_CACHE_DIR:
    # every kernel is compiled by the first run (numba caches beside the copy's sources
    # or in the cache folder) and loaded from the cache by the second.
    src = tmp_path / "site"
    shutil.copytree(os.path.join(ROOT, "raycaster"), src / "raycaster",
                    ignore=shutil.ignore_patterns("__pycache__", "tools"))
    (tmp_path / "site" / "one.scn").write_text(SCENE)
    env = dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    cold = _render(src / "raycaster", env, tmp_path / "cold.png")
    assert cold.returncode == 0, cold.stderr
    assert cold.stderr.splitlines() == [f"raycast: notice: {compiling.notice('shapes')}"], cold.stderr
    assert "compiling the kernels for this scene, first run only (about " in cold.stderr
    assert len(list((tmp_path / "cache").glob("raycast-compiled-*"))) == 1  # the shared callees are cached
    warm = _render(src / "raycaster", env, tmp_path / "warm.png")
    assert warm.returncode == 0, warm.stderr
    assert warm.stderr == ""
    assert (tmp_path / "warm.png").read_bytes() == (tmp_path / "cold.png").read_bytes()


def test_the_command_line_is_read_and_the_second_process_started_before_numba_loads():
    """The entry point decides where a command goes and starts a first run's second
    compiling process (``kernels.ahead``) before numba is imported: reading the command
    line needs neither numba nor the kernels, nor does the module that starts it."""
    code = ("import sys, app.cli\n"
            "r = app.cli.route(['render', 'x.scn', '-o', 'x.png', '--accel', 'bvh', '--mode', 'depth'])\n"
            "assert r.to == 'core', r\n"
            "import raycaster.kernels.ahead\n"
            "print(sorted(m for m in ('numba', 'llvmlite', 'raycaster.kernels.jit') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["[]"]


def test_the_marker_decides_whether_a_second_process_starts(tmp_path, monkeypatch):
    """``ahead.start`` starts a process where the marker of this package's cached kernels
    is absent (a cold cache) and none where it is present; the process is ended and its
    folder removed when it is taken over and stopped."""
    from raycaster.kernels import ahead

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    assert not ahead.marked()
    assert ahead.start("raycaster.tracer:ahead_calls")
    assert not ahead.start("raycaster.tracer:ahead_calls")  # one at a time
    spawned = ahead.take()
    assert ahead.take() is None
    child, folder = spawned
    assert child.poll() is None and os.path.isdir(folder)
    ahead.stop(spawned)
    assert child.poll() is not None and not os.path.exists(folder)
    ahead.mark()
    assert ahead.marked() and len(list(tmp_path.glob("raycast-compiled-*"))) == 1
    assert not ahead.start("raycaster.tracer:ahead_calls") and ahead.take() is None


def first_list():
    """A short list for the second process (``--first``): one small kernel."""
    from raycaster.kernels import colour

    return [(colour.u8, (0.5,))]


def test_the_second_process_compiles_its_first_list_and_ends_when_its_parent_is_gone(tmp_path):
    """Started with ``--first``, the second process compiles that list before it is
    sent any (its result in its folder under the job's key); its stdin closing before a
    final list means nobody waits for it: it ends and removes its folder."""
    from raycaster.kernels import colour, precompile
    from raycaster.tracer import ahead_calls

    env = dict(os.environ, PYTHONPATH=os.pathsep.join([ROOT, os.path.join(ROOT, "tests")]))
    folder = tmp_path / "second"
    folder.mkdir()
    env["NUMBA_CACHE_DIR"] = str(folder)
    child = subprocess.Popen([sys.executable, "-m", "raycaster.kernels.precompile", "--first",
                              "test_compiling:first_list"], stdin=subprocess.PIPE, env=env, cwd=ROOT)
    result = folder / (precompile._RESULT % precompile._key((colour.u8, precompile._signatures(first_list())[0][1])))
    deadline = time.monotonic() + 300
    while not result.exists() and child.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert result.exists() and child.poll() is None  # compiled, and waiting for a list
    child.stdin.close()
    assert child.wait(timeout=60) == 0
    assert not folder.exists()
    # sent a final list of many jobs, then its parent gone: it stops after the job in hand
    folder.mkdir()
    child = subprocess.Popen([sys.executable, "-m", "raycaster.kernels.precompile"], stdin=subprocess.PIPE,
                             env=env, cwd=ROOT)
    jobs = precompile._signatures(ahead_calls())
    child.stdin.write(precompile._message(jobs, True))
    child.stdin.flush()
    deadline = time.monotonic() + 300
    while not list(folder.glob("claim-*")) and time.monotonic() < deadline:
        time.sleep(0.01)
    child.stdin.close()
    assert child.wait(timeout=120) == 0
    assert not folder.exists()


def test_the_notice_names_the_kind_of_scene():
    assert compiling.scene_kind(Scene([Sphere((0, 0, 0), 1.0)])) == "shapes"
    assert compiling.notice("meshes").endswith(f"(about {compiling.TYPICAL_SECONDS['meshes']:.0f} s)")
    assert compiling.notice("both").endswith(f"(about {compiling.TYPICAL_SECONDS['both']:.0f} s)")


def test_an_episode_is_seen_once_from_its_first_compile_to_its_last():
    calls = []

    def seen():
        calls.append(compiling.compiling_for())

    compiling.on_start(seen)
    try:
        before = compiling.seconds()

        @njit  # not cached: compiled here, whatever the cache holds
        def inner(x):
            return x + 1.0

        @njit
        def outer(x):
            return inner(x) * 2.0  # compiles inner inside outer's compile: one episode

        assert outer(1.0) == 4.0
        assert len(calls) == 1 and calls[0] is not None and calls[0] < 1.0
        assert compiling.compiling_for() is None
        took = compiling.seconds() - before
        assert took > 0 and calls[0] < took
        assert compiling.seconds() == before + took  # no compile in progress: the total stands still
        assert outer(2.0) == 6.0  # compiled already: no episode
        assert len(calls) == 1
    finally:
        compiling.remove(seen)


def _fake_compile(seconds):
    """A compile episode of ``seconds`` as numba announces one (no code compiled)."""
    event.broadcast(event.Event("numba:compile", event.EventStatus.START))
    time.sleep(seconds)
    event.broadcast(event.Event("numba:compile", event.EventStatus.END))


def test_the_notice_is_printed_once_and_only_within_its_block(capsys):
    compiling.watch()
    _fake_compile(0.0)  # before the block: nothing
    with compiling.announced("meshes"):
        assert capsys.readouterr().err == ""  # no compile yet: nothing
        _fake_compile(0.0)
        _fake_compile(0.0)  # a second episode: still the one line
    _fake_compile(0.0)  # after the block: nothing
    assert capsys.readouterr().err == f"raycast: notice: {compiling.notice('meshes')}\n"


def test_progress_is_zero_until_rays_and_the_figures_leave_compile_time_out():
    # A small sphere in a large image: most 64×64 tiles are empty and filled without a
    # ray, which must not show as progress; the tracing waits while a compile runs.
    compiling.watch()
    scene = Scene([Sphere((0, 0, 0), 0.3)])
    cam = Camera((0, 0, 5), (0, 0, -1), (0, 1, 0), 0.5)
    W, H = 512, 384
    tracer_class = type(View(scene, cam, W, H).tracer)
    go = threading.Event()
    traced = tracer_class.trace_lattices

    def held(tracer, lats):
        go.wait(30)
        return traced(tracer, lats)

    tracer_class.trace_lattices = held
    try:
        with ProgressiveRenderer(scene, cam, W, H) as pr:
            st = pr.stats
            assert pr._g.empty_pixels > W * H // 2  # the case this is about
            assert st.rays == 0 and st.fraction == 0.0
            t0 = time.perf_counter()
            _fake_compile(0.6)
            go.set()
            assert pr.wait(60)
            wall = time.perf_counter() - t0
            st = pr.stats
    finally:
        tracer_class.trace_lattices = traced
    assert st.done and st.fraction == 1.0 and st.rays > 0
    assert 0.6 <= st.compile_seconds < wall
    assert st.finished_seconds <= wall - 0.6 + 0.05
    assert st.first_frame_seconds <= st.finished_seconds
    assert np.isclose(st.rays_per_second, st.rays / st.finished_seconds)


_ENDING = """
import gc, sys
from raycaster import compiling
from raycaster.interrupts import ending
from numba.core import event
compiling.watch()
if sys.argv[1] == "compiling":  # a compile that another thread is in the middle of
    event.broadcast(event.Event("numba:compile", event.EventStatus.START))
print("done", end="")  # unflushed: must reach the pipe all the same
ending(3)
print(gc.get_freeze_count() > 0, end="")
sys.exit(0)
"""


def test_an_ending_process_skips_the_shutdown_collections_and_never_waits_for_a_compile():
    env = dict(os.environ, PYTHONPATH=ROOT)
    for case, status, out in (("idle", 0, "doneTrue"), ("compiling", 3, "done")):
        r = subprocess.run([sys.executable, "-c", _ENDING, case], env=env, capture_output=True, text=True,
                           timeout=120)
        assert (r.returncode, r.stdout) == (status, out), (case, r.returncode, r.stdout, r.stderr)
