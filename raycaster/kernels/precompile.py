"""Compiling a variant of the tile kernel on both cores.

numba compiles one function at a time under one lock, in Python, so a first run spends
its seconds on a single core. The driver's callees (the stages and the shapes' walk)
are separate functions whose argument types are known before the driver is compiled,
so ``compile_variant`` splits them between this process and a second one
(``python -m raycaster.kernels.precompile``), which compiles its share and sends the
results back as numba's disk cache stores them; this process installs them (and saves
them in its own cache, so that only one process ever writes it), then compiles the
driver, which links the stages it finds compiled. The code is the same as if this
process had compiled everything itself: the same functions, types and options, and
the same machine.

Nothing is done twice on a warm cache: a variant found there is loaded as numba would.
Where no second process can be started, or it fails, this process compiles the rest.
"""
from __future__ import annotations

import atexit
import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from importlib import import_module

from numba import typeof
from numba.core import compiler, event

_LOCK = threading.Lock()
#: the file (in the second process's own cache folder) each job's result is written to
_RESULT = "result-%d.pickle"


def _install(fn, cres) -> None:
    """``cres`` as ``fn``'s compiled overload, as numba installs one loaded from its cache."""
    fn.targetctx.insert_user_function(cres.entry_point, cres.fndesc, [cres.library])
    fn.add_overload(cres)


def load_cached(fn, sig) -> bool:
    """Whether ``fn`` has ``sig`` compiled, in this process or in its disk cache (then
    loaded)."""
    if sig in fn.overloads:
        return True
    cres = fn._cache.load_overload(sig, fn.targetctx)
    if cres is None:
        return False
    _install(fn, cres)
    return True


def _save(fn, sig, cres, payload) -> None:
    """``payload`` (a compile result as numba's cache stores it) into ``fn``'s disk cache,
    as numba saves an overload it compiled (a rebuilt result cannot be stored again)."""
    cache = fn._cache
    if not cache._enabled or not cache._impl.check_cachable(cres):
        return
    try:
        cache._impl.locator.ensure_cache_path()
        cache._cache_file.save(cache._index_key(sig, cres.codegen), payload)
    except OSError:  # a cache that cannot be written: compiled again next time
        pass


def _by_weight(jobs, weights):
    """The jobs, the heaviest first (the second process takes them from the start, this
    one from the end)."""
    return sorted(jobs, key=lambda j: -weights.get(j[0].py_func.__name__, 0.3))


def _start_child(jobs):
    """The second process, given ``jobs`` ((function, signature) pairs), or None."""
    payload = pickle.dumps([(fn.py_func.__module__, fn.py_func.__qualname__, sig) for fn, sig in jobs])
    env = dict(os.environ, NUMBA_CACHE_DIR=tempfile.mkdtemp(prefix="raycast-compile-"))
    try:
        child = subprocess.Popen([sys.executable, "-m", __name__], stdin=subprocess.PIPE,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    except OSError:
        return None, env["NUMBA_CACHE_DIR"]
    try:
        child.stdin.write(payload)
        child.stdin.close()
    except OSError:
        child.kill()
        child.wait()
        return None, env["NUMBA_CACHE_DIR"]
    return child, env["NUMBA_CACHE_DIR"]


def _result(folder, k):
    """Job k's result as the second process wrote it, or None (not yet, or unreadable)."""
    try:
        with open(os.path.join(folder, _RESULT % k), "rb") as f:
            return pickle.load(f)
    except Exception:  # noqa: BLE001 - not written (yet), or broken: compiled here instead
        return None


def _collect(child, folder, jobs, wanted) -> None:
    """Share the ``wanted`` ones of ``jobs`` (the second process's list, which it
    compiles in order) with the second process: this one compiles them from the end of
    the list while it works from the start, until every one is compiled here or written
    there; then the second process is ended and what it wrote installed here (whatever
    it did not write is compiled here)."""
    want = [k for k, j in enumerate(jobs) if j in wanted]

    def written(k):
        return os.path.exists(os.path.join(folder, _RESULT % k))

    if child is not None:
        for k in reversed(want):
            if child.poll() is not None or written(k):
                break  # the two ends have met (or the second process has ended)
            fn, sig = jobs[k]
            fn.compile(sig)
        while child.poll() is None and not all(written(k) or jobs[k][1] in jobs[k][0].overloads for k in want):
            time.sleep(0.01)
    for k in want:
        fn, sig = jobs[k]
        if sig in fn.overloads:
            continue
        payload = _result(folder, k) if child is not None else None
        if payload is not None:
            cres = compiler.CompileResult._rebuild(fn.targetctx, *payload)
            _install(fn, cres)
            _save(fn, sig, cres, payload)
        else:
            fn.compile(sig)


def _signatures(calls):
    return [(fn, tuple(typeof(a) for a in example)) for fn, example in calls]


def _in_cache(fn, sig) -> bool:
    """Whether ``fn``'s disk cache holds ``sig`` (its index read, nothing loaded)."""
    cache = fn._cache
    if not hasattr(cache, "_impl"):
        return False
    try:
        return cache._index_key(sig, fn.targetctx.codegen()) in cache._cache_file._load_index()
    except Exception:  # noqa: BLE001 - an unreadable index: as if not cached
        return False


def _cacheable(jobs) -> bool:
    """Whether every job's function has a disk cache (a second process's work can be
    handed over only as a cache entry)."""
    return all(hasattr(fn._cache, "_impl") for fn, _ in jobs)


class _Second:
    """A second process compiling ``jobs``; ``collect`` installs its results here."""

    def __init__(self, jobs):
        self.jobs = jobs
        self.child, self.folder = _start_child(jobs)

    def collect(self, wanted=None) -> None:
        """Install the results of the ``wanted`` jobs (default: all)."""
        try:
            _collect(self.child, self.folder, self.jobs, set(self.jobs) if wanted is None else wanted)
        finally:
            self.close()

    def close(self) -> None:
        if self.child is not None and self.child.poll() is None:
            self.child.kill()
            self.child.wait()
        shutil.rmtree(self.folder, ignore_errors=True)


#: a second process started ahead of the variant that needs its work (``start``)
_early: _Second | None = None


@atexit.register
def _end_early() -> None:
    """A process that never traced: its second process ended, its folder removed."""
    if _early is not None:
        _early.close()


def start(calls, weights) -> bool:
    """Start compiling ``calls`` ((callee, example arguments)) in a second process now,
    the heaviest first by ``weights``, where the disk cache lacks them and this machine
    has a second core: ahead of the scene (whose load and structure this process does
    meanwhile). ``compile_variant`` collects those it needs. Whether a process was
    started."""
    global _early
    with _LOCK:
        if _early is not None or (os.cpu_count() or 1) < 2:
            return False
        jobs = _signatures(calls)
        if not jobs or not _cacheable(jobs) or _in_cache(*jobs[0]):  # warm: the shared callees compile together
            return False
        jobs = _by_weight([(fn, s) for fn, s in jobs if s not in fn.overloads and not _in_cache(fn, s)], weights)
        _early = _Second(jobs)
        return True


def compile_variant(entry, args, calls, weights) -> bool:
    """Compile ``entry`` (a dispatcher) for the types of ``args`` unless it is compiled or
    cached, first its ``calls`` ((callee, example arguments) as ``entry`` calls them)
    split over this process and a second one (the one ``start`` began, if any). Returns
    whether anything was compiled."""
    global _early
    sig = tuple(typeof(a) for a in args)
    with _LOCK:
        early, _early = _early, None
        try:
            if load_cached(entry, sig):
                return False
            # one compile as numba's listeners see it, the wait for the second process included
            with event.trigger_event("numba:compile", data={"dispatcher": entry, "args": sig, "return_type": None}):
                wanted = _signatures(calls)
                if early is not None and not set(early.jobs) & set(wanted):
                    early.close()  # started for another kind of scene: nothing of it is needed here
                    early = None
                pending = set() if early is None else set(early.jobs)
                jobs = [j for j in wanted if j not in pending and not load_cached(*j)]
                two = early is None and _cacheable(jobs) and len(jobs) > 1 and (os.cpu_count() or 1) > 1
                second = _Second(_by_weight(jobs, weights)) if two else None
                try:
                    if second is None:  # what no second process compiles: here, the heaviest first
                        for fn, s in _by_weight(jobs, weights):
                            fn.compile(s)
                    for other in (early, second):
                        if other is not None:
                            other.collect(set(wanted))
                finally:
                    if second is not None:
                        second.close()
                entry.compile(sig)
            return True
        finally:
            if early is not None:
                early.close()


def _child() -> int:
    """The second process: compile the jobs read from stdin in order, each result into
    a file of its own in its cache folder (its own: a cache that one process writes at a
    time) as soon as it is compiled."""
    jobs = pickle.loads(sys.stdin.buffer.read())
    folder = os.environ["NUMBA_CACHE_DIR"]
    for k, (module, name, sig) in enumerate(jobs):
        fn = import_module(module)
        for part in name.split("."):
            fn = getattr(fn, part)
        fn.compile(sig)
        path = os.path.join(folder, _RESULT % k)
        with open(path + ".part", "wb") as f:
            pickle.dump(fn.overloads[sig]._reduce(), f)
        os.replace(path + ".part", path)  # whole or not at all: the first process reads it as it appears
    return 0


if __name__ == "__main__":
    sys.exit(_child())
