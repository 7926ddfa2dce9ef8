"""6. Work skipped: the rays the progressive renderer casts against W×H."""
from __future__ import annotations

import math

from raycaster.camera import Camera
from raycaster.scene import Scene, headlight

from ..table import Table
from .config import Config, Skipped
from .scenes import progressive_module, showcase, sphere_grid


def section_work(cfg: Config, ctx: dict) -> list[Table]:
    """6. Work skipped: the rays the progressive renderer casts for a finished image
    against W×H, and the 64×64 tiles it fills without a ray (the scene's projected
    bounds miss them). Shape tests are not counted: every ray goes through the compiled
    walk of its scene's structure, whose cost the ``accel`` section measures."""
    from raycaster.render import View

    try:
        prog = progressive_module()
    except Skipped as exc:
        raise Skipped(f"rays cast by the progressive renderer: {exc}") from None
    W, H = cfg.scale_size
    tab = Table("work_skipped", f"work skipped at {W}x{H}",
                ["scene", "pixels", "rays cast", "pixels without a ray %", "empty tiles", "tiles"])
    count = cfg.sphere_counts[-1]
    r = 3.0 / (2.5 * math.ceil(math.sqrt(count)))
    far = Camera((0.0, 0.0, 30.0), (0, 0, -1), (0, 1, 0), 0.5)
    cases = [("showcase.scn", showcase(), None),
             (f"{count} spheres", Scene(sphere_grid(count, r), [], [headlight()], None, (0, 0, 0), (0.3, 0.3, 0.3)),
              far),
             ("mesh, small in view", ctx["peer_scene"], Camera((0, 0, 6.0), (0, 0, -1), (0, 1, 0), 0.5))]
    for name, scene, cam in cases:
        cam = cam or scene.camera_or_default(W, H)
        with prog.ProgressiveRenderer(scene, cam, W, H) as pr:
            pr.wait()
            rays = pr.stats.rays
        empty = prog._empty_tiles(View(scene, cam, W, H))  # the renderer's own test of its 64×64 tiles
        tab.add(name, W * H, rays, 100 * (1 - rays / (W * H)), int(empty.sum()), int(empty.size))
    tab.notes.append("rays cast: the progressive renderer's count for the finished image (anti-aliasing samples "
                     "included where it adds them), which skips the tiles the scene's projected bounds miss")
    return [tab]
