"""6. Work skipped: rays cast against W×H, shape tests against the naive count."""
from __future__ import annotations

import math

import numpy as np

from raycaster.camera import Camera
from raycaster.scene import Scene, headlight

from ..table import Table
from .config import Config, Skipped
from .scenes import progressive_module, showcase, sphere_grid


def section_work(cfg: Config, ctx: dict) -> list[Table]:
    """6. Work skipped: rays cast against W×H, shape tests against the naive count."""
    from raycaster.render import TILE, View, tiles  # render's own tiling, as it culls

    W, H = cfg.scale_size
    tab = Table("work_skipped", f"work skipped at {W}x{H}",
                ["scene", "pixels", "rays cast", "pixels without a ray %", "empty tiles", "tiles",
                 "shape tests", "naive tests", "tests skipped %"])
    count = cfg.sphere_counts[-1]
    r = 3.0 / (2.5 * math.ceil(math.sqrt(count)))
    far = Camera((0.0, 0.0, 30.0), (0, 0, -1), (0, 1, 0), 0.5)
    cases = [("showcase.scn", showcase(), None),
             (f"{count} spheres", Scene(sphere_grid(count, r), [], [headlight()], None, (0, 0, 0), (0.3, 0.3, 0.3)),
              far),
             ("mesh, small in view", ctx["peer_scene"], Camera((0, 0, 6.0), (0, 0, -1), (0, 1, 0), 0.5))]
    try:
        prog = progressive_module()
    except Skipped as exc:
        prog = None
        tab.notes.append(f"rays cast by the progressive renderer: skipped: {exc}")
    for name, scene, cam in cases:
        cam = cam or scene.camera_or_default(W, H)
        view = View(scene, cam, W, H)
        tests = 0
        for x0, y0, w, h in tiles(W, H, TILE):
            xs = np.arange(x0, x0 + w) + 0.5
            ys = np.arange(y0, y0 + h) + 0.5
            X, Y = np.meshgrid(xs, ys)
            for _k, rows in view.candidates(X.ravel(), Y.ravel(), (xs[0], xs[-1], ys[0], ys[-1])):
                tests += w * h if rows is None else len(rows)
        naive = len(scene.shapes) * W * H
        rays = empty = ntiles = None
        if prog is not None:
            with prog.ProgressiveRenderer(scene, cam, W, H) as pr:
                pr.wait()
                rays = pr.stats.rays
            tiles_empty = prog._empty_tiles(view)  # the renderer's own test of its 64×64 tiles
            empty, ntiles = int(tiles_empty.sum()), int(tiles_empty.size)
        tab.add(name, W * H, rays, None if rays is None else 100 * (1 - rays / (W * H)), empty, ntiles,
                tests, naive, 100 * (1 - tests / naive) if naive else None)
    tab.notes.append("shape tests: primary rays tried against analytic shapes by render()'s screen-space "
                     "culling (meshes go to Embree's BVH); rays cast: the progressive renderer's count, which "
                     "skips tiles the scene's projected bounds miss")
    return [tab]
