"""Writing images: 8-bit RGB PNGs with the camera that made them recorded in PNG text
chunks, so that ``raycast render`` can make the same picture again.

Used by the command line and by the viewer's screenshots alike. A file is never
half-written: the image goes to a temporary file in the target's folder, which then
takes the target's name in one step (``write_file``); where it fails or is interrupted
the old file is intact and no temporary is left.
"""
from __future__ import annotations

import contextlib
import errno
import os
import secrets
from collections.abc import Callable
from typing import BinaryIO

import numpy as np

from .userio import plain_text

#: the temporary files being written now: ``remove_temporaries`` deletes them when the
#: process is ended at once (the command line's Ctrl-C), where no ``except`` runs
_pending: set[str] = set()


def remove_temporaries() -> None:
    """Delete the temporary files that ``write_file`` calls still in progress are
    filling (their targets are untouched); for a process about to end without unwinding."""
    for tmp in list(_pending):
        with contextlib.suppress(OSError):
            os.unlink(tmp)
    _pending.clear()


def _create_temporary(folder: str) -> tuple[int, str]:
    """A new empty file ``.raycast-XXXX.part`` in ``folder``, open for writing, and its
    name, known to ``_pending`` from before it exists until ``write_file`` is done."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0) | getattr(os, "O_CLOEXEC", 0)
    while True:
        tmp = os.path.join(folder, f".raycast-{secrets.token_hex(6)}.part")
        _pending.add(tmp)
        try:
            return os.open(tmp, flags, 0o600), tmp
        except FileExistsError:
            _pending.discard(tmp)  # someone else's: never removed by us
        except BaseException:
            _pending.discard(tmp)
            raise


def write_file(path: str | os.PathLike, write: Callable[[BinaryIO], None], *, replace: bool = True) -> None:
    """Write a file completely or not at all: ``write(f)`` fills a temporary file in
    the same folder, which then becomes ``path``. With ``replace=False`` an existing
    ``path`` is never replaced (``FileExistsError``, and nothing is written), also
    when another process takes the name meanwhile. The new file gets the usual
    permissions (0o666 less the umask). Where it fails or is interrupted, the old file
    is intact and no temporary is left (also when the process is ended at once, by
    ``remove_temporaries``)."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = _create_temporary(folder)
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
            _take_name(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    finally:
        _pending.discard(tmp)


#: errors of os.link on file systems without hard links (FAT, some network and FUSE mounts)
_NO_LINKS = {errno.EPERM, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EMLINK, errno.ENOSYS}


def _take_name(tmp: str, path: str) -> None:
    """Give the complete file ``tmp`` the name ``path`` unless that name exists
    (``FileExistsError``). A hard link takes the name atomically; where the file system
    has none, the name is first created exclusively (empty, ours) and then replaced."""
    try:
        os.link(tmp, path)
    except OSError as exc:
        if isinstance(exc, FileExistsError) or exc.errno not in _NO_LINKS:
            raise
        os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        try:
            os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(path)  # the empty file we created
            raise
    else:
        os.unlink(tmp)


def save_png(rgb: np.ndarray, path: str | os.PathLike, text: dict[str, str] | None = None, *,
             replace: bool = True) -> None:
    """Write an (H, W, 3) uint8 image as an 8-bit RGB PNG with ``text`` as PNG text
    chunks, through ``write_file`` (``replace=False``: never over an existing file)."""
    from PIL import Image, PngImagePlugin

    info = None
    if text:
        info = PngImagePlugin.PngInfo()
        for k, v in text.items():
            info.add_text(k, v)
    image = Image.fromarray(np.ascontiguousarray(rgb), "RGB")
    write_file(path, lambda f: image.save(f, format="PNG", pnginfo=info), replace=replace)


def save_npy(array: np.ndarray, path: str | os.PathLike) -> None:
    """Write an array as a ``.npy`` file through ``write_file``."""
    write_file(path, lambda f: np.save(f, array))


def camera_text(cam, scene_path: str, mode: str, appearance: bool = True) -> dict[str, str]:
    """The PNG text chunks that record how an image was made: ``raycast:camera`` is
    ``eye;towards;up;half_angle`` (comma-separated floats, the half-angle in radians,
    written so that they read back exactly), ``raycast:scene`` the scene's absolute
    path, ``raycast:mode`` the display mode and ``raycast:appearance`` ``on`` or ``off``
    (the meshes' own appearance drawn or not).

    The scene's path is stored as text (an iTXt chunk, UTF-8, where it is not Latin-1);
    a file name that is not valid UTF-8 (a Linux name can be any bytes) is stored as
    ``raycaster.userio.plain_text`` writes it: each byte that is not part of a UTF-8
    character as ``\\xNN``."""
    e, t, u = cam.eye, cam.towards, cam.up

    def f(v):
        return ",".join(repr(float(x)) for x in v)

    return {
        "raycast:camera": f"{f(e)};{f(t)};{f(u)};{float(cam.half_angle)!r}",
        "raycast:scene": plain_text(os.path.abspath(scene_path)),
        "raycast:mode": mode,
        "raycast:appearance": "on" if appearance else "off",
    }
