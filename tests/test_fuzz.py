"""Fuzzing the user's boundary with Hypothesis: mutated course-style scenes (the project's
own, the scene strings of tests/test_scenefile.py and, where present, the COS 426 example
scenes) and random token streams go through ``load_scene``; numbers of every kind go
through the command line's options. Nothing may come out but the reader's clean error
(``SceneError``: one line, naming a file and a line) or the parser's one-line usage
error (status 2) and ``CliError``. Bounded so the whole file runs well within a minute."""
import argparse
import ast
import contextlib
import io
import os
import re
import shutil
import tempfile
import unicodedata
import warnings

import pytest
from conftest import ASSETS, COS426, HERE
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from raycaster.scenefile import SceneError, load_scene

COMMANDS = ("camera", "background", "ambient", "material", "dir_light", "point_light", "spot_light", "area_light",
            "sphere", "plane", "box", "cylinder", "cone", "ellipsoid", "tri", "polygon", "line", "mesh", "begin",
            "end", "include")
FUZZ = settings(deadline=None, max_examples=400, suppress_health_check=[HealthCheck.too_slow])


def _test_scene_strings() -> list[str]:
    """The string constants of tests/test_scenefile.py that are scenes (begin with a command)."""
    with open(os.path.join(HERE, "test_scenefile.py"), encoding="utf-8") as fh:
        tree = ast.parse(fh.read())
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            words = node.value.split()
            if words and words[0] in COMMANDS and len(words) > 1:
                out.append(node.value)
    return sorted(set(out))


def _seeds() -> list[bytes]:
    paths = [os.path.join(ASSETS, "showcase.scn")]
    if COS426:
        paths += sorted(os.path.join(COS426, n) for n in os.listdir(COS426) if n.endswith(".scn"))
    seeds = []
    for p in paths:
        with open(p, "rb") as fh:
            seeds.append(fh.read())
    return seeds + [s.encode() for s in _test_scene_strings()]


SEEDS = _seeds()


@pytest.fixture(scope="module")
def folder():
    """A folder with the meshes the seeds name, where each example's scene is written."""
    d = tempfile.mkdtemp(prefix="raycast-fuzz-")
    shutil.copy(os.path.join(ASSETS, "torusknot.ply"), d)
    if COS426:
        for n in os.listdir(COS426):
            if n.endswith(".off"):
                shutil.copy(os.path.join(COS426, n), d)
    with open(os.path.join(d, "tet.off"), "w") as fh:
        fh.write("OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n")
    with open(os.path.join(d, "part.scn"), "w") as fh:
        fh.write("sphere -1 0 0 0 1\n")
    os.makedirs(os.path.join(d, "sub"))
    yield d
    shutil.rmtree(d, ignore_errors=True)


def test_the_seeds_are_there():
    assert len(SEEDS) >= 10 and any(b"mesh" in s for s in SEEDS), len(SEEDS)


# -------------------------------------------------------------------- the tokens

NUMBERS = ["0", "-0", "1", "-1", "2", "3", "0.5", "1e30", "1e31", "-1e30", "1e-30", "1e-31", "1e308", "1e309",
           "-1e309", "4.9e-324", "1e-320", "nan", "inf", "-inf", "NaN", "1_000", "0x10", "1.5.3", "+", "-", ".",
           "1e", "e5", "99999999999999999999", "2147483648", "-2147483649", "1000000000", "17", "16", "12"]
WORDS = list(COMMANDS) + ["tet.off", "torusknot.ply", "part.scn", "missing.off", "../x.scn", "/etc/passwd",
                          "/dev/zero", "sub", ".", "..", "s.scn", "#", "#comment", "\\", "0", "teapot.off",
                          "cube.off", "Sphere", "camera2", "_Reader", "__class__", "cmd_sphere", "run", "error"]
JUNK = [b"\x00", b"\xff\xfe", b"\xc3(", b"\x1b[31m", b"\r", b"\r\n", b"\t", b"\x0b", b"\x0c", "\u202e".encode(),
        "é".encode(), b"\xed\xa0\x80", b"\n" * 3, b" " * 5, b"#", b"\x85"]

token = st.one_of(st.sampled_from(NUMBERS), st.sampled_from(WORDS),
                  st.floats(allow_nan=True, allow_infinity=True).map(repr),
                  st.integers(min_value=-10 ** 12, max_value=10 ** 12).map(str),
                  st.text(alphabet=st.characters(codec="utf-8"), min_size=1, max_size=8))
raw_token = st.one_of(token.map(lambda t: t.encode("utf-8", "surrogatepass")), st.sampled_from(JUNK),
                      st.binary(min_size=1, max_size=6))
separator = st.sampled_from([b" ", b"\n", b"  ", b"\t", b"\n\n", b" # x\n"])


def check_load(folder: str, data: bytes) -> str:
    """Load ``data`` as ``s.scn`` in ``folder``: a Scene, or a SceneError of one line
    that names a file of the folder and a line in it. Returns which."""
    path = os.path.join(folder, "s.scn")
    with open(path, "wb") as fh:
        fh.write(data)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            load_scene(path)
        return "loaded"
    except SceneError as exc:
        msg = str(exc)
        assert "\n" not in msg and "\r" not in msg, msg
        hidden = [c for c in msg if unicodedata.category(c) in ("Cc", "Cf", "Zl", "Zp", "Cs")]
        assert not hidden, msg  # control, format and undecodable characters escaped
        assert "Traceback" not in msg
        at = re.escape(folder) + r"/[^:]*:\d+(: |$)"
        assert re.match(at, msg), msg  # file:line
        return "SceneError"


# ---------------------------------------------------------------- the mutations

@st.composite
def mutated(draw):
    seed = draw(st.sampled_from(SEEDS))
    pieces = re.split(rb"(\s+)", seed)  # tokens and the blanks between them, kept
    for _ in range(draw(st.integers(1, 6))):
        if not pieces:
            pieces = [b""]
        i = draw(st.integers(0, len(pieces) - 1))
        how = draw(st.sampled_from(["replace", "delete", "insert", "duplicate", "swap", "truncate", "command"]))
        if how == "replace":
            pieces[i] = draw(raw_token)
        elif how == "delete":
            del pieces[i]
        elif how == "insert":
            pieces[i:i] = [draw(raw_token), draw(separator)]
        elif how == "duplicate":
            j = draw(st.integers(i, min(len(pieces), i + 40)))
            pieces[i:i] = pieces[i:j]
        elif how == "swap":
            j = draw(st.integers(0, len(pieces) - 1))
            pieces[i], pieces[j] = pieces[j], pieces[i]
        elif how == "truncate":
            del pieces[i:]
        else:  # a command with a random count of random numbers
            cmd = draw(st.sampled_from(COMMANDS)).encode()
            args = draw(st.lists(st.sampled_from(NUMBERS + ["tet.off", "part.scn"]), max_size=20))
            pieces[i:i] = [b"\n" + b" ".join([cmd, *(a.encode() for a in args)]) + b"\n"]
    return b"".join(pieces)


@FUZZ
@given(data=mutated())
def test_mutated_scenes_load_or_fail_cleanly(folder, data):
    event(check_load(folder, data))


@FUZZ
@given(data=st.lists(st.tuples(raw_token, separator), max_size=60).map(lambda ts: b"".join(a + b for a, b in ts)))
def test_random_token_streams_load_or_fail_cleanly(folder, data):
    event(check_load(folder, data))


@FUZZ
@given(cmd=st.sampled_from(COMMANDS), args=st.lists(st.sampled_from(NUMBERS), max_size=24))
def test_each_command_with_any_numbers_loads_or_fails_cleanly(folder, cmd, args):
    body = " ".join([cmd, *args]).encode()
    event(check_load(folder, b"material 0 0 0  1 1 1  0 0 0  0 0 0  0 0 0  1 1 0\n" + body + b"\n"))


def test_the_seeds_themselves_load(folder):
    # the mutations start from scenes that load (a seed string that is an error on
    # purpose in tests/test_scenefile.py still has to fail cleanly)
    for seed in SEEDS:
        check_load(folder, seed)


# ------------------------------------------------------- the command line's numbers

number_text = st.one_of(
    st.sampled_from(NUMBERS + ["", " 64", "64 ", "٣", "1" * 5000, "32768", "32769", "16384", "0", "-5", "64.0",
                               "1,2,3", "1,2", "1,2,3,4", "nan,0,0", "1e400,0,0", ",,", "0,0,0", "0,1,0"]),
    st.integers(min_value=-2 ** 70, max_value=2 ** 70).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=10),
    st.lists(st.floats(allow_nan=True, allow_infinity=True).map(repr), min_size=1, max_size=4).map(",".join),
)
OPTIONS = ["--width", "--height", "--half-angle", "--eye", "--towards", "--up"]


@pytest.fixture(scope="module")
def sphere_scene(folder):
    path = os.path.join(folder, "one.scn")
    with open(path, "w") as fh:
        fh.write("sphere -1 0 0 0 1\n")
    return load_scene(path)


@settings(deadline=None, max_examples=400)
@given(values=st.lists(st.tuples(st.sampled_from(OPTIONS), number_text), min_size=1, max_size=4))
def test_the_clis_numeric_options_give_a_value_or_a_one_line_error(sphere_scene, values):
    from raycaster.cli import build_parser
    from raycaster.userio import CliError, camera_from_args, check_image, join_vector_options

    argv = ["render", "-o", "out.png"]
    for opt, text in values:
        argv += [opt, text]
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            args = build_parser().parse_args(join_vector_options(argv))
    except SystemExit as exc:
        assert exc.code == 2, exc.code
        lines = err.getvalue().splitlines()
        assert lines and lines[-1].startswith("raycast render: error: "), err.getvalue()
        assert "Traceback" not in err.getvalue()
        return
    assert isinstance(args.width, int) and 1 <= args.width <= 32768
    assert isinstance(args.height, int) and 1 <= args.height <= 32768
    try:
        check_image(args.width, args.height)
        camera_from_args(sphere_scene, args, args.width, args.height)
    except CliError as exc:
        assert "\n" not in str(exc) and str(exc), str(exc)


def test_the_parser_rejects_what_the_fuzz_expects_it_to():
    # the fuzz above would pass vacuously if every value were refused: these are not
    from raycaster.cli import build_parser

    args = build_parser().parse_args(["render", "-o", "o.png", "--width", "32768", "--height", "1",
                                      "--half-angle", "30"])
    assert (args.width, args.height, args.half_angle) == (32768, 1, 30.0)
    with pytest.raises(SystemExit) as info, contextlib.redirect_stderr(io.StringIO()):
        build_parser().parse_args(["render", "-o", "o.png", "--width", "32769"])
    assert info.value.code == 2
    assert isinstance(argparse.ArgumentParser, type)
