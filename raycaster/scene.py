"""Scene: primitives (analytic shapes and meshes), materials, lights, background, and
what the kernels trace them through (the shapes' table and structures, Embree's scene).

Primitives keep their ids in file order (the scene format, Ids). Rays are made in the
scene's centred coordinates (world minus ``centre``, computed in float64), and every
primitive is used in them: meshes are stored moved; the analytic shapes are held as
runs of arrays (``raycaster.shapearrays``: a run of spheres is a few arrays, not an
object per sphere), in world coordinates, and moved where they are used, each by the
float64 operations of its ``raycaster.shapes`` class: the kernels' table
(``Scene.table``), the boxes an acceleration structure is built from
(``shape_boxes``), and the shapes as objects (``Scene.shapes``, each made when first
asked for: a render needs none of them).
"""
from __future__ import annotations

import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import shapearrays as A
from .camera import Camera, overview
from .kernels import walk
from .kernels.shapes import ShapeTable
from .meshes import EmbreeMeshes, Mesh
from .shapes import Shape


def _rgb(value, name="colour") -> np.ndarray:
    v = np.asarray(value, dtype=np.float64).reshape(-1)
    if v.size == 1:
        v = np.repeat(v, 3)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be three finite numbers, got ({', '.join(f'{x:g}' for x in v)})")
    return v


@dataclass
class Material:
    """COS 426 material. Colours are linear RGB in [0, 1] (kt, ir kept, not rendered).

    ``texture`` is a ``.scn`` material's texture path as written (resolved); the fields
    after it are a mesh part's appearance, or a ``.scn`` texture's slot: ``alpha`` the
    factor's alpha, ``alpha_mode`` 0 opaque, 1 cut-out (``MASK``: alpha < ``cutoff`` is
    absent), 2 blend (drawn opaque); ``unlit`` (``KHR_materials_unlit``: B + e, no
    lighting); ``base_tex``, ``emissive_tex``, ``normal_tex`` ``raycaster.textures.TextureRef``
    or None; ``normal_scale`` the normal map's scale; ``name`` the file's name for it.
    """

    ka: np.ndarray = field(default_factory=lambda: np.full(3, 0.2))
    kd: np.ndarray = field(default_factory=lambda: np.full(3, 0.5))
    ks: np.ndarray = field(default_factory=lambda: np.full(3, 0.5))
    kt: np.ndarray = field(default_factory=lambda: np.zeros(3))
    e: np.ndarray = field(default_factory=lambda: np.zeros(3))
    n: float = 10.0
    ir: float = 1.0
    texture: str | None = None
    alpha: float = 1.0
    alpha_mode: int = 0
    cutoff: float = 0.5
    unlit: bool = False
    base_tex: Any = None
    emissive_tex: Any = None
    normal_tex: Any = None
    normal_scale: float = 1.0
    name: str | None = None

    def __post_init__(self):
        for name in ("ka", "kd", "ks", "kt", "e"):
            setattr(self, name, _rgb(getattr(self, name), name))
        self.n = float(self.n)
        self.ir = float(self.ir)

    @classmethod
    def of_row(cls, row: np.ndarray) -> Material:
        """A material without texture from a row of 17 finite numbers in the order of
        the ``material`` command (ka, kd, ks, kt, e, n, ir): the checks of the
        constructor need not run again."""
        m = object.__new__(cls)
        m.ka, m.kd, m.ks, m.kt, m.e = row[0:3], row[3:6], row[6:9], row[9:12], row[12:15]
        m.n, m.ir, m.texture = float(row[15]), float(row[16]), None
        return m

    def row(self) -> np.ndarray:
        """The material's 17 numbers (ka, kd, ks, kt, e, n, ir)."""
        return np.concatenate([self.ka, self.kd, self.ks, self.kt, self.e, [self.n, self.ir]])


#: the columns of a material's row: name -> (first, last + 1)
ROW = {"ka": (0, 3), "kd": (3, 6), "ks": (6, 9), "kt": (9, 12), "e": (12, 15), "n": (15, 16), "ir": (16, 17)}


class MaterialTable(Sequence):
    """Materials as a table: one row of 17 numbers each (``ROW``: ka, kd, ks, kt, e, n,
    ir), a ``Material`` object made only when one is asked for. A material given as an
    object (one with a texture, a mesh part's) is kept as it is (``given``); a scene of
    a hundred thousand materials read from a file holds a few arrays, not a hundred
    thousand objects."""

    def __init__(self, materials: Sequence[Material] = ()):
        self._chunks: list[np.ndarray] = []
        self._rows: np.ndarray | None = np.zeros((0, 17))
        self._n = 0
        self._objects: dict[int, Material] = {}
        self._given: list[int] = []
        if isinstance(materials, MaterialTable):
            self._chunks = [materials.rows]
            self._rows, self._n = materials.rows, len(materials)
            self._objects = dict(materials._objects)
            self._given = list(materials._given)
        else:
            self.extend(materials)

    def append_rows(self, rows: np.ndarray) -> None:
        """Add the materials without texture of (k, 17) rows of finite numbers."""
        rows = np.ascontiguousarray(rows, dtype=np.float64).reshape(-1, 17)
        self._chunks.append(rows)
        self._n += len(rows)
        self._rows = None

    def append(self, material: Material) -> None:
        """Add ``material``, kept as the object it is."""
        self._objects[self._n] = material
        self._given.append(self._n)
        self.append_rows(material.row())

    def extend(self, materials) -> None:
        for m in materials:
            self.append(m)

    @property
    def rows(self) -> np.ndarray:
        """(M, 17) float64: every material's row."""
        if self._rows is None:
            self._rows = np.concatenate(self._chunks) if len(self._chunks) != 1 else self._chunks[0]
            self._chunks = [self._rows]
        return self._rows

    def column(self, name: str) -> np.ndarray:
        """(M, 3) or (M,) float64: the column ``name`` of ``ROW`` over every material (a copy)."""
        a, b = ROW[name]
        c = self.rows[:, a:b]
        return np.ascontiguousarray(c if b - a > 1 else c[:, 0])

    @property
    def given(self) -> list[int]:
        """The indices of the materials given as objects, increasing."""
        return list(self._given)

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        k = int(k)
        if k < 0:
            k += self._n
        if not 0 <= k < self._n:
            raise IndexError("material index out of range")
        found = self._objects.get(k)
        if found is None:
            found = self._objects[k] = Material.of_row(self.rows[k])
        return found

    def __repr__(self) -> str:
        return f"<{self._n} materials>"


DEFAULT_MATERIAL = Material()
#: the material of a mesh file opened on its own (with ``BARE_MESH_AMBIENT`` and a
#: white headlight): a neutral grey whose brightest point, a face seen head-on
#: (ambient + diffuse + the specular peak), is ka·ambient + kd + ks = 0.92 < 1, so no
#: face washes out to white
BARE_MESH_MATERIAL = Material(ka=(0.4, 0.4, 0.4), kd=(0.6, 0.6, 0.6), ks=(0.2, 0.2, 0.2), n=20.0)
BARE_MESH_AMBIENT = (0.3, 0.3, 0.3)


@dataclass
class Light:
    """A light. ``kind`` is 'directional', 'point', 'spot' or 'area'.

    ``direction`` is the unit direction the light travels (directional, spot, area);
    ``position`` is in world units; ``attenuation`` is (ca, la, qa); ``cutoff`` is the
    spot cone's half-angle in radians and ``dropoff`` its exponent. A light with
    ``follows_camera`` (the headlight of a bare mesh) travels along the camera's
    towards direction, whatever ``direction`` says, and casts no shadow.
    """

    kind: str
    color: np.ndarray
    position: np.ndarray | None = None
    direction: np.ndarray | None = None
    attenuation: tuple[float, float, float] = (1.0, 0.0, 0.0)
    cutoff: float = math.pi
    dropoff: float = 0.0
    radius: float = 0.0
    follows_camera: bool = False
    casts_shadows: bool = True

    def __post_init__(self):
        if self.kind not in ("directional", "point", "spot", "area"):
            raise ValueError(f"unknown light kind {self.kind!r}")
        self.color = _rgb(self.color, "light colour")
        if self.position is not None:
            self.position = _rgb(self.position, "light position")
        if self.direction is not None:
            d = _rgb(self.direction, "light direction")
            n = np.linalg.norm(d)
            if n == 0:
                raise ValueError("light direction is zero")
            self.direction = d / n
        self.attenuation = tuple(float(a) for a in self.attenuation)

    @property
    def is_local(self) -> bool:
        return self.kind in ("point", "spot", "area")


DEFAULT_LIGHTS = (
    ((1.0, 1.0, 1.0), (-3.0, -4.0, -5.0)),
    ((0.5, 0.5, 0.5), (3.0, 2.0, 3.0)),
)


def default_lights() -> list[Light]:
    return [Light("directional", c, direction=d) for c, d in DEFAULT_LIGHTS]


def headlight() -> Light:
    return Light("directional", (1.0, 1.0, 1.0), direction=(0.0, 0.0, -1.0), follows_camera=True,
                 casts_shadows=False)



def _index(names: list[str], name: str) -> int:
    """The index of ``name`` in ``names``, appended if it is not there yet."""
    try:
        return names.index(name)
    except ValueError:
        names.append(name)
        return len(names) - 1


class ShapeList(Sequence):
    """A scene's analytic shapes as ``raycaster.shapes`` objects (centred coordinates,
    id order), each made from the scene's arrays when first asked for and then kept."""

    def __init__(self, scene: Scene):
        self._scene = scene
        self._made: dict[int, Shape] = {}

    def __len__(self) -> int:
        return len(self._scene.shape_ids)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        n = len(self)
        k = int(k)
        if k < 0:
            k += n
        if not 0 <= k < n:
            raise IndexError("shape index out of range")
        found = self._made.get(k)
        if found is None:
            run, j = self._scene._locate(k)
            found = self._made[k] = run.shape(j, self._scene._shift)
        return found

    def __iter__(self):
        for k in range(len(self)):
            yield self[k]

    def __repr__(self) -> str:
        return f"<{len(self)} shapes>"


class Scene:
    """A renderable scene.

    Parameters
    ----------
    primitives : analytic shapes (``raycaster.shapes`` objects, or runs of them as
        arrays: ``raycaster.shapearrays``) and meshes in world coordinates, in id order;
        a run takes an id per shape, or the ids it carries (``ShapeRun.ids``).
    materials : the scene's materials (``Material`` objects or a ``MaterialTable``);
        a primitive's ``material`` indexes them,
        −1 meaning the default material. ``Scene.materials`` is these, the default
        material, then the meshes' own materials (their parts'), each mesh's once, as a
        ``MaterialTable``;
        ``scene_material_count`` is the number given here.
    lights : the lights; an empty list means the two default directional lights.
    camera : the scene's camera, or None (a bare mesh).
    background, ambient : linear RGB.
    path : where the scene came from (for messages).
    lines : segments kept from the file, never hit.
    notices : things the user should be told once (unsupported features).
    default_material : what material −1 means (``DEFAULT_MATERIAL``, the scene
        format's; a mesh file on its own has ``BARE_MESH_MATERIAL``).
    """

    def __init__(self, primitives, materials=(), lights=None, camera: Camera | None = None,
                 background=(0.0, 0.0, 0.0), ambient=(0.0, 0.0, 0.0), path: str = "<scene>",
                 lines=(), notices=(), default_material: Material = DEFAULT_MATERIAL):
        self.path = path
        self.background = _rgb(background, "background")
        self.ambient = _rgb(ambient, "ambient")
        self.materials = MaterialTable(materials)
        self.materials.append(default_material)
        default_index = len(self.materials) - 1
        self.lights = list(lights) if lights else default_lights()
        self.lines = list(lines)
        self.notices = list(notices)

        # Primitives in id order: meshes one by one, analytic shapes in runs (consecutive
        # shape objects are gathered into one run of objects). A run may carry its own
        # ``ids`` (increasing): the reader's runs of one kind interleave with the runs of
        # other kinds read in the same block of commands.
        runs: list[A.ShapeRun] = []
        run_ids: list[np.ndarray] = []
        meshes, mesh_ids = [], []
        pending: list[Shape] = []
        count = 0

        def add_run(run, ids=None):
            nonlocal count
            if ids is None:
                ids = np.arange(count, count + len(run), dtype=np.int64)
            runs.append(run)
            run_ids.append(ids)
            if len(ids):
                count = max(count, int(ids[-1]) + 1)

        def flush():
            if pending:
                add_run(A.Objects(pending))
                pending.clear()

        for p in primitives:
            if isinstance(p, A.ShapeRun):
                flush()
                if len(p):
                    add_run(p, getattr(p, "ids", None))
            elif isinstance(p, Mesh):
                flush()
                meshes.append(p)
                mesh_ids.append(count)
                count += 1
            else:
                pending.append(p)
        flush()
        material = np.full(count, -1, np.int64)
        kind_of = np.full(count, -1, np.int64)
        seen = np.zeros(count, np.int64)
        kind_names: list[str] = []
        for r, ids in zip(runs, run_ids, strict=True):
            material[ids] = r.material
            seen[ids] += 1
            names = r.kinds()
            if isinstance(r, A.Objects):
                kind_of[ids] = [_index(kind_names, k) for k in names]
            else:
                kind_of[ids] = _index(kind_names, r.kind)
        for m, pid in zip(meshes, mesh_ids, strict=True):
            material[pid] = m.material
            seen[pid] += 1
            kind_of[pid] = _index(kind_names, m.kind)
        if np.any(seen != 1):
            raise ValueError(f"{path}: primitive ids must number the primitives from 0 without a gap or a repeat")
        bad = np.flatnonzero((material < -1) | (material >= default_index))
        if len(bad):
            raise A.ShapeError(f"{path}: material index {int(material[bad[0]])} does not exist", int(bad[0]))
        self.primitive_count = count
        self.prim_material = np.where(material >= 0, material, default_index).astype(np.int64)
        self.prim_kind = np.array(kind_names + [""], dtype=object)[kind_of].tolist()

        # Bounds of the finite primitives; [-1, 1]^3 with nothing finite.
        los, his = [], []
        for r in runs:
            lo, hi = r.bounds()
            los.append(lo)
            his.append(hi)
        for m in meshes:
            if m.bounded:
                lo, hi = m.bounds()
                los.append(lo[None])
                his.append(hi[None])
        if los:
            lo_all, hi_all = np.concatenate(los), np.concatenate(his)
            finite = np.isfinite(lo_all[:, 0])  # column by column: a reduction along rows of 3 is slow
            for x in (lo_all, hi_all):
                for k in range(3):
                    finite &= np.isfinite(x[:, k])
        else:
            finite = np.zeros(0, bool)
        if len(finite) and finite.all():
            lo, hi = np.min(lo_all, axis=0), np.max(hi_all, axis=0)
        elif finite.any():
            lo = np.min(lo_all[finite], axis=0)
            hi = np.max(hi_all[finite], axis=0)
        else:
            lo, hi = -np.ones(3), np.ones(3)
        self.bounds_lo, self.bounds_hi = lo, hi
        self.centre = 0.5 * (lo + hi)
        self.radius = float(0.5 * np.linalg.norm(hi - lo)) or 1.0
        shift = -self.centre
        self._shift = shift

        # The shapes in id order: row k of the table and of shape_boxes, shapes[k], is
        # shape ``row_local[k]`` of run ``row_run[k]``.
        self._runs = runs
        all_ids = np.concatenate(run_ids) if run_ids else np.zeros(0, np.int64)
        row_run = np.repeat(np.arange(len(runs)), [len(r) for r in runs])
        row_local = np.concatenate([np.arange(len(r)) for r in runs]) if runs else np.zeros(0, np.int64)
        self._order = None
        if len(all_ids) > 1 and np.any(all_ids[1:] < all_ids[:-1]):
            self._order = np.argsort(all_ids, kind="stable")
            all_ids, row_run, row_local = all_ids[self._order], row_run[self._order], row_local[self._order]
        self._row_run, self._row_local = row_run, row_local
        self.shape_ids = all_ids.astype(np.int32)
        self.bounded_shape_count = int(finite[:len(all_ids)].sum())
        for r, ids in zip(runs, run_ids, strict=True):  # a move may round a box's extent away
            try:
                if isinstance(r, A.Boxes):
                    r.check_moved(shift)
                elif isinstance(r, A.Objects):
                    r.moved(shift)
            except A.ShapeError as exc:
                raise A.ShapeError(f"{path}: {exc}", int(ids[exc.index])) from None
        self._shapes = ShapeList(self)
        self.meshes: list[Mesh] = [m.shifted(shift) for m in meshes]
        self.mesh_ids = np.asarray(mesh_ids, dtype=np.int32)
        self.triangle_count = int(sum(m.triangle_count for m in self.meshes))
        self._embree: EmbreeMeshes | None = None
        self._embree_lock = threading.Lock()
        self._accels: dict = {}  # acceleration structures over the shapes, built on first use
        self._walks: dict = {}  # their records for the compiled walks (kernels.walk), likewise
        self._table: ShapeTable | None = None  # the shapes as the kernels read them
        self._boxes = None

        # The meshes' own materials follow the scene's and the default one (a mesh read
        # once and used by several `mesh` lines shares its materials' rows).
        self.scene_material_count = default_index
        part_base, first_row = [], {}
        for mesh in self.meshes:
            app = mesh.appearance
            if app is not None and app.materials and id(app.materials) not in first_row:
                first_row[id(app.materials)] = len(self.materials)
                self.materials.extend(app.materials)
            part_base.append(first_row.get(id(app.materials), 0) if app is not None else 0)

        # Per-material tables for shading (index by prim_material[prim]).
        m = self.materials
        self.mat_ka, self.mat_kd, self.mat_ks = m.column("ka"), m.column("kd"), m.column("ks")
        self.mat_e, self.mat_n = m.column("e"), m.column("n")
        self._appearance_tables(part_base)
        self.camera = camera

    def _appearance_tables(self, part_base: list[int]) -> None:
        """The materials' appearance arrays (``raycaster.appearance.MATERIAL_ARRAYS``:
        ``mat_alpha``, ``mat_alpha_mode``, ``mat_cutoff``, ``mat_unlit``,
        ``mat_normal_scale``, ``mat_base_tex``, ``mat_emissive_tex``, ``mat_normal_tex``),
        the texture images decoded once, and ``appearance``, the meshes' tables in the
        global face order (``raycaster.appearance.SceneAppearance``); what cannot be
        read joins the notices."""
        from .appearance import material_arrays, scene_appearance

        # the arrays of the materials given as objects; the others' are a plain material's
        given = self.materials.given
        arrays, textures, notes = material_arrays([self.materials[k] for k in given])
        plain, _, _ = material_arrays([DEFAULT_MATERIAL])
        for name, a in arrays.items():
            column = np.repeat(plain[name], len(self.materials))
            column[given] = a
            setattr(self, name, column)
        for mesh in self.meshes:
            if mesh.appearance is not None:
                notes = list(mesh.appearance.notices) + notes
        for n in notes:
            if n not in self.notices:
                self.notices.append(n)
        self.appearance = scene_appearance(self.meshes, part_base, textures)

    # ------------------------------------------------------------ the shapes
    @property
    def shapes(self) -> ShapeList:
        """The analytic shapes in centred coordinates, in id order, as
        ``raycaster.shapes`` objects: a sequence that makes each object when it is first
        asked for (a render never needs them; the kernels read ``table``)."""
        return self._shapes

    def _locate(self, k: int) -> tuple[A.ShapeRun, int]:
        return self._runs[int(self._row_run[k])], int(self._row_local[k])

    @property
    def table(self) -> ShapeTable:
        """The analytic shapes as the kernels read them (``kernels.shapes.ShapeTable``,
        centred coordinates), built from the arrays on first use."""
        if self._table is None:
            with self._embree_lock:
                if self._table is None:
                    self._table = A.table(self._runs, self._shift, self.shape_ids,
                                          self.prim_material[self.shape_ids], self._order)
        return self._table

    def shape_boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi), each (S, 3) float64: the box of each analytic shape in centred
        coordinates (``Shape.bounds()`` of ``shapes[k]``; ±inf for an unbounded one)."""
        if self._boxes is None:
            parts = [r.bounds(self._shift) for r in self._runs]
            if parts:
                lo, hi = np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
                if self._order is not None:
                    lo, hi = lo[self._order], hi[self._order]
                self._boxes = (lo, hi)
            else:
                self._boxes = (np.empty((0, 3)), np.empty((0, 3)))
        return self._boxes

    # ---------------------------------------------------------------- queries
    @property
    def has_headlight(self) -> bool:
        return any(light.follows_camera for light in self.lights)

    @property
    def embree(self) -> EmbreeMeshes | None:
        """The Embree scene of all meshes, built on first use; None without meshes."""
        if not self.meshes:
            return None
        if self._embree is None:
            with self._embree_lock:
                if self._embree is None:
                    self._embree = EmbreeMeshes(self.meshes)
        return self._embree

    def accelerator(self, kind: str = "auto"):
        """The acceleration structure ``kind`` (raycaster.accel.CHOICES) over the analytic
        shapes, built once on first use from their boxes (``shape_boxes``); None where
        ``kind`` resolves to ``none``."""
        from . import accel

        kind = accel.resolve_kind(kind, self.bounded_shape_count)
        if kind == "none":
            return None
        if kind not in self._accels:
            boxes = self.shape_boxes() if hasattr(accel, "build_boxes") else None
            with self._embree_lock:
                if kind not in self._accels:
                    if boxes is not None:
                        self._accels[kind] = accel.build_boxes(*boxes, kind)
                    else:  # the structure of shape objects (before raycaster.accel took boxes)
                        self._accels[kind] = accel.build(list(self.shapes), kind, self.shape_ids)
        return self._accels[kind]

    def compiled_walk(self, kind: str = "auto") -> tuple[walk.Structure, ShapeTable]:
        """(structure, table) the compiled walks of ``kernels.walk`` trace the analytic
        shapes through: the record of ``accelerator(kind)`` (brute force where that is
        None) and the shapes' ``kernels.shapes.ShapeTable`` with its rows in the order
        the walk reads them (``walk.in_leaf_order``; a walk's rows map to primitive ids
        through this table's ``ids``), each built once on first use."""
        from .accel import resolve_kind

        kind = resolve_kind(kind, self.bounded_shape_count)
        found = self._walks.get(kind)
        if found is None:
            table = self.table
            structure = self.accelerator(kind)  # takes the lock itself
            with self._embree_lock:
                found = self._walks.get(kind)
                if found is None:
                    record = walk.brute_force(len(self.shapes)) if structure is None else structure.walk_record()
                    found = self._walks[kind] = walk.in_leaf_order(record, table)
        return found

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """World-space bounds of the finite primitives ([-1, 1]^3 with none)."""
        return self.bounds_lo.copy(), self.bounds_hi.copy()

    def default_camera(self, width: int, height: int, up=(0.0, 1.0, 0.0)) -> Camera:
        """A three-quarter view from the front and above of a model whose up is ``up``
        (``raycaster.camera.overview``: +y up, the front +z by default), half-angle
        0.5 rad, looking at the centre from the distance where the bounding sphere of
        the finite bounds fits both half-angles."""
        return overview(self.centre, self.radius, width, height, up)

    def cos426_default_camera(self) -> Camera:
        """The COS 426 default: eye 3·radius along +z from the centre, xfov 0.25."""
        return Camera(self.centre + np.array([0.0, 0.0, 3.0 * self.radius]), (0.0, 0.0, -1.0),
                      (0.0, 1.0, 0.0), 0.25)

    def camera_or_default(self, width: int, height: int) -> Camera:
        return self.camera if self.camera is not None else self.default_camera(width, height)

    def material_of(self, prim_id: int) -> Material:
        return self.materials[int(self.prim_material[prim_id])]

    def describe(self) -> str:
        kinds: dict[str, int] = {}
        for k in self.prim_kind:
            kinds[k] = kinds.get(k, 0) + 1
        lo, hi = self.bounds_lo, self.bounds_hi
        lines = [
            f"scene: {self.path}",
            f"primitives: {self.primitive_count}"
            + (" (" + ", ".join(f"{n} {k}" for k, n in kinds.items()) + ")" if kinds else ""),
            f"triangles: {self.triangle_count}",
            f"bounds: ({lo[0]:.6g}, {lo[1]:.6g}, {lo[2]:.6g}) .. ({hi[0]:.6g}, {hi[1]:.6g}, {hi[2]:.6g})",
            f"centre: ({self.centre[0]:.6g}, {self.centre[1]:.6g}, {self.centre[2]:.6g})  radius {self.radius:.6g}",
            f"materials: {self.scene_material_count}  lights: {len(self.lights)}"
            + ("  (headlight)" if self.has_headlight else ""),
        ]
        from .appearance import describe_parts

        lines += describe_parts(self)
        if self.lines:
            lines.append(f"lines: {len(self.lines)} (kept, not rendered)")
        lines.append("camera: " + (self.camera.describe() if self.camera is not None
                                   else "none (default_camera fits the bounds)"))
        for n in self.notices:
            lines.append(f"notice: {n}")
        return "\n".join(lines)
