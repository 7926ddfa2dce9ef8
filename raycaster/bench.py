"""``raycast bench [--quick] [--out DIR] [--stability]``: run time against error, and
peers side by side on the same rays (issue 7).

Every timing is the median of repeats; every comparison is a ratio measured in the
same run on the same rays, with the contenders called in turn in each round (so a
load that comes and goes on a shared machine falls on all of them alike) and the
ratio taken per round before the median. The machine is printed first.

Sections: 1 convergence of the progressive renderer, 2 analytic against tessellated
shapes, 3 anti-aliasing, 4 peers on the same rays and mesh (with the speed targets),
5 scaling, 6 work skipped, then the acceleration structures of the analytic shapes
and, with ``--stability``, the stress table of the accuracy checks. A section whose
module or peer is not installed says "skipped" and why; nothing is estimated in its
place. With ``--out`` each table is also written as CSV and the curves as PNG plots
(matplotlib, the ``bench`` extra).
"""
from __future__ import annotations

import argparse
import csv
import importlib
import math
import os
import platform
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from .camera import Camera
from .meshes import Mesh
from .render import render
from .scene import Scene, headlight

#: pixel-centre rays per task when the peers trace: 128×128 (notes/performance.md)
CHUNK = 128 * 128
#: the issue's targets
TARGET_RAW2 = 0.8
TARGET_COARSE_MS = 16.0
TARGET_TRIMESH = 3.0
TARGET_SPHERES = 3.0


class Skipped(Exception):
    """A section or row that cannot run here (a module or peer not installed)."""


@dataclass
class Config:
    """Sizes of one run: ``quick`` is CI-sized (well under two minutes)."""

    quick: bool
    repeats: int
    peer_size: tuple[int, int]
    peer_triangles: int
    scale_triangles: tuple[int, ...]
    scale_size: tuple[int, int]
    scale_images: tuple[tuple[int, int], ...]
    sphere_counts: tuple[int, ...]
    shape_size: tuple[int, int]
    sphere_levels: tuple[int, ...]
    cyl_sections: tuple[int, ...]
    aa_size: tuple[int, int]
    aa_spp: tuple[int, ...]
    aa_reference: int
    converge_size: tuple[int, int]

    @classmethod
    def make(cls, quick: bool) -> "Config":
        if quick:
            return cls(True, 3, (320, 180), 20_000, (1_000, 20_000), (320, 180), ((160, 120), (320, 240)),
                       (1, 10, 100), (160, 120), (1, 3), (8, 64), (96, 72), (1, 4), 16, (320, 180))
        return cls(False, 7, (1280, 720), 1_000_000, (1_000, 100_000, 1_000_000, 4_000_000), (1280, 720),
                   ((320, 240), (640, 480), (1280, 720), (1920, 1080)), (1, 10, 100, 1000), (640, 480),
                   (1, 2, 3, 4, 5, 6, 7), (8, 16, 32, 64, 128, 512, 2048), (320, 240), (1, 4, 16), 64, (1280, 720))


@dataclass
class Table:
    """One printed table (and CSV file): a title, column names, rows of values."""

    name: str
    title: str
    columns: list[str]
    rows: list[list] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def add(self, *values) -> None:
        self.rows.append(list(values))

    def print(self, file=None) -> None:
        file = file or sys.stdout
        cells = [[_fmt(v) for v in r] for r in self.rows]
        widths = [max([len(c)] + [len(r[k]) for r in cells]) for k, c in enumerate(self.columns)]
        print("  ".join(c.rjust(w) if k else c.ljust(w) for k, (c, w) in enumerate(zip(self.columns, widths))),
              file=file)
        for r in cells:
            print("  ".join(v.rjust(w) if k else v.ljust(w) for k, (v, w) in enumerate(zip(r, widths))),
                  file=file)
        for n in self.notes:
            print(n, file=file)

    def write_csv(self, folder: str) -> str:
        path = os.path.join(folder, f"{self.name}.csv")
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(self.columns)
            w.writerows(self.rows)
        return path


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        if v == 0:
            return "0"
        a = abs(v)
        if a >= 1000:
            return f"{v:,.0f}"
        if a >= 100:
            return f"{v:.1f}"
        if a >= 0.01:
            return f"{v:.3g}"
        return f"{v:.2e}"
    if isinstance(v, int) and not isinstance(v, bool):
        return f"{v:,}"
    return str(v)


def _verdict(ok: bool) -> str:
    return "met" if ok else "MISSED"


# ---------------------------------------------------------------- timing
def median_time(fn, repeats: int, warmup: bool = True) -> float:
    """Median wall time of ``fn()`` in seconds over ``repeats`` calls (after one
    untimed call unless ``warmup`` is False)."""
    if warmup:
        fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def rounds(contenders: dict, repeats: int) -> dict[str, list[float]]:
    """Wall times of each contender over ``repeats`` rounds, each round calling every
    contender once in turn (after one untimed warm-up round)."""
    for fn in contenders.values():
        fn()
    times: dict[str, list[float]] = {k: [] for k in contenders}
    for _ in range(repeats):
        for name, fn in contenders.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return times


def ratio(times: dict[str, list[float]], a: str, b: str) -> float:
    """Median over rounds of time(b) / time(a): how many times faster a is than b."""
    return float(np.median(np.asarray(times[b]) / np.asarray(times[a])))


class PeakRSS:
    """Peak resident memory of this process while the block runs, sampled from
    /proc/self/statm every 2 ms (None where /proc is absent); ``peak_mb`` is the
    peak above the resident size at entry."""

    def __init__(self):
        self.peak_mb: float | None = None

    @staticmethod
    def _rss() -> int | None:
        try:
            with open("/proc/self/statm") as fh:
                return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
        except (OSError, ValueError):
            return None

    def __enter__(self):
        self._base = self._rss()
        self._peak = self._base
        self._stop = threading.Event()
        if self._base is not None:
            self._thread = threading.Thread(target=self._sample, daemon=True)
            self._thread.start()
        return self

    def _sample(self):
        while not self._stop.wait(0.002):
            r = self._rss()
            if r is not None and r > self._peak:
                self._peak = r

    def __exit__(self, *exc):
        self._stop.set()
        if self._base is not None:
            self._thread.join()
            r = self._rss()
            self._peak = max(self._peak, r or 0)
            self.peak_mb = (self._peak - self._base) / 2 ** 20


# ---------------------------------------------------------------- test scenes
def bumpy_sphere(triangles: int) -> tuple[np.ndarray, np.ndarray]:
    """A closed, non-convex test mesh of about ``triangles`` triangles: a unit sphere
    with radial bumps (r = 1 + 0.08·sin 7θ·sin 5φ) on an n × 2n latitude-longitude
    grid closed by two pole fans (4n² triangles)."""
    nv = max(2, int(round(math.sqrt(triangles / 4))))
    nu = 2 * nv
    th = (np.arange(nv) + 1) / (nv + 1) * np.pi
    ph = np.arange(nu) / nu * 2 * np.pi
    T, P = np.meshgrid(th, ph, indexing="ij")
    r = 1 + 0.08 * np.sin(7 * T) * np.sin(5 * P)
    v = np.stack([r * np.sin(T) * np.cos(P), r * np.cos(T), r * np.sin(T) * np.sin(P)], -1).reshape(-1, 3)
    v = np.vstack([v, [[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]]])
    idx = np.arange(nv * nu).reshape(nv, nu)
    a, b = idx[:-1], np.roll(idx[:-1], -1, 1)
    c, d = idx[1:], np.roll(idx[1:], -1, 1)
    top, bottom = nv * nu, nv * nu + 1
    f = np.concatenate([
        np.stack([a, b, c], -1).reshape(-1, 3), np.stack([b, d, c], -1).reshape(-1, 3),
        np.stack([np.full(nu, top), np.roll(idx[0], -1), idx[0]], -1),
        np.stack([np.full(nu, bottom), idx[-1], np.roll(idx[-1], -1)], -1),
    ])
    return v, f


def mesh_scene_of(v: np.ndarray, f: np.ndarray, name: str) -> Scene:
    """A bare mesh as SCN-FORMAT.md renders one: default material, headlight, ambient 0.3."""
    return Scene([Mesh(v, f, name=name)], [], [headlight()], None, (0, 0, 0), (0.3, 0.3, 0.3), path=name)


def mesh_camera(scene: Scene) -> Camera:
    """A view in which the bumpy sphere fills most of a 16:9 image (about 70 % of rays hit)."""
    r = scene.radius / math.sqrt(3)  # the bumpy sphere's radius (its box is a cube)
    return Camera(scene.centre + np.array([0.0, 0.3, 2.6]) * r, (0.0, -0.1, -1.0), (0.0, 1.0, 0.0), 0.5)


def pixel_centres(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    ys, xs = np.mgrid[0:height, 0:width]
    return xs.ravel() + 0.5, ys.ravel() + 0.5


def tile_rays(camera: Camera, centre: np.ndarray, width: int, height: int):
    """The pixel-centre rays of the image in centred float32 coordinates, cut into
    128×128 tiles: (eye (3,) float32, list of (k, 3) float32 direction arrays)."""
    x, y = pixel_centres(width, height)
    d = camera.directions(width, height, x, y).astype(np.float32).reshape(height, width, 3)
    chunks = [np.ascontiguousarray(d[y0:y0 + 128, x0:x0 + 128].reshape(-1, 3))
              for y0 in range(0, height, 128) for x0 in range(0, width, 128)]
    return (camera.eye - centre).astype(np.float32), chunks


# ---------------------------------------------------------------- the machine
def _version(dist: str) -> str:
    from importlib import metadata

    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def machine_lines() -> list[str]:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    load = " ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "n/a"
    libs = ["numpy", "scipy", "trimesh", "embreex", "numba", "llvmlite", "matplotlib", "open3d-cpu", "open3d",
            "mitsuba"]
    vers = ", ".join(f"{d} {_version(d)}" for d in libs)
    return [
        f"date: {time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}",
        f"cpu: {cpu}; cores: {os.cpu_count()} ({usable} usable); load average {load}",
        f"python {platform.python_version()} on {platform.system()} {platform.release()} ({platform.machine()})",
        f"libraries: {vers}",
    ]


# ---------------------------------------------------------------- sections
def _progressive():
    try:
        return importlib.import_module("raycaster.progressive")
    except ImportError as exc:
        raise Skipped(f"raycaster.progressive is not available ({exc})") from None


def _showcase() -> Scene:
    from .cli import default_scene_path
    from .scenefile import load_scene

    return load_scene(default_scene_path())


def _image_error(img: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """(RMSE in 8-bit levels over all channels, fraction of pixels not equal)."""
    diff = img.astype(np.float64) - ref
    return float(np.sqrt(np.mean(diff * diff))), float(np.mean(np.any(img != ref, axis=-1)))


def section_convergence(cfg: Config, ctx: dict) -> list[Table]:
    """1. Error against the finished image at each pass and at elapsed times."""
    prog = _progressive()
    W, H = cfg.converge_size
    tab = Table("convergence", f"progressive renderer at {W}x{H}: error against its finished image",
                ["scene", "ms", "pass", "block", "done %", "RMSE (8-bit)", "wrong px %"])
    curves = {}
    mesh = ctx["peer_scene"]
    for name, scene, cam in (("mesh", mesh, mesh_camera(mesh)), ("showcase.scn", _showcase(), None)):
        cam = cam or scene.camera_or_default(W, H)
        render(scene, cam, W, H)  # build Embree and compile kernels outside the timing
        snaps = []
        t0 = time.perf_counter()
        with prog.ProgressiveRenderer(scene, cam, W, H) as pr:
            last = None
            while True:
                st = pr.stats
                key = (st.pass_index, int(st.fraction * 10))  # each pass, and each tenth done
                if key != last or st.done:
                    snaps.append((time.perf_counter() - t0, st.pass_index, st.step, st.fraction, pr.image.copy()))
                    last = key
                if st.done:
                    break
                time.sleep(0.001)
            final = pr.image.copy()
            finished = pr.stats.finished_seconds
        curve = []
        for el, p, step, frac, img in snaps:
            rmse, wrong = _image_error(img, final)
            curve.append((el * 1e3, rmse, wrong))
            tab.add(name, el * 1e3, p, step or "aa", 100 * frac, rmse, 100 * wrong)
        tab.notes.append(f"{name}: finished in {finished * 1e3:.1f} ms (renderer's own clock)")
        curves[name] = curve
    ctx["plots"]["convergence"] = curves
    return [tab]


def _tessellations(cfg: Config):
    """(shape name, analytic shape, [(label, vertices, faces, vertex normals)]) for
    unit-size shapes: trimesh's tessellations with the exact normal of the surface at
    each corner (faces unshared, so a cap keeps its own normal at the rim), as a
    modelling tool exports a smooth-shaded mesh."""
    import trimesh

    from . import shapes as S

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
        levels.append((f"icosphere {k}", *_unshared(m.vertices, m.faces, sphere_normal, False)))
    out = [("sphere", S.Sphere((0, 0, 0), 1.0), levels)]
    if hasattr(S, "Cylinder"):
        levels = []
        for n in cfg.cyl_sections:
            m = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=n)
            levels.append((f"{n} sections", *_unshared(m.vertices @ rot.T, m.faces, cylinder_normal, True)))
        out.append(("cylinder", S.Cylinder((0, 0, 0), 1.0, 2.0), levels))
    if hasattr(S, "Cone"):
        levels = []
        for n in cfg.cyl_sections:
            m = trimesh.creation.cone(radius=1.0, height=2.0, sections=n)
            levels.append((f"{n} sections", *_unshared(m.vertices @ rot.T - (0, 1.0, 0), m.faces, cone_normal, True)))
        out.append(("cone", S.Cone((0, 0, 0), 1.0, 2.0), levels))
    return out


def _unshared(v, f, normal, caps: bool):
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
        ms = median_time(lambda: render(scene, cam, W, H), cfg.repeats) * 1e3
        tab.add(name, "analytic", None, None, ms, 0.0, 0.0, 0.0, 0.0)
        curve = [("analytic", ms, 0.0)]
        for label, v, f, vn in levels:
            ms_scene = Scene([Mesh(v, f, vn, name=label)], [], [headlight()], None, (0, 0, 0), (0.3, 0.3, 0.3))
            t0 = time.perf_counter()
            ms_scene.embree.commit()
            build = (time.perf_counter() - t0) * 1e3
            got = render(ms_scene, cam, W, H)
            ms = median_time(lambda: render(ms_scene, cam, W, H), cfg.repeats) * 1e3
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


def _supersample(view, spp: int, seed: int) -> np.ndarray:
    """The (H, W, 3) uint8 image of the mean clamped linear colour of spp jittered
    samples per pixel (k×k strata, k = √spp), sRGB-encoded like a shaded pixel."""
    from .render import pool
    from .shading import srgb_encode, to_u8

    W, H = view.width, view.height
    k = int(round(math.sqrt(spp)))
    rng = np.random.default_rng(seed)
    jitter = rng.random((k * k, 2))
    sx = (np.arange(k * k) % k + jitter[:, 0]) / k
    sy = (np.arange(k * k) // k + jitter[:, 1]) / k
    acc = np.zeros((H, W, 3))

    def band(y0):
        y1 = min(H, y0 + 16)
        ys, xs = np.mgrid[y0:y1, 0:W]
        out = np.zeros((y1 - y0, W, 3))
        for a, b in zip(sx, sy):
            s = view.trace((xs + a).ravel(), (ys + b).ravel())
            out += np.clip(s.value.reshape(y1 - y0, W, 3), 0.0, 1.0)
        acc[y0:y1] = out

    list(pool().map(band, range(0, H, 16)))
    return to_u8(srgb_encode(acc / (k * k)))


def section_aa(cfg: Config, ctx: dict) -> list[Table]:
    """3. Samples per pixel against error versus a high-sample reference."""
    from .render import View

    W, H = cfg.aa_size
    scene = _showcase()
    cam = scene.camera_or_default(W, H)
    view = View(scene, cam, W, H, "shaded")
    ref = _supersample(view, cfg.aa_reference, seed=99)
    tab = Table("antialiasing", f"anti-aliasing on showcase.scn at {W}x{H} against {cfg.aa_reference} "
                "stratified jittered samples per pixel", ["method", "spp", "ms", "RMSE (8-bit)", "wrong px %"])
    curve = []
    one = render(scene, cam, W, H)
    ms = median_time(lambda: render(scene, cam, W, H), cfg.repeats) * 1e3
    rmse, wrong = _image_error(one.rgb, ref)
    tab.add("pixel centres (render)", 1, ms, rmse, 100 * wrong)
    curve.append((1, ms, rmse))
    for spp in cfg.aa_spp:
        if spp == 1:
            continue
        t0 = time.perf_counter()
        img = _supersample(view, spp, seed=spp)
        ms = (time.perf_counter() - t0) * 1e3
        rmse, wrong = _image_error(img, ref)
        tab.add("stratified jitter", spp, ms, rmse, 100 * wrong)
        curve.append((spp, ms, rmse))
    try:
        prog = _progressive()
    except Skipped as exc:
        tab.notes.append(f"progressive aa: skipped: {exc}")
    else:
        t0 = time.perf_counter()
        with prog.ProgressiveRenderer(scene, cam, W, H, aa=True) as pr:
            pr.wait()
            ms = (time.perf_counter() - t0) * 1e3
            rmse, wrong = _image_error(pr.image, ref)
        tab.add("progressive aa=True (edges only)", None, ms, rmse, 100 * wrong)
    tab.notes.append("ms: one run per row; the reference is itself a finite sample (its own noise is in every row)")
    ctx["plots"]["aa"] = curve
    return [tab]


def _peer_rows(cfg: Config, scene: Scene, cam: Camera, W: int, H: int):
    """The contenders of section 4: name -> (callable, rays it traces, note)."""
    emb = scene.embree
    emb.commit()
    eye32, chunks = tile_rays(cam, scene.centre, W, H)
    one = ThreadPoolExecutor(1)
    two = ThreadPoolExecutor(2)

    def raw(d):
        return emb.scene.run(np.broadcast_to(eye32, d.shape), d, output=1)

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
    from . import fastpath
    from .render import View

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
                     f"{r_raw:.2f} x -> {_verdict(r_raw >= TARGET_RAW2)}")
    if "trimesh intersects_location" in times:
        r_tm = ratio(times, ours, "trimesh intersects_location")
        tab.notes.append(f"target: >= {TARGET_TRIMESH} x trimesh intersects_location: {r_tm:.2f} x -> "
                         f"{_verdict(r_tm >= TARGET_TRIMESH)}")
    if "Open3D cast_rays (default threads)" in times:
        tab.notes.append(f"Open3D cast_rays (rays only, no shading) against our finished image: "
                         f"ours takes {1 / ratio(times, ours, 'Open3D cast_rays (default threads)'):.2f} x its time")
    tabs = [tab]
    try:
        tabs.append(stage_table(cfg, scene, cam, W, H))
    except Skipped as exc:
        tab.notes.append(f"stages: skipped: {exc}")
    try:
        prog = _progressive()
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
                         f"{_verdict(f_ms <= TARGET_COARSE_MS)}")
    return tabs


def sphere_grid(count: int, radius: float) -> list:
    """``count`` spheres of ``radius`` on a square grid in the z = 0 plane, 2.5 r apart."""
    from .shapes import Sphere

    k = int(math.ceil(math.sqrt(count)))
    idx = np.arange(count)
    cx = (idx % k - (k - 1) / 2) * 2.5 * radius
    cy = (idx // k - (k - 1) / 2) * 2.5 * radius
    return [Sphere((x, y, 0.0), radius) for x, y in zip(cx, cy)]


def section_scaling(cfg: Config, ctx: dict) -> list[Table]:
    """5. Meshes, images and sphere counts: build time, ms per image, rays/s, memory."""
    W, H = cfg.scale_size
    mt = Table("scaling_meshes", f"meshes at {W}x{H} (shaded, headlight)",
               ["triangles", "normals ms", "Embree build ms", "ms/image", "Mrays/s", "peak memory MB"])
    curves = {"meshes": [], "images": [], "spheres": []}
    for tri in cfg.scale_triangles:
        v, f = bumpy_sphere(tri)
        with PeakRSS() as mem:
            scene = mesh_scene_of(v, f, f"bumpy sphere {tri}")
            cam = mesh_camera(scene)
            t0 = time.perf_counter()
            scene.meshes[0].corner_normals  # angle-weighted vertex normals, per face corner
            t1 = time.perf_counter()
            scene.embree.commit()
            t2 = time.perf_counter()
            ms = median_time(lambda: render(scene, cam, W, H), cfg.repeats) * 1e3
        mt.add(scene.triangle_count, (t1 - t0) * 1e3, (t2 - t1) * 1e3, ms, W * H / ms / 1e3, mem.peak_mb)
        curves["meshes"].append((scene.triangle_count, ms))
        if tri == cfg.scale_triangles[min(2, len(cfg.scale_triangles) - 1)]:  # 1M in the full run
            image_scene, image_cam = scene, cam
    mt.notes.append("normals: the shading normals' table; build: Embree's TriangleMesh and BVH; peak memory: the process's resident size above "
                    "its level before the mesh was made, sampled every 2 ms while making, building and rendering")
    it = Table("scaling_images", f"images, {image_scene.triangle_count:,}-triangle mesh",
               ["image", "rays", "ms/image", "Mrays/s"])
    for w, h in cfg.scale_images:
        ms = median_time(lambda: render(image_scene, image_cam, w, h), cfg.repeats) * 1e3
        it.add(f"{w}x{h}", w * h, ms, w * h / ms / 1e3)
        curves["images"].append((w * h, ms))
    st = Table("scaling_spheres", f"spheres at {W}x{H} (primary rays, no shadows): N spheres against one "
               "sphere covering the same area", ["spheres", "ms/image", "Mrays/s", "one sphere ms", "ratio"])
    cam = Camera((0.0, 0.0, 10.0), (0, 0, -1), (0, 1, 0), 0.5)
    for count in cfg.sphere_counts:
        r = 3.0 / (2.5 * math.ceil(math.sqrt(count)))  # the grid spans about 6 units whatever the count
        many = Scene(sphere_grid(count, r), [], [headlight()], None, (0, 0, 0), (0.3, 0.3, 0.3))
        single = Scene(sphere_grid(1, r * math.sqrt(count)), [], [headlight()], None, (0, 0, 0), (0.3, 0.3, 0.3))
        times = rounds({"many": lambda: render(many, cam, W, H, shadows=False),
                        "one": lambda: render(single, cam, W, H, shadows=False)}, cfg.repeats)
        ms = float(np.median(times["many"])) * 1e3
        q = ratio(times, "one", "many")
        st.add(count, ms, W * H / ms / 1e3, float(np.median(times["one"])) * 1e3, q)
        curves["spheres"].append((count, ms))
    last = st.rows[-1]
    st.notes.append(f"target: {last[0]:,} spheres within {TARGET_SPHERES:.0f} x one sphere of the same area: "
                    f"{last[4]:.2f} x -> {_verdict(last[4] <= TARGET_SPHERES)}")
    ctx["plots"]["scaling"] = curves
    return [mt, it, st]


def section_work(cfg: Config, ctx: dict) -> list[Table]:
    """6. Work skipped: rays cast against W×H, shape tests against the naive count."""
    from .render import TILE, View, tiles

    W, H = cfg.scale_size
    tab = Table("work_skipped", f"work skipped at {W}x{H}",
                ["scene", "pixels", "rays cast", "pixels without a ray %", "empty tiles", "tiles",
                 "shape tests", "naive tests", "tests skipped %"])
    count = cfg.sphere_counts[-1]
    r = 3.0 / (2.5 * math.ceil(math.sqrt(count)))
    far = Camera((0.0, 0.0, 30.0), (0, 0, -1), (0, 1, 0), 0.5)
    cases = [("showcase.scn", _showcase(), None),
             (f"{count} spheres", Scene(sphere_grid(count, r), [], [headlight()], None, (0, 0, 0), (0.3, 0.3, 0.3)), far),
             ("mesh, small in view", ctx["peer_scene"], Camera((0, 0, 6.0), (0, 0, -1), (0, 1, 0), 0.5))]
    try:
        prog = _progressive()
    except Skipped as exc:
        prog = None
        tab.notes.append(f"rays cast by the progressive renderer: skipped: {exc}")
    for name, scene, cam in cases:
        cam = cam or scene.camera_or_default(W, H)
        view = View(scene, cam, W, H)
        tests = 0
        for x0, y0, w, h in tiles(W, H, TILE):
            xs = np.arange(x0, x0 + w) + 0.5
            ys = np.arange(y0, y0 + h) + 0.5
            X, Y = np.meshgrid(xs, ys)
            for _k, rows in view.candidates(X.ravel(), Y.ravel(), (xs[0], xs[-1], ys[0], ys[-1])):
                tests += w * h if rows is None else len(rows)
        naive = len(scene.shapes) * W * H
        rays = empty = ntiles = None
        if prog is not None:
            with prog.ProgressiveRenderer(scene, cam, W, H) as pr:
                pr.wait()
                rays = pr.stats.rays
            tiles_empty = prog._empty_tiles(view)  # the renderer's own test of its 64×64 tiles
            empty, ntiles = int(tiles_empty.sum()), int(tiles_empty.size)
        tab.add(name, W * H, rays, None if rays is None else 100 * (1 - rays / (W * H)), empty, ntiles,
                tests, naive, 100 * (1 - tests / naive) if naive else None)
    tab.notes.append("shape tests: primary rays tried against analytic shapes by render()'s screen-space "
                     "culling (meshes go to Embree's BVH); rays cast: the progressive renderer's count, which "
                     "skips tiles the scene's projected bounds miss")
    return [tab]


#: address-space limit of the sections run in a child process: a section that would
#: take more fails with MemoryError there instead of pushing a shared machine into
#: its out-of-memory killer
CHILD_MEMORY_GB = 8


def rows_in_child(module: str, call: str, limit_gb: float = CHILD_MEMORY_GB) -> list[dict]:
    """``raycaster.<module>.<call>`` evaluated in a child Python process under an
    address-space limit; its list of row dicts comes back as JSON. Raises Skipped
    when the module or function is missing and RuntimeError when the child fails."""
    import json
    import subprocess

    code = (
        "import json, sys\n"
        "try:\n"
        f"    import raycaster.{module} as m\n"
        "except ModuleNotFoundError as exc:\n"
        "    print(json.dumps({'missing': str(exc)})); sys.exit(0)\n"
        f"fn = getattr(m, {call.split('(')[0]!r}, None)\n"
        "if fn is None:\n"
        f"    print(json.dumps({{'missing': 'raycaster.{module} has no {call.split('(')[0]}()'}})); sys.exit(0)\n"
        f"rows = m.{call}\n"
        "print(json.dumps({'rows': rows}, default=lambda o: o.item() if hasattr(o, 'item') else str(o)))\n"
    )

    def limit():  # in the child, before it runs
        import resource

        cap = int(limit_gb * 2 ** 30)
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))

    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          preexec_fn=limit if os.name == "posix" else None)
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or ["(no message)"])[-1]
        raise RuntimeError(f"raycaster.{module}.{call} failed in its child process (exit {proc.returncode}, "
                           f"address space limited to {limit_gb:g} GB): {tail}")
    answer = json.loads(proc.stdout.strip().splitlines()[-1])
    if "missing" in answer:
        raise Skipped(f"not available: {answer['missing']}")
    return answer["rows"]


def _rows_table(name: str, title: str, rows: list[dict]) -> Table:
    cols = list(rows[0].keys())
    tab = Table(name, title, cols)
    for r in rows:
        tab.add(*[r.get(c) for c in cols])
    return tab


def section_accel(cfg: Config, ctx: dict) -> list[Table]:
    """The acceleration structures of the analytic shapes (issue 8), as
    ``raycaster.accel.bench_rows`` reports them (in a child process, memory-capped)."""
    try:
        rows = rows_in_child("accel", f"bench_rows({cfg.quick})")
    except RuntimeError as exc:
        raise Skipped(str(exc)) from None
    if not rows:
        raise Skipped("raycaster.accel.bench_rows returned nothing")
    return [_rows_table("accel", "acceleration structures (raycaster.accel.bench_rows)", rows)]


SECTIONS = [
    ("1. convergence of the progressive renderer", section_convergence),
    ("2. analytic against tessellated", section_analytic),
    ("3. anti-aliasing", section_aa),
    ("4. peers on the same rays and mesh", section_peers),
    ("5. scaling", section_scaling),
    ("6. work skipped", section_work),
    ("acceleration structures", section_accel),
]


# ---------------------------------------------------------------- plots
def write_plots(plots: dict, folder: str) -> list[str]:
    """PNG plots of the curves gathered by the sections (matplotlib, headless)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []

    def save(fig, name):
        path = os.path.join(folder, name)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    if "convergence" in plots:
        fig, ax = plt.subplots(figsize=(6, 4))
        for name, curve in plots["convergence"].items():
            ms, rmse, _ = zip(*curve)
            ax.plot(ms, np.maximum(rmse, 1e-3), marker="o", label=name)
        ax.set(xlabel="elapsed ms", ylabel="RMSE against finished image (8-bit, floor 1e-3)", yscale="log",
               title="progressive convergence")
        ax.legend()
        save(fig, "convergence.png")
    if "analytic" in plots:
        fig, ax = plt.subplots(figsize=(6, 4))
        for name, curve in plots["analytic"].items():
            _, ms, err = zip(*curve[1:])
            ax.plot(err, ms, marker="o", label=f"{name} meshes")
            ax.axhline(curve[0][1], ls="--", lw=1, color=ax.lines[-1].get_color(), label=f"{name} analytic")
        ax.set(xlabel="median depth error (radii)", ylabel="ms per image", xscale="log",
               title="analytic against tessellated")
        ax.legend(fontsize=8)
        save(fig, "analytic_vs_mesh.png")
    if "aa" in plots:
        fig, ax = plt.subplots(figsize=(6, 4))
        spp, ms, rmse = zip(*plots["aa"])
        ax.plot(spp, rmse, marker="o")
        ax.set(xlabel="samples per pixel", ylabel="RMSE against reference (8-bit)", xscale="log", yscale="log",
               title="anti-aliasing")
        save(fig, "antialiasing.png")
    if "scaling" in plots:
        fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
        for ax, (key, xl) in zip(axes, (("meshes", "triangles"), ("images", "pixels"), ("spheres", "spheres"))):
            if plots["scaling"][key]:
                x, ms = zip(*plots["scaling"][key])
                ax.plot(x, ms, marker="o")
            ax.set(xlabel=xl, ylabel="ms per image", xscale="log", yscale="log", title=f"scaling: {key}")
        save(fig, "scaling.png")
    return written


# ---------------------------------------------------------------- command
def add_parser(sub) -> None:
    """Add ``bench`` to raycaster.cli's subcommands."""
    p = sub.add_parser("bench", help="run time against error, and peers on the same rays")
    p.add_argument("--quick", action="store_true", help="CI-sized run (small meshes and images)")
    p.add_argument("--out", metavar="DIR", help="also write each table as CSV and the curves as PNG plots here")
    p.add_argument("--stability", action="store_true", help="also run the accuracy stress table (issue 6)")


def run(args) -> int:
    """Run the suite and print its tables; 0 on success, 2 on a bad --out."""
    from .cli import CliError

    out = args.out
    if out is not None:
        try:
            os.makedirs(out, exist_ok=True)
        except OSError as exc:
            raise CliError(f"{out}: cannot create the output folder: {exc.strerror or exc}") from None
    cfg = Config.make(args.quick)
    print(f"raycast bench{' --quick' if cfg.quick else ''}")
    for line in machine_lines():
        print(line)
    t_start = time.perf_counter()
    v, f = bumpy_sphere(cfg.peer_triangles)
    ctx = {"plots": {}, "peer_scene": mesh_scene_of(v, f, f"bumpy sphere {len(f)}")}
    # Load the compiled kernels and Embree's device before anything is timed or weighed.
    tiny = mesh_scene_of(*bumpy_sphere(64), "warm-up")
    render(tiny, mesh_camera(tiny), 16, 9)
    tables: list[Table] = []
    for title, fn in SECTIONS:
        print(f"\n## {title}")
        sys.stdout.flush()
        t0 = time.perf_counter()
        try:
            for tab in fn(cfg, ctx):
                print(tab.title)
                tab.print()
                tables.append(tab)
        except Skipped as exc:
            print(f"skipped: {exc}")
        print(f"({time.perf_counter() - t0:.1f} s)")
    print("\n## stability (--stability)")
    if args.stability:
        try:
            rows = rows_in_child("stability", f"report({not cfg.quick})")
        except (Skipped, RuntimeError) as exc:
            print(f"skipped: {exc}")
        else:
            stability = importlib.import_module("raycaster.stability")
            stability.print_table(rows)
            tables.append(_rows_table("stability", "stability (raycaster.stability.report)", rows))
    else:
        print("skipped: run with --stability")
    if out is not None:
        written = [t.write_csv(out) for t in tables]
        try:
            written += write_plots(ctx["plots"], out)
        except ImportError as exc:
            print(f"plots: skipped: matplotlib is not installed ({exc}); pip install 'raycaster[bench]'")
        print(f"\nwrote {len(written)} files to {out}")
    print(f"\ntotal {time.perf_counter() - t_start:.1f} s")
    return 0
