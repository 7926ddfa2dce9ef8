"""2. Analytic shapes against their tessellations through Embree: time and error."""
from __future__ import annotations

import time
from functools import partial

import numpy as np

from raycaster import shapes as S
from raycaster.camera import Camera
from raycaster.meshes import Mesh
from raycaster.render import render
from raycaster.scene import Scene, headlight

from ..table import Table
from .config import Config
from .timing import median_time


def _tessellations(cfg: Config):
    """(shape name, analytic shape, [(label, vertices, faces, vertex normals)]) for
    unit-size shapes: trimesh's tessellations with the exact normal of the surface at
    each corner (faces unshared, so a cap keeps its own normal at the rim), as a
    modelling tool exports a smooth-shaded mesh."""
    import trimesh

    rot = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # z -> y, a proper rotation

    def sphere_normal(p):
        return p / np.linalg.norm(p, axis=-1, keepdims=True)

    def cylinder_normal(p):
        q = p * (1.0, 0.0, 1.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            return q / np.linalg.norm(q, axis=-1, keepdims=True)  # NaN at a cap's centre

    def cone_normal(p):  # apex (0, 1, 0), base radius 1 at y = −1: slope r/h = 1/2
        rho = np.hypot(p[..., 0], p[..., 2])
        with np.errstate(invalid="ignore", divide="ignore"):
            q = np.stack([p[..., 0] / rho, np.full(rho.shape, 0.5), p[..., 2] / rho], axis=-1)
            return q / np.linalg.norm(q, axis=-1, keepdims=True)  # NaN at the apex

    levels = []
    for k in cfg.sphere_levels:
        m = trimesh.creation.icosphere(subdivisions=k)
        levels.append((f"icosphere {k}", *unshared(m.vertices, m.faces, sphere_normal, False)))
    out = [("sphere", S.Sphere((0, 0, 0), 1.0), levels)]
    if hasattr(S, "Cylinder"):
        levels = []
        for n in cfg.cyl_sections:
            m = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=n)
            levels.append((f"{n} sections", *unshared(m.vertices @ rot.T, m.faces, cylinder_normal, True)))
        out.append(("cylinder", S.Cylinder((0, 0, 0), 1.0, 2.0), levels))
    if hasattr(S, "Cone"):
        levels = []
        for n in cfg.cyl_sections:
            m = trimesh.creation.cone(radius=1.0, height=2.0, sections=n)
            levels.append((f"{n} sections", *unshared(m.vertices @ rot.T - (0, 1.0, 0), m.faces, cone_normal, True)))
        out.append(("cone", S.Cone((0, 0, 0), 1.0, 2.0), levels))
    return out


def unshared(v, f, normal, caps: bool):
    """(vertices, faces, normals) with every face's corners its own: corner normals
    from ``normal(p)``, or the face normal on flat caps (faces facing ±y) and where
    ``normal`` is undefined (an apex)."""
    tri = np.asarray(v, dtype=np.float64)[np.asarray(f)]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    n = normal(tri)
    flat = ~np.all(np.isfinite(n), axis=-1)
    if caps:
        flat |= (np.abs(fn[:, 1]) > 1 - 1e-9)[:, None]
    n = np.where(flat[..., None], fn[:, None, :], n)
    return tri.reshape(-1, 3), np.arange(3 * len(tri)).reshape(-1, 3), n.reshape(-1, 3)


def section_analytic(cfg: Config, ctx: dict) -> list[Table]:
    """2. Analytic shapes against their tessellations through Embree."""
    W, H = cfg.shape_size
    tab = Table("analytic_vs_mesh", f"analytic against tessellated at {W}x{H} (shaded, headlight; error "
                "against the analytic float64 image)",
                ["shape", "as", "triangles", "build ms", "ms/image", "depth err median", "depth err max",
                 "normal err mean deg", "silhouette px %"])
    curves = {}
    for name, shape, levels in _tessellations(cfg):
        scene = Scene([shape], [], [headlight()], None, (0, 0, 0), (0.3, 0.3, 0.3))
        cam = Camera((2.2, 1.6, 3.0), (-2.2, -1.6, -3.0), (0, 1, 0), 0.45)
        ref = render(scene, cam, W, H)
        ms = median_time(partial(render, scene, cam, W, H), cfg.repeats) * 1e3
        tab.add(name, "analytic", None, None, ms, 0.0, 0.0, 0.0, 0.0)
        curve = [("analytic", ms, 0.0)]
        for label, v, f, vn in levels:
            ms_scene = Scene([Mesh(v, f, vn, name=label)], [], [headlight()], None, (0, 0, 0), (0.3, 0.3, 0.3))
            t0 = time.perf_counter()
            ms_scene.embree.commit()
            build = (time.perf_counter() - t0) * 1e3
            got = render(ms_scene, cam, W, H)
            ms = median_time(partial(render, ms_scene, cam, W, H), cfg.repeats) * 1e3
            both = np.isfinite(got.t) & np.isfinite(ref.t)
            dt = np.abs(got.t[both] - ref.t[both])
            cosang = np.clip(np.sum(got.normals[both].astype(np.float64) * ref.normals[both], axis=-1), -1, 1)
            ang = np.degrees(np.arccos(cosang))
            sil = float(np.mean(np.isfinite(got.t) != np.isfinite(ref.t)))
            med = float(np.median(dt)) if dt.size else float("nan")
            tab.add(name, label, len(f), build, ms, med, float(dt.max()) if dt.size else float("nan"),
                    float(ang.mean()) if ang.size else float("nan"), 100 * sil)
            curve.append((label, ms, med))
        curves[name] = curve
    tab.notes.append("depth error in units of the shape's radius (1); the analytic row is the reference")
    ctx["plots"]["analytic"] = curves
    return [tab]
