"""`raycast bench`: the quick run's sections, files and same-ray checks, and the
helpers it measures with (against answers computed here)."""
import csv
import re
import shutil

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
    for target in ("raw two-thread embreex", "trimesh intersects_location", "progressive first coarse pass",
                   "progressive finished image <= 60 ms", "within 3 x one sphere", "finished <= 200 ms",
                   "peak memory with", "<= 1,236 MB"):
        line = next(ln for ln in lines if ln.startswith("target:") and target in ln)
        assert line.endswith("met") or line.endswith("MISSED"), line
    # the targets against Mitsuba: a verdict with the vectorised variant, else no claim and why
    mitsuba = [ln for ln in lines if ln.startswith("target:") and "Mitsuba 3 rays-only" in ln]
    assert len(mitsuba) == 2 and any("(headlight) >= 0.8 x" in ln for ln in mitsuba)
    assert any("point light with shadows (primary + shadow rays) >= 0.4 x" in ln for ln in mitsuba)
    variant = next((ln for ln in lines if ln.startswith("Mitsuba 3 variant: ")), None)
    for ln in mitsuba:
        if variant is not None and "llvm" in variant:
            assert "(stretch " in ln and (ln.endswith("met)") or ln.endswith("MISSED)")), ln
        else:
            assert "no claim: " in ln, ln
    with open(out / "peers.csv") as fh:
        rows = {r["contender"]: r for r in csv.DictReader(fh)}
    raw2 = rows["raw embreex, 2 threads"]
    assert float(raw2["x raw 2 threads"]) == 1.0
    # our image with the headlight and lit by a point light, its shadows on and off, on the same rays
    ours = ("raycast render, headlight (rays+trace+shading)",
            "raycast render, point light, shadows on (primary + shadow rays)",
            "raycast render, point light, shadows off")
    for name in ours:
        assert float(rows[name]["ms"]) > 0 and float(rows[name]["hits agree %"]) == 100.0
    # trimesh traced the very same rays: it agrees with Embree on every hit and miss
    assert float(rows["trimesh intersects_first"]["hits agree %"]) == 100.0
    # peers that are not installed say so
    for name, module in (("Open3D", "open3d"), ("Mitsuba 3", "mitsuba")):
        try:
            __import__(module)
        except Exception:
            assert any(c.startswith(name) and "(skipped: " in c for c in rows), name
    # the stage table of the tile kernel: rays only, ids mode, headlight, shadows off and on, 1 and 2 threads
    with open(out / "stages.csv") as fh:
        reader = csv.DictReader(fh)
        assert reader.fieldnames[:3] == ["stage", "ms 1 thread", "ms 2 threads"]
        stages = {r["stage"]: r for r in reader}
    for prefix in ("rays only: ", "ids mode: ", "shaded, headlight", "shaded, point light, shadows off",
                   "shaded, point light, shadows on", "render() as called"):
        row = next(r for name, r in stages.items() if name.startswith(prefix))
        assert float(row["ms 2 threads"]) > 0
    assert any(name.startswith("rays only") and "robust flag" in name for name in stages)
    if variant is not None:  # Mitsuba ran: it is timed in the stage table's rounds too
        assert any(name.startswith("Mitsuba 3") for name in stages)
    assert any(ln.startswith("robust mode costs ") for ln in lines)
    assert "fused" not in text and "fastpath" not in text
    # a first run: the torus knot's whole process from an empty kernel cache, then warm; no ratio alone
    with open(out / "first_run.csv") as fh:
        first = list(csv.DictReader(fh))
    assert [r["scene"] for r in first] == ["torusknot.ply"] and first[0]["tree"].startswith("this (")
    assert float(first[0]["cold s"]) > float(first[0]["warm s"]) > 0  # the cold run compiled the kernels
    assert any(ln.startswith("no --against checkout: no ratio") for ln in lines)
    # POV-Ray where it is installed (its table, the targets it can judge in a quick run), else one skip line
    pov_at = lines.index("## POV-Ray on the spheres scene")
    if shutil.which("povray") is None:
        assert lines[pov_at + 1].startswith("skipped: POV-Ray is not installed")
    else:
        assert lines[pov_at + 1].startswith("POV-Ray and raycast on N spheres")
        with open(out / "povray.csv") as fh:
            pov_rows = list(csv.DictReader(fh))
        assert [(int(r["spheres"]), r["materials"]) for r in pov_rows] == [(1, "shared"), (100, "shared"), (1, "own"),
                                                                           (100, "own")]
        assert all(float(r["our load"]) > 0 for r in pov_rows)
        assert all(float(r["POV trace"]) > 0 and float(r["our render"]) > 0 for r in pov_rows)
        for target in ("x POV-Ray's trace time, 100 spheres", "x POV-Ray's, 100 spheres"):
            line = next(ln for ln in lines if ln.startswith("target:") and target in ln)
            assert line.endswith("met") or line.endswith("MISSED"), line
        assert any(ln.startswith("target: raycast render of 100,000 spheres") and "not measured" in ln
                   for ln in lines)
        assert (out / "povray" / "spheres_100.pov").stat().st_size > 0
    # the acceleration structures through the compiled walks: every structure timed, the targets reported
    with open(out / "accel.csv") as fh:
        accel_rows = list(csv.DictReader(fh))
    assert {r["structure"] for r in accel_rows} == {"none", "bvh", "grid", "octree", "bsp"}
    assert all(float(r["primary Mrays/s"]) > 0 and float(r["primary + shadow Mrays/s"]) > 0 for r in accel_rows)
    assert all(int(r["shadow rays"]) > 0 for r in accel_rows if r["spheres"] == "1000")
    assert any(ln.startswith("target: BVH over 100,000 uniform spheres") and "not measured" in ln for ln in lines)
    line = next(ln for ln in lines if ln.startswith("target: 100 spheres within 3 x one sphere") and "compiled" in ln)
    assert line.endswith("met") or line.endswith("MISSED"), line
    for name in ("convergence", "analytic_vs_mesh", "antialiasing", "scaling_meshes", "scaling_largest",
                 "scaling_images", "scaling_spheres", "work_skipped", "accel", "accel_spheres", "accel_povray_scene"):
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


def test_mitsuba_variants_trace_the_same_rays():
    mi = pytest.importorskip("mitsuba")
    from raycaster.tools.bench import peers, scenes

    scene = bench.mesh_scene_of(*bench.bumpy_sphere(2_000), "small")
    eye32, chunks = scenes.tile_rays(bench.mesh_camera(scene), scene.centre, 64, 36)
    d = np.concatenate(chunks)
    hits = {}
    for variant in peers.MITSUBA_VARIANTS:
        go, ran, _ = peers.mitsuba_tracer(mi, scene, eye32, d, (variant,))
        if go is not None:
            assert ran == variant
            hits[variant] = np.isfinite(go())
    assert hits and all(np.array_equal(h, next(iter(hits.values()))) for h in hits.values())
    go, ran, why = peers.mitsuba_tracer(mi, scene, eye32, d, ("no_such_variant",))
    assert go is None and ran is None and "no_such_variant not in this build" in why


def test_spheres_scene_in_both_formats(tmp_path):
    from raycaster.scenefile import load_scene
    from raycaster.tools.bench import povray

    scn, pov = povray.write_scenes(37, str(tmp_path), 320, 180)
    scene = load_scene(scn)
    # 37 spheres and the ground plane, each sphere resting on it; one white point light, shadows
    assert scene.primitive_count == 38
    assert scene.prim_kind.count("sphere") == 37 and scene.prim_kind.count("plane") == 1
    assert len(scene.lights) == 1 and scene.lights[0].kind == "point" and scene.lights[0].casts_shadows
    desc = povray.spheres_scene(37)
    assert np.allclose(scene.lights[0].position, desc.light)
    assert np.allclose(desc.centres[:, 1], desc.radii)
    lo, hi = scene.bounds()
    assert lo[1] == pytest.approx(0, abs=1e-5) and hi[1] == pytest.approx(2 * desc.radii.max(), abs=1e-5)
    assert np.isclose(scene.camera.half_angle, povray.HALF_ANGLE, atol=1e-6)
    # the same spheres, camera and light in POV-Ray's language, z negated (its axes are left-handed)
    text = open(pov).read()
    spheres = re.findall(r"^sphere \{ <([^>]*)>, ([^ ]*) texture \{ T(\d) \} \}$", text, re.M)
    assert len(spheres) == 37
    c = np.array([[float(x) for x in p.split(",")] for p, _, _ in spheres])
    assert np.allclose(c * [1, 1, -1], desc.centres, atol=1e-6)
    assert np.allclose([float(r) for _, r, _ in spheres], desc.radii, atol=1e-6)
    assert [int(k) for _, _, k in spheres] == desc.colours.tolist()
    assert len(re.findall(r"^plane \{ y, 0 ", text, re.M)) == 1 and text.count("light_source {") == 1
    assert "angle 60 " in text and "right x*320/180 up y" in text


def test_spheres_scene_with_a_material_for_every_sphere_in_both_formats(tmp_path):
    from raycaster.scenefile import load_scene
    from raycaster.tools.bench import povray

    scn, pov = povray.write_scenes(23, str(tmp_path), 320, 180, own=True)
    assert scn.endswith("spheres_23_own.scn") and pov.endswith("spheres_23_own.pov")
    scene = load_scene(scn)
    desc = povray.spheres_scene(23, own=True)
    assert desc.own.shape == (23, 3) and len(np.unique(desc.own, axis=0)) == 23
    # the ground's material, then one a sphere: sphere k has material k + 1, its colour's
    assert scene.scene_material_count == 24 and scene.prim_kind.count("sphere") == 23
    spheres = [k for k, kind in enumerate(scene.prim_kind) if kind == "sphere"]
    np.testing.assert_array_equal(scene.prim_material[spheres], np.arange(1, 24))
    np.testing.assert_allclose(scene.mat_kd[1:24], povray.DIFFUSE * desc.own, atol=1e-6)
    np.testing.assert_allclose(scene.mat_ka[1:24], povray.AMBIENT * desc.own, atol=1e-6)
    # the same spheres, each with a pigment of its own, in POV-Ray's language
    text = open(pov).read()
    found = re.findall(r"^sphere \{ <([^>]*)>, ([^ ]*) texture \{ pigment \{ rgb <([^>]*)> \} finish", text, re.M)
    assert len(found) == 23 and "#declare" not in text
    np.testing.assert_allclose([[float(x) for x in rgb.split(",")] for _, _, rgb in found], desc.own, atol=1e-6)
    c = np.array([[float(x) for x in p.split(",")] for p, _, _ in found])
    assert np.allclose(c * [1, 1, -1], desc.centres, atol=1e-6)
    # the same spheres as the shared scene's
    shared = povray.spheres_scene(23)
    np.testing.assert_array_equal(shared.centres, desc.centres)


def test_povray_statistics_are_read():
    from raycaster.tools.bench import povray

    text = """Parser Time
  Parse Time:       0 hours  0 minutes  0 seconds (0.421 seconds)
              using 1 thread(s) with 0.420 CPU-seconds total
  Bounding Time:    0 hours  0 minutes  0 seconds (0.180 seconds)
              using 1 thread(s) with 0.180 CPU-seconds total
Render Time:
  Photon Time:      No photons
  Radiosity Time:   No radiosity
  Trace Time:       0 hours  0 minutes  1 seconds (1.482 seconds)
              using 2 thread(s) with 2.900 CPU-seconds total
"""
    assert povray.povray_stats(text) == {"parse": 0.421, "bounding": 0.18, "trace": 1.482}
    with pytest.raises(ValueError, match="Trace Time"):
        povray.povray_stats(text.split("Render Time")[0])


def test_povray_section_skips_without_povray(monkeypatch):
    from raycaster.tools.bench import povray

    monkeypatch.setattr(povray.shutil, "which", lambda name: None)
    with pytest.raises(bench.Skipped, match="POV-Ray is not installed"):
        povray.section_povray(bench.Config.make(True), {})


def test_sections_are_picked_by_number_or_title_word(capsys):
    from raycaster.tools.bench import SECTIONS, chosen_sections

    assert chosen_sections(None) == SECTIONS
    assert [t for t, _ in chosen_sections(["4"])] == ["4. peers on the same rays and mesh"]
    picked = [t for t, _ in chosen_sections(["POV-Ray", "1", "4", "1"])]
    assert picked == ["1. convergence of the progressive renderer", "4. peers on the same rays and mesh",
                      "POV-Ray on the spheres scene"]  # in the suite's order, once each
    assert main(["bench", "--quick", "--section", "nosuch"]) == 2
    err = capsys.readouterr().err
    assert "--section nosuch: no such section" in err and len(err.strip().splitlines()) == 1


def test_the_first_run_is_measured_beside_another_checkout_round_by_round(tmp_path, capsys):
    """With --against, each round runs the other checkout's raycast render too (here a
    copy of this one's package) and the ratio is taken per round; a folder holding no
    package is a one-line error."""
    import os

    from conftest import ROOT

    from raycaster.tools.bench.config import Config
    from raycaster.tools.bench.firstrun import section_firstrun

    other = tmp_path / "other"
    shutil.copytree(os.path.join(ROOT, "raycaster"), other / "raycaster",
                    ignore=shutil.ignore_patterns("__pycache__", "tools", "batch"))
    (tab,) = section_firstrun(Config.make(True), {"against": str(other)})
    this, against = tab.rows
    assert this[1].startswith("this (") and against[1] == f"against ({other})"
    ratio = float(this[2]) / float(against[2])  # from the printed (rounded) seconds
    assert float(this[4]) == pytest.approx(ratio, abs=0.011) and this[5] == pytest.approx(ratio, abs=0.011)
    assert any(n.startswith("target: torusknot.ply cold first run <= 0.6 x --against's: median ")
               and n.endswith(("met", "MISSED")) for n in tab.notes)
    assert main(["bench", "--section", "first", "--against", str(tmp_path / "none")]) == 2
    assert "--against" in capsys.readouterr().err
