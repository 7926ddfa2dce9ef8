"""Triangle meshes: clean-up, shading normals, appearance arrays and the Embree scene
(opening mesh files is ``raycaster.meshfiles``).

Embree works in float32. Its BVH is built on vertices shifted by the scene centre
(shifted in float64, then cast), and it is given the float32 cast of rays made
relative to the same centre, so a mesh far from the origin keeps its digits.
"""
from __future__ import annotations

import threading
import warnings

import numpy as np


class MeshError(ValueError):
    """A mesh that cannot be used (unreadable, empty, past a limit of raycaster.limits)."""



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
    material : material index (-1: the default material); the material of the faces
        whose part has none of its own.
    name : where it came from, for messages.
    appearance : the file's own materials, UVs, colours and tangents
        (``raycaster.appearance.MeshAppearance``, one row per face), or None.

    Degenerate triangles (zero area, a repeated vertex index, or a non-finite vertex)
    are dropped with one warning that counts them, and the appearance's rows with
    them. A mesh left with no triangle is an error.
    """

    kind = "mesh"
    convex = False

    def __init__(self, vertices, faces, vertex_normals=None, material: int = -1, name: str = "mesh",
                 _clean: bool = True, appearance=None):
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
        if appearance is not None:
            appearance.check(len(f))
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
                if appearance is not None:
                    appearance = appearance.take(keep)
                msg = f"{name}: dropped {self.dropped} degenerate or non-finite triangle(s)"
                warnings.warn(msg, stacklevel=2)
            if len(f) == 0:
                raise MeshError(f"{name}: mesh has no usable triangles")
        self.vertices = v
        self.faces = f
        self.appearance = appearance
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
        mirrored = bool(np.linalg.det(M[:3, :3]) < 0)
        if mirrored:  # a mirror flips the winding
            f = f[:, ::-1]
        vn = None
        if self.file_normals is not None:
            vn = self.file_normals @ np.linalg.inv(M[:3, :3])
            vn /= np.linalg.norm(vn, axis=1, keepdims=True)
        app = None if self.appearance is None else self.appearance.transformed(M[:3, :3], mirrored)
        return Mesh(v, f, vn, self.material, self.name, appearance=app)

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
