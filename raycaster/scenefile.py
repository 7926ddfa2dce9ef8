"""Reading `.scn` scene files (the format of docs/scene-format.md) and mesh files into a Scene.

The reader tokenises the whole file (commands and numbers may span lines, ``#``
comments out the rest of a line), builds every primitive in world coordinates and
only then makes the Scene: a file with an error loads nothing.
"""
from __future__ import annotations

import math
import os
import re
import stat
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from . import shapes as S
from .camera import Camera
from .confine import PathRefused, confine, escaped, folders, shown
from .meshes import Mesh, MeshError, load_mesh_file
from .scene import Light, Material, Scene, headlight

#: a C-style decimal number as strtod reads it (no inf, nan or Python's 1_000)
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")

MESH_SUFFIXES = (".obj", ".off", ".ply", ".stl", ".glb", ".gltf", ".dae", ".3mf", ".xaml", ".3dxml")


class SceneError(ValueError):
    """A scene that cannot be read; the message names the file, the line and the token.

    The message is made safe to print: control characters are escaped, so that a scene
    cannot write to the terminal through an error."""

    def __init__(self, message: str):
        super().__init__(escaped(str(message)))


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


def _regular_file(path: str) -> None:
    """SceneError unless ``path`` (a scene or mesh file that was opened) is a regular
    file: a folder, FIFO or device is refused from its ``stat``, before it is opened."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise SceneError(f"{path}: no such file") from None
    except OSError as exc:
        raise SceneError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise SceneError(f"{path}: is a folder, not a scene or mesh file")
    if not stat.S_ISREG(st.st_mode):
        raise SceneError(f"{path}: not a regular file (a device, FIFO or socket), not a scene or mesh file")


def _read_text(path: str) -> str:
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            return fh.read()
    except OSError as exc:
        raise SceneError(f"{path}: cannot read scene file: {exc.strerror or exc}") from exc


class _Reader:
    """Reads one file's tokens; ``include`` makes a nested reader sharing the builder.

    ``path`` is the file as messages name it (for an included file, the includer's
    folder joined with the name as written); ``text`` is its content."""

    def __init__(self, builder: _Builder, path: str, text: str):
        self.b = builder
        self.path = path
        self.dir = os.path.dirname(os.path.abspath(path))
        self.toks = _tokens(text)
        self.i = 0
        self.materials: list[int] = []  # this file's material numbers -> the scene's

    # -- token helpers
    def at(self, line: int) -> str:
        """``file:line`` of this file."""
        return f"{self.path}:{line}"

    def error(self, tok: _Token | None, what: str) -> SceneError:
        if tok is None:
            line = self.toks[-1].line if self.toks else 1
            return SceneError(f"{self.at(line)}: {what} (end of file)")
        return SceneError(f"{self.at(tok.line)}: {what}: {shown(tok.text)}")

    def next(self, cmd: _Token, what: str) -> _Token:
        if self.i >= len(self.toks):
            raise SceneError(f"{self.at(cmd.line)}: '{cmd.text}' is missing {what} (end of file)")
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
            raise SceneError(f"{self.at(cmd.line)}: 'camera': {exc}") from None
        self.b.camera = cam
        self.b.near_far = (v[10], v[11])

    def cmd_background(self, cmd):
        self.b.background = self.numbers(cmd, 3)

    def cmd_ambient(self, cmd):
        self.b.ambient = self.numbers(cmd, 3)

    def cmd_material(self, cmd):
        v = self.numbers(cmd, 17)
        tex = self.word(cmd, "a texture name (or 0)")
        texture = None if tex.text == "0" else self.texture(tex)
        mat = Material(ka=v[0:3], kd=v[3:6], ks=v[6:9], kt=v[9:12], e=v[12:15], n=v[15], ir=v[16],
                       texture=texture)
        if np.any(mat.kt != 0) or mat.ir != 1.0:
            self.b.note("transmission (kt) and refraction (ir) are read but not rendered")
        self.b.materials.append(mat)
        self.materials.append(len(self.b.materials) - 1)

    def texture(self, tok: _Token) -> str | None:
        """A material's texture path (kept, never read). A texture that is missing or
        refused is a notice, not an error; a refused one is dropped (None)."""
        self.b.note("textures are read but not rendered")
        try:
            confine(tok.text, self.dir, self.b.root, self.b.allowed)
        except PathRefused as exc:
            if exc.reason == "missing":
                self.b.note(f"{self.at(tok.line)}: {exc.phrase('texture file')}")
                return os.path.normpath(os.path.join(self.dir, tok.text))
            self.b.note(f"{self.at(tok.line)}: {exc.phrase('texture file')}: not read")
            return None
        return os.path.normpath(os.path.join(self.dir, tok.text))

    def _light(self, cmd, **kw):
        try:
            self.b.lights.append(Light(**kw))
        except ValueError as exc:
            raise SceneError(f"{self.at(cmd.line)}: '{cmd.text}': {exc}") from None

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
            raise SceneError(f"{self.at(cmd.line)}: '{cmd.text}': {exc}") from None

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
            raise SceneError(f"{self.at(cmd.line)}: 'tri': {exc}") from None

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
            raise SceneError(f"{self.at(cmd.line)}: 'polygon': {exc}") from None

    def cmd_line(self, cmd):
        self.material(cmd)
        v = self.numbers(cmd, 6)
        self.b.lines.append(self._world_points(v))

    def cmd_mesh(self, cmd):
        m = self.material(cmd)
        tok = self.word(cmd, "a mesh file name")
        path = os.path.normpath(os.path.join(self.dir, tok.text))
        try:
            real = confine(tok.text, self.dir, self.b.root, self.b.allowed)
        except PathRefused as exc:
            if exc.reason == "missing":
                raise self.error(tok, "cannot load mesh: file not found") from None
            raise SceneError(f"{self.at(tok.line)}: {exc.phrase('mesh file')}") from None
        try:
            mesh = self.b.load_mesh(real, path)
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
        path = os.path.normpath(os.path.join(self.dir, tok.text))
        try:
            real = confine(tok.text, self.dir, self.b.root, self.b.allowed)
        except PathRefused as exc:
            if exc.reason == "missing":
                raise self.error(tok, "included file not found") from None
            raise SceneError(f"{self.at(tok.line)}: {exc.phrase('included file')}") from None
        if real in self.b.include_stack:
            raise self.error(tok, "include cycle")
        reader = _Reader(self.b, path, _read_text(real))
        if reader.toks and reader.toks[0].text not in COMMANDS:
            # Not a scene: say so without echoing a word of it.
            raise SceneError(f"{self.at(tok.line)}: included file {shown(tok.text)} is not a scene file "
                             "(it does not begin with a scene command)")
        self.b.include_stack.append(real)
        reader.run()
        self.b.include_stack.pop()


#: the format's commands (what a scene file's first token must be)
COMMANDS = frozenset(name[4:] for name in vars(_Reader) if name.startswith("cmd_"))


class _Builder:
    """State shared by a scene file and the files it includes."""

    def __init__(self, path: str, allow: Iterable[str] = ()):
        self.path = path
        #: names of files must resolve inside the opened scene's folder or an allowed one
        self.root = os.path.realpath(os.path.dirname(os.path.abspath(path)))
        self.allowed = tuple(allow)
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
        self.include_stack = [os.path.realpath(path)]  # real paths: a cycle through links is one too
        self._mesh_cache: dict[str, Mesh] = {}

    def note(self, msg: str) -> None:
        msg = escaped(msg)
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

    def load_mesh(self, real: str, name: str) -> Mesh:
        """The mesh at real path ``real`` (read once per scene); ``name`` is how it is shown."""
        if real not in self._mesh_cache:
            v, f, vn = load_mesh_file(real)
            self._mesh_cache[real] = Mesh(v, f, vn, -1, name=name)
        return self._mesh_cache[real]


def read_scn(path: str, allow: Iterable[str | os.PathLike] | str | os.PathLike | None = ()) -> Scene:
    """Read a `.scn` file into a Scene (docs/scene-format.md). The files it names must
    lie in its folder or below it, or in one of the ``allow`` folders."""
    path = os.fspath(path)
    b = _Builder(path, folders(allow))
    _regular_file(path)
    _Reader(b, path, _read_text(path)).run()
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


def load_scene(path: str | os.PathLike,
               allow: Iterable[str | os.PathLike] | str | os.PathLike | None = ()) -> Scene:
    """Load a `.scn` scene or a mesh file (any format trimesh reads) into a Scene.

    The files a scene names (includes, meshes, textures) must resolve, after symbolic
    links, to regular files inside the scene file's folder or its subfolders, or inside
    one of the ``allow`` folders (one folder or several: the API's ``--allow-path``).

    Raises SceneError (a ValueError) with a message naming the file; ValueError or
    TypeError for an ``allow`` that is not a list of existing folders."""
    path = os.fspath(path)
    allowed = folders(allow)
    _regular_file(path)
    if path.lower().endswith(".scn"):
        return read_scn(path, allowed)
    try:
        return mesh_scene(path)
    except MeshError as exc:
        raise SceneError(str(exc)) from None
