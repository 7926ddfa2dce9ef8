"""Screenshot files for the viewer: F12 saves ``raycast-YYYYMMDD-HHMMSS.png`` in a chosen
folder, with a counter suffix (``-2``, ``-3`` …) when a name is taken; ``--screenshot
PATH`` saves to PATH, replacing it (the user named it).

Both are written whole or not at all (``raycaster.images.write_file``): the image goes to
a temporary file in the target's folder, which then takes the final name in one step, so
a full disk or an interrupt leaves any earlier file intact and no temporary behind. An
F12 screenshot never replaces a file: its final name is taken exclusively, so a name that
another process (or a second F12 in the same second) takes between the check and the
write moves on to the next counter. The image and its camera text chunks are written by
the core, the same way ``raycast render`` writes them.
"""
from __future__ import annotations

import os
import time

import numpy as np

from raycaster import images


def screenshot_name(folder: str, when: float | None = None) -> str:
    """``folder/raycast-YYYYMMDD-HHMMSS.png`` (``when`` in seconds since the epoch, shown
    in local time; None: now) — the first of ``…-HHMMSS.png``, ``…-HHMMSS-2.png``,
    ``…-3.png`` … that does not exist yet."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(when))
    base = os.path.join(folder, f"raycast-{stamp}")
    path, n = base + ".png", 1
    while os.path.exists(path):
        n += 1
        path = f"{base}-{n}.png"
    return path


def save_new_png(rgb: np.ndarray, folder: str, text: dict[str, str], when: float | None = None) -> str:
    """Save the (H, W, 3) uint8 image ``rgb`` with PNG text chunks ``text`` under a fresh
    ``screenshot_name``; returns the path. Never replaces a file, and leaves none behind
    when writing fails (the error is raised)."""
    while True:
        path = screenshot_name(folder, when)
        try:
            images.save_png(rgb, path, text, replace=False)
        except FileExistsError:
            continue  # taken since screenshot_name looked: the next counter
        return path


def save_screenshot(rgb: np.ndarray, text: dict[str, str], *, named: str | None = None,
                    folder: str = ".", when: float | None = None) -> str:
    """Save a screenshot and return its path: to ``named`` (replaced in one step if it
    exists), or else under a fresh ``screenshot_name`` in ``folder`` (see
    ``save_new_png``)."""
    if named is not None:
        images.save_png(rgb, named, text, replace=True)
        return named
    return save_new_png(rgb, folder, text, when)
