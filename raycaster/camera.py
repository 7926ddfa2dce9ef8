"""The seed lecture's camera: an eye, a towards direction, an up direction and the
horizontal frustum half-angle, and the rays through any set of pixels.

Conventions (the scene format's, docs/scene-format.md): ``right = normalize(towards ×
up)``, ``up = right × towards``; pixel (i, j) is column i from the left and row j from
the top of a W×H image, and its ray passes through the pixel centre::

    D = towards + (2(i + 0.5)/W − 1)·tanΘ·right + (1 − 2(j + 0.5)/H)·tanΘy·up
    tan Θy = tan Θ · H / W
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


def vec3(value, name: str) -> np.ndarray:
    """``value`` as a (3,) float64 vector of finite numbers, or a ValueError that names
    it (``name``, e.g. "camera eye" or "box corner") and shows the value given.

    The one check of a 3-vector at the boundary: the camera, the shapes and the
    command line's ``--eye``/``--towards``/``--up`` all use it."""
    try:
        v = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be three numbers, all finite; got {value!r}") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be three numbers, all finite; got {_plain(v)}")
    return v


def _plain(v) -> str:
    """A vector for messages, its numbers written plainly: (1, 2.5, 1e+300)."""
    return "(" + ", ".join(f"{float(x):.6g}" for x in np.asarray(v).reshape(-1)) + ")"


@dataclass(frozen=True)
class Camera:
    """A pinhole camera.

    Parameters
    ----------
    eye : the eye point, world units.
    towards : the viewing direction (a direction, not a look-at point); normalised.
    up : roughly up; made orthogonal to ``towards`` and normalised.
    half_angle : the horizontal frustum half-angle Θ in radians, in (0, π/2).
    """

    eye: np.ndarray
    towards: np.ndarray
    up: np.ndarray
    half_angle: float
    right: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        eye = vec3(self.eye, "camera eye")
        towards = vec3(self.towards, "camera towards")
        up = vec3(self.up, "camera up")
        try:
            half = float(self.half_angle)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"camera half-angle must be a number, got {self.half_angle!r}") from exc
        if not math.isfinite(half) or not (0.0 < half < math.pi / 2):
            raise ValueError(
                f"camera half-angle must be in (0, pi/2) radians, i.e. (0, 90) degrees; got {half!r} rad"
            )
        tn = np.linalg.norm(towards)
        if tn == 0.0:
            raise ValueError("camera towards direction is zero")
        if np.linalg.norm(up) == 0.0:
            raise ValueError("camera up direction is zero")
        towards = towards / tn
        right = np.cross(towards, up)
        rn = np.linalg.norm(right)
        if rn <= 1e-12 * np.linalg.norm(up):
            raise ValueError(
                f"camera up {_plain(up)} is parallel to towards {_plain(towards)}: no right direction"
            )
        right = right / rn
        up = np.cross(right, towards)
        up = up / np.linalg.norm(up)
        for name, v in (("eye", eye), ("towards", towards), ("up", up), ("right", right)):
            v.setflags(write=False)
            object.__setattr__(self, name, v)
        object.__setattr__(self, "half_angle", half)

    # ------------------------------------------------------------------ helpers
    def replace(self, **changes) -> Camera:
        """A copy with some of eye, towards, up, half_angle replaced."""
        args = dict(eye=self.eye, towards=self.towards, up=self.up, half_angle=self.half_angle)
        args.update(changes)
        return Camera(**args)

    def tan_half_angles(self, width: int, height: int) -> tuple[float, float]:
        """(tan Θ, tan Θy) for a W×H image."""
        tx = math.tan(self.half_angle)
        return tx, tx * height / width

    def __eq__(self, other) -> bool:  # arrays make the dataclass __eq__ ambiguous
        if not isinstance(other, Camera):
            return NotImplemented
        return (
            np.array_equal(self.eye, other.eye)
            and np.array_equal(self.towards, other.towards)
            and np.array_equal(self.up, other.up)
            and self.half_angle == other.half_angle
        )

    __hash__ = None  # mutable-looking arrays: not hashable

    def describe(self) -> str:
        e, t, u = self.eye, self.towards, self.up
        return (
            f"eye ({e[0]:.6g}, {e[1]:.6g}, {e[2]:.6g})  towards ({t[0]:.6g}, {t[1]:.6g}, {t[2]:.6g})  "
            f"up ({u[0]:.6g}, {u[1]:.6g}, {u[2]:.6g})  half-angle {math.degrees(self.half_angle):.6g} deg "
            f"({self.half_angle:.6g} rad)"
        )

    # --------------------------------------------------------------------- rays
    def directions(self, width: int, height: int, x, y) -> np.ndarray:
        """Unit ray directions (N, 3) float64 through image positions.

        ``x``, ``y`` are positions in pixel units measured from the top-left corner of
        the image: the centre of pixel (i, j) is (i + 0.5, j + 0.5). Jittered
        sub-pixel samples pass other positions.
        """
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        tx, ty = self.tan_half_angles(width, height)
        a = (2.0 * x / width - 1.0) * tx
        b = (1.0 - 2.0 * y / height) * ty
        # The basis is orthonormal, so |D|² = 1 + a² + b².
        inv = 1.0 / np.sqrt(1.0 + a * a + b * b)
        d = np.empty(a.shape + (3,), dtype=np.float64)
        r, u, w = self.right, self.up, self.towards
        for k in range(3):
            d[..., k] = (w[k] + a * r[k] + b * u[k]) * inv
        return d

    def pixel_directions(self, width: int, height: int, cols, rows) -> np.ndarray:
        """Unit directions (N, 3) float64 through the centres of pixels (cols, rows)."""
        return self.directions(width, height, np.asarray(cols) + 0.5, np.asarray(rows) + 0.5)

    def project(self, points: np.ndarray, width: int, height: int):
        """Image positions (x, y) in pixel units and depth along ``towards`` of world points.

        Returns (x, y, z): arrays of the points' shape minus the last axis. Points with
        z <= 0 are behind the eye plane and their x, y are meaningless.
        """
        p = np.asarray(points, dtype=np.float64) - self.eye
        z = p @ self.towards
        tx, ty = self.tan_half_angles(width, height)
        with np.errstate(divide="ignore", invalid="ignore"):
            a = (p @ self.right) / (z * tx)
            b = (p @ self.up) / (z * ty)
        x = (a + 1.0) * 0.5 * width
        y = (1.0 - b) * 0.5 * height
        return x, y, z


#: the signed axes a model's up may be named by (``--up +Z``), as unit vectors
AXES = {f"{sign}{name}": float(f"{sign}1") * np.eye(3)[k] for k, name in enumerate("XYZ") for sign in "+-"}
#: the default view of a model: from its front, turned this many degrees to its right
#: and raised this many above it (a three-quarter view, not end-on or side-on)
VIEW_AZIMUTH_DEG = 35.0
VIEW_ELEVATION_DEG = 25.0


def parse_axis(text: str) -> np.ndarray | None:
    """A signed axis (``+Z``, ``-y``, ``Y``: the sign defaults to +) as a unit vector,
    None for any other text."""
    t = text.strip().upper()
    if len(t) == 1:
        t = "+" + t
    v = AXES.get(t)
    return None if v is None else v.copy()


def axis_name(v) -> str | None:
    """``'+Z'`` and the like for a vector along a signed axis, None otherwise."""
    u = np.asarray(v, dtype=np.float64)
    n = float(np.linalg.norm(u))
    if n == 0:
        return None
    for name, axis in AXES.items():
        if np.allclose(u / n, axis, rtol=0, atol=1e-12):
            return name
    return None


def model_axes(up) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(up, front, right) unit vectors of a model whose up is ``up`` (any non-zero
    vector): front is +Z for a model with Y up (the scene format's convention), −Y for
    one with Z up (the CAD convention), in general the first of +Z, −Y, +X that is not
    near ``up``, made perpendicular to it; right = up × front, the right hand of a
    viewer in front of the model looking at it."""
    u = vec3(up, "up")
    n = float(np.linalg.norm(u))
    if n == 0:
        raise ValueError("up must not be the zero vector")
    u = u / n
    for cand in ((0.0, 0.0, 1.0), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0)):
        c = np.array(cand)
        if abs(float(c @ u)) < 0.9:
            f = c - float(c @ u) * u
            f /= np.linalg.norm(f)
            return u, f, np.cross(u, f)
    raise AssertionError("unreachable: the three candidates are orthogonal")


def overview(centre, radius: float, width: int, height: int, up=(0.0, 1.0, 0.0), half_angle: float = 0.5) -> Camera:
    """The default camera of a model: a three-quarter view from its front and above
    (``VIEW_AZIMUTH_DEG`` to the right, ``VIEW_ELEVATION_DEG`` up, ``model_axes``)
    looking at ``centre``, ``up`` up, horizontal half-angle ``half_angle`` (radians),
    at the distance where a sphere of ``radius`` about ``centre`` fits both
    half-angles of a width×height image."""
    u, f, r = model_axes(up)
    az, el = math.radians(VIEW_AZIMUTH_DEG), math.radians(VIEW_ELEVATION_DEG)
    d = math.cos(el) * (math.cos(az) * f + math.sin(az) * r) + math.sin(el) * u
    half_y = math.atan(math.tan(half_angle) * height / width)
    dist = float(radius) / math.sin(min(half_angle, half_y))
    return Camera(np.asarray(centre, dtype=np.float64) + dist * d, -d, u, half_angle)
