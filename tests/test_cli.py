import ast
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from PIL import Image

import raycaster
from raycaster.cli import main

SCN = """
camera 0 0 5  0 0 -1  0 1 0  0.4  0.01 100
material 0 0 0  0.5 0.25 1  0 0 0  0 0 0  0 0 0  10 1 0
sphere 0  0 0 0  1
"""


@pytest.fixture
def scn(tmp_path):
    p = tmp_path / "one.scn"
    p.write_text(SCN)
    return str(p)


@pytest.fixture
def mesh_file(tmp_path):
    p = tmp_path / "box.stl"
    trimesh.creation.box(extents=(1, 2, 3)).export(p)
    return str(p)


def test_render_png_and_npy(scn, tmp_path):
    out = tmp_path / "a.png"
    assert main(["render", scn, "-o", str(out), "--width", "40", "--height", "30", "--mode", "flat"]) == 0
    img = np.asarray(Image.open(out))
    assert img.shape == (30, 40, 3) and img.dtype == np.uint8
    assert tuple(img[15, 20]) == (128, 64, 255)  # rint(255·kd), round half to even: 127.5 -> 128
    npy = tmp_path / "t.npy"
    assert main(["render", scn, "-o", str(npy), "--width", "40", "--height", "30", "--mode", "depth"]) == 0
    t = np.load(npy)
    assert t.shape == (30, 40) and t.dtype == np.float64
    assert np.isinf(t[0, 0]) and abs(t[15, 20] - (math.hypot(5, 0) - 1)) < 0.01
    ids = tmp_path / "i.npy"
    assert main(["render", scn, "-o", str(ids), "--width", "40", "--height", "30", "--mode", "ids"]) == 0
    a = np.load(ids)
    assert a.dtype == np.int32 and a[0, 0] == -1 and a[15, 20] == 0


def test_an_explicit_output_is_replaced(scn, tmp_path):
    out = tmp_path / "a.png"
    out.write_bytes(b"old")
    assert main(["render", scn, "-o", str(out), "--width", "8", "--height", "8"]) == 0
    assert Image.open(out).size == (8, 8)


def test_camera_overrides_replace_only_their_field(scn, tmp_path):
    scene = raycaster.load_scene(scn)
    base = scene.camera
    for args, field, value in [
        (["--eye=-2,0,5"], "eye", (-2, 0, 5)),
        (["--eye", "-2,0,5"], "eye", (-2, 0, 5)),
        (["--towards", "0.1,0,-1"], "towards", np.array([0.1, 0, -1]) / np.linalg.norm([0.1, 0, -1])),
        (["--half-angle", "30"], "half_angle", math.radians(30)),
    ]:
        out = tmp_path / "t.npy"
        assert main(["render", scn, "-o", str(out), "--width", "20", "--height", "10", "--mode", "depth"] + args) == 0
        t = np.load(out)
        cam = base.replace(**{field: value})
        # the expected image, from the camera built by hand
        ref = raycaster.render(scene, cam, 20, 10, "depth").t
        np.testing.assert_array_equal(t, ref)
        assert not np.array_equal(t, raycaster.render(scene, base, 20, 10, "depth").t)


def test_bare_mesh_gets_the_default_camera_and_headlight(mesh_file, tmp_path):
    scene = raycaster.load_scene(mesh_file)
    assert scene.camera is None and scene.has_headlight and np.allclose(scene.ambient, 0.3)
    assert scene.triangle_count == 12
    out = tmp_path / "m.npy"
    assert main(["render", mesh_file, "-o", str(out), "--width", "32", "--height", "24", "--mode", "ids"]) == 0
    ids = np.load(out)
    assert (ids == 0).sum() > 50 and ids[0, 0] == -1


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "raycaster", *args], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("args,needle", [
    (["render", "/no/such.scn", "-o", "x.png"], "/no/such.scn"),
    (["render", "{scn}", "-o", "{tmp}/x.png", "--eye", "1,2"], "--eye"),
    (["render", "{scn}", "-o", "{tmp}/x.png", "--half-angle", "95"], "half-angle"),
    (["render", "{scn}", "-o", "{tmp}/x.bmp"], "x.bmp"),
    (["render", "{scn}", "-o", "{tmp}/x.png", "--width", "0"], "width"),
    (["render", "{bad}", "-o", "{tmp}/x.png"], "bad.obj"),
    (["info", "{badscn}"], "bad.scn:3"),
])
def test_errors_are_one_line_and_exit_2(args, needle, scn, tmp_path):
    bad = tmp_path / "bad.obj"
    bad.write_text("this is not a mesh\n")
    badscn = tmp_path / "bad.scn"
    badscn.write_text("camera 0 0 5  0 0 -1  0 1 0  0.4  0.01 100\n\nsphere 0 0 0 0 1\n")
    args = [a.format(scn=scn, tmp=tmp_path, bad=bad, badscn=badscn) for a in args]
    r = run_cli(*args)
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_info_prints_what_was_loaded(scn):
    r = run_cli("info", scn)
    assert r.returncode == 0
    assert "primitives: 1 (1 sphere)" in r.stdout
    assert "22.9183 deg" in r.stdout and "0.4 rad" in r.stdout


def test_default_scene_renders_without_input(tmp_path):
    out = tmp_path / "d.png"
    assert main(["render", "-o", str(out), "--width", "32", "--height", "24"]) == 0
    assert Image.open(out).size == (32, 24)


GUI_MODULES = ("app", "moderngl", "glfw", "imgui_bundle")


def modules_loaded_by(code: str) -> set[str]:
    """Run ``code`` in a fresh Python; the names in its sys.modules at the end."""
    probe = "\nimport sys\nprint(repr(sorted(sys.modules)))\n"
    r = subprocess.run([sys.executable, "-c", code + probe], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return set(ast.literal_eval(r.stdout.strip().splitlines()[-1]))


def test_raycast_script_hands_render_to_the_core(scn, tmp_path):
    """``raycast render`` through the console script renders without loading the
    viewer or the GL stack."""
    out = tmp_path / "s.png"
    code = ("from app.cli import main\n"
            f"assert main(['render', {scn!r}, '-o', {str(out)!r}, '--width', '8', '--height', '8']) == 0\n")
    loaded = modules_loaded_by(code)
    assert Image.open(out).size == (8, 8)
    assert "app.cli" in loaded and "app.viewer" not in loaded
    assert not {m.split(".")[0] for m in loaded} & {"moderngl", "glfw", "imgui_bundle"}


@pytest.mark.parametrize("extra", ["", "import glfw\n"], ids=["core", "a GL import added"])
def test_core_never_imports_the_gl_stack(extra, tmp_path):
    """A fresh process imports the core, renders, and runs ``raycast render`` through
    raycaster.cli: no module of the viewer (``app``) or the GL stack may be loaded. The
    second case adds such an import on purpose: the same check must see it."""
    out = tmp_path / "x.png"
    code = ("import raycaster, raycaster.cli\n"
            f"{extra}"
            "scene = raycaster.load_scene(raycaster.cli.default_scene_path())\n"
            "raycaster.render(scene, scene.camera_or_default(16, 12), 16, 12)\n"
            f"assert raycaster.cli.main(['render', '-o', {str(out)!r}, '--width', '16', '--height', '12']) == 0\n")
    loaded = {m.split(".")[0] for m in modules_loaded_by(code)} & set(GUI_MODULES)
    assert Image.open(out).size == (16, 12)
    assert loaded == ({"glfw"} if extra else set()), loaded


def _corrupt_files(folder):
    """A broken file of every mesh format the reader accepts: garbage where text or a
    header is expected, and for the zipped formats a zip with a broken member."""
    import struct
    import zipfile

    from raycaster.scenefile import MESH_SUFFIXES

    files = {}
    for suffix in MESH_SUFFIXES:
        p = folder / f"broken{suffix}"
        p.write_bytes(b"garbage \x00\xff\x01 \xe9 not a mesh\n")
        files[suffix] = p
    extra = {
        "short.obj": b"v 1 2\nf 1 2 3\n",
        "latin1.off": "OFF\n3 1 0\n0 0 0\n1 0 0\n# caf\xe9\n".encode("latin-1"),
        "truncated.ply": b"ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\n"
                         b"end_header\n\x00",
        "truncated.glb": b"glTF" + struct.pack("<II", 2, 1000) + b"\x00" * 20,
    }
    for name, data in extra.items():
        (folder / name).write_bytes(data)
        files[name] = folder / name
    for name, member in (("member.3mf", "3D/3dmodel.model"), ("member.3dxml", "Manifest.xml")):
        with zipfile.ZipFile(folder / name, "w") as z:
            z.writestr(member, "<model><unclosed")
        files[name] = folder / name
    return files


def test_corrupt_meshes_of_every_format_name_the_file_and_the_real_reason(tmp_path, capsys):
    # Not "No module named 'charset_normalizer'" (or networkx, lxml, collada): the
    # packages trimesh needs for these formats are dependencies.
    for key, path in _corrupt_files(tmp_path).items():
        assert main(["info", str(path)]) == 2, key
        err = capsys.readouterr().err
        line, = err.strip().splitlines()
        assert str(path) in line, line
        assert "No module named" not in line and "pip install" not in line, line
        reason = line.split(str(path), 1)[1].lstrip(": ")
        assert sum(c.isalpha() for c in reason) >= 8, line  # a reason, not an empty or bare message


@pytest.mark.parametrize("module", ["charset_normalizer", "networkx", "lxml.etree", "collada"])
def test_the_mesh_formats_packages_are_installed(module):
    # declared in pyproject.toml's dependencies for trimesh's .obj/.off/.stl text, .3mf,
    # .3dxml, .xaml and .dae readers
    __import__(module)


def test_a_scene_path_that_is_not_utf8_renders_and_is_described(tmp_path):
    # A Linux file name can be any bytes; Python holds the undecodable ones as surrogate
    # escapes, which UTF-8 output and PNG text cannot carry: they are written as \xNN.
    folder = os.fsencode(str(tmp_path))
    scn = os.path.join(folder, b"sc\xffene.scn")
    with open(scn, "w") as f:
        f.write(SCN)
    out = os.path.join(folder, b"out\xfe.png")
    script = [sys.executable, "-m", "raycaster"]
    r = subprocess.run(script + [b"info", scn], capture_output=True, timeout=120)
    assert r.returncode == 0 and b"materials: 1" in r.stdout, r
    assert b"Traceback" not in r.stderr
    r = subprocess.run(script + [b"render", scn, b"-o", out, b"--width", b"40", b"--height", b"30"],
                       capture_output=True, timeout=120)
    assert r.returncode == 0, r.stderr.decode(errors="replace")
    im = Image.open(os.fsdecode(out))
    assert im.size == (40, 30)
    assert im.text["raycast:scene"] == os.path.join(str(tmp_path), "sc\\xffene.scn")
    for bad in ([b"info", os.path.join(folder, b"missing\xfd.scn")],
                [b"render", scn, b"-o", os.path.join(folder, b"no\xfc", b"x.png")]):
        r = subprocess.run(script + bad, capture_output=True, timeout=120)
        err = r.stderr.decode("utf-8")  # valid UTF-8: the bad byte is escaped, never raw
        assert r.returncode == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
        assert "missing" in err or "no\\xfc" in err, err
