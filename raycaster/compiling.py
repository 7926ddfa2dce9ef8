"""Knowing when the kernels compile: a first run (or the first after an upgrade) compiles
the kernels a scene needs, which takes seconds; later runs load them from numba's disk
cache in a fraction of a second.

numba announces a compile (its ``numba:compile`` event) only when a function is not in
its cache, so a listener here sees exactly the cold starts. Compiles nest (a kernel's
helpers compile inside it) and never overlap (numba holds one lock while compiling):
a *compile episode* runs from the first compile that starts to the last that ends.

``watch()`` installs the listener (once per process); ``on_start(callback)`` calls
``callback()`` when an episode starts, on the compiling thread, before any code is
compiled. ``seconds()`` is the compile time of the process so far (the episode in
progress included), ``compiling_for()`` the seconds of the episode in progress (None
outside one), both by ``time.perf_counter``.

``notice(kind)`` is the line ``raycast render`` prints before compiling, with a figure
measured on a 2-core machine for that kind of scene: a guide, not a promise.
"""
from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

from numba.core import event

if TYPE_CHECKING:
    from .scene import Scene

#: seconds of a cold first render (an empty cache, the whole process's compiling), by
#: the kind of scene, on a 2-core machine: a scene of shapes and meshes 5.3-7.9 s
#: without textures, 8.1-9.4 s with them (the built-in showcase), the torus knot mesh
#: 2.9-4.7 s
TYPICAL_SECONDS = {"shapes": 5.0, "meshes": 3.0, "both": 8.0}

_lock = threading.Lock()
_depth = 0
_episode_start: float | None = None
_total = 0.0
_callbacks: list[Callable[[], None]] = []
_installed = False


class _Listener(event.Listener):
    def on_start(self, ev) -> None:
        global _depth, _episode_start
        with _lock:
            _depth += 1
            first = _depth == 1
            if first:
                _episode_start = time.perf_counter()
            callbacks = list(_callbacks) if first else []
        for cb in callbacks:
            cb()

    def on_end(self, ev) -> None:
        global _depth, _episode_start, _total
        with _lock:
            _depth -= 1
            if _depth == 0 and _episode_start is not None:
                _total += time.perf_counter() - _episode_start
                _episode_start = None


def watch() -> None:
    """Listen to numba's compiles from now on (idempotent)."""
    global _installed
    with _lock:
        if _installed:
            return
        _installed = True
    event.register("numba:compile", _Listener())


def on_start(callback: Callable[[], None]) -> None:
    """Call ``callback()`` at the start of every compile episode from now on (on the
    thread that compiles; it must be quick and must not raise)."""
    watch()
    with _lock:
        _callbacks.append(callback)


def remove(callback: Callable[[], None]) -> None:
    """Stop calling ``callback`` (registered with ``on_start``)."""
    with _lock:
        if callback in _callbacks:
            _callbacks.remove(callback)


def seconds() -> float:
    """Seconds spent compiling in this process so far, the episode in progress included."""
    with _lock:
        now = 0.0 if _episode_start is None else time.perf_counter() - _episode_start
        return _total + now


def compiling_for() -> float | None:
    """Seconds since the compile episode in progress started, or None when none is."""
    with _lock:
        return None if _episode_start is None else time.perf_counter() - _episode_start


def scene_kind(scene: Scene) -> str:
    """``'shapes'``, ``'meshes'`` or ``'both'``: what a scene's kernels are compiled for."""
    has_shapes, has_meshes = len(scene.shapes) > 0, bool(scene.meshes)
    if has_shapes and has_meshes:
        return "both"
    return "meshes" if has_meshes else "shapes"


def estimate(kind: str) -> float:
    """The seconds a cold start of a ``kind`` scene (``scene_kind``) is expected to
    compile for (``TYPICAL_SECONDS``)."""
    return TYPICAL_SECONDS.get(kind, TYPICAL_SECONDS["both"])


def notice(kind: str) -> str:
    """The line a command prints before compiling for a ``kind`` scene."""
    return f"compiling the kernels for this scene, first run only (about {estimate(kind):.0f} s)"


@contextlib.contextmanager
def announced(kind: str) -> Iterator[None]:
    """Within the block, print ``raycast: notice: `` + ``notice(kind)`` on stderr when a
    compile episode starts, once (nothing when every kernel comes from the cache)."""
    def say() -> None:
        remove(say)
        print(f"raycast: notice: {notice(kind)}", file=sys.stderr, flush=True)

    on_start(say)
    try:
        yield
    finally:
        remove(say)
