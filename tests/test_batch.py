"""``raycast batch`` and ``raycaster.batch``: every array of every view equals
``raycaster.render`` bit for bit; the pinhole arrays agree with an independent
projection; a re-run renders exactly the views not done; the store is refused when it
was made otherwise; a bad scene, Ctrl-C, a killed worker and an existing scheduler.

Images are small (32×24 and the like) and clusters few: processes only where a test
needs them (a killed worker, Ctrl-C reaching a process group). Every subprocess and
cluster is bounded by a timeout and ended.
"""
import json
import logging
import math
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import trimesh

zarr = pytest.importorskip("zarr")
distributed = pytest.importorskip("distributed")

import raycaster  # noqa: E402
from raycaster import batch  # noqa: E402
from raycaster.batch import work  # noqa: E402
from raycaster.userio import CliError  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
SCRIPT = os.path.join(os.path.dirname(sys.executable), "raycast")
W, H = 32, 24
ALL_MODES = ["shaded", "flat", "normals", "depth", "ids", "uv"]

SCN = """
camera 0 1 6  0 -0.1 -1  0 1 0  0.5  0.01 100
material 0.1 0.1 0.1  0.7 0.3 0.2  0.4 0.4 0.4  0 0 0  0 0 0  20 1 0
point_light 1 1 1  3 4 5  1 0 0
plane -1  0 -1 0  0 1 0
sphere 0  0 0 0  1
box 0  1.2 -1 -0.5  2 0.2 0.5
"""
BAD = "sphere -1  0 0 0  1\nspehre 1 2 3\n"


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    """A mesh (Embree's path), a .scn of analytic shapes with a shadow-casting light,
    and a scene with a typo."""
    d = tmp_path_factory.mktemp("scenes")
    mesh = d / "ball.ply"
    trimesh.creation.icosphere(2).export(mesh)
    scn = d / "shapes.scn"
    scn.write_text(SCN)
    bad = d / "bad.scn"
    bad.write_text(BAD)
    return {"mesh": str(mesh), "scn": str(scn), "bad": str(bad)}


def expected(scene, cam, mode, width=W, height=H, **options):
    """The array ``render`` gives for the store's array of ``mode``."""
    r = raycaster.render(scene, cam, width, height, mode, **options)
    return {"shaded": r.rgb, "flat": r.array(), "normals": r.array(), "depth": r.t, "ids": r.ids,
            "uv": r.array()}[mode]


ARRAY = {"shaded": "rgb", "flat": "flat", "normals": "normals", "depth": "depth", "ids": "ids", "uv": "uv"}


def check_views(out, files, views=None, **options):
    """Every done view (or those of ``views``) of the store equals render's, per mode."""
    g = zarr.open_group(out, mode="r")
    recorded = g.attrs["raycast_batch"]["options"]
    modes, size = recorded["modes"], (recorded["width"], recorded["height"])
    done = g["done"][...]
    for s, path in enumerate(files):
        if not done[s].any():
            continue
        scene = raycaster.load_scene(path)
        for v in range(done.shape[1]) if views is None else views:
            if not done[s, v]:
                continue
            cam = batch.camera_of(g["cameras"][s, v])
            for mode in modes:
                got = g[ARRAY[mode]][s, v]
                want = expected(scene, cam, mode, *size, **options)
                same = np.array_equal(got, want, equal_nan=got.dtype.kind == "f")  # uv: NaN where none
                assert got.dtype == want.dtype and same, (path, v, mode)


def run_cli(args, timeout=120, **kw):
    return subprocess.run([SCRIPT, "batch", *args], capture_output=True, text=True, timeout=timeout, **kw)


needs_script = pytest.mark.skipif(not os.path.exists(SCRIPT), reason="the raycast script is not installed")


# ----------------------------------------------------------------------- the package
def test_import_raycaster_loads_neither_dask_nor_zarr():
    code = ("import sys, raycaster, raycaster.cli\n"
            "[getattr(raycaster, name) for name in raycaster.__all__]\n"
            "raycaster.cli.build_parser()\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed', 'zarr')\n"
            "             or m.startswith('raycaster.batch')))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


@pytest.mark.parametrize("blocked, argv", [("zarr", []), ("distributed", ["--workers", "2"])])
def test_without_the_extra_batch_says_what_to_install(scenes, tmp_path, blocked, argv):
    code = (f"import sys; sys.modules[{blocked!r}] = None\n"
            "from raycaster.cli import run\n"
            f"sys.exit(run(['batch', {scenes['mesh']!r}, '--out', {str(tmp_path / 'o.zarr')!r}, *{argv!r}]))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and blocked in lines[0] and "pip install 'raycaster[batch]'" in lines[0], r.stderr


# ------------------------------------------------------------------------ the arrays
def test_every_array_of_every_view_equals_render_bit_for_bit(scenes, tmp_path):
    out = str(tmp_path / "all.zarr")
    files = [scenes["mesh"], scenes["scn"]]
    s = batch.run(files, out, width=W, height=H, modes=ALL_MODES, views=3, elevation=25.0, views_per_task=2)
    assert s.failed == {} and sorted(s.written) == [(a, b) for a in range(2) for b in range(3)]
    g = zarr.open_group(out, mode="r")
    assert g["done"][...].all()
    check_views(out, files)
    # the layout: leading axes (scene, view), one view per chunk, named axes
    for name, dtype, tail in [("rgb", "uint8", (H, W, 3)), ("flat", "float32", (H, W, 3)),
                              ("normals", "float32", (H, W, 3)), ("depth", "float64", (H, W)),
                              ("zdepth", "float32", (H, W)), ("ids", "int32", (H, W)),
                              ("cameras", "float64", (10,)), ("intrinsics", "float64", (3, 3)),
                              ("world_to_camera", "float64", (4, 4)), ("done", "bool", ())]:
        a = g[name]
        assert a.shape == (2, 3) + tail and a.dtype == np.dtype(dtype) and a.chunks == (1, 1) + tail, name
        assert a.metadata.dimension_names[:2] == ("scene", "view"), name
    rec = g.attrs["raycast_batch"]
    assert rec["files"] == files and rec["version"] == raycaster.__version__
    assert rec["options"]["modes"] == ALL_MODES and rec["options"]["width"] == W


def test_options_reach_the_renders(scenes, tmp_path):
    out = str(tmp_path / "opts.zarr")
    files = [scenes["scn"]]
    batch.run(files, out, width=W, height=H, modes=["shaded"], views=2, shadows=False, accel="bvh")
    check_views(out, files, shadows=False, accel="bvh")
    with_shadows = expected(raycaster.load_scene(files[0]),
                            batch.camera_of(zarr.open_group(out)["cameras"][0, 0]), "shaded")
    assert not np.array_equal(zarr.open_group(out)["rgb"][0, 0], with_shadows)  # the option made a difference


def test_a_turntable_is_fitted_as_a_bare_meshs_default_camera(scenes):
    scene = raycaster.load_scene(scenes["mesh"])
    rows = batch.turntable(scene.centre, scene.radius, 6, 0.0, 64, 48)
    default = scene.default_camera(64, 48)
    assert rows[0, 9] == default.half_angle
    np.testing.assert_allclose(np.linalg.norm(rows[0, 0:3] - scene.centre), np.linalg.norm(default.eye - scene.centre),
                               rtol=1e-12)
    np.testing.assert_array_equal(rows[0, 3:6], [-0.0, -0.0, -1.0])  # view 0 from the +z side
    # every view at the same distance from the centre, towards it
    dist = np.linalg.norm(rows[:, 0:3] - scene.centre, axis=1)
    np.testing.assert_allclose(dist, dist[0], rtol=1e-12)
    np.testing.assert_allclose(rows[:, 3:6] * dist[:, None], scene.centre - rows[:, 0:3], atol=1e-9)


def test_zdepth_intrinsics_and_world_to_camera_agree_with_an_independent_projection(scenes, tmp_path):
    out = str(tmp_path / "proj.zarr")
    batch.run([scenes["scn"]], out, width=W, height=H, modes=["depth"], views=2, elevation=30.0)
    g = zarr.open_group(out, mode="r")
    jj, ii = np.mgrid[0:H, 0:W]
    for v in range(2):
        row = g["cameras"][0, v]
        eye, towards, up, half = row[0:3], row[3:6], row[6:9], row[9]
        # the camera basis and ray directions written out from the scene format's rule, not the package's code
        w = towards / np.linalg.norm(towards)
        r = np.cross(w, up)
        r /= np.linalg.norm(r)
        u = np.cross(r, w)
        tx = math.tan(half)
        a = (2 * (ii + 0.5) / W - 1) * tx
        b = (1 - 2 * (jj + 0.5) / H) * tx * H / W
        d = w + a[..., None] * r + b[..., None] * u
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        t = g["depth"][0, v]
        hit = np.isfinite(t)
        assert hit.sum() > 50
        p = eye + t[hit][:, None] * d[hit]
        np.testing.assert_allclose(g["zdepth"][0, v][hit], (p - eye) @ w, rtol=1e-6)
        assert np.all(np.isinf(g["zdepth"][0, v][~hit]))
        M, K = g["world_to_camera"][0, v], g["intrinsics"][0, v]
        cam = (M[:3, :3] @ p.T).T + M[:3, 3]
        np.testing.assert_allclose(M[3], [0, 0, 0, 1])
        np.testing.assert_allclose(cam[:, 2], (p - eye) @ w, rtol=1e-9)  # z along towards
        uvz = (K @ cam.T).T
        np.testing.assert_allclose(uvz[:, 0] / uvz[:, 2], ii[hit], atol=1e-6)  # pixel centres at whole numbers
        np.testing.assert_allclose(uvz[:, 1] / uvz[:, 2], jj[hit], atol=1e-6)  # rows downwards


def test_cameras_from_a_json_file(scenes, tmp_path):
    cams = [{"eye": [0, 0, 4], "towards": [0, 0, -1], "up": [0, 1, 0], "half_angle": 0.4},
            {"eye": [3, 1, 0], "towards": [-1, -0.3, 0], "up": [0, 1, 0], "half_angle": 0.7}]
    path = tmp_path / "cams.json"
    path.write_text(json.dumps(cams))
    out = str(tmp_path / "json.zarr")
    files = [scenes["mesh"], scenes["scn"]]
    batch.run(files, out, width=W, height=H, modes=["ids"], cameras=str(path))
    g = zarr.open_group(out, mode="r")
    for s in range(2):
        for v, c in enumerate(cams):
            assert list(g["cameras"][s, v]) == [*c["eye"], *c["towards"], *c["up"], c["half_angle"]]
    check_views(out, files)


@pytest.mark.parametrize("text, needle", [
    ("{}", "non-empty list"), ("[{\"eye\": [0, 0, 1]}]", "camera 0: expected the keys"),
    ('[{"eye": [0, 0, 1], "towards": [0, 0, -1], "up": [0, 0, 1], "half_angle": 0.5}]', "camera 0: camera up"),
    ('[{"eye": [0, 0, 1], "towards": [0, 0, -1], "up": [0, 1, 0], "half_angle": 2}]', "camera 0: camera half-angle"),
    ("[1, 2", "not JSON")])
def test_a_bad_cameras_file_is_one_line_naming_it(tmp_path, text, needle):
    path = tmp_path / "cams.json"
    path.write_text(text)
    with pytest.raises(CliError) as e:
        batch.read_cameras(str(path))
    assert str(path) in str(e.value) and needle in str(e.value) and "\n" not in str(e.value)


# ------------------------------------------------------------------- resume, refusal
def test_a_rerun_renders_exactly_the_views_whose_done_flag_was_cleared(scenes, tmp_path, monkeypatch):
    out = str(tmp_path / "resume.zarr")
    files = [scenes["mesh"], scenes["scn"]]
    options = dict(width=W, height=H, modes=["shaded", "depth"], views=5, views_per_task=3)
    writes = []
    monkeypatch.setattr(work, "view_written", lambda s, v: writes.append((s, v)))
    batch.run(files, out, **options)
    assert sorted(writes) == [(s, v) for s in range(2) for v in range(5)]
    g = zarr.open_group(out, mode="r+")
    cleared = [(0, 1), (0, 4), (1, 0), (1, 3)]
    for s, v in cleared:
        g["done"][s, v] = False
        g["rgb"][s, v] = 0  # what a worker killed half-way could leave
    writes.clear()
    summary = batch.run(files, out, **options)
    assert sorted(writes) == cleared and sorted(summary.written) == cleared and summary.already == 6
    check_views(out, files)
    writes.clear()
    assert batch.run(files, out, **options).written == [] and writes == []


def test_the_store_is_refused_when_it_was_made_otherwise(scenes, tmp_path):
    out = str(tmp_path / "made.zarr")
    files = [scenes["mesh"]]
    batch.run(files, out, width=W, height=H, views=2)
    before = sorted(os.listdir(out))
    for change, needle in [({"width": W + 2}, "another width (32, not 34)"), ({"modes": ["depth"]}, "modes"),
                           ({"views": 3}, "cameras"), ({"shadows": False}, "shadows"),
                           ({"files": [scenes["scn"]]}, "other input files")]:
        args = {"files": files, "width": W, "height": H, "views": 2, **change}
        with pytest.raises(CliError) as e:
            batch.run(args.pop("files"), out, **args)
        assert needle in str(e.value) and out in str(e.value), str(e.value)
    assert sorted(os.listdir(out)) == before
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(CliError, match="not a store made by raycast batch"):
        batch.run(files, str(other), width=W, height=H)
    plain = zarr.open_group(str(tmp_path / "plain.zarr"), mode="w")
    plain.attrs["x"] = 1
    with pytest.raises(CliError, match="not a store made by raycast batch"):
        batch.run(files, str(tmp_path / "plain.zarr"), width=W, height=H)
    assert sorted(os.listdir(other)) == ["notes.txt"]


@needs_script
def test_the_cli_refuses_a_store_of_other_options_in_one_line(scenes, tmp_path):
    out = str(tmp_path / "cli.zarr")
    r = run_cli([scenes["mesh"], "--out", out, "--width", "16", "--height", "12", "--views", "1"])
    assert r.returncode == 0, r.stderr
    assert r.stderr.strip().splitlines()[-1].startswith("raycast: 1 views of 1 scenes written to")
    r = run_cli([scenes["mesh"], "--out", out, "--width", "16", "--height", "12", "--views", "1", "--no-shadows"])
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "another shadows" in r.stderr, r.stderr


# -------------------------------------------------------------------- what goes wrong
@needs_script
def test_a_bad_scene_among_good_ones_is_one_line_and_exit_2(scenes, tmp_path):
    out = str(tmp_path / "bad.zarr")
    files = [scenes["mesh"], scenes["bad"], scenes["scn"]]
    r = run_cli([*files, "--out", out, "--width", str(W), "--height", str(H), "--views", "3",
                 "--views-per-task", "1"])
    assert r.returncode == 2, r.stderr
    errors = [x for x in r.stderr.splitlines() if x.startswith("raycast: error:")]
    assert len(errors) == 1 and "bad.scn:2" in errors[0] and "spehre" in errors[0], r.stderr
    assert "Traceback" not in r.stderr
    done = zarr.open_group(out, mode="r")["done"][...]
    assert done[0].all() and not done[1].any() and done[2].all()
    check_views(out, files)


def wait_for(predicate, proc=None, timeout=90.0, what="the condition"):
    end = time.monotonic() + timeout
    while not predicate():
        if proc is not None and proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"the process ended first ({proc.returncode}) before {what}: {err.decode(errors='replace')}")
        if time.monotonic() > end:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.01)


def done_count(out: str) -> int:
    folder = os.path.join(out, "done", "c")
    return sum(len(files) for _, _, files in os.walk(folder)) if os.path.isdir(folder) else 0


@needs_script
@pytest.mark.parametrize("argv", [[], ["--workers", "2"]], ids=["in-process", "workers"])
def test_ctrl_c_is_one_line_exit_130_and_keeps_what_is_done(scenes, tmp_path, argv):
    out = str(tmp_path / "int.zarr")
    views = 2000
    # its own session: SIGINT goes to the whole process group, as a terminal's Ctrl-C does
    proc = subprocess.Popen([SCRIPT, "batch", scenes["mesh"], "--out", out, "--width", "48", "--height", "36",
                             "--views", str(views), "--views-per-task", "4", *argv],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        wait_for(lambda: done_count(out) >= 2, proc, what="two views done")
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        err = err.decode(errors="replace")
        assert proc.returncode == 130, err
        assert err.splitlines() == ["raycast: interrupted"], err
        wait_for(lambda: not _group_alive(proc.pid), timeout=30, what="every process of the run to end")
    finally:
        if _group_alive(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    done = zarr.open_group(out, mode="r")["done"][...]
    assert 2 <= done.sum() < views
    check_views(out, [scenes["mesh"]], views=list(np.flatnonzero(done[0])[:3]))


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # a zombie leader (not yet reaped) still counts; look for live members in /proc
    for pid in os.listdir("/proc"):
        if pid.isdigit():
            try:
                with open(f"/proc/{pid}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                return True
    return False


# ---------------------------------------------------------------------------- dask
@pytest.fixture
def cluster(request):
    """A LocalCluster of ``request.param`` = (workers, processes), closed afterwards."""
    n, processes = request.param
    c = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=processes, protocol="tcp://",
                                 host="127.0.0.1", dashboard_address=":0", worker_dashboard_address=":0",
                                 silence_logs=logging.ERROR)
    try:
        yield c
    finally:
        c.close(timeout=30)


@needs_script
@pytest.mark.parametrize("cluster", [(1, False)], indirect=True)
def test_scheduler_runs_on_an_existing_cluster(scenes, tmp_path, cluster):
    out = str(tmp_path / "sched.zarr")
    files = [scenes["mesh"], scenes["scn"]]
    r = run_cli([*files, "--out", out, "--width", str(W), "--height", str(H), "--views", "3", "--mode", "shaded",
                 "--mode", "normals", "--scheduler", cluster.scheduler_address])
    assert r.returncode == 0, r.stderr
    assert zarr.open_group(out, mode="r")["done"][...].all()
    check_views(out, files)


def test_an_unreachable_scheduler_is_one_line(scenes, tmp_path, monkeypatch):
    from raycaster.batch import runner

    monkeypatch.setattr(runner, "CONNECT_TIMEOUT", 2.0)
    with pytest.raises(CliError, match="--scheduler tcp://127.0.0.1:9: cannot use it"):
        batch.run([scenes["mesh"]], str(tmp_path / "x.zarr"), width=W, height=H, scheduler="tcp://127.0.0.1:9")


@pytest.mark.parametrize("cluster", [(2, True)], indirect=True)
def test_a_worker_killed_mid_run_loses_nothing_and_writes_nothing_twice(scenes, tmp_path, cluster):
    from batch_hooks import LogWrites

    log = tmp_path / "writes.log"
    out = str(tmp_path / "kill.zarr")
    files = [scenes["mesh"], scenes["scn"]]
    with distributed.Client(cluster, timeout=60) as client:
        client.register_plugin(LogWrites(str(log)))
        result, failure = [], []

        def go():
            try:
                result.append(batch.run(files, out, width=96, height=72, modes=["shaded", "depth"], views=40,
                                        views_per_task=2, scheduler=cluster.scheduler_address))
            except BaseException as exc:  # noqa: B036 - reported by the test's thread below
                failure.append(exc)

        th = threading.Thread(target=go, daemon=True)
        th.start()

        def lines():
            return log.read_text().splitlines() if log.exists() else []

        wait_for(lambda: len(lines()) >= 4 or not th.is_alive(), what="four views written")
        victim = int(lines()[-1].split()[2])  # a worker that is writing views
        os.kill(victim, signal.SIGKILL)
        at_kill = len(lines())
        th.join(timeout=240)
        assert not th.is_alive(), "the run did not finish"
    assert not failure, failure
    summary = result[0]
    assert summary.failed == {}
    written = [tuple(map(int, x.split()[:2])) for x in lines()]
    assert len(written) > at_kill and any(int(x.split()[2]) != victim for x in lines()[at_kill:])
    assert sorted(written) == [(s, v) for s in range(2) for v in range(40)]  # each view once
    g = zarr.open_group(out, mode="r")
    assert g["done"][...].all()
    # every view equals render (a view the victim had half written was written again)
    for s, path in enumerate(files):
        scene = raycaster.load_scene(path)
        for v in range(40):
            r = raycaster.render(scene, batch.camera_of(g["cameras"][s, v]), 96, 72, "shaded")
            assert np.array_equal(g["rgb"][s, v], r.rgb) and np.array_equal(g["depth"][s, v], r.t), (s, v)


@needs_script
def test_workers_give_the_same_store_as_one_process(scenes, tmp_path):
    files = [scenes["mesh"], scenes["scn"]]
    outs = [str(tmp_path / "one.zarr"), str(tmp_path / "two.zarr")]
    common = [*files, "--width", str(W), "--height", str(H), "--views", "4", "--mode", "depth", "--mode", "ids"]
    for out, argv in zip(outs, [[], ["--workers", "2"]], strict=True):
        r = run_cli([*common, "--out", out, *argv], timeout=180)
        assert r.returncode == 0, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr  # the summary line alone
    a, b = (zarr.open_group(o, mode="r") for o in outs)
    for name in ("depth", "zdepth", "ids", "cameras", "intrinsics", "world_to_camera", "done"):
        assert np.array_equal(a[name][...], b[name][...], equal_nan=True), name



_QUIET = """
import json, logging, sys
import distributed  # noqa: F401 - its logging set up, as by the run
from raycaster import batch
from raycaster.batch import runner
def levels():
    return [h.level for h in logging.getLogger("distributed").handlers if isinstance(h, logging.StreamHandler)]
seen, close = [], runner._close_local_cluster
def closing(cluster):
    close(cluster)
    seen.append(levels())
runner._close_local_cluster = closing
before = levels()
batch.run([sys.argv[1]], sys.argv[2], width=16, height=12, modes=["depth"], views=1, workers=1)
print(json.dumps({"before": before, "closed": seen, "after": levels(), "error": logging.ERROR}))
"""


def test_distributed_stays_quiet_until_a_local_clusters_run_is_over(scenes, tmp_path):
    """A local cluster silences distributed's log handlers only until its close returns;
    the run keeps them at ERROR to its end (so a comm closing late prints nothing), and
    leaves them as they were."""
    import json
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", _QUIET, scenes["mesh"], str(tmp_path / "q.zarr")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout.splitlines()[-1])
    assert got["before"] and all(level < got["error"] for level in got["before"])  # distributed logs info
    assert got["closed"] and all(level == got["error"] for level in got["closed"][0])
    assert got["after"] == got["before"]
