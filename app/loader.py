"""Opening scene files off the viewer's main thread.

Reading a large mesh, building its Embree scene, its corner normals and the shapes'
acceleration structure can take seconds; done on the main thread it would freeze the
window. ``SceneLoader.request`` starts that work on a background thread while the
current scene stays on screen; the loop calls ``SceneLoader.take`` once per frame and
shows what it returns. The newest request wins: a result of an older request, finished
before or after the newer one, is dropped and never shown. A file that fails to load
comes back as a ``Loaded`` with ``error`` set, and the viewer keeps the current scene.

Nothing here knows about GL or windows; ``wake`` (called from the loader thread when a
result is ready) is how the viewer's event wait is interrupted.
"""
from __future__ import annotations

import functools
import threading
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from raycaster.scene import Scene
from raycaster.scenefile import load_scene

#: errors a file can cause (unreadable, malformed, too large): reported as the message alone
USER_ERRORS = (ValueError, OSError, MemoryError)


@dataclass(frozen=True)
class Loaded:
    """What one request produced: the scene and the warnings and notices it raised, or
    the error that stopped it (then ``scene`` is None)."""

    path: str
    scene: Scene | None = None
    notes: list[str] = field(default_factory=list)
    error: str | None = None


def prepare_scene(path: str, accel: str = "auto", allow: Sequence[str] = ()) -> tuple[Scene, list[str]]:
    """Read ``path`` and build what the first frame would otherwise wait for: the Embree
    scene, the meshes' corner normals and the structure for shadow rays over the shapes
    (``accel``, a ``raycaster.accel`` choice). ``allow``: folders besides the scene's own
    that the files it names may lie in (``--allow-path``). Returns the scene and the
    text of every warning and notice it raised."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = load_scene(path, allow=allow)
        if scene.embree is not None:
            scene.embree.commit()
            for m in scene.meshes:
                m.corner_normals  # noqa: B018  (computed and cached)
        scene.accelerator(accel)
    return scene, [str(w.message) for w in caught] + list(scene.notices)


class SceneLoader:
    """Loads one file at a time in the background; the newest request wins.

    Parameters
    ----------
    wake : called (from the loader thread) when a result is ready to ``take``.
    prepare : ``(path, accel) -> (scene, notes)``; ``prepare_scene`` unless a test
        gives its own.
    allow : the folders, besides each file's own, that ``prepare_scene`` lets a scene
        read from (the viewer's ``--allow-path``; used for every file opened or dropped).
    """

    def __init__(self, wake: Callable[[], None] = lambda: None,
                 prepare: Callable[[str, str], tuple[Scene, list[str]]] | None = None,
                 allow: Sequence[str] = ()):
        self._wake = wake
        self._prepare = prepare or functools.partial(prepare_scene, allow=tuple(allow))
        self._lock = threading.Lock()
        self._generation = 0
        self._taken = 0  # the generation whose result take() last handed out
        self._result: Loaded | None = None
        self._threads: list[threading.Thread] = []

    def request(self, path: str, accel: str = "auto") -> None:
        """Start loading ``path``; any earlier request's result will be dropped."""
        with self._lock:
            self._generation += 1
            gen = self._generation
            self._result = None
            self._threads = [t for t in self._threads if t.is_alive()]
            t = threading.Thread(target=self._run, args=(gen, path, accel), name="raycast-load", daemon=True)
            self._threads.append(t)
        t.start()

    @property
    def busy(self) -> bool:
        """True from a request until its result has been taken."""
        with self._lock:
            return self._generation > 0 and self._taken != self._generation

    def take(self) -> Loaded | None:
        """The newest request's result once it is ready (once), else None."""
        with self._lock:
            result, self._result = self._result, None
            if result is not None:
                self._taken = self._generation
            return result

    def close(self, timeout: float = 30.0) -> None:
        """Wait for loads still running (so that no stray thread outlives the viewer);
        their results are dropped."""
        with self._lock:
            self._generation += 1
            self._taken = self._generation
            self._result = None
            threads = list(self._threads)
        for t in threads:
            t.join(timeout)

    def _run(self, gen: int, path: str, accel: str) -> None:
        try:
            scene, notes = self._prepare(path, accel)
            result = Loaded(path, scene, notes)
        except USER_ERRORS as exc:
            result = Loaded(path, error=str(exc))
        except Exception as exc:  # a bug or an unforeseen file: say so rather than load forever
            result = Loaded(path, error=f"{type(exc).__name__}: {exc}")
        with self._lock:
            if gen != self._generation:
                return  # a newer request is on its way; this result is never shown
            self._result = result
        self._wake()
