"""The binding to Embree's C API (raycaster/embree.py) and the packet queries over arrays
(raycaster/kernels/rays.py): hits against closed forms, misses, every width equal to
the 1-wide call ray for ray, occluded against intersect, robust mode, the wheel layouts,
and compiled calls that a second process loads from the cache."""
import ctypes
import importlib.machinery
import os
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from raycaster import embree
from raycaster.kernels import rays

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WIDTHS = (1, 4, 8, 16)


def scene_of(*meshes) -> embree.Scene:
    sc = embree.Scene()
    for v, f in meshes:
        sc.add_triangles(v, f)
    sc.commit()
    return sc


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# ---------------------------------------------------------------- closed forms
def test_a_triangle_is_hit_at_its_distance_with_its_barycentrics():
    # the triangle z = -2 with corners p0, p1, p2; rays from the origin through
    # p0 + u (p1 − p0) + v (p2 − p0)
    p = np.array([[-1.0, -1.0, -2.0], [2.0, -1.0, -2.0], [-1.0, 3.0, -2.0]])
    sc = scene_of((p, [[0, 1, 2]]))
    rng = np.random.default_rng(1)
    uv = rng.uniform(0.05, 0.45, (200, 2))
    target = p[0] + uv[:, :1] * (p[1] - p[0]) + uv[:, 1:] * (p[2] - p[0])
    d = unit(target)
    for w in WIDTHS:
        res = rays.intersect(sc, np.zeros(3), d, np.float32(1e30), width=w)
        assert np.all(res["primID"] == 0) and np.all(res["geomID"] == 0)
        t_ref = np.linalg.norm(target, axis=1)  # the plane z = −2 along unit d
        np.testing.assert_allclose(res["tfar"], t_ref, rtol=1e-6)
        np.testing.assert_allclose(res["u"], uv[:, 0], atol=1e-5)
        np.testing.assert_allclose(res["v"], uv[:, 1], atol=1e-5)


def test_misses_leave_tfar_and_report_no_geometry():
    p = np.array([[-1.0, -1.0, -2.0], [1.0, -1.0, -2.0], [0.0, 1.0, -2.0]])
    sc = scene_of((p, [[0, 1, 2]]))
    d = unit([[0.0, 0.0, 1.0], [3.0, 0.0, -1.0], [0.0, 0.0, -1.0], [0.0, 0.0, -1.0]])
    tfar = np.array([9.0, 9.0, 9.0, 1.5], np.float32)  # the last one stops short of the plane
    for w in WIDTHS:
        res = rays.intersect(sc, np.zeros(3), d, tfar, width=w)
        assert list(res["primID"]) == [-1, -1, 0, -1] and list(res["geomID"]) == [-1, -1, 0, -1]
        assert list(res["tfar"][[0, 1, 3]]) == [9.0, 9.0, 1.5]
        assert list(rays.occluded(sc, np.zeros(3), d, tfar, width=w)) == [False, False, True, False]
        np.testing.assert_allclose(res["tfar"][2], 2.0, rtol=1e-6)


def test_geometry_ids_count_the_meshes_in_order_and_the_nearest_wins():
    quad = lambda z: (np.array([[-1, -1, z], [1, -1, z], [1, 1, z], [-1, 1, z]], float), [[0, 1, 2], [0, 2, 3]])  # noqa: E731
    sc = scene_of(quad(-3.0), quad(-2.0), quad(-4.0))
    assert sc.geometry_count == 3
    res = rays.intersect(sc, np.zeros(3), unit([[0.2, 0.1, -1.0], [-0.2, -0.1, -1.0]]), 1e30)
    assert list(res["geomID"]) == [1, 1]
    assert list(res["primID"]) == [0, 1]


# ------------------------------------------------------- widths and occlusion
def _rays_at(mesh, n, seed):
    """Rays from around a mesh at it, half of them aimed past its silhouette."""
    rng = np.random.default_rng(seed)
    o = unit(rng.normal(size=(n, 3))) * 3.0
    aim = rng.normal(size=(n, 3)) * np.where(rng.random(n) < 0.5, 0.3, 1.5)[:, None]
    return o, unit(aim - o)


def test_every_width_equals_the_single_ray_call_ray_for_ray():
    knot = trimesh.load(os.path.join(ROOT, "assets", "torusknot.ply"))
    v = knot.vertices - knot.bounds.mean(axis=0)
    v /= np.abs(v).max()
    sc = scene_of((v, knot.faces), (v * 0.3, knot.faces))
    o, d = _rays_at(knot, 20011, seed=2)  # not a multiple of any width
    tfar = np.random.default_rng(3).uniform(1.0, 6.0, len(d)).astype(np.float32)
    one = rays.intersect(sc, o, d, tfar, width=1)
    hit = one["primID"] >= 0
    assert 0.2 < hit.mean() < 0.8
    blocked = rays.occluded(sc, o, d, tfar, width=1)
    # occluded says whether intersect finds anything within the same bound
    assert np.array_equal(blocked, hit)
    for w in WIDTHS[1:]:
        res = rays.intersect(sc, o, d, tfar, width=w)
        for key in ("tfar", "primID", "geomID"):
            assert np.array_equal(res[key], one[key]), (w, key)
        for key in ("u", "v"):
            assert np.array_equal(res[key][hit], one[key][hit]), (w, key)
        assert np.array_equal(rays.occluded(sc, o, d, tfar, width=w), blocked), w
    # a ray's answer does not depend on the other rays of its packet
    perm = np.random.default_rng(4).permutation(len(d))
    res = rays.intersect(sc, o[perm], d[perm], tfar[perm], width=rays.WIDTH)
    for key in ("tfar", "primID", "geomID"):
        assert np.array_equal(res[key], one[key][perm]), key


def test_occluded_stops_at_tfar():
    p = np.array([[-1.0, -1.0, -2.0], [1.0, -1.0, -2.0], [0.0, 1.0, -2.0]])
    sc = scene_of((p, [[0, 1, 2]]))
    d = np.tile([[0.0, 0.0, -1.0]], (5, 1))
    tfar = np.array([1.0, 1.999, 2.001, 3.0, np.inf])
    for w in WIDTHS:
        assert list(rays.occluded(sc, np.zeros(3), d, tfar, width=w)) == [False, False, True, True, True]


# ---------------------------------------------------------------------- robust
def test_rays_through_shared_vertices_and_edges_of_a_closed_mesh_never_escape():
    """From inside a closed mesh, rays aimed exactly at its vertices and at the
    midpoints of its edges (in float32) all hit it, at every width."""
    ico = trimesh.creation.icosphere(subdivisions=3)
    cube = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    for mesh, origins in ((ico, [[0.0, 0.0, 0.0], [0.1, -0.2, 0.3]]), (cube, [[0.0, 0.0, 0.0], [0.3, 0.1, -0.2]])):
        v32 = mesh.vertices.astype(np.float32)
        sc = scene_of((v32, mesh.faces))
        edges = mesh.edges_unique
        targets = np.concatenate([v32, (v32[edges[:, 0]] + v32[edges[:, 1]]) / 2]).astype(np.float64)
        for o in origins:
            d = unit(targets - o)
            for w in WIDTHS:
                res = rays.intersect(sc, np.asarray(o), d, np.float32(1e30), width=w)
                assert np.all(res["primID"] >= 0), (len(mesh.faces), w, int((res["primID"] < 0).sum()))
                assert np.all(rays.occluded(sc, np.asarray(o), d, np.float32(1e30), width=w))


# ------------------------------------------------------ the binding's surface
def test_packet_layout_and_calls_from_python():
    """One 16-wide packet filled and read through the documented layout, from Python."""
    p = np.array([[-1.0, -1.0, -2.0], [1.0, -1.0, -2.0], [0.0, 1.0, -2.0]])
    sc = scene_of((p, [[0, 1, 2]]))
    u, f = embree.packet_buffer(16)
    assert u.ctypes.data % embree.ALIGN == 0 and u.size == embree.packet_words(16) == 336
    assert embree.packet_words(1) * 4 == 96  # RTCRayHit
    n = 16
    f[embree.RAY_DIR_Z * n:(embree.RAY_DIR_Z + 1) * n] = -1.0
    f[embree.RAY_DIR_X * n:(embree.RAY_DIR_X + 1) * n] = np.linspace(-0.6, 0.6, n)
    f[embree.RAY_TFAR * n:(embree.RAY_TFAR + 1) * n] = np.inf
    u[embree.RAY_MASK * n:(embree.RAY_MASK + 1) * n] = 0xFFFFFFFF
    u[embree.HIT_GEOM_ID * n:(embree.HIT_GEOM_ID + 1) * n] = embree.INVALID_GEOMETRY_ID
    valid = np.zeros(n + 16, np.int32)
    valid = valid[(-valid.ctypes.data % 64) // 4:][:n]
    valid[:12] = -1  # the last four lanes are left alone
    embree.intersect_function(16)(valid.ctypes.data, sc.handle, u.ctypes.data, 0)
    geom = u[embree.HIT_GEOM_ID * n:(embree.HIT_GEOM_ID + 1) * n]
    x = np.linspace(-0.6, 0.6, n)
    # the ray along (x, 0, −1) meets z = −2 at (2x, 0): inside the triangle for |2x| < 0.5
    inside = np.abs(2 * x) < 0.5 - 1e-6
    assert np.all((geom[:12] == 0) == inside[:12]) and np.all(geom[12:] == embree.INVALID_GEOMETRY_ID)
    t = f[embree.RAY_TFAR * n:(embree.RAY_TFAR + 1) * n]
    np.testing.assert_allclose(t[:12][inside[:12]], 2.0, rtol=1e-6)  # d is not unit: dz = −1


def test_bad_widths_and_bad_meshes_are_refused():
    with pytest.raises(ValueError, match="width"):
        embree.intersect_function(2)
    sc = embree.Scene()
    with pytest.raises(ValueError, match="vertex that does not exist"):
        sc.add_triangles(np.zeros((3, 3)), [[0, 1, 3]])
    sc.add_triangles(np.eye(3), [[0, 1, 2]])
    sc.commit()
    with pytest.raises(embree.EmbreeError, match="committed"):
        sc.add_triangles(np.eye(3), [[0, 1, 2]])
    sc.release()
    assert sc.handle == 0


def test_the_shared_buffers_live_as_long_as_the_scene():
    v = np.array([[-1.0, -1.0, -2.0], [1.0, -1.0, -2.0], [0.0, 1.0, -2.0]])
    sc = embree.Scene()
    sc.add_triangles(v, np.array([[0, 1, 2]]))
    v[:] = 0.0  # the scene has its own float32 copy, kept alive by the scene
    del v
    sc.commit()
    assert rays.intersect(sc, np.zeros(3), [[0.0, 0.0, -1.0]], 1e30)["primID"][0] == 0


@pytest.mark.parametrize("layout", ["linux", "macos", "windows-package", "windows-libs"])
def test_the_library_is_found_in_every_wheel_layout(tmp_path, monkeypatch, layout):
    site = tmp_path / "site-packages"
    pkg = site / "embreex"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    where = {"linux": site / "embreex.libs" / "libembree4-4aef3270.so.4",
             "macos": pkg / ".dylibs" / "libembree4.4.dylib",
             "windows-package": pkg / "embree4.dll",
             "windows-libs": site / "embreex.libs" / "embree4-3b1f.dll"}[layout]
    where.parent.mkdir(parents=True, exist_ok=True)
    where.write_bytes(b"")
    spec = importlib.machinery.ModuleSpec("embreex", None, is_package=True)
    spec.submodule_search_locations = [str(pkg)]
    monkeypatch.setattr(embree.importlib.util, "find_spec", lambda name: spec if name == "embreex" else None)
    found, patterns = embree._wheel_candidates()
    assert found == [str(where)]


def test_a_missing_library_is_one_clear_error(tmp_path, monkeypatch):
    pkg = tmp_path / "embreex"
    pkg.mkdir()
    spec = importlib.machinery.ModuleSpec("embreex", None, is_package=True)
    spec.submodule_search_locations = [str(pkg)]
    monkeypatch.setattr(embree.importlib.util, "find_spec", lambda name: spec)
    with pytest.raises(embree.EmbreeError) as err:
        embree._load()
    msg = str(err.value)
    assert "\n" not in msg and "libembree4*.so*" in msg and ".dylibs" in msg and "embree4*.dll" in msg
    assert str(tmp_path) in msg
    monkeypatch.setattr(embree.importlib.util, "find_spec", lambda name: None)
    with pytest.raises(embree.EmbreeError, match="'embreex' \\(not installed\\)"):
        embree._load()


def test_the_wheel_library_is_embree_4():
    lib = embree.library()
    assert isinstance(lib, ctypes.CDLL) and "embree4" in os.path.basename(lib._name)
    assert lib.rtcGetDeviceProperty(embree.device(), embree.DEVICE_PROPERTY_VERSION_MAJOR) == 4


def test_a_second_process_loads_the_compiled_calls_from_the_cache(tmp_path):
    """Kernels that call Embree take its functions as arguments, so numba caches them:
    the second process compiles nothing."""
    code = """
import numpy as np
from raycaster import embree
from raycaster.kernels import rays
sc = embree.Scene(); sc.add_triangles(np.eye(3) - [0, 0, 2], [[0, 1, 2]]); sc.commit()
res = rays.intersect(sc, np.zeros(3), [[0.2, 0.2, -1.0]], 1e30)
blocked = rays.occluded(sc, np.zeros(3), [[0.2, 0.2, -1.0]], 1e30)
st = [rays.intersect_packets.stats, rays.occluded_packets.stats]
print(res["primID"][0], blocked[0], sum(sum(s.cache_hits.values()) for s in st),
      sum(sum(s.cache_misses.values()) for s in st))
"""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    out = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600,
                          env=env, cwd=ROOT) for _ in range(2)]
    for r in out:
        assert r.returncode == 0, r.stderr
    first, second = (r.stdout.split() for r in out)
    assert first == ["0", "True", "0", "2"]    # compiled, and saved
    assert second == ["0", "True", "2", "0"]   # loaded
