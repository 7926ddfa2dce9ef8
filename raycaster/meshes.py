"""Triangle meshes: loading through trimesh, clean-up, shading normals and the Embree scene.

Embree works in float32. Its BVH is built on vertices shifted by the scene centre
(shifted in float64, then cast), and it is given the float32 cast of rays made
relative to the same centre, so a mesh far from the origin keeps its digits.
"""
from __future__ import annotations

import io
import os
import re
import threading
import warnings

import numpy as np


class MeshError(ValueError):
    """A mesh that cannot be used (unreadable, empty, past a limit of raycaster.limits)."""


# ----------------------------------------------------------------- unpacking archives
# trimesh unpacks every archive it reads (.zip, .3mf, .3dxml, .zae, .tar.gz, .bz2, and the
# archives inside them) whole, through trimesh.util.decompress. load_mesh_file puts
# _bounded_decompress in its place: the same result, within the budget of raycaster.limits.

_state = threading.local()


class _Budget:
    """What the archives met while one mesh file is read may still unpack to; the first
    refusal is kept (trimesh swallows the errors of an archive's members)."""

    def __init__(self):
        from .limits import MAX_MESH_UNPACKED_BYTES

        self.left = MAX_MESH_UNPACKED_BYTES
        self.problem: str | None = None
        self.archives = 0  # unpacked so far: the first is the file itself, the next ones inside it

    def refuse(self, message: str):
        if self.problem is None:
            self.problem = message
        raise MeshError(message)


def _budget() -> _Budget:
    b = getattr(_state, "budget", None)
    return b if b is not None else _Budget()  # outside load_mesh_file: a budget per call


def _mb(n: int) -> str:
    return f"{n / 2 ** 30:.1f} GiB" if n >= 2 ** 30 else f"{n / 2 ** 20:.1f} MiB" if n >= 2 ** 20 else f"{n:,} bytes"


class _Archive:
    """The budget of one archive of ``packed`` bytes: the smaller of what is left in all
    and ``MAX_UNPACK_RATIO`` times its size (at least ``UNPACK_RATIO_FLOOR``)."""

    def __init__(self, budget: _Budget, packed: int):
        from .limits import MAX_UNPACK_RATIO, UNPACK_RATIO_FLOOR

        self.budget, self.packed, self.taken = budget, packed, 0
        self.by_ratio = max(UNPACK_RATIO_FLOOR, MAX_UNPACK_RATIO * packed)
        self.who = "the archive" if budget.archives <= 1 else "an archive inside it"

    def _problem(self, total: int, what: str) -> str | None:
        from .limits import MAX_MESH_UNPACKED_BYTES, MAX_UNPACK_RATIO, memory_available

        if total > self.budget.left:
            return (f"{self.who} {what} more than the {_mb(MAX_MESH_UNPACKED_BYTES)} that the archives of a "
                    f"mesh file may unpack to (raycaster.limits.MAX_MESH_UNPACKED_BYTES)")
        if total > self.by_ratio:
            return (f"{self.who} ({_mb(self.packed)}) {what} more than {MAX_UNPACK_RATIO} times its size "
                    f"(raycaster.limits.MAX_UNPACK_RATIO; a compression bomb?)")
        have = memory_available()
        if have is not None and total > have[0]:
            return f"{self.who} {what} more than {have[1]}"
        return None

    def declare(self, total: int) -> None:
        """Refuse, before unpacking, an archive whose members declare ``total`` bytes."""
        problem = self._problem(total, f"declares {_mb(total)} unpacked,")
        if problem:
            self.budget.refuse(problem)

    def expect(self, n: int) -> None:
        """Refuse, before unpacking it, a member that declares ``n`` more bytes."""
        problem = self._problem(self.taken + n, f"unpacks to {_mb(self.taken + n)} and more,")
        if problem:
            self.budget.refuse(problem)

    def take(self, n: int) -> None:
        """Count ``n`` more unpacked bytes; refuse past the budget (headers can lie)."""
        self.taken += n
        problem = self._problem(self.taken, f"unpacks to {_mb(self.taken)} and more,")
        if problem:
            self.budget.refuse(problem)

    def close(self) -> None:
        self.budget.left -= self.taken


def _size_of(stream) -> int:
    here = stream.tell()
    end = stream.seek(0, io.SEEK_END)
    stream.seek(here)
    return end - here


_CHUNK = 1 << 20


def _copy(src, archive: _Archive | None) -> io.BytesIO:
    out = io.BytesIO()
    while chunk := src.read(_CHUNK):
        if archive is not None:
            archive.take(len(chunk))
        out.write(chunk)
    out.seek(0)
    return out


class _Counted(io.RawIOBase):
    """A stream that counts what is read from it against an archive's budget."""

    def __init__(self, stream, archive: _Archive):
        self.stream, self.archive = stream, archive

    def readable(self) -> bool:
        return True

    def readinto(self, buffer) -> int:
        data = self.stream.read(len(buffer))
        self.archive.take(len(data))
        buffer[:len(data)] = data
        return len(data)


def _bounded_decompress(file_obj, file_type: str) -> dict:
    """``trimesh.util.decompress`` within the budget: every member of an archive as a
    stream, ``{name: BytesIO}``; MeshError for an archive past the budget, before a
    byte is unpacked where the archive declares its sizes (zip, tar members)."""
    import bz2
    import gzip
    import lzma
    import tarfile
    import zipfile

    file_type = str(file_type).lower()
    if isinstance(file_obj, (bytes, bytearray)):
        file_obj = io.BytesIO(file_obj)
    budget = _budget()
    budget.archives += 1
    archive = _Archive(budget, _size_of(file_obj))
    try:
        if file_type.endswith("zip"):
            zf = zipfile.ZipFile(file_obj)
            infos = zf.infolist()
            archive.declare(sum(i.file_size for i in infos))
            result = {}
            for info in infos:
                with zf.open(info) as src:
                    result[info.filename] = _copy(src, archive)
            return result
        head = file_obj.read(6)
        file_obj.seek(-len(head), io.SEEK_CUR)
        if head.startswith(b"\x1f\x8b"):
            stream = gzip.GzipFile(fileobj=file_obj)
        elif head.startswith(b"BZh"):
            stream = bz2.BZ2File(file_obj)
        elif head.startswith(b"\xfd7zXZ"):
            stream = lzma.LZMAFile(file_obj)
        else:
            stream = file_obj
        if "tar" in file_type[-6:]:
            result = {}
            with tarfile.open(fileobj=io.BufferedReader(_Counted(stream, archive), _CHUNK), mode="r|") as tar:
                for info in tar:
                    if not info.isfile():
                        continue
                    archive.expect(info.size)
                    src = tar.extractfile(info)
                    if src is not None:
                        result[info.name] = _copy(src, None)  # counted as the tar stream is read
            return result
        if file_type.endswith("bz2"):
            name = getattr(file_obj, "name", "archive1234")[:-4]
            return {name: _copy(stream, archive)}
        raise ValueError(f"unsupported archive type {file_type!r}")
    finally:
        archive.close()


def _install_bounded_decompress(trimesh) -> None:
    if trimesh.util.decompress is not _bounded_decompress:
        trimesh.util.decompress = _bounded_decompress


def _check_zip(path: str) -> None:
    """A file that is a zip archive whatever its name (pycollada opens a zipped .dae
    itself): its declared sizes against the budget, before anything is unpacked. zipfile
    never reads a member past its declared size."""
    import zipfile

    if not zipfile.is_zipfile(path):
        return
    try:
        with open(path, "rb") as fh:
            declared = sum(i.file_size for i in zipfile.ZipFile(fh).infolist())
    except (zipfile.BadZipFile, OSError, EOFError, ValueError):
        return  # not read as a zip by trimesh either: its reader says what is wrong
    _Archive(_budget(), os.path.getsize(path)).declare(declared)


# ------------------------------------------------------------ files a mesh names
def _resolver_class():
    """``ConfinedResolver``: trimesh's resolver of the files a mesh file names (an
    .obj's .mtl and textures, a .gltf's buffers and images, a .dae's images), which
    reads only what :func:`raycaster.confine.confine` lets through: regular files inside
    the root (the opened scene's folder) or an allowed folder."""
    global _ConfinedResolver
    if _ConfinedResolver is not None:
        return _ConfinedResolver
    from trimesh.resolvers import FilePathResolver

    from .confine import PathRefused, confine, shown
    from .limits import MAX_MESH_FILE_BYTES

    class ConfinedResolver(FilePathResolver):
        def __init__(self, source: str, root: str, allowed=(), refused: list | None = None):
            super().__init__(source)
            self.root, self.allowed = root, tuple(allowed)
            #: PathRefused or MeshError for each name refused, in order
            self.refused = [] if refused is None else refused

        def namespaced(self, namespace: str):
            return type(self)(os.path.join(self.parent, namespace), self.root, self.allowed, self.refused)

        def keys(self):  # what an archive resolver lists; a folder is not listed
            return iter(())

        def get(self, name):
            name = os.fsdecode(name).strip()
            tried = []
            base = name.replace("\\", "/").rsplit("/", 1)[-1]  # trimesh also tries the bare name
            for candidate in dict.fromkeys((name, base)):
                if not candidate:
                    continue
                try:
                    real = confine(candidate, self.parent, self.root, self.allowed)
                except PathRefused as exc:
                    tried.append(exc)
                    continue
                size = os.path.getsize(real)
                if size > MAX_MESH_FILE_BYTES:
                    exc = MeshError(f"referenced file {shown(name)} is {_mb(size)}, more than the limit of "
                                    f"{_mb(MAX_MESH_FILE_BYTES)} (raycaster.limits.MAX_MESH_FILE_BYTES)")
                    self.refused.append(exc)
                    raise exc
                with open(real, "rb") as fh:
                    return fh.read()
            # the name as written decides the message (a bare-name fallback that is missing does not)
            exc = tried[0] if tried else PathRefused("missing", name)
            self.refused.append(exc)
            raise exc

        def write(self, name, data):
            raise PermissionError(f"a mesh being read may not write {name!r}")

    _ConfinedResolver = ConfinedResolver
    return ConfinedResolver


_ConfinedResolver = None


# ------------------------------------------------------------ why a file is wrong
#: what a mesh file's suffix is called in messages
FORMATS = {"obj": "OBJ", "off": "OFF", "ply": "PLY", "stl": "STL", "glb": "GLB", "gltf": "glTF", "dae": "COLLADA",
           "3mf": "3MF", "3dxml": "3DXML", "xaml": "XAML", "zip": "zip", "zae": "zipped COLLADA"}
_ZIPPED = ("3mf", "3dxml", "zip", "zae")
_HEAD = 1 << 16


def _suffix(path: str) -> str:
    name = os.path.basename(path).lower()
    for two in ("tar.gz", "tar.bz2"):
        if name.endswith("." + two):
            return two
    return os.path.splitext(name)[1][1:]


def _one_line(text: str, limit: int = 200) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit - 1] + "…"


def _off_problem(data: bytes) -> str | None:
    text = data.decode("utf-8", "replace")
    lines = [ln.split("#", 1)[0].split() for ln in text.splitlines()]
    lines = [ln for ln in lines if ln]
    if not lines or not re.fullmatch(r"(ST)?C?N?4?n?OFF", lines[0][0]):
        return "it does not begin with 'OFF'"
    rest = lines[0][1:] or (lines[1] if len(lines) > 1 else [])
    body = lines[1:] if lines[0][1:] else lines[2:]
    try:
        nv, nf = int(rest[0]), int(rest[1])
    except (IndexError, ValueError):
        return "the counts after 'OFF' (vertices, faces, edges) are missing or not whole numbers"
    if nv < 0 or nf < 0:
        return f"the counts after 'OFF' are negative ({nv} vertices, {nf} faces)"
    if len(body) < nv + nf:
        return (f"its header says {nv:,} vertices and {nf:,} faces, and the file ends after {len(body):,} of those "
                f"{nv + nf:,} lines (truncated?)")
    for k, ln in enumerate(body[:nv]):
        try:
            [float(x) for x in ln[:3]]
        except ValueError:
            return f"vertex {k} is not three numbers: {_one_line(' '.join(ln), 60)!r}"
        if len(ln) < 3:
            return f"vertex {k} is not three numbers: {_one_line(' '.join(ln), 60)!r}"
    for k, ln in enumerate(body[nv:nv + nf]):
        try:
            n = int(ln[0])
            idx = [int(x) for x in ln[1:n + 1]]
        except ValueError:
            return f"face {k} is not a count followed by vertex numbers: {_one_line(' '.join(ln), 60)!r}"
        if n < 3 or len(idx) < n:
            return f"face {k} does not list the {n} vertices it announces"
        if min(idx) < 0 or max(idx) >= nv:
            return f"face {k} names a vertex that does not exist (there are {nv:,})"
    return None


def _diagnosis(path: str, exc: BaseException | None, fallback: bool = True) -> str | None:
    """Why the mesh file at ``path`` cannot be read, in words, from a look at the file
    (``exc``: what trimesh raised, if anything; None: it read no triangles). Without
    ``fallback``, only what the look finds; with it, trimesh's words where the look
    finds nothing."""
    import json
    import struct
    import zipfile

    kind = _suffix(path)
    fmt = FORMATS.get(kind, kind.upper() or "mesh")
    size = os.path.getsize(path)
    if size == 0:
        return "the file is empty"
    with open(path, "rb") as fh:
        head = fh.read(_HEAD)
    what = f"not a valid {fmt} file"
    if isinstance(exc, ImportError):
        return f"reading {fmt} files needs the Python package {exc.name or exc}, which is not installed"
    if kind in _ZIPPED:
        if not zipfile.is_zipfile(path):
            return f"{what}: it is not a zip archive, as a {fmt} file is (truncated, or another kind of file)"
        if isinstance(exc, zipfile.BadZipFile):
            return f"{what}: a damaged zip archive ({_one_line(exc)})"
    elif kind == "stl":
        if head.lstrip().lower().startswith(b"solid") and (b"facet" in head or size < _HEAD):
            with open(path, "rb") as fh:
                fh.seek(max(0, size - 4096))
                tail = fh.read()
            if b"endsolid" not in tail.lower():
                return f"{what}: an ASCII STL file ('solid …') that ends before its 'endsolid' (truncated?)"
            return None if exc is None else f"{what}: an ASCII STL file that cannot be read ({_one_line(exc)})"
        if size < 84:
            return f"{what}: too short for a binary STL file (an 84-byte header), and not ASCII STL ('solid …')"
        n = struct.unpack_from("<I", head, 80)[0]
        if 84 + 50 * n != size:
            return (f"{what}: as binary STL its header says {n:,} triangles ({84 + 50 * n:,} bytes), and the file "
                    f"is {size:,} bytes (truncated, or not an STL file); it is not ASCII STL ('solid …') either")
    elif kind == "ply":
        if not head.startswith(b"ply"):
            return f"{what}: it does not begin with 'ply'"
        if b"end_header" not in head:
            return f"{what}: its header is incomplete (no 'end_header')"
        if exc is not None and "unexpected length" in str(exc):
            return f"{what}: the file is shorter or longer than its header says (truncated?)"
    elif kind == "off":
        problem = _off_problem(open(path, "rb").read() if size <= MAX_OFF_CHECKED else head)
        if problem:
            return f"{what}: {problem}"
    elif kind == "glb":
        if size < 12 or head[:4] != b"glTF":
            return f"{what}: it does not begin with 'glTF'"
        version, length = struct.unpack_from("<II", head, 4)
        if version != 2:
            return f"{what}: glTF version {version}, where 2 is read"
        if length != size:
            return f"{what}: its header says {length:,} bytes, and the file is {size:,} (truncated?)"
    elif kind == "gltf":
        try:
            doc = json.loads(open(path, "rb").read().decode("utf-8-sig"))
        except UnicodeDecodeError:
            return f"{what}: it is not UTF-8 text (a glTF file is JSON; a binary one ends in .glb)"
        except json.JSONDecodeError as err:
            return f"{what}: not JSON ({err.msg} at line {err.lineno}, column {err.colno})"
        if not isinstance(doc, dict) or "asset" not in doc:
            return f"{what}: JSON without the 'asset' object that a glTF file has"
    elif kind == "obj":
        if b"\0" in head:
            return f"{what}: binary data, where an OBJ file is text"
        if exc is None and fallback:
            return "the file holds no faces ('f' lines)"
    if not fallback:
        return None
    if exc is not None and kind in ("dae", "xaml", "3dxml", "3mf", "zae"):
        if type(exc).__name__ in ("DaeMalformedError", "XMLSyntaxError", "ParseError"):
            text = re.sub(r"DaeMalformedError:|XML Parsing Error:|\(<string>, line \d+\)", "", str(exc))
            return f"{what}: XML error: {_one_line(text).rstrip(' ,')}"
        if isinstance(exc, KeyError):
            return f"{what}: a part or field it needs is missing: {_one_line(exc)}"
    if exc is not None:
        return f"{what}: {_one_line(exc) or type(exc).__name__}"
    return None


#: an OFF file up to this size is checked line by line when it cannot be read (64 MiB)
MAX_OFF_CHECKED = 1 << 26


def _raised_by(exc: BaseException, refused: list):
    """The refusal among ``refused`` that ``exc`` is or was raised from, or None."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if any(exc is r for r in refused):
            return exc
        exc = exc.__cause__ or exc.__context__
    return None


def _refusal_text(exc) -> str:
    from .confine import PathRefused

    return exc.phrase("referenced file") if isinstance(exc, PathRefused) else str(exc)


def load_mesh_file(path: str, root: str | None = None,
                   allowed=()) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Read a mesh file with trimesh: (vertices (V, 3) float64, faces (F, 3) int64,
    vertex normals (V, 3) or None where the file has none).

    Scenes (``.glb``, ``.gltf``, multi-object ``.obj``) are flattened with their node
    transforms applied; polygons are triangulated by trimesh.

    The files the mesh file names itself (an ``.obj``'s ``mtllib``, a ``.gltf``'s
    buffers and images, a ``.dae``'s images) follow the rule of the files a scene names
    (:func:`raycaster.confine.confine`): regular files inside ``root`` (the folder of
    the scene that was opened; by default the mesh file's own) or one of ``allowed``
    (real paths). A refused buffer is an error; a refused material or texture file
    (never rendered) is a warning. The limits of ``raycaster.limits`` apply: the file's
    size (``MAX_MESH_FILE_BYTES``), what archives in it unpack to
    (``MAX_MESH_UNPACKED_BYTES``, ``MAX_UNPACK_RATIO``) and its triangles
    (``MAX_MESH_TRIANGLES``). Every failure is a MeshError naming the file.
    """
    import trimesh  # imported here: `raycaster` without meshes need not pay for it

    from .limits import MAX_MESH_FILE_BYTES, MAX_MESH_TRIANGLES

    if not os.path.isfile(path):
        raise MeshError(f"{path}: no such mesh file")
    size = os.path.getsize(path)
    if size > MAX_MESH_FILE_BYTES:
        raise MeshError(f"{path}: the file is {_mb(size)}, more than the limit of {_mb(MAX_MESH_FILE_BYTES)} "
                        f"for a mesh file (raycaster.limits.MAX_MESH_FILE_BYTES)")
    if root is None:
        root = os.path.dirname(os.path.abspath(path))
    resolver = _resolver_class()(path, os.path.realpath(root), [os.path.realpath(a) for a in allowed])
    _install_bounded_decompress(trimesh)
    outer, _state.budget = getattr(_state, "budget", None), _Budget()
    budget = _state.budget
    try:
        _check_zip(path)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loaded = trimesh.load(path, process=False, resolver=resolver)
    except MeshError as exc:
        raise MeshError(f"{path}: {budget.problem or exc}") from None
    except Exception as exc:  # trimesh raises many kinds
        if budget.problem:
            raise MeshError(f"{path}: {budget.problem}") from None
        found = _diagnosis(path, exc, fallback=False)
        if found:
            raise MeshError(f"{path}: {found}") from None
        refused = _raised_by(exc, resolver.refused)
        if refused is not None:  # a buffer the mesh needs (a material's refusal is caught by trimesh)
            raise MeshError(f"{path}: {_refusal_text(refused)}") from None
        raise MeshError(f"{path}: {_diagnosis(path, exc)}") from None
    finally:
        _state.budget = outer
    if budget.problem:  # an archive member refused, the others read
        raise MeshError(f"{path}: {budget.problem}")
    for exc in resolver.refused:
        if getattr(exc, "reason", None) != "missing":
            warnings.warn(f"{path}: {_refusal_text(exc)}: not read", stacklevel=2)
    if isinstance(loaded, trimesh.Scene):
        count = sum(len(getattr(loaded.geometry.get(name), "faces", ())) * len(nodes)
                    for name, nodes in loaded.graph.geometry_nodes.items())
        if count > MAX_MESH_TRIANGLES:
            raise MeshError(_too_many(path, count))
        parts = [g for g in loaded.dump(concatenate=False) if isinstance(g, trimesh.Trimesh)]
    elif isinstance(loaded, trimesh.Trimesh):
        parts = [loaded]
    else:
        parts = []
    parts = [p for p in parts if len(p.faces)]
    if not parts:
        raise MeshError(f"{path}: {_diagnosis(path, None) or 'the file holds no triangles'}")
    count = sum(len(p.faces) for p in parts)
    if count > MAX_MESH_TRIANGLES:
        raise MeshError(_too_many(path, count))
    verts, faces, normals = [], [], []
    have_normals = all(
        p._cache.cache.get("vertex_normals") is not None for p in parts
    )
    base = 0
    for p in parts:
        v = np.asarray(p.vertices, dtype=np.float64)
        verts.append(v)
        faces.append(np.asarray(p.faces, dtype=np.int64) + base)
        if have_normals:
            normals.append(np.asarray(p._cache.cache["vertex_normals"], dtype=np.float64))
        base += len(v)
    vn = np.concatenate(normals) if have_normals else None
    return np.concatenate(verts), np.concatenate(faces), vn


def _too_many(path: str, count: int) -> str:
    from .limits import MAX_MESH_TRIANGLES

    return (f"{path}: {count:,} triangles, more than the limit of {MAX_MESH_TRIANGLES:,} "
            f"(raycaster.limits.MAX_MESH_TRIANGLES)")


def angle_weighted_normals(vertices: np.ndarray, faces: np.ndarray,
                           face_normals: np.ndarray | None = None) -> np.ndarray:
    """Vertex normals as the angle-weighted sum of the adjacent faces' unit normals
    (0 for a vertex no face uses)."""
    tri = vertices[faces]  # (F, 3, 3)
    if face_normals is None:
        fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    else:
        fn = face_normals
    edges = [tri[:, (k + 1) % 3] - tri[:, k] for k in range(3)]  # edge k runs from corner k to k+1
    lengths = [np.sqrt((e * e).sum(axis=1)) for e in edges]
    out = np.zeros_like(vertices)
    for k in range(3):
        a, la = edges[k], lengths[k]
        b, lb = -edges[(k + 2) % 3], lengths[(k + 2) % 3]
        cosang = (a * b).sum(axis=1) / (la * lb)
        ang = np.arccos(np.clip(cosang, -1.0, 1.0))
        w = fn * ang[:, None]
        for c in range(3):  # bincount is a fast scatter-add (np.add.at is ~10x slower)
            out[:, c] += np.bincount(faces[:, k], weights=w[:, c], minlength=len(vertices))
    n = np.linalg.norm(out, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(n > 0, out / n, 0.0)
    return out


def range_problem(mesh: Mesh) -> str | None:
    """Why ``mesh`` (in world coordinates) is outside the range meshes render right in
    (raycaster.limits.MAX_MESH_COORDINATE, MIN_MESH_SIZE), or None."""
    from . import limits as L

    lo, hi = mesh.bounds()
    far = float(max(np.max(np.abs(lo)), np.max(np.abs(hi))))
    size = float(np.max(hi - lo))
    if far > L.MAX_MESH_COORDINATE:
        return (f"its vertices reach {far:.3g} from the origin, more than {L.MAX_MESH_COORDINATE:.0e} "
                "(raycaster.limits.MAX_MESH_COORDINATE; meshes are intersected in float32)")
    if size < L.MIN_MESH_SIZE:
        return (f"it is {size:.3g} across, less than {L.MIN_MESH_SIZE:.0e} (raycaster.limits.MIN_MESH_SIZE; "
                "meshes are intersected in float32)")
    return None


class Mesh:
    """A triangle mesh, one primitive of a scene.

    Parameters
    ----------
    vertices : (V, 3) world coordinates.
    faces : (F, 3) vertex indices, counter-clockwise seen from outside.
    vertex_normals : (V, 3) the file's normals, or None for angle-weighted ones.
    material : material index (-1: the default material).
    name : where it came from, for messages.

    Degenerate triangles (zero area, a repeated vertex index, or a non-finite vertex)
    are dropped with one warning that counts them. A mesh left
    with no triangle is an error.
    """

    kind = "mesh"
    convex = False

    def __init__(self, vertices, faces, vertex_normals=None, material: int = -1, name: str = "mesh",
                 _clean: bool = True):
        self.material = int(material)
        self.name = name
        v = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3)
        f = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
        if len(f) == 0:
            raise MeshError(f"{name}: mesh has no triangles")
        if f.min() < 0 or f.max() >= len(v):
            raise MeshError(f"{name}: a face refers to a vertex that does not exist")
        vn = None if vertex_normals is None else np.asarray(vertex_normals, dtype=np.float64).reshape(-1, 3)
        if vn is not None and (vn.shape != v.shape or not np.all(np.isfinite(vn))):
            vn = None
        self.dropped = 0
        if _clean:
            tri = v[f]
            finite = np.all(np.isfinite(tri), axis=(1, 2))
            with np.errstate(invalid="ignore", over="ignore"):
                cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
                area2 = np.linalg.norm(cross, axis=1)
            keep = finite & (area2 > 0) & np.isfinite(area2)
            keep &= (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
            self.dropped = int(len(f) - keep.sum())
            if self.dropped:
                f = f[keep]
                cross, area2 = cross[keep], area2[keep]
                msg = f"{name}: dropped {self.dropped} degenerate or non-finite triangle(s)"
                warnings.warn(msg, stacklevel=2)
            if len(f) == 0:
                raise MeshError(f"{name}: mesh has no usable triangles")
        self.vertices = v
        self.faces = f
        self.file_normals = vn
        self._face_normals = (cross / area2[:, None]) if _clean else None
        self._corner_normals = None
        if _clean:
            used = np.zeros(len(v), dtype=bool)
            used[f.ravel()] = True
            v = v[used]
        self._lo = v.min(axis=0)
        self._hi = v.max(axis=0)

    @property
    def triangle_count(self) -> int:
        return len(self.faces)

    def bounds(self):
        return self._lo.copy(), self._hi.copy()

    bounded = True

    def shifted(self, offset) -> Mesh:
        m = Mesh.__new__(Mesh)
        m.__dict__.update(self.__dict__)
        m.vertices = self.vertices + np.asarray(offset, dtype=np.float64)
        m._lo = self._lo + offset
        m._hi = self._hi + offset
        return m

    def transformed(self, matrix: np.ndarray) -> Mesh:
        """The mesh under a 4×4 affine transform (normals by the inverse transpose)."""
        M = np.asarray(matrix, dtype=np.float64)
        v = self.vertices @ M[:3, :3].T + M[:3, 3]
        f = self.faces
        if np.linalg.det(M[:3, :3]) < 0:  # a mirror flips the winding
            f = f[:, ::-1]
        vn = None
        if self.file_normals is not None:
            vn = self.file_normals @ np.linalg.inv(M[:3, :3])
            vn /= np.linalg.norm(vn, axis=1, keepdims=True)
        return Mesh(v, f, vn, self.material, self.name)

    @property
    def face_normals(self) -> np.ndarray:
        """(F, 3) float64 unit normals, (v1−v0)×(v2−v0)."""
        if self._face_normals is None:
            tri = self.vertices[self.faces]
            n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            self._face_normals = n / np.linalg.norm(n, axis=1, keepdims=True)
        return self._face_normals

    @property
    def vertex_normals(self) -> np.ndarray:
        """The file's vertex normals, else angle-weighted ones (0 where unusable)."""
        if self.file_normals is not None:
            return self.file_normals
        return angle_weighted_normals(self.vertices, self.faces, self.face_normals)

    @property
    def corner_normals(self) -> np.ndarray:
        """(F, 9) float32: the three corner normals of each face, for one gather per hit.
        A corner without a usable normal takes the face normal."""
        if self._corner_normals is None:
            cn = self.vertex_normals[self.faces]  # (F, 3, 3)
            bad = ~np.all(np.isfinite(cn), axis=2) | ~np.any(cn != 0, axis=2)
            if bad.any():
                fn = np.broadcast_to(self.face_normals[:, None, :], cn.shape)
                cn = np.where(bad[..., None], fn, cn)
            self._corner_normals = np.ascontiguousarray(cn.reshape(-1, 9), dtype=np.float32)
        return self._corner_normals

    def __repr__(self) -> str:
        return f"Mesh({self.name!r}, {self.triangle_count} triangles, material={self.material})"


def _overlaps_another(m: Mesh, meshes: list[Mesh]) -> bool:
    """Whether the bounding box of m meets that of another of the meshes."""
    lo, hi = m.bounds()
    return any(o is not m and np.all(o.bounds()[0] <= hi) and np.all(lo <= o.bounds()[1]) for o in meshes)


def _first_copies(corners: list, face_offset: np.ndarray, total: int) -> np.ndarray | None:
    """(total,) for the faces of all meshes, the global index of the first face (in the
    lowest mesh) with the same three float32 vertices in the same order, or None
    where no two meshes share a face. ``corners`` holds each mesh's (F_k, 9) corner
    coordinates, or None for a mesh whose box meets no other (it shares nothing)."""
    kept = [k for k, c in enumerate(corners) if c is not None]
    if len(kept) < 2:
        return None
    allc = np.ascontiguousarray(np.concatenate([corners[k] for k in kept]))
    glob = np.concatenate([face_offset[k] + np.arange(len(corners[k])) for k in kept])
    keys = allc.view(np.dtype((np.void, allc.dtype.itemsize * 9))).ravel()
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    alias_kept = glob[first[inverse.ravel()]]
    if np.array_equal(alias_kept, glob):
        return None
    alias = np.arange(total)
    alias[glob] = alias_kept
    return alias


class EmbreeMeshes:
    """All the meshes of a scene in one Embree scene (robust mode), built once.

    Vertices must already be in the scene's centred coordinates. ``handle`` is the
    Embree scene the kernels trace; ``face_offset[g]`` the global index of mesh g's
    first face; ``first_copy`` (or None) maps each global face to its first copy in the
    lowest mesh that has the same triangle; ``corner_normals`` (F, 9) and
    ``face_normals`` (F, 3) float32 are indexed by global face.
    """

    def __init__(self, meshes: list[Mesh]):
        from . import embree

        self.scene = embree.Scene()
        offsets = [0]
        corners = []
        for m in meshes:
            v32 = np.ascontiguousarray(m.vertices, dtype=np.float32)
            self.scene.add_triangles(v32, m.faces)
            offsets.append(offsets[-1] + m.triangle_count)
            corners.append(v32[m.faces].reshape(-1, 9) if _overlaps_another(m, meshes) else None)
        self.face_offset = np.asarray(offsets[:-1], dtype=np.int64)
        self.first_copy = _first_copies(corners, self.face_offset, offsets[-1])
        self.corner_normals = np.concatenate([m.corner_normals for m in meshes])
        self.face_normals = np.concatenate([m.face_normals for m in meshes]).astype(np.float32)
        self._lock = threading.Lock()
        self._committed = False

    @property
    def handle(self) -> int:
        """The Embree scene's address (committed first)."""
        self.commit()
        return self.scene.handle

    def commit(self) -> None:
        """Build the BVH now: once, under a lock, so two threads never race to build
        it. Idempotent."""
        if not self._committed:
            with self._lock:
                if not self._committed:
                    self.scene.commit()
                    self._committed = True

    def intersect(self, o32: np.ndarray, d32: np.ndarray, tfar: np.ndarray | None = None) -> dict:
        """Nearest hit: dict with tfar, primID, geomID, u, v (Embree's outputs; primID and
        geomID −1 at a miss), in the packets the mesh kernels trace primary rays in."""
        from .kernels import rays

        self.commit()
        res = rays.intersect(self.scene, o32, d32, np.float32(1e37) if tfar is None else tfar)
        if self.first_copy is not None:
            # Embree returns any of several meshes hit at exactly the same t; where
            # they share the triangle hit, the lowest mesh id wins (the scene format).
            hit = np.nonzero(res["primID"] >= 0)[0]
            g = self.face_offset[res["geomID"][hit]] + res["primID"][hit]
            first = self.first_copy[g]
            moved = first != g
            if moved.any():
                rows, first = hit[moved], first[moved]
                geom = np.searchsorted(self.face_offset, first, side="right") - 1
                res["geomID"][rows] = geom
                res["primID"][rows] = first - self.face_offset[geom]
        return res

    def occluded(self, o32: np.ndarray, d32: np.ndarray, tfar: np.ndarray) -> np.ndarray:
        """True where something lies on the ray before ``tfar``."""
        from .kernels import rays

        self.commit()
        return rays.occluded(self.scene, o32, d32, tfar)
