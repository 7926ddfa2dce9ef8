"""Compiling a variant of the tile kernel on both cores.

numba compiles one function at a time under one lock, in Python, so a first run spends
its seconds on a single core. The driver's callees (the stages and the shapes' walk)
are separate functions whose argument types are known before the driver is compiled,
so ``compile_variant`` shares them between this process and a second one
(``python -m raycaster.kernels.precompile``): each takes the heaviest callee neither
has claimed, and the second sends its results back as numba's disk cache stores
them; this process installs them (and saves them in its own cache, so that only one
process ever writes it), then compiles the driver, which links the stages it finds
compiled. The code is the same as if this process had compiled everything itself: the
same functions, types and options, and the same machine.

The second process can be started before the scene is known (``start``), on the
callees every scene shares; ``compile_variant`` then sends it the variant's own list.
Nothing is done twice on a warm cache: a variant found there is loaded as numba would.
Where no second process can be started, or it fails, this process compiles the rest.
"""
from __future__ import annotations

import atexit
import hashlib
import os
import pickle
import queue
import shutil
import sys
import threading
import time
from importlib import import_module

from numba import typeof
from numba.core import compiler, event

from . import ahead

_LOCK = threading.Lock()
#: the files (in the second process's own cache folder) of a job: its claim, its result
#: (a compile result as numba's cache stores it), the mark of a job that failed there
_CLAIM, _RESULT, _FAILED = "claim-%s", "result-%s.pickle", "failed-%s"


def _key(job) -> str:
    """A job's name in the shared folder (the same in both processes)."""
    fn, sig = job
    return hashlib.sha1(pickle.dumps((fn.py_func.__module__, fn.py_func.__qualname__, str(sig)))).hexdigest()[:20]


def _claim(folder, job) -> bool:
    """Whether this process may compile ``job``: the first of the two to claim it does."""
    try:
        os.close(os.open(os.path.join(folder, _CLAIM % _key(job)), os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return False
    except OSError:  # a folder that cannot be written: compiled here
        return True
    return True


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
    """The jobs, the heaviest first (the order both processes take them in)."""
    return sorted(jobs, key=lambda j: -weights.get(j[0].py_func.__name__, 0.3))


def _message(jobs, final: bool) -> bytes:
    """A list of jobs for the second process, as it reads them from its stdin: the
    pickle's length, then the pickle."""
    data = pickle.dumps(([(fn.py_func.__module__, fn.py_func.__qualname__, sig) for fn, sig in jobs], final))
    return len(data).to_bytes(8, "little") + data


def _result(folder, job):
    """``job``'s result as the second process wrote it, or None (not written, failed, or
    unreadable)."""
    try:
        with open(os.path.join(folder, _RESULT % _key(job)), "rb") as f:
            return pickle.load(f)
    except Exception:  # noqa: BLE001 - not written, or broken: compiled here instead
        return None


def _collect(child, folder, jobs) -> None:
    """Compile ``jobs`` (the heaviest first) with the second process: each takes the
    heaviest job neither has claimed yet, so the two finish together; then this one
    waits for the second process's results and installs them (whatever that one could
    not compile is compiled here)."""
    def settled(job):
        k = _key(job)
        return any(os.path.exists(os.path.join(folder, f % k)) for f in (_RESULT, _FAILED))

    mine = set()
    for job in jobs:
        if child is None or child.poll() is not None or _claim(folder, job):
            mine.add(job)
            job[0].compile(job[1])
    theirs = [j for j in jobs if j not in mine]
    while theirs and child.poll() is None and not all(settled(j) for j in theirs):
        time.sleep(0.005)
    for fn, sig in theirs:
        if sig in fn.overloads:
            continue
        payload = _result(folder, (fn, sig))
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
    """A second process compiling the jobs it is sent (``send``); ``collect`` sends it
    the list that is needed and installs its results here."""

    def __init__(self, spawned=None):
        """``spawned``: a process ``ahead.spawn`` started (default: one started now)."""
        self.child, self.folder = spawned or ahead.spawn()

    def send(self, jobs, final: bool) -> None:
        """``jobs`` as the second process's list from its next job on (``final``: the
        last list it is sent)."""
        if self.child is None:
            return
        try:
            self.child.stdin.write(_message(jobs, final))
            self.child.stdin.flush()
        except OSError:  # it has ended: what it did not compile is compiled here
            self.child.kill()
            self.child.wait()

    def collect(self, jobs) -> None:
        """Compile ``jobs`` (the heaviest first) together with the second process (which
        drops those of an earlier list that are not among them), its results installed."""
        try:
            self.send(jobs, True)
            _collect(self.child, self.folder, jobs)
        finally:
            self.close()

    def close(self) -> None:
        ahead.stop((self.child, self.folder))


#: a second process started ahead of the variant that needs its work (``start``)
_early: _Second | None = None


@atexit.register
def _end_early() -> None:
    """A process that never traced: its second process ended, its folder removed."""
    if _early is not None:
        _early.close()


def start(calls) -> bool:
    """Start compiling ``calls`` ((callee, example arguments), in that order) in a second
    process now, where the disk cache lacks them and this machine has a second core:
    ahead of the scene (whose load and structure this process does meanwhile).
    ``compile_variant`` then gives it the variant's own list, which it takes over from
    its next job on. A process an entry point started (``ahead.start``, on the same
    list) is taken over, or ended where the cache is warm. Whether one is compiling."""
    global _early
    with _LOCK:
        spawned = ahead.take()
        jobs = _signatures(calls)
        usable = bool(jobs) and _cacheable(jobs)
        warm = usable and _in_cache(*jobs[0])  # the shared callees compile together
        if warm:
            ahead.mark()
        if _early is not None or (os.cpu_count() or 1) < 2 or not usable or warm:
            ahead.stop(spawned)
            return False
        _early = _Second(spawned)
        if spawned is None:
            _early.send([(fn, s) for fn, s in jobs if s not in fn.overloads and not _in_cache(fn, s)], False)
        return True


def compile_variant(entry, args, calls, weights) -> bool:
    """Compile ``entry`` (a dispatcher) for the types of ``args`` unless it is compiled or
    cached, first its ``calls`` ((callee, example arguments) as ``entry`` calls them)
    shared between this process and a second one (the one ``start`` began, if any).
    Returns whether anything was compiled."""
    global _early
    sig = tuple(typeof(a) for a in args)
    with _LOCK:
        early, _early = _early, None
        try:
            if load_cached(entry, sig):
                ahead.mark()
                return False
            # one compile as numba's listeners see it, the wait for the second process included
            with event.trigger_event("numba:compile", data={"dispatcher": entry, "args": sig, "return_type": None}):
                jobs = _by_weight([j for j in _signatures(calls) if not load_cached(*j)], weights)
                second = early
                if second is None and _cacheable(jobs) and len(jobs) > 1 and (os.cpu_count() or 1) > 1:
                    second = _Second()
                if second is not None:
                    early = None
                    second.collect(jobs)
                else:
                    for fn, s in jobs:
                        fn.compile(s)
                entry.compile(sig)
            if hasattr(entry._cache, "_impl"):
                ahead.mark()  # the shared callees are in the cache now
            return True
        finally:
            if early is not None:
                early.close()


def _read(stream, inbox: queue.Queue) -> None:
    """The lists of jobs from ``stream`` into ``inbox`` as they come, then None."""
    while True:
        size = stream.read(8)
        if len(size) < 8:
            break
        inbox.put(pickle.loads(stream.read(int.from_bytes(size, "little"))))
    inbox.put(None)


def _named(first: str) -> list:
    """The jobs of the (callee, example arguments) list that the function ``first``
    ("module:function") returns."""
    module, name = first.split(":")
    return [(fn.py_func.__module__, fn.py_func.__qualname__, sig)
            for fn, sig in _signatures(getattr(import_module(module), name)())]


def _child(argv: list[str]) -> int:
    """The second process: compile jobs in the order of the latest list read from stdin
    (the last one marked final; before any, the list of ``--first module:function``),
    skipping those the first process has claimed, each result into a file of its own in
    its cache folder (its own: a cache that one process writes at a time) as soon as it
    is compiled. Its stdin ending means the first process has gone (ended, or
    interrupted without a chance to stop this one): nobody reads its results, so it
    ends after the job in hand, its folder removed."""
    folder = os.environ["NUMBA_CACHE_DIR"]
    inbox: queue.Queue = queue.Queue()
    threading.Thread(target=_read, args=(sys.stdin.buffer, inbox), daemon=True).start()
    jobs, final, done = [], False, set()
    if argv[:1] == ["--first"]:
        jobs = _named(argv[1])
    while True:
        try:
            got = inbox.get_nowait() if jobs or final else inbox.get()
        except queue.Empty:
            got = ()
        if got is None:  # the first process has gone (it never closes the pipe while it waits)
            shutil.rmtree(folder, ignore_errors=True)
            return 0
        if got:
            jobs, final = got
        todo = [j for j in jobs if j not in done]
        if not todo:
            if final:
                return 0
            continue
        job = todo[0]
        done.add(job)
        module, name, sig = job
        fn = import_module(module)
        for part in name.split("."):
            fn = getattr(fn, part)
        if not _claim(folder, (fn, sig)):
            continue
        k = _key((fn, sig))
        try:
            fn.compile(sig)
            path = os.path.join(folder, _RESULT % k)
            with open(path + ".part", "wb") as f:
                pickle.dump(fn.overloads[sig]._reduce(), f)
            os.replace(path + ".part", path)  # whole or not at all: the first process reads it as it appears
        except Exception:  # noqa: BLE001 - compiled by the first process instead
            open(os.path.join(folder, _FAILED % k), "wb").close()


if __name__ == "__main__":
    sys.exit(_child(sys.argv[1:]))
