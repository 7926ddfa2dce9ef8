"""The .scn reader (../shared/SCN-FORMAT.md): every command, every default, every
error with its file, line and token, includes, groups, and the COS 426 corpus."""
import math
import os
import re

import numpy as np
import pytest
import trimesh

from raycaster import render
from raycaster.scenefile import SceneError, load_scene
from raycaster.shading import MODES

CAMERA = "camera 0 0 10  0 0 -2  0 3 0  0.5  0.1 50\n"


def write(path, text):
    os.makedirs(os.path.dirname(str(path)), exist_ok=True)
    with open(path, "w") as fh:
        fh.write(text)
    return str(path)


def load_text(tmp_path, text, name="s.scn"):
    return load_scene(write(tmp_path / name, text))


def shape(scene, k):
    """Primitive k back in world coordinates (the scene stores them centred)."""
    return scene.shapes[list(scene.shape_ids).index(k)].shifted(scene.centre)


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


# ------------------------------------------------------------- commands

def test_camera_background_ambient_and_later_ones_replace_earlier(tmp_path):
    s = load_text(tmp_path, "camera 1 2 3  0 0 -1  0 1 0  0.3  1 2\n" + CAMERA
                  + "background 0.1 0.2 0.3\nbackground .4 .5 .6\nambient 1e-1 2E-1 +0.3\n")
    cam = s.camera
    np.testing.assert_array_equal(cam.eye, [0, 0, 10])
    np.testing.assert_allclose(cam.towards, [0, 0, -1])  # normalised on read
    np.testing.assert_allclose(cam.up, [0, 1, 0])
    assert cam.half_angle == 0.5 and s.near_far == (0.1, 50)
    np.testing.assert_array_equal(s.background, [0.4, 0.5, 0.6])
    np.testing.assert_allclose(s.ambient, [0.1, 0.2, 0.3])


def test_material_reads_all_eighteen_tokens_and_notices_unrendered_fields(tmp_path):
    write(tmp_path / "tex.png", "not really a png")
    s = load_text(tmp_path, "material .1 .2 .3  .4 .5 .6  .7 .8 .9  .25 .5 .75  .01 .02 .03  42 1.5 tex.png\n"
                  "material 0 0 0  1 1 1  0 0 0  0 0 0  0 0 0  1 1 missing.jpg\n"
                  "sphere 0  0 0 0 1\nsphere 1  3 0 0 1\n")
    m = s.materials[0]
    np.testing.assert_array_equal(m.ka, [.1, .2, .3])
    np.testing.assert_array_equal(m.kd, [.4, .5, .6])
    np.testing.assert_array_equal(m.ks, [.7, .8, .9])
    np.testing.assert_array_equal(m.kt, [.25, .5, .75])
    np.testing.assert_array_equal(m.e, [.01, .02, .03])
    assert m.n == 42 and m.ir == 1.5
    assert m.texture == os.path.join(str(tmp_path), "tex.png")
    assert list(s.prim_material) == [0, 1]
    notes = "\n".join(s.notices)
    assert notes.count("kt") == 1 and "textures are read but not rendered" not in notes
    assert "missing.jpg" in notes and "not found" in notes  # a notice, not an error


def test_lights_of_every_kind_with_normalised_directions(tmp_path):
    s = load_text(tmp_path, "dir_light 1 0.5 0.25  0 -2 0\n"
                  "point_light .3 .3 .3  1 2 3  1 .5 .25\n"
                  "spot_light 1 1 1  0 5 0  0 -3 0  1 0 .1  0.4 2\n"
                  "area_light .2 .2 .2  0 4 0  0 0 -5  0.75  1 0 0\n")
    d, p, sp, a = s.lights
    assert (d.kind, p.kind, sp.kind, a.kind) == ("directional", "point", "spot", "area")
    np.testing.assert_array_equal(d.color, [1, 0.5, 0.25])
    np.testing.assert_allclose(d.direction, [0, -1, 0])
    np.testing.assert_array_equal(p.position, [1, 2, 3])
    assert p.attenuation == (1.0, 0.5, 0.25)
    np.testing.assert_allclose(sp.direction, [0, -1, 0])
    assert sp.attenuation == (1.0, 0.0, 0.1) and sp.cutoff == 0.4 and sp.dropoff == 2
    np.testing.assert_allclose(a.direction, [0, 0, -1])
    assert a.radius == 0.75 and a.attenuation == (1.0, 0.0, 0.0)
    np.testing.assert_array_equal(a.position, [0, 4, 0])


def test_every_primitive_command_with_c_style_numbers_spanning_lines(tmp_path):
    s = load_text(tmp_path, CAMERA + """material 0 0 0  1 0 0  0 0 0  0 0 0  0 0 0  1 1 0
sphere 0  -.5 +1 1e-3
          0.25
box 0   1 2 3    -1 -2 -3   # corners in any order
cylinder 0  0 1 0  .5 2
cone 0  0 -1 0  1.5 3
ellipsoid 0  1 1 1  1 2 3
plane 0  0 -5 0  0 3 0
tri 0  0 0 0  1 0 0  0 1 0
polygon 0 4  0 0 0  2 0 0
             2 2 0  0 2 0
line 0  0 0 0  1 1 1
""")
    assert s.prim_kind == ["sphere", "box", "cylinder", "cone", "ellipsoid", "plane", "tri", "polygon"]
    sp = shape(s, 0)
    np.testing.assert_allclose(sp.center, [-0.5, 1.0, 0.001], atol=1e-12)
    assert sp.radius == 0.25
    bx = shape(s, 1)
    np.testing.assert_allclose(bx.lo, [-1, -2, -3]), np.testing.assert_allclose(bx.hi, [1, 2, 3])
    cy = shape(s, 2)
    np.testing.assert_allclose(cy.center, [0, 1, 0], atol=1e-12)
    assert (cy.radius, cy.height) == (0.5, 2)
    co = shape(s, 3)
    assert (co.radius, co.height) == (1.5, 3)
    el = shape(s, 4)
    np.testing.assert_array_equal(el.radii, [1, 2, 3])
    pl = shape(s, 5)
    np.testing.assert_allclose(pl.n, [0, 1, 0])
    tr = shape(s, 6)
    np.testing.assert_allclose(tr.v, [[0, 0, 0], [1, 0, 0], [0, 1, 0]], atol=1e-12)
    po = shape(s, 7)
    np.testing.assert_allclose(po.vertices, [[0, 0, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0]], atol=1e-12)
    np.testing.assert_allclose(po.n, [0, 0, 1])
    assert s.primitive_count == 8  # the line takes no id
    assert len(s.lines) == 1
    np.testing.assert_array_equal(s.lines[0], [[0, 0, 0], [1, 1, 1]])
    # bounds cover the finite primitives, not the plane nor the line
    lo, hi = s.bounds()
    np.testing.assert_allclose(lo, [-1.5, -2.5, -3]), np.testing.assert_allclose(hi, [2, 3, 4])


def test_mesh_path_is_relative_to_the_scene_file_and_ids_follow_file_order(tmp_path):
    cube = trimesh.creation.box(extents=(1, 1, 1))
    os.makedirs(tmp_path / "sub" / "m")
    cube.export(str(tmp_path / "sub" / "m" / "cube.off"))
    s = load_scene(write(tmp_path / "sub" / "scene.scn",
                         "sphere -1 0 0 -3 0.5\nmesh -1 m/cube.off\nsphere -1 3 0 0 0.5\n"))
    assert s.prim_kind == ["sphere", "mesh", "sphere"]
    assert list(s.mesh_ids) == [1] and list(s.shape_ids) == [0, 2]
    assert s.triangle_count == 12


# ------------------------------------------------------------- defaults

def test_defaults_without_camera_lights_or_materials(tmp_path):
    s = load_text(tmp_path, "sphere -1  1 2 3  2\nbox -1  -1 0 0  0 1 1\nplane -1 0 -10 0 0 1 0\n")
    np.testing.assert_array_equal(s.background, [0, 0, 0])
    np.testing.assert_array_equal(s.ambient, [0, 0, 0])
    m = s.material_of(0)
    np.testing.assert_array_equal(m.ka, [.2] * 3), np.testing.assert_array_equal(m.kd, [.5] * 3)
    np.testing.assert_array_equal(m.ks, [.5] * 3), np.testing.assert_array_equal(m.kt, [0] * 3)
    np.testing.assert_array_equal(m.e, [0] * 3)
    assert m.n == 10 and m.ir == 1
    # the bounding box of the sphere and the box (not the plane)
    lo, hi = np.array([-1.0, 0, 0]), np.array([3.0, 4, 5])
    np.testing.assert_array_equal(s.bounds()[0], lo), np.testing.assert_array_equal(s.bounds()[1], hi)
    r = 0.5 * np.linalg.norm(hi - lo)
    cam = s.camera
    np.testing.assert_allclose(cam.eye, 0.5 * (lo + hi) + [0, 0, 3 * r])
    np.testing.assert_array_equal(cam.towards, [0, 0, -1])
    np.testing.assert_array_equal(cam.up, [0, 1, 0])
    assert cam.half_angle == 0.25
    np.testing.assert_allclose(s.near_far, (0.01 * r, 100 * r))
    kinds = [(light.kind, tuple(light.color), tuple(light.direction)) for light in s.lights]
    assert kinds == [("directional", (1, 1, 1), tuple(unit([-3, -4, -5]))),
                     ("directional", (.5, .5, .5), tuple(unit([3, 2, 3])))]


def test_a_mesh_file_on_its_own_has_its_material_a_headlight_and_ambient(tmp_path):
    path = str(tmp_path / "part.stl")
    trimesh.creation.box(extents=(1, 2, 3)).export(path)
    s = load_scene(path)
    assert s.prim_kind == ["mesh"] and s.camera is None
    np.testing.assert_array_equal(s.ambient, [0.3, 0.3, 0.3])
    (light,) = s.lights
    assert light.kind == "directional" and light.follows_camera and not light.casts_shadows
    np.testing.assert_array_equal(light.color, [1, 1, 1])
    m = s.material_of(0)
    np.testing.assert_array_equal(m.kd, [.6] * 3), np.testing.assert_array_equal(m.ka, [.4] * 3)
    np.testing.assert_array_equal(m.ks, [.2] * 3)
    assert m.n == 20


def test_nothing_finite_gives_the_unit_box(tmp_path):
    s = load_text(tmp_path, "plane -1 0 0 0 0 1 0\nline -1 5 5 5 9 9 9\n")
    np.testing.assert_array_equal(s.bounds()[0], [-1, -1, -1])
    np.testing.assert_array_equal(s.bounds()[1], [1, 1, 1])
    np.testing.assert_allclose(s.camera.eye, [0, 0, 3 * math.sqrt(3)])
    empty = load_text(tmp_path, "# nothing at all\n", "empty.scn")
    assert empty.primitive_count == 0 and len(empty.lights) == 2


# ------------------------------------------------------ groups, includes

def test_nested_groups_compose_and_materials_inherit(tmp_path):
    s = load_text(tmp_path, """
material 0 0 0  1 0 0  0 0 0  0 0 0  0 0 0  1 1 0
material 0 0 0  0 1 0  0 0 0  0 0 0  0 0 0  1 1 0
sphere -1  0 0 0 1          # top level: the default material
begin 1   1 0 0 10   0 1 0 0   0 0 1 0   0 0 0 1
  sphere -1  0 0 0 1        # the group's material (1)
  begin -1   2 0 0 0   0 2 0 5   0 0 2 0   0 0 0 1
    sphere -1  1 0 0 1      # inherits 1 through two groups; at x = 10 + 2·1, y = 5, radius 2
    tri 0  0 0 0  1 0 0  0 1 0
    polygon 0 3  0 0 0  1 0 0  0 1 0
  end
  sphere 0  0 0 0 1
end
sphere -1  0 -3 0 1
""")
    assert list(s.prim_material) == [2, 1, 1, 0, 0, 0, 2]  # 2 = the default material
    lo, hi = s.shapes[2].shifted(s.centre).bounds()
    np.testing.assert_allclose(lo, [10, 3, -2]), np.testing.assert_allclose(hi, [14, 7, 2])
    tri = shape(s, 3)
    np.testing.assert_allclose(tri.v, [[10, 5, 0], [12, 5, 0], [10, 7, 0]], atol=1e-12)
    poly = shape(s, 4)
    np.testing.assert_allclose(poly.vertices, tri.v, atol=1e-12)
    # the group transform does not move the sphere after 'end'
    np.testing.assert_allclose(shape(s, 6).center, [0, -3, 0], atol=1e-12)


def test_group_transform_applies_to_meshes_not_to_lights_or_camera(tmp_path):
    trimesh.creation.box(extents=(2, 2, 2)).export(str(tmp_path / "cube.obj"))
    s = load_text(tmp_path, CAMERA + "begin -1  1 0 0 5  0 1 0 0  0 0 1 0  0 0 0 1\n"
                  "point_light 1 1 1  0 0 0  1 0 0\nmesh -1 cube.obj\nend\n")
    np.testing.assert_array_equal(s.lights[0].position, [0, 0, 0])
    np.testing.assert_array_equal(s.camera.eye, [0, 0, 10])
    lo, hi = s.bounds()
    np.testing.assert_allclose(lo, [4, -1, -1]), np.testing.assert_allclose(hi, [6, 1, 1])


def test_include_is_relative_numbers_its_own_materials_and_joins_the_group(tmp_path):
    write(tmp_path / "parts" / "part.scn",
          "material 0 0 0  0 0 1  0 0 0  0 0 0  0 0 0  1 1 0\n"
          "sphere 0  0 0 0 1\nsphere -1  0 3 0 1\ninclude deeper/leaf.scn\n")
    write(tmp_path / "parts" / "deeper" / "leaf.scn", "box -1  0 0 0  1 1 1\nmesh -1 tet.off\n")
    trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
                    process=False).export(str(tmp_path / "parts" / "deeper" / "tet.off"))
    s = load_text(tmp_path, """
material 0 0 0  1 0 0  0 0 0  0 0 0  0 0 0  1 1 0
material 0 0 0  0 1 0  0 0 0  0 0 0  0 0 0  1 1 0
sphere 0  -5 0 0 1
begin 1   1 0 0 0   0 1 0 0   0 0 1 20   0 0 0 1
  include parts/part.scn
end
sphere 1  5 0 0 1
""")
    assert s.prim_kind == ["sphere", "sphere", "sphere", "box", "mesh", "sphere"]  # meshes beside their file
    # the included file's material 0 is its own (blue), -1 is the enclosing group's (1)
    np.testing.assert_array_equal(s.material_of(1).kd, [0, 0, 1])
    assert list(s.prim_material) == [0, 2, 1, 1, 1, 1]
    np.testing.assert_allclose(np.array(shape(s, 1).bounds()), [[-1, -1, 19], [1, 1, 21]], atol=1e-12)
    b = shape(s, 3)
    np.testing.assert_allclose(b.bounds()[0], [0, 0, 20], atol=1e-12)
    lo, hi = s.meshes[0].shifted(s.centre).bounds()  # the group moves the included mesh too
    np.testing.assert_allclose(lo, [0, 0, 20], atol=1e-12), np.testing.assert_allclose(hi, [1, 1, 21], atol=1e-12)


# ---------------------------------------------------------------- errors

ERRORS = [
    # (file text, line, token, words of the message)
    ("sphere -1 0 0 0 1\n\nfrobnicate 1 2 3\n", 3, "frobnicate", "unknown command"),
    ("sphere -1 0 0\n  0\n", 1, "sphere", "missing"),
    ("sphere -1 0 0 0\nsphere -1 0 0 0 1\n", 2, "sphere", "too few numbers"),
    ("box -1 0 0 0\n 1 x1 1\n", 2, "x1", "non-number"),
    ("material 0 0 0 1 1 1 0 0 0 0 0 0 0 0 0 1 1 0\nsphere 1 0 0 0 1\n", 2, "1", "material index 1 does not exist"),
    ("sphere -2 0 0 0 1\n", 1, "-2", "material index -2 does not exist"),
    ("sphere 0.5 0 0 0 1\n", 1, "0.5", "integer"),
    ("camera 0 0 5 0 0 -1 0 1 0 1e999 1 2\n", 1, "1e999", "finite"),
    ("camera 0 0 5 0 0 -1 0 1 0 inf 1 2\n", 1, "inf", "non-number"),
    ("sphere -1 0 0 0 1_0\n", 1, "1_0", "non-number"),
    ("sphere nan 0 0 0 1\n", 1, "nan", "non-number"),
    ("sphere 1e999 0 0 0 1\n", 1, "1e999", "non-number"),
    ("\nmesh -1 nowhere.off\n", 2, "nowhere.off", "cannot load mesh"),
    ("include missing.scn\n", 1, "missing.scn", "not found"),
    ("sphere -1 0 0 0 1\nend\n", 2, "end", "without a matching 'begin'"),
    ("begin -1 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n sphere -1 0 0 0 1\n", 1, "begin", "without a matching 'end'"),
    ("polygon -1 2 0 0 0 1 0 0\n", 1, "2", "at least 3"),
    ("\nbegin -1 1 0 0 0 0 1 0 0 0 0 1 0 0 0.5 0 1\nend\n", 2, "begin", "last row must be 0 0 0 1"),
    ("begin -1 1 0 0 0 0 0 0 0 0 0 1 0 0 0 0 1\nsphere -1 0 0 0 1\nend\n", 1, "begin", "singular"),
    ("polygon -1 3 0 0 0 1 1 1 2 2 2\n", 1, "polygon", "degenerate"),
    ("polygon -1 4\n 0 0 0 1 0 0 1 1 1 0 1 0\n", 1, "polygon", "not planar"),
    ("box -1 0 0 0 1 0 1\n", 1, "box", "zero extent"),
    ("sphere -1 0 0 0 -1\n", 1, "sphere", "positive radius"),
    ("cylinder -1 0 0 0 1 0\n", 1, "cylinder", "height"),
    ("cone -1 0 0 0 0 1\n", 1, "cone", "radius"),
    ("ellipsoid -1 0 0 0 1 1 -1\n", 1, "ellipsoid", "positive radii"),
    ("dir_light 1 1 1 0 0 0\n", 1, "dir_light", "zero"),
    ("material 1 1 1\n", 1, "material", "missing"),
]


@pytest.mark.parametrize("text,line,token,words", ERRORS, ids=[e[3] for e in ERRORS])
def test_errors_name_file_line_and_token(tmp_path, text, line, token, words):
    path = write(tmp_path / "bad.scn", text)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}:{line}:"), msg
    assert f"'{token}'" in msg, msg
    assert words in msg, msg
    assert "\n" not in msg


def test_errors_in_included_files_name_that_file_and_cycles_are_caught(tmp_path):
    write(tmp_path / "inc" / "bad.scn", "sphere -1 0 0 0 1\nsphere 7 0 0 0 1\n")
    main = write(tmp_path / "main.scn", "sphere -1 0 0 0 1\ninclude inc/bad.scn\n")
    with pytest.raises(SceneError, match=re.escape(str(tmp_path / "inc" / "bad.scn")) + r":2: .*'7'"):
        load_scene(main)
    write(tmp_path / "a.scn", "sphere -1 0 0 0 1\ninclude b.scn\n")
    write(tmp_path / "b.scn", "\n\ninclude a.scn\n")
    with pytest.raises(SceneError, match=re.escape(str(tmp_path / "b.scn")) + r":3: include cycle: 'a.scn'"):
        load_scene(tmp_path / "a.scn")
    write(tmp_path / "self.scn", "include ./self.scn\n")
    with pytest.raises(SceneError, match="include cycle"):
        load_scene(tmp_path / "self.scn")


def test_a_begin_left_open_in_an_included_file_is_its_error(tmp_path):
    write(tmp_path / "open.scn", "begin -1 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n")
    main = write(tmp_path / "main.scn", "begin -1 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\ninclude open.scn\nend\n")
    with pytest.raises(SceneError, match=re.escape(str(tmp_path / "open.scn")) + r":1: .*'begin'"):
        load_scene(main)
    # an 'end' in an included file cannot close the includer's group
    write(tmp_path / "closer.scn", "end\n")
    main = write(tmp_path / "main2.scn", "begin -1 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\ninclude closer.scn\nend\n")
    with pytest.raises(SceneError, match=re.escape(str(tmp_path / "closer.scn")) + r":1: .*'end'"):
        load_scene(main)


def test_comments_and_a_token_that_only_looks_like_one(tmp_path):
    s = load_text(tmp_path, "# header\nsphere -1 0 0 0 1 # a comment ends the line: 1 2 3\n"
                  "sphere -1 # here too\n 3 0 0 1\n")
    assert s.primitive_count == 2
    with pytest.raises(SceneError, match=r":1: .*'1#x'"):
        load_text(tmp_path, "sphere -1 0 0 0 1#x\n", "hash.scn")


# -------------------------------------------------------------- corpus

def test_every_cos426_scene_loads_and_renders_in_every_mode(cos426_dir):
    names = sorted(f for f in os.listdir(cos426_dir) if f.endswith(".scn"))
    assert len(names) >= 18
    for name in names:
        scene = load_scene(os.path.join(cos426_dir, name))
        for mode in MODES:
            res = render(scene, scene.camera, 48, 36, mode)
            assert res.rgb.shape == (36, 48, 3)
            if scene.primitive_count:
                assert (res.ids >= 0).any(), (name, mode)
            if mode == "shaded" and scene.primitive_count:
                assert np.isfinite(res.value).all(), name


def test_cos426_scenes_hold_what_their_files_say(cos426_dir):
    s = load_scene(os.path.join(cos426_dir, "mixedprimitives1.scn"))
    assert s.prim_kind == ["sphere", "box", "mesh", "sphere", "box"]
    inverted = shape(s, 4)  # "box 4  1 -1 -1  3 -3 1": the corners' min and max
    np.testing.assert_allclose(inverted.lo, [1, -3, -1], atol=1e-12)
    np.testing.assert_allclose(inverted.hi, [3, -1, 1], atol=1e-12)
    lines = load_scene(os.path.join(cos426_dir, "lines.scn"))
    assert lines.primitive_count == 0 and len(lines.lines) == 12
    assert load_scene(os.path.join(cos426_dir, "transform.scn")).prim_kind == ["sphere"] * 7
    still = load_scene(os.path.join(cos426_dir, "stilllife.scn"))
    assert still.prim_kind == ["box"] + ["mesh"] * 5
    cone = load_scene(os.path.join(cos426_dir, "cone1.scn"))
    res = render(cone, cone.camera, 64, 48, "ids")
    assert (res.ids == 0).sum() > 100


# -------------------------------------------------------------- assets

ASSETS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "assets")


def test_the_showcase_holds_every_primitive_and_every_light_kind():
    s = load_scene(os.path.join(ASSETS, "showcase.scn"))
    kinds = set(s.prim_kind)
    assert kinds >= {"sphere", "box", "cylinder", "cone", "ellipsoid", "plane", "tri", "polygon", "mesh"}
    assert {light.kind for light in s.lights} == {"directional", "point", "spot", "area"}
    assert not s.notices
    # a convex and a concave polygon, and a sphere scaled by its group (an ellipsoid)
    polys = [sh for sh in s.shapes if sh.kind == "polygon"]
    concave = []
    for p in polys:
        v = p.vertices
        turns = np.cross(np.roll(v, -1, 0) - v, np.roll(v, -2, 0) - np.roll(v, -1, 0)) @ p.n
        concave.append(bool((turns < 0).any()))
    assert sorted(concave) == [False, True]
    scaled = [sh for sh in s.shapes if sh.kind == "sphere" and hasattr(sh, "linear")]
    assert scaled and any(np.ptp(np.linalg.svd(sh.linear, compute_uv=False)) > 0.1 for sh in scaled)
    assert 10_000 <= s.triangle_count <= 40_000


def test_the_committed_mesh_is_what_make_assets_makes(tmp_path):
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_assets", os.path.join(ASSETS, "make_assets.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "knot.ply"
    mod.write_ply(str(out), *mod.torus_knot())
    knot = trimesh.load(str(out), process=False)
    committed = trimesh.load(os.path.join(ASSETS, "torusknot.ply"), process=False)
    # equal up to the last bits of sin/cos, which may differ between CPUs
    assert np.array_equal(knot.faces, committed.faces)
    np.testing.assert_allclose(knot.vertices, committed.vertices, atol=1e-6)
    np.testing.assert_allclose(knot.vertex_normals, committed.vertex_normals, atol=1e-6)
    assert knot.is_watertight and knot.is_winding_consistent and knot.volume > 0  # outward


# ------------------------------------------- the reader against a plain one

def _plain_reader(path):
    """An independent reading of a scene file without includes, the simplest way: one
    command at a time, one raycaster.shapes object per primitive, as the format says
    (groups: object shapes under the product of the matrices, triangles and polygons
    by their transformed vertices). Returns the Scene made from those objects."""
    from raycaster import shapes as S
    from raycaster.camera import Camera
    from raycaster.meshes import Mesh
    from raycaster.meshfiles import load_mesh_file
    from raycaster.scene import Light, Material, Scene

    words = []
    with open(path) as fh:
        for line in fh:
            words += line.split("#")[0].split() if not line.lstrip().startswith("#") else []
    it = iter(words)
    nums = lambda n: np.array([float(next(it)) for _ in range(n)])  # noqa: E731
    prims, mats, lights, stack, cam = [], [], [], [(np.eye(4), -1)], None
    folder = os.path.dirname(path)

    def mat():
        m = int(next(it))
        return stack[-1][1] if m == -1 else m

    def world(v):
        M = stack[-1][0]
        return v.reshape(-1, 3) @ M[:3, :3].T + M[:3, 3]

    for cmd in it:
        if cmd == "camera":
            v = nums(12)
            cam = Camera(v[0:3], v[3:6], v[6:9], v[9])
        elif cmd in ("background", "ambient"):
            nums(3)
        elif cmd == "material":
            v = nums(17)
            next(it)
            mats.append(Material(ka=v[0:3], kd=v[3:6], ks=v[6:9], kt=v[9:12], e=v[12:15], n=v[15], ir=v[16]))
        elif cmd.endswith("_light"):
            v = nums({"dir_light": 6, "point_light": 9, "spot_light": 14, "area_light": 13}[cmd])
            lights.append(Light("directional", v[0:3], direction=(0, 0, -1)))
        elif cmd == "begin":
            m = mat()
            stack.append((stack[-1][0] @ nums(16).reshape(4, 4), m))
        elif cmd == "end":
            stack.pop()
        elif cmd == "line":
            mat(), nums(6)
        elif cmd == "mesh":
            m = mat()
            v, f, vn = load_mesh_file(os.path.join(folder, next(it)))
            mesh = Mesh(v, f, vn, m)
            M = stack[-1][0]
            prims.append(mesh if np.array_equal(M, np.eye(4)) else mesh.transformed(M))
        elif cmd in ("tri", "polygon"):
            m = mat()
            k = 3 if cmd == "tri" else int(next(it))
            w = world(nums(3 * k))
            prims.append(S.Triangle(w[0], w[1], w[2], m) if cmd == "tri" else S.Polygon(w, m))
        else:
            m = mat()
            make = {"sphere": lambda v, m: S.Sphere(v[0:3], v[3], m),
                    "box": lambda v, m: S.Box(v[0:3], v[3:6], m),
                    "cylinder": lambda v, m: S.Cylinder(v[0:3], v[3], v[4], m),
                    "cone": lambda v, m: S.Cone(v[0:3], v[3], v[4], m),
                    "ellipsoid": lambda v, m: S.Ellipsoid(v[0:3], v[3:6], m),
                    "plane": lambda v, m: S.Plane(v[0:3], v[3:6], m)}[cmd]
            n = {"sphere": 4, "cylinder": 5, "cone": 5}.get(cmd, 6)
            prims.append(S.transformed(make(nums(n), m), stack[-1][0]))
    return Scene(prims, mats, lights, cam)


def _same_scene(a, b):
    def same(x, y):
        assert np.shape(x) == np.shape(y)
        np.testing.assert_array_equal(x, y)

    assert a.primitive_count == b.primitive_count and a.prim_kind == b.prim_kind
    same(a.prim_material, b.prim_material)
    same(a.shape_ids, b.shape_ids)
    same(a.mesh_ids, b.mesh_ids)
    same(a.centre, b.centre)
    same(a.bounds_lo, b.bounds_lo)
    assert len(a.shapes) == len(b.shapes)
    ta, tb = a.table, b.table
    for name in ("kind", "params", "ids", "material", "convex", "vstart", "verts"):
        same(getattr(ta, name), getattr(tb, name))
    same(ta.transforms[ta.xform[ta.xform >= 0]], tb.transforms[tb.xform[tb.xform >= 0]])
    same(ta.xform >= 0, tb.xform >= 0)
    for k in range(len(a.shapes)):  # the objects made on demand are the plain reader's
        assert type(a.shapes[k]) is type(b.shapes[k])


def _scenes_to_compare(cos426_dir=None):
    out = [os.path.join(ASSETS, "showcase.scn")]
    if cos426_dir:
        out += sorted(os.path.join(cos426_dir, f) for f in os.listdir(cos426_dir) if f.endswith(".scn"))
    return out


def test_the_reader_makes_the_plain_readers_scene_bit_for_bit(request):
    try:
        cos426 = request.getfixturevalue("cos426_dir")
    except pytest.skip.Exception:
        cos426 = None
    for path in _scenes_to_compare(cos426):
        s = load_scene(path)
        _same_scene(s, _plain_reader(path))


def test_the_reader_draws_the_showcase_as_the_reference_tracer_does():
    from raycaster.tools import reference as ref

    path = os.path.join(ASSETS, "showcase.scn")
    s = load_scene(path)
    W, H = 64, 40
    fast = render(s, s.camera, W, H, "depth", appearance=False)  # the reference knows no cut-outs
    plain = _plain_reader(path)
    slow = ref.render(plain, plain.camera, W, H)
    # the reference's independent intersections on the plain reader's objects: the same
    # primitive at (nearly) every pixel, at the same distance
    agree = fast.ids == slow.ids
    assert agree.mean() > 0.99, agree.mean()
    both = agree & (fast.ids >= 0)
    np.testing.assert_allclose(fast.t[both], slow.t[both], rtol=1e-6)
    # and bit for bit the geometry of the plain reader's scene through the same kernels
    # (the plain reader keeps no lights nor background)
    for mode in ("ids", "normals", "depth"):
        a = render(s, s.camera, W, H, mode, appearance=False)  # the geometry alone (no cut-outs)
        b = render(plain, plain.camera, W, H, mode, appearance=False)
        np.testing.assert_array_equal(a.rgb, b.rgb)
        np.testing.assert_array_equal(a.t, b.t)


BLOCK_TEXT = """material 0 0 0  1 0 0  0 0 0  0 0 0  0 0 0  1 1 0
material 0 0 0  0 1 0  0 0 0  0 0 0  0 0 0  1 1 0
sphere 0  0 0 0 1
sphere 1  2 0 0 .5
sphere -1  4 0 0 .25
box 1  0 0 0  1 1 1
box 0  3 3 3  2 2 2
cylinder 0  0 1 0  .5 2
cylinder 1  5 1 0  .5 2
cone 0  0 -1 0  1.5 3
cone -1  0 -1 3  1.5 3
ellipsoid 0  1 1 1  1 2 3
ellipsoid 1  1 1 4  1 2 3
tri 0  0 0 0  1 0 0  0 1 0
tri 1  0 0 1  1 0 1  0 1 1
line 0  0 0 0  1 1 1
line 0  0 0 0  2 1 1
sphere 1  -3 0 0 1
box 0  -5 0 0  -4 1 1
material 0 0 0  0 0 1  0 0 0  0 0 0  0 0 0  1 1 0
sphere 2  -6 0 0 1
tri 2  -7 0 0  -6 0 0  -7 1 0
line 2  0 0 0  3 1 1
box 1  -9 0 0  -8 1 1
"""


@pytest.mark.parametrize("where", ["top level", "in a group"])
def test_blocks_of_commands_read_as_the_same_commands_one_by_one(tmp_path, where):
    """Runs of one kind are read as blocks; the same commands separated (so that no two
    of a kind follow each other) are read one at a time: the scenes are the same."""
    body = BLOCK_TEXT
    if where == "in a group":
        lines = body.splitlines()
        body = "\n".join(lines[:2] + ["begin 1  0.5 0.1 0 1  0 2 0 -1  0.2 0 1 3  0 0 0 1"] + lines[2:] + ["end", ""])
    blocks = load_text(tmp_path, body, "a.scn")
    apart = body.replace("\nsphere", "\nplane 0  0 -9 0  0 1 0\nsphere").replace("\n", "\nbackground 0 0 0\n")
    ones = load_text(tmp_path, apart, "b.scn")
    keep = [k for k, kind in enumerate(ones.prim_kind) if kind != "plane"]
    assert blocks.prim_kind == [ones.prim_kind[k] for k in keep]
    np.testing.assert_array_equal(blocks.prim_material, ones.prim_material[keep])
    assert len(blocks.lines) == len(ones.lines) == 3
    for x, y in zip(blocks.lines, ones.lines, strict=True):
        np.testing.assert_array_equal(x, y)
    rows = [list(ones.shape_ids).index(k) for k in keep]
    for k, j in enumerate(rows):
        a = blocks.shapes[k].shifted(blocks.centre)
        b = ones.shapes[j].shifted(ones.centre)
        assert type(a) is type(b) and a.material == b.material
        from raycaster.shapearrays import shape_table

        np.testing.assert_array_equal(shape_table([a]).params, shape_table([b]).params)
    _same_scene(blocks, _plain_reader(str(tmp_path / "a.scn")))
    assert len(blocks.materials) == 4 and blocks.materials[2].kd.tolist() == [0, 0, 1]


@pytest.mark.parametrize("bad,line,words", [
    ("sphere -1  9 9 9 0", 5, "positive radius"),
    ("sphere 7  9 9 9 1", 5, "material index 7 does not exist"),
    ("sphere -1  9 9 9 x", 5, "non-number"),
    ("sphere -1  9 9 9 1e40", 5, "MAX_COORDINATE"),
    ("sphere -1  9 9 9", 6, "too few numbers"),
])
def test_a_block_with_a_bad_command_names_that_command(tmp_path, bad, line, words):
    text = "sphere -1 0 0 0 1\n" * 4 + bad + "\n" + "sphere -1 0 0 0 1\n" * 4
    path = write(tmp_path / "bad.scn", text)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert str(info.value).startswith(f"{path}:{line}:") and words in str(info.value), str(info.value)


def test_a_box_flattened_by_the_scenes_centre_names_its_line(tmp_path):
    # a box one rounding step thick, which moving to the scene's centre (3e19) rounds flat
    path = write(tmp_path / "thin.scn", "sphere -1 5e19 0 0 1\nsphere -1 1e19 0 0 1\n\n"
                                        "box -1  1e19 0 0  1.0000000000000002e19 1 1\n")
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert str(info.value).startswith(f"{path}:4: ") and "zero extent" in str(info.value), str(info.value)


def test_alternating_kinds_and_materials_are_read_as_one_block(tmp_path):
    # a material for each sphere, spheres and boxes in turn: one block, not a command at a time
    rows = []
    for k in range(2000):
        rows.append(f"material 0 0 0  {k / 2000:.4f} 0 0  0 0 0  0 0 0  0 0 0  1 1 0")
        rows.append(f"sphere {k}  {k} 0 0 0.4" if k % 2 else f"box {k}  {k} 0 0  {k + 0.5} 1 1")
    s = load_text(tmp_path, "\n".join(rows) + "\n")
    assert s.prim_kind == ["box", "sphere"] * 1000
    np.testing.assert_array_equal(s.prim_material, np.arange(2000))
    np.testing.assert_array_equal(s.shape_ids, np.arange(2000))
    assert [type(x).__name__ for x in s.shapes[:2]] == ["Box", "Sphere"]
    _same_scene(s, _plain_reader(str(tmp_path / "s.scn")))


def test_a_group_for_each_shape_reads_as_the_plain_reader_reads_it(tmp_path):
    # one command a group (read one by one, joined into runs where the matrices agree)
    rows = ["material 0 0 0  1 0 0  0 0 0  0 0 0  0 0 0  1 1 0"]
    for k in range(60):
        scale = 1 if k % 3 else 0.5
        shift = 0 if k % 4 == 0 else k * 0.25
        cmd = ["sphere {m} 0 0 0 1", "box {m} 0 0 0 1 1 1", "cylinder {m} 0 0 0 1 2", "cone {m} 0 0 0 1 2",
               "ellipsoid {m} 0 0 0 1 2 3", "tri {m} 0 0 0 1 0 0 0 1 0", "line {m} 0 0 0 1 1 1"][k % 7]
        rows += [f"begin {k % 2 - 1}  {scale} 0 0 {shift}  0 1 0 0  0 0 1 0  0 0 0 1", cmd.format(m=-1), "end"]
    rows += ["sphere 0  9 9 9 1", "sphere -1  8 8 8 1"]
    s = load_text(tmp_path, "\n".join(rows) + "\n")
    _same_scene(s, _plain_reader(str(tmp_path / "s.scn")))
    assert len(s._runs) < 60  # groups of one matrix joined
    assert set(s.prim_material.tolist()) == {0, 1}  # the file's material and the default
