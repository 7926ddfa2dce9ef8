"""The limits on mesh files (raycaster.limits, docs/limits.md "Mesh files"): a file's
size, what an archive unpacks to (declared sizes before unpacking, counted bytes while
unpacking, a ratio for compression bombs) and the triangle count."""
import bz2
import gzip
import io
import os
import struct
import subprocess
import sys
import tarfile
import zipfile

import numpy as np
import pytest
import trimesh

import raycaster.limits as limits
import raycaster.meshfiles as meshes
from raycaster.meshes import MeshError
from raycaster.meshfiles import load_mesh_file
from raycaster.scenefile import SceneError, load_scene

OBJ = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"


def zipped(path, members, compression=zipfile.ZIP_DEFLATED):
    with zipfile.ZipFile(path, "w", compression) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return str(path)


def spaces_obj(size: int) -> bytes:
    """A valid .obj of one triangle padded with ``size`` bytes of blanks (compresses ~1000:1)."""
    return OBJ + b" " * size + b"\n"


def test_a_zipped_mesh_loads(tmp_path):
    v, f, _ = load_mesh_file(zipped(tmp_path / "m.zip", {"m.obj": OBJ}))
    assert len(f) == 1 and np.allclose(v.max(axis=0), [1, 1, 0])


def test_a_zip_bomb_is_refused_from_its_declared_sizes_before_unpacking(tmp_path, monkeypatch):
    path = zipped(tmp_path / "bomb.zip", {"big.obj": spaces_obj(80 * 2 ** 20)})  # 80 MiB in ~80 KB
    assert os.path.getsize(path) < 2 ** 20
    unpacked = []
    monkeypatch.setattr(meshes, "_copy", lambda *a: unpacked.append(a) or io.BytesIO())
    with pytest.raises(MeshError) as info:
        load_mesh_file(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: the archive") and "declares 80.0 MiB" in msg
    assert "raycaster.limits.MAX_UNPACK_RATIO" in msg and "\n" not in msg
    assert unpacked == []  # refused before a member was read


def test_an_archive_past_the_total_is_refused_whatever_its_ratio(tmp_path, monkeypatch):
    monkeypatch.setattr(limits, "MAX_MESH_UNPACKED_BYTES", 1000)
    path = zipped(tmp_path / "m.zip", {"m.obj": spaces_obj(2000)}, zipfile.ZIP_STORED)
    with pytest.raises(MeshError, match=r"declares 2,\d+ bytes unpacked, more than the 1,000 bytes .*"
                                        r"MAX_MESH_UNPACKED_BYTES"):
        load_mesh_file(path)
    # the same member, declared small in both headers (they lie): zipfile stops at the
    # declared size, so no more than that is ever unpacked, and the CRC fails
    data = bytearray(open(path, "rb").read())
    real = len(spaces_obj(2000))
    for sig, offset in ((b"PK\x03\x04", 22), (b"PK\x01\x02", 24)):
        at = data.index(sig) + offset
        assert struct.unpack_from("<I", data, at)[0] == real
        struct.pack_into("<I", data, at, 100)
    open(path, "wb").write(bytes(data))
    with pytest.raises(MeshError, match="Bad CRC-32"):
        load_mesh_file(path)


def test_archives_inside_archives_share_one_budget(tmp_path, monkeypatch):
    inner = io.BytesIO()
    zipped(inner, {"3D/3dmodel.model": spaces_obj(70 * 2 ** 20)})  # ratio ~1000, over the 64 MiB floor
    # a zip holding a .3mf (a zip too, which trimesh unpacks inside the first)
    path = zipped(tmp_path / "nest.zip", {"inner.3mf": inner.getvalue(), "note.txt": b"x"}, zipfile.ZIP_STORED)
    with pytest.raises(MeshError, match=r"an archive inside it \(.*\) declares 70.0 MiB"):
        load_mesh_file(path)  # trimesh swallows a member's error: the refusal is still the message


def test_a_3mf_bomb_is_refused(tmp_path):
    good = trimesh.creation.box()
    good.export(tmp_path / "box.3mf")
    assert len(load_mesh_file(str(tmp_path / "box.3mf"))[1]) == 12
    with zipfile.ZipFile(tmp_path / "box.3mf") as z:
        members = {i.filename: z.read(i) for i in z.infolist()}
    model = next(n for n in members if n.endswith(".model"))
    members[model] = members[model].replace(b"</model>", b" " * (70 * 2 ** 20) + b"</model>")
    with pytest.raises(SceneError, match=r"bomb.3mf: the archive .* more than 100 times its size"):
        load_scene(zipped(tmp_path / "bomb.3mf", members))


def test_a_zipped_dae_is_checked_before_pycollada_opens_it(tmp_path):
    path = zipped(tmp_path / "bomb.dae", {"m.dae": b"<COLLADA>" + b" " * (70 * 2 ** 20) + b"</COLLADA>"})
    with pytest.raises(MeshError, match=r"bomb.dae: the archive .* declares 70.0 MiB"):
        load_mesh_file(path)


def repeated(compress, chunk: bytes, times: int) -> bytes:
    """A stream of ``times`` concatenated members (gzip and bzip2 read them all)."""
    return compress(chunk) * times


@pytest.mark.parametrize("kind", ["tar.gz", "tar.bz2", "bz2"])
def test_streams_without_declared_sizes_are_counted_while_unpacking(tmp_path, kind):
    # a tar of ~70k members of 1 KB each (each declares little; only the count of the
    # bytes read from the stream stops it), or a bare .bz2 of ~70 MiB
    if kind == "bz2":
        raw_head, pad = spaces_obj(0), b" " * 2 ** 20
    else:
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w") as tar:
            info = tarfile.TarInfo("m.obj")
            info.size = len(OBJ)
            tar.addfile(info, io.BytesIO(OBJ))
        member = buf.getvalue()[:1024]  # header + data block, no end marker
        raw_head, pad = member, member * 1024  # the same small member 70k times
    compress = gzip.compress if kind.endswith("gz") else bz2.compress
    data = compress(raw_head) + repeated(compress, pad, 70)
    path = tmp_path / f"bomb.{kind}"
    path.write_bytes(data)
    assert len(data) < 2 ** 20
    with pytest.raises(MeshError, match=r"the archive .* (unpacks to|declares) 6[4-9].\d MiB.* more than 100 times"):
        load_mesh_file(str(path))


def test_a_tar_gz_mesh_loads(tmp_path):
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        info = tarfile.TarInfo("m.obj")
        info.size = len(OBJ)
        tar.addfile(info, io.BytesIO(OBJ))
    (tmp_path / "m.tar.gz").write_bytes(buf.getvalue())
    assert len(load_mesh_file(str(tmp_path / "m.tar.gz"))[1]) == 1


def test_a_mesh_file_past_the_size_limit_is_refused_before_reading(tmp_path, monkeypatch):
    path = tmp_path / "m.obj"
    path.write_bytes(OBJ)
    monkeypatch.setattr(limits, "MAX_MESH_FILE_BYTES", len(OBJ) - 1)
    monkeypatch.setattr(trimesh, "load", lambda *a, **k: pytest.fail("read"))
    with pytest.raises(MeshError, match=rf"m.obj: the file is {len(OBJ)} bytes, more than the limit of "
                                        rf"{len(OBJ) - 1} bytes .*MAX_MESH_FILE_BYTES"):
        load_mesh_file(str(path))


def test_the_triangle_limit_counts_every_instance_of_a_scene(tmp_path, monkeypatch):
    box = trimesh.creation.box()  # 12 triangles
    scene = trimesh.Scene()
    for k in range(5):
        scene.add_geometry(box, geom_name="box", node_name=f"n{k}",
                           transform=trimesh.transformations.translation_matrix((3 * k, 0, 0)))
    scene.export(tmp_path / "five.glb")
    assert len(load_mesh_file(str(tmp_path / "five.glb"))[1]) == 60
    monkeypatch.setattr(limits, "MAX_MESH_TRIANGLES", 59)
    dumped = []
    monkeypatch.setattr(trimesh.Scene, "dump", lambda self, **k: dumped.append(1))
    with pytest.raises(MeshError, match=r"five.glb: 60 triangles, more than the limit of 59 .*MAX_MESH_TRIANGLES"):
        load_mesh_file(str(tmp_path / "five.glb"))
    assert dumped == []  # counted before the instances are copied out


def test_the_limits_leave_ten_times_the_benchmarks_largest_mesh():
    tris = 10 * 4_000_000
    assert limits.MAX_MESH_TRIANGLES >= tris
    # bytes a triangle of a closed mesh (V ~ F/2) takes in each format, as trimesh writes them
    for per_triangle in (41, 50, 19, 18):  # .obj, binary .stl, .ply, .glb
        assert limits.MAX_MESH_FILE_BYTES >= per_triangle * tris
    assert limits.MAX_MESH_UNPACKED_BYTES >= 88 * tris  # a .3mf's XML unpacked


def test_the_cli_reports_a_bomb_in_one_line_with_status_2(tmp_path):
    path = zipped(tmp_path / "bomb.zip", {"big.obj": spaces_obj(80 * 2 ** 20)})
    r = subprocess.run([sys.executable, "-m", "raycaster", "info", path], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and r.stderr.startswith(f"raycast: error: {path}: the archive")


@pytest.mark.filterwarnings("ignore:.*degenerate")  # moved by 0.5, a 1e-25 mesh loses triangles first
@pytest.mark.parametrize("scale, ok", [(1e20, False), (1e9, True), (1e-12, True), (1e-25, False)])
def test_a_mesh_outside_the_float32_range_is_refused_not_rendered_blank(tmp_path, scale, ok):
    """Measured: an icosphere's hits are lost from a radius of 1e13 up and 1e-19 down; the
    loader refuses outside raycaster.limits' MAX_MESH_COORDINATE and MIN_MESH_SIZE, naming
    the file (alone) or the scene's line (through a group's matrix), and what is inside
    renders."""
    import trimesh

    from raycaster import render
    from raycaster.scenefile import SceneError, load_scene

    ico = trimesh.creation.icosphere(2)
    off = tmp_path / "ball.off"
    off.write_text(f"OFF\n{len(ico.vertices)} {len(ico.faces)} 0\n"
                   + "".join(f"{x!r} {y!r} {z!r}\n" for x, y, z in (ico.vertices * scale).tolist())
                   + "".join(f"3 {a} {b} {c}\n" for a, b, c in ico.faces.tolist()))
    scn = tmp_path / "grouped.scn"
    scn.write_text("begin -1 1 0 0 0 0 1 0 0 0 0 1 0.5 0 0 0 1\nmesh -1 ball.off\nend\n")  # moved, in world units
    if ok:
        scene = load_scene(off)
        res = render(scene, scene.default_camera(32, 24), 32, 24, "ids")
        assert (res.ids == 0).sum() > 100
    else:
        with pytest.raises(SceneError, match=r"ball\.off: cannot use this mesh: .*(MAX_MESH_COORDINATE|MIN_MESH_SIZE)"):
            load_scene(off)
        with pytest.raises(SceneError, match=r"grouped\.scn:2: .*(MAX_MESH_COORDINATE|MIN_MESH_SIZE)"):
            load_scene(scn)


def test_archives_are_unpacked_without_replacing_trimeshs_decompress(tmp_path):
    before = trimesh.util.decompress
    assert len(load_mesh_file(zipped(tmp_path / "m.zip", {"m.obj": OBJ}))[1]) == 1
    inner = io.BytesIO()
    zipped(inner, {"a.obj": OBJ})
    assert len(load_mesh_file(zipped(tmp_path / "nest.zip", {"in.zip": inner.getvalue()}))[1]) == 1
    assert trimesh.util.decompress is before


def test_a_missing_package_is_named_in_one_line(tmp_path, monkeypatch):
    from trimesh.exceptions import ExceptionWrapper

    def missing(*a, **k):
        try:
            import scipy_is_not_here  # noqa: F401
        except ImportError as exc:
            ExceptionWrapper(exc)()  # how trimesh raises a reader's missing import
    monkeypatch.setattr(trimesh, "load", missing)
    path = tmp_path / "m.dae"
    path.write_text("<COLLADA/>")
    with pytest.raises(MeshError) as info:
        load_mesh_file(str(path))
    assert str(info.value) == (f"{path}: reading COLLADA files needs the Python package scipy_is_not_here, which is "
                               "not installed (pip install scipy_is_not_here)")
