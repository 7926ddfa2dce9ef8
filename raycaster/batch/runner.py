"""Running a batch: the store made or checked, the views not yet done cut into tasks
(some views of one scene each), and the tasks run in this process or on
dask.distributed (a local cluster of worker processes, or an existing scheduler).

The client only makes the store and hands out tasks: each task loads its scene in the
process that runs it and writes its views' chunks and done flags itself
(``raycaster.batch.work``). A worker that dies is replaced by dask and its tasks run
elsewhere; what it had not marked done is rendered again, and what it had is skipped.
"""
from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from .. import interrupts
from ..userio import CliError, print_error
from . import store
from .cameras import read_cameras
from .job import Job
from .progress import Progress
from .work import Outcome, render_views, run_task

#: views of one scene per task: each task costs the scheduler ~1 ms, a view tens of ms
VIEWS_PER_TASK = 8
#: seconds to wait for a scheduler to answer and for its first worker
CONNECT_TIMEOUT = 30.0


@dataclass
class Summary:
    """What a run did: the store, its view count, the views this run wrote
    ((scene, view) pairs as the tasks reported them), how many were done before, and
    the scenes that failed (file -> the one-line message)."""

    out: str
    views: int
    written: list[tuple[int, int]] = field(default_factory=list)
    already: int = 0
    failed: dict[str, str] = field(default_factory=dict)
    seconds: float = 0.0


def tasks_of(done: np.ndarray, per_task: int) -> list[tuple[int, list[int]]]:
    """(scene, views) of the views not done, scene by scene, ``per_task`` at most each."""
    out = []
    for s in range(done.shape[0]):
        todo = [int(v) for v in np.flatnonzero(~done[s])]
        out += [(s, todo[k:k + per_task]) for k in range(0, len(todo), per_task)]
    return out


def run(files, out: str, *, width: int = 640, height: int = 480, modes=("shaded",), shadows: bool = True,
        smooth: bool = True, accel: str = "auto", allow=(), views: int = 8, elevation: float = 0.0,
        cameras=None, workers: int | None = None, scheduler: str | None = None,
        views_per_task: int = VIEWS_PER_TASK, threads: int | None = None, progress: bool = False,
        report=print_error) -> Summary:
    """Render every view of every scene in ``files`` into the Zarr group ``out``.

    Parameters
    ----------
    files : scene or mesh files (every worker opens them at the same absolute paths).
    out : the store, a local path or a URL zarr opens through fsspec; made if missing,
        else finished (it must have been made by a batch of the same files and options).
    width, height, modes, shadows, smooth, accel, allow : as ``raycast render``'s
        options (``modes`` a list; ``allow`` the ``--allow-path`` folders).
    views, elevation : a turntable of ``views`` cameras per scene at ``elevation``
        degrees (``raycaster.batch.cameras.turntable``), unless ``cameras`` is given:
    cameras : a JSON file of cameras (``read_cameras``) or rows (n, 10) of eye,
        towards, up, half-angle in radians, the same for every scene.
    workers : run on a local dask cluster of this many worker processes.
    scheduler : run on the dask.distributed cluster at this address.
    views_per_task : views of one scene per task.
    threads : render threads per process (default: one per core, shared among the
        worker processes of a machine); run in this process, it sets this process's
        (``raycaster.render.set_threads``) for good.
    progress : a progress line on stderr where it is a terminal, and a summary line.
    report : called with each failed scene's one-line message.

    By default everything runs in this process. A bad option or store raises
    ``raycaster.userio.CliError`` with the one-line message; a scene that fails is
    reported and left out, the others go on (``Summary.failed``).
    """
    if workers is not None and scheduler is not None:
        raise CliError("--workers and --scheduler: give one of them")
    if isinstance(cameras, str | os.PathLike):
        cameras = read_cameras(os.fspath(cameras))
    if int(views_per_task) != views_per_task or views_per_task < 1:
        raise CliError(f"--views-per-task must be a positive whole number, got {views_per_task!r}")
    for name, n in (("--workers", workers), ("--threads", threads)):
        if n is not None and (int(n) != n or n < 1):
            raise CliError(f"{name} must be a positive whole number, got {n!r}")
    job = Job.make(files, width=width, height=height, modes=modes, shadows=shadows, smooth=smooth, accel=accel,
                   allow=allow, views=views, elevation=elevation, cameras=cameras)
    group = store.open_store(out, job)
    done = np.asarray(group["done"][...], bool)
    summary = Summary(out, int(done.size), already=int(done.sum()))
    tasks = tasks_of(done, int(views_per_task))
    bar = Progress(done.size - summary.already, summary.already, len(job.files), out, live=None) if progress \
        else None
    t0 = time.perf_counter()

    def take(outcome: Outcome) -> None:
        summary.written += [(outcome.scene, v) for v in outcome.written]
        if bar is not None:
            bar.add(len(outcome.written))
        name = job.files[outcome.scene]
        if outcome.error is not None and name not in summary.failed:
            summary.failed[name] = outcome.error
            if bar is not None and bar.live and bar.done:
                sys.stderr.write("\n")
            report(outcome.error)

    if tasks:
        if workers is None and scheduler is None:
            for s, vs in tasks:
                if job.files[s] not in summary.failed:
                    take(render_views(job, out, s, vs, threads))
        else:
            _run_on_dask(job, out, tasks, workers, scheduler, threads, take)
    summary.seconds = time.perf_counter() - t0
    if bar is not None:
        bar.finish()
    return summary


# --------------------------------------------------------------------------- dask
def _imports():
    try:
        import distributed
    except ImportError:
        raise CliError("--workers and --scheduler need dask.distributed: pip install 'raycaster[batch]' "
                       "(in a checkout: pip install -e '.[batch]')") from None
    return distributed


def _local_cluster(distributed, n: int):
    """A cluster of ``n`` worker processes on this machine, one task at a time each.
    They are started ignoring Ctrl-C (a terminal sends it to the whole process group)
    and preload ``localworker``, which keeps it so for the workers that replace them."""
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        return distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                        dashboard_address=":0", worker_dashboard_address=":0",
                                        silence_logs=logging.ERROR, preload=["raycaster.batch.localworker"])
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)


def _kill_local_workers(cluster) -> None:
    for w in list(cluster.workers.values()):
        pid = getattr(getattr(getattr(w, "process", None), "process", None), "pid", None)
        if pid:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass


def _end_local_workers(cluster) -> None:
    """After Ctrl-C: end the local workers at once, and release what multiprocessing
    holds for them (else its tracker warns of leaked semaphores after the exit)."""
    import multiprocessing.util

    _kill_local_workers(cluster)
    multiprocessing.util._run_finalizers(0)


def _close_local_cluster(cluster) -> None:
    """Close a local cluster whose work is over: its workers hold nothing that needs
    saving (a task returns after its writes), so they are ended rather than asked to
    stop (which takes a second or more)."""
    cluster.scale(0)
    _kill_local_workers(cluster)
    cluster.close()


def _host_counts(client) -> dict[str, int]:
    counts: dict[str, int] = {}
    for info in client.scheduler_info(n_workers=-1)["workers"].values():
        host = info.get("host", "")
        counts[host] = counts.get(host, 0) + 1
    return counts


def _run_on_dask(job: Job, out: str, tasks, workers: int | None, scheduler: str | None, threads: int | None,
                 take) -> None:
    distributed = _imports()
    # distributed's info lines (a comm closed as the cluster ends) are not the user's: a local
    # cluster silences them only until its close has returned, before its last comms close
    quiet = getattr(distributed.utils, "silence_logging_cmgr", None)
    with quiet(logging.ERROR) if quiet is not None else contextlib.nullcontext():
        _run_tasks_on_dask(distributed, job, out, tasks, workers, scheduler, threads, take)


def _run_tasks_on_dask(distributed, job: Job, out: str, tasks, workers: int | None, scheduler: str | None,
                       threads: int | None, take) -> None:
    cluster = None
    if workers is not None:
        cluster = _local_cluster(distributed, int(workers))
        client = distributed.Client(cluster)
        threads = threads or max(1, (os.cpu_count() or 1) // int(workers))
    else:
        try:
            client = distributed.Client(scheduler, timeout=CONNECT_TIMEOUT)
            client.wait_for_workers(1, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as exc:
            raise CliError(f"--scheduler {scheduler}: cannot use it: {exc}") from None
    handler = signal.getsignal(signal.SIGINT)
    if cluster is not None and handler is interrupts.exit_interrupted:
        def interrupted(signum, frame):
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            _end_local_workers(cluster)
            interrupts.exit_interrupted()

        signal.signal(signal.SIGINT, interrupted)
    try:
        hosts = None if threads is not None else _host_counts(client)
        window = max(8, 4 * sum(client.nthreads().values()))
        pending = list(reversed(tasks))
        where = {}

        def submit():
            s, vs = pending.pop()
            fut = client.submit(run_task, job, out, s, vs, threads, hosts, pure=False)
            where[fut.key] = (s, vs)
            return fut

        running = distributed.as_completed([submit() for _ in range(min(window, len(pending)))])
        for fut in running:
            s, vs = where.pop(fut.key)
            try:
                outcome = fut.result()
            except Exception as exc:  # the task's own error, or a worker died under it too often
                outcome = Outcome(s, error=f"{job.files[s]}: views {vs[0]}-{vs[-1]}: {type(exc).__name__}: {exc}")
            take(outcome)
            fut.release()
            if pending:
                running.add(submit())
    finally:
        if cluster is not None and handler is interrupts.exit_interrupted:
            signal.signal(signal.SIGINT, handler)
        client.close()
        if cluster is not None:
            _close_local_cluster(cluster)
