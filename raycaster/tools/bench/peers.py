"""4. Peers on the same rays and mesh (raw embreex, trimesh, Open3D, Mitsuba 3 where they
install) against our finished image with the headlight and lit by one point light with
its shadows on and off, the speed targets, and where the time of a frame goes (the
stage table, ``stages``)."""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from raycaster.camera import Camera
from raycaster.render import render
from raycaster.scene import Scene

from ..table import Table
from .config import (
    STRETCH_MITSUBA,
    STRETCH_SHADOWS_MITSUBA,
    TARGET_MITSUBA,
    TARGET_RAW2,
    TARGET_SHADOWS_MITSUBA,
    TARGET_TRIMESH,
    Config,
    verdict,
)
from .scenes import PEER_TILE, mesh_camera, point_lit, tile_rays
from .stages import stage_table
from .timing import ratio, rounds

RAW1 = "raw embreex, 1 thread"
RAW2 = "raw embreex, 2 threads"
HEADLIGHT = "raycast render, headlight (rays+trace+shading)"
SHADOWS_ON = "raycast render, point light, shadows on (primary + shadow rays)"
SHADOWS_OFF = "raycast render, point light, shadows off"
MITSUBA = "Mitsuba 3 ray_intersect_preliminary (rays only)"
TRIMESH_LOC = "trimesh intersects_location"
OPEN3D = "Open3D cast_rays (default threads)"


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


def _peer_rows(cfg: Config, scene: Scene, lit: Scene, cam: Camera, W: int, H: int):
    """The contenders of section 4: (name -> callable, rays each traces (the primary
    rays), share hit, name -> why skipped, name -> share of hits agreeing with
    embreex's, the Mitsuba variant or None, why no claim is made against Mitsuba or
    None)."""
    emb = raw_embreex(scene)
    eye32, chunks = tile_rays(cam, scene.centre, W, H)
    one = ThreadPoolExecutor(1)
    two = ThreadPoolExecutor(2)

    def raw(d):
        return emb.run(np.broadcast_to(eye32, d.shape), d, output=1)

    cont = {
        RAW1: lambda: list(one.map(raw, chunks)),
        RAW2: lambda: list(two.map(raw, chunks)),
        HEADLIGHT: lambda: render(scene, cam, W, H),
        SHADOWS_ON: lambda: render(lit, cam, W, H),
        SHADOWS_OFF: lambda: render(lit, cam, W, H, shadows=False),
    }
    skipped = {}
    d_all = np.concatenate(chunks)
    hits = np.concatenate([raw(c)["primID"] for c in chunks]) >= 0
    agree = {}
    # our image's hits, in the chunks' tile order
    ids = render(scene, cam, W, H, "ids").ids
    side = PEER_TILE
    ours = np.concatenate([ids[y0:y0 + side, x0:x0 + side].reshape(-1) >= 0
                           for y0 in range(0, H, side) for x0 in range(0, W, side)])
    for name in (HEADLIGHT, SHADOWS_ON, SHADOWS_OFF):
        agree[name] = float(np.mean(ours == hits))
    try:
        import trimesh
        from trimesh.ray.ray_pyembree import RayMeshIntersector
    except ImportError as exc:
        skipped["trimesh RayMeshIntersector"] = f"trimesh not importable ({exc})"
    else:
        m = scene.meshes[0]
        tm = trimesh.Trimesh(m.vertices, m.faces, process=False)
        rmi = RayMeshIntersector(tm)
        o64 = np.broadcast_to(eye32.astype(np.float64), d_all.shape)
        d64 = d_all.astype(np.float64)
        cont["trimesh intersects_first"] = lambda: rmi.intersects_first(o64, d64)
        cont[TRIMESH_LOC] = lambda: rmi.intersects_location(o64, d64, multiple_hits=False)
        agree["trimesh intersects_first"] = float(np.mean((rmi.intersects_first(o64, d64) >= 0) == hits))
    try:
        import open3d as o3d
    except Exception as exc:  # an ImportError, or a missing system library such as libusb
        skipped["Open3D RaycastingScene.cast_rays"] = f"open3d not installed or not importable ({exc})"
    else:
        rs = o3d.t.geometry.RaycastingScene()
        m = scene.meshes[0]
        rs.add_triangles(o3d.core.Tensor(m.vertices.astype(np.float32)),
                         o3d.core.Tensor(m.faces.astype(np.uint32)))
        rays = o3d.core.Tensor(np.hstack([np.broadcast_to(eye32, d_all.shape), d_all]).astype(np.float32))
        cont[OPEN3D] = lambda: rs.cast_rays(rays)
        o3hit = np.isfinite(rs.cast_rays(rays)["t_hit"].numpy())
        agree[OPEN3D] = float(np.mean(o3hit == hits))
    variant = no_claim = None
    try:
        import mitsuba as mi
    except Exception as exc:
        skipped[MITSUBA] = f"mitsuba not installed or not importable ({exc})"
        no_claim = "Mitsuba 3 did not run"
    else:
        go, variant, why = mitsuba_tracer(mi, scene, eye32, d_all)
        if go is None:
            skipped[MITSUBA] = why
            no_claim = "Mitsuba 3 did not run"
        else:
            agree[MITSUBA] = float(np.mean(np.isfinite(go()) == hits))
            cont[MITSUBA] = go
            if not variant.startswith("llvm"):
                no_claim = (f"only Mitsuba's {variant} variant ran ({why}): it traces one ray per call, "
                            f"not Mitsuba's vectorised rate")
    return cont, len(d_all), float(hits.mean()), skipped, agree, variant, no_claim


#: Mitsuba's variants in the order tried: the vectorised CPU one (it needs libLLVM
#: at run time), then the scalar one
MITSUBA_VARIANTS = ("llvm_ad_rgb", "scalar_rgb")


def mitsuba_tracer(mi, scene: Scene, eye32, d, variants=MITSUBA_VARIANTS):
    """(callable returning the hits' t for the rays, the variant that runs it, why the
    variants before it did not run) with Mitsuba 3's ``ray_intersect_preliminary``, in
    the first of ``variants`` that this install has and this machine runs;
    (None, None, why) where none does."""
    why = []
    have = mi.variants()
    for variant in variants:
        if variant not in have:
            why.append(f"{variant} not in this build")
            continue
        try:
            go = _mitsuba(mi, variant, scene, eye32, d)
            go()
        except Exception as exc:  # a variant that this machine cannot run (no libLLVM)
            why.append(f"{variant} could not run: {exc}")
            continue
        return go, variant, "; ".join(why)
    return None, None, "mitsuba could not run: " + "; ".join(why)


def _mitsuba(mi, variant: str, scene: Scene, eye32, d):
    mi.set_variant(variant)
    m = scene.meshes[0]
    mesh = mi.Mesh("bench", vertex_count=len(m.vertices), face_count=len(m.faces))
    params = mi.traverse(mesh)
    v32 = np.ascontiguousarray(m.vertices, dtype=np.float32)
    f32 = np.ascontiguousarray(m.faces, dtype=np.uint32)
    if variant.startswith("scalar"):
        params["vertex_positions"] = v32.ravel().tolist()
        params["faces"] = f32.ravel().tolist()
    else:
        params["vertex_positions"] = mi.Float(v32.ravel())
        params["faces"] = mi.UInt32(f32.ravel())
    params.update()
    ms = mi.load_dict({"type": "scene", "mesh": mesh})
    if variant.startswith("scalar"):
        o = mi.Point3f(*(float(c) for c in eye32))
        rays = [mi.Ray3f(o, mi.Vector3f(*(float(c) for c in row))) for row in d]
        t = np.empty(len(d), np.float32)

        def go_scalar():
            for k, ray in enumerate(rays):
                t[k] = ms.ray_intersect_preliminary(ray).t
            return t

        return go_scalar
    import drjit as dr

    o = mi.Point3f(*[np.full(len(d), eye32[k], np.float32) for k in range(3)])
    rays = mi.Ray3f(o, mi.Vector3f(*[np.ascontiguousarray(d[:, k]) for k in range(3)]))

    def go():
        si = ms.ray_intersect_preliminary(rays)
        dr.eval(si.t)
        dr.sync_thread()  # the llvm backend runs kernels asynchronously
        return np.array(si.t)

    return go


def _load() -> float | None:
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else None


def section_peers(cfg: Config, ctx: dict) -> list[Table]:
    """4. Peers on the same rays and mesh, the speed targets, and the stage table."""
    W, H = cfg.peer_size
    scene = ctx["peer_scene"]
    lit = point_lit(scene)
    cam = mesh_camera(scene)
    cont, n, hit, skipped, agree, variant, no_claim = _peer_rows(cfg, scene, lit, cam, W, H)
    load0 = _load()
    times = rounds(cont, cfg.repeats)
    load1 = _load()
    has_mi = MITSUBA in times
    tab = Table("peers", f"peers on the same {n:,} primary rays ({W}x{H}, {hit:.0%} hit) and the same "
                f"{scene.triangle_count:,}-triangle mesh; medians of {cfg.repeats} rounds, ratios per round",
                ["contender", "ms", "Mrays/s", "x raw 2 threads", "x Mitsuba rays only", "hits agree %"])
    for name, ts in times.items():
        med = float(np.median(ts))
        tab.add(name, med * 1e3, n / med / 1e6, ratio(times, name, RAW2),
                ratio(times, name, MITSUBA) if has_mi else None, 100 * agree[name] if name in agree else None)
    for name, why in skipped.items():
        tab.add(name + " (skipped: " + why + ")", None, None, None, None, None)
    if variant is not None:
        threads = ""
        if variant.startswith("llvm"):
            import drjit as dr

            threads = f", {dr.thread_count()} threads" if hasattr(dr, "thread_count") else ""
        tab.notes.append(f"Mitsuba 3 variant: {variant}{threads}")
    if load0 is not None:
        tab.notes.append(f"load average (1 min) {load0:.2f} before the rounds, {load1:.2f} after: on a shared machine "
                         "the ratios per round are what counts")
    tab.notes.append("Mrays/s: primary rays a second (the shadow rays of the lit image are not counted); the "
                     "point light sits above, right of and behind the camera; x raw 2 threads, x Mitsuba: the "
                     "contender's rate over theirs, per round")
    r_raw = ratio(times, HEADLIGHT, RAW2)
    for what, name, target, stretch in (("finished shaded image (headlight)", HEADLIGHT, TARGET_MITSUBA,
                                         STRETCH_MITSUBA),
                                        ("point light with shadows (primary + shadow rays)", SHADOWS_ON,
                                         TARGET_SHADOWS_MITSUBA, STRETCH_SHADOWS_MITSUBA)):
        line = f"target: {what} >= {target} x Mitsuba 3 rays-only"
        if no_claim is None:
            r = ratio(times, name, MITSUBA)
            tab.notes.append(f"{line} ({variant}): {r:.2f} x -> {verdict(r >= target)} "
                             f"(stretch {stretch}: {verdict(r >= stretch)})")
        elif has_mi:
            tab.notes.append(f"{line}: {ratio(times, name, MITSUBA):.2f} x -> no claim: {no_claim}")
        else:
            tab.notes.append(f"{line}: no claim: {no_claim}")
    tab.notes.append(f"target: finished shaded image (headlight) >= {TARGET_RAW2} x raw two-thread embreex: "
                     f"{r_raw:.2f} x -> {verdict(r_raw >= TARGET_RAW2)}")
    if TRIMESH_LOC in times:
        r_tm = ratio(times, HEADLIGHT, TRIMESH_LOC)
        tab.notes.append(f"target: >= {TARGET_TRIMESH} x trimesh intersects_location: {r_tm:.2f} x -> "
                         f"{verdict(r_tm >= TARGET_TRIMESH)}")
    if OPEN3D in times:
        tab.notes.append(f"Open3D cast_rays (rays only, no shading) against our finished image: "
                         f"ours takes {1 / ratio(times, HEADLIGHT, OPEN3D):.2f} x its time")
    reference = (f"Mitsuba 3 ray_intersect_preliminary ({variant})", cont[MITSUBA]) if has_mi else None
    return [tab, stage_table(cfg, scene, lit, cam, W, H, reference)]
