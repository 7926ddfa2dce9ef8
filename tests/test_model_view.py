"""How a model is first seen: the default camera is a three-quarter view from the front
and above around the model's up axis (``--up +Z`` for Z-up files, or a vector), and a
mesh file on its own has a neutral material that a head-on face does not wash out."""
import math
import os
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from raycaster import Scene, load_scene, render
from raycaster.camera import AXES, VIEW_AZIMUTH_DEG, VIEW_ELEVATION_DEG, axis_name, model_axes, overview, parse_axis
from raycaster.scene import BARE_MESH_AMBIENT, BARE_MESH_MATERIAL, DEFAULT_MATERIAL
from raycaster.shapes import Sphere
from raycaster.userio import CliError, camera_from_args, parse_up


@pytest.mark.parametrize("text, vector", [("+Z", (0, 0, 1)), ("-z", (0, 0, -1)), ("Y", (0, 1, 0)),
                                          (" -X ", (-1, 0, 0))])
def test_signed_axes_are_read(text, vector):
    assert np.array_equal(parse_axis(text), vector)
    assert np.array_equal(parse_up(text), vector)
    assert axis_name(2.5 * np.asarray(vector, float)) == text.strip().upper().rjust(2, "+")


def test_up_takes_a_vector_too_and_names_a_bad_value():
    assert np.array_equal(parse_up("0,0.5,2"), (0, 0.5, 2))
    assert parse_axis("+W") is None and axis_name((1, 1, 0)) is None
    with pytest.raises(CliError, match=r"--up must be a signed axis .*'\+W'"):
        parse_up("+W")


@pytest.mark.parametrize("up, front", [((0, 1, 0), (0, 0, 1)), ((0, 0, 1), (0, -1, 0)), ((0, -1, 0), (0, 0, 1)),
                                       ((1, 0, 0), (0, 0, 1)), ((0, 0, -1), (0, -1, 0))])
def test_model_axes_are_a_right_handed_frame_with_the_conventional_front(up, front):
    u, f, r = model_axes(up)
    assert np.allclose(u, up) and np.allclose(f, front)
    # a viewer in front (at +front) looking back at the model has r on the right: towards × up
    assert np.allclose(np.cross(-f, u), r)
    assert np.allclose(np.linalg.det(np.array([r, u, f])), 1.0)


@pytest.mark.parametrize("up", [(0, 1, 0), (0, 0, 1), (0.3, 0.2, 1.0)])
@pytest.mark.parametrize("W, H", [(640, 480), (300, 800)])
def test_the_overview_is_three_quarter_from_the_front_and_above_and_fits_the_sphere(up, W, H):
    centre, radius = np.array([1.0, -2.0, 3.0]), 2.5
    cam = overview(centre, radius, W, H, up)
    u, f, r = model_axes(up)
    d = cam.eye - centre
    dist = np.linalg.norm(d)
    d /= dist
    assert np.allclose(cam.towards, -d)  # looks at the centre
    assert math.isclose(math.degrees(math.asin(d @ u)), VIEW_ELEVATION_DEG)  # above
    assert math.isclose(math.degrees(math.atan2(d @ r, d @ f)), VIEW_AZIMUTH_DEG)  # front, turned right
    upright = u - (u @ cam.towards) * cam.towards  # the camera keeps the part of up across its view
    assert np.allclose(cam.up, upright / np.linalg.norm(upright))
    # the sphere touches the narrower side of the frustum: its angular radius is the smaller half-angle
    tx, ty = cam.tan_half_angles(W, H)
    assert math.isclose(math.asin(radius / dist), min(math.atan(tx), math.atan(ty)))


def test_a_mesh_file_on_its_own_starts_from_the_overview_around_up(tmp_path):
    box = trimesh.creation.box((4.0, 1.0, 0.5))
    path = tmp_path / "plate.stl"
    box.export(path)
    scene = load_scene(path)
    assert scene.camera is None
    args = SimpleNamespace(up="+Z", eye=None, towards=None, half_angle=None)
    cam = camera_from_args(scene, args, 64, 48)
    assert cam == scene.default_camera(64, 48, AXES["+Z"])
    assert cam.up[2] > 0.9 and cam.eye[1] < scene.centre[1] and cam.eye[2] > scene.centre[2]
    args.up = "0,0,0"
    with pytest.raises(CliError, match="zero"):
        camera_from_args(scene, args, 64, 48)
    # a scene with a camera: --up replaces only that field
    sc = Scene([Sphere((0, 0, 0), 1.0)], camera=scene.default_camera(64, 48))
    args.up = "+X"
    cam = camera_from_args(sc, args, 64, 48)
    assert cam == sc.camera.replace(up=(1, 0, 0)) and cam.up[0] > 0.8


def test_a_bare_mesh_seen_head_on_does_not_wash_out(tmp_path):
    # A flat square facing the camera, lit by the headlight: every hit pixel is the
    # brightest a face can be, ambient + diffuse + the specular peak, below white.
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    trimesh.Trimesh(v, [[0, 1, 2], [0, 2, 3]], process=False).export(tmp_path / "square.stl")
    scene = load_scene(tmp_path / "square.stl")
    assert scene.materials[-1] is BARE_MESH_MATERIAL and np.array_equal(scene.ambient, BARE_MESH_AMBIENT)
    m = BARE_MESH_MATERIAL
    peak = m.ka * np.asarray(BARE_MESH_AMBIENT) + m.kd + m.ks
    assert np.all(peak < 1.0)
    cam = scene.default_camera(32, 32).replace(eye=(0, 0, 6), towards=(0, 0, -1), up=(0, 1, 0))
    res = render(scene, cam, 32, 32, "shaded")
    hit = np.isfinite(res.t)
    assert hit[16, 16] and hit.sum() >= 64
    # the centre pixel's ray is within a hair of the normal: the peak itself
    assert np.allclose(res.value[16, 16], peak, atol=2e-3)
    assert res.rgb[hit].max() < 255
    # the scene format's default material (a .scn's material -1) is unchanged
    assert DEFAULT_MATERIAL.kd[0] == 0.5 and DEFAULT_MATERIAL.ks[0] == 0.5


def test_the_overview_of_a_bare_mesh_is_what_render_uses(tmp_path):
    trimesh.creation.icosphere(1).export(tmp_path / "ball.off")
    scene = load_scene(os.fspath(tmp_path / "ball.off"))
    assert scene.camera_or_default(40, 30) == overview(scene.centre, scene.radius, 40, 30)
