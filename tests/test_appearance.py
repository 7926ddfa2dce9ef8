"""A mesh's own appearance read into arrays, the texture tables, and the oracle of the
colour rules (tests/appearance_oracle.py) on hand-worked texels."""
from __future__ import annotations

import importlib.util
import io
import logging
import os
import shutil
import threading

import appearance_oracle as O
import numpy as np
import pytest
import trimesh
from PIL import Image, ImageFile

import raycaster
from raycaster import limits, textures
from raycaster.scene import BARE_MESH_MATERIAL
from raycaster.textures import SRGB_TO_LINEAR, TextureTables

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ASSETS = os.path.join(ROOT, "assets")


def make_assets():
    spec = importlib.util.spec_from_file_location("make_assets", os.path.join(ASSETS, "make_assets.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


M = make_assets()


def tables(img: np.ndarray, wrap=(0, 0), xform=((1, 0, 0), (0, 1, 0))) -> TextureTables:
    h, w = img.shape[:2]
    return TextureTables(np.ascontiguousarray(img, np.uint8).reshape(-1), np.zeros(1, np.int64),
                         np.array([[w, h]], np.int64), np.zeros(1, np.int64), np.array([wrap], np.int8),
                         np.array([xform], np.float64))


# ------------------------------------------------------------------ the sRGB table and the oracle's texels
def test_the_srgb_table_is_the_formula_at_hand_worked_values():
    assert SRGB_TO_LINEAR.shape == (256,) and SRGB_TO_LINEAR.dtype == np.float64
    assert SRGB_TO_LINEAR[0] == 0.0 and SRGB_TO_LINEAR[255] == 1.0
    # 10/255 = 0.0392 is below the threshold 0.04045: linear part; 11/255 = 0.0431 above it
    assert SRGB_TO_LINEAR[10] == (10 / 255) / 12.92
    assert SRGB_TO_LINEAR[11] == ((11 / 255 + 0.055) / 1.055) ** 2.4
    assert abs(SRGB_TO_LINEAR[128] - 0.2158605) < 1e-7  # the usual mid-grey
    assert np.all(np.diff(SRGB_TO_LINEAR) > 0)


# a 2×2 image: top row red, white; bottom row black, (value 11, alpha 51)
IMG = np.array([[[255, 0, 0, 255], [255, 255, 255, 255]],
                [[0, 0, 0, 255], [11, 11, 11, 51]]], np.uint8)


def test_a_texel_centre_is_that_texel_decoded():
    t = tables(IMG)
    # texel (i, j) is centred at ((i + 1/2)/W, 1 - (j + 1/2)/H): (0, 0) top left at (0.25, 0.75)
    assert np.array_equal(O.texel(t, 0, 0.25, 0.75)[0], [1, 0, 0, 1])
    assert np.array_equal(O.texel(t, 0, 0.75, 0.75)[0], [1, 1, 1, 1])
    assert np.array_equal(O.texel(t, 0, 0.25, 0.25)[0], [0, 0, 0, 1])
    lin = ((11 / 255 + 0.055) / 1.055) ** 2.4
    assert np.allclose(O.texel(t, 0, 0.75, 0.25)[0], [lin, lin, lin, 0.2], rtol=0, atol=1e-15)  # alpha 51/255


def test_bilinear_is_in_linear_colour():
    t = tables(IMG)
    mid = O.texel(t, 0, 0.5, 0.75)[0]  # halfway between red and white on the top row
    assert np.allclose(mid, [1, 0.5, 0.5, 1])  # linear halves: not sRGB 128's 0.216
    centre = O.texel(t, 0, 0.5, 0.5)[0]
    lin = SRGB_TO_LINEAR[11]
    assert np.allclose(centre, [(2 + lin) / 4, (1 + lin) / 4, (1 + lin) / 4, (3 + 0.2) / 4])


@pytest.mark.parametrize("mode, u, want", [
    # W = 2: u = -0.25 is texel column -1's centre; u = -0.75 column -2's
    (textures.REPEAT, -0.25, 1), (textures.CLAMP, -0.25, 0), (textures.MIRROR, -0.25, 0),
    (textures.REPEAT, -0.75, 0), (textures.CLAMP, -0.75, 0), (textures.MIRROR, -0.75, 1),
    (textures.REPEAT, 1.25, 0), (textures.CLAMP, 1.25, 1), (textures.MIRROR, 1.25, 1),
    (textures.REPEAT, 1.75, 1), (textures.MIRROR, 1.75, 0),
])
def test_wrap_modes_at_texel_centres_outside_the_image(mode, u, want):
    t = tables(IMG, wrap=(mode, mode))
    got = O.texel(t, 0, u, 0.75)[0]
    assert np.array_equal(got, O.texel(t, 0, (want + 0.5) / 2, 0.75)[0])


def test_wrap_in_t_uses_the_second_mode():
    t = tables(IMG, wrap=(textures.CLAMP, textures.REPEAT))
    # v = 1.25 is row -1's centre: repeat in t gives the bottom row
    assert np.array_equal(O.texel(t, 0, 0.25, 1.25)[0], [0, 0, 0, 1])
    t = tables(IMG, wrap=(textures.REPEAT, textures.CLAMP))
    assert np.array_equal(O.texel(t, 0, 0.25, 1.25)[0], [1, 0, 0, 1])


def test_the_texture_transform_applies_in_gltfs_uv_space():
    # an offset of +0.5 in glTF's u moves the image half a width; +0.5 in glTF's v (down) moves
    # what is read at our v = 0.75 (the top row) to the bottom row
    t = tables(IMG, xform=((1, 0, 0.5), (0, 1, 0.0)))
    assert np.array_equal(O.texel(t, 0, 0.25, 0.75)[0], [1, 1, 1, 1])
    t = tables(IMG, xform=((1, 0, 0.0), (0, 1, 0.5)))
    assert np.array_equal(O.texel(t, 0, 0.25, 0.75)[0], [0, 0, 0, 1])
    xf = np.array(textures.texture_transform({"offset": [0.25, 0], "scale": [2, 2], "rotation": np.pi / 2}))
    c, s = np.cos(np.pi / 2), np.sin(np.pi / 2)
    want = np.array([[1, 0, 0.25], [0, 1, 0], [0, 0, 1]]) @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]]) \
        @ np.diag([2.0, 2.0, 1.0])
    assert np.allclose(xf, want[:2])


def test_analytic_uvs_at_hand_worked_points():
    # sphere: -y is v = 0, +y is v = 1; +x is phi = pi (u = 1/2), -z phi = 3pi/2 (u = 3/4)
    uv = O.sphere_uv([[0, -1, 0], [0, 1, 0], [1, 0, 0], [0, 0, -1], [0, 0, 1]])
    assert np.allclose(uv[:, 1], [0, 1, 0.5, 0.5, 0.5])
    assert np.allclose(uv[2:, 0], [0.5, 0.75, 0.25])
    # box [0,2]x[0,1]x[0,4]: the +z face seen from the front, u along +x, v along +y
    assert np.allclose(O.box_uv([[0.5, 0.25, 4]], [0, 0, 0], [2, 1, 4], 2, 1), [[0.25, 0.25]])
    assert np.allclose(O.box_uv([[0.5, 0.25, 0]], [0, 0, 0], [2, 1, 4], 2, -1), [[0.75, 0.25]])
    assert np.allclose(O.box_uv([[2, 0.25, 1]], [0, 0, 0], [2, 1, 4], 0, 1), [[0.75, 0.25]])
    assert np.allclose(O.box_uv([[0.5, 1, 1]], [0, 0, 0], [2, 1, 4], 1, 1), [[0.25, 0.75]])
    assert np.allclose(O.cylinder_uv([[1, 0.5, 0]], [0, 0, 0], 1.0, 2.0, 0), [[0.5, 0.75]])
    assert np.allclose(O.cylinder_uv([[0.5, 1, -0.5]], [0, 0, 0], 1.0, 2.0, 1), [[0.75, 0.75]])
    assert np.allclose(O.planar_uv([[3.5, 0, -2.25]], [0.1, 1, 0.2]), [[3.5, -2.25]])


# ------------------------------------------------------------------ the reader on make_assets' files
@pytest.fixture(scope="module")
def cube():
    return raycaster.load_scene(os.path.join(ASSETS, "textured-cube.glb"))


def test_the_glb_parts_keep_their_exact_factors(cube):
    app = cube.appearance
    first = cube.scene_material_count + 1  # after the default material
    names = [m.name for m in cube.materials[first:]]
    assert names == ["checker", "leaf", "glow"]
    checker, leaf, glow = range(first, first + 3)
    assert cube.mat_kd[checker].tolist() == [1.0, 0.95, 0.9]  # not rounded to 8 bits (0.95 is 242.25/255)
    assert cube.mat_e[checker].tolist() == [0.05, 0.02, 0.0]
    assert cube.mat_alpha_mode[leaf] == 1 and cube.mat_cutoff[leaf] == 0.4
    assert cube.mat_alpha_mode[glow] == 0 and cube.mat_alpha[glow] == 0.5 and cube.mat_unlit[glow]
    assert not cube.mat_unlit[checker] and cube.mat_normal_scale[checker] == 0.8
    # the default material's rows and those before are the scene's as they were (a bare mesh's default)
    assert np.array_equal(cube.mat_kd[:first], [BARE_MESH_MATERIAL.kd]) and cube.mat_base_tex[0] == -1
    # faces: cube 12 (checker), card 2 (leaf), plinth 12 (none), strip 2 (glow)
    assert app.face_material.dtype == np.int32
    assert app.face_material.tolist() == [checker] * 12 + [leaf] * 2 + [-1] * 12 + [glow] * 2
    assert not any("drawn opaque" in n for n in cube.notices)  # no part blends


def test_the_glb_vertex_colours_are_the_files_values(cube):
    c = cube.appearance.corner_colour.reshape(-1, 3, 4)
    _, _, _, colour, _, tri = M.card_arrays()
    assert np.array_equal(c[12:14], colour.astype(np.float64)[tri])  # float32 COLOR_0 as given
    _, _, ptri, pcol, _, _, _ = M.plinth_arrays()
    assert np.array_equal(c[14:26], pcol[ptri.astype(np.int64)] / 65535.0)  # normalised 16-bit
    assert np.all(c[:12] == 1.0) and np.all(c[26:] == 1.0)  # parts without COLOR_0


def test_the_glb_uvs_are_vs_flipped_per_face(cube):
    uv = cube.appearance.corner_uv.reshape(-1, 3, 2)
    _, _, cuv, ctri = M.cube_arrays()
    want = np.c_[cuv[:, 0], 1.0 - cuv[:, 1]][ctri.astype(np.int64)]
    assert np.array_equal(uv[:12], want)
    assert np.all(np.isnan(uv[14:26]))  # the plinth has no TEXCOORD_0
    _, _, _, _, _, suv, stri = M.plinth_arrays()
    assert np.array_equal(uv[26:], np.c_[suv[:, 0], 1.0 - suv[:, 1]][stri.astype(np.int64)])


def test_the_glb_geometry_is_trimeshs(cube):
    """The reader's own traversal of the nodes gives trimesh's triangles (any order)."""
    s = trimesh.load(os.path.join(ASSETS, "textured-cube.glb"), process=False)
    theirs = np.concatenate([g.vertices[g.faces] for g in s.dump(concatenate=False)])
    mesh = cube.meshes[0]
    ours = mesh.vertices[mesh.faces] + cube.centre

    def key(t):
        return sorted(tuple(np.round(c, 9).ravel()) for c in t)
    assert key(ours) == key(theirs)


def test_the_glb_texture_slots_images_and_wraps(cube):
    t = cube.appearance.textures
    first = cube.scene_material_count + 1
    checker, leaf, glow = range(first, first + 3)
    assert t.slot_image.dtype == np.int64 and t.slot_wrap.dtype == np.int8 and t.slot_xform.dtype == np.float64
    assert len(t.img_size) == 3 and t.slot_count == 4  # the checker once, for two slots
    base, emissive = cube.mat_base_tex[checker], cube.mat_emissive_tex[glow]
    assert t.slot_image[base] == t.slot_image[emissive]
    assert t.slot_wrap[base].tolist() == [textures.REPEAT, textures.MIRROR]
    assert t.slot_wrap[cube.mat_base_tex[leaf]].tolist() == [textures.CLAMP, textures.CLAMP]
    assert t.slot_wrap[emissive].tolist() == [textures.REPEAT, textures.REPEAT]
    assert np.array_equal(t.slot_xform[base], [[2, 0, 0.25], [0, 2, 0]])
    assert np.array_equal(t.slot_xform[emissive], [[1, 0, 0], [0, 1, 0]])
    assert np.array_equal(t.image(t.slot_image[base]), M.checker())
    assert np.array_equal(t.image(t.slot_image[cube.mat_base_tex[leaf]]), M.leaf())
    assert np.array_equal(t.image(t.slot_image[cube.mat_normal_tex[checker]]), M.bumps())
    assert cube.mat_normal_tex[leaf] == cube.mat_normal_tex[checker]  # one texture, one slot
    assert t.img_data.dtype == np.uint8 and t.img_offset.tolist() == [0, 64 * 64 * 4, 64 * 64 * 4 + 32 * 32 * 4]


def test_the_glb_tangents(cube):
    tg = cube.appearance.corner_tangent.reshape(-1, 3, 4)
    assert cube.appearance.corner_tangent.dtype == np.float32
    # the card's TANGENT (+x) under the root's rotation of 30 degrees about +y
    a = np.pi / 6
    assert np.allclose(tg[12:14, :, :3], [np.cos(a), 0, -np.sin(a)], atol=1e-7)
    assert np.all(tg[12:14, :, 3] == 1)
    # the cube's, computed from the UVs: unit, orthogonal to the face, along +u
    mesh = cube.meshes[0]
    tri = mesh.vertices[mesh.faces[:12]]
    n = mesh.face_normals[:12]
    t = tg[:12, :, :3].astype(np.float64)
    assert np.allclose(np.linalg.norm(t, axis=2), 1, atol=1e-6)
    assert np.allclose(np.einsum("fci,fi->fc", t, n), 0, atol=1e-6)
    uv = cube.appearance.corner_uv.reshape(-1, 3, 2)[:12]
    du = uv[:, 1, 0] - uv[:, 0, 0]  # the edge from corner 0 to 1 moves u by du
    assert np.all(np.sign(np.einsum("fi,fi->f", tri[:, 1] - tri[:, 0], t[:, 0])) == np.sign(du))
    assert np.all(np.abs(tg[:12, :, 3]) == 1)
    assert np.all(tg[14:26] == [0, 0, 0, 1])  # no normal map there


def test_the_obj_groups_read_their_mtl_exactly():
    s = raycaster.load_scene(os.path.join(ASSETS, "textured-can.obj"))
    first = s.scene_material_count + 1
    by = {m.name: k for k, m in enumerate(s.materials) if k >= first}
    lid, label = by["lid"], by["label"]
    assert s.mat_kd[lid].tolist() == [0.73, 0.74, 0.76]  # trimesh keeps 186/255 …
    assert s.mat_ka[label].tolist() == [0.25] * 3 and s.mat_ks[label].tolist() == [0.35] * 3
    assert s.mat_n[label] == 48 and s.mat_n[lid] == 120
    assert s.mat_base_tex[lid] == -1 and s.mat_base_tex[label] == 0
    t = s.appearance.textures
    assert np.array_equal(t.image(0), M.can_label()) and t.slot_wrap[0].tolist() == [0, 0]
    fm = s.appearance.face_material
    assert sorted(set(fm.tolist())) == sorted([label, lid])
    uv = s.appearance.corner_uv
    assert np.all(np.isnan(uv[fm == lid])) and np.all(np.isfinite(uv[fm == label]))


def _obj_faces_with_uv(text: str):
    """Independent of trimesh: each face of the label group as (positions, uvs)."""
    v = [tuple(map(float, ln.split()[1:4])) for ln in text.splitlines() if ln.startswith("v ")]
    vt = [tuple(map(float, ln.split()[1:3])) for ln in text.splitlines() if ln.startswith("vt ")]
    out = []
    group = None
    for ln in text.splitlines():
        if ln.startswith("usemtl"):
            group = ln.split()[1]
        elif ln.startswith("f ") and group == "label":
            corners = [w.split("/") for w in ln.split()[1:]]
            out.append((tuple(v[int(c[0]) - 1] for c in corners), tuple(vt[int(c[1]) - 1] for c in corners)))
    return out


def test_obj_uvs_per_face_after_degenerate_faces_are_dropped(tmp_path):
    obj, mtl = M.can_obj()
    lines = obj.splitlines()
    at = lines.index("usemtl label") + 1
    lines.insert(at + 3, "f 1/1 1/1 2/2")  # a repeated vertex: dropped by the clean-up
    lines.insert(at + 1, "f 1/1 2/2 3/3")  # three collinear? no: a real face, kept (bottom ring points)
    text = "\n".join(lines) + "\n"
    for name, data in (("textured-can.obj", text), ("textured-can.mtl", mtl)):
        (tmp_path / name).write_text(data)
    shutil.copy(os.path.join(ASSETS, "textured-can.png"), tmp_path)
    with pytest.warns(UserWarning, match="dropped 1 degenerate"):
        s = raycaster.load_scene(str(tmp_path / "textured-can.obj"))
    mesh = s.meshes[0]
    app = s.appearance
    assert len(app.corner_uv) == mesh.triangle_count == 97
    want = {}
    for pos, uv in _obj_faces_with_uv(text):
        if len(set(pos)) == 3:
            want[tuple(np.round(np.ravel(pos), 5))] = np.ravel(uv)
    got = {}
    for f, row in zip(mesh.faces, app.corner_uv, strict=True):
        if np.all(np.isfinite(row)):
            got[tuple(np.round((mesh.vertices[f] + s.centre).ravel(), 5))] = row
    assert got.keys() == want.keys()
    for k in want:
        assert np.allclose(got[k], want[k], atol=1e-6)


def test_ply_vertex_colours_are_the_files_bytes_over_255():
    s = raycaster.load_scene(os.path.join(ASSETS, "vertex-colours.ply"))
    v, f, colours = M.vertex_colour_sphere()
    c = s.appearance.corner_colour
    assert c.shape == (len(f), 12) and c.dtype == np.float64
    assert np.array_equal(c, (colours[s.meshes[0].faces] / 255.0).reshape(-1, 12))
    assert s.appearance.face_material is None and s.appearance.corner_uv is None


def test_a_file_without_colours_has_none():
    s = raycaster.load_scene(os.path.join(ASSETS, "torusknot.ply"))
    a = s.appearance
    assert (a.face_material, a.corner_uv, a.corner_colour, a.face_colour, a.corner_tangent) == (None,) * 5
    assert s.meshes[0].appearance is None and a.textures.slot_count == 0


# ------------------------------------------------------------------ .scn materials and meshes
def _scene(tmp_path, body: str, files=()):
    for f in files:
        shutil.copy(os.path.join(ASSETS, f), tmp_path)
    path = tmp_path / "s.scn"
    path.write_text(body)
    return raycaster.load_scene(str(path))


MAT = "material 0.1 0.1 0.1  0.5 0.6 0.7  0 0 0  0 0 0  0 0 0  1 1 {}\n"


def test_a_scn_texture_fills_a_slot(tmp_path):
    s = _scene(tmp_path, MAT.format("checker.png") + MAT.format("0") + "sphere 0 0 0 0 1\nsphere 1 3 0 0 1\n",
               ["checker.png"])
    assert s.mat_base_tex.tolist() == [0, -1, -1]
    t = s.appearance.textures
    assert np.array_equal(t.image(t.slot_image[0]), M.checker()) and t.slot_wrap[0].tolist() == [0, 0]


def test_a_missing_or_bad_scn_texture_is_a_notice(tmp_path):
    (tmp_path / "notes.png").write_text("not an image")
    s = _scene(tmp_path, MAT.format("gone.png") + MAT.format("notes.png") + "sphere 0 0 0 0 1\nsphere 1 2 0 0 1\n")
    assert s.mat_base_tex.tolist() == [-1, -1, -1]
    text = "\n".join(s.notices)
    assert "s.scn:1: texture file 'gone.png' not found" in text
    assert "s.scn:2: texture 'notes.png': not an image that can be read (.png, .jpg, .bmp and .tga are): not read" \
        in text


def test_a_texture_past_the_limit_is_refused_from_its_header(tmp_path, monkeypatch):
    monkeypatch.setattr(limits, "MAX_TEXTURE_PIXELS", 64 * 64 - 1)

    def no_decoding(self, *a, **k):
        raise AssertionError("decoded")
    monkeypatch.setattr(Image.Image, "load", no_decoding)
    monkeypatch.setattr(ImageFile.ImageFile, "load", no_decoding)
    s = _scene(tmp_path, MAT.format("checker.png") + "sphere 0 0 0 0 1\n", ["checker.png"])
    assert s.mat_base_tex[0] == -1
    assert any("64×64 pixels, more than the limit of 4,095 (raycaster.limits.MAX_TEXTURE_PIXELS)" in n
               for n in s.notices)


def test_an_embedded_image_past_the_limit_is_a_notice(monkeypatch):
    monkeypatch.setattr(limits, "MAX_TEXTURE_PIXELS", 32 * 32)
    s = raycaster.load_scene(os.path.join(ASSETS, "textured-cube.glb"))
    first = s.scene_material_count + 1
    assert s.mat_base_tex[first] == -1 and s.mat_base_tex[first + 1] >= 0  # the 64×64 checker, the 32×32 leaf
    assert any("textured-cube.glb image 0" in n and "MAX_TEXTURE_PIXELS" in n for n in s.notices)


def test_the_mesh_lines_material_is_for_parts_without_their_own(tmp_path):
    s = _scene(tmp_path, MAT.format("0") + "mesh 0 textured-cube.glb\n", ["textured-cube.glb"])
    assert s.prim_material.tolist() == [0]
    fm = s.appearance.face_material
    assert np.all(fm[14:26] == -1) and np.all(fm[:14] >= s.scene_material_count + 1)
    # the oracle: a plinth face takes the .scn kd times its vertex colour
    face = np.array([14])
    surf = O.surface(s, face, np.array([0.2]), np.array([0.3]), s.prim_material[[0]])
    c = s.appearance.corner_colour[14].reshape(3, 4)
    vc = 0.5 * c[0] + 0.2 * c[1] + 0.3 * c[2]
    assert np.allclose(surf.base[0], np.r_[[0.5, 0.6, 0.7], 1.0] * vc, rtol=0, atol=1e-15)
    assert np.allclose(surf.flat[0], [0.5, 0.6, 0.7] * vc[:3], rtol=0, atol=1e-15)


def test_a_mesh_used_twice_shares_its_materials_and_textures(tmp_path):
    s = _scene(tmp_path, "mesh -1 textured-cube.glb\nbegin -1 1 0 0 3  0 1 0 0  0 0 1 0  0 0 0 1\n"
                         "mesh -1 textured-cube.glb\nend\n", ["textured-cube.glb"])
    assert len(s.materials) == 1 + 3 and s.appearance.textures.slot_count == 4
    fm = s.appearance.face_material
    assert np.array_equal(fm[:28], fm[28:])
    assert s.embree.face_offset.tolist() == [0, 28]


def test_a_mirroring_group_keeps_each_corners_uv(tmp_path):
    plain = _scene(tmp_path, "mesh -1 textured-cube.glb\n", ["textured-cube.glb"])
    mirror = _scene(tmp_path, "begin -1 -1 0 0 0  0 1 0 0  0 0 1 0  0 0 0 1\nmesh -1 textured-cube.glb\nend\n")
    a, b = plain.meshes[0], mirror.meshes[0]
    pa = (a.vertices[a.faces] + plain.centre) * [-1, 1, 1]
    pb = b.vertices[b.faces] + mirror.centre
    assert np.allclose(pa[:, ::-1], pb)  # the winding reversed
    uva = plain.appearance.corner_uv.reshape(-1, 3, 2)[:, ::-1]
    assert np.array_equal(np.isnan(uva), np.isnan(mirror.appearance.corner_uv.reshape(-1, 3, 2)))
    assert np.allclose(uva[np.isfinite(uva)], mirror.appearance.corner_uv.reshape(-1, 3, 2)[np.isfinite(uva)])
    ta = plain.appearance.corner_tangent.reshape(-1, 3, 4)[:, ::-1]
    tb = mirror.appearance.corner_tangent.reshape(-1, 3, 4)
    mapped = ta[..., 3] != 0
    assert np.allclose(ta[..., 0][mapped], -tb[..., 0][mapped], atol=1e-6)
    assert np.all(ta[..., 3][:14] == -tb[..., 3][:14])  # the handedness flips with the mirror


def test_the_oracle_cuts_out_below_the_cutoff(cube):
    """The card's leaf texture: alpha 0 outside the ring is cut out, inside it is not."""
    first = cube.scene_material_count + 1
    face = np.array([12, 12])
    # the card's face 12 is corners (0, 1, 2) with uv (0,0) (1,0) (1,1) (v up): b1 = u - v, b2 = v
    u, v = np.array([0.5, 0.5]), np.array([0.5, 0.85])  # the hole at the centre; the ring
    surf = O.surface(cube, face, u - v, v, np.array([0, 0]))
    assert surf.material.tolist() == [first + 1] * 2
    assert surf.cut.tolist() == [True, False]


# ------------------------------------------------------------------ loading ends cleanly
def test_what_trimesh_logs_on_the_reading_thread_is_a_notice_and_no_other_threads():
    from raycaster.meshfiles import captured

    notes, other = [], []
    log = logging.getLogger("trimesh")
    started, done = threading.Event(), threading.Event()

    def elsewhere():
        started.wait()
        with captured(other):
            pass
        log.warning("from another thread")
        done.set()

    th = threading.Thread(target=elsewhere)
    th.start()
    with captured(notes, "m.dae"):
        started.set()
        done.wait()
        log.warning("Invalid shininess value: %s, using default roughness", 2000)
    th.join()
    assert notes == ["m.dae: Invalid shininess value: 2000, using default roughness"]
    assert other == []


@pytest.mark.parametrize("name, data, words", [
    ("photo.png", None, "not a mesh or scene file (an image"),
    ("photo.jpg", b"\xff\xd8\xff\xe0 not really", "not a mesh or scene file (an image"),
    ("part.step", b"ISO-10303-21;", "needs the Python package cascadio, which is not installed"),
    ("part.ctm", b"OCTM", "needs the Python package openctm, which is not installed"),
])
def test_a_file_that_is_not_a_mesh_says_so(tmp_path, capsys, name, data, words):
    from raycaster.cli import run

    path = tmp_path / name
    if data is None:
        Image.fromarray(M.checker()).save(path)
    else:
        path.write_bytes(data)
    assert run(["info", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and err.count("\n") == 0 and "No module named" not in err


def test_a_folder_and_a_missing_file_say_so(tmp_path, capsys):
    from raycaster.cli import run

    for cmd in (["info"], ["render", "-o", str(tmp_path / "x.png")]):
        assert run([*cmd, str(tmp_path)]) == 2
        assert "is a folder, not a scene or mesh file" in capsys.readouterr().err
        assert run([*cmd, str(tmp_path / "nosuchfile.obj")]) == 2
        assert "nosuchfile.obj: no such file" in capsys.readouterr().err


def test_the_viewer_route_says_no_such_file_and_folder(tmp_path):
    from app.cli import route
    from raycaster.userio import CliError

    with pytest.raises(CliError, match=r"nosuchfile.obj: no such file"):
        route([str(tmp_path / "nosuchfile.obj")])
    with pytest.raises(CliError, match=r"is a folder, not a scene or mesh file"):
        route([str(tmp_path)])


def test_info_lists_parts_materials_and_textures(capsys):
    from raycaster.cli import run

    assert run(["info", os.path.join(ASSETS, "textured-cube.glb")]) == 0
    out = capsys.readouterr().out
    assert "4 part(s)" in out and "part cube[0]: 12 triangle(s), 'checker'" in out
    assert "base-colour texture textured-cube.glb image 0" in out and "cut-out below alpha 0.4" in out
    assert "textures: 4 slot(s), 3 image(s) (64×64, 32×32, 32×32)" in out


# ------------------------------------------------------------------ the committed assets
def test_make_assets_reproduces_the_committed_appearance_assets(tmp_path):
    paths = M.write_appearance_assets(str(tmp_path))
    for p in paths:
        name = os.path.basename(p)
        committed = open(os.path.join(ASSETS, name), "rb").read()
        made = open(p, "rb").read()
        if name.endswith(".ply"):  # float32 positions from trimesh's icosphere: equal up to sin/cos's last bits
            a = trimesh.load(p, process=False)
            b = trimesh.load(os.path.join(ASSETS, name), process=False)
            assert np.array_equal(a.faces, b.faces)
            np.testing.assert_allclose(a.vertices, b.vertices, atol=1e-6)
            assert np.array_equal(a.visual.vertex_colors, b.visual.vertex_colors)
        else:
            assert made == committed, f"{name} differs from what make_assets.py makes"
    assert Image.open(io.BytesIO(open(os.path.join(ASSETS, "checker.png"), "rb").read())).size == (64, 64)


@pytest.mark.parametrize("fmt", ["ascii", "binary_little_endian"])
def test_ply_float_vertex_colours_are_read_at_full_precision(tmp_path, fmt):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    c = np.array([[0.3, 0.123456, 1.0], [0.001, 0.5, 0.25], [0.7, 0.8, 0.9]], np.float32)
    head = (f"ply\nformat {fmt} 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
            "property float red\nproperty float green\nproperty float blue\n"
            "element face 1\nproperty list uchar int vertex_indices\nend_header\n")
    path = tmp_path / "c.ply"
    if fmt == "ascii":
        body = "".join(" ".join(repr(float(x)) for x in np.r_[p, q]) + "\n" for p, q in zip(v, c, strict=True))
        path.write_text(head + body + "3 0 1 2\n")
    else:
        path.write_bytes(head.encode() + np.c_[v, c].astype("<f4").tobytes()
                         + np.array([3], "u1").tobytes() + np.array([0, 1, 2], "<i4").tobytes())
    s = raycaster.load_scene(str(path))
    got = s.appearance.corner_colour.reshape(3, 4)
    assert np.array_equal(got[:, :3], c.astype(np.float64)) and np.all(got[:, 3] == 1)


def test_what_a_reader_logs_while_loading_is_a_notice_not_a_traceback(tmp_path, monkeypatch, capsys):
    real = trimesh.load
    log = logging.getLogger("trimesh.exchange.dae")

    def noisy(*a, **k):
        log.warning("Invalid shininess value: %s, using default roughness", "<param>")
        try:
            import scipy_is_not_here  # noqa: F401
        except ImportError:
            log.warning("unable to use sparse matrix, falling back!", exc_info=True)
        return real(*a, **k)
    monkeypatch.setattr(trimesh, "load", noisy)
    path = tmp_path / "m.off"
    path.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    from raycaster.cli import run

    assert run(["info", str(path)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err == [f"raycast: notice: {path}: Invalid shininess value: <param>, using default roughness",
                   f"raycast: notice: {path}: unable to use sparse matrix, falling back! (the optional Python "
                   "package scipy_is_not_here is not installed)"]


def test_the_cube_slot_reads_its_texel_through_transform_and_mirror(cube):
    """The reader's slot (scale 2, offset 0.25 in glTF's space; repeat in s, mirror in t)
    through the oracle: hand-picked points land on texel centres of the checker."""
    t = cube.appearance.textures
    slot = int(cube.mat_base_tex[cube.scene_material_count + 1])
    img = M.checker()

    def at(i, j, tile_u=0, tile_v=0):
        gu = ((i + 0.5) / 64 + tile_u - 0.25) / 2  # glTF u before the transform
        gv = ((j + 0.5) / 64 + tile_v) / 2
        return O.texel(t, slot, gu, 1 - gv)[0]
    assert np.array_equal(at(3, 5), np.r_[SRGB_TO_LINEAR[img[5, 3, :3]], 1.0])
    assert np.array_equal(at(3, 5, tile_u=1), at(3, 5))  # repeat in s
    assert np.array_equal(at(3, 5, tile_v=1), np.r_[SRGB_TO_LINEAR[img[63 - 5, 3, :3]], 1.0])  # mirrored in t


def test_the_oracles_normal_map_tilt_by_hand():
    from types import SimpleNamespace

    px = np.array([[[191, 128, 255, 255]]], np.uint8)  # one texel: x = 0.498, y = 0.0039, z = 1
    x, y, z = 191 / 255 * 2 - 1, 128 / 255 * 2 - 1, 1.0
    for w, scale in ((1.0, 1.0), (-1.0, 2.0)):
        tangent = np.tile([0.6, 0.0, -0.8, w], 3).astype(np.float32)[None]  # T in the plane y = 0
        app = SimpleNamespace(corner_uv=np.full((1, 6), 0.5), corner_tangent=tangent, textures=tables(px))
        scene = SimpleNamespace(appearance=app, mat_normal_tex=np.array([0]), mat_normal_scale=np.array([scale]))
        n = np.array([[0.8, 0.0, 0.6]])  # N ⟂ T
        got = O.normal_mapped(scene, np.array([0]), np.array([0.2]), np.array([0.3]), np.array([0]), n)[0]
        T, N = np.array([0.6, 0, -0.8]), n[0]
        B = w * np.cross(N, T)  # (0, 1, 0) for w = 1
        want = scale * x * T + scale * y * B + z * N
        assert np.allclose(got, want / np.linalg.norm(want), rtol=0, atol=1e-7)
        assert np.sign(got[1]) == w  # the green channel tilts towards B


def test_an_obj_texture_missing_or_outside_is_said_once(tmp_path, capsys):
    from raycaster.cli import run

    obj, mtl = M.can_obj()
    inside = tmp_path / "scene"
    inside.mkdir()
    (inside / "textured-can.obj").write_text(obj)
    (inside / "textured-can.mtl").write_text(mtl)
    assert run(["info", str(inside / "textured-can.obj")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert [e for e in err if "textured-can.png" in e] == [
        f"raycast: notice: {inside / 'textured-can.obj'}: texture file 'textured-can.png' not found: not drawn"]
    shutil.copy(os.path.join(ASSETS, "textured-can.png"), tmp_path)
    (inside / "textured-can.mtl").write_text(mtl.replace("map_Kd textured-can.png", "map_Kd ../textured-can.png"))
    assert run(["info", str(inside / "textured-can.obj")]) == 0
    err = capsys.readouterr().err.splitlines()
    hits = [e for e in err if "textured-can.png" in e]
    assert len(hits) == 1 and "is outside the scene's folder" in hits[0] and hits[0].startswith("raycast: warning:")


def test_a_gltf_with_its_buffer_and_images_in_files_reads_as_the_glb(tmp_path, cube):
    import json
    import struct

    data = open(os.path.join(ASSETS, "textured-cube.glb"), "rb").read()
    (n,) = struct.unpack_from("<I", data, 12)
    doc = json.loads(data[20:20 + n])
    binary = data[20 + n + 8:]
    for k, img in enumerate(doc["images"]):
        view = doc["bufferViews"][img.pop("bufferView")]
        (tmp_path / f"image {k}.png").write_bytes(binary[view["byteOffset"]:view["byteOffset"] + view["byteLength"]])
        img["uri"] = f"image%20{k}.png"  # a URI: the space escaped
    doc["buffers"][0]["uri"] = "cube.bin"
    (tmp_path / "cube.bin").write_bytes(binary)
    (tmp_path / "cube.gltf").write_text(json.dumps(doc))
    s = raycaster.load_scene(str(tmp_path / "cube.gltf"))
    a, b = s.appearance, cube.appearance
    for name in ("face_material", "corner_uv", "corner_colour", "corner_tangent"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    for name in ("img_data", "img_offset", "img_size", "slot_image", "slot_wrap", "slot_xform"):
        assert np.array_equal(getattr(a.textures, name), getattr(b.textures, name)), name
    assert np.array_equal(s.meshes[0].vertices + s.centre, cube.meshes[0].vertices + cube.centre)


def test_a_scn_texture_on_a_mesh_without_materials_uses_the_meshs_uvs(tmp_path):
    (tmp_path / "quad.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                                       "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n")
    s = _scene(tmp_path, MAT.format("checker.png") + "mesh 0 quad.obj\n", ["checker.png"])
    app = s.appearance
    assert app.face_material is None and app.corner_uv.shape == (2, 6)
    mesh = s.meshes[0]
    # the face whose corners are (0,0) (1,1) (0,1): b1 = u, b2 = v - u at (u, v)
    k = next(i for i, f in enumerate(mesh.faces) if np.allclose(app.corner_uv[i], [0, 0, 1, 1, 0, 1]))
    u, v = (2.5 / 64), 1 - (0.5 / 64)  # texel (2, 0): the red mark's row
    surf = O.surface(s, np.array([k]), np.array([u]), np.array([v - u]), s.prim_material[[0]])
    texel = SRGB_TO_LINEAR[M.checker()[0, 2, :3]]
    assert np.allclose(surf.base[0, :3], np.array([0.5, 0.6, 0.7]) * texel, rtol=0, atol=1e-15)
    assert np.allclose(surf.ka[0], 0.1 * texel, rtol=0, atol=1e-15)
    assert np.allclose(surf.flat[0], np.array([0.5, 0.6, 0.7]) * M.checker()[0, 2, :3] / 255, rtol=0, atol=1e-12)


def test_obj_vertex_colours_are_read_at_full_precision(tmp_path):
    c = [(0.3, 0.123456, 1.0), (0.001, 0.5, 0.25), (0.7, 0.8, 0.9), (0.2, 0.2, 0.2)]
    v = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    text = "".join(f"v {p[0]} {p[1]} {p[2]} {q[0]} {q[1]} {q[2]}\n" for p, q in zip(v, c, strict=True))
    (tmp_path / "c.obj").write_text(text + "f 1 2 3\nf 1 3 4\n")
    s = raycaster.load_scene(str(tmp_path / "c.obj"))
    mesh = s.meshes[0]
    got = s.appearance.corner_colour.reshape(-1, 3, 4)
    for f, row in zip(mesh.faces, got, strict=True):
        for corner, colour in zip(mesh.vertices[f] + s.centre, row, strict=True):
            k = [i for i, p in enumerate(v) if np.allclose(p, corner)][0]
            assert colour.tolist() == [*c[k], 1.0]  # 0.123456, not 31/255
    assert not any("8 bits" in n for n in s.notices)


def test_analytic_shapes_uv_in_their_own_frame(tmp_path):
    s = _scene(tmp_path, "sphere -1  10 0 0  2\n"
                         "begin -1  2 0 0 0  0 1 0 5  0 0 1 0  0 0 0 1\n  sphere -1  0 0 0  1\nend\n"
                         "box -1  -1 -1 -1  1 3 1\n"
                         "cylinder -1  0 0 -6  1 2\n"
                         "plane -1  0 2 0  0 1 0\n"
                         "tri -1  0 0 9  1 0 9  0 1 9\n")
    c = s.centre

    def uv(k, world, b=None):
        return O.analytic_uv(s, k, np.asarray(world, np.float64) - c, b)
    assert np.allclose(uv(0, [12, 0, 0]), [0.5, 0.5]) and np.allclose(uv(0, [10, -2, 0]), [0.5, 0.0])
    # the scaled sphere (an ellipsoid x2 at y = 5): (-2, 5, 0) is its unit sphere's -x, phi = 0
    assert np.allclose(uv(1, [-2, 5, 0]), [0.0, 0.5]) and np.allclose(uv(1, [0, 5, 1]), [0.25, 0.5])
    assert np.allclose(uv(2, [0.5, 2, 1]), [0.75, 0.75])  # the box's +z face: x -> u, y -> v
    assert np.allclose(uv(2, [0.5, 3, 0.5]), [0.75, 0.25])  # its top: u along +x, v along -z
    assert np.allclose(uv(3, [0, 1, -6.5]), [0.5, 0.75])  # the top cap, seen with -z up: -z is up in v
    assert np.allclose(uv(3, [0, 0.5, -5]), [0.25, 0.75])  # its side at +z: phi = pi/2
    assert np.allclose(uv(4, [3.25, 2, -1.5]), [3.25, -1.5])  # the plane in world units
    assert np.allclose(uv(5, [0.2, 0.3, 9], (0.2, 0.3)), [0.2, 0.3])


def test_ply_face_colours(tmp_path):
    head = ("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
            "element face 2\nproperty list uchar int vertex_indices\nproperty uchar red\nproperty uchar green\n"
            "property uchar blue\nend_header\n")
    (tmp_path / "f.ply").write_text(head + "0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2 255 0 10\n3 0 2 3 1 2 3\n")
    s = raycaster.load_scene(str(tmp_path / "f.ply"))
    fc = s.appearance.face_colour
    assert fc.shape == (2, 4) and fc.dtype == np.float64
    assert np.array_equal(fc, np.array([[255, 0, 10, 255], [1, 2, 3, 255]]) / 255.0)
    assert s.appearance.corner_colour is None


def test_gltf_rotation_samplers_and_one_blend_notice(tmp_path):
    import json
    import struct

    data = open(os.path.join(ASSETS, "textured-cube.glb"), "rb").read()
    (n,) = struct.unpack_from("<I", data, 12)
    doc = json.loads(data[20:20 + n])
    tr = doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["extensions"]["KHR_texture_transform"]
    tr["rotation"] = 0.3
    doc["samplers"][0] = {"wrapS": 33071}  # clamp in s, t by default: repeat
    doc["materials"][1]["alphaMode"] = doc["materials"][2]["alphaMode"] = "BLEND"
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    rest = data[20 + n:]
    (tmp_path / "c.glb").write_bytes(struct.pack("<4sII", b"glTF", 2, 20 + len(text) + len(rest))
                                     + struct.pack("<II", len(text), 0x4E4F534A) + text + rest)
    s = raycaster.load_scene(str(tmp_path / "c.glb"))
    first = s.scene_material_count + 1
    t = s.appearance.textures
    base = s.mat_base_tex[first]
    c, sn = np.cos(0.3), np.sin(0.3)
    assert np.allclose(t.slot_xform[base], [[2 * c, 2 * sn, 0.25], [-2 * sn, 2 * c, 0]], rtol=0, atol=1e-15)
    assert t.slot_wrap[base].tolist() == [textures.CLAMP, textures.REPEAT]
    blend = [x for x in s.notices if "BLEND" in x]
    assert blend == [f"{tmp_path / 'c.glb'}: materials 'leaf', 'glow' blend (alphaMode BLEND): drawn opaque"]


def test_off_vertex_and_face_colours(tmp_path):
    (tmp_path / "v.off").write_text("COFF\n3 1 0\n0 0 0 255 0 0 255\n1 0 0 0 128 0 255\n0 1 0 0.1 0.2 0.3 1\n"
                                    "3 0 1 2\n")
    s = raycaster.load_scene(str(tmp_path / "v.off"))
    cc = s.appearance.corner_colour.reshape(3, 4)[np.argsort(s.meshes[0].faces[0])]
    assert np.array_equal(cc, [[1, 0, 0, 1], [0, 128 / 255, 0, 1], [0.1, 0.2, 0.3, 1]])
    # a quad and a triangle: trimesh puts the triangle first and splits the quad in two
    (tmp_path / "f.off").write_text("OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3 0.25 0.5 0.125\n"
                                    "3 0 1 3 255 0 3\n")
    s = raycaster.load_scene(str(tmp_path / "f.off"))
    faces, fc = s.meshes[0].faces, s.appearance.face_colour
    for f, c in zip(faces, fc, strict=True):
        want = [1, 0, 3 / 255, 1] if sorted(f.tolist()) == [0, 1, 3] else [0.25, 0.5, 0.125, 1]
        assert c.tolist() == want


def test_the_oracles_uv_mode_colour():
    got = O.uv_mode(np.array([[1.25, -0.25], [np.nan, np.nan], [0.5, 3.0]]))
    assert np.array_equal(got[[0, 2]], [[0.25, 0.75, 0], [0.5, 0.0, 0]])
    assert np.all(np.isnan(got[1, :2]))
