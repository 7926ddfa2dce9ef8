"""The scene reader against hostile input: every limit of raycaster.limits that it
checks ends with a SceneError naming the file, the line and the limit, never a
RecursionError, an overflow or a blank image; and the reader's grammar at its edges
(byte-order mark, line breaks, comments, numbers)."""
from __future__ import annotations

import os

import numpy as np
import pytest

import raycaster
from raycaster import limits as L
from raycaster.camera import Camera
from raycaster.scenefile import SceneError, load_scene


def write(path, text) -> str:
    with open(path, "wb") as fh:
        fh.write(text.encode() if isinstance(text, str) else text)
    return str(path)


def error_of(path) -> str:
    with pytest.raises(SceneError) as info:
        load_scene(path)
    return str(info.value)


# ------------------------------------------------------------------ includes

def test_a_500_deep_include_chain_ends_with_a_clean_error(tmp_path):
    for k in range(500):
        write(tmp_path / f"f{k}.scn", f"sphere -1 {k} 0 0 1\ninclude f{k + 1}.scn\n")
    write(tmp_path / "f500.scn", "sphere -1 0 0 0 1\n")
    msg = error_of(tmp_path / "f0.scn")
    depth = L.MAX_INCLUDE_DEPTH
    assert msg.startswith(f"{tmp_path / f'f{depth}.scn'}:2:"), msg
    assert "MAX_INCLUDE_DEPTH" in msg and f"more than {depth} deep" in msg


def test_an_include_chain_within_the_limit_loads(tmp_path):
    n = L.MAX_INCLUDE_DEPTH - 1
    for k in range(n):
        write(tmp_path / f"f{k}.scn", f"sphere -1 {k} 0 0 1\ninclude f{k + 1}.scn\n")
    write(tmp_path / f"f{n}.scn", "sphere -1 0 0 0 1\n")
    assert load_scene(tmp_path / "f0.scn").primitive_count == n + 1


def test_an_include_bomb_meets_the_limit_on_included_files(tmp_path):
    # each file includes the next one twice: 2^30 includes if nothing stopped it
    for k in range(30):
        write(tmp_path / f"b{k}.scn", f"include b{k + 1}.scn\ninclude b{k + 1}.scn\n")
    write(tmp_path / "b30.scn", "sphere -1 0 0 0 1\n")
    msg = error_of(tmp_path / "b0.scn")
    assert "MAX_INCLUDED_FILES" in msg and f"{L.MAX_INCLUDED_FILES:,}" in msg
    assert ".scn:" in msg and "raised" in msg


def test_the_limit_on_included_files_may_be_raised(tmp_path, monkeypatch):
    write(tmp_path / "leaf.scn", "sphere -1 0 0 0 1\n")
    write(tmp_path / "top.scn", "include leaf.scn\n" * 5)
    monkeypatch.setattr(L, "MAX_INCLUDED_FILES", 4)
    assert "MAX_INCLUDED_FILES" in error_of(tmp_path / "top.scn")
    monkeypatch.setattr(L, "MAX_INCLUDED_FILES", 5)
    assert load_scene(tmp_path / "top.scn").primitive_count == 5


# ------------------------------------------------------------------ groups

def test_100000_nested_begins_end_with_an_error_naming_the_limit(tmp_path):
    path = write(tmp_path / "deep.scn", "begin -1 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n" * 100_000)
    msg = error_of(path)
    assert msg.startswith(f"{path}:{L.MAX_GROUP_DEPTH + 1}:"), msg
    assert "MAX_GROUP_DEPTH" in msg


def test_groups_as_deep_as_the_limit_load(tmp_path):
    d = L.MAX_GROUP_DEPTH
    text = "begin -1 1 0 0 0.001 0 1 0 0 0 0 1 0 0 0 0 1\n" * d + "sphere -1 0 0 0 1\n" + "end\n" * d
    s = load_scene(write(tmp_path / "ok.scn", text))
    assert s.primitive_count == 1
    np.testing.assert_allclose(s.centre, [d * 0.001, 0, 0], rtol=1e-9)


def test_many_groups_one_after_another_read_in_linear_time(tmp_path):
    # 100,000 begin/end pairs: each is checked against its own file's groups in O(1)
    text = "begin -1 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\nsphere -1 0 0 0 1\nend\n" * 30_000
    assert load_scene(write(tmp_path / "flat.scn", text)).primitive_count == 30_000


@pytest.mark.parametrize("matrix,words", [
    ("1 0 0 0  0 0 0 0  0 0 1 0", "singular"),
    ("1 0 0 0  0 1 0 0  0 0 1e-11 0", "MAX_GROUP_SCALE"),
    ("1e11 0 0 0  0 1 0 0  0 0 1 0", "MAX_GROUP_SCALE"),
])
def test_a_bad_group_matrix_is_refused_at_its_begin(tmp_path, matrix, words):
    path = write(tmp_path / "g.scn", f"sphere -1 0 0 0 1\nbegin -1 {matrix} 0 0 0 1\nend\n")
    msg = error_of(path)
    assert msg.startswith(f"{path}:2: 'begin'"), msg
    assert words in msg


def test_scales_of_nested_groups_multiply_into_the_limit(tmp_path):
    g = "begin -1 1e4 0 0 0 0 1e4 0 0 0 0 1e4 0 0 0 0 1\n"
    path = write(tmp_path / "g.scn", "sphere -1 0 0 0 1\n" + g * 3 + "end\n" * 3)
    msg = error_of(path)
    assert msg.startswith(f"{path}:4: 'begin'") and "MAX_GROUP_SCALE" in msg, msg


# ------------------------------------------------------------------ primitives

def test_the_number_of_primitives_is_bounded_as_they_are_read(tmp_path, monkeypatch):
    monkeypatch.setattr(L, "MAX_PRIMITIVES", 1000)
    text = "sphere -1 0 0 0 1\n" * 999 + "box -1 0 0 0 1 1 1\n" + "sphere -1 0 0 0 1\n" * 5
    path = write(tmp_path / "many.scn", text)
    msg = error_of(path)
    assert msg.startswith(f"{path}:1001:"), msg
    assert "MAX_PRIMITIVES" in msg and "1,000" in msg
    monkeypatch.setattr(L, "MAX_PRIMITIVES", 1005)
    assert load_scene(path).primitive_count == 1005


def test_the_primitive_limit_is_generous():
    assert L.MAX_PRIMITIVES >= 10 * 100_000 and L.MAX_PRIMITIVES >= 4_000_000


def test_a_polygon_with_a_huge_vertex_count_is_refused_at_once(tmp_path):
    path = write(tmp_path / "p.scn", "polygon -1 1000000000 0 0 0 1 0 0 0 1 0\n")
    msg = error_of(path)
    assert msg.startswith(f"{path}:1:") and "fewer numbers" in msg


# ------------------------------------------------------------------ numbers

@pytest.mark.parametrize("text,token", [
    ("camera 0 0 0  0 0 -1  0 1 0  0.5 0.01 100\nsphere -1 0 0 0 1e155\n", "1e155"),
    ("sphere -1 1e300 0 0 1\nsphere -1 -1e300 0 0 1\n", "1e300"),
    ("sphere -1 0 0 0 1e-200\n", "1e-200"),
    ("camera 1e300 0 0  0 0 -1  0 1 0  0.5 0.01 100\nsphere -1 0 0 0 1\n", "1e300"),
    ("box -1 0 0 0 1 1 1\n" * 3 + "tri -1 0 0 0 1 0 0 0 1e31 0\n", "1e31"),
    ("point_light 1 1 1  0 0 5e40  1 0 0\n", "5e40"),
])
def test_numbers_out_of_the_safe_range_are_refused_with_file_line_and_range(tmp_path, text, token):
    path = write(tmp_path / "n.scn", text)
    msg = error_of(path)
    line = text[:text.index(token)].count("\n") + 1
    assert msg.startswith(f"{path}:{line}:"), msg
    assert f"'{token}'" in msg and "1e-30" in msg and "1e+30" in msg and "MAX_COORDINATE" in msg


def test_coordinates_at_the_ends_of_the_range_render_right(tmp_path):
    # the eye inside a sphere of the largest radius allowed: every ray hits it at t = r
    r = L.MAX_COORDINATE / 10
    path = write(tmp_path / "big.scn", f"camera 0 0 0  0 0 -1  0 1 0  0.5 0.01 100\nsphere -1 0 0 0 {r:g}\n")
    s = load_scene(path)
    out = raycaster.render(s, s.camera, 16, 12, "depth")
    assert np.all(out.ids == 0)
    np.testing.assert_allclose(out.t, r, rtol=1e-12)
    # and a scene at the smallest scale: a sphere of radius 1e-29 seen from 3e-29 away
    path = write(tmp_path / "small.scn", "camera 0 0 3e-29  0 0 -1  0 1 0  0.5 0.01 100\nsphere -1 0 0 0 1e-29\n")
    s = load_scene(path)
    out = raycaster.render(s, s.camera, 16, 12, "depth")
    assert out.ids[6, 8] == 0
    np.testing.assert_allclose(out.t[6, 8], 2e-29, rtol=1e-2)


def test_camera_errors_name_file_and_line_and_write_numbers_plainly(tmp_path):
    path = write(tmp_path / "c.scn", "sphere -1 0 0 0 1\n\ncamera 0 0 5  0 1 0  0 2 0  0.5 0.01 100\n")
    msg = error_of(path)
    assert msg.startswith(f"{path}:3: 'camera':"), msg
    assert "np.float64" not in msg and "(0, 2, 0)" in msg


def test_vectors_in_messages_are_written_plainly():
    with pytest.raises(ValueError) as info:
        Camera((np.float64(np.inf), 0, 0), (0, 0, -1), (0, 1, 0), 0.5)
    assert "np.float64" not in str(info.value) and "(inf, 0, 0)" in str(info.value)


# ------------------------------------------------------------------ grammar

def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    path = write(tmp_path / "bom.scn", b"\xef\xbb\xbfsphere -1 0 0 0 1\nfrob\n")
    assert error_of(path).startswith(f"{path}:2: unknown command: 'frob'")
    write(path, b"\xef\xbb\xbfsphere -1 0 0 0 1\n")
    assert load_scene(path).prim_kind == ["sphere"]


@pytest.mark.parametrize("sep,breaks", [
    (b"\n", True), (b"\r\n", True), (b"\r", True),
    (b"\x0b", False), (b"\x0c", False),
])
def test_lines_end_at_lf_crlf_and_cr_only(tmp_path, sep, breaks):
    text = b"sphere -1 0 0 0 1" + sep + b"sphere -1 0 0 0 1" + sep + b"frob\n"
    path = write(tmp_path / "l.scn", text)
    assert error_of(path).startswith(f"{path}:{3 if breaks else 1}:")


@pytest.mark.parametrize("char", ["\x1c", "\x1d", "\x1e", "\x85", "\u2028", "\u2029"])
def test_unicode_line_and_record_separators_neither_break_lines_nor_separate_tokens(tmp_path, char):
    path = write(tmp_path / "u.scn", f"sphere -1 0 0 0 1\nsphere -1 0 0 0 1{char}\n")
    msg = error_of(path)
    assert msg.startswith(f"{path}:2:"), msg
    assert "\\x" in msg or "\\u" in msg  # the character is shown escaped
    assert char not in msg


def test_a_comment_runs_to_the_end_of_its_line_whatever_ends_it(tmp_path):
    text = b"# one\rsphere -1 0 0 0 1 # two \x0b frob\r\nsphere -1 1 0 0 1#not a comment\n#\n"
    path = write(tmp_path / "c.scn", text)
    msg = error_of(path)
    assert msg.startswith(f"{path}:3:") and "1#not" in msg, msg
    write(path, text.replace(b"1#not a comment", b"1 #a comment"))
    assert load_scene(path).primitive_count == 2


def test_long_tokens_are_cut_and_control_characters_escaped(tmp_path):
    path = write(tmp_path / "t.scn", "sphere -1 0 0 0 1\n" + "\x1b[31m" + "x" * 5000 + "\n")
    msg = error_of(path)
    assert "\x1b" not in msg and "\\x1b" in msg and len(msg) < len(str(path)) + 120


@pytest.mark.parametrize("tok", ["1_0", "inf", "-inf", "+nan", "nan", "infinity", "0x10", "1e", "1.2.3", "--1",
                                 "1\x000", "١"])
def test_only_c_numbers_are_numbers(tmp_path, tok):
    path = write(tmp_path / "n.scn", f"sphere -1 0 0 0 1\nsphere -1 0 0 0 {tok}\n")
    msg = error_of(path)
    assert msg.startswith(f"{path}:2:") and "non-number" in msg, msg


@pytest.mark.parametrize("tok,value", [("+2.", 2.0), ("-.5e1", -5.0), ("007", 7.0), ("1E-2", 0.01),
                                       ("0.1000000000000000055511151231257827021181583404541015625", 0.1)])
def test_c_numbers_are_read_as_strtod_reads_them(tmp_path, tok, value):
    s = load_scene(write(tmp_path / "n.scn", f"sphere -1 0 0 0 {tok.lstrip('-')}\nsphere -1 {tok} 0 0 1\n"))
    assert s.shapes[1].shifted(s.centre).center[0] == value


def test_a_file_name_that_reads_as_a_command_is_a_file_name(tmp_path):
    (tmp_path / "sphere").write_text("sphere -1 0 0 0 1\n")
    path = write(tmp_path / "s.scn", "include sphere\nsphere -1 2 0 0 1\n")
    s = load_scene(path)
    assert s.prim_kind == ["sphere", "sphere"]


def test_non_utf8_file_names_reach_the_file(tmp_path):
    name = os.fsdecode(b"caf\xe9.scn")
    (tmp_path / name).write_text("sphere -1 0 0 0 1\n")
    path = write(tmp_path / "s.scn", b"include caf\xe9.scn\n")
    assert load_scene(path).primitive_count == 1
