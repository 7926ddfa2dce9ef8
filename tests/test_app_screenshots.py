"""app.screenshots: the viewer's screenshot names and files (no GL needed)."""
import os
import time

import numpy as np
import pytest
from PIL import Image

from app import screenshots
from app.screenshots import save_new_png, save_screenshot, screenshot_name

WHEN = 1_700_000_000.0
STAMP = time.strftime("%Y%m%d-%H%M%S", time.localtime(WHEN))


def test_names_count_up_and_files_are_never_replaced(tmp_path):
    rgb = np.zeros((2, 3, 3), np.uint8)
    paths = [save_new_png(rgb + k, str(tmp_path), {"raycast:mode": "flat"}, WHEN) for k in range(3)]
    assert [os.path.basename(p) for p in paths] == [
        f"raycast-{STAMP}.png", f"raycast-{STAMP}-2.png", f"raycast-{STAMP}-3.png"]
    for k, p in enumerate(paths):  # each file kept its own image and text
        im = Image.open(p)
        assert np.asarray(im)[0, 0, 0] == k and im.text["raycast:mode"] == "flat"
    assert screenshot_name(str(tmp_path), WHEN) == str(tmp_path / f"raycast-{STAMP}-4.png")


def test_an_existing_file_of_any_kind_is_left_alone(tmp_path):
    taken = tmp_path / f"raycast-{STAMP}.png"
    taken.write_bytes(b"not mine")
    path = save_new_png(np.zeros((1, 1, 3), np.uint8), str(tmp_path), {}, WHEN)
    assert os.path.basename(path) == f"raycast-{STAMP}-2.png"
    assert taken.read_bytes() == b"not mine"


def test_a_name_taken_between_the_check_and_the_write_moves_on(tmp_path, monkeypatch):
    # Another process creates the file after screenshot_name looked: exclusive creation
    # notices, and the next counter is used instead of replacing that file.
    real = screenshots.screenshot_name
    raced = []

    def racing_name(folder, when=None):
        path = real(folder, when)
        if not raced:
            raced.append(path)
            with open(path, "wb") as f:
                f.write(b"theirs")
        return path

    monkeypatch.setattr(screenshots, "screenshot_name", racing_name)
    path = save_new_png(np.zeros((1, 1, 3), np.uint8), str(tmp_path), {}, WHEN)
    assert os.path.basename(path) == f"raycast-{STAMP}-2.png"
    assert open(raced[0], "rb").read() == b"theirs"


def test_a_failed_write_leaves_no_file(tmp_path):
    bad = np.zeros((2, 2), np.uint8)  # not (H, W, 3): the PNG writer refuses it
    with pytest.raises((ValueError, TypeError)):
        save_new_png(bad, str(tmp_path), {}, WHEN)
    assert os.listdir(tmp_path) == []


def test_a_missing_folder_is_an_os_error(tmp_path):
    with pytest.raises(OSError):
        save_new_png(np.zeros((1, 1, 3), np.uint8), str(tmp_path / "nope"), {}, WHEN)


def test_a_named_screenshot_replaces_its_file_and_f12_never_does(tmp_path):
    named = tmp_path / "shot.png"
    named.write_bytes(b"older")
    rgb = np.full((2, 2, 3), 7, np.uint8)
    text = {"raycast:mode": "depth"}
    assert save_screenshot(rgb, text, named=str(named), folder=str(tmp_path), when=WHEN) == str(named)
    im = Image.open(named)
    assert np.asarray(im)[0, 0, 0] == 7 and im.text["raycast:mode"] == "depth"
    first = save_screenshot(rgb, text, folder=str(tmp_path), when=WHEN)
    second = save_screenshot(rgb, text, folder=str(tmp_path), when=WHEN)
    assert os.path.basename(first) == f"raycast-{STAMP}.png"
    assert os.path.basename(second) == f"raycast-{STAMP}-2.png"


def test_a_failed_screenshot_keeps_the_old_file_and_leaves_no_temporary(tmp_path, monkeypatch):
    named = tmp_path / "shot.png"
    save_screenshot(np.full((2, 2, 3), 1, np.uint8), {}, named=str(named))
    before = named.read_bytes()
    from raycaster import images

    def full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(images.os, "fsync", full)
    with pytest.raises(OSError):
        save_screenshot(np.full((2, 2, 3), 9, np.uint8), {}, named=str(named))
    with pytest.raises(OSError):
        save_screenshot(np.full((2, 2, 3), 9, np.uint8), {}, folder=str(tmp_path), when=WHEN)
    assert named.read_bytes() == before  # never a 0-byte or truncated --screenshot
    assert os.listdir(tmp_path) == ["shot.png"]  # and no F12 file or temporary either


def test_f12_takes_the_final_name_exclusively(tmp_path, monkeypatch):
    # The name is taken only when the image is complete, and never over a file: a file
    # that appears during the write (another viewer's F12) makes it move on.
    from raycaster import images

    real = images.write_file
    calls = []

    def racing(path, write, *, replace=True):
        calls.append(replace)
        if len(calls) == 1:
            with open(path, "wb") as f:
                f.write(b"theirs")
        return real(path, write, replace=replace)

    monkeypatch.setattr(images, "write_file", racing)
    path = save_new_png(np.zeros((1, 1, 3), np.uint8), str(tmp_path), {}, WHEN)
    assert calls == [False, False] and os.path.basename(path) == f"raycast-{STAMP}-2.png"
    assert (tmp_path / f"raycast-{STAMP}.png").read_bytes() == b"theirs"
