"""The benchmark's scenes, cameras and rays: a bumpy sphere of any size, a grid of
spheres, the showcase scene, and the error of an image against another."""
from __future__ import annotations

import copy
import importlib
import math

import numpy as np

from raycaster.camera import Camera
from raycaster.meshes import Mesh
from raycaster.scene import Light, Scene, headlight
from raycaster.scenefile import load_scene
from raycaster.shapes import Sphere
from raycaster.userio import default_scene_path

from .config import Skipped

#: the side of the square tiles of pixel-centre rays the peers trace, one tile a task
PEER_TILE = 128


def bumpy_sphere(triangles: int) -> tuple[np.ndarray, np.ndarray]:
    """A closed, non-convex test mesh of about ``triangles`` triangles: a unit sphere
    with radial bumps (r = 1 + 0.08·sin 7θ·sin 5φ) on an n × 2n latitude-longitude
    grid closed by two pole fans (4n² triangles)."""
    nv = max(2, int(round(math.sqrt(triangles / 4))))
    nu = 2 * nv
    th = (np.arange(nv) + 1) / (nv + 1) * np.pi
    ph = np.arange(nu) / nu * 2 * np.pi
    T, P = np.meshgrid(th, ph, indexing="ij")
    r = 1 + 0.08 * np.sin(7 * T) * np.sin(5 * P)
    v = np.stack([r * np.sin(T) * np.cos(P), r * np.cos(T), r * np.sin(T) * np.sin(P)], -1).reshape(-1, 3)
    v = np.vstack([v, [[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]]])
    idx = np.arange(nv * nu).reshape(nv, nu)
    a, b = idx[:-1], np.roll(idx[:-1], -1, 1)
    c, d = idx[1:], np.roll(idx[1:], -1, 1)
    top, bottom = nv * nu, nv * nu + 1
    f = np.concatenate([
        np.stack([a, b, c], -1).reshape(-1, 3), np.stack([b, d, c], -1).reshape(-1, 3),
        np.stack([np.full(nu, top), np.roll(idx[0], -1), idx[0]], -1),
        np.stack([np.full(nu, bottom), idx[-1], np.roll(idx[-1], -1)], -1),
    ])
    return v, f


def mesh_scene_of(v: np.ndarray, f: np.ndarray, name: str) -> Scene:
    """A bare mesh as the scene format renders one: default material, headlight, ambient 0.3."""
    return Scene([Mesh(v, f, name=name)], [], [headlight()], None, (0, 0, 0), (0.3, 0.3, 0.3), path=name)


def mesh_camera(scene: Scene) -> Camera:
    """A view in which the bumpy sphere fills most of a 16:9 image (about 70 % of rays hit)."""
    r = scene.radius / math.sqrt(3)  # the bumpy sphere's radius (its box is a cube)
    return Camera(scene.centre + np.array([0.0, 0.3, 2.6]) * r, (0.0, -0.1, -1.0), (0.0, 1.0, 0.0), 0.5)


def point_lit(scene: Scene) -> Scene:
    """The scene (its meshes and their Embree scene shared, not rebuilt) lit by one
    white point light that casts shadows, above, right of and behind the bench camera
    (the bumps shadow one another), instead of the headlight."""
    scene.embree.commit()  # built once, shared by the copy
    lit = copy.copy(scene)
    r = scene.radius / math.sqrt(3)
    lit.lights = [Light("point", (1.0, 1.0, 1.0), position=scene.centre + np.array([1.5, 2.0, 2.0]) * r)]
    return lit


def pixel_centres(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    ys, xs = np.mgrid[0:height, 0:width]
    return xs.ravel() + 0.5, ys.ravel() + 0.5


def tile_rays(camera: Camera, centre: np.ndarray, width: int, height: int):
    """The pixel-centre rays of the image in centred float32 coordinates, cut into
    PEER_TILE × PEER_TILE tiles: (eye (3,) float32, list of (k, 3) float32 direction
    arrays)."""
    n = PEER_TILE
    x, y = pixel_centres(width, height)
    d = camera.directions(width, height, x, y).astype(np.float32).reshape(height, width, 3)
    chunks = [np.ascontiguousarray(d[y0:y0 + n, x0:x0 + n].reshape(-1, 3))
              for y0 in range(0, height, n) for x0 in range(0, width, n)]
    return (camera.eye - centre).astype(np.float32), chunks


def sphere_grid(count: int, radius: float) -> list:
    """``count`` spheres of ``radius`` on a square grid in the z = 0 plane, 2.5 r apart."""
    k = int(math.ceil(math.sqrt(count)))
    idx = np.arange(count)
    cx = (idx % k - (k - 1) / 2) * 2.5 * radius
    cy = (idx // k - (k - 1) / 2) * 2.5 * radius
    return [Sphere((x, y, 0.0), radius) for x, y in zip(cx, cy, strict=True)]


def showcase() -> Scene:
    """The project's showcase scene (the default of ``raycast``)."""
    return load_scene(default_scene_path())


def progressive_module():
    """``raycaster.progressive``, or Skipped where it cannot be imported."""
    try:
        return importlib.import_module("raycaster.progressive")
    except ImportError as exc:
        raise Skipped(f"raycaster.progressive is not available ({exc})") from None


def image_error(img: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """(RMSE in 8-bit levels over all channels, fraction of pixels not equal)."""
    diff = img.astype(np.float64) - ref
    return float(np.sqrt(np.mean(diff * diff))), float(np.mean(np.any(img != ref, axis=-1)))
