"""Reading `.scn` scene files (the format of docs/scene-format.md) and mesh files into a Scene.

The reader tokenises the whole file (commands and numbers may span lines, ``#``
comments out the rest of a line), builds every primitive in world coordinates and
only then makes the Scene: a file with an error loads nothing.
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass

import numpy as np

from . import shapes as S
from .camera import Camera
from .meshes import Mesh, MeshError, load_mesh_file
from .scene import Light, Material, Scene, headlight

#: a C-style decimal number as strtod reads it (no inf, nan or Python's 1_000)
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")

MESH_SUFFIXES = (".obj", ".off", ".ply", ".stl", ".glb", ".gltf", ".dae", ".3mf", ".xaml", ".3dxml")


class SceneError(ValueError):
    """A scene that cannot be read; the message names the file, the line and the token."""


@dataclass
class _Token:
    text: str
    line: int


def _tokens(text: str) -> list[_Token]:
    out = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        for tok in line.split():
            if tok.startswith("#"):
                break
            out.append(_Token(tok, lineno))
    return out


def _c_number(text: str) -> float | None:
    """The value of a C-style number token, or None if it is not one."""
    return float(text) if _NUMBER.fullmatch(text) else None


class _Reader:
    """Reads one file's tokens; ``include`` makes a nested reader sharing the builder."""

    def __init__(self, builder: _Builder, path: str):
        self.b = builder
        self.path = path
        self.dir = os.path.dirname(os.path.abspath(path))
        try:
            with open(path, encoding="utf-8", errors="replace") as fh:
                text = fh.read()
        except OSError as exc:
            raise SceneError(f"{path}: cannot read scene file: {exc.strerror or exc}") from exc
        self.toks = _tokens(text)
        self.i = 0
        self.materials: list[int] = []  # this file's material numbers -> the scene's

    # -- token helpers
    def error(self, tok: _Token | None, what: str) -> SceneError:
        if tok is None:
            line = self.toks[-1].line if self.toks else 1
            return SceneError(f"{self.path}:{line}: {what} (end of file)")
        return SceneError(f"{self.path}:{tok.line}: {what}: '{tok.text}'")

    def next(self, cmd: _Token, what: str) -> _Token:
        if self.i >= len(self.toks):
            raise SceneError(f"{self.path}:{cmd.line}: '{cmd.text}' is missing {what} (end of file)")
        tok = self.toks[self.i]
        self.i += 1
        return tok

    def number(self, cmd: _Token, what: str = "a number") -> float:
        tok = self.next(cmd, what)
        v = _c_number(tok.text)
        if v is None:
            if hasattr(self, "cmd_" + tok.text):
                raise self.error(tok, f"'{cmd.text}' (line {cmd.line}) has too few numbers: it expects "
                                      f"{what}, and the next command begins")
            raise self.error(tok, f"'{cmd.text}' expects {what}, got a non-number")
        if not math.isfinite(v):
            raise self.error(tok, f"'{cmd.text}' expects a finite number")
        return v

    def numbers(self, cmd: _Token, n: int, what: str = "numbers") -> np.ndarray:
        return np.array([self.number(cmd, f"{n} {what}") for _ in range(n)])

    def integer(self, cmd: _Token, what: str) -> tuple[int, _Token]:
        tok = self.next(cmd, what)
        v = _c_number(tok.text)
        if v is None or not math.isfinite(v):
            raise self.error(tok, f"'{cmd.text}' expects {what}, got a non-number")
        if v != int(v):
            raise self.error(tok, f"'{cmd.text}' expects {what}, an integer")
        return int(v), tok

    def material(self, cmd: _Token) -> int:
        """A material index of this file, resolved to the scene's (−1: the group's)."""
        m, tok = self.integer(cmd, "a material index")
        if m == -1:
            return self.b.group_material()
        if m < -1 or m >= len(self.materials):
            raise self.error(tok, f"material index {m} does not exist (this file has defined "
                                  f"{len(self.materials)} material(s) so far)")
        return self.materials[m]

    def word(self, cmd: _Token, what: str) -> _Token:
        return self.next(cmd, what)

    # -- the commands
    def run(self) -> None:
        b = self.b
        while self.i < len(self.toks):
            cmd = self.toks[self.i]
            self.i += 1
            name = cmd.text
            handler = getattr(self, "cmd_" + name, None)
            if handler is None or name.startswith("_"):
                raise self.error(cmd, "unknown command")
            handler(cmd)
        if b.depth_in(self) > 0:
            raise self.error(b.open_begin(self), "'begin' without a matching 'end' before the end of the file")

    def cmd_camera(self, cmd):
        v = self.numbers(cmd, 12)
        try:
            cam = Camera(v[0:3], v[3:6], v[6:9], v[9])
        except ValueError as exc:
            raise SceneError(f"{self.path}:{cmd.line}: 'camera': {exc}") from None
        self.b.camera = cam
        self.b.near_far = (v[10], v[11])

    def cmd_background(self, cmd):
        self.b.background = self.numbers(cmd, 3)

    def cmd_ambient(self, cmd):
        self.b.ambient = self.numbers(cmd, 3)

    def cmd_material(self, cmd):
        v = self.numbers(cmd, 17)
        tex = self.word(cmd, "a texture name (or 0)")
        texture = None if tex.text == "0" else tex.text
        mat = Material(ka=v[0:3], kd=v[3:6], ks=v[6:9], kt=v[9:12], e=v[12:15], n=v[15], ir=v[16],
                       texture=None if texture is None else os.path.join(self.dir, texture))
        if np.any(mat.kt != 0) or mat.ir != 1.0:
            self.b.note("transmission (kt) and refraction (ir) are read but not rendered")
        if texture is not None:
            self.b.note("textures are read but not rendered")
            if not os.path.isfile(mat.texture):
                self.b.note(f"{self.path}:{cmd.line}: texture file {texture!r} not found")
        self.b.materials.append(mat)
        self.materials.append(len(self.b.materials) - 1)

    def _light(self, cmd, **kw):
        try:
            self.b.lights.append(Light(**kw))
        except ValueError as exc:
            raise SceneError(f"{self.path}:{cmd.line}: '{cmd.text}': {exc}") from None

    def cmd_dir_light(self, cmd):
        v = self.numbers(cmd, 6)
        self._light(cmd, kind="directional", color=v[0:3], direction=v[3:6])

    def cmd_point_light(self, cmd):
        v = self.numbers(cmd, 9)
        self._light(cmd, kind="point", color=v[0:3], position=v[3:6], attenuation=v[6:9])

    def cmd_spot_light(self, cmd):
        v = self.numbers(cmd, 14)
        self._light(cmd, kind="spot", color=v[0:3], position=v[3:6], direction=v[6:9],
                    attenuation=v[9:12], cutoff=v[12], dropoff=v[13])

    def cmd_area_light(self, cmd):
        v = self.numbers(cmd, 13)
        self._light(cmd, kind="area", color=v[0:3], position=v[3:6], direction=v[6:9], radius=v[9],
                    attenuation=v[10:13])

    def _add(self, cmd, make):
        try:
            self.b.add_shape(make())
        except ValueError as exc:
            raise SceneError(f"{self.path}:{cmd.line}: '{cmd.text}': {exc}") from None

    def cmd_sphere(self, cmd):
        m = self.material(cmd)
        v = self.numbers(cmd, 4)
        self._add(cmd, lambda: S.Sphere(v[0:3], v[3], m))

    def cmd_plane(self, cmd):
        m = self.material(cmd)
        v = self.numbers(cmd, 6)
        self._add(cmd, lambda: S.Plane(v[0:3], v[3:6], m))

    def cmd_box(self, cmd):
        m = self.material(cmd)
        v = self.numbers(cmd, 6)
        self._add(cmd, lambda: S.Box(v[0:3], v[3:6], m))

    def cmd_cylinder(self, cmd):
        m = self.material(cmd)
        v = self.numbers(cmd, 5)
        self._add(cmd, lambda: S.Cylinder(v[0:3], v[3], v[4], m))

    def cmd_cone(self, cmd):
        m = self.material(cmd)
        v = self.numbers(cmd, 5)
        self._add(cmd, lambda: S.Cone(v[0:3], v[3], v[4], m))

    def cmd_ellipsoid(self, cmd):
        m = self.material(cmd)
        v = self.numbers(cmd, 6)
        self._add(cmd, lambda: S.Ellipsoid(v[0:3], v[3:6], m))

    def _world_points(self, v: np.ndarray) -> np.ndarray:
        """(k, 3) points of the current group's object space in world coordinates."""
        M = self.b.matrix()
        return v.reshape(-1, 3) @ M[:3, :3].T + M[:3, 3]

    def cmd_tri(self, cmd):
        m = self.material(cmd)
        v = self.numbers(cmd, 9)
        # A triangle maps to a triangle under an affine map: transform its vertices.
        w = self._world_points(v)
        try:
            self.b.primitives.append(S.Triangle(w[0], w[1], w[2], m))
        except ValueError as exc:
            raise SceneError(f"{self.path}:{cmd.line}: 'tri': {exc}") from None

    def cmd_polygon(self, cmd):
        m = self.material(cmd)
        k, tok = self.integer(cmd, "a vertex count")
        if k < 3:
            raise self.error(tok, "'polygon' needs a vertex count of at least 3")
        v = self.numbers(cmd, 3 * k, f"coordinates ({k} vertices)")
        # Like a triangle, a planar polygon stays one under an affine map.
        w = self._world_points(v)
        try:
            self.b.primitives.append(S.Polygon(w, m))
        except ValueError as exc:
            raise SceneError(f"{self.path}:{cmd.line}: 'polygon': {exc}") from None

    def cmd_line(self, cmd):
        self.material(cmd)
        v = self.numbers(cmd, 6)
        self.b.lines.append(self._world_points(v))

    def cmd_mesh(self, cmd):
        m = self.material(cmd)
        tok = self.word(cmd, "a mesh file name")
        path = os.path.join(self.dir, tok.text)
        try:
            mesh = self.b.load_mesh(path)
        except MeshError as exc:
            raise self.error(tok, f"cannot load mesh ({exc})") from None
        mesh = Mesh(mesh.vertices, mesh.faces, mesh.file_normals, m, name=path, _clean=False)
        M = self.b.matrix()
        if not np.array_equal(M, np.eye(4)):
            mesh = mesh.transformed(M)
        self.b.primitives.append(mesh)

    def cmd_begin(self, cmd):
        m = self.material(cmd)
        v = self.numbers(cmd, 16, "matrix entries")
        if not np.array_equal(v[12:], [0.0, 0.0, 0.0, 1.0]):
            raise self.error(cmd, "the matrix's last row must be 0 0 0 1 (an affine transform), got "
                                  + " ".join(f"{x:g}" for x in v[12:]))
        self.b.push(self, cmd, v.reshape(4, 4), m)

    def cmd_end(self, cmd):
        if self.b.depth_in(self) == 0:
            raise self.error(cmd, "'end' without a matching 'begin'")
        self.b.pop()

    def cmd_include(self, cmd):
        tok = self.word(cmd, "a file name")
        path = os.path.abspath(os.path.join(self.dir, tok.text))
        if path in self.b.include_stack:
            raise self.error(tok, "include cycle")
        if not os.path.isfile(path):
            raise self.error(tok, "included file not found")
        self.b.include_stack.append(path)
        _Reader(self.b, path).run()
        self.b.include_stack.pop()


class _Builder:
    """State shared by a scene file and the files it includes."""

    def __init__(self, path: str):
        self.path = path
        self.primitives: list = []
        self.materials: list[Material] = []
        self.lights: list[Light] = []
        self.lines: list = []
        self.camera: Camera | None = None
        self.near_far = None
        self.background = np.zeros(3)
        self.ambient = np.zeros(3)
        self.notices: list[str] = []
        self.stack: list[tuple[object, _Token, np.ndarray, int]] = []  # (reader, 'begin', matrix, material)
        self.include_stack = [os.path.abspath(path)]
        self._mesh_cache: dict[str, Mesh] = {}

    def note(self, msg: str) -> None:
        if msg not in self.notices:
            self.notices.append(msg)

    def matrix(self) -> np.ndarray:
        return self.stack[-1][2] if self.stack else np.eye(4)

    def group_material(self) -> int:
        return self.stack[-1][3] if self.stack else -1

    def push(self, reader, tok: _Token, local: np.ndarray, material: int) -> None:
        self.stack.append((reader, tok, self.matrix() @ local, material))

    def pop(self) -> None:
        self.stack.pop()

    def depth_in(self, reader) -> int:
        return sum(1 for r, _, _, _ in self.stack if r is reader)

    def open_begin(self, reader) -> _Token:
        """The innermost 'begin' token of ``reader`` still open."""
        return [tok for r, tok, _, _ in self.stack if r is reader][-1]

    def add_shape(self, shape) -> None:
        self.primitives.append(S.transformed(shape, self.matrix()))

    def load_mesh(self, path: str) -> Mesh:
        key = os.path.abspath(path)
        if key not in self._mesh_cache:
            v, f, vn = load_mesh_file(path)
            self._mesh_cache[key] = Mesh(v, f, vn, -1, name=path)
        return self._mesh_cache[key]


def read_scn(path: str) -> Scene:
    """Read a `.scn` file into a Scene (docs/scene-format.md)."""
    b = _Builder(path)
    _Reader(b, path).run()
    scene = Scene(b.primitives, b.materials, b.lights, b.camera, b.background, b.ambient, path=path,
                  lines=b.lines, notices=b.notices)
    if scene.camera is None:
        scene.camera = scene.cos426_default_camera()
        r = scene.radius
        scene.near_far = (0.01 * r, 100.0 * r)
    else:
        scene.near_far = b.near_far
    return scene


def mesh_scene(path: str, mesh: Mesh | None = None) -> Scene:
    """A mesh file on its own: one mesh, the default material, a headlight, ambient 0.3."""
    if mesh is None:
        v, f, vn = load_mesh_file(path)
        mesh = Mesh(v, f, vn, -1, name=path)
    scene = Scene([mesh], [], [headlight()], None, (0, 0, 0), (0.3, 0.3, 0.3), path=path)
    scene.near_far = None
    return scene


def load_scene(path: str) -> Scene:
    """Load a `.scn` scene or a mesh file (any format trimesh reads) into a Scene.

    Raises SceneError (a ValueError) with a message naming the file."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise SceneError(f"{path}: no such file")
    if os.path.isdir(path):
        raise SceneError(f"{path}: is a folder, not a scene or mesh file")
    if path.lower().endswith(".scn"):
        return read_scn(path)
    try:
        return mesh_scene(path)
    except MeshError as exc:
        raise SceneError(str(exc)) from None
