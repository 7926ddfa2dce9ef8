"""app.loader: the viewer's background scene loading, without a window."""
import threading

import numpy as np
import pytest

from app.loader import Loaded, SceneLoader, prepare_scene

TIMEOUT = 60.0


class Gate:
    """A stand-in for ``prepare_scene`` that holds each path's load until released."""

    def __init__(self):
        self.release = {}
        self.started = {}
        self.finished = {}

    def _event(self, events, path):
        return events.setdefault(path, threading.Event())

    def __call__(self, path, accel):
        self._event(self.started, path).set()
        try:
            assert self._event(self.release, path).wait(TIMEOUT)
            if path.startswith("bad"):
                raise ValueError(f"{path}:1: unknown command 'oops'")
            if path.startswith("bug"):
                raise KeyError("nope")
            return f"scene of {path}", [f"note on {path}"]
        finally:
            self._event(self.finished, path).set()

    def open(self, path):
        self._event(self.release, path).set()

    def wait_started(self, path):
        assert self._event(self.started, path).wait(TIMEOUT)

    def wait_finished(self, path):
        assert self._event(self.finished, path).wait(TIMEOUT)


def join_load_threads():
    for t in threading.enumerate():
        if t.name == "raycast-load":
            t.join(TIMEOUT)


def waiting_loader(gate):
    woken = threading.Semaphore(0)
    loader = SceneLoader(wake=woken.release, prepare=gate)

    def next_result():
        assert woken.acquire(timeout=TIMEOUT), "the loader never woke the loop"
        return loader.take()

    return loader, next_result


def test_a_finished_load_is_taken_once():
    gate = Gate()
    loader, next_result = waiting_loader(gate)
    assert not loader.busy and loader.take() is None
    loader.request("a.off")
    assert loader.busy
    gate.open("a.off")
    got = next_result()
    assert got == Loaded("a.off", "scene of a.off", ["note on a.off"])
    assert not loader.busy and loader.take() is None
    loader.close()


def test_the_newest_request_wins_whichever_finishes_first():
    gate = Gate()
    loader, next_result = waiting_loader(gate)
    # the older load finishes after the newer one, before the loop looks: the newer
    # one's result must still be the one taken
    loader.request("old.off")
    gate.wait_started("old.off")
    loader.request("new.off")
    gate.open("new.off")
    gate.wait_finished("new.off")
    gate.open("old.off")
    join_load_threads()  # both results delivered (or dropped) before the loop looks
    assert next_result().path == "new.off"
    loader.close()
    assert loader.take() is None and not loader.busy

    # the older load finishes first: dropped, and the loader stays busy for the newer
    gate = Gate()
    loader, next_result = waiting_loader(gate)
    loader.request("first.off")
    gate.wait_started("first.off")
    loader.request("second.off")
    gate.open("first.off")
    gate.wait_started("second.off")
    assert loader.take() is None and loader.busy
    gate.open("second.off")
    assert next_result().path == "second.off"
    assert not loader.busy
    loader.close()


def test_a_failed_load_reports_its_error():
    gate = Gate()
    loader, next_result = waiting_loader(gate)
    loader.request("bad.scn")
    gate.open("bad.scn")
    got = next_result()
    assert got.scene is None and got.error == "bad.scn:1: unknown command 'oops'"
    assert not loader.busy
    # an unexpected exception is reported too, with its type, instead of loading forever
    loader.request("bug.scn")
    gate.open("bug.scn")
    got = next_result()
    assert got.scene is None and got.error == "KeyError: 'nope'"
    loader.close()


def test_close_waits_for_running_loads():
    gate = Gate()
    loader = SceneLoader(prepare=gate)
    loader.request("slow.off")
    gate.wait_started("slow.off")
    threading.Timer(0.05, gate.open, args=("slow.off",)).start()
    loader.close()
    assert [t for t in threading.enumerate() if t.name == "raycast-load"] == []
    assert loader.take() is None and not loader.busy


def test_real_files_through_prepare_scene(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    mesh = tmp_path / "ball.ply"
    trimesh.creation.icosphere(subdivisions=1).export(mesh)
    woken = threading.Event()
    loader = SceneLoader(wake=woken.set)
    loader.request(str(mesh))
    assert woken.wait(TIMEOUT)
    got = loader.take()
    assert got.error is None and got.scene.triangle_count == 80
    assert np.isfinite(got.scene.radius)
    woken.clear()
    missing = tmp_path / "missing.obj"
    loader.request(str(missing))
    assert woken.wait(TIMEOUT)
    got = loader.take()
    assert got.scene is None and str(missing) in got.error
    loader.close()


def test_prepare_scene_builds_what_the_first_frame_needs(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    mesh = tmp_path / "box.ply"
    trimesh.creation.box().export(mesh)
    scene, notes = prepare_scene(str(mesh))
    assert scene.embree is not None and scene.triangle_count == 12
    assert isinstance(notes, list)
