"""One task of a batch: some views of one scene, rendered and written into the store,
in whatever process runs it (this one, or a dask worker).

What a process builds once is kept in it: the scenes it loaded (each with its Embree
structure, built on its first render) in a small cache, most recently used first, and
the store it opened. A scene is loaded from its path in the process that renders it:
nothing built (Embree's handles least of all) crosses processes. A task skips the views
whose ``done`` flag is already set (the task may run again after a worker died with
its result), so every view is written and marked done once.
"""
from __future__ import annotations

import os
import sys
from collections import OrderedDict, deque
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from .. import embree
from ..render import render, set_threads
from ..userio import CliError, load
from . import store
from .cameras import along_axis, axis_cosines, camera_of, intrinsics, world_to_camera
from .job import Job

#: scenes a process keeps loaded
SCENE_CACHE = 4

#: called as ``view_written(s, v)`` after view v of scene s is written and marked done in
#: this process (None: nothing is called); tests count writes with it
view_written: Callable[[int, int], None] | None = None

_scenes: OrderedDict = OrderedDict()
_stores: dict[tuple[str, Job], dict] = {}
_threads: int | None = None  # the render threads this process was set to
_write_pool: ThreadPoolExecutor | None = None


@dataclass
class Outcome:
    """What a task did: the scene's index, the views it wrote (in order) and, where it
    could not go on, the one-line reason (the scene failed to load, or rendering it
    failed)."""

    scene: int
    written: list[int] = field(default_factory=list)
    error: str | None = None


def use_threads(n: int | None) -> None:
    """Render on ``n`` threads in this process from now on (None: leave it as it is),
    Embree's device included where it is not made yet."""
    global _threads
    if n is None or n == _threads:
        return
    _threads = int(n)
    set_threads(_threads)
    if embree._device is None:
        embree.device_config = f"threads={_threads}".encode()


def scene_of(path: str, allow: tuple[str, ...]):
    """The loaded scene at ``path`` (cached), or the one-line message of why it
    cannot be loaded (also cached: a bad file is read once per process)."""
    key = (path, allow)
    if key in _scenes:
        _scenes.move_to_end(key)
        return _scenes[key]
    try:
        value = load(path, allow)
    except CliError as exc:
        value = str(exc)
    except MemoryError:
        value = f"{path}: out of memory while loading"
    _scenes[key] = value
    while len(_scenes) > SCENE_CACHE:
        _scenes.popitem(last=False)
    return value


def forget_scenes() -> None:
    """Drop the scenes this process keeps loaded."""
    _scenes.clear()


def _writer() -> ThreadPoolExecutor:
    global _write_pool
    if _write_pool is None:
        _write_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="raycast-batch-write")
    return _write_pool


def _arrays(out: str, job: Job) -> dict:
    key = (out, job)  # a store made again at the same path for another job has other arrays
    if key not in _stores:
        _stores[key] = store.open_for_writing(out)
    return _stores[key]


def render_modes(modes: tuple[str, ...]) -> list[str]:
    """The renders a view needs: one for each of ``shaded``, ``flat`` and ``uv`` where
    they are asked for; ``depth``, ``ids`` and ``normals`` come from the first render
    (t, ids and normals do not depend on the mode), or from one of their own."""
    need = [m for m in ("shaded", "flat", "uv") if m in modes]
    return need or [modes[0]]


def view_arrays(job: Job, scene, row: np.ndarray, cosines: dict) -> dict[str, np.ndarray]:
    """Every array of one view (the camera ``row``), as the store holds them."""
    W, H = job.width, job.height
    cam = camera_of(row)
    res = {m: render(scene, cam, W, H, m, shadows=job.shadows, smooth=job.smooth, accel=job.accel)
           for m in render_modes(job.modes)}
    first = next(iter(res.values()))
    out: dict[str, np.ndarray] = {}
    if "shaded" in job.modes:
        out["rgb"] = res["shaded"].rgb
    if "flat" in job.modes:
        out["flat"] = res["flat"].value
    if "normals" in job.modes:
        out["normals"] = first.normals
    if "depth" in job.modes:
        if cam.half_angle not in cosines:
            cosines[cam.half_angle] = axis_cosines(cam.half_angle, W, H)
        out["depth"] = first.t
        out["zdepth"] = along_axis(first.t, cosines[cam.half_angle])
    if "ids" in job.modes:
        out["ids"] = first.ids
    if "uv" in job.modes:
        out["uv"] = res["uv"].array()
    out["cameras"] = np.asarray(row, np.float64)
    out["intrinsics"] = intrinsics(row, W, H)
    out["world_to_camera"] = world_to_camera(row)
    return out


def render_views(job: Job, out: str, s: int, views: list[int], threads: int | None = None) -> Outcome:
    """Render views ``views`` of scene ``s`` of ``job`` into the store at ``out``, each
    marked done once written; views already done are skipped. Never raises for a
    scene's own failure: the Outcome carries it."""
    use_threads(threads)
    scene = scene_of(job.files[s], job.allow)
    if isinstance(scene, str):
        return Outcome(s, error=scene)
    result = Outcome(s)
    arrays = _arrays(out, job)
    first = min(views)
    done = np.asarray(arrays["done"][s, first:max(views) + 1], bool)  # one read of the task's flags
    rows = job.camera_rows(scene)
    cosines: dict = {}
    writing: deque = deque()  # (view, the future of its write): one view written while the next renders

    def finish() -> bool:
        v, fut = writing.popleft()
        try:
            fut.result()
        except OSError as exc:
            result.error = f"{out}: cannot write view {v} of {job.files[s]}: {exc.strerror or exc}"
            return False
        result.written.append(v)
        if view_written is not None:
            view_written(s, v)
        return True

    try:
        for v in views:
            if done[v - first]:
                continue
            try:
                values = view_arrays(job, scene, rows[v], cosines)
            except MemoryError:
                result.error = f"{job.files[s]}: view {v}: out of memory"
                return result
            except (ValueError, RuntimeError) as exc:  # e.g. a camera the scene's bounds made invalid, Embree's errors
                result.error = f"{job.files[s]}: view {v}: {exc}"
                return result
            writing.append((v, _writer().submit(store.write_view, arrays, s, v, values)))
            if len(writing) > 1 and not finish():
                return result
    finally:
        while writing:
            if not finish():
                break
    return result


def threads_on_this_worker(host_counts: dict[str, int]) -> int | None:
    """On a dask worker, the cores of its machine shared among the workers there
    (``host_counts``: host -> worker processes); None elsewhere."""
    mod = sys.modules.get("distributed")
    if mod is None:
        return None
    try:
        address = mod.get_worker().address
    except ValueError:  # not in a worker
        return None
    host = address.split("://")[-1].rsplit(":", 1)[0]
    return max(1, (os.cpu_count() or 1) // max(1, host_counts.get(host, 1)))


def run_task(job: Job, out: str, s: int, views: list[int], threads: int | None,
             host_counts: dict[str, int] | None) -> Outcome:
    """``render_views`` as a dask task: ``threads`` if given, else the cores shared
    among the workers of this machine."""
    if threads is None and host_counts:
        threads = threads_on_this_worker(host_counts)
    return render_views(job, out, s, views, threads)
