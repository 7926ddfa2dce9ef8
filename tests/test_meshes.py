import subprocess
import sys
import warnings

import numpy as np
import pytest
import trimesh

import raycaster
from raycaster import Camera, Mesh, MeshError, Scene, render
from raycaster.meshes import angle_weighted_normals
from raycaster.meshfiles import load_mesh_file


@pytest.mark.parametrize("ext", ["obj", "off", "ply", "stl", "glb"])
def test_every_format_loads_and_renders(tmp_path, ext):
    m = trimesh.creation.icosphere(2, radius=1.5)
    path = tmp_path / f"ico.{ext}"
    m.export(path)
    scene = raycaster.load_scene(str(path))
    assert scene.triangle_count == len(m.faces)
    cam = scene.default_camera(40, 30)
    res = render(scene, cam, 40, 30, "ids")
    assert (res.ids == 0).sum() > 150
    np.testing.assert_allclose(scene.bounds_lo, m.bounds[0], atol=1e-6)


def test_file_normals_are_used_for_smooth_shading(tmp_path):
    # one triangle facing +z whose file normals all lean towards +x
    n = np.array([0.6, 0.0, 0.8])
    path = tmp_path / "lean.obj"
    path.write_text("v -1 -1 0\nv 1 -1 0\nv 0 1 0\n" + "vn 0.6 0 0.8\n" * 3 + "f 1//1 2//2 3//3\n")
    v, f, vn = load_mesh_file(str(path))
    assert vn is not None
    scene = raycaster.load_scene(str(path))
    cam = Camera((0, 0, 4), (0, 0, -1), (0, 1, 0), 0.4)
    smooth = render(scene, cam, 16, 16, "normals", smooth=True)
    flat = render(scene, cam, 16, 16, "normals", smooth=False)
    hit = smooth.ids >= 0
    np.testing.assert_allclose(smooth.normals[hit], np.broadcast_to(n, smooth.normals[hit].shape), atol=1e-6)
    np.testing.assert_allclose(flat.normals[hit], np.broadcast_to((0, 0, 1), flat.normals[hit].shape), atol=1e-6)


def test_angle_weighted_normals_of_a_cube_corner():
    box = trimesh.creation.box()
    vn = angle_weighted_normals(box.vertices, box.faces)
    # at a cube corner the three faces meet at 90° each: the normal is the diagonal
    np.testing.assert_allclose(np.abs(vn), 1 / np.sqrt(3), atol=1e-12)
    assert np.all(np.sign(vn) == np.sign(box.vertices))


def test_degenerate_triangles_are_dropped_with_one_warning_and_never_hit():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 2, 0], [np.nan, 0, 0], [3, 3, 0]], float)
    f = np.array([[0, 1, 2], [0, 0, 1], [0, 1, 3], [1, 2, 4], [0, 3, 5], [3, 5, 0]])
    # faces 1 (duplicate vertex), 3 (NaN vertex), 4 and 5 (collinear, zero area) are degenerate
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        m = Mesh(v, f)
    msgs = [str(x.message) for x in w]
    assert len(msgs) == 1 and "dropped 4" in msgs[0]
    assert m.triangle_count == 2
    scene = Scene([m])
    cam = Camera((0.3, 0.3, 3), (0, 0, -1), (0, 1, 0), 0.8)
    res = render(scene, cam, 32, 32, "normals")
    assert not np.isnan(res.normals).any() and not np.isnan(res.t[np.isfinite(res.t)]).any()


def test_raycast_info_prints_the_dropped_triangles_once(tmp_path):
    p = tmp_path / "degenerate.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\n")  # face 2 is collinear
    r = subprocess.run([sys.executable, "-m", "raycaster", "info", str(p)], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert (r.stdout + r.stderr).count("dropped 1 degenerate") == 1, (r.stdout, r.stderr)
    assert "triangles: 1" in r.stdout


def test_empty_meshes_are_errors(tmp_path):
    with pytest.raises(MeshError, match="no triangles"):
        Mesh(np.zeros((3, 3)), np.zeros((0, 3), int))
    with pytest.raises(MeshError, match="no usable"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            Mesh(np.zeros((3, 3)), [[0, 1, 2]])
    p = tmp_path / "empty.obj"
    p.write_text("# nothing\n")
    with pytest.raises(raycaster.SceneError, match="empty.obj"):
        raycaster.load_scene(str(p))


def test_a_mesh_far_from_the_origin_keeps_its_digits():
    # a unit box 1e6 away: recentring keeps float32 t accurate to ~1e-7 relative
    box = trimesh.creation.box(extents=(1, 1, 1))
    off = np.array([1e6, -2e6, 3e6])
    scene = Scene([Mesh(box.vertices + off, box.faces)])
    cam = Camera(off + (0.1, 0.2, 3.0), (0, 0, -1), (0, 1, 0), 0.3)
    res = render(scene, cam, 24, 24, "depth")
    d = cam.pixel_directions(24, 24, [12], [12])[0]
    t_ref = (3.0 - 0.5) / -d[2]
    assert abs(res.t[12, 12] - t_ref) < 1e-5 * t_ref
    assert (res.ids == 0).sum() > 100
