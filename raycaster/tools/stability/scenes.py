"""The stability checks' geometry: closed test meshes (made with trimesh, or the COS
426 teapot from a folder the caller names), one of each analytic primitive, a mixed
scene, random unit vectors and an orbiting camera."""
from __future__ import annotations

import math
import os

import numpy as np

from raycaster import shapes as S
from raycaster.camera import Camera
from raycaster.meshes import Mesh
from raycaster.meshfiles import load_mesh_file
from raycaster.scene import Scene


def icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """A unit icosphere: 20·4^s triangles, closed, outward."""
    import trimesh

    m = trimesh.creation.icosphere(subdivisions)
    return np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)


def jittered_uv_sphere(count: int = 48, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A closed UV sphere whose vertices are moved radially by up to ±5 % at random."""
    import trimesh

    m = trimesh.creation.uv_sphere(radius=1.0, count=[count, count])
    rng = np.random.default_rng(seed)
    v = np.asarray(m.vertices, np.float64) * rng.uniform(0.95, 1.05, (len(m.vertices), 1))
    return v, np.asarray(m.faces, np.int64)


def subdivided_cube(times: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """The cube [−1, 1]³ with each face split 4^times ways (many coplanar edges)."""
    import trimesh

    m = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    for _ in range(times):
        m = m.subdivide()
    return np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)


def torus() -> tuple[np.ndarray, np.ndarray]:
    """A closed, non-convex torus (major radius 1, minor 0.35)."""
    import trimesh

    m = trimesh.creation.torus(1.0, 0.35, major_sections=64, minor_sections=32)
    return np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)


def teapot(cos426: str | None) -> tuple[np.ndarray, np.ndarray] | None:
    """The COS 426 teapot (closed), ``teapot.off`` in the folder ``cos426`` of the
    COS 426 example scenes, or None where no folder is given or it has no teapot."""
    path = os.path.join(cos426, "teapot.off") if cos426 else None
    if path is None or not os.path.isfile(path):
        return None
    v, f, _ = load_mesh_file(path)
    return v, f


def winding_number(v: np.ndarray, f: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Generalised winding number of points p (N, 3) for a closed mesh: the sum of the
    triangles' solid angles over 4π (Van Oosterom & Strackee); 1 inside, 0 outside."""
    out = np.zeros(len(p))
    tri = v[f]
    for s in range(0, len(p), 256):
        a = tri[None, :, 0, :] - p[s:s + 256, None, :]
        b = tri[None, :, 1, :] - p[s:s + 256, None, :]
        c = tri[None, :, 2, :] - p[s:s + 256, None, :]
        la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
        num = np.sum(a * np.cross(b, c), axis=2)
        den = (la * lb * lc + np.sum(a * b, axis=2) * lc + np.sum(a * c, axis=2) * lb
               + np.sum(b * c, axis=2) * la)
        out[s:s + 256] = np.sum(2.0 * np.arctan2(num, den), axis=1) / (4.0 * math.pi)
    return out


def interior_points(v: np.ndarray, f: np.ndarray, n: int, rng) -> np.ndarray:
    """n random points uniform over the inside of a closed mesh (winding number > 0.5)."""
    lo, hi = v.min(axis=0), v.max(axis=0)
    got = []
    total = 0
    while total < n:
        p = rng.uniform(lo, hi, (4 * n, 3))
        p = p[winding_number(v, f, p) > 0.5]
        got.append(p)
        total += len(p)
    return np.concatenate(got)[:n]


def unit_vectors(n: int, rng) -> np.ndarray:
    d = rng.normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def analytic_primitives() -> dict[str, S.Shape]:
    """One of each analytic primitive, about unit size near the origin."""
    rot = np.eye(4)
    c, s = math.cos(0.6), math.sin(0.6)
    rot[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag([1.2, 0.5, 0.8])
    rot[:3, 3] = (0.1, -0.2, 0.05)
    return {
        "sphere": S.Sphere((0.1, -0.05, 0.0), 0.9),
        "plane": S.Plane((0.0, -0.3, 0.0), (0.1, 1.0, 0.2)),
        "triangle": S.Triangle((-1.0, -0.8, 0.1), (1.1, -0.6, -0.2), (0.0, 0.9, 0.3)),
        "box": S.Box((-0.7, -0.5, -0.6), (0.6, 0.8, 0.5)),
        "cylinder": S.Cylinder((0.0, 0.0, 0.0), 0.6, 1.4),
        "cone": S.Cone((0.0, 0.0, 0.0), 0.7, 1.5),
        "ellipsoid": S.Ellipsoid((0.0, 0.0, 0.0), (1.0, 0.6, 0.4)),
        "polygon": S.Polygon([(-1, -1, 0), (1, -1, 0.2), (0.2, 0, 0.12), (1, 1, 0.2), (-1, 1, 0)]),
        "transformed sphere": S.Transformed(S.Sphere((0.0, 0.0, 0.0), 1.0), rot),
    }


def mixed_primitives() -> list:
    """A 5k-triangle icosphere, every bounded analytic primitive at 0.4 scale around
    it, and a floor plane."""
    v, f = icosphere(4)
    prims = [Mesh(0.6 * v + (0.5, 0.2, 0.3), f, name="icosphere")] + [
        moved(s, (1.6 * math.cos(k), 0.4 * math.sin(2 * k), 1.6 * math.sin(k)))
        for k, s in enumerate(analytic_primitives().values()) if not isinstance(s, S.Plane)]
    prims.append(S.Plane((0.0, -1.2, 0.0), (0.0, 1.0, 0.0)))
    return prims


def moved(p, offset):
    """A primitive scaled by 0.4 about the origin and moved by offset (world units)."""
    if isinstance(p, Mesh):
        return Mesh(p.vertices + offset, p.faces, name=p.name)
    M = np.diag([0.4, 0.4, 0.4, 1.0])
    M[:3, 3] = offset
    if isinstance(p, S.Plane):
        return S.Plane(p.point + offset, p.n)
    return S.Transformed(p, M) if not isinstance(p, S.Transformed) else S.Transformed(p.shape, M @ p.matrix)


def translated(p, offset):
    """A primitive moved by offset (world units)."""
    if isinstance(p, Mesh):
        return Mesh(p.vertices + offset, p.faces, name=p.name)
    return p.shifted(np.asarray(offset, dtype=np.float64))


def orbit_camera(scene: Scene, azimuth: float, elevation: float, distance: float,
                  half_angle: float = 0.45) -> Camera:
    """A camera on a sphere of ``distance``·radius about the scene's centre, looking at it."""
    r = scene.radius * distance
    w = np.array([math.cos(elevation) * math.sin(azimuth), math.sin(elevation),
                  math.cos(elevation) * math.cos(azimuth)])
    return Camera(scene.centre + r * w, -w, (0.0, 1.0, 0.0), half_angle)
