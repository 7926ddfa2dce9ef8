"""Writing images: 8-bit RGB PNGs with the camera that made them recorded in PNG text
chunks, so that ``raycast render`` can make the same picture again.

Used by the command line and by the viewer's screenshots alike. A file is never
half-written: the image goes to a temporary file in the target's folder, which then
takes the target's name in one step (``write_file``); where it fails or is interrupted
the old file is intact and no temporary is left.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable
from typing import BinaryIO

import numpy as np


def write_file(path: str | os.PathLike, write: Callable[[BinaryIO], None], *, replace: bool = True) -> None:
    """Write a file completely or not at all: ``write(f)`` fills a temporary file in
    the same folder, which then becomes ``path``. With ``replace=False`` an existing
    ``path`` is never replaced (``FileExistsError``, and nothing is written), also
    when another process takes the name meanwhile. The new file gets the usual
    permissions (0o666 less the umask)."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".raycast-", suffix=".part", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        if replace:
            os.replace(tmp, path)
        else:
            os.link(tmp, path)  # fails if path exists: the name is taken atomically
            os.unlink(tmp)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def save_png(rgb: np.ndarray, path: str | os.PathLike | BinaryIO, text: dict[str, str] | None = None, *,
             replace: bool = True) -> None:
    """Write an (H, W, 3) uint8 image as an 8-bit RGB PNG with ``text`` as PNG text
    chunks, to a path through ``write_file`` (``replace=False``: never over an existing
    file), or into an open binary file."""
    from PIL import Image, PngImagePlugin

    info = None
    if text:
        info = PngImagePlugin.PngInfo()
        for k, v in text.items():
            info.add_text(k, v)
    image = Image.fromarray(np.ascontiguousarray(rgb), "RGB")
    if hasattr(path, "write"):
        image.save(path, format="PNG", pnginfo=info)
        return
    write_file(path, lambda f: image.save(f, format="PNG", pnginfo=info), replace=replace)


def save_npy(array: np.ndarray, path: str | os.PathLike) -> None:
    """Write an array as a ``.npy`` file through ``write_file``."""
    write_file(path, lambda f: np.save(f, array))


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
