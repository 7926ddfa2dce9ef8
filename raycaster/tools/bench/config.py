"""The sizes of a run, its speed targets, and what a section says when it cannot run."""
from __future__ import annotations

from dataclasses import dataclass


class Skipped(Exception):
    """A section or row that cannot run here (a module or peer not installed)."""


@dataclass
class Config:
    """Sizes of one run: ``quick`` is CI-sized (well under two minutes)."""

    quick: bool
    repeats: int
    peer_size: tuple[int, int]
    peer_triangles: int
    scale_triangles: tuple[int, ...]
    scale_size: tuple[int, int]
    scale_images: tuple[tuple[int, int], ...]
    scale_target_size: tuple[int, int]
    sphere_counts: tuple[int, ...]
    shape_size: tuple[int, int]
    sphere_levels: tuple[int, ...]
    cyl_sections: tuple[int, ...]
    aa_size: tuple[int, int]
    aa_spp: tuple[int, ...]
    aa_reference: int
    converge_size: tuple[int, int]

    @classmethod
    def make(cls, quick: bool) -> Config:
        if quick:
            return cls(True, 3, (320, 180), 20_000, (1_000, 20_000), (320, 180), ((160, 120), (320, 240)), (320, 180),
                       (1, 10, 100), (160, 120), (1, 3), (8, 64), (96, 72), (1, 4), 16, (320, 180))
        return cls(False, 7, (1280, 720), 1_000_000, (1_000, 100_000, 1_000_000, 4_000_000), (1280, 720),
                   ((320, 240), (640, 480), (1280, 720), (1920, 1080)), (1920, 1080), (1, 10, 100, 1000), (640, 480),
                   (1, 2, 3, 4, 5, 6, 7), (8, 16, 32, 64, 128, 512, 2048), (320, 240), (1, 4, 16), 64, (1280, 720))


#: the speed targets (medians over rounds of ratios taken per round, on the same rays):
#: the finished shaded image (headlight) at least this fraction of Mitsuba 3's
#: rays-only rate (stretch: the rate itself),
TARGET_MITSUBA = 0.8
STRETCH_MITSUBA = 1.0
#: the same image at least this many times raw two-thread embreex,
TARGET_RAW2 = 1.2
#: the image lit by one point light casting shadows (primary + shadow rays) at least
#: this fraction of Mitsuba 3's rays-only rate on the primary rays (stretch 0.5),
TARGET_SHADOWS_MITSUBA = 0.4
STRETCH_SHADOWS_MITSUBA = 0.5
#: the progressive renderer's first coarse pass within one frame of this many
#: milliseconds, and its finished image within this many (medians of restarts),
TARGET_COARSE_MS = 16.0
TARGET_PROGRESSIVE_MS = 60.0
#: the showcase finished at 1280×720 within this many milliseconds; and while it is
#: orbited at 1024×720 (ORBIT_DEGREES every ORBIT_PERIOD_MS), the finest pass complete
#: over the whole image just before each next turn with blocks of at most this many
#: pixels (medians of the turns)
TARGET_SHOWCASE_MS = 250.0
ORBIT_SIZE = (1024, 720)
ORBIT_DEGREES = 1.0
ORBIT_PERIOD_MS = 33.0
TARGET_ORBIT_BLOCK = 4
#: the largest scaling mesh at ``scale_target_size``: the finished image within this
#: many milliseconds, the peak memory above the level before the mesh was made
#: within this many MB,
TARGET_SCALE_MS = 200.0
TARGET_SCALE_MB = 1236.0
#: at least this many times trimesh's intersects_location,
TARGET_TRIMESH = 3.0
#: and many spheres within this factor of one sphere covering the same area
TARGET_SPHERES = 3.0


def verdict(ok: bool) -> str:
    """How a target line ends: ``met`` or ``MISSED``."""
    return "met" if ok else "MISSED"
