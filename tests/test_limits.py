"""The limits on what a caller or a user can ask for: image sizes (checked before anything
is allocated, against named constants and the memory the process can have), the API's
argument checks, the bench's memory limit under a tighter ulimit, and a renderer's
threads once it is garbage-collected."""
import gc
import resource
import subprocess
import sys
import time
import weakref

import numpy as np
import pytest

from raycaster import Camera, ProgressiveRenderer, Scene, View, render
from raycaster.limits import BYTES_PER_PIXEL, MAX_IMAGE_PIXELS, MAX_IMAGE_SIDE, ImageTooLarge, image_size
from raycaster.shapes import Sphere

CAM = Camera((0, 0, 5), (0, 0, -1), (0, 1, 0), 0.4)
SCN = """
camera 0 0 5  0 0 -1  0 1 0  0.4  0.01 100
material 0 0 0  0.5 0.25 1  0 0 0  0 0 0  0 0 0  10 1 0
sphere 0  0 0 0  1
"""
GB = 2 ** 30


@pytest.fixture
def scene():
    return Scene([Sphere((0, 0, 0), 1.0)])


@pytest.fixture
def scn(tmp_path):
    p = tmp_path / "one.scn"
    p.write_text(SCN)
    return str(p)


def raycast(*args, limit_bytes=None, **kw):
    """``python -m raycaster ARGS`` in a fresh process, under an address-space limit if given."""
    def cap():
        resource.setrlimit(resource.RLIMIT_AS, (limit_bytes, limit_bytes))

    return subprocess.run([sys.executable, "-m", "raycaster", *args], capture_output=True, text=True, timeout=120,
                          preexec_fn=cap if limit_bytes else None, **kw)


# ------------------------------------------------------------------------- the API
def test_the_limits_are_generous_and_consistent():
    assert MAX_IMAGE_PIXELS >= 10 * 1920 * 1080 and MAX_IMAGE_SIDE >= 16384
    assert MAX_IMAGE_SIDE ** 2 >= MAX_IMAGE_PIXELS  # the pixel count is the binding limit for square images
    assert BYTES_PER_PIXEL >= 3 + 8 + 4 + 12 + 12  # render()'s framebuffers


@pytest.mark.parametrize("bad", [64.7, 64.0, True, np.True_, "64", None, np.float32(8)])
def test_a_size_that_is_not_a_whole_number_is_a_type_error(bad):
    for w, h in ((bad, 8), (8, bad)):
        with pytest.raises(TypeError, match="whole number"):
            image_size(w, h)


@pytest.mark.parametrize("w,h,match", [(0, 5, "at least 1"), (5, -3, "at least 1"),
                                       (MAX_IMAGE_SIDE + 1, 1, "MAX_IMAGE_SIDE"),
                                       (10 ** 23, 1, "MAX_IMAGE_SIDE"),
                                       (MAX_IMAGE_SIDE, MAX_IMAGE_PIXELS // MAX_IMAGE_SIDE + 1, "MAX_IMAGE_PIXELS")])
def test_a_size_out_of_range_is_a_value_error_naming_the_limit(w, h, match):
    with pytest.raises(ValueError, match=match):
        image_size(w, h)


def test_numpy_integers_are_whole_numbers():
    assert image_size(np.int64(7), np.uint16(5)) == (7, 5)
    assert type(image_size(np.int32(3), 2)[0]) is int
    assert image_size(MAX_IMAGE_SIDE, MAX_IMAGE_PIXELS // MAX_IMAGE_SIDE) == (MAX_IMAGE_SIDE, 8192)


@pytest.mark.parametrize("make", [
    lambda s, w, h: View(s, CAM, w, h),
    lambda s, w, h: render(s, CAM, w, h),
    lambda s, w, h: ProgressiveRenderer(s, CAM, w, h).close(),
])
def test_render_view_and_progressive_refuse_bad_sizes_before_allocating(scene, make):
    with pytest.raises(TypeError):
        make(scene, 64.7, 48)
    with pytest.raises(TypeError):
        make(scene, 64, True)
    with pytest.raises(ImageTooLarge):
        make(scene, 100_000, 100_000)  # 80 GB of framebuffers if it got that far
    with pytest.raises(ImageTooLarge):
        make(scene, 10 ** 23, 1)
    make(scene, np.int64(8), np.int32(6))  # numpy integers are accepted


def test_progressive_restart_checks_the_size_and_keeps_the_old_one(scene):
    with ProgressiveRenderer(scene, CAM, 16, 12) as pr:
        with pytest.raises(TypeError):
            pr.restart(width=16.5)
        with pytest.raises(ValueError, match="MAX_IMAGE_PIXELS"):
            pr.restart(width=MAX_IMAGE_SIDE, height=MAX_IMAGE_SIDE)
        assert (pr.width, pr.height) == (16, 12) and pr.wait(60)


# ------------------------------------------------------------------ command line
@pytest.mark.parametrize("size,needle", [
    (("100000", "100000"), "MAX_IMAGE_SIDE"),
    (("99999999999999999999999", "10"), "MAX_IMAGE_SIDE"),
    (("20000", "20000"), "MAX_IMAGE_PIXELS"),
    (("64.7", "10"), "whole number"),
])
def test_huge_sizes_are_one_line_and_exit_2(scn, tmp_path, size, needle):
    out = tmp_path / "x.png"
    r = raycast("render", scn, "-o", str(out), "--width", size[0], "--height", size[1])
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.exists()


def test_an_image_past_the_memory_is_refused_before_it_is_allocated(scn, tmp_path):
    # 15,000 × 15,000 fits the pixel limits but needs ~10 GB: under a 4 GB address space
    # it is a one-line error naming the limit, not a MemoryError traceback or an OOM kill.
    out = tmp_path / "x.png"
    r = raycast("render", scn, "-o", str(out), "--width", "15000", "--height", "15000", limit_bytes=4 * GB)
    assert r.returncode == 2, r.stderr
    line, = r.stderr.strip().splitlines()
    assert "BYTES_PER_PIXEL" in line and "ulimit -v" in line and "15000×15000" in line, line
    assert not out.exists()


def test_a_normal_render_runs_under_a_4gb_address_space(scn, tmp_path):
    out = tmp_path / "x.png"
    r = raycast("render", scn, "-o", str(out), "--width", "320", "--height", "240", limit_bytes=4 * GB)
    assert r.returncode == 0, r.stderr
    assert out.read_bytes().startswith(b"\x89PNG")


# ------------------------------------------------------------------------- bench
def test_the_bench_child_keeps_within_a_tighter_hard_limit():
    # Under ulimit -v below the bench's own 8 GB cap, setrlimit must not try to raise the
    # limit (ValueError in the child's set-up); the child runs under the tighter one.
    code = (
        "import resource, sys\n"
        "resource.setrlimit(resource.RLIMIT_AS, (6 * 2 ** 30, 6 * 2 ** 30))\n"
        "from raycaster.tools.bench.child import CHILD_MEMORY_GB, rows_in_child\n"
        "assert CHILD_MEMORY_GB * 2 ** 30 > 6 * 2 ** 30\n"
        "print(rows_in_child('resource', 'getrlimit(m.RLIMIT_AS)'))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["[6442450944,", "6442450944]"], r.stdout


def test_the_bench_child_still_caps_an_unlimited_process():
    from raycaster.tools.bench.child import rows_in_child

    if resource.getrlimit(resource.RLIMIT_AS)[1] != resource.RLIM_INFINITY:
        pytest.skip("this process runs under an address-space limit already")
    assert rows_in_child("resource", "getrlimit(m.RLIMIT_AS)", limit_gb=5) == [5 * GB, 5 * GB]


# ---------------------------------------------------------------------- threads
def test_a_renderer_that_is_never_closed_ends_its_threads_when_collected(scene):
    pr = ProgressiveRenderer(scene, CAM, 32, 24)
    assert pr.wait(60)
    threads = list(pr._threads)
    assert threads and all(t.is_alive() for t in threads)
    ref = weakref.ref(pr)
    del pr
    deadline = time.monotonic() + 30  # a bound on waiting, not a timing check
    while (ref() is not None or any(t.is_alive() for t in threads)) and time.monotonic() < deadline:
        gc.collect()
        time.sleep(0.05)
    assert ref() is None, "the renderer is still referenced after it was dropped"
    assert not any(t.is_alive() for t in threads), "its worker threads are still running"

