"""A first run's second compiling process, started before numpy and numba are loaded.

A cold first run compiles the tile kernel's callees on both cores
(``kernels.precompile``). The second process spends most of a second importing numba
and the kernels before it compiles anything, as this one does: ``start`` (called by an
entry point as soon as it knows it will trace) launches it at once, and it makes its
own first list from a function named to it (the callees every scene shares). The first
view's tracer takes it over (``take``) and sends it the variant's own list.

Whether the kernels are in numba's disk cache is known only once numba and the kernels
are imported. So a marker file beside the cache (``mark``, ``marked``) records that the
shared callees of this version of the package, this Python and this numba were
compiled into it: a warm run starts no process. A wrong guess costs time, never a
result: a marker found for a cache that lost its files only means the second process
starts later (``precompile.compile_variant`` starts one), and one missing beside a warm
cache (a folder that cannot be written) means a process that is stopped before it
compiles.

This module imports neither numpy nor numba.
"""
from __future__ import annotations

import atexit
import functools
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from importlib import util

KERNELS = os.path.dirname(os.path.abspath(__file__))
#: the package whose compiled functions are cached against all of its sources
PACKAGE = os.path.dirname(KERNELS)


@functools.cache
def package_stamp() -> bytes:
    """sha256 over the path and bytes of every module of the package (outside
    ``tools/`` and ``batch/``, which hold no kernel): the stamp every cached kernel is checked
    against (``kernels.jit``), read once per process (a few milliseconds)."""
    h = hashlib.sha256()
    for folder, dirs, files in os.walk(PACKAGE):
        dirs[:] = sorted(d for d in dirs if d not in ("tools", "batch", "__pycache__"))
        for name in sorted(files):
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                h.update(os.path.relpath(path, PACKAGE).encode())
                with open(path, "rb") as f:
                    h.update(f.read())
    return h.digest()


@functools.cache
def _marker_name() -> str:
    """The marker's file name: this package's sources, Python's version and numba's
    file (which stands for its version: reading the version is 40 times slower), once
    per process."""
    try:
        spec = util.find_spec("numba")
        st = os.stat(spec.origin)
        numba = f"{spec.origin} {st.st_size} {st.st_mtime_ns}"
    except (ImportError, AttributeError, TypeError, OSError):
        numba = "?"
    key = hashlib.sha1(package_stamp() + f"{sys.version_info[:2]} {numba}".encode()).hexdigest()[:16]
    return f"raycast-compiled-{key}"


def _marker() -> str:
    """The marker's path: in ``NUMBA_CACHE_DIR`` where it is set, else in the kernels'
    own ``__pycache__`` (where numba keeps their cache when it can write there)."""
    folder = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(KERNELS, "__pycache__")
    return os.path.join(folder, _marker_name())


def marked() -> bool:
    """Whether the marker says the shared callees are in the disk cache."""
    return os.path.exists(_marker())


def mark() -> None:
    """Record that the shared callees are in the disk cache (nothing where the folder
    cannot be written: later runs start a process that is stopped at once)."""
    path = _marker()
    if os.path.exists(path):
        return
    try:
        with open(path, "a"):
            pass
    except OSError:
        pass


def spawn(first: str | None = None):
    """A second compiling process (``python -m raycaster.kernels.precompile``) and its
    own cache folder; the process is None where none could be started. ``first``
    ("module:function", optional) names the function whose (callee, example arguments)
    list it compiles until it is sent another."""
    folder = tempfile.mkdtemp(prefix="raycast-compile-")
    argv = [sys.executable, "-m", __package__ + ".precompile"] + (["--first", first] if first else [])
    try:
        child = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL, env=dict(os.environ, NUMBA_CACHE_DIR=folder))
    except OSError:
        return None, folder
    return child, folder


def stop(spawned) -> None:
    """End a process ``spawn`` started and remove its folder (nothing for None)."""
    if spawned is None:
        return
    child, folder = spawned
    if child is not None and child.poll() is None:
        child.kill()
        child.wait()
    shutil.rmtree(folder, ignore_errors=True)


_started = None


def start(first: str) -> bool:
    """Start the second process on ``first``'s list now, unless the marker says the
    cache is warm, this machine has one core, or one was started already. Whether one
    was started."""
    global _started
    if _started is not None or (os.cpu_count() or 1) < 2 or marked():
        return False
    _started = spawn(first)
    return _started[0] is not None


def take():
    """The process ``start`` started, as ``spawn`` returns it, now the caller's to
    use and end (None if none was started)."""
    global _started
    spawned, _started = _started, None
    return spawned


@atexit.register
def _end() -> None:
    """A process that never traced: the process it started ended, its folder removed."""
    stop(_started)
