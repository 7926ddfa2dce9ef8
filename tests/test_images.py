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


def test_a_full_disk_at_the_flush_keeps_the_old_file_and_leaves_nothing(tmp_path, monkeypatch):
    # ENOSPC often shows only when the data reaches the disk (fsync), after every write succeeded.
    out = tmp_path / "a.png"
    images.save_png(_rgb(seed=2), out)
    before = out.read_bytes()

    def full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(images.os, "fsync", full)
    with pytest.raises(OSError, match="No space"):
        images.save_png(_rgb(seed=3), out)
    assert out.read_bytes() == before and os.listdir(tmp_path) == ["a.png"]


def test_a_failed_rename_keeps_the_old_file_and_leaves_no_temporary(tmp_path, monkeypatch):
    # The write succeeded but the last step fails (a full disk's metadata, EXDEV, ...).
    out = tmp_path / "a.npy"
    images.save_npy(np.arange(3), out)

    def refuse(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(images.os, "replace", refuse)
    with pytest.raises(OSError):
        images.save_npy(np.arange(7), out)
    assert np.array_equal(np.load(out), np.arange(3)) and os.listdir(tmp_path) == ["a.npy"]


def test_without_hard_links_an_existing_name_is_still_never_replaced(tmp_path, monkeypatch):
    def no_links(src, dst):
        raise OSError(1, "Operation not permitted")  # EPERM: what FAT and some FUSE mounts answer

    monkeypatch.setattr(images.os, "link", no_links)
    taken = tmp_path / "taken.png"
    taken.write_bytes(b"theirs")
    with pytest.raises(FileExistsError):
        images.save_png(_rgb(), taken, replace=False)
    assert taken.read_bytes() == b"theirs"
    fresh = tmp_path / "fresh.png"
    images.save_png(_rgb(seed=4), fresh, replace=False)
    assert np.array_equal(np.asarray(Image.open(fresh)), _rgb(seed=4))
    assert sorted(os.listdir(tmp_path)) == ["fresh.png", "taken.png"]


def test_temporaries_in_progress_are_removed_for_a_process_that_ends_at_once(tmp_path):
    # What the command line's Ctrl-C handler calls before os._exit: no except runs then.
    out = tmp_path / "a.png"
    out.write_bytes(b"old")
    seen = []

    def write(f):
        f.write(b"half")
        seen.extend(n for n in os.listdir(tmp_path) if n != "a.png")
        images.remove_temporaries()
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        images.write_file(out, write)
    assert len(seen) == 1 and seen[0].startswith(".raycast-") and seen[0].endswith(".part")
    assert out.read_bytes() == b"old" and os.listdir(tmp_path) == ["a.png"]
    assert not images._pending


def test_a_scene_path_that_is_not_utf8_is_stored_escaped(tmp_path):
    from raycaster import Camera

    cam = Camera((0, 0, 5), (0, 0, -1), (0, 1, 0), 0.5)
    name = os.fsdecode(b"sc\xffene-\xc3\xa9.scn")  # an undecodable byte, then a valid UTF-8 é
    text = images.camera_text(cam, os.path.join(str(tmp_path), name), "shaded")
    assert text["raycast:scene"] == os.path.join(str(tmp_path), "sc\\xffene-é.scn")
    out = tmp_path / "a.png"
    images.save_png(_rgb(), out, text)
    assert Image.open(out).text["raycast:scene"] == text["raycast:scene"]
    text = images.camera_text(cam, os.path.join(str(tmp_path), "plain-ü.scn"), "ids")
    assert text["raycast:scene"].endswith("plain-ü.scn")  # valid names are stored as they are


def test_bench_csv_and_plots_are_written_whole_or_not_at_all(tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    from raycaster.tools.bench import plots
    from raycaster.tools.table import Table

    tab = Table("timing", "t", ["a", "b"], [[1, 2.5]])
    assert open(tab.write_csv(str(tmp_path)), newline="").read() == "a,b\r\n1,2.5\r\n"
    curves = {"aa": [(1, 2.0, 3.0), (4, 5.0, 1.0)]}
    [png] = plots.write_plots(curves, str(tmp_path))
    good_csv, good_png = (tmp_path / "timing.csv").read_bytes(), open(png, "rb").read()
    assert good_png.startswith(b"\x89PNG")

    import matplotlib.figure

    def broken_savefig(self, f, **kw):
        f.write(b"\x89PNG half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", broken_savefig)
    with pytest.raises(OSError):
        plots.write_plots(curves, str(tmp_path))
    real_replace = os.replace

    def full_disk(src, dst):
        if str(dst).endswith(".csv"):
            raise OSError(28, "No space left on device")
        real_replace(src, dst)

    monkeypatch.setattr(images.os, "replace", full_disk)
    tab.rows.append([3, 4])
    with pytest.raises(OSError):
        tab.write_csv(str(tmp_path))
    assert (tmp_path / "timing.csv").read_bytes() == good_csv and open(png, "rb").read() == good_png
    assert sorted(os.listdir(tmp_path)) == ["antialiasing.png", "timing.csv"]
