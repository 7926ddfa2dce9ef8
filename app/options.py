"""The viewer's command-line options, without the GL stack: ``raycast [view] [FILE]``.

The ``raycast`` script (``app.cli``) reads them to tell an option's value from the
file name, and prints their help, before anything opens a window.
"""
from __future__ import annotations

import argparse

from raycaster import cli as core_cli
from raycaster import userio
from raycaster.choices import MODES
from raycaster.userio import image_side

#: the window's size in screen coordinates when no --width / --height is given
DEFAULT_SIZE = (1024, 720)

USAGE = """raycast [FILE] [options]
       raycast view [FILE] [options]
       raycast COMMAND [options]    (COMMAND --help for its options)"""


def core_commands() -> dict[str, str]:
    """The headless commands of ``raycaster.cli`` (``render``, ``info``, ...), each
    with its one-line help."""
    for action in core_cli.build_parser()._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            return {name: helps.get(name, "") for name in action.choices}
    return {}


def build_parser(prog: str = "raycast") -> argparse.ArgumentParser:
    """The viewer's options; its help also lists the headless commands."""
    listed = {**core_commands(), "view": "open the viewer (the same as without a command)"}
    width = max(map(len, listed)) + 2
    commands = "\n".join(f"  {name:<{width}}{text}" for name, text in listed.items())
    p = userio.Parser(
        prog=prog, usage=USAGE, formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Open the progressive ray-casting viewer on FILE, a .scn scene or a mesh\n"
                    "(default: the showcase scene), or run one of the headless commands.",
        epilog=f"commands:\n{commands}")
    p.add_argument("input", nargs="?", metavar="FILE",
                   help="a .scn scene or a mesh file (default: the showcase scene)")
    p.add_argument("--width", type=image_side, default=DEFAULT_SIZE[0],
                   help=f"window width in screen coordinates (default {DEFAULT_SIZE[0]})")
    p.add_argument("--height", type=image_side, default=DEFAULT_SIZE[1],
                   help=f"window height in screen coordinates (default {DEFAULT_SIZE[1]})")
    p.add_argument("--mode", choices=MODES, default="shaded")
    userio.add_camera_options(p)
    p.add_argument("--flat-normals", action="store_true", help="face normals on meshes")
    p.add_argument("--no-shadows", action="store_true", help="no shadow rays")
    p.add_argument("--no-appearance", action="store_true",
                   help="draw every mesh part in its scene or default material (no textures or colours of its own)")
    p.add_argument("--aa", action="store_true", help="anti-aliasing passes after the exact image")
    userio.add_allow_option(p)
    p.add_argument("--screenshot", metavar="PATH.png",
                   help="save the finished image to PATH (replacing it) and exit")
    p.add_argument("--screenshot-dir", metavar="DIR", default=".",
                   help="folder for F12 screenshots (default: the current folder)")
    return p
