"""Reading `.scn` scene files (the format of docs/scene-format.md) and mesh files into a Scene.

The reader works on a whole file at once (``scenefile_tokens.Tokens``: the tokens'
values and codes from one compiled pass over the bytes, no object per token).
Consecutive commands of the primitive kinds of ``KINDS`` (``sphere``, ``box``,
``cylinder``, ``cone``, ``ellipsoid``, ``tri``, ``line``), ``material`` without a
texture and groups (``begin``/``end``), in any mix, are read as one block: kind by
kind, their numbers become arrays, the groups' matrices are composed level by level,
and each kind makes one run of arrays (``raycaster.shapearrays``) carrying its
primitive ids and each shape's group, never an object per primitive. A command on its
own goes through the same table and the same run. A block is read in bulk up to its
first command that breaks a rule, which the one-by-one reader then reports, so every
message is the same whichever way a command is read; the other commands (cameras,
lights, planes, polygons, meshes, includes, textured materials) are read one by one.
Nothing is built into a Scene until the whole file (and what it includes) has been
read: a file with an error loads nothing.

Hostile input meets a limit, each a constant of ``raycaster.limits`` named in its
message: the depth of nested ``begin`` groups and of includes, the number of files
included, the number of primitives, and the range of every number (squares and cubes
of coordinates must stay finite in float64 in the intersection tests).
"""
from __future__ import annotations

import math
import os
import stat
from collections.abc import Iterable

import numpy as np

from . import limits as L
from . import shapearrays as A
from . import shapes as S
from .camera import Camera
from .confine import PathRefused, confine, escaped, folders, shown
from .meshes import Mesh, MeshError, range_problem
from .meshfiles import load_mesh
from .scene import BARE_MESH_AMBIENT, BARE_MESH_MATERIAL, Light, Material, MaterialTable, Scene, headlight
from .scenefile_tokens import Tokens

MESH_SUFFIXES = (".obj", ".off", ".ply", ".stl", ".glb", ".gltf", ".dae", ".3mf", ".xaml", ".3dxml")


class SceneError(ValueError):
    """A scene that cannot be read; the message names the file, the line and the token.

    The message is made safe to print: control characters are escaped, so that a scene
    cannot write to the terminal through an error."""

    def __init__(self, message: str):
        super().__init__(escaped(str(message)))


def _plain(x: float) -> str:
    """A number for a message, as it would be written: 1e+300, 0.5, -2."""
    return f"{float(x):g}"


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


def _read_bytes(path: str) -> bytes:
    try:
        with open(path, "rb") as fh:
            return fh.read()
    except OSError as exc:
        raise SceneError(f"{path}: cannot read scene file: {exc.strerror or exc}") from exc


#: the commands a file may hold (what a scene file's first token must be)
NAMES = ("camera", "background", "ambient", "material", "dir_light", "point_light", "spot_light",
         "area_light", "sphere", "box", "cylinder", "cone", "ellipsoid", "tri", "polygon", "line", "plane",
         "mesh", "begin", "end", "include")
COMMANDS = frozenset(NAMES)
_CODE = {name: k for k, name in enumerate(NAMES)}
class _Kind:
    """A primitive command read as arrays, one command or a million alike: the numbers
    after its material index (``arity``), the rule they must meet beyond the range
    every number meets (``ok``: (k, arity) numbers -> (k,) bool, None for none), and
    the run they make (``make``: (k, arity) numbers, (k,) material rows, the groups'
    (G, 4, 4) matrices or None and the row of each command's (−1: none) -> a
    ``shapearrays`` run; None for a line, which is kept, not a primitive). A kind
    whose numbers are ``points`` (a triangle, a line) has them moved into world
    coordinates as they are read: an affine map keeps a triangle a triangle. The
    messages for a command that breaks a rule are its run's (``ShapeRun.check``), or
    the number's."""

    __slots__ = ("name", "arity", "ok", "make", "points")

    def __init__(self, name, arity, ok=None, make=None, points=False):
        self.name, self.arity, self.ok, self.make, self.points = name, arity, ok, make, points


def _positive(*cols):
    return lambda v: (v[:, cols] > 0).all(axis=1)


KINDS = {k.name: k for k in (
    _Kind("sphere", 4, _positive(3), lambda v, m, M, g: A.Spheres(v[:, 0:3], v[:, 3], m, M, g)),
    _Kind("box", 6, lambda v: (v[:, 0:3] != v[:, 3:6]).all(axis=1),
          lambda v, m, M, g: A.Boxes(v[:, 0:3], v[:, 3:6], m, M, g)),
    _Kind("cylinder", 5, _positive(3, 4), lambda v, m, M, g: A.Cylinders(v[:, 0:3], v[:, 3], v[:, 4], m, M, g)),
    _Kind("cone", 5, _positive(3, 4), lambda v, m, M, g: A.Cones(v[:, 0:3], v[:, 3], v[:, 4], m, M, g)),
    _Kind("ellipsoid", 6, _positive(3, 4, 5), lambda v, m, M, g: A.Ellipsoids(v[:, 0:3], v[:, 3:6], m, M, g)),
    _Kind("tri", 9, make=lambda v, m, M, g: A.Triangles(v.reshape(-1, 3, 3), m), points=True),
    _Kind("line", 6, points=True),
)}
#: a material without texture is read in blocks too: its 17 numbers and the texture
#: '0'; so are groups: a begin's material index and matrix, an end
MATERIAL_ARITY = 18
_MATERIAL, _BEGIN, _END = _CODE["material"], _CODE["begin"], _CODE["end"]
#: the tokens that follow a command read in blocks (−1: a command read on its own)
_ARITY = np.full(len(NAMES), -1, np.int64)
_ARITY[_MATERIAL] = MATERIAL_ARITY
_ARITY[_BEGIN] = 17
_ARITY[_END] = 0
_KIND: list[_Kind | None] = [None] * len(NAMES)
for _k in KINDS.values():
    _ARITY[_CODE[_k.name]] = 1 + _k.arity
    _KIND[_CODE[_k.name]] = _k


_EYE = np.eye(4)
_EYE.setflags(write=False)


def _in_range(v: np.ndarray) -> np.ndarray:
    """Whether each number is 0 or of a magnitude in [MIN_MAGNITUDE, MAX_COORDINATE]."""
    a = np.abs(v)
    return (v == 0) | ((a >= L.MIN_MAGNITUDE) & (a <= L.MAX_COORDINATE))


class _Group:
    """An open ``begin``: its world matrix, the inverse of its linear part, its material."""

    __slots__ = ("matrix", "inverse", "material")

    def __init__(self, matrix, inverse, material):
        self.matrix, self.inverse, self.material = matrix, inverse, material


class _Reader:
    """Reads one file's tokens; ``include`` makes a nested reader sharing the builder.

    ``path`` is the file as messages name it (for an included file, the includer's
    folder joined with the name as written)."""

    def __init__(self, builder: _Builder, path: str, toks: Tokens):
        self.b = builder
        self.path = path
        self.dir = os.path.dirname(os.path.abspath(path))
        self.t = toks
        self.i = 0
        self.materials: list[int] = []  # this file's material numbers -> the scene's
        self._map = np.zeros(16, np.int64)  # the same as an array (its first len(materials) entries)
        self.begins: list[int] = []  # tokens of this file's open 'begin's
        code = toks.code
        self.cmd_pos = toks.odd[code[toks.odd] >= 0]
        # where a block ends: after command c unless c and the next may both be read in
        # blocks and the next comes exactly c's numbers later
        if len(self.cmd_pos):
            ar = _ARITY[code[self.cmd_pos].astype(np.int64)]
            joins = (ar[:-1] >= 0) & (ar[1:] >= 0) & (np.diff(self.cmd_pos) == ar[:-1] + 1)
            self.block_ends = np.flatnonzero(~joins)
        else:
            self.block_ends = np.zeros(0, np.int64)

    # -- token helpers
    def at(self, i: int) -> str:
        """``file:line`` of token ``i`` of this file."""
        return f"{self.path}:{self.t.line(i)}"

    def error(self, i: int | None, what: str) -> SceneError:
        if i is None:
            line = self.t.line(len(self.t) - 1) if len(self.t) else 1
            return SceneError(f"{self.path}:{line}: {what} (end of file)")
        return SceneError(f"{self.at(i)}: {what}: {shown(self.t.text(i))}")

    def cmd(self, i: int) -> str:
        return self.t.text(i)

    def next(self, cmd: int, what: str) -> int:
        if self.i >= len(self.t):
            raise SceneError(f"{self.at(cmd)}: '{self.cmd(cmd)}' is missing {what} (end of file)")
        self.i += 1
        return self.i - 1

    def number(self, cmd: int, what: str = "a number") -> float:
        j = self.next(cmd, what)
        v = float(self.t.nums[j])
        if v != v:  # not a number
            if self.t.code[j] >= 0:
                raise self.error(j, f"'{self.cmd(cmd)}' (line {self.t.line(cmd)}) has too few numbers: it "
                                    f"expects {what}, and the next command begins")
            raise self.error(j, f"'{self.cmd(cmd)}' expects {what}, got a non-number")
        if not math.isfinite(v):
            raise self.error(j, f"'{self.cmd(cmd)}' expects a finite number")
        a = abs(v)
        if a != 0 and not (L.MIN_MAGNITUDE <= a <= L.MAX_COORDINATE):
            raise self.error(j, f"'{self.cmd(cmd)}': numbers must be 0 or of a magnitude between "
                                f"{_plain(L.MIN_MAGNITUDE)} and {_plain(L.MAX_COORDINATE)} "
                                "(raycaster.limits.MIN_MAGNITUDE, MAX_COORDINATE)")
        return v

    def numbers(self, cmd: int, n: int, what: str = "numbers") -> np.ndarray:
        v = self.t.nums[self.i:self.i + n]
        if len(v) == n and np.all(_in_range(v) & np.isfinite(v)):  # NaN is not in range
            self.i += n
            return v.copy()
        return np.array([self.number(cmd, f"{n} {what}") for _ in range(n)])

    def integer(self, cmd: int, what: str) -> tuple[int, int]:
        j = self.next(cmd, what)
        v = self.t.nums[j]
        if not np.isfinite(v):
            raise self.error(j, f"'{self.cmd(cmd)}' expects {what}, got a non-number")
        if v != int(v):
            raise self.error(j, f"'{self.cmd(cmd)}' expects {what}, an integer")
        return int(v), j

    def material(self, cmd: int) -> int:
        """A material index of this file, resolved to the scene's (−1: the group's)."""
        m, j = self.integer(cmd, "a material index")
        if m == -1:
            return self.b.group_material()
        if m < -1 or m >= len(self.materials):
            raise self.error(j, f"material index {m} does not exist (this file has defined "
                                f"{len(self.materials)} material(s) so far)")
        return self.materials[m]

    def word(self, cmd: int, what: str) -> int:
        return self.next(cmd, what)

    # -- the commands
    def run(self) -> None:
        code = self.t.code
        n = len(self.t)
        while self.i < n:
            i = self.i
            c = int(code[i])
            if c < 0:
                raise self.error(i, "unknown command")
            if _ARITY[c] >= 0 and self.block(i):
                continue
            self.i += 1
            kind = _KIND[c]
            if kind is not None:
                self.command(i, kind)
            else:
                getattr(self, "cmd_" + NAMES[c])(i)
        if self.begins:
            raise self.error(self.begins[-1], "'begin' without a matching 'end' before the end of the file")

    def block(self, i: int) -> bool:
        """Read the commands from token ``i`` on as one block (consecutive commands of
        ``KINDS``, materials without texture and groups, each followed by exactly its
        numbers), kind by kind as arrays, up to the first command that breaks a rule,
        which is left to the one-by-one reader; False if that is the first."""
        ci = int(np.searchsorted(self.cmd_pos, i))
        e = int(np.searchsorted(self.block_ends, ci))
        last = int(self.block_ends[e]) if e < len(self.block_ends) else len(self.cmd_pos) - 1
        if last == ci:  # a command on its own
            kind = _KIND[self.t.code[i]]
            return False if kind is None else self._single(i, kind)  # a material or group: one by one
        pos = self.cmd_pos[ci:last + 1]
        codes = self.t.code[pos].astype(np.int64)
        if pos[-1] + _ARITY[codes[-1]] >= len(self.t):  # the last command runs out of tokens
            pos, codes = pos[:-1], codes[:-1]
        if not len(pos):
            return False
        # every number in range: the block's odd tokens (``Tokens.odd``) are its command names alone
        stop = int(pos[-1] + _ARITY[codes[-1]]) + 1
        odd = self.t.odd
        a, b = np.searchsorted(odd, [pos[0], stop])
        cut = len(pos)
        if b - a != len(pos):
            seg = odd[a:b]  # the names and the tokens that are not numbers in range
            differ = seg[:len(pos)] != pos
            k = int(differ.argmax()) if differ.any() else len(pos)
            cut = int(np.searchsorted(pos, seg[k], side="right")) - 1
        # groups: an 'end' of a group opened before the block, or one too deep, is left to
        # the one-by-one reader; depth[r]: the block's groups open at row r (after it)
        grouped = bool((codes[:cut] == _BEGIN).any() or (codes[:cut] == _END).any())
        if grouped:
            depth = np.cumsum((codes == _BEGIN).astype(np.int64) - (codes == _END))
            over = (depth < 0) | ((codes == _BEGIN) & (depth + len(self.b.stack) > L.MAX_GROUP_DEPTH))
            k = int(over[:cut].argmax())
            if over[k]:
                cut = min(cut, k)
        if cut == 0:
            return False
        # the materials each command may name: this file's so far, and those of the block before it
        is_mat = codes == _MATERIAL
        known = len(self.materials) + np.cumsum(is_mat) - is_mat
        kinds = {}
        head = codes[:cut]
        for c in np.unique(head) if not (head == head[0]).all() else head[:1]:
            if c == _END:
                continue
            rows = np.flatnonzero(head == c)
            v = self._numbers_of(pos[rows], int(_ARITY[c]), rows[-1] - rows[0] == len(rows) - 1)
            if c == _MATERIAL:
                ok = (v[:, -1] == 0) & self.t.is_zero(pos[rows] + MATERIAL_ARITY)  # no texture: '0' itself
            else:
                m = v[:, 0]
                ok = (m == np.trunc(m)) & (m >= -1) & (m < known[rows])
                if c == _BEGIN:
                    ok &= (v[:, 13:16] == 0).all(axis=1) & (v[:, 16] == 1)  # an affine matrix
                elif _KIND[c].ok is not None:
                    ok &= _KIND[c].ok(v[:, 1:])
            bad = np.flatnonzero(~ok)
            if len(bad):
                cut = min(cut, int(rows[bad[0]]))
            kinds[int(c)] = (rows, v)
        groups = None
        if grouped and _BEGIN in kinds:
            rows, v = kinds.pop(_BEGIN)
            keep = rows < cut
            groups = self._group_matrices(rows[keep], v[keep], depth)
            bad = np.flatnonzero(groups[-1])
            if len(bad):
                cut = min(cut, int(rows[keep][bad[0]]))
        if cut == 0:
            return False
        pos, codes = pos[:cut], codes[:cut]
        is_prim = (codes != _MATERIAL) & (codes != _CODE["line"]) & (codes != _BEGIN) & (codes != _END)
        count = int(is_prim.sum())
        self.b.count_primitives(self, pos[is_prim], count)
        ids = self.b.count + np.cumsum(is_prim) - 1  # the id of each primitive command
        if _MATERIAL in kinds:
            rows, v = kinds.pop(_MATERIAL)
            self._materials_block(v[rows < cut])
        # the groups: each row's (0 the one open before the block, j + 1 the block's j-th begin)
        top = self.b.group()
        top_material = self.b.group_material()
        if groups is not None:
            rows_b, lv, parent, M, inv, gm, _ = groups
            keep = rows_b < cut
            rows_b, lv, parent, M, inv, gm = rows_b[keep], lv[keep], parent[keep], M[keep], inv[keep], gm[keep]
            material_b = np.empty(len(rows_b), np.int64)
            for level in range(int(lv.max()) + 1 if len(lv) else 0):  # a group's -1: its parent's
                sel = np.flatnonzero(lv == level)
                up = top_material if level == 0 else material_b[parent[sel]]
                material_b[sel] = np.where(gm[sel] == -1, up, self._map[np.maximum(gm[sel], 0)])
            row_group = self._enclosing(rows_b, lv, depth[:cut], cut)
            matrices = np.concatenate([(top.matrix if top is not None else _EYE)[None], M])
            inverses = np.concatenate([(top.inverse if top is not None else _EYE[:3, :3])[None], inv])
            materials = np.concatenate([[top_material], material_b])
            # the groups still open where the block ends go on the stack
            for j in self._open(rows_b, lv, depth, cut):
                self.b.stack.append(_Group(M[j], inv[j], int(material_b[j])))
                self.begins.append(int(pos[rows_b[j]]))
        else:
            row_group = None
            matrices = (top.matrix if top is not None else _EYE)[None]
            inverses = (top.inverse if top is not None else _EYE[:3, :3])[None]
            materials = np.array([top_material])
        # (a file that closes a group of its includer's is left to the one-by-one reader)
        for c, (rows, v) in kinds.items():
            keep = rows < cut
            if not keep.all():
                rows, v = rows[keep], v[keep]
            if not len(rows):
                continue
            g = np.zeros(len(rows), np.int64) if row_group is None else row_group[rows] + 1
            m = v[:, 0].astype(np.int64)
            material = np.where(m == -1, materials[g], self._map[np.maximum(m, 0)])
            self._emit(_KIND[c], pos[rows], v[:, 1:], ids[rows], material, matrices, g, inverses,
                       top is None and groups is None)
        self.b.count += count
        self.i = int(pos[-1]) + int(_ARITY[codes[-1]]) + 1
        return True

    def _group_matrices(self, rows: np.ndarray, v: np.ndarray, depth: np.ndarray) -> tuple:
        """The block's begins at rows ``rows`` with numbers ``v`` (k, 17): (rows, their
        level among the block's groups, the index of each one's parent among them (−1:
        the group open before the block), their world matrices (k, 4, 4), the inverses
        of their linear parts (k, 3, 3), their material indices, whether each breaks a
        rule of ``cmd_begin``), level by level as ``cmd_begin`` composes them."""
        k = len(rows)
        lv = depth[rows] - 1
        parent = np.full(k, -1, np.int64)
        local = np.ascontiguousarray(v[:, 1:17]).reshape(k, 4, 4)
        M = np.empty((k, 4, 4))
        inv = np.empty((k, 3, 3))
        bad = np.zeros(k, bool)
        top = self.b.group()
        top_m = top.matrix if top is not None else _EYE
        top_inv = top.inverse if top is not None else _EYE[:3, :3]
        limit = L.MAX_GROUP_SCALE
        for level in range(int(lv.max()) + 1 if k else 0):
            sel = np.flatnonzero(lv == level)
            if level:
                above = np.flatnonzero(lv == level - 1)
                parent[sel] = above[np.searchsorted(rows[above], rows[sel]) - 1]
                P, P_inv = M[parent[sel]], inv[parent[sel]]
            else:
                P, P_inv = np.broadcast_to(top_m, (len(sel), 4, 4)), np.broadcast_to(top_inv, (len(sel), 3, 3))
            Ms = np.matmul(P, local[sel])
            M[sel] = Ms
            # the matrix of the group around it (an identity group): checked already
            same = (Ms.reshape(-1, 16).view(np.uint64) == np.ascontiguousarray(P).reshape(-1, 16).view(np.uint64)
                    ).all(axis=1)
            A3 = Ms[:, :3, :3]
            with np.errstate(all="ignore"):
                try:
                    inv_s = np.linalg.inv(A3)
                except np.linalg.LinAlgError:  # one singular: the others one by one
                    inv_s = np.full((len(sel), 3, 3), np.nan)
                    for j in range(len(sel)):
                        try:
                            inv_s[j] = np.linalg.inv(A3[j])
                        except np.linalg.LinAlgError:
                            pass
                wrong = (~np.isfinite(inv_s).all(axis=(1, 2)) | (np.abs(A3).max(axis=(1, 2)) > limit)
                         | (np.abs(inv_s).max(axis=(1, 2)) > limit)
                         | (np.abs(Ms[:, :3, 3]).max(axis=1) > L.MAX_COORDINATE))
            inv_s[same] = P_inv[same]
            inv[sel] = inv_s
            bad[sel] = wrong & ~same
        return rows, lv, parent, M, inv, v[:, 0].astype(np.int64), bad

    @staticmethod
    def _enclosing(rows_b: np.ndarray, lv: np.ndarray, depth: np.ndarray, cut: int) -> np.ndarray:
        """For each of the block's first ``cut`` rows, the index among the begins
        ``rows_b`` of the innermost of the block's groups it lies in (−1: none), a begin
        and an end in the group around them."""
        out = np.full(cut, -1, np.int64)
        inside = depth[:cut].copy()
        inside[rows_b] -= 1  # a begin lies in its parent
        for level in range(int(lv.max()) + 1 if len(lv) else 0):
            sel = np.flatnonzero(inside == level + 1)
            at = np.flatnonzero(lv == level)
            out[sel] = at[np.searchsorted(rows_b[at], sel, side="right") - 1]
        return out

    @staticmethod
    def _open(rows_b: np.ndarray, lv: np.ndarray, depth: np.ndarray, cut: int) -> list[int]:
        """The indices among the begins ``rows_b`` of the block's groups still open after
        its first ``cut`` rows, outermost first."""
        d = int(depth[cut - 1])
        out = []
        for level in range(d):
            at = np.flatnonzero((lv == level) & (rows_b < cut))
            out.append(int(at[-1]))
        return out

    def _numbers_of(self, pos: np.ndarray, arity: int, contiguous: bool) -> np.ndarray:
        """(k, arity) the numbers after the commands at tokens ``pos`` (a view where the
        commands are ``contiguous``: one after another)."""
        nums = self.t.nums
        if contiguous:
            start = int(pos[0])
            return nums[start:start + len(pos) * (arity + 1)].reshape(-1, arity + 1)[:, 1:]
        return np.lib.stride_tricks.sliding_window_view(nums, arity)[pos + 1]

    def _single(self, i: int, kind: _Kind) -> bool:
        """``block`` for a block of one command of ``kind`` (a shape between commands
        read one by one, say): the same rules on its numbers and the same run, without
        the gathering of many; False where a rule is broken (``command`` says which)."""
        n = 1 + kind.arity
        if i + n >= len(self.t):
            return False
        v = self.t.nums[i + 1:i + 1 + n]
        if not _in_range(v).all():
            return False
        m = float(v[0])
        if m != int(m) or not -1 <= m < len(self.materials):
            return False
        if kind.ok is not None and not kind.ok(v[None, 1:])[0]:
            return False
        self.i = i + n + 1
        self._emit_one(i, kind, self.b.group_material() if m == -1 else self.materials[int(m)], v[1:])
        return True

    def _emit_one(self, cmd: int, kind: _Kind, material: int, v: np.ndarray) -> None:
        """The run of one command of ``kind`` at token ``cmd``: material row ``material``,
        numbers ``v``, in the current group."""
        is_prim = kind.make is not None
        if is_prim:
            self.b.count_primitives(self, np.array([cmd]), 1)
        top = self.b.group()
        matrices = (top.matrix if top is not None else _EYE)[None]
        inverses = (top.inverse if top is not None else _EYE[:3, :3])[None]
        self._emit(kind, np.array([cmd]), v[None], np.array([self.b.count]), np.array([material]), matrices,
                   np.zeros(1, np.int64), inverses, top is None)
        self.b.count += is_prim

    def command(self, cmd: int, kind: _Kind) -> None:
        """A command of ``KINDS`` read on its own, its tokens checked one by one (the
        block refused it: this says why), through the same run as a block's."""
        m = self.material(cmd)
        self._emit_one(cmd, kind, m, self.numbers(cmd, kind.arity))

    def _emit(self, kind: _Kind, pos: np.ndarray, v: np.ndarray, ids: np.ndarray, material: np.ndarray,
              matrices: np.ndarray, group: np.ndarray, inverses: np.ndarray, plain: bool) -> None:
        """The run of ``kind`` the commands at tokens ``pos`` make: their (k, arity)
        numbers, primitive ids ``ids``, material rows ``material``; each command in
        the object space of ``matrices[group]`` (inverses of the linear parts
        ``inverses``; none at all where ``plain``, a group's identity matrix is none);
        its rules checked, the first broken named by its command's line."""
        n = len(pos)
        used = ()
        if not plain:
            identity = (matrices == _EYE).all(axis=(1, 2))  # as shapes.transformed: the identity is no transform
            group = np.where(identity[group], -1, group)
            used = np.unique(group[group >= 0])
            if len(used) < len(matrices):  # the run keeps the matrices its commands use
                matrices, inverses = matrices[used], inverses[used]
                group = np.where(group >= 0, np.searchsorted(used, group), -1)
        if kind.points:
            w = v + 0.0  # as the identity map: -0 becomes +0
            moved = np.flatnonzero(group >= 0) if len(used) else ()
            if len(moved):
                p = v[moved].reshape(len(moved), -1, 3)
                linear_t = np.ascontiguousarray(matrices[:, :3, :3].transpose(0, 2, 1))
                if len(used) == 1:
                    q = p.reshape(-1, 3) @ linear_t[0]
                    q += matrices[0, :3, 3]
                else:
                    q = np.matmul(p, linear_t[group[moved]])
                    q += matrices[group[moved], None, :3, 3]
                w[moved] = q.reshape(len(moved), -1)
            if kind.make is None:
                self.b.lines.extend(w.reshape(n, -1, 3))
                return
            run = kind.make(w, material, None, None)
        elif len(used):
            run = kind.make(v, material, matrices, group)
            run._inv = inverses
        else:
            run = kind.make(v, material, None, None)
        try:
            run.check()
        except A.ShapeError as exc:
            raise SceneError(f"{self.at(int(pos[exc.index]))}: '{kind.name}': {exc}") from None
        run.ids = ids
        self.b.add(run, self, pos, ids)

    def _materials_block(self, v: np.ndarray) -> None:
        """The materials of a block: (n, 18) numbers, the texture 0 (none)."""
        if np.any(v[:, 9:12] != 0) or np.any(v[:, 16] != 1.0):
            self.b.note("transmission (kt) and refraction (ir) are read but not rendered")
        first = len(self.b.materials)
        self.b.materials.append_rows(v[:, :17])
        self._mapped(range(first, len(self.b.materials)))

    def _mapped(self, scene_indices) -> None:
        """Number the scene's materials ``scene_indices`` as this file's next ones."""
        new = np.asarray(scene_indices, np.int64).reshape(-1)
        n = len(self.materials)
        if n + len(new) > len(self._map):
            grown = np.zeros(2 * (n + len(new)), np.int64)
            grown[:n] = self._map[:n]
            self._map = grown
        self._map[n:n + len(new)] = new
        self.materials.extend(new.tolist())

    def cmd_camera(self, cmd):
        v = self.numbers(cmd, 12)
        try:
            cam = Camera(v[0:3], v[3:6], v[6:9], v[9])
        except ValueError as exc:
            raise SceneError(f"{self.at(cmd)}: 'camera': {exc}") from None
        self.b.camera = cam
        self.b.near_far = (v[10], v[11])

    def cmd_background(self, cmd):
        self.b.background = self.numbers(cmd, 3)

    def cmd_ambient(self, cmd):
        self.b.ambient = self.numbers(cmd, 3)

    def cmd_material(self, cmd):
        v = self.numbers(cmd, 17)
        tex = self.word(cmd, "a texture name (or 0)")
        texture, ref = (None, None) if self.t.raw(tex) == b"0" else self.texture(tex)
        mat = Material(ka=v[0:3], kd=v[3:6], ks=v[6:9], kt=v[9:12], e=v[12:15], n=v[15], ir=v[16],
                       texture=texture, base_tex=ref)
        if np.any(mat.kt != 0) or mat.ir != 1.0:
            self.b.note("transmission (kt) and refraction (ir) are read but not rendered")
        self.b.materials.append(mat)
        self._mapped([len(self.b.materials) - 1])

    def texture(self, tok: int):
        """A material's texture: (its path, resolved, or None where it is refused; its
        ``raycaster.textures.TextureRef``, repeat in both directions, or None where it
        cannot be read). An image that is missing, refused, not an image Pillow reads
        (``textures.IMAGE_SUFFIXES``) or past ``MAX_TEXTURE_PIXELS`` (checked from its
        header) is a notice, not an error."""
        from .textures import ImageSource, TextureError, TextureRef, probe

        name = self.t.name(tok)
        path = os.path.normpath(os.path.join(self.dir, name))
        try:
            real = confine(name, self.dir, self.b.root, self.b.allowed)
        except PathRefused as exc:
            if exc.reason == "missing":
                self.b.note(f"{self.at(tok)}: {exc.phrase('texture file')}")
                return path, None
            self.b.note(f"{self.at(tok)}: {exc.phrase('texture file')}: not read")
            return None, None
        source = ImageSource.file(real, shown(name))
        try:
            probe(source)
        except TextureError as exc:
            self.b.note(f"{self.at(tok)}: {exc}: not read")
            return path, None
        return path, TextureRef(source)

    def _light(self, cmd, **kw):
        try:
            self.b.lights.append(Light(**kw))
        except ValueError as exc:
            raise SceneError(f"{self.at(cmd)}: '{self.cmd(cmd)}': {exc}") from None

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
        self.b.count_primitives(self, np.array([cmd]), 1)
        try:
            shape = make()
            group = self.b.group()
            if group is not None and not isinstance(shape, S.Polygon):
                shape = S.transformed(shape, group.matrix)
        except ValueError as exc:
            raise SceneError(f"{self.at(cmd)}: '{self.cmd(cmd)}': {exc}") from None
        self.b.add(shape, self, np.array([cmd]))

    def cmd_plane(self, cmd):
        m = self.material(cmd)
        v = self.numbers(cmd, 6)
        self._add(cmd, lambda: S.Plane(v[0:3], v[3:6], m))

    def _world_points(self, v: np.ndarray) -> np.ndarray:
        """(k, 3) points of the current group's object space in world coordinates."""
        M = self.b.matrix()
        return v.reshape(-1, 3) @ M[:3, :3].T + M[:3, 3]

    def cmd_polygon(self, cmd):
        m = self.material(cmd)
        k, tok = self.integer(cmd, "a vertex count")
        if k < 3:
            raise self.error(tok, "'polygon' needs a vertex count of at least 3")
        if 3 * k > len(self.t) - self.i:
            raise self.error(tok, f"'polygon' of {k} vertices: the file has fewer numbers left than that")
        v = self.numbers(cmd, 3 * k, f"coordinates ({k} vertices)")
        # Like a triangle, a planar polygon stays one under an affine map.
        w = self._world_points(v)
        self._add(cmd, lambda: S.Polygon(w, m))

    def cmd_mesh(self, cmd):
        m = self.material(cmd)
        tok = self.word(cmd, "a mesh file name")
        name = self.t.name(tok)
        path = os.path.normpath(os.path.join(self.dir, name))
        try:
            real = confine(name, self.dir, self.b.root, self.b.allowed)
        except PathRefused as exc:
            if exc.reason == "missing":
                raise self.error(tok, "cannot load mesh: file not found") from None
            raise SceneError(f"{self.at(tok)}: {exc.phrase('mesh file')}") from None
        self.b.count_primitives(self, np.array([cmd]), 1)
        try:
            mesh = self.b.load_mesh(real, path)
        except MeshError as exc:
            raise self.error(tok, f"cannot load mesh ({exc})") from None
        mesh = Mesh(mesh.vertices, mesh.faces, mesh.file_normals, m, name=path, _clean=False,
                    appearance=mesh.appearance)
        M = self.b.matrix()
        if not np.array_equal(M, np.eye(4)):
            mesh = mesh.transformed(M)
        problem = range_problem(mesh)
        if problem is not None:
            raise self.error(tok, f"cannot use mesh {name!r}: {problem}")
        self.b.add(mesh, self, np.array([cmd]))

    def cmd_begin(self, cmd):
        m = self.material(cmd)
        v = self.numbers(cmd, 16, "matrix entries")
        if not np.array_equal(v[12:], [0.0, 0.0, 0.0, 1.0]):
            raise self.error(cmd, "the matrix's last row must be 0 0 0 1 (an affine transform), got "
                                  + " ".join(_plain(x) for x in v[12:]))
        if len(self.b.stack) >= L.MAX_GROUP_DEPTH:
            raise SceneError(f"{self.at(cmd)}: 'begin': groups nest more than {L.MAX_GROUP_DEPTH:,} deep "
                             "(raycaster.limits.MAX_GROUP_DEPTH)")
        parent = self.b.group()
        M = self.b.matrix() @ v.reshape(4, 4)
        if M.tobytes() == (_EYE if parent is None else parent.matrix).tobytes():
            # the matrix of the group around it (an identity group): checked already
            self.b.stack.append(_Group(M, _EYE[:3, :3] if parent is None else parent.inverse, m))
            self.begins.append(cmd)
            return
        A3 = M[:3, :3]
        with np.errstate(all="ignore"):
            try:
                inv = np.linalg.inv(A3)
                singular = False
            except np.linalg.LinAlgError:
                singular, inv = True, None

        def refused(what: str) -> SceneError:
            return SceneError(f"{self.at(cmd)}: 'begin': {what}")

        if singular or not np.all(np.isfinite(inv)):
            raise refused("the group's matrix is singular (it flattens what the group holds)")
        limit = L.MAX_GROUP_SCALE
        if np.abs(A3).max() > limit or np.abs(inv).max() > limit:
            raise refused(f"the group's matrix (with those of the groups around it) scales by more than "
                          f"{_plain(limit)} or less than {_plain(1 / limit)} (raycaster.limits.MAX_GROUP_SCALE)")
        if np.abs(M[:3, 3]).max() > L.MAX_COORDINATE:
            raise refused(f"the group moves its contents further than {_plain(L.MAX_COORDINATE)} "
                          "(raycaster.limits.MAX_COORDINATE)")
        self.b.stack.append(_Group(M, inv, m))
        self.begins.append(cmd)

    def cmd_end(self, cmd):
        if not self.begins:
            raise self.error(cmd, "'end' without a matching 'begin'")
        self.begins.pop()
        self.b.stack.pop()

    def cmd_include(self, cmd):
        tok = self.word(cmd, "a file name")
        name = self.t.name(tok)
        path = os.path.normpath(os.path.join(self.dir, name))
        try:
            real = confine(name, self.dir, self.b.root, self.b.allowed)
        except PathRefused as exc:
            if exc.reason == "missing":
                raise self.error(tok, "included file not found") from None
            raise SceneError(f"{self.at(tok)}: {exc.phrase('included file')}") from None
        if real in self.b.include_stack:
            raise self.error(tok, "include cycle")
        if len(self.b.include_stack) > L.MAX_INCLUDE_DEPTH:
            raise SceneError(f"{self.at(tok)}: includes nest more than {L.MAX_INCLUDE_DEPTH} deep "
                             "(raycaster.limits.MAX_INCLUDE_DEPTH)")
        self.b.included += 1
        if self.b.included > L.MAX_INCLUDED_FILES:
            raise SceneError(f"{self.at(tok)}: more than {L.MAX_INCLUDED_FILES:,} includes in one scene "
                             "(raycaster.limits.MAX_INCLUDED_FILES; it may be raised from Python for a "
                             "scene you trust)")
        toks = self.b.tokens(real)
        if len(toks) and toks.code[0] < 0:
            # Not a scene: say so without echoing a word of it.
            raise SceneError(f"{self.at(tok)}: included file {shown(name)} is not a scene file "
                             "(it does not begin with a scene command)")
        self.b.include_stack.append(real)
        _Reader(self.b, path, toks).run()
        self.b.include_stack.pop()


class _Builder:
    """State shared by a scene file and the files it includes."""

    def __init__(self, path: str, allow: Iterable[str] = ()):
        self.path = path
        #: names of files must resolve inside the opened scene's folder or an allowed one
        self.root = os.path.realpath(os.path.dirname(os.path.abspath(path)))
        self.allowed = tuple(allow)
        self.primitives: list = []
        self.sources: list[tuple[int, _Reader, np.ndarray]] = []  # (first id, reader, command tokens)
        self.count = 0
        self.materials = MaterialTable()
        self.lights: list[Light] = []
        self.lines: list = []
        self.camera: Camera | None = None
        self.near_far = None
        self.background = np.zeros(3)
        self.ambient = np.zeros(3)
        self.notices: list[str] = []
        self.stack: list[_Group] = []
        self.include_stack = [os.path.realpath(path)]  # real paths: a cycle through links is one too
        self.included = 0
        self._mesh_cache: dict[str, Mesh] = {}
        self._tokens: dict[str, Tokens] = {}

    def tokens(self, real: str) -> Tokens:
        """The tokens of the file at real path ``real`` (read once per scene)."""
        if real not in self._tokens:
            self._tokens[real] = Tokens(_read_bytes(real), NAMES)
        return self._tokens[real]

    def note(self, msg: str) -> None:
        msg = escaped(msg)
        if msg not in self.notices:
            self.notices.append(msg)

    def group(self) -> _Group | None:
        return self.stack[-1] if self.stack else None

    def matrix(self) -> np.ndarray:
        return self.stack[-1].matrix if self.stack else np.eye(4)

    def group_material(self) -> int:
        return self.stack[-1].material if self.stack else -1

    def count_primitives(self, reader: _Reader, pos: np.ndarray, n: int) -> None:
        """SceneError naming the command that takes the scene past MAX_PRIMITIVES."""
        if self.count + n > L.MAX_PRIMITIVES:
            over = int(pos[L.MAX_PRIMITIVES - self.count])
            raise SceneError(f"{reader.at(over)}: more than {L.MAX_PRIMITIVES:,} primitives "
                             "(raycaster.limits.MAX_PRIMITIVES; it may be raised from Python for a scene "
                             "you trust and have the memory for)")

    def add(self, prim, reader: _Reader, pos: np.ndarray, ids: np.ndarray | None = None) -> None:
        """Add a primitive (or a run of them, read from command tokens ``pos``); a run
        with ``ids`` has its ids given, and the block that read it counts them."""
        if ids is None:
            ids = np.arange(self.count, self.count + len(pos))
            self.count += len(pos)
        self.sources.append((ids, reader, pos))
        self.primitives.append(prim)

    def where(self, prim_id: int) -> str:
        """``file:line`` of primitive ``prim_id``."""
        for ids, reader, pos in self.sources:
            k = np.flatnonzero(ids == prim_id)
            if len(k):
                return reader.at(int(pos[k[0]]))
        return self.path

    def load_mesh(self, real: str, name: str) -> Mesh:
        """The mesh at real path ``real`` (read once per scene); ``name`` is how it is shown."""
        if real not in self._mesh_cache:
            self._mesh_cache[real] = load_mesh(real, root=self.root, allowed=self.allowed, name=name)
        return self._mesh_cache[real]


def read_scn(path: str, allow: Iterable[str | os.PathLike] | str | os.PathLike | None = ()) -> Scene:
    """Read a `.scn` file into a Scene (docs/scene-format.md). The files it names must
    lie in its folder or below it, or in one of the ``allow`` folders."""
    path = os.fspath(path)
    b = _Builder(path, folders(allow))
    _regular_file(path)
    _Reader(b, path, b.tokens(os.path.realpath(path))).run()
    for toks in b._tokens.values():  # what the scene needs of them is read
        toks.drop_numbers()
    b.primitives = A.merged(b.primitives)
    try:
        scene = Scene(b.primitives, b.materials, b.lights, b.camera, b.background, b.ambient, path=path,
                      lines=b.lines, notices=b.notices)
    except A.ShapeError as exc:
        message = str(exc).removeprefix(f"{path}: ")
        raise SceneError(f"{b.where(exc.index)}: {message}") from None
    if scene.camera is None:
        scene.camera = scene.cos426_default_camera()
        r = scene.radius
        scene.near_far = (0.01 * r, 100.0 * r)
    else:
        scene.near_far = b.near_far
    return scene


def mesh_scene(path: str, mesh: Mesh | None = None) -> Scene:
    """A mesh file on its own: one mesh, ``BARE_MESH_MATERIAL``, a headlight, ambient
    ``BARE_MESH_AMBIENT``."""
    if mesh is None:
        mesh = load_mesh(path)
    problem = range_problem(mesh)
    if problem is not None:
        raise MeshError(f"{path}: cannot use this mesh: {problem}")
    scene = Scene([mesh], [], [headlight()], None, (0, 0, 0), BARE_MESH_AMBIENT, path=path,
                  default_material=BARE_MESH_MATERIAL)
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
