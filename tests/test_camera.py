import math

import numpy as np
import pytest

from raycaster import Camera


def formula_direction(eye, towards, up, theta, W, H, i, j):
    """SCN-FORMAT.md's construction, written out in the test with plain Python floats."""
    t = np.array(towards, float) / np.linalg.norm(towards)
    r = np.cross(t, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, t)
    ty = math.tan(theta) * H / W
    D = t + (2 * (i + 0.5) / W - 1) * math.tan(theta) * r + (1 - 2 * (j + 0.5) / H) * ty * u
    return D / np.linalg.norm(D)


@pytest.mark.parametrize("W,H", [(640, 480), (1, 1), (7, 13), (1280, 720)])
def test_directions_match_the_formula(W, H):
    eye, towards, up, theta = (1.0, 2.0, 3.0), (0.3, -0.2, -1.0), (0.1, 1.0, 0.2), 0.6
    cam = Camera(eye, towards, up, theta)
    rng = np.random.default_rng(1)
    cols = rng.integers(0, W, 50)
    rows = rng.integers(0, H, 50)
    d = cam.pixel_directions(W, H, cols, rows)
    for k in range(50):
        ref = formula_direction(eye, towards, up, theta, W, H, cols[k], rows[k])
        np.testing.assert_allclose(d[k], ref, rtol=0, atol=2e-16 * 8)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-15)


def test_corner_pixels_span_the_frustum():
    W, H, theta = 200, 100, math.radians(30)
    cam = Camera((0, 0, 0), (0, 0, -1), (0, 1, 0), theta)
    d = cam.pixel_directions(W, H, [0, W - 1], [0, H - 1])
    # pixel (0, 0) is top-left: negative x (left), positive y (up)
    assert d[0, 0] < 0 and d[0, 1] > 0
    assert d[1, 0] > 0 and d[1, 1] < 0
    # the left edge of the image (x = 0) is at exactly the half-angle
    edge = cam.directions(W, H, [0.0], [H / 2])[0]
    assert math.isclose(math.atan2(-edge[0], -edge[2]), theta, rel_tol=1e-14)
    ty = math.atan(math.tan(theta) * H / W)
    top = cam.directions(W, H, [W / 2], [0.0])[0]
    assert math.isclose(math.atan2(top[1], -top[2]), ty, rel_tol=1e-14)


def test_basis_is_orthonormal_and_up_kept_on_its_side():
    cam = Camera((0, 0, 0), (1, 1, 0), (0, 0.3, 1), 0.4)
    B = np.array([cam.right, cam.up, cam.towards])
    np.testing.assert_allclose(B @ B.T, np.eye(3), atol=1e-15)
    assert cam.up @ np.array([0, 0.3, 1]) > 0
    np.testing.assert_allclose(cam.right, np.cross(cam.towards, cam.up), atol=1e-15)


@pytest.mark.parametrize("kw,msg", [
    (dict(half_angle=0.0), "half-angle"),
    (dict(half_angle=math.pi / 2), "half-angle"),
    (dict(half_angle=-0.1), "half-angle"),
    (dict(half_angle=float("nan")), "half-angle"),
    (dict(towards=(0, 0, 0)), "towards"),
    (dict(up=(0, 0, 0)), "up"),
    (dict(up=(0, 0, -2)), "parallel"),
    (dict(eye=(0, float("inf"), 0)), "finite"),
    (dict(towards=(1, 2)), "three numbers"),
])
def test_bad_cameras_are_refused_with_a_clear_message(kw, msg):
    args = dict(eye=(0, 0, 0), towards=(0, 0, -1), up=(0, 1, 0), half_angle=0.5)
    args.update(kw)
    with pytest.raises(ValueError, match=msg):
        Camera(**args)


def test_project_inverts_directions():
    cam = Camera((1, -2, 5), (0.2, 0.1, -1), (0, 1, 0), 0.7)
    W, H = 320, 200
    x = np.array([0.5, 100.25, 319.5])
    y = np.array([0.5, 50.75, 199.5])
    d = cam.directions(W, H, x, y)
    px, py, z = cam.project(cam.eye + 3.0 * d, W, H)
    np.testing.assert_allclose(px, x, atol=1e-9)
    np.testing.assert_allclose(py, y, atol=1e-9)
    assert np.all(z > 0)
