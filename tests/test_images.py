"""Image files are written whole or not at all, and screenshots never replace a file."""
import os

import numpy as np
import pytest
from PIL import Image

from raycaster import images


def _rgb(h=3, w=4, seed=0):
    return np.random.default_rng(seed).integers(0, 256, (h, w, 3), dtype=np.uint8)


def test_png_roundtrip_with_text(tmp_path):
    rgb = _rgb()
    out = tmp_path / "a.png"
    images.save_png(rgb, out, {"raycast:mode": "ids"})
    im = Image.open(out)
    assert im.mode == "RGB" and im.text["raycast:mode"] == "ids"
    assert np.array_equal(np.asarray(im), rgb)
    assert os.listdir(tmp_path) == ["a.png"]


def test_failed_write_keeps_old_file_and_leaves_no_temporary(tmp_path):
    out = tmp_path / "a.png"
    images.save_png(_rgb(seed=1), out)
    before = out.read_bytes()

    def broken(f):
        f.write(b"half an image")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        images.write_file(out, broken)
    assert out.read_bytes() == before
    assert os.listdir(tmp_path) == ["a.png"]


def test_interrupt_keeps_old_file(tmp_path):
    out = tmp_path / "a.npy"
    images.save_npy(np.arange(5), out)

    def interrupted(f):
        f.write(b"\x93NUMPY")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        images.write_file(out, interrupted)
    assert np.array_equal(np.load(out), np.arange(5))
    assert os.listdir(tmp_path) == ["a.npy"]


def test_no_replace_refuses_an_existing_file(tmp_path):
    out = tmp_path / "shot.png"
    out.write_bytes(b"the user's file")
    with pytest.raises(FileExistsError):
        images.save_png(_rgb(), out, replace=False)
    assert out.read_bytes() == b"the user's file"
    assert os.listdir(tmp_path) == ["shot.png"]


def test_replace_and_permissions(tmp_path):
    out = tmp_path / "a.png"
    out.write_bytes(b"old")
    images.save_png(_rgb(), out)
    assert out.read_bytes().startswith(b"\x89PNG")
    umask = os.umask(0)
    os.umask(umask)
    assert (out.stat().st_mode & 0o777) == (0o666 & ~umask)
