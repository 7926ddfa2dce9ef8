"""A lattice scene whose shapes' faces lie on the structures' cell and split planes, and
rays that run exactly along those planes: the hardest case for a walk's boundary rules
(shared by the tests of the structures and of the compiled walks)."""
import numpy as np

from raycaster.accel import build
from raycaster.shapes import Box, Sphere


def lattice_scene_and_rays(n: int, diagonal_components=(-1.0, 0.0, 1.0), seed: int = 11):
    """(shapes, o, d): spheres and boxes on a 9×9×3 lattice; ``n`` axis-aligned rays
    with coordinates exactly on the grid's, octree's and kd-tree's planes, then 2,000
    diagonal rays through lattice corners with components from ``diagonal_components``."""
    shapes = []
    for x in range(-4, 5):
        for y in range(-4, 5):
            for z in (-2, 0, 2):
                shapes.append(Sphere((x, y, z), 0.5) if (x + y + z) % 2 else
                              Box((x - 0.5, y - 0.5, z - 0.5), (x + 0.5, y + 0.5, z + 0.5)))
    planes = set(np.arange(-4.5, 5.0, 0.5).tolist())
    for kind in ("grid", "octree", "bsp"):
        a = build(shapes, kind)
        if kind == "grid":
            for axis in range(3):
                planes.update((a.lo[axis] + np.arange(a.res[axis] + 1) * a.h[axis]).tolist())
        else:
            planes.update(np.unique(np.concatenate([a.node_lo, a.node_hi])).tolist())
    p = np.array(sorted(planes))
    rng = np.random.default_rng(seed)
    axis = rng.integers(0, 3, n)
    d = np.zeros((n, 3))
    d[np.arange(n), axis] = rng.choice([-1.0, 1.0], n)
    o = rng.choice(p, size=(n, 3))
    o[np.arange(n), axis] = rng.uniform(-7, 7, n)
    m = 2000
    od = rng.choice(p, size=(m, 3))
    dd = rng.choice(list(diagonal_components), size=(m, 3))
    dd[np.all(dd == 0, axis=1), 0] = 1.0
    dd /= np.linalg.norm(dd, axis=1)[:, None]
    return shapes, np.concatenate([o, od]), np.concatenate([d, dd]), rng
