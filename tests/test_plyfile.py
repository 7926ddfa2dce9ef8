"""Binary PLY files of bare triangles are read by numpy alone (``raycaster.plyfile``),
exactly as trimesh reads them; every other PLY file still goes to trimesh."""
import os
import struct
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from conftest import ROOT

from raycaster import meshfiles, plyfile
from raycaster.meshes import MeshError


def _write(path, order, vtypes, verts, faces, count="uchar", index="int", comment="made by a test", extra=b""):
    """A binary PLY file written field by field (not by the reader under test)."""
    names = ["x", "y", "z", "nx", "ny", "nz"][: verts.shape[1]]
    lines = ["ply", f"format {order} 1.0", f"comment {comment}", f"element vertex {len(verts)}"]
    lines += [f"property {t} {n}" for n, t in zip(names, vtypes, strict=True)]
    lines += [f"element face {len(faces)}", f"property list {count} {index} vertex_indices", "end_header"]
    e = "<" if order == "binary_little_endian" else ">"
    code = {"float": "f", "double": "d", "uchar": "B", "ushort": "H", "int": "i", "uint": "I"}
    body = b"".join(struct.pack(e + "".join(code[t] for t in vtypes), *row) for row in verts)
    body += b"".join(struct.pack(e + code[count] + code[index] * len(f), len(f), *f) for f in faces)
    path.write_bytes(("\n".join(lines) + "\n").encode() + body + extra)
    return str(path)


def _by_trimesh(path):
    """What the mesh reader makes of ``path`` through trimesh (the path before this one)."""
    parts, resolver, notes = meshfiles._open(path, None, ())
    from raycaster.meshparts import read_parts

    return read_parts(path, parts, resolver, notes)


@pytest.fixture
def knot_like():
    rng = np.random.default_rng(3)
    tm = trimesh.creation.torus(1.0, 0.3)
    normals = tm.vertex_normals + rng.normal(0, 1e-3, tm.vertex_normals.shape)  # not unit: read as they are
    return np.column_stack([tm.vertices, normals]), np.asarray(tm.faces)


@pytest.mark.parametrize("order", ["binary_little_endian", "binary_big_endian"])
@pytest.mark.parametrize("vtype", ["float", "double"])
@pytest.mark.parametrize("normals", [True, False])
@pytest.mark.parametrize("index", ["int", "uint"])
def test_a_bare_binary_file_reads_as_trimesh_reads_it(tmp_path, knot_like, order, vtype, normals, index):
    verts, faces = knot_like
    verts = verts if normals else verts[:, :3]
    path = _write(tmp_path / "m.ply", order, [vtype] * verts.shape[1], verts, faces, index=index)
    found = plyfile.read(path)
    assert found is not None
    v, f, vn, app = _by_trimesh(path)
    assert found[0].dtype == v.dtype == np.float64 and found[1].dtype == f.dtype == np.int64
    assert np.array_equal(found[0], v) and np.array_equal(found[1], f)
    assert (found[2] is None) == (vn is None) == (not normals)
    if normals:
        assert np.array_equal(found[2], vn)
    assert app is None and meshfiles.load_mesh(path).appearance is None
    want = verts[:, :3].astype(np.float32 if vtype == "float" else np.float64).astype(np.float64)
    assert np.array_equal(found[0], want)  # the file's numbers, not trimesh's alone


def test_every_other_file_is_left_to_trimesh(tmp_path, knot_like):
    """ASCII, colours, texture coordinates, polygons, a texture in a comment, extra bytes
    and out-of-range indices are not read here (trimesh's reading or message stands)."""
    verts, faces = knot_like
    le, f4 = "binary_little_endian", ["float"] * 6
    cases = {
        "quads": _write(tmp_path / "q.ply", le, f4, verts, [[0, 1, 2, 3]] * 4),
        "texture": _write(tmp_path / "t.ply", le, f4, verts, faces, comment="TextureFile wood.png"),
        "tail": _write(tmp_path / "e.ply", le, f4, verts, faces, extra=b"\0" * 7),
        "range": _write(tmp_path / "r.ply", le, f4, verts, np.array([[0, 1, len(verts)]])),
        "negative": _write(tmp_path / "n.ply", le, f4, verts, np.array([[0, 1, -1]])),
    }
    tm = trimesh.Trimesh(verts[:, :3], faces, process=False)
    tm.visual.vertex_colors = np.tile([200, 10, 10, 255], (len(verts), 1))
    cases["colours"] = str(tmp_path / "c.ply")
    tm.export(cases["colours"])
    cases["ascii"] = str(tmp_path / "a.ply")
    tm.export(cases["ascii"], encoding="ascii")
    for name, path in cases.items():
        assert plyfile.read(path) is None, name
    coloured = meshfiles.load_mesh(cases["colours"])
    assert coloured.appearance is not None and coloured.appearance.corner_colour is not None


def test_the_limits_and_messages_hold_for_a_bare_file(tmp_path, knot_like, monkeypatch):
    import raycaster.limits as limits

    verts, faces = knot_like
    path = _write(tmp_path / "m.ply", "binary_little_endian", ["float"] * 6, verts, faces)
    monkeypatch.setattr(limits, "MAX_MESH_TRIANGLES", len(faces) - 1)
    with pytest.raises(MeshError, match=r"m\.ply: .*MAX_MESH_TRIANGLES"):
        meshfiles.load_mesh(path)
    monkeypatch.setattr(limits, "MAX_MESH_FILE_BYTES", 100)
    with pytest.raises(MeshError, match=r"m\.ply: the file is .*MAX_MESH_FILE_BYTES"):
        meshfiles.load_mesh(path)
    with pytest.raises(MeshError, match="no such mesh file"):
        meshfiles.load_mesh(str(tmp_path / "none.ply"))


def test_opening_a_bare_file_does_not_import_trimesh():
    code = ("import sys\nfrom raycaster.meshfiles import load_mesh\n"
            f"m = load_mesh({os.path.join(ROOT, 'assets', 'torusknot.ply')!r})\n"
            "print(len(m.faces), 'trimesh' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["23040", "False"]
