"""`raycast bench`: the quick run's sections, files and same-ray checks, and the
helpers it measures with (against answers computed here)."""
import csv

import numpy as np
import pytest

from raycaster.cli import main
from raycaster.tools import bench


def test_quick_bench_prints_every_section_and_writes_files(tmp_path, capsys):
    out = tmp_path / "bench"
    assert main(["bench", "--quick", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    lines = text.splitlines()
    # the machine first: cores and library versions before any section
    first_section = next(i for i, ln in enumerate(lines) if ln.startswith("## "))
    head = "\n".join(lines[:first_section])
    assert "cores: " in head and "numpy " in head and "embreex " in head
    for title, _ in bench.SECTIONS:
        assert f"## {title}" in text
    assert "## stability (--stability)" in text and "skipped: run with --stability" in text
    # every target is reported plainly, met or missed
    for target in ("raw two-thread embreex", "trimesh intersects_location", "first coarse pass",
                   "within 3 x one sphere"):
        line = next(ln for ln in lines if ln.startswith("target:") and target in ln)
        assert line.endswith("met") or line.endswith("MISSED"), line
    with open(out / "peers.csv") as fh:
        rows = {r["contender"]: r for r in csv.DictReader(fh)}
    raw2 = rows["raw embreex, 2 threads"]
    assert float(raw2["x raw 2 threads"]) == 1.0
    assert float(rows["raycast render (rays+trace+shading)"]["ms"]) > 0
    # trimesh traced the very same rays: it agrees with Embree on every hit and miss
    assert float(rows["trimesh intersects_first"]["hits agree %"]) == 100.0
    for name in ("convergence", "analytic_vs_mesh", "antialiasing", "scaling_meshes", "scaling_images",
                 "scaling_spheres", "work_skipped"):
        assert (out / f"{name}.csv").stat().st_size > 0
    pytest.importorskip("matplotlib")
    for png in ("convergence.png", "analytic_vs_mesh.png", "antialiasing.png", "scaling.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_out_folder_is_a_clear_error(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["bench", "--quick", "--out", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err
    assert str(blocker / "sub") in err and "cannot create" in err


def test_bumpy_sphere_is_closed_and_sized():
    v, f = bench.bumpy_sphere(10_000)
    n = 50  # round(sqrt(10000 / 4))
    assert len(f) == 4 * n * n and len(v) == n * 2 * n + 2
    # closed and consistently wound: every directed edge appears once, reversed once
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    fwd = {tuple(x) for x in e}
    assert len(fwd) == len(e) and all((b, a) in fwd for a, b in fwd)
    # outward: the signed volume is positive and close to the unit sphere's
    tri = v[f]
    vol = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6
    assert 0.9 * 4 / 3 * np.pi < vol < 1.1 * 4 / 3 * np.pi


def test_ratio_is_per_round_median():
    times = {"a": [1.0, 2.0, 10.0], "b": [2.0, 6.0, 20.0]}
    assert bench.ratio(times, "a", "b") == 2.0  # per-round 2, 3, 2 -> median 2
    assert bench.ratio(times, "b", "a") == 0.5


def test_image_error():
    ref = np.zeros((2, 2, 3), np.uint8)
    img = ref.copy()
    img[0, 0] = (3, 0, 0)
    img[1, 1] = (0, 4, 0)
    rmse, wrong = bench.image_error(img, ref)
    assert rmse == pytest.approx(np.sqrt((9 + 16) / 12))
    assert wrong == 0.5


def test_unshared_tessellation_keeps_cap_normals():
    # a square cap (facing +y) and a side face: caps keep the face normal, sides the given one
    v = np.array([[0, 1, 0], [1, 1, 0], [1, 1, 1], [0, 0, 0], [1, 0, 0], [1, 1, 0.0]])
    f = np.array([[0, 2, 1], [3, 4, 5]])
    vv, ff, nn = bench.unshared(v, f, lambda p: np.broadcast_to([0.0, 0.0, -1.0], p.shape), caps=True)
    assert vv.shape == (6, 3) and np.array_equal(ff, [[0, 1, 2], [3, 4, 5]])
    assert np.allclose(nn[:3], [0, 1, 0]) and np.allclose(nn[3:], [0, 0, -1])


def test_rows_in_child_reports_missing_and_failing_calls():
    # a round trip through the child process and JSON
    lines = bench.rows_in_child("raycaster.tools.bench", "machine_lines()")
    assert lines[-1] == bench.machine_lines()[-1]  # the library versions
    with pytest.raises(bench.Skipped, match="no_such_module"):
        bench.rows_in_child("raycaster.no_such_module", "f()")
    with pytest.raises(bench.Skipped, match="has no no_such_function"):
        bench.rows_in_child("raycaster.tools.bench", "no_such_function()")
    with pytest.raises(RuntimeError, match="KeyError"):
        bench.rows_in_child("raycaster.tools.bench", "ratio({}, 'a', 'b')")
