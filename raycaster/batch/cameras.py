"""The cameras of a batch and what the store records of each: a turntable fitted to a
scene, or a list read from JSON; a camera's row of ten numbers, its pinhole intrinsics
and world-to-camera matrix, and the distance along its optical axis.

A camera row is ``(eye x y z, towards x y z, up x y z, half-angle)``, the half-angle
horizontal and in radians; the view is rendered with ``camera_of(row)``, so the row
makes the image again. The pinhole convention of ``intrinsics`` and
``world_to_camera`` is OpenCV's: camera x to the right of the image, y down, z along
``towards``; pixel (i, j) (column i, row j from the top left) has its centre at
u = i, v = j, so that a world point p seen at (u, v) has
``(u·z, v·z, z) = K · (R p + t)`` with ``[R | t]`` the top three rows of
``world_to_camera``. Nothing here needs zarr or dask.
"""
from __future__ import annotations

import json
import math

import numpy as np

from ..camera import Camera
from ..userio import CliError

#: the turntable's horizontal half-angle (radians), a bare mesh's default camera's
TURNTABLE_HALF_ANGLE = 0.5


def camera_of(row) -> Camera:
    """The camera of a row of ten numbers (eye, towards, up, half-angle in radians)."""
    r = np.asarray(row, dtype=np.float64)
    return Camera(r[0:3], r[3:6], r[6:9], float(r[9]))


def turntable(centre, radius: float, views: int, elevation: float, width: int, height: int) -> np.ndarray:
    """``views`` camera rows (views, 10) around ``centre`` at ``elevation`` degrees
    above the horizontal (xz) plane, up +y, each at the distance where a bounding
    sphere of ``radius`` fits both half-angles — the fit (distance and half-angle) of
    a bare mesh's default camera (``Scene.default_camera``). View k is turned by
    360°·k/views about +y from the +z side, towards the centre."""
    half = TURNTABLE_HALF_ANGLE
    half_y = math.atan(math.tan(half) * height / width)
    dist = radius / math.sin(min(half, half_y))
    e = math.radians(elevation)
    rows = np.empty((views, 10), np.float64)
    for k in range(views):
        phi = 2.0 * math.pi * k / views
        out = np.array([math.cos(e) * math.sin(phi), math.sin(e), math.cos(e) * math.cos(phi)])
        rows[k, 0:3] = np.asarray(centre, np.float64) + out * dist
        rows[k, 3:6] = -out
        rows[k, 6:9] = (0.0, 1.0, 0.0)
        rows[k, 9] = half
    return rows


def check_elevation(elevation: float) -> float:
    """A turntable's elevation in degrees, strictly between −90 and 90 (up is +y)."""
    if not (math.isfinite(elevation) and -90.0 < elevation < 90.0):
        raise CliError(f"--elevation must be between -90 and 90 degrees (exclusive), got {elevation:g}")
    return float(elevation)


def read_cameras(path: str) -> np.ndarray:
    """The camera rows (n, 10) of a JSON file: a list of objects with ``eye``,
    ``towards`` and ``up`` (three numbers each) and ``half_angle`` (radians). A
    CliError names the file, the camera's index and what is wrong."""
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except OSError as exc:
        raise CliError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise CliError(f"{path}: not JSON: {exc}") from None
    if not isinstance(data, list) or not data:
        raise CliError(f"{path}: expected a non-empty list of cameras (objects with eye, towards, up, half_angle)")
    rows = np.empty((len(data), 10), np.float64)
    for k, cam in enumerate(data):
        where = f"{path}: camera {k}"
        if not isinstance(cam, dict) or set(cam) != {"eye", "towards", "up", "half_angle"}:
            got = sorted(cam) if isinstance(cam, dict) else type(cam).__name__
            raise CliError(f"{where}: expected the keys eye, towards, up, half_angle; got {got}")
        try:
            values = [cam["eye"], cam["towards"], cam["up"], cam["half_angle"]]
            if isinstance(values[3], bool) or not isinstance(values[3], int | float):
                raise ValueError(f"camera half-angle must be a number, got {values[3]!r}")
            row = np.concatenate([np.asarray(v, np.float64).reshape(-1) for v in values])
            if row.shape != (10,):
                raise ValueError("eye, towards and up must be three numbers each")
            camera_of(row)  # the camera's own checks: finite, half-angle range, up not along towards
        except (TypeError, ValueError) as exc:
            raise CliError(f"{where}: {exc}") from None
        rows[k] = row
    return rows


def intrinsics(row, width: int, height: int) -> np.ndarray:
    """The 3×3 pinhole matrix K of a camera row at W×H (the module's convention):
    fx = fy = W / (2 tan Θ), cx = W/2 − 1/2, cy = H/2 − 1/2."""
    f = width / (2.0 * math.tan(float(row[9])))
    return np.array([[f, 0.0, width / 2.0 - 0.5], [0.0, f, height / 2.0 - 0.5], [0.0, 0.0, 1.0]])


def world_to_camera(row) -> np.ndarray:
    """The 4×4 rigid transform from world to camera coordinates (x right, y down, z
    along towards; the camera's own orthonormal basis, as it renders)."""
    cam = camera_of(row)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = cam.right, -cam.up, cam.towards
    m[:3, 3] = -(m[:3, :3] @ cam.eye)
    return m


def axis_cosines(half_angle: float, width: int, height: int) -> np.ndarray:
    """(H, W) float64: the cosine between each pixel centre's ray and the optical axis,
    1/√(1 + a² + b²) with a, b the pixel's screen coordinates of the ray convention."""
    tx = math.tan(half_angle)
    ty = tx * height / width
    a = (2.0 * (np.arange(width) + 0.5) / width - 1.0) * tx
    b = (1.0 - 2.0 * (np.arange(height) + 0.5) / height) * ty
    return 1.0 / np.sqrt(1.0 + a[None, :] ** 2 + b[:, None] ** 2)


def along_axis(t: np.ndarray, cosines: np.ndarray) -> np.ndarray:
    """float32 distance along the optical axis of ray distances ``t`` (inf stays inf)."""
    return (t * cosines).astype(np.float32)
