"""4. Peers on the same rays and mesh (raw embreex, trimesh, Open3D, Mitsuba 3 where they
install), the speed targets, and where the time of the finished image goes."""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from raycaster.camera import Camera
from raycaster.render import View, render
from raycaster.scene import Scene

from ..table import Table
from .config import TARGET_COARSE_MS, TARGET_RAW2, TARGET_TRIMESH, Config, Skipped, verdict
from .scenes import mesh_camera, progressive_module, tile_rays
from .timing import ratio, rounds


def raw_embreex(scene: Scene):
    """embreex's own scene (robust mode, its BVH built) of the scene's meshes, in the
    scene's centred float32 coordinates: the baseline the core is measured against,
    made here so that it is embreex as a user calls it, whatever the core does."""
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    emb = rtcore_scene.EmbreeScene(robust=True)
    for m in scene.meshes:
        TriangleMesh(emb, np.ascontiguousarray(m.vertices, dtype=np.float32),
                     np.ascontiguousarray(m.faces, dtype=np.int32))
    emb.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32))  # builds the BVH
    return emb


def _peer_rows(cfg: Config, scene: Scene, cam: Camera, W: int, H: int):
    """The contenders of section 4: name -> (callable, rays it traces, note)."""
    emb = raw_embreex(scene)
    eye32, chunks = tile_rays(cam, scene.centre, W, H)
    one = ThreadPoolExecutor(1)
    two = ThreadPoolExecutor(2)

    def raw(d):
        return emb.run(np.broadcast_to(eye32, d.shape), d, output=1)

    cont = {
        "raw embreex, 1 thread": lambda: list(one.map(raw, chunks)),
        "raw embreex, 2 threads": lambda: list(two.map(raw, chunks)),
        "raycast render (rays+trace+shading)": lambda: render(scene, cam, W, H),
    }
    skipped = {}
    d_all = np.concatenate(chunks)
    hits = np.concatenate([raw(c)["primID"] for c in chunks]) >= 0
    agree = {}
    try:
        import trimesh
        from trimesh.ray.ray_pyembree import RayMeshIntersector
    except ImportError as exc:
        skipped["trimesh RayMeshIntersector"] = str(exc)
    else:
        m = scene.meshes[0]
        tm = trimesh.Trimesh(m.vertices, m.faces, process=False)
        rmi = RayMeshIntersector(tm)
        o64 = np.broadcast_to(eye32.astype(np.float64), d_all.shape)
        d64 = d_all.astype(np.float64)
        cont["trimesh intersects_first"] = lambda: rmi.intersects_first(o64, d64)
        cont["trimesh intersects_location"] = lambda: rmi.intersects_location(o64, d64, multiple_hits=False)
        agree["trimesh intersects_first"] = float(np.mean((rmi.intersects_first(o64, d64) >= 0) == hits))
    try:
        import open3d as o3d
    except Exception as exc:  # an ImportError, or a missing system library such as libusb
        skipped["Open3D RaycastingScene.cast_rays"] = f"open3d not importable ({exc})"
    else:
        rs = o3d.t.geometry.RaycastingScene()
        m = scene.meshes[0]
        rs.add_triangles(o3d.core.Tensor(m.vertices.astype(np.float32)),
                         o3d.core.Tensor(m.faces.astype(np.uint32)))
        rays = o3d.core.Tensor(np.hstack([np.broadcast_to(eye32, d_all.shape), d_all]).astype(np.float32))
        cont["Open3D cast_rays (default threads)"] = lambda: rs.cast_rays(rays)
        o3hit = np.isfinite(rs.cast_rays(rays)["t_hit"].numpy())
        agree["Open3D cast_rays (default threads)"] = float(np.mean(o3hit == hits))
    try:
        import mitsuba as mi
    except Exception as exc:
        skipped["Mitsuba 3 ray_intersect_preliminary"] = f"mitsuba not importable ({exc})"
    else:
        try:
            go = _mitsuba(mi, scene, eye32, d_all)
            agree["Mitsuba 3 ray_intersect_preliminary"] = float(np.mean(np.isfinite(np.array(go().t)) == hits))
            cont["Mitsuba 3 ray_intersect_preliminary"] = go
        except Exception as exc:  # a variant that this machine cannot run (no libLLVM)
            skipped["Mitsuba 3 ray_intersect_preliminary"] = f"mitsuba could not run: {exc}"
    return cont, len(d_all), float(hits.mean()), skipped, agree


def _mitsuba(mi, scene: Scene, eye32, d):
    """A callable tracing the rays with Mitsuba 3's ray_intersect (llvm variant if any)."""
    import drjit as dr

    variants = mi.variants()
    mi.set_variant("llvm_ad_rgb" if "llvm_ad_rgb" in variants else "scalar_rgb")
    m = scene.meshes[0]
    mesh = mi.Mesh("bench", vertex_count=len(m.vertices), face_count=len(m.faces))
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float(m.vertices.astype(np.float32).ravel())
    params["faces"] = mi.UInt32(m.faces.astype(np.uint32).ravel())
    params.update()
    ms = mi.load_dict({"type": "scene", "mesh": mesh})
    o = mi.Point3f(*[np.full(len(d), eye32[k], np.float32) for k in range(3)])
    rays = mi.Ray3f(o, mi.Vector3f(*[np.ascontiguousarray(d[:, k]) for k in range(3)]))

    def go():
        si = ms.ray_intersect_preliminary(rays)
        dr.eval(si.t)
        dr.sync_thread()  # the llvm backend runs kernels asynchronously
        return si

    return go


def stage_table(cfg: Config, scene: Scene, cam: Camera, W: int, H: int) -> Table:
    """Where the time of the finished shaded image goes: each stage of the fused mesh
    pipeline (raycaster.fastpath) over the whole frame on one thread, in the bands
    that render() hands its threads; medians of ``cfg.repeats`` frames."""
    try:
        from raycaster import fastpath  # the fused mesh path's own stages and bands
    except ImportError as exc:
        raise Skipped(f"no fused mesh path to time by stage ({exc})") from None

    fast = View(scene, cam, W, H)._fast
    if fast is None:
        raise Skipped("the scene does not take the fused mesh path")
    rows = max(1, -(-fastpath.BAND_RAYS // W))
    xs = np.arange(W, dtype=np.float64) + 0.5
    bands = [(np.tile(xs, min(H, y0 + rows) - y0), np.repeat(np.arange(y0, min(H, y0 + rows)) + 0.5, W))
             for y0 in range(0, H, rows)]
    per: dict[str, list[float]] = {k: [] for k in fastpath.STAGES}
    for k in range(cfg.repeats + 1):
        clock: dict[str, float] = {}
        for x, y in bands:
            fast.trace(x, y, clock=clock)
        if k:  # the first frame warms the caches
            for stage in fastpath.STAGES:
                per[stage].append(clock[stage])
    med = {k: float(np.median(v)) * 1e3 for k, v in per.items()}
    total = sum(med.values())
    tab = Table("stages", f"where the time goes: the shaded {W}x{H} frame on one thread, by stage",
                ["stage", "ms/frame", "share %"])
    for stage, ms in med.items():
        tab.add(stage, ms, 100 * ms / total)
    tab.add("total", total, 100.0)
    rest = total - med["Embree"]
    tab.notes.append(f"everything but Embree costs {100 * rest / med['Embree']:.0f} % of Embree's own time: with "
                     f"both cores busy the finished image can reach at most about "
                     f"{med['Embree'] / total:.2f} x the raw two-thread rate")
    return tab


def section_peers(cfg: Config, ctx: dict) -> list[Table]:
    """4. Peers on the same rays and mesh, and the speed targets."""
    W, H = cfg.peer_size
    scene = ctx["peer_scene"]
    cam = mesh_camera(scene)
    cont, n, hit, skipped, agree = _peer_rows(cfg, scene, cam, W, H)
    times = rounds(cont, cfg.repeats)
    base = "raw embreex, 2 threads"
    ours = "raycast render (rays+trace+shading)"
    tab = Table("peers", f"peers on the same {n:,} rays ({W}x{H}, {hit:.0%} hit) and the same "
                f"{scene.triangle_count:,}-triangle mesh; medians of {cfg.repeats} rounds",
                ["contender", "ms", "Mrays/s", "x raw 2 threads", "hits agree %"])
    for name, ts in times.items():
        med = float(np.median(ts))
        tab.add(name, med * 1e3, n / med / 1e6, ratio(times, name, base),
                100 * agree[name] if name in agree else None)
    for name, why in skipped.items():
        tab.add(name + " (skipped: " + why + ")", None, None, None, None)
    r_raw = ratio(times, ours, base)
    tab.notes.append(f"target: finished shaded image >= {TARGET_RAW2} x raw two-thread embreex: "
                     f"{r_raw:.2f} x -> {verdict(r_raw >= TARGET_RAW2)}")
    if "trimesh intersects_location" in times:
        r_tm = ratio(times, ours, "trimesh intersects_location")
        tab.notes.append(f"target: >= {TARGET_TRIMESH} x trimesh intersects_location: {r_tm:.2f} x -> "
                         f"{verdict(r_tm >= TARGET_TRIMESH)}")
    if "Open3D cast_rays (default threads)" in times:
        tab.notes.append(f"Open3D cast_rays (rays only, no shading) against our finished image: "
                         f"ours takes {1 / ratio(times, ours, 'Open3D cast_rays (default threads)'):.2f} x its time")
    tabs = [tab]
    try:
        tabs.append(stage_table(cfg, scene, cam, W, H))
    except Skipped as exc:
        tab.notes.append(f"stages: skipped: {exc}")
    try:
        prog = progressive_module()
    except Skipped as exc:
        tab.notes.append(f"target: first coarse pass <= {TARGET_COARSE_MS:.0f} ms: skipped: {exc}")
    else:
        first, finished = [], []
        with prog.ProgressiveRenderer(scene, cam, W, H) as pr:
            pr.wait()
            for _ in range(cfg.repeats):
                pr.restart(cam)
                pr.wait()
                st = pr.stats
                first.append(st.first_frame_seconds)
                finished.append(st.finished_seconds)
        f_ms = float(np.median(first)) * 1e3
        tab.notes.append(f"progressive: first full-frame pass {f_ms:.1f} ms, finished image "
                         f"{float(np.median(finished)) * 1e3:.1f} ms (medians of {cfg.repeats} restarts)")
        tab.notes.append(f"target: first coarse pass <= {TARGET_COARSE_MS:.0f} ms at {W}x{H}: {f_ms:.1f} ms -> "
                         f"{verdict(f_ms <= TARGET_COARSE_MS)}")
    return tabs
