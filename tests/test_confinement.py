"""Files a scene names (include, mesh, textures) stay inside the opened scene's folder
unless the user allows another (docs/scene-format.md, "Files a scene names"); refusals
never reveal whether an outside file exists; scene text in messages is cut and escaped."""
import os
import subprocess
import sys
import threading

import pytest

from raycaster.scenefile import SceneError, load_scene

RAYCAST = os.path.join(os.path.dirname(sys.executable), "raycast")
SPHERE = "sphere -1  0 0 0  1\n"
OFF = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
MATERIAL = "material 0 0 0  1 1 1  0 0 0  0 0 0  0 0 0  1 1 "  # + a texture name


def write(path, text):
    os.makedirs(os.path.dirname(str(path)), exist_ok=True)
    with open(path, "w") as fh:
        fh.write(text)
    return str(path)


@pytest.fixture
def tree(tmp_path):
    """``scene/`` (the opened scene's folder, with ``sub/``) beside ``outside/``, which
    holds a scene, a mesh and a secret file."""
    write(tmp_path / "outside" / "o.scn", SPHERE)
    write(tmp_path / "outside" / "o.off", OFF)
    write(tmp_path / "outside" / "secret.txt", "hunter2 the password\n")
    write(tmp_path / "scene" / "inner.scn", SPHERE)
    write(tmp_path / "scene" / "tri.off", OFF)
    os.makedirs(tmp_path / "scene" / "sub")
    return tmp_path


def refusal(path, **kw) -> str:
    with pytest.raises(SceneError) as info:
        load_scene(path, **kw)
    return str(info.value)


# ------------------------------------------------------------- outside the folder

@pytest.mark.parametrize("command, name", [
    ("include", "../outside/o.scn"),
    ("mesh -1", "../outside/o.off"),
    ("include", "sub/../../outside/o.scn"),
])
def test_a_name_leading_out_of_the_folder_is_refused_with_file_line_and_token(tree, command, name):
    scn = write(tree / "scene" / "s.scn", f"{SPHERE}\n{command} {name}\n")
    msg = refusal(scn)
    assert msg.startswith(f"{scn}:3: ") and f"'{name}'" in msg, msg
    assert "outside the scene's folder" in msg and "--allow-path DIR" in msg, msg


def test_absolute_paths_are_refused_without_reading_or_revealing_them(tree):
    for command in ("include", "mesh -1"):
        scn = write(tree / "scene" / "abs.scn", f"{command} /etc/passwd\n")
        msg = refusal(scn)
        assert "'/etc/passwd'" in msg and "outside the scene's folder" in msg, msg
        assert "root:" not in msg and "not a scene" not in msg, msg
        absent = write(tree / "scene" / "abs2.scn", f"{command} /etc/no-such-file-here\n")
        # the same words whether or not the outside file exists: nothing can be probed
        assert refusal(absent).replace("/etc/no-such-file-here", "X").replace(absent, "S") \
            == msg.replace("/etc/passwd", "X").replace(scn, "S")


def test_an_existing_and_a_missing_outside_file_get_the_same_message(tree):
    there = write(tree / "scene" / "a.scn", "include ../outside/secret.txt\n")
    absent = write(tree / "scene" / "b.scn", "include ../outside/nothere.txt\n")
    a, b = refusal(there), refusal(absent)
    assert "hunter2" not in a
    assert a.replace("secret", "N").replace(there, "S") == b.replace("nothere", "N").replace(absent, "S")


def test_symbolic_links_out_are_refused_and_links_within_are_followed(tree):
    scene = tree / "scene"
    os.symlink(tree / "outside" / "o.scn", scene / "out.scn")
    os.symlink(tree / "outside", scene / "outdir")
    os.symlink(scene / "inner.scn", scene / "sub" / "in.scn")
    os.symlink(scene / "tri.off", scene / "sub" / "in.off")
    for text, token in [("include out.scn\n", "out.scn"), ("mesh -1 outdir/o.off\n", "outdir/o.off"),
                        ("include outdir/nothere.scn\n", "outdir/nothere.scn")]:
        msg = refusal(write(scene / "s.scn", text))
        assert f"'{token}'" in msg and "outside the scene's folder" in msg, msg
    s = load_scene(write(scene / "ok.scn", "include sub/in.scn\nmesh -1 sub/in.off\n"))
    assert s.prim_kind == ["sphere", "mesh"]


def test_the_root_stays_the_opened_scenes_folder_through_includes(tree):
    scene = tree / "scene"
    # an included file in a subfolder may name files of the opened scene's folder ...
    write(scene / "sub" / "mid.scn", "include ../inner.scn\nmesh -1 ../tri.off\n")
    s = load_scene(write(scene / "top.scn", "include sub/mid.scn\n"))
    assert s.prim_kind == ["sphere", "mesh"]
    # ... but not above it
    write(scene / "sub" / "esc.scn", "\ninclude ../../outside/o.scn\n")
    msg = refusal(write(scene / "top2.scn", "include sub/esc.scn\n"))
    assert msg.startswith(f"{scene / 'sub' / 'esc.scn'}:2: ") and "outside the scene's folder" in msg, msg
    # the root is the folder of the file that was opened: opening sub/mid.scn itself narrows it
    assert "'../inner.scn'" in refusal(str(scene / "sub" / "mid.scn"))


# ------------------------------------------------------------- allowed folders

def test_the_api_widens_the_root_with_allow(tree):
    scn = write(tree / "scene" / "s.scn", "include ../outside/o.scn\nmesh -1 ../outside/o.off\n")
    refusal(scn)
    for allow in ([str(tree / "outside")], (tree / "outside",), str(tree / "outside")):
        assert load_scene(scn, allow=allow).prim_kind == ["sphere", "mesh"]
    msg = refusal(scn, allow=[str(tree / "scene" / "sub")])
    assert "outside the scene's folder and the allowed folders" in msg, msg
    with pytest.raises(ValueError, match="no such folder"):
        load_scene(scn, allow=[str(tree / "nowhere")])


def run(*argv, cwd):
    return subprocess.run([RAYCAST, *argv], cwd=str(cwd), capture_output=True, text=True, timeout=300)


def test_allow_path_on_the_command_line_for_info_and_render(tree):
    scn = write(tree / "scene" / "s.scn", "include ../outside/o.scn\nmesh -1 ../outside/o.off\n")
    refused = run("info", scn, cwd=tree)
    assert refused.returncode == 2 and refused.stdout == ""
    assert refused.stderr.count("\n") == 1 and "--allow-path DIR" in refused.stderr, refused.stderr
    info = run("info", scn, "--allow-path", "outside", cwd=tree)
    assert info.returncode == 0, info.stderr
    assert "primitives: 2" in info.stdout
    out = tree / "s.png"
    r = run("render", scn, "-o", str(out), "--width", "8", "--height", "6", "--allow-path", "scene/sub",
            "--allow-path", str(tree / "outside"), cwd=tree)
    assert r.returncode == 0 and out.is_file(), r.stderr
    bad = run("info", scn, "--allow-path", "nowhere", cwd=tree)
    assert bad.returncode == 2 and "--allow-path nowhere: no such folder" in bad.stderr


def test_the_viewer_takes_allow_path_and_uses_it_for_dropped_files(tree, monkeypatch, capsys):
    viewer = pytest.importorskip("app.viewer")
    from app.loader import SceneLoader

    scn = write(tree / "scene" / "s.scn", "include ../outside/o.scn\n")
    seen = {}

    class FakeViewer:
        def __init__(self, scene, path, **kw):
            seen.update(kw, primitives=scene.primitive_count)

        def run(self):
            return 0

        def close(self):
            pass

    monkeypatch.setattr(viewer, "Viewer", FakeViewer)
    assert viewer.main([scn]) == 2
    assert "outside the scene's folder" in capsys.readouterr().err
    assert viewer.main([scn, "--allow-path", str(tree / "outside")]) == 0
    assert seen["allow"] == (str(tree / "outside"),) and seen["primitives"] == 1
    # a file dropped on the viewer is read with the same allowed folders
    for allow, ok in [((), False), (seen["allow"], True)]:
        woken = threading.Event()
        loader = SceneLoader(wake=woken.set, allow=allow)
        loader.request(scn)
        assert woken.wait(120)
        got = loader.take()
        loader.close()
        assert (got.error is None) == ok, got.error
        if not ok:
            assert "'../outside/o.scn'" in got.error and "outside the scene's folder" in got.error


# ------------------------------------------------------------- only regular files

FIFO_CHECK = r"""
import os, sys
from raycaster.scenefile import SceneError, load_scene
for name in sys.argv[1:]:
    try:
        load_scene(name)
    except SceneError as exc:
        print(exc)
    else:
        print("loaded", name)
"""


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_a_device_or_a_folder_is_refused_without_being_opened(tree):
    scene = tree / "scene"
    os.mkfifo(scene / "fifo")
    os.mkfifo(scene / "fifo.scn")
    os.symlink("/dev/zero", scene / "zero.off")
    os.symlink("/dev/zero", scene / "zero.scn")
    files = [write(scene / "a.scn", "include fifo\n"), write(scene / "b.scn", "mesh -1 fifo\n"),
             write(scene / "c.scn", "include sub\n"), write(scene / "d.scn", "mesh -1 zero.off\n"),
             str(scene / "fifo.scn"), str(scene / "zero.scn")]
    # in a subprocess: opening a FIFO with no writer would block this test for ever
    proc = subprocess.run([sys.executable, "-c", FIFO_CHECK, *files], capture_output=True, text=True, timeout=120)
    lines = proc.stdout.splitlines()
    assert proc.returncode == 0 and len(lines) == 6, proc.stderr
    assert lines[0] == f"{files[0]}:1: included file 'fifo' is not a regular file"
    assert lines[1] == f"{files[1]}:1: mesh file 'fifo' is not a regular file"
    assert lines[2] == f"{files[2]}:1: included file 'sub' is not a regular file"
    assert lines[3].startswith(f"{files[3]}:1: mesh file 'zero.off' is outside the scene's folder")
    # the file opened itself: a FIFO, or a link to a device
    assert lines[4].startswith(f"{files[4]}: not a regular file")
    assert lines[5].startswith(f"{files[5]}: not a regular file")


# ------------------------------------------------------------- what messages echo

def test_an_include_that_is_not_a_scene_is_not_echoed(tree):
    write(tree / "scene" / "secrets.txt", "hunter2 sphere 1 2 3\n")
    scn = write(tree / "scene" / "x.scn", "\n\ninclude secrets.txt\n")
    msg = refusal(scn)
    assert msg == f"{scn}:3: included file 'secrets.txt' is not a scene file (it does not begin with a scene command)"
    # allowed on purpose, it is still not echoed
    scn = write(tree / "scene" / "y.scn", "include ../outside/secret.txt\n")
    msg = refusal(scn, allow=[str(tree / "outside")])
    assert "not a scene file" in msg and "hunter2" not in msg, msg


def test_control_characters_in_a_token_are_escaped(tree, tmp_path):
    scn = write(tree / "scene" / "esc.scn", "sphere -1 0 0 0 1\n\x1b]0;pwned\x07 1 2\n")
    msg = refusal(scn)
    assert msg == f"{scn}:2: unknown command: '\\x1b]0;pwned\\x07'"
    assert not any(ord(c) < 32 or 0x7f <= ord(c) < 0xa0 for c in msg)
    # and through the command line: nothing raw reaches the terminal
    proc = subprocess.run([RAYCAST, "info", scn], capture_output=True, timeout=300)
    assert proc.returncode == 2 and b"\x1b" not in proc.stderr and b"\x07" not in proc.stderr
    assert b"\\x1b]0;pwned\\x07" in proc.stderr
    # in a name, too (the included file's own path is shown in its errors)
    write(tree / "scene" / "odd\x1b[2J.scn", "sphere -1 0 0 0 1\nfrobnicate\u202e\n")
    msg = refusal(write(tree / "scene" / "inc.scn", "include odd\x1b[2J.scn\n"))
    assert "\x1b" not in msg and "\u202e" not in msg and "odd\\x1b[2J.scn" in msg and "\\u202e" in msg, msg


def test_a_long_token_is_cut(tree):
    long = "x" * 5000
    msg = refusal(write(tree / "scene" / "long.scn", f"{long} 1 2 3\n"))
    shown = msg.split("unknown command: ", 1)[1]
    assert shown == "'" + "x" * 39 + "…'"
    msg = refusal(write(tree / "scene" / "long2.scn", f"include ../{long}\n"))
    assert len(msg) < 300 and "…'" in msg and "outside the scene's folder" in msg
    # a cut never splits an escape
    msg = refusal(write(tree / "scene" / "long3.scn", "y" * 37 + "\x1b" * 5 + "\n"))
    assert msg.endswith("'" + "y" * 37 + "…'"), msg


# ------------------------------------------------------------- textures

def test_a_texture_outside_is_a_notice_that_reveals_nothing_and_is_not_kept(tree):
    scene = tree / "scene"
    write(scene / "inside.png", "not really a png")
    s = load_scene(write(scene / "t.scn", f"{MATERIAL}/etc/hostname\n{MATERIAL}../outside/none.png\n"
                                         f"{MATERIAL}inside.png\n{MATERIAL}sub\n{MATERIAL}missing.png\n{SPHERE}"))
    notes = s.notices
    assert [m.texture for m in s.materials[:2]] == [None, None]  # refused: never to be read
    assert s.materials[2].texture == os.path.join(str(scene), "inside.png")
    assert s.materials[4].texture == os.path.join(str(scene), "missing.png")  # missing: a notice, kept
    outside = [n for n in notes if "outside the scene's folder" in n]
    assert len(outside) == 2 and all("not read" in n and "--allow-path DIR" in n for n in outside)
    assert outside[0].replace("/etc/hostname", "X").replace(":1:", ":L:") \
        == outside[1].replace("../outside/none.png", "X").replace(":2:", ":L:")
    assert any(":4: texture file 'sub' is not a regular file" in n for n in notes)
    assert any(":5: texture file 'missing.png' not found" in n for n in notes)
    assert load_scene(str(scene / "t.scn"), allow=["/etc", str(tree / "outside")]).materials[0].texture \
        == "/etc/hostname"


def test_an_include_cycle_through_a_link_is_caught(tree):
    scene = tree / "scene"
    write(scene / "a.scn", "include sub/b.scn\n")
    os.symlink(scene / "a.scn", scene / "sub" / "b.scn")
    msg = refusal(str(scene / "a.scn"))
    assert "include cycle" in msg, msg


# ------------------------------------------------- files that a mesh file names itself

def gltf_with_buffer(folder, uri: str) -> str:
    """A one-triangle .gltf in ``folder`` whose one buffer has the URI ``uri`` (the
    buffer's bytes written where ``uri`` leads from ``folder``, when that is a path)."""
    import json
    import struct

    data = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<3H", 0, 1, 2) + b"\0\0"
    doc = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"uri": uri, "byteLength": len(data)}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36},
                        {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                       "min": [0, 0, 0], "max": [1, 1, 0]},
                      {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}],
    }
    os.makedirs(folder, exist_ok=True)
    target = os.path.normpath(os.path.join(folder, uri))
    if not os.path.exists(target) and not os.path.islink(target):
        os.makedirs(os.path.dirname(target), exist_ok=True)
        with open(target, "wb") as fh:
            fh.write(data)
    path = os.path.join(folder, "m.gltf")
    with open(path, "w") as fh:
        json.dump(doc, fh)
    return path


def test_a_mesh_named_by_a_scene_may_name_files_anywhere_under_the_scenes_folder(tree):
    gltf_with_buffer(tree / "scene" / "sub", "../buffers/m.bin")  # inside the scene's folder
    scn = write(tree / "scene" / "s.scn", "mesh -1 sub/m.gltf\n")
    assert load_scene(scn).triangle_count == 1


def test_a_gltf_buffer_inside_the_root_is_read(tree):
    path = gltf_with_buffer(tree / "scene" / "sub", "../buffers/m.bin")
    gltf_with_buffer(tree / "scene" / "beside", "m.bin")
    assert load_scene(write(tree / "scene" / "s.scn", "mesh -1 beside/m.gltf\n")).triangle_count == 1
    from raycaster.meshfiles import load_mesh_file

    # the mesh on its own: its own folder is the root, so ../buffers is outside
    with pytest.raises(ValueError, match=r"m.gltf: referenced file '../buffers/m.bin' is outside the scene's folder"):
        load_mesh_file(path)
    # the reader's root (the opened scene's folder) lets it through
    assert len(load_mesh_file(path, root=str(tree / "scene"))[1]) == 1


def test_a_gltf_buffer_outside_is_refused_naming_the_mesh_and_the_uri(tree):
    gltf_with_buffer(tree / "scene", "../outside/m.bin")
    scn = write(tree / "scene" / "s.scn", "mesh -1 m.gltf\n")
    msg = refusal(scn)
    assert msg.startswith(f"{scn}:1: ") and "m.gltf" in msg, msg
    assert "referenced file '../outside/m.bin' is outside the scene's folder" in msg, msg
    assert "--allow-path DIR" in msg and "\n" not in msg
    # an allowed folder lets it through, on the command line as in the API
    from raycaster.meshfiles import load_mesh_file

    path = str(tree / "scene" / "m.gltf")
    assert len(load_mesh_file(path, allowed=[str(tree / "outside")])[1]) == 1
    # a missing buffer is said to be missing, an absolute one refused like a relative one
    os.remove(tree / "outside" / "m.bin")
    with pytest.raises(ValueError, match="outside the scene's folder"):
        load_mesh_file(path)  # the same words whether or not the outside file exists
    gltf_with_buffer(tree / "scene" / "gone", "nothing.bin")
    os.remove(tree / "scene" / "gone" / "nothing.bin")
    with pytest.raises(ValueError, match=r"referenced file 'nothing.bin' not found"):
        load_mesh_file(str(tree / "scene" / "gone" / "m.gltf"))


def test_a_gltf_buffer_through_a_link_out_or_on_a_device_is_refused(tree):
    from raycaster.meshfiles import load_mesh_file

    os.symlink(tree / "outside" / "secret.txt", tree / "scene" / "link.bin")
    path = gltf_with_buffer(tree / "scene", "link.bin")
    with pytest.raises(ValueError, match="referenced file 'link.bin' is outside the scene's folder"):
        load_mesh_file(path)
    if hasattr(os, "mkfifo"):
        os.mkfifo(tree / "scene" / "sub" / "fifo.bin")
        path = gltf_with_buffer(tree / "scene" / "sub", "fifo.bin")
        with pytest.raises(ValueError, match="referenced file 'fifo.bin' is not a regular file"):
            load_mesh_file(path)  # refused from its stat: opening it would block


def test_an_obj_material_file_outside_is_a_warning_and_never_read(tree, monkeypatch):
    import builtins

    write(tree / "outside" / "m.mtl", "newmtl red\nKd 1 0 0\n")
    write(tree / "scene" / "m.obj", "mtllib ../outside/m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\n")
    opened = []
    real_open = builtins.open
    monkeypatch.setattr(builtins, "open", lambda f, *a, **k: opened.append(str(f)) or real_open(f, *a, **k))
    with pytest.warns(UserWarning, match=r"m.obj: referenced file '../outside/m.mtl' is outside the scene's "
                                         r"folder .*: not read"):
        scene = load_scene(str(tree / "scene" / "m.obj"))
    assert scene.triangle_count == 1
    assert not any("outside" in f for f in opened), opened
    # a material file beside the mesh is read as before (and nothing is said)
    write(tree / "scene" / "m.obj", "mtllib ok.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\n")
    write(tree / "scene" / "ok.mtl", "newmtl red\nKd 1 0 0\n")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load_scene(str(tree / "scene" / "m.obj")).triangle_count == 1
    assert str(tree / "scene" / "ok.mtl") in opened


def test_the_cli_prints_a_refused_material_as_one_warning(tree):
    write(tree / "scene" / "m.obj", "mtllib /etc/passwd\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    r = run("info", "m.obj", cwd=tree / "scene")
    assert r.returncode == 0, r.stderr
    assert r.stderr.count("raycast: warning: m.obj: referenced file '/etc/passwd' is outside") == 1, r.stderr
