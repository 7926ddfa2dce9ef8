"""The ``raycast`` script's dispatch (app.cli.route, a pure function: nothing here opens
a window), and its answers in a subprocess where none may be attempted."""
import os
import subprocess
import sys

import pytest

from app.cli import Route, route
from raycaster.userio import CliError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RAYCAST = os.path.join(os.path.dirname(sys.executable), "raycast")
FILES = {"teapot.off", "scenes/a.scn", "render.d/x.obj"}
COMMANDS = ["render", "info", "batch", "bench"]


def go(*argv):
    return route(list(argv), commands=COMMANDS, is_file=FILES.__contains__)


@pytest.mark.parametrize("argv, expected", [
    ([], Route("viewer", [])),
    (["teapot.off"], Route("viewer", ["teapot.off"])),
    (["view"], Route("viewer", [])),
    (["view", "teapot.off"], Route("viewer", ["teapot.off"])),
    (["view", "--mode", "depth"], Route("viewer", ["--mode", "depth"])),
    (["--screenshot-dir", "shots"], Route("viewer", ["--screenshot-dir", "shots"])),
    (["--aa", "--no-shadows"], Route("viewer", ["--aa", "--no-shadows"])),
    (["render", "-o", "x.png"], Route("core", ["render", "-o", "x.png"])),
    (["info", "teapot.off"], Route("core", ["info", "teapot.off"])),
    (["bench", "--quick"], Route("core", ["bench", "--quick"])),
    (["render", "nosuch.obj", "-o", "x.png"], Route("core", ["render", "nosuch.obj", "-o", "x.png"])),
    (["render", "--help"], Route("core", ["render", "--help"])),
    (["--help"], Route("help", [])),
    (["-h"], Route("help", [])),
    (["--mode", "flat", "--help"], Route("help", [])),
])
def test_routes(argv, expected):
    assert go(*argv) == expected


@pytest.mark.parametrize("argv", [
    ["--width", "800", "teapot.off"],
    ["teapot.off", "--width", "800"],
    ["--mode", "normals", "teapot.off", "--aa"],
    ["--eye", "-2,0,5", "teapot.off"],          # a vector value that starts with '-'
    ["--eye=-2,0,5", "teapot.off"],
    ["--half-angle", "-10", "teapot.off"],
    ["--screenshot", "out.png", "teapot.off"],
    ["--wid", "800", "teapot.off"],             # argparse's unique prefix of --width
    ["--flat-normals", "teapot.off", "--screenshot-dir", "shots"],
])
def test_options_before_or_after_the_file_keep_all_words(argv):
    assert go(*argv) == Route("viewer", argv)


def test_an_option_value_is_never_taken_for_the_file():
    # "render" and "teapot.off" here are values of options, not the command or the file
    assert go("--screenshot-dir", "render", "teapot.off") == Route(
        "viewer", ["--screenshot-dir", "render", "teapot.off"])
    assert go("--mode", "teapot.off") == Route("viewer", ["--mode", "teapot.off"])  # the parser refuses it


def test_a_command_or_view_after_options_is_moved_or_dropped():
    assert go("--width", "800", "render", "-o", "x.png") == Route("core", ["render", "--width", "800", "-o", "x.png"])
    assert go("--mode", "depth", "view", "teapot.off") == Route("viewer", ["--mode", "depth", "teapot.off"])


def test_after_a_double_dash_a_word_is_a_file():
    assert go("--", "teapot.off") == Route("viewer", ["--", "teapot.off"])
    with pytest.raises(CliError, match="'render' is neither a command"):
        go("--", "render")


def test_an_unknown_option_is_left_to_the_viewer_parser():
    assert go("--bogus", "3", "teapot.off") == Route("viewer", ["--bogus", "3", "teapot.off"])


@pytest.mark.parametrize("argv", [["foo.obj"], ["--width", "800", "foo.obj"]])
def test_a_missing_file_is_no_such_file(argv):
    with pytest.raises(CliError) as info:
        go(*argv)
    assert str(info.value) == "foo.obj: no such file"


@pytest.mark.parametrize("argv, word", [
    (["rendr", "-o", "x.png"], "rendr"),
    (["scenes"], "scenes"),  # a folder is not a file
])
def test_neither_a_command_nor_a_file(argv, word):
    with pytest.raises(CliError) as info:
        go(*argv)
    assert str(info.value) == f"{word!r} is neither a command (render, info, batch, bench, view) nor a file"


def test_the_default_commands_are_the_core_parsers():
    from app.options import core_commands

    assert list(core_commands()) == COMMANDS
    with pytest.raises(CliError, match=r"\(render, info, batch, bench, view\)"):
        route(["nosuch"])


def test_a_real_file_is_found(tmp_path):
    mesh = tmp_path / "m.off"
    mesh.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    assert route([str(mesh), "--aa"]) == Route("viewer", [str(mesh), "--aa"])
    with pytest.raises(CliError, match="is a folder, not a scene or mesh file"):
        route([str(tmp_path)])


# ------------------------------------------------------------------ in a subprocess
def run(*argv, cwd=ROOT):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    return subprocess.run([RAYCAST, *argv], env=env, cwd=cwd, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("argv", [["nosuchfile.obj"], ["--width", "800", "nosuchfile.obj"],
                                  ["nosuchfile.obj", "--mode", "normals"]])
def test_raycast_nosuchfile_is_one_line_and_exit_2(argv, tmp_path):
    # no display in the environment: a window attempted would say so instead
    proc = run(*argv, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.splitlines() == [
        "raycast: error: nosuchfile.obj: no such file"]
    assert proc.stdout == ""


def test_the_route_does_not_import_the_window_stack():
    code = ("import sys; from app.cli import route; route(['info']); route(['--aa']); "
            "print(sorted(m for m in ('glfw', 'moderngl', 'imgui_bundle', 'app.viewer') if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_help_shows_the_viewer_and_the_commands():
    proc = run("--help")
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "raycast [FILE] [options]" in out and "raycast view [FILE]" in out
    for word in ("render", "info", "bench", "--screenshot-dir", "--width"):
        assert word in out, word
    assert run("view", "--help").stdout == out


def test_a_core_command_after_an_option_runs(tmp_path):
    proc = run("info", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip()
    mesh = tmp_path / "m.off"
    mesh.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    out = tmp_path / "x.png"
    proc = run("--width", "40", "render", str(mesh), "--height", "30", "-o", str(out), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    from PIL import Image

    assert Image.open(out).size == (40, 30)
