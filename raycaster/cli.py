"""``raycast render | info | bench`` (also ``python -m raycaster``). Headless: no GL here."""
from __future__ import annotations

import argparse
import math
import os
import sys
import warnings

import numpy as np

from .accel import CHOICES as ACCEL_CHOICES

ASSETS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "assets")
DEFAULT_SCENE = os.path.join(ASSETS, "showcase.scn")

VECTOR_OPTIONS = ("--eye", "--towards", "--up")


class CliError(Exception):
    """A user error: printed as one line, exit status 2."""


def default_scene_path() -> str:
    return DEFAULT_SCENE


def _join_vector_options(argv: list[str]) -> list[str]:
    """Let ``--eye -2,0,5`` work like ``--eye=-2,0,5`` (argparse would take the value
    for an option because it starts with '-')."""
    out = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in VECTOR_OPTIONS and i + 1 < len(argv):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
        else:
            out.append(a)
            i += 1
    return out


def parse_vector(text: str, name: str) -> np.ndarray:
    parts = text.split(",")
    try:
        v = np.array([float(p) for p in parts])
    except ValueError:
        raise CliError(f"{name} must be three numbers X,Y,Z, got {text!r}") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise CliError(f"{name} must be three finite numbers X,Y,Z, got {text!r}")
    return v


def positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive whole number, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive whole number, got {text!r}")
    return v


def finite_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def add_camera_options(p: argparse.ArgumentParser) -> None:
    """The camera and shading options shared by ``render`` and the viewer."""
    p.add_argument("--half-angle", type=finite_float, metavar="DEGREES",
                   help="horizontal frustum half-angle in degrees (replaces the scene camera's)")
    p.add_argument("--eye", metavar="X,Y,Z", help="eye point (replaces the camera's)")
    p.add_argument("--towards", metavar="X,Y,Z", help="towards direction (replaces the camera's)")
    p.add_argument("--up", metavar="X,Y,Z", help="up direction (replaces the camera's)")


def camera_from_args(scene, args, width: int, height: int):
    """``Scene.camera`` (or the default camera for a bare mesh) with each given option
    replacing only its own field; nothing is refit."""
    cam = scene.camera_or_default(width, height)
    changes = {}
    for name in ("eye", "towards", "up"):
        text = getattr(args, name, None)
        if text is not None:
            changes[name] = parse_vector(text, "--" + name)
    if getattr(args, "half_angle", None) is not None:
        changes["half_angle"] = math.radians(args.half_angle)
    try:
        return cam.replace(**changes) if changes else cam
    except ValueError as exc:
        raise CliError(str(exc)) from None


def build_parser() -> argparse.ArgumentParser:
    from .shading import MODES

    parser = _Parser(prog="raycast", description="Ray-cast 3D scenes (.scn) and meshes.")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)

    r = sub.add_parser("render", help="render a scene or mesh to a PNG or .npy file")
    r.add_argument("input", nargs="?", help="a .scn scene or a mesh file (default: the showcase scene)")
    r.add_argument("-o", "--output", required=True, help="output .png or .npy (replaced if it exists)")
    r.add_argument("--width", type=positive_int, default=640)
    r.add_argument("--height", type=positive_int, default=480)
    r.add_argument("--mode", choices=MODES, default="shaded")
    add_camera_options(r)
    r.add_argument("--flat-normals", action="store_true", help="face normals on meshes")
    r.add_argument("--no-shadows", action="store_true", help="no shadow rays")
    r.add_argument("--accel", choices=ACCEL_CHOICES, default="auto",
                   help="acceleration structure for shadow rays over the analytic shapes "
                        "(same image with each; auto: none for a handful of shapes, else the fastest)")

    i = sub.add_parser("info", help="print what a scene or mesh holds")
    i.add_argument("input", nargs="?", help="a .scn scene or a mesh file (default: the showcase scene)")

    try:
        from . import bench
    except ImportError:
        bench = None
    if bench is not None and hasattr(bench, "add_parser"):
        bench.add_parser(sub)
    return parser


def load(path: str | None):
    from .scenefile import load_scene

    path = path or default_scene_path()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            scene = load_scene(path)
    except (ValueError, OSError) as exc:
        raise CliError(str(exc)) from None
    for w in caught:
        print(f"raycast: warning: {w.message}", file=sys.stderr)
    for n in scene.notices:
        print(f"raycast: notice: {n}", file=sys.stderr)
    return scene


def cmd_render(args) -> int:
    from .images import camera_text, save_png
    from .render import render

    out = args.output
    ext = os.path.splitext(out)[1].lower()
    if ext not in (".png", ".npy"):
        raise CliError(f"{out}: output must end in .png or .npy")
    outdir = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(outdir):
        raise CliError(f"{out}: folder {outdir} does not exist")
    scene = load(args.input)
    cam = camera_from_args(scene, args, args.width, args.height)
    res = render(scene, cam, args.width, args.height, args.mode, shadows=not args.no_shadows,
                 smooth=not args.flat_normals, accel=args.accel)
    try:
        if ext == ".npy":
            np.save(out, res.array())
        else:
            save_png(res.rgb, out, camera_text(cam, args.input or default_scene_path(), args.mode))
    except OSError as exc:
        raise CliError(f"{out}: cannot write: {exc.strerror or exc}") from None
    return 0


def cmd_info(args) -> int:
    scene = load(args.input)
    print(scene.describe())
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(_join_vector_options(argv))
    if args.command is None:
        parser.print_help()
        return 2
    try:
        if args.command == "render":
            return cmd_render(args)
        if args.command == "info":
            return cmd_info(args)
        if args.command == "bench":
            from . import bench

            return bench.run(args)
    except CliError as exc:
        print(f"raycast: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    parser.print_help()
    return 2
