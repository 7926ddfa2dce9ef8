"""``raycast batch`` against a Python loop over ``raycaster.render``: images a second
in this process and on two local workers, the first view's latency against one
``raycast render``, and the per-task costs that say how it would scale on a cluster."""
from __future__ import annotations

import logging
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

from raycaster.render import render

from ..table import Table
from .config import Config, Skipped

#: the images a second of ``raycast batch`` at least this fraction of the loop's
TARGET_BATCH_RATE = 0.9
#: the first view written within this many times one ``raycast render``
TARGET_FIRST_VIEW = 2.0
MODES = ["shaded", "depth"]


def _meshes(folder: str, quick: bool) -> list[str]:
    """Two meshes of about 100,000 triangles (an icosphere, a torus), or small ones."""
    import trimesh

    sphere = trimesh.creation.icosphere(4 if quick else 6)
    torus = trimesh.creation.torus(1.0, 0.35, major_sections=80 if quick else 320,
                                   minor_sections=40 if quick else 160)
    paths = [os.path.join(folder, "icosphere.ply"), os.path.join(folder, "torus.ply")]
    for mesh, path in zip((sphere, torus), paths, strict=True):
        mesh.export(path)
    return paths


def _script() -> list[str]:
    exe = os.path.join(os.path.dirname(sys.executable), "raycast")
    return [exe] if os.path.exists(exe) else [sys.executable, "-m", "raycaster"]


def section_batch(cfg: Config, ctx: dict) -> list[Table]:
    """``raycast batch``: images a second against a loop over ``raycaster.render`` on
    scenes already loaded (same cameras, shaded + depth, zarr's default compressor), by
    default and with ``--workers 2``; the first view's latency; per-task costs."""
    try:
        import distributed
        import zarr  # noqa: F401
    except ImportError as exc:
        raise Skipped(f"{exc.name} is not installed (pip install 'raycaster[batch]')") from None
    from raycaster import batch
    from raycaster.batch import work
    from raycaster.scenefile import load_scene

    W, H = (160, 120) if cfg.quick else (640, 480)
    views = 8 if cfg.quick else 64
    repeats = 1 if cfg.quick else 3
    folder = tempfile.mkdtemp(prefix="raycast-bench-batch-")
    try:
        files = _meshes(folder, cfg.quick)
        scenes = [load_scene(f) for f in files]
        tris = [s.triangle_count for s in scenes]
        job = batch.Job.make(files, width=W, height=H, modes=MODES, views=views)
        cams = [[batch.camera_of(r) for r in job.camera_rows(s)] for s in scenes]
        for s, c in zip(scenes, cams, strict=True):
            render(s, c[0], W, H, "shaded")
            render(s, c[0], W, H, "depth")

        def loop_per_mode():
            for s, cs in zip(scenes, cams, strict=True):
                for c in cs:
                    render(s, c, W, H, "shaded")
                    render(s, c, W, H, "depth")

        def loop_one_render():
            for s, cs in zip(scenes, cams, strict=True):
                for c in cs:
                    r = render(s, c, W, H, "shaded")
                    r.rgb, r.t  # noqa: B018 - the two arrays a view needs

        count = [0]

        def new_store() -> str:
            count[0] += 1
            return os.path.join(folder, f"store-{count[0]}.zarr")

        def run_batch(**where):
            out = new_store()
            work.forget_scenes()  # loading is part of the batch's work
            summary = batch.run(files, out, width=W, height=H, modes=MODES, views=views, **where)
            assert not summary.failed and len(summary.written) == len(files) * views
            return out

        def command(*argv):
            subprocess.run([*_script(), "batch", *files, "--out", new_store(), "--width", str(W), "--height", str(H),
                            "--views", str(views), *(a for m in MODES for a in ("--mode", m)), *argv], check=True,
                           capture_output=True, timeout=1800)

        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                           dashboard_address=":0", worker_dashboard_address=":0",
                                           silence_logs=logging.ERROR)
        try:
            with distributed.Client(cluster) as client:
                batch.run(files, new_store(), width=16, height=12, modes=MODES, views=4,
                          scheduler=cluster.scheduler_address)  # the workers' kernels loaded
                address = cluster.scheduler_address

                def on_warm_cluster():
                    client.run(work.forget_scenes)
                    run_batch(scheduler=address)

                contenders = {"loop, render per mode": loop_per_mode, "loop, one render per view": loop_one_render,
                              "batch.run() in a warm process": run_batch,
                              "raycast batch (a new process)": command,
                              "raycast batch --workers 2 (a new process)": lambda: command("--workers", "2"),
                              "batch.run(scheduler=) on 2 warm local workers": on_warm_cluster}
                times = {k: [] for k in contenders}
                for _ in range(repeats):
                    for name, fn in contenders.items():
                        t0 = time.perf_counter()
                        fn()
                        times[name].append(time.perf_counter() - t0)
        finally:
            cluster.close()
        images = len(files) * views
        rate = Table("batch_rate", f"images a second: {len(files)} meshes ({', '.join(f'{t:,}' for t in tris)} "
                     f"triangles) x {views} views at {W}x{H}, {' + '.join(MODES)}",
                     ["how", "s (median)", "images/s", "x loop per mode", "x loop one render"])
        med = {k: float(np.median(v)) for k, v in times.items()}
        per_round = {k: np.asarray(v) for k, v in times.items()}
        for name in contenders:
            a = float(np.median(per_round["loop, render per mode"] / per_round[name]))
            b = float(np.median(per_round["loop, one render per view"] / per_round[name]))
            rate.add(name, med[name], images / med[name], a, b)
        rate.notes.append("loops: on scenes already loaded, the same cameras, nothing written; batch: the whole run "
                          "(a new store each round, each scene loaded, every array written: rgb, depth, zdepth, "
                          "cameras, intrinsics, world_to_camera, done); a new process: the command from its start "
                          "(imports, kernels loaded from disk, --workers 2 starting and ending its cluster); warm: "
                          f"kernels already loaded; ratios per round, median of {repeats}")
        for name in contenders:
            if name.startswith("loop"):
                continue
            x = float(np.median(per_round["loop, render per mode"] / per_round[name]))
            rate.notes.append(f"target: {name} >= {TARGET_BATCH_RATE} x the loop (render per mode): {x:.2f} -> "
                              f"{'met' if x >= TARGET_BATCH_RATE else 'MISSED'}")
        out = run_batch()
        return [rate, _first_view(files[0], folder, W, H, repeats), _costs(distributed, files, scenes, cams, out, W, H)]
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _first_view(path: str, folder: str, W: int, H: int, repeats: int) -> Table:
    """Wall time of one ``raycast render`` against the first view's done flag of a
    ``raycast batch`` of 64 views appearing (both from the process's start, the kernels
    compiled on disk already)."""
    tab = Table("batch_first_view", f"the first view: raycast batch against one raycast render ({W}x{H}, shaded)",
                ["how", "s (median)"])
    png = os.path.join(folder, "one.png")
    renders, firsts = [], []
    for k in range(repeats + 1):  # the first round warms the disk cache, untimed
        t0 = time.perf_counter()
        subprocess.run([*_script(), "render", path, "-o", png, "--width", str(W), "--height", str(H)], check=True,
                       capture_output=True, timeout=300)
        t_render = time.perf_counter() - t0
        out = os.path.join(folder, f"first-{k}.zarr")
        t0 = time.perf_counter()
        proc = subprocess.Popen([*_script(), "batch", path, "--out", out, "--width", str(W), "--height", str(H),
                                 "--views", "64"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        flag = os.path.join(out, "done", "c", "0", "0")
        while not os.path.exists(flag) and proc.poll() is None and time.perf_counter() - t0 < 300:
            time.sleep(0.002)
        t_first = time.perf_counter() - t0
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
        if k:
            renders.append(t_render)
            firsts.append(t_first)
    r, f = float(np.median(renders)), float(np.median(firsts))
    tab.add("raycast render (one image, to a PNG)", r)
    tab.add("raycast batch --views 64 (to view 0's done flag)", f)
    tab.notes.append(f"target: the first view within {TARGET_FIRST_VIEW} x one raycast render: {f / r:.2f} x -> "
                     f"{'met' if f <= TARGET_FIRST_VIEW * r else 'MISSED'}")
    return tab


def _costs(distributed, files, scenes, cams, out, W: int, H: int) -> Table:
    """What a task costs: the scheduler's time per task, the bytes per chunk, a scene's
    load per worker, a view's render and write."""
    import zarr

    from raycaster import batch
    from raycaster.batch import store, work
    from raycaster.scenefile import load_scene

    tab = Table("batch_costs", "per-task costs (for estimating a cluster)", ["cost", "value", "unit"])
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  worker_dashboard_address=":0", silence_logs=logging.ERROR) as cluster, \
            distributed.Client(cluster) as client:
        client.gather(client.map(int, range(50)))  # warm
        n = 500
        t0 = time.perf_counter()
        client.gather(client.map(int, range(n), pure=False))
        tab.add("scheduler round trip per trivial task (2 workers, client on this machine)",
                (time.perf_counter() - t0) / n * 1e3, "ms")
    for path in files:
        t0 = time.perf_counter()
        s = load_scene(path)
        s.embree.commit()
        tab.add(f"scene load + Embree build, {os.path.basename(path)} ({s.triangle_count:,} triangles)",
                (time.perf_counter() - t0) * 1e3, "ms")
    g = zarr.open_group(out, mode="r")
    for name in ("rgb", "depth", "zdepth", "cameras", "done"):
        root = os.path.join(out, name, "c")
        sizes = [os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(root) for f in fs]
        raw = int(np.prod(g[name].shape[2:] or (1,))) * g[name].dtype.itemsize
        tab.add(f"bytes per chunk, {name} (raw {raw:,})", float(np.mean(sizes)), "bytes")
    job = batch.Job.make(files, width=W, height=H, modes=MODES, views=len(cams[0]))
    rows = job.camera_rows(scenes[0])
    g2 = store.open_for_writing(out)
    ts_r, ts_w = [], []
    for v in range(min(16, len(rows))):
        t0 = time.perf_counter()
        values = work.view_arrays(job, scenes[0], rows[v], {})
        t1 = time.perf_counter()
        store.write_view(g2, 0, v, values)
        ts_r.append(t1 - t0)
        ts_w.append(time.perf_counter() - t1)
    tab.add(f"a view's render ({' + '.join(MODES)}, one render) + zdepth, {W}x{H}", np.median(ts_r) * 1e3, "ms")
    tab.add("a view's write (7 chunks, zarr's default compressor)", np.median(ts_w) * 1e3, "ms")
    return tab
