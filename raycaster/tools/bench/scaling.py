"""5. Scaling with mesh size, image size and sphere count: build time, ms per image,
rays per second, memory."""
from __future__ import annotations

import math
import time
from functools import partial

import numpy as np

from raycaster.camera import Camera
from raycaster.render import render
from raycaster.scene import Scene, headlight

from ..table import Table, fmt
from .config import TARGET_SCALE_MB, TARGET_SCALE_MS, TARGET_SPHERES, Config, verdict
from .scenes import bumpy_sphere, mesh_camera, mesh_scene_of, sphere_grid
from .timing import PeakRSS, median_time, ratio, rounds


def section_scaling(cfg: Config, ctx: dict) -> list[Table]:
    """5. Meshes, images and sphere counts: build time, ms per image, rays/s, memory."""
    W, H = cfg.scale_size
    mt = Table("scaling_meshes", f"meshes at {W}x{H} (shaded, headlight)",
               ["triangles", "normals ms", "Embree build ms", "ms/image", "Mrays/s", "peak memory MB"])
    curves = {"meshes": [], "images": [], "spheres": []}
    TW, TH = cfg.scale_target_size
    largest = max(cfg.scale_triangles)
    for tri in cfg.scale_triangles:
        v, f = bumpy_sphere(tri)
        with PeakRSS() as mem:
            scene = mesh_scene_of(v, f, f"bumpy sphere {tri}")
            cam = mesh_camera(scene)
            t0 = time.perf_counter()
            _ = scene.meshes[0].corner_normals  # angle-weighted vertex normals, per face corner
            t1 = time.perf_counter()
            scene.embree.commit()
            t2 = time.perf_counter()
            ms = median_time(partial(render, scene, cam, W, H), cfg.repeats) * 1e3
            if tri == largest:  # the target size, within the same memory measurement
                target_ms = median_time(partial(render, scene, cam, TW, TH), cfg.repeats) * 1e3
        mt.add(scene.triangle_count, (t1 - t0) * 1e3, (t2 - t1) * 1e3, ms, W * H / ms / 1e3, mem.peak_mb)
        curves["meshes"].append((scene.triangle_count, ms))
        if tri == cfg.scale_triangles[min(2, len(cfg.scale_triangles) - 1)]:  # 1M in the full run
            image_scene, image_cam = scene, cam
    mt.notes.append("normals: the shading normals' table; build: Embree's TriangleMesh and BVH; peak memory: the "
                    "process's resident size above its level before the mesh was made, sampled every 2 ms while "
                    "making, building and rendering")
    big = mt.rows[-1]
    lt = Table("scaling_largest", f"the largest mesh at {TW}x{TH} (shaded, headlight)",
               ["triangles", "image", "ms/image", "Mrays/s", "peak memory MB"])
    lt.add(big[0], f"{TW}x{TH}", target_ms, TW * TH / target_ms / 1e3, big[5])
    sizes = f"{W}x{H}" + ("" if (TW, TH) == (W, H) else f" and at {TW}x{TH}")
    lt.notes.append(f"peak memory: as in the table above, while making, building and rendering at {sizes}")
    lt.notes.append(f"target: {big[0]:,} triangles at {TW}x{TH} finished <= {TARGET_SCALE_MS:.0f} ms: "
                    f"{target_ms:.1f} ms -> {verdict(target_ms <= TARGET_SCALE_MS)}")
    if big[5] is None:
        lt.notes.append(f"target: peak memory with {big[0]:,} triangles <= {TARGET_SCALE_MB:,.0f} MB: not measured "
                        "(no /proc/self/statm here)")
    else:
        lt.notes.append(f"target: peak memory with {big[0]:,} triangles <= {TARGET_SCALE_MB:,.0f} MB: "
                        f"{fmt(big[5])} MB -> {verdict(big[5] <= TARGET_SCALE_MB)}")
    it = Table("scaling_images", f"images, {image_scene.triangle_count:,}-triangle mesh",
               ["image", "rays", "ms/image", "Mrays/s"])
    for w, h in cfg.scale_images:
        ms = median_time(partial(render, image_scene, image_cam, w, h), cfg.repeats) * 1e3
        it.add(f"{w}x{h}", w * h, ms, w * h / ms / 1e3)
        curves["images"].append((w * h, ms))
    st = Table("scaling_spheres", f"spheres at {W}x{H} (primary rays, no shadows): N spheres against one "
               "sphere covering the same area", ["spheres", "ms/image", "Mrays/s", "one sphere ms", "ratio"])
    cam = Camera((0.0, 0.0, 10.0), (0, 0, -1), (0, 1, 0), 0.5)
    for count in cfg.sphere_counts:
        r = 3.0 / (2.5 * math.ceil(math.sqrt(count)))  # the grid spans about 6 units whatever the count
        many = Scene(sphere_grid(count, r), [], [headlight()], None, (0, 0, 0), (0.3, 0.3, 0.3))
        single = Scene(sphere_grid(1, r * math.sqrt(count)), [], [headlight()], None, (0, 0, 0), (0.3, 0.3, 0.3))
        times = rounds({"many": partial(render, many, cam, W, H, shadows=False),
                        "one": partial(render, single, cam, W, H, shadows=False)}, cfg.repeats)
        ms = float(np.median(times["many"])) * 1e3
        q = ratio(times, "one", "many")
        st.add(count, ms, W * H / ms / 1e3, float(np.median(times["one"])) * 1e3, q)
        curves["spheres"].append((count, ms))
    last = st.rows[-1]
    st.notes.append(f"target: {last[0]:,} spheres within {TARGET_SPHERES:.0f} x one sphere of the same area: "
                    f"{last[4]:.2f} x -> {verdict(last[4] <= TARGET_SPHERES)}")
    ctx["plots"]["scaling"] = curves
    return [mt, lt, it, st]
