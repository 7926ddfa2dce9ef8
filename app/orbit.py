"""Camera motion for the viewer as plain functions: input deltas in, a new Camera out.

Conventions
-----------
- A *target* is a world point the camera orbits around and dollies towards; it is kept
  by the caller beside the camera (the Camera itself has no target).
- ``world_up`` is the direction that stays up while orbiting (the scene camera's up at
  reset). The camera's own ``up`` is always re-made from it, so the picture never rolls.
- Angles are radians; screen deltas are framebuffer pixels with x to the right and y
  down (GLFW's cursor convention).
- Every function returns a valid Camera: orbiting stops short of the poles
  (``POLE_MARGIN`` from ``±world_up``) and dollying stops at ``min_distance`` from the
  target, so ``towards`` is never parallel to ``up`` and the eye never reaches the target.
"""
from __future__ import annotations

import math

import numpy as np

from raycaster.camera import Camera

#: closest angle (radians) between the viewing direction and ±world_up when orbiting
POLE_MARGIN = math.radians(1.0)
#: distance factor per wheel notch (< 1: a notch forwards moves closer)
DOLLY_STEP = 0.85
#: radians of orbit per framebuffer pixel of drag, before scaling by the window size
ORBIT_PER_PIXEL = math.pi / 600.0
#: the half-angle slider's range, degrees
MIN_HALF_ANGLE_DEG = 1.0
MAX_HALF_ANGLE_DEG = 89.0


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """``v`` rotated by ``angle`` radians about the unit ``axis`` (right-handed; Rodrigues)."""
    k = _unit(axis)
    c, s = math.cos(angle), math.sin(angle)
    return v * c + np.cross(k, v) * s + k * float(k @ v) * (1.0 - c)


def elevation(towards: np.ndarray, world_up: np.ndarray) -> float:
    """Angle in radians between the viewing direction and the horizon of ``world_up``
    (positive looking up, in [−π/2, π/2])."""
    c = float(np.clip(_unit(towards) @ _unit(world_up), -1.0, 1.0))
    return math.asin(c)


def orbit(cam: Camera, target: np.ndarray, yaw: float, pitch: float,
          world_up: np.ndarray | None = None) -> Camera:
    """Turn the camera rigidly about ``target``: ``yaw`` radians about ``world_up``
    (positive turns the eye to the right around the target: the scene appears to
    turn left), then ``pitch`` radians about the camera's right axis (positive raises the
    eye: the camera looks down more).

    The distance from the eye to the target is kept, and so is the target's place in the
    picture. The pitch is clamped so that ``towards`` stays ``POLE_MARGIN`` away from
    ±world_up: the camera never flips over the poles.
    """
    up = _unit(cam.up if world_up is None else world_up)
    target = np.asarray(target, dtype=np.float64)
    rel = cam.eye - target
    towards = np.asarray(cam.towards, dtype=np.float64)
    # Yaw: about world_up through the target. It does not change the elevation.
    rel = rotate(rel, up, yaw)
    towards = rotate(towards, up, yaw)
    # Pitch: about the horizontal right axis; it changes the elevation by exactly -pitch.
    el = elevation(towards, up)
    limit = math.pi / 2 - POLE_MARGIN
    # A camera that starts beyond the margin (a scene camera looking nearly straight
    # down) may move back towards the horizon but never further out.
    new_el = min(max(el - pitch, min(-limit, el)), max(limit, el))
    axis = np.cross(towards, up)  # the horizontal right axis; non-zero for a valid camera
    angle = new_el - el  # rotating about right = towards × up by +a raises towards by a
    rel = rotate(rel, axis, angle)
    towards = rotate(towards, axis, angle)
    return Camera(target + rel, towards, up, cam.half_angle)


def drag_orbit(cam: Camera, target: np.ndarray, dx: float, dy: float, height: int,
               world_up: np.ndarray | None = None) -> Camera:
    """Orbit for a left drag of (dx, dy) framebuffer pixels: a drag across the height of
    a 600-pixel-high window turns π, scaled so the feel is the same at any window size.
    Dragging right turns the scene right (the eye moves left); dragging down turns it
    towards the viewer (the eye rises)."""
    k = ORBIT_PER_PIXEL * 600.0 / max(int(height), 1)
    return orbit(cam, target, -dx * k, dy * k, world_up)


def target_depth(cam: Camera, target: np.ndarray) -> float:
    """Distance of the target along ``towards`` (its depth in the camera)."""
    return float((np.asarray(target, dtype=np.float64) - cam.eye) @ cam.towards)


def pan(cam: Camera, target: np.ndarray, dx: float, dy: float, width: int, height: int
        ) -> tuple[Camera, np.ndarray]:
    """Slide the eye and the target together in the image plane so that the scene at
    the target's depth follows a drag of (dx, dy) framebuffer pixels (x right, y down):
    the target keeps its place in the picture, the world moves under it.

    Returns (camera, target). A target behind the eye pans by its distance instead.
    """
    target = np.asarray(target, dtype=np.float64)
    depth = target_depth(cam, target)
    if depth <= 0.0:
        depth = float(np.linalg.norm(target - cam.eye))
    tx, ty = cam.tan_half_angles(width, height)
    # World units per pixel at the target's depth (the same on both axes: square pixels).
    per_px = 2.0 * depth * tx / width
    shift = (-dx * cam.right + dy * cam.up) * per_px
    return cam.replace(eye=cam.eye + shift), target + shift


def dolly(cam: Camera, target: np.ndarray, notches: float, min_distance: float) -> Camera:
    """Move the eye along the line to the target, ``DOLLY_STEP`` of the distance per
    notch (positive notches move closer). The distance never falls below
    ``min_distance`` (> 0), so the eye never reaches or passes the target. The viewing
    direction is kept."""
    if not min_distance > 0.0:
        raise ValueError(f"min_distance must be positive, got {min_distance!r}")
    target = np.asarray(target, dtype=np.float64)
    rel = cam.eye - target
    dist = float(np.linalg.norm(rel))
    if dist == 0.0:
        rel, dist = -np.asarray(cam.towards), 1.0
        new = min_distance
    else:
        new = max(dist * DOLLY_STEP ** float(notches), min(min_distance, dist))
    return cam.replace(eye=target + rel * (new / dist))


def fit_distance(radius: float, cam: Camera, width: int, height: int) -> float:
    """Eye distance at which a sphere of ``radius`` fills the narrower of the two
    half-angles exactly (its silhouette touches the image edges)."""
    tx, ty = cam.tan_half_angles(width, height)
    half = math.atan(min(tx, ty))
    return radius / math.sin(half)


def fit(cam: Camera, lo: np.ndarray, hi: np.ndarray, width: int, height: int
        ) -> tuple[Camera, np.ndarray]:
    """Frame the axis-aligned box [lo, hi]: keep the viewing direction and the
    half-angle, aim at the box centre and step back until the box's bounding sphere
    fits the image. Returns (camera, target = the box centre)."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    centre = 0.5 * (lo + hi)
    radius = float(0.5 * np.linalg.norm(hi - lo)) or 1.0
    dist = fit_distance(radius, cam, width, height)
    return cam.replace(eye=centre - cam.towards * dist), centre


def default_target(cam: Camera, centre: np.ndarray, radius: float) -> np.ndarray:
    """The orbit target for a fresh camera: the point on the view axis nearest the scene
    centre, or ``radius`` ahead of the eye when the centre is behind it."""
    depth = float((np.asarray(centre, dtype=np.float64) - cam.eye) @ cam.towards)
    if depth <= 1e-9 * max(radius, 1e-300):
        depth = radius
    return cam.eye + cam.towards * depth


def with_half_angle(cam: Camera, degrees: float) -> Camera:
    """The camera with the half-angle Θ set to ``degrees``, clamped to [1°, 89°]."""
    d = min(max(float(degrees), MIN_HALF_ANGLE_DEG), MAX_HALF_ANGLE_DEG)
    return cam.replace(half_angle=math.radians(d))
