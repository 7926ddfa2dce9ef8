"""Writing images: 8-bit RGB PNGs with the camera that made them recorded in PNG text
chunks, so that ``raycast render`` can make the same picture again.

Used by the command line and by the viewer's screenshots alike.
"""
from __future__ import annotations

import os
from typing import BinaryIO

import numpy as np


def save_png(rgb: np.ndarray, dest: str | os.PathLike | BinaryIO, text: dict[str, str] | None = None) -> None:
    """Write an (H, W, 3) uint8 image as an 8-bit RGB PNG to a path or an open binary
    file, with ``text`` as PNG text chunks."""
    from PIL import Image, PngImagePlugin

    info = None
    if text:
        info = PngImagePlugin.PngInfo()
        for k, v in text.items():
            info.add_text(k, v)
    Image.fromarray(np.ascontiguousarray(rgb), "RGB").save(dest, format="PNG", pnginfo=info)


def camera_text(cam, scene_path: str, mode: str) -> dict[str, str]:
    """The PNG text chunks that record how an image was made: ``raycast:camera`` is
    ``eye;towards;up;half_angle`` (comma-separated floats, the half-angle in radians,
    written so that they read back exactly), ``raycast:scene`` the scene's absolute
    path and ``raycast:mode`` the display mode."""
    e, t, u = cam.eye, cam.towards, cam.up

    def f(v):
        return ",".join(repr(float(x)) for x in v)

    return {
        "raycast:camera": f"{f(e)};{f(t)};{f(u)};{float(cam.half_angle)!r}",
        "raycast:scene": os.path.abspath(scene_path),
        "raycast:mode": mode,
    }
