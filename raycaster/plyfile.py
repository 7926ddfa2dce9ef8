"""Binary PLY files of bare triangles, read by numpy alone.

The commonest mesh a user opens is a PLY file of vertices (x, y, z, perhaps normals)
and triangles: numpy reads its two tables straight from the bytes, without importing
trimesh (a third of a second of every run that opens such a file). Anything else, an
ASCII file, colours, texture coordinates, polygons, other elements, a texture named in
a comment, a size that does not add up, goes to trimesh as before (``read`` returns
None). What is read here is what trimesh reads: the same float64 vertices and normals
(the file's float32 or float64 values), the same int64 faces.
"""
from __future__ import annotations

import numpy as np

#: PLY's scalar types, as numpy's (without the byte order)
_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
          "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
          "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}
_ORDER = {"binary_little_endian": "<", "binary_big_endian": ">"}
#: the most header read before giving up on finding its end
_HEADER_BYTES = 1 << 16
_XYZ, _NORMALS = ("x", "y", "z"), ("nx", "ny", "nz")


def _header(head: bytes):
    """(byte order, vertex count, vertex properties [(name, type)], face count, (count
    type, index type), header length) of a header this module reads, else None."""
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        return None
    stop = head.find(b"\n", end)
    if stop < 0 or head[end:stop].strip() != b"end_header":
        return None
    try:
        lines = head[:end].decode("ascii").splitlines()
    except UnicodeDecodeError:
        return None
    order, elements = None, []
    for line in lines[1:]:
        w = line.split()
        if not w or w[0] == "obj_info":
            continue
        if w[0] == "comment":
            if "texturefile" in line.lower():  # trimesh reads a texture named here
                return None
            continue
        if w[0] == "format" and len(w) == 3 and w[2] == "1.0" and w[1] in _ORDER and order is None:
            order = _ORDER[w[1]]
        elif w[0] == "element" and len(w) == 3 and w[2].isdigit():
            elements.append((w[1], int(w[2]), []))
        elif w[0] == "property" and elements and len(w) == 3 and w[1] in _TYPES:
            elements[-1][2].append((w[2], _TYPES[w[1]]))
        elif w[0] == "property" and elements and len(w) == 5 and w[1] == "list" and w[2] in _TYPES \
                and w[3] in _TYPES:
            elements[-1][2].append((w[4], (_TYPES[w[2]], _TYPES[w[3]])))
        else:
            return None
    if order is None or [e[0] for e in elements] != ["vertex", "face"]:
        return None
    (_, nv, vprops), (_, nf, fprops) = elements
    names = tuple(n for n, _ in vprops)
    if names not in (_XYZ, _XYZ + _NORMALS) or any(t not in ("f4", "f8") for _, t in vprops):
        return None
    if len(fprops) != 1 or fprops[0][0] not in ("vertex_indices", "vertex_index") or isinstance(fprops[0][1], str):
        return None
    count, index = fprops[0][1]
    if count[0] not in "iu" or index[0] not in "iu" or nv == 0 or nf == 0:
        return None
    return order, nv, vprops, nf, (count, index), stop + 1


def read(path: str):
    """(vertices (V, 3) float64, faces (F, 3) int64, vertex normals (V, 3) float64 or
    None) of a binary PLY file of bare triangles, or None for any other file (trimesh
    reads it)."""
    with open(path, "rb") as fh:
        head = fh.read(_HEADER_BYTES)
        found = _header(head)
        if found is None:
            return None
        order, nv, vprops, nf, (count, index), start = found
        vdtype = np.dtype([(n, order + t) for n, t in vprops])
        fdtype = np.dtype([("n", order + count), ("i", order + index, (3,))])
        fh.seek(0, 2)
        if fh.tell() != start + nv * vdtype.itemsize + nf * fdtype.itemsize:
            return None  # polygons, or bytes beyond the tables
        fh.seek(start)
        data = fh.read()
    verts = np.frombuffer(data, vdtype, nv)
    faces = np.frombuffer(data, fdtype, nf, offset=nv * vdtype.itemsize)
    if not np.all(faces["n"] == 3):
        return None
    f = faces["i"].astype(np.int64)
    if f.min() < 0 or f.max() >= nv:
        return None  # trimesh's reading says what is wrong
    v = np.column_stack([verts[n].astype(np.float64) for n in _XYZ])
    vn = np.column_stack([verts[n].astype(np.float64) for n in _NORMALS]) if len(vprops) == 6 else None
    return v, f, vn
