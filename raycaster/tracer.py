"""A view's compiled tracer: the records the tile kernel reads (``kernels.records``),
made once per scene where they depend on the scene alone and once per view where they
depend on the camera or the options, and the calls that trace samples, lattices and
whole images through ``kernels.tile.trace``.

Per scene (``scene_tables``, kept on the scene): the meshes' tables and the materials.
Per view: the camera's constants, the lights resolved for the camera, the options.
The shapes' structure and table are the scene's own (``Scene.compiled_walk``, built once
per structure kind).
"""
from __future__ import annotations

import threading

import numpy as np

from . import embree as E
from .appearance import MASK
from .kernels import records, walk
from .kernels.camera import TX, camera_constants, column_table
from .kernels.records import (
    NO_LATTICES,
    NO_SAMPLES,
    WIDTH,
    Appearance,
    Lattices,
    Lights,
    Materials,
    MeshTables,
    Outputs,
    Rays,
    Tables,
    has_rgb,
    has_value,
    lattice_count,
    lattices,
)
from .kernels.shapes import ShapeTable
from .kernels.tile import compile_trace, trace
from .samples import Samples
from .shading import srgb_encode, to_u8
from .shapearrays import shape_table

_EMPTY_F32 = np.empty((0, 3), np.float32)
_EMPTY_U8 = np.empty((0, 3), np.uint8)
#: the shapes of a scene without shapes: an empty table of the same types
_NO_SHAPES = shape_table([])
#: rectangles of the one-shot render: >= 4,096 rays each for two threads to scale
RECT = 128
#: the least samples a thread's buffers of ``Tracer.trace_lattices`` hold
MIN_BUFFER = 8192


def _mesh_tables(scene, emb) -> MeshTables:
    """What the kernel reads of the meshes (empty tables without meshes)."""
    if emb is None:
        return MeshTables(np.empty(0, np.int32), np.zeros(1, np.int64), np.empty(0, np.int64),
                          np.empty((0, 9), np.float32), np.empty((0, 3), np.float32))
    return MeshTables(np.ascontiguousarray(scene.mesh_ids, dtype=np.int32),
                      np.ascontiguousarray(emb.face_offset, dtype=np.int64),
                      np.empty(0, np.int64) if emb.first_copy is None else emb.first_copy,
                      emb.corner_normals, emb.face_normals)


def _f64(a, shape=None):
    return np.ascontiguousarray(np.zeros(shape) if a is None else a, dtype=np.float64)


def _materials(scene) -> Materials:
    rows = np.zeros(len(scene.materials), records.MATERIAL)
    rows["base"] = scene.mat_e + scene.mat_ka * scene.ambient
    for name, column in (("kd", scene.mat_kd), ("ks", scene.mat_ks), ("ka", scene.mat_ka), ("e", scene.mat_e),
                         ("shiny", scene.mat_n), ("alpha", scene.mat_alpha), ("cutoff", scene.mat_cutoff),
                         ("normal_scale", scene.mat_normal_scale), ("base_tex", scene.mat_base_tex),
                         ("emissive_tex", scene.mat_emissive_tex), ("normal_tex", scene.mat_normal_tex),
                         ("specular", np.any(scene.mat_ks > 0, axis=1)), ("unlit", scene.mat_unlit),
                         ("cut_out", scene.mat_alpha_mode == MASK)):
        rows[name] = column
    return Materials(np.ascontiguousarray(scene.prim_material, dtype=np.int64), rows)


def _appearance(app, ambient, centre) -> Appearance:
    """The kernel's record of a scene's ``raycaster.appearance.SceneAppearance`` (None:
    none drawn)."""
    from .textures import SRGB_TO_LINEAR, empty_tables

    get = (lambda name: None) if app is None else (lambda name: getattr(app, name))  # noqa: E731
    t = empty_tables() if app is None else app.textures
    face = get("face_material")
    tangent = get("corner_tangent")
    return Appearance(np.ascontiguousarray(np.empty(0, np.int32) if face is None else face, dtype=np.int32),
                      _f64(get("corner_uv"), (0, 6)), _f64(get("corner_colour"), (0, 12)),
                      _f64(get("face_colour"), (0, 4)),
                      np.ascontiguousarray(np.zeros((0, 12)) if tangent is None else tangent, dtype=np.float32),
                      np.ascontiguousarray(t.img_data, dtype=np.uint8),
                      np.ascontiguousarray(t.img_offset, dtype=np.int64),
                      np.ascontiguousarray(t.img_size, dtype=np.int64).reshape(-1, 2),
                      np.ascontiguousarray(t.slot_image, dtype=np.int64),
                      np.ascontiguousarray(t.slot_wrap, dtype=np.int8).reshape(-1, 2),
                      _f64(t.slot_xform).reshape(-1, 2, 3), np.array(SRGB_TO_LINEAR, dtype=np.float64),
                      _f64(ambient), _f64(centre))


def _has_appearance(app) -> bool:
    """Whether a scene's appearance tables hold anything the kernel draws."""
    return app is not None and (len(app.textures.slot_image) > 0 or any(
        getattr(app, k) is not None for k in ("face_material", "corner_uv", "corner_colour", "face_colour")))


_TABLES_LOCK = threading.Lock()


def scene_tables(scene) -> tuple[MeshTables, Materials, Appearance | None]:
    """The per-scene records (the meshes' tables, the materials, the appearance, None
    where the scene has none), made on first use and kept on the scene: every view of
    the scene shares them."""
    found = scene.__dict__.get("_tile_tables")
    if found is None:
        with _TABLES_LOCK:
            found = scene.__dict__.get("_tile_tables")
            if found is None:
                app = scene.appearance
                drawn = _appearance(app, scene.ambient, scene.centre) if _has_appearance(app) else None
                found = scene.__dict__["_tile_tables"] = (_mesh_tables(scene, scene.embree), _materials(scene), drawn)
    return found


def light_tables(view) -> tuple[Lights, bool]:
    """(the view's ``Lights``, whether any casts a shadow ray): no light where the mode
    has no lighting, and none that is black (Phong skips black lights). Tables of no
    light rather than None: one compiled variant for every mode."""
    lit = records.MODE_CODES[view.mode] == records.SHADED
    return _lights([lt for lt in view.lights if np.any(lt.color > 0)] if lit else [], view.shadows)


def _lights(lights, shadows: bool) -> tuple[Lights, bool]:
    table = np.zeros(len(lights), records.LIGHT)
    for j, lt in enumerate(lights):
        table[j] = (records.LIGHT_CODES[lt.kind], lt.color, _vec(lt.position), _vec(lt.direction), lt.attenuation,
                    lt.cos_cut, lt.dropoff, bool(lt.casts) and shadows)
    return table, bool(table["casts"].any())


def _vec(v):
    return np.zeros(3) if v is None else v


def _rays(cam, a_tab, eye) -> Rays:
    return Rays(np.asarray(cam, dtype=np.float64), np.asarray(a_tab, dtype=np.float64),
                np.asarray(eye, dtype=np.float32))


def example_records() -> tuple[ShapeTable, Appearance, Tables, Outputs, np.ndarray]:
    """Records of the types a view of shapes and meshes with their own appearance (the
    built-in showcase) passes: empty tables, no light. The kernel's callees compile from
    their types alone."""
    no_mats = Materials(np.zeros(1, np.int64), np.zeros(1, records.MATERIAL))
    tables = Tables(_rays(np.zeros(16), np.zeros(1), np.zeros(3)), _mesh_tables(None, None), no_mats,
                    _lights([], False)[0],
                    records.options(records.SHADED, True, True, 0.0, 0.0, np.zeros(3), np.zeros(3)))
    out = Tracer._out(np.empty(0), np.empty(0, np.int32), np.empty((0, 3), np.float32), None, None)
    return _NO_SHAPES, _appearance(None, np.zeros(3), np.zeros(3)), tables, out, records.packet()


def _example_walker():
    """A walker of the type a scene of many shapes has (the structure ``auto`` picks
    for them, a tree: every tree's record has the same types), holding none."""
    record = walk.record(walk.TREE, np.zeros(0, np.int64))
    return record, walk.workspace(record)


def ahead_calls() -> list:
    """The kernel's callees (callee, example arguments) in the order to compile them
    before the scene is known (``tile.ahead_of_scene``): first those every scene's
    kernel calls with the same types, then those of a scene of shapes and meshes with
    their own appearance (the built-in showcase's)."""
    from .kernels.tile import ahead_of_scene, calls

    table, app, tables, out, pk = example_records()
    return ahead_of_scene(calls(_example_walker(), table, app, NO_SAMPLES, NO_LATTICES, tables, out, pk))


def start_compiling() -> bool:
    """Where the kernel's callees are not in the disk cache yet, start compiling them on
    a second core now, while the scene loads (``kernels.precompile``), in the order of
    ``ahead_calls``, or take over the process an entry point started on that list
    (``kernels.ahead``); the first view's tracer hands over the list its scene needs.
    Whether anything is compiling."""
    from .kernels import ahead, precompile

    if ahead.marked():  # warm
        ahead.stop(ahead.take())
        return False
    return precompile.start(ahead_calls())


class Tracer:
    """What the kernel needs of a ``View`` (its ``Tables``, the Embree functions and the
    shapes' structure) and the calls that trace samples, lattices and whole images."""

    def __init__(self, view):
        scene = view.scene
        self.view = view
        self._local = threading.local()
        self._compiled = False
        self.emb = emb = scene.embree  # None without meshes
        W, H = view.width, view.height
        cam = camera_constants(view.camera, W, H, view.eye)
        self.mode = records.MODE_CODES[view.mode]
        mesh, mats, drawn = scene_tables(scene)
        appearance = bool(view.appearance) and drawn is not None
        cut_outs = appearance and emb is not None and bool(mats.rows["cut_out"].any())
        lights, shadow_rays = light_tables(view)
        self.structure = self.table = None
        if scene.shapes:
            self.structure, self.table = scene.compiled_walk(view.accel)
        self.app = drawn if appearance else None
        self.isect = E.intersect_function(WIDTH) if emb is not None else None
        self.occl = E.occluded_function(WIDTH) if emb is not None and shadow_rays else None
        bg = scene.background
        miss = to_u8(srgb_encode(np.clip(bg, 0.0, 1.0)) if view.mode == "shaded" else bg)
        opts = records.options(self.mode, view.smooth, cut_outs, scene.radius * 2.0 ** -40,
                        np.max(np.abs(view.eye)), bg, miss)
        self.tables = Tables(_rays(cam, column_table(W, cam[TX]), view.eye), mesh, mats, lights, opts)

    def _outputs(self, n):
        return (np.empty(n, np.float64), np.empty(n, np.int32), np.empty((n, 3), np.float32),
                np.empty((n, 3), np.float32) if has_value.py_func(self.mode) else None,
                np.empty((n, 3), np.uint8) if has_rgb.py_func(self.mode) else None)

    def _handle(self):
        return 0 if self.emb is None else self.emb.handle  # the BVH is built on first use

    def _buffers(self):
        """A fresh packet workspace and walker (structure, traversal stack), None without
        shapes: one for primary and shadow rays (for one call on one thread)."""
        walker = None if self.structure is None else (self.structure, walk.workspace(self.structure))
        return records.packet(), walker

    def _thread_buffers(self):
        """This thread's workspace and walker (calls on one thread follow one another)."""
        found = getattr(self._local, "ws", None)
        if found is None:
            found = self._local.ws = self._buffers()
        return found

    @staticmethod
    def _out(t, ids, normals, value, rgb) -> Outputs:
        return Outputs(t, ids, normals, _EMPTY_F32 if value is None else value, _EMPTY_U8 if rgb is None else rgb)

    def _run(self, pk, walker, x, y, lat, out) -> None:
        args = (self.isect, self.occl, self._handle(), walker, self.table, self.app, x, y, lat, self.tables, out, pk)
        if not self._compiled:  # a variant not compiled yet: on both cores, once
            compile_trace(*args)
            self._compiled = True
        trace(*args)

    def trace(self, x: np.ndarray, y: np.ndarray) -> Samples:
        """Samples at image positions x, y (contiguous float64, pixel units): see
        ``View.trace``."""
        out = self._outputs(len(x))
        if len(x):
            pk, walker = self._buffers()
            self._run(pk, walker, x, y, NO_LATTICES, self._out(*out))
            return Samples(*out, shadow_rays=int(pk["shadow_rays"][0, 0]))
        return Samples(*out)

    def trace_lattices(self, lat: Lattices) -> Samples:
        """The samples of the lattices ``lat`` (``kernels.records.Lattices``, their
        ``dst`` and ``stride`` the samples one lattice after another, each row-major): the
        samples ``View.trace`` gives for the pixel centres (x0 + i·dx + ½, y0 + j·dy + ½)
        in that order, traced in packets of 4×2 lattice points.

        The arrays are this thread's buffers, reused by its next call (a progressive
        pass's task copies them into its framebuffers first): fresh ones per call cost
        page faults, and these stay in the cache for that copy."""
        n = lattice_count(lat)
        local = self._local
        if getattr(local, "out", None) is None or len(local.out[0]) < n:
            local.out = self._outputs(max(n, MIN_BUFFER))
        out = tuple(None if a is None else a[:n] for a in local.out)
        if n:
            pk, walker = self._thread_buffers()
            self._run(pk, walker, NO_SAMPLES, NO_SAMPLES, lat, self._out(*out))
        return Samples(*out)

    def render_into(self, executor, t, ids, normals, value, rgb) -> None:
        """The whole image into (H, W, ...) framebuffers (``value``, ``rgb`` None where the
        mode has none), rectangles of RECT×RECT pixels on ``executor``'s threads."""
        W, H = self.view.width, self.view.height
        out = self._out(t.reshape(-1), ids.reshape(-1), normals.reshape(-1, 3),
                        None if value is None else value.reshape(-1, 3), None if rgb is None else rgb.reshape(-1, 3))

        def run(rect):
            x0, y0 = rect
            pk, walker = self._buffers()
            lat = lattices([[x0, y0, 1, 1, min(RECT, W - x0), min(RECT, H - y0)]], dst=y0 * W + x0, stride=W)
            self._run(pk, walker, NO_SAMPLES, NO_SAMPLES, lat, out)

        rects = [(x, y) for y in range(0, H, RECT) for x in range(0, W, RECT)]
        if len(rects) == 1:
            run(rects[0])
        else:
            list(executor.map(run, rects))
