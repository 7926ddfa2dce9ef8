"""A damaged mesh file of each format the reader accepts is reported in one line that
names the file and says what is wrong with it: never a traceback, a "No module named",
or numpy's words about array shapes."""
import io
import os
import random
import subprocess
import sys
import zipfile

import pytest
import trimesh

from raycaster.scenefile import SceneError, load_scene

_RANDOM = random.Random(1)
GARBAGE = bytes(_RANDOM.randrange(256) for _ in range(3000))


def good(kind: str) -> bytes:
    m = trimesh.creation.icosphere(1)  # 42 vertices, 80 faces
    if kind == "gltf":
        return trimesh.exchange.gltf.export_gltf(trimesh.Scene(m), embed_buffers=True)["model.gltf"]
    if kind == "stl_ascii":
        return m.export(file_type="stl_ascii").encode()
    out = m.export(file_type=kind)
    return out.encode() if isinstance(out, str) else out


def zipped(members: dict) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)
    return buf.getvalue()


# (file name, its bytes, what the message must say after "NAME: ")
CASES = [
    ("empty.obj", lambda: b"", "the file is empty"),
    ("garbage.obj", lambda: GARBAGE, "not a valid OBJ file: binary data, where an OBJ file is text"),
    ("cut.obj", lambda: good("obj")[:300], "the file holds no faces ('f' lines)"),
    ("garbage.off", lambda: GARBAGE, "not a valid OFF file: it does not begin with 'OFF'"),
    ("cut.off", lambda: good("off")[:len(good("off")) // 2],
     "not a valid OFF file: its header says 42 vertices and 80 faces, and the file ends after"),
    ("counts.off", lambda: b"OFF\nthree 1 0\n", "not a valid OFF file: the counts after 'OFF'"),
    ("index.off", lambda: b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
     "not a valid OFF file: face 0 names a vertex that does not exist (there are 3)"),
    ("garbage.ply", lambda: GARBAGE, "not a valid PLY file: it does not begin with 'ply'"),
    ("cut.ply", lambda: good("ply")[:len(good("ply")) // 2],
     "not a valid PLY file: the file is shorter or longer than its header says (truncated?)"),
    ("header.ply", lambda: good("ply")[:40], "not a valid PLY file: its header is incomplete (no 'end_header')"),
    ("garbage.stl", lambda: GARBAGE, "not a valid STL file: as binary STL its header says"),
    ("cut.stl", lambda: good("stl")[:2042], "header says 80 triangles (4,084 bytes), and the file is 2,042 bytes"),
    ("short.stl", lambda: b"hello\n", "not a valid STL file: too short for a binary STL file"),
    ("cutascii.stl", lambda: good("stl_ascii")[:3000], "an ASCII STL file ('solid …') that ends before its 'endsolid'"),
    ("garbage.glb", lambda: GARBAGE, "not a valid GLB file: it does not begin with 'glTF'"),
    ("cut.glb", lambda: good("glb")[:1000], "not a valid GLB file: its header says"),
    ("cut.gltf", lambda: good("gltf")[:500], "not a valid glTF file: not JSON ("),
    ("garbage.gltf", lambda: GARBAGE, "not a valid glTF file: it is not UTF-8 text"),
    ("array.gltf", lambda: b"[1, 2]", "not a valid glTF file: JSON without the 'asset' object"),
    ("cut.dae", lambda: good("dae")[:2000], "not a valid COLLADA file: XML error: Premature end of data"),
    ("garbage.dae", lambda: GARBAGE, "not a valid COLLADA file: XML error:"),
    ("garbage.3mf", lambda: GARBAGE, "not a valid 3MF file: it is not a zip archive, as a 3MF file is"),
    ("cut.3mf", lambda: good("3mf")[:1000], "not a valid 3MF file: it is not a zip archive"),
    ("model.3mf", lambda: zipped({"3D/3dmodel.model": b"<model><resources><object"}),
     "not a valid 3MF file: XML error:"),
    ("garbage.3dxml", lambda: GARBAGE, "not a valid 3DXML file: it is not a zip archive, as a 3DXML file is"),
    ("parts.3dxml", lambda: zipped({"x.txt": b"x"}), "not a valid 3DXML file: a part or field it needs is missing"),
    ("garbage.xaml", lambda: GARBAGE, "not a valid XAML file: XML error:"),
]


@pytest.mark.parametrize("name, make, said", CASES, ids=[c[0] for c in CASES])
def test_a_damaged_mesh_file_says_what_is_wrong_in_one_line(tmp_path, name, make, said):
    path = tmp_path / name
    path.write_bytes(make())
    with pytest.raises(SceneError) as info:
        load_scene(str(path))
    msg = str(info.value)
    assert msg.startswith(f"{path}: "), msg
    assert said in msg, msg
    why = msg[len(f"{path}: "):]
    assert "\n" not in why and "Traceback" not in why and "No module named" not in why
    assert not any(w in why for w in ("inhomogeneous", "reshape", "index", "Error:", "<string>")), why


@pytest.mark.parametrize("kind", ["obj", "off", "ply", "stl", "glb", "gltf", "dae", "3mf"])
def test_the_good_file_of_each_case_loads(tmp_path, kind):
    path = tmp_path / f"good.{kind}"
    path.write_bytes(good(kind))
    assert load_scene(str(path)).triangle_count == 80


def test_a_scene_naming_a_damaged_mesh_gives_file_line_and_the_reason(tmp_path):
    (tmp_path / "cut.ply").write_bytes(good("ply")[:500])
    (tmp_path / "s.scn").write_text("sphere -1 0 0 0 1\nmesh -1 cut.ply\n")
    with pytest.raises(SceneError) as info:
        load_scene(str(tmp_path / "s.scn"))
    msg = str(info.value)
    assert msg.startswith(f"{tmp_path / 's.scn'}:2: ") and "the file is shorter or longer than its header" in msg


def test_the_cli_reports_damaged_meshes_in_one_line_with_status_2(tmp_path):
    for name, data in (("cut.glb", good("glb")[:1000]), ("garbage.stl", GARBAGE)):
        (tmp_path / name).write_bytes(data)
        r = subprocess.run([sys.executable, "-m", "raycaster", "info", name], cwd=tmp_path, capture_output=True,
                           text=True, timeout=300)
        assert r.returncode == 2, r
        assert r.stderr.startswith(f"raycast: error: {name}: not a valid ") and r.stderr.count("\n") == 1, r.stderr
        assert os.listdir(tmp_path)  # nothing else asked
