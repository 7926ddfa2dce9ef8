"""Opening mesh files, which may be untrusted, through trimesh: the limits of
``raycaster.limits``, the resolver that confines the files a mesh names, archives
within a budget, and the reasons a file cannot be read, in words.

``load_mesh`` reads a mesh file into a :class:`raycaster.meshes.Mesh` with its
appearance (``raycaster.appearance``: the parts' materials, UVs, colours, textures);
``load_mesh_file`` the bare geometry. What trimesh and the libraries under it log
while a file is read (pycollada's material complaints, a reader's missing optional
package) is gathered by a logging handler that keeps the records of the reading
thread only (``captured``; the viewer reads on a thread of its own, and no stream such
as ``sys.stdout`` is swapped), and what they warn by ``warnings.catch_warnings``
around the read; each becomes one notice, a ``raycast: notice:`` line.
"""
from __future__ import annotations

import io
import logging
import os
import re
import threading
import warnings

import numpy as np

from .meshes import Mesh, MeshError

# ----------------------------------------------------------------- unpacking archives
# An archive of mesh files (.zip, .tar.gz, .tar.bz2, .bz2) is unpacked here, within the
# budget of raycaster.limits (_bounded_decompress), and each member handed to trimesh as a
# stream with a resolver over the archive's members (_load_archive): trimesh's own
# unpacking (trimesh.util.decompress) is never used for them, and nothing of trimesh is
# replaced. The formats that are zip archives inside (.3mf, .3dxml, .zae, a zipped .dae,
# which trimesh's and pycollada's readers unpack themselves, with no hook to pass a budget)
# are checked from their declared sizes before they are read (_check_zip, _check_zip_member):
# zipfile never unpacks a member past its declared size, so that bounds them too.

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


#: what trimesh reads as an archive of mesh files (each member by its own suffix)
ARCHIVES = ("zip", "tar.gz", "tar.bz2", "bz2")


def _check_zip_member(stream) -> None:
    """A member of an archive that is a zip itself (a .3mf in a .zip): its declared
    sizes against the budget, as an archive inside the first, before it is read."""
    import zipfile

    if not zipfile.is_zipfile(stream):
        stream.seek(0)
        return
    stream.seek(0)
    try:
        declared = sum(i.file_size for i in zipfile.ZipFile(stream).infolist())
    except (zipfile.BadZipFile, OSError, EOFError, ValueError):
        return
    finally:
        stream.seek(0)
    budget = _budget()
    budget.archives += 1
    _Archive(budget, _size_of(stream)).declare(declared)


def _load_archive(trimesh, stream, kind: str, path: str) -> list:
    """The triangle parts of every mesh file in the archive ``stream`` (of type
    ``kind``), unpacked within the budget; members that are archives themselves are
    unpacked the same way, sharing the budget. A member trimesh cannot read is skipped
    (as trimesh does); a member past the budget refuses the whole file."""
    from trimesh.resolvers import ZipResolver

    members = _bounded_decompress(stream, kind)
    resolver = ZipResolver(members)
    readable = set(trimesh.available_formats()) - set(ARCHIVES)
    parts = []
    for name, member in members.items():
        sub = _suffix(name)
        if sub in ARCHIVES:
            parts += _load_archive(trimesh, member, sub, path)
            continue
        if sub not in readable:
            continue
        _check_zip_member(member)
        try:
            loaded = trimesh.load(file_obj=member, file_type=sub, resolver=resolver, process=False)
        except MeshError:
            raise
        except Exception:  # trimesh skips a member it cannot read; so does this
            continue
        parts += _triangle_parts(trimesh, loaded, path)
    return parts


def _triangle_parts(trimesh, loaded, path: str) -> list:
    """The Trimesh parts of what trimesh loaded (a Scene's instances with their node
    transforms), the scene's triangles counted against the limit before it is copied out."""
    from .limits import MAX_MESH_TRIANGLES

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
    return [p for p in parts if len(p.faces)]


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
    vertex normals (V, 3) or None where the file has none), the geometry only.

    Scenes (``.glb``, ``.gltf``, multi-object ``.obj``) are flattened with their node
    transforms applied; polygons are triangulated by trimesh.

    The files the mesh file names itself (an ``.obj``'s ``mtllib``, a ``.gltf``'s
    buffers and images, a ``.dae``'s images) follow the rule of the files a scene names
    (:func:`raycaster.confine.confine`): regular files inside ``root`` (the folder of
    the scene that was opened; by default the mesh file's own) or one of ``allowed``
    (real paths). A refused buffer is an error; a refused material or texture file
    is a warning. The limits of ``raycaster.limits`` apply: the file's
    size (``MAX_MESH_FILE_BYTES``), what archives in it unpack to
    (``MAX_MESH_UNPACKED_BYTES``, ``MAX_UNPACK_RATIO``) and its triangles
    (``MAX_MESH_TRIANGLES``). Every failure is a MeshError naming the file.
    """
    parts, resolver, notes = _open(path, root, allowed)
    _warn_refused(path, resolver, notes)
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


def load_mesh(path: str, root: str | None = None, allowed=(), name: str | None = None) -> Mesh:
    """The mesh file at ``path`` as a :class:`raycaster.meshes.Mesh` with its
    appearance (``raycaster.meshparts``: its parts' materials, UVs, colours and
    textures; what cannot be read is in ``mesh.appearance.notices``), read under the
    rules and limits of :func:`load_mesh_file`. ``name`` is how messages show it."""
    from .meshparts import read_parts

    bare = _bare_ply(path)
    if bare is not None:
        v, f, vn, app = bare
        return Mesh(v, f, vn, -1, name=name or path, appearance=app)
    parts, resolver, notes = _open(path, root, allowed)
    with captured(notes):
        v, f, vn, app = read_parts(path, parts, resolver, notes)
    _warn_refused(path, resolver, notes)
    if app is None and notes:
        from .appearance import MeshAppearance

        app = MeshAppearance(notices=notes)
    return Mesh(v, f, vn, -1, name=name or path, appearance=app)


def _warn_refused(path: str, resolver, notes: list[str]) -> None:
    """A warning for each file the mesh names that was refused (not merely missing)."""
    shown_ = set()
    for exc in resolver.refused:
        if getattr(exc, "reason", None) != "missing":
            text = f"{path}: {_refusal_text(exc)}: not read"
            if text not in shown_:
                shown_.add(text)
                warnings.warn(text, stacklevel=3)


# -------------------------------------------------- what libraries log while a file is read
class _LogSink(logging.Handler):
    """A handler on the loggers of trimesh and the readers under it: a record logged
    by a thread that is reading a mesh file (``captured``) joins that thread's notices;
    any other goes where Python would have put it without this handler."""

    def emit(self, record: logging.LogRecord) -> None:
        sink = getattr(_state, "notes", None)
        if sink is None:
            if record.levelno >= logging.WARNING and not logging.getLogger().handlers:
                logging.lastResort.handle(record)
            return
        try:
            text = _one_line(record.getMessage())
        except Exception:  # a record whose arguments do not format
            text = _one_line(str(record.msg))
        exc = record.exc_info[1] if record.exc_info else None
        package = _missing_package(exc) if exc is not None else None
        if package:  # a traceback of a missing optional package: its name, not the traceback
            text = f"{text} (the optional Python package {package} is not installed)"
        path = getattr(_state, "path", "")
        line = f"{path}: {text}" if path else text
        if line not in sink:
            sink.append(line)


_SINK = _LogSink(logging.WARNING)
_LOGGERS = ("trimesh", "collada", "PIL")


def _install_sink() -> None:
    for name in _LOGGERS:
        log = logging.getLogger(name)
        if _SINK not in log.handlers:
            log.addHandler(_SINK)


class captured:
    """``with captured(notes, path):`` what trimesh and the libraries it reads through log
    at warning level or above on this thread joins ``notes`` as one line each (prefixed
    by ``path``). Thread-local (the viewer reads files on a thread of its own): another
    thread's records, and this thread's outside the block, are untouched."""

    def __init__(self, notes: list[str], path: str = ""):
        self.notes, self.path = notes, path

    def __enter__(self):
        _install_sink()
        self.outer = getattr(_state, "notes", None), getattr(_state, "path", "")
        _state.notes, _state.path = self.notes, self.path
        return self.notes

    def __exit__(self, *exc):
        _state.notes, _state.path = self.outer
        return False


_MODULE = re.compile(r"No module named '([\w.]+)'")


def _missing_package(exc: BaseException) -> str | None:
    """The package an ImportError (or what it was raised from) names, or None."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, ImportError):
            name = exc.name or (_MODULE.search(str(exc)).group(1) if _MODULE.search(str(exc)) else None)
            if name:
                return name.split(".")[0]
        exc = exc.__cause__ or exc.__context__
    return None


def _check_file(path: str) -> None:
    """A MeshError unless ``path`` is a file within the size limit."""
    from .limits import MAX_MESH_FILE_BYTES

    if os.path.isdir(path):
        raise MeshError(f"{path}: is a folder, not a scene or mesh file")
    if not os.path.isfile(path):
        raise MeshError(f"{path}: no such mesh file")
    size = os.path.getsize(path)
    if size > MAX_MESH_FILE_BYTES:
        raise MeshError(f"{path}: the file is {_mb(size)}, more than the limit of {_mb(MAX_MESH_FILE_BYTES)} "
                        f"for a mesh file (raycaster.limits.MAX_MESH_FILE_BYTES)")


def _bare_ply(path: str):
    """(vertices, faces, normals, MeshAppearance) of a binary PLY file of bare triangles,
    read by numpy alone (``raycaster.plyfile``), or None for any other file."""
    if not path.lower().endswith(".ply"):
        return None
    from . import plyfile
    from .limits import MAX_MESH_TRIANGLES

    _check_file(path)
    try:
        found = plyfile.read(path)
    except OSError:  # trimesh's reading says what is wrong
        return None
    if found is None:
        return None
    if len(found[1]) > MAX_MESH_TRIANGLES:
        raise MeshError(_too_many(path, len(found[1])))
    from .meshparts import bare_part

    return bare_part(path, *found)


def _open(path: str, root: str | None, allowed) -> tuple[list, object, list[str]]:
    """trimesh's reading of ``path`` under the rules of :func:`load_mesh_file`: (its
    triangle parts, node transforms applied; the resolver it read the named files
    through; the notices of what the libraries logged)."""
    import trimesh  # imported here: `raycaster` without meshes need not pay for it

    from .limits import MAX_MESH_TRIANGLES

    _check_file(path)
    not_mesh = _not_a_mesh(path)
    if not_mesh:
        raise MeshError(f"{path}: {not_mesh}")
    if root is None:
        root = os.path.dirname(os.path.abspath(path))
    resolver = _resolver_class()(path, os.path.realpath(root), [os.path.realpath(a) for a in allowed])
    outer, _state.budget = getattr(_state, "budget", None), _Budget()
    budget = _state.budget
    notes: list[str] = []
    kind = _suffix(path)
    try:
        _check_zip(path)
        with warnings.catch_warnings(record=True) as caught, captured(notes, path):
            warnings.simplefilter("always")
            if kind in ARCHIVES:
                with open(path, "rb") as fh:
                    parts = _load_archive(trimesh, fh, kind, path)
            else:
                parts = _triangle_parts(trimesh, trimesh.load(path, process=False, resolver=resolver), path)
        for w in caught:
            text = f"{path}: {_one_line(w.message)}"
            if text not in notes:
                notes.append(text)
    except MeshError as exc:
        if not budget.problem and str(exc).startswith(f"{path}: "):
            raise  # the triangle limit: the message names the file already
        raise MeshError(f"{path}: {budget.problem or exc}") from None
    except Exception as exc:  # trimesh raises many kinds
        if budget.problem:
            raise MeshError(f"{path}: {budget.problem}") from None
        package = _missing_package(exc)
        if package:
            fmt = FORMATS.get(_suffix(path), _suffix(path).upper() or "mesh")
            raise MeshError(f"{path}: reading {fmt} files needs the Python package {package}, which is not "
                            f"installed (pip install {package})") from None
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
    if not parts:
        missing = [n for n in notes if "No module named" in n]
        if missing:  # a reader that logged its missing package and read nothing
            package = _MODULE.search(missing[0]).group(1).split(".")[0]
            raise MeshError(f"{path}: reading it needs the Python package {package}, which is not installed "
                            f"(pip install {package})")
        raise MeshError(f"{path}: {_diagnosis(path, None) or 'the file holds no triangles'}")
    count = sum(len(p.faces) for p in parts)
    if count > MAX_MESH_TRIANGLES:
        raise MeshError(_too_many(path, count))
    return parts, resolver, notes


#: suffixes of files that are surely not meshes (images, documents, archives of other things)
NOT_MESHES = (".png", ".jpg", ".jpeg", ".bmp", ".tga", ".gif", ".tif", ".tiff", ".webp", ".pdf", ".txt", ".md",
              ".json", ".html", ".mtl", ".npy", ".py", ".mp4", ".wav")


def _not_a_mesh(path: str) -> str | None:
    """Why ``path`` is not a mesh file, from its name and its first bytes (an image,
    a document), or None where it may be one."""
    kind = _suffix(path)
    if kind in FORMATS or kind in ("tar.gz", "tar.bz2", "bz2", "step", "stp", "iges", "igs", "brep", "ctm"):
        return None  # the last ones: formats trimesh reads through an optional package
    import trimesh

    if kind in trimesh.available_formats():
        return None
    with open(path, "rb") as fh:
        head = fh.read(16)
    image = head.startswith((b"\x89PNG", b"\xff\xd8\xff", b"BM", b"GIF8", b"II*\0", b"MM\0*")) or \
        (head[:4] == b"RIFF" and head[8:12] == b"WEBP")
    what = "an image" if image or "." + kind in NOT_MESHES[:9] else f"a .{kind} file" if kind else "a file"
    return (f"not a mesh or scene file ({what}; raycast reads .scn scenes and mesh files such as "
            ".obj, .ply, .stl, .off, .glb, .gltf)")


def _too_many(path: str, count: int) -> str:
    from .limits import MAX_MESH_TRIANGLES

    return (f"{path}: {count:,} triangles, more than the limit of {MAX_MESH_TRIANGLES:,} "
            f"(raycaster.limits.MAX_MESH_TRIANGLES)")


