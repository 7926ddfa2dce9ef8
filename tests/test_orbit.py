"""The viewer's camera maths (app/orbit.py), checked against geometry computed here."""
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from app import orbit
from raycaster.camera import Camera

angles = st.floats(-4 * math.pi, 4 * math.pi, allow_nan=False)
small = st.floats(-1.0, 1.0, allow_nan=False)
pixels = st.floats(-500.0, 500.0, allow_nan=False)
WORLD_UP = np.array([0.0, 1.0, 0.0])


def start_camera(half_deg: float = 30.0) -> tuple[Camera, np.ndarray]:
    """A camera 5 units from a target at (1, 2, 3), looking at it slightly from above."""
    target = np.array([1.0, 2.0, 3.0])
    eye = target + np.array([0.0, 1.0, 5.0])
    return Camera(eye, target - eye, WORLD_UP, math.radians(half_deg)), target


def angle_to_up(cam: Camera) -> float:
    return math.degrees(math.acos(np.clip(cam.towards @ WORLD_UP, -1, 1)))


@given(angles, angles)
def test_orbit_keeps_distance_up_side_and_target_in_place(yaw, pitch):
    cam, target = start_camera()
    d0 = np.linalg.norm(cam.eye - target)
    x0, y0, _ = cam.project(target, 640, 480)
    new = orbit.orbit(cam, target, yaw, pitch, WORLD_UP)
    assert np.linalg.norm(new.eye - target) == pytest.approx(d0, rel=1e-12)
    assert new.up @ WORLD_UP > 0  # the up side stays up: no roll over the top
    assert abs(new.right @ WORLD_UP) < 1e-12  # no roll at all
    x, y, z = new.project(target, 640, 480)
    assert z > 0
    assert (x, y) == pytest.approx((x0, y0), abs=1e-9)


@given(st.lists(st.tuples(small, small), min_size=1, max_size=40))
def test_orbit_never_reaches_the_poles(steps):
    cam, target = start_camera()
    margin = math.degrees(orbit.POLE_MARGIN)
    for yaw, pitch in steps:
        cam = orbit.orbit(cam, target, yaw * 3, pitch * 3, WORLD_UP)
        a = angle_to_up(cam)
        assert margin - 1e-9 <= a <= 180 - margin + 1e-9


def test_pitch_changes_elevation_by_the_angle_and_clamps():
    cam, target = start_camera()
    el0 = math.asin(cam.towards @ WORLD_UP)  # about -11.3 degrees: looking down
    new = orbit.orbit(cam, target, 0.0, 0.3, WORLD_UP)
    assert math.asin(new.towards @ WORLD_UP) == pytest.approx(el0 - 0.3, abs=1e-12)
    assert new.eye[1] > cam.eye[1]  # positive pitch raises the eye
    top = orbit.orbit(cam, target, 0.0, 10.0, WORLD_UP)
    assert angle_to_up(top) == pytest.approx(180 - math.degrees(orbit.POLE_MARGIN), abs=1e-9)
    bottom = orbit.orbit(cam, target, 0.0, -10.0, WORLD_UP)
    assert angle_to_up(bottom) == pytest.approx(math.degrees(orbit.POLE_MARGIN), abs=1e-9)


def test_yaw_turns_about_world_up_through_the_target():
    cam, target = start_camera()
    quarter = orbit.orbit(cam, target, math.pi / 2, 0.0, WORLD_UP)
    # The eye was at target + (0, 1, 5); a right-handed quarter turn about +y takes z to x.
    assert quarter.eye == pytest.approx(target + np.array([5.0, 1.0, 0.0]), abs=1e-12)
    full = orbit.orbit(cam, target, 2 * math.pi, 0.0, WORLD_UP)
    assert full.eye == pytest.approx(cam.eye, abs=1e-12)
    assert full.towards == pytest.approx(cam.towards, abs=1e-12)


def test_drag_directions():
    cam, target = start_camera()
    right = orbit.drag_orbit(cam, target, 50.0, 0.0, 600, WORLD_UP)
    assert (right.eye - cam.eye) @ cam.right < 0  # dragging right swings the eye left
    down = orbit.drag_orbit(cam, target, 0.0, 50.0, 600, WORLD_UP)
    assert down.eye[1] > cam.eye[1]
    # A drag of the window's height turns pi at any window size.
    half_turn = orbit.drag_orbit(cam, target, 300.0, 0.0, 300, WORLD_UP)
    rel0, rel1 = cam.eye - target, half_turn.eye - target
    assert rel1 == pytest.approx(np.array([-rel0[0], rel0[1], -rel0[2]]), abs=1e-12)


def test_an_orbit_from_a_camera_beyond_the_margin_only_moves_inwards():
    target = np.zeros(3)
    cam = Camera([0.0, 10.0, 1e-3], [0.0, -1.0, -1e-4], [0.0, 0.0, -1.0], 0.5)  # nearly straight down
    el = math.asin(cam.towards @ WORLD_UP)
    assert el < -(math.pi / 2 - orbit.POLE_MARGIN)
    further = orbit.orbit(cam, target, 0.0, 0.2, WORLD_UP)
    assert math.asin(further.towards @ WORLD_UP) == pytest.approx(el, abs=1e-12)
    back = orbit.orbit(cam, target, 0.0, -0.2, WORLD_UP)
    assert math.asin(back.towards @ WORLD_UP) == pytest.approx(el + 0.2, abs=1e-12)


@given(pixels, pixels, st.floats(5.0, 80.0))
def test_pan_moves_eye_and_target_together_and_the_target_follows_the_cursor(dx, dy, half):
    cam, target = start_camera(half)
    W, H = 640, 400
    x0, y0, _ = cam.project(target, W, H)
    new, new_target = orbit.pan(cam, target, dx, dy, W, H)
    assert new_target - target == pytest.approx(new.eye - cam.eye, abs=1e-12)
    assert new.towards == pytest.approx(cam.towards, abs=1e-15) and new.up == pytest.approx(cam.up, abs=1e-15)
    # The scene follows the cursor: the old target point moved by the drag.
    x, y, _ = new.project(target, W, H)
    assert (x - x0, y - y0) == pytest.approx((dx, dy), abs=1e-7)
    # ... and the new target stays where the old one was in the picture.
    xn, yn, _ = new.project(new_target, W, H)
    assert (xn, yn) == pytest.approx((x0, y0), abs=1e-7)


@given(st.floats(-200.0, 200.0, allow_nan=False))
def test_dolly_never_passes_the_target(notches):
    cam, target = start_camera()
    rel = cam.eye - target
    d0 = np.linalg.norm(rel)
    new = orbit.dolly(cam, target, notches, min_distance=0.01)
    new_rel = new.eye - target
    d = np.linalg.norm(new_rel)
    assert d >= 0.01 * (1 - 1e-12)
    assert new_rel / d == pytest.approx(rel / d0, abs=1e-12)  # same side, same line
    assert new.towards == pytest.approx(cam.towards, abs=1e-15)
    expected = max(d0 * orbit.DOLLY_STEP ** notches, 0.01)
    assert d == pytest.approx(expected, rel=1e-12)


def test_dolly_many_notches_in_stops_at_the_minimum():
    cam, target = start_camera()
    for _ in range(1000):
        cam = orbit.dolly(cam, target, 1.0, min_distance=0.5)
    assert np.linalg.norm(cam.eye - target) == pytest.approx(0.5, rel=1e-12)
    with pytest.raises(ValueError, match="min_distance"):
        orbit.dolly(cam, target, 1.0, min_distance=0.0)


@given(st.floats(1.0, 89.0), st.integers(16, 2000), st.integers(16, 2000),
       st.tuples(small, small, small))
def test_fit_frames_the_bounds_for_any_half_angle(half, W, H, tilt):
    lo = np.array([-3.0, 1.0, 10.0])
    hi = np.array([5.0, 2.0, 14.0])
    towards = np.array([0.2, -0.3, -1.0]) + 0.5 * np.array(tilt)
    cam = Camera([50.0, 50.0, 50.0], towards, WORLD_UP, math.radians(half))
    new, target = orbit.fit(cam, lo, hi, W, H)
    assert target == pytest.approx(0.5 * (lo + hi))
    assert new.towards == pytest.approx(cam.towards, abs=1e-15) and new.half_angle == cam.half_angle
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    x, y, z = new.project(corners, W, H)
    assert np.all(z > 0)
    tol = 1e-9 * max(W, H)
    assert np.all((x >= -tol) & (x <= W + tol) & (y >= -tol) & (y <= H + tol))
    # Tight: the bounding sphere's angular radius equals the narrower half-angle.
    r = 0.5 * np.linalg.norm(hi - lo)
    d = np.linalg.norm(new.eye - target)
    narrow = min(math.radians(half), math.atan(math.tan(math.radians(half)) * H / W))
    assert math.asin(r / d) == pytest.approx(narrow, rel=1e-9)


def test_default_target_is_the_nearest_axis_point_to_the_centre():
    cam, _ = start_camera()
    centre = np.array([4.0, -1.0, 0.0])
    t = orbit.default_target(cam, centre, 2.0)
    assert np.cross(t - cam.eye, cam.towards) == pytest.approx(np.zeros(3), abs=1e-12)
    assert (centre - t) @ cam.towards == pytest.approx(0.0, abs=1e-12)
    behind = cam.eye - 10 * cam.towards
    assert orbit.default_target(cam, behind, 2.0) == pytest.approx(cam.eye + 2.0 * cam.towards)


def test_half_angle_is_clamped_to_the_slider_range():
    cam, _ = start_camera()
    assert orbit.with_half_angle(cam, 45.0).half_angle == pytest.approx(math.pi / 4)
    assert orbit.with_half_angle(cam, 0.0).half_angle == pytest.approx(math.radians(1.0))
    assert orbit.with_half_angle(cam, 120.0).half_angle == pytest.approx(math.radians(89.0))
