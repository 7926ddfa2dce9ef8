"""``raycast render | info | batch | bench`` (also ``python -m raycaster``). Headless: no GL here.

The benchmark (``raycaster.tools.bench``) is measurement tooling, not part of the core,
and ``raycaster.batch`` an optional extra (zarr, dask): their options are declared here
so that ``--help`` shows them, and each is imported only when its command runs.
"""
from __future__ import annotations

import argparse
import os
import sys

from .choices import ACCEL_CHOICES, MODES
from .userio import (
    CliError,
    Parser,
    add_allow_option,
    add_camera_options,
    camera_from_args,
    check_image,
    default_scene_path,
    finite_float,
    image_side,
    join_vector_options,
    load,
    plain_text,
    positive_int,
    print_error,
    start_compiling_early,
)

__all__ = ["build_parser", "main", "run"]


def add_bench_parser(sub) -> None:
    """``raycast bench``'s options (the suite itself is ``raycaster.tools.bench``)."""
    p = sub.add_parser("bench", help="run time against error, and peers on the same rays")
    p.add_argument("--quick", action="store_true", help="CI-sized run (small meshes and images)")
    p.add_argument("--out", metavar="DIR", help="also write each table as CSV and the curves as PNG plots here")
    p.add_argument("--stability", action="store_true", help="also run the accuracy and numerical stress table")
    p.add_argument("--cos426", metavar="DIR",
                   help="with --stability: a folder of the COS 426 example scenes (.scn, and teapot.off) to "
                        "check against the reference tracer (default: those rows are skipped)")
    p.add_argument("--section", metavar="WORD", action="append",
                   help="run only the sections whose number is WORD or whose title contains it "
                        "(repeatable; e.g. --section 4 --section povray; default: every section)")
    p.add_argument("--against", metavar="DIR",
                   help="a checkout of another version (e.g. git worktree add ../old COMMIT): the first-run "
                        "section runs its raycast render beside this one's, round by round")


def add_image_options(p: argparse.ArgumentParser) -> None:
    """``--width`` and ``--height``, shared by ``render`` and ``batch``."""
    p.add_argument("--width", type=image_side, default=640,
                   help="image width in pixels (default 640; at most raycaster.limits.MAX_IMAGE_SIDE)")
    p.add_argument("--height", type=image_side, default=480,
                   help="image height in pixels (default 480; width × height at most "
                        "raycaster.limits.MAX_IMAGE_PIXELS, and the image must fit in memory)")


def add_render_options(p: argparse.ArgumentParser) -> None:
    """The render options shared by ``render`` and ``batch``."""
    p.add_argument("--flat-normals", action="store_true", help="face normals on meshes")
    p.add_argument("--no-shadows", action="store_true", help="no shadow rays")
    p.add_argument("--accel", choices=ACCEL_CHOICES, default="auto",
                   help="acceleration structure for shadow rays over the analytic shapes "
                        "(same image with each; auto: none for a handful of shapes, else the fastest)")
    add_allow_option(p)


def add_batch_parser(sub) -> None:
    """``raycast batch``'s options (the command itself is ``raycaster.batch``, loaded when it runs)."""
    b = sub.add_parser("batch", help="render many views of many scenes into one Zarr store")
    b.add_argument("inputs", nargs="+", metavar="FILE", help=".scn scenes or mesh files")
    b.add_argument("--out", required=True, metavar="STORE",
                   help="the Zarr (v3) group to write: a folder, or a URL zarr opens; an existing one made by "
                        "raycast batch with the same files and options is finished, any other refused")
    add_image_options(b)
    b.add_argument("--mode", choices=MODES, action="append", dest="modes", metavar="MODE",
                   help=f"a mode to write, repeatable ({', '.join(MODES)}; default shaded)")
    add_render_options(b)
    cams = b.add_mutually_exclusive_group()
    cams.add_argument("--views", type=positive_int, default=8, metavar="N",
                      help="a turntable of N cameras around each scene, fitted to its bounds (default 8)")
    cams.add_argument("--cameras", metavar="FILE.json",
                      help="the cameras of every scene: a JSON list of objects with eye, towards, up (three "
                           "numbers each) and half_angle (radians)")
    b.add_argument("--elevation", type=finite_float, default=0.0, metavar="DEG",
                   help="the turntable's elevation above the horizontal plane in degrees (default 0: view 0 is "
                        "the camera a bare mesh gets)")
    where = b.add_mutually_exclusive_group()
    where.add_argument("--workers", type=positive_int, metavar="N",
                       help="run on a local dask cluster of N worker processes (default: in this process)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on the dask.distributed cluster at ADDRESS (e.g. tcp://host:8786); its workers "
                            "need raycaster[batch] and the input files at the same paths")
    b.add_argument("--views-per-task", type=positive_int, default=8, metavar="N",
                   help="views of one scene per task (default 8)")
    b.add_argument("--threads", type=positive_int, metavar="N",
                   help="render threads per process (default: the cores, shared among a machine's workers)")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="raycast", description="Ray-cast 3D scenes (.scn) and meshes.")
    sub = parser.add_subparsers(dest="command", parser_class=Parser)

    r = sub.add_parser("render", help="render a scene or mesh to a PNG or .npy file")
    r.add_argument("input", nargs="?", help="a .scn scene or a mesh file (default: the showcase scene)")
    r.add_argument("-o", "--output", required=True, help="output .png or .npy (replaced if it exists)")
    add_image_options(r)
    r.add_argument("--mode", choices=MODES, default="shaded")
    add_camera_options(r)
    add_render_options(r)
    r.add_argument("--no-appearance", action="store_true",
                   help="draw every mesh part in its scene or default material: no textures, vertex or face colours, "
                        "or materials of the mesh file's own")

    i = sub.add_parser("info", help="print what a scene or mesh holds")
    i.add_argument("input", nargs="?", help="a .scn scene or a mesh file (default: the showcase scene)")
    add_allow_option(i)

    add_batch_parser(sub)
    add_bench_parser(sub)
    return parser


def cmd_render(args) -> int:
    out = args.output
    ext = os.path.splitext(out)[1].lower()
    if ext not in (".png", ".npy"):
        raise CliError(f"{out}: output must end in .png or .npy")
    outdir = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(outdir):
        raise CliError(f"{out}: folder {outdir} does not exist")
    check_image(args.width, args.height)
    start_compiling_early()  # before numba is imported here
    from . import compiling
    from .images import camera_text, save_npy, save_png
    from .render import render
    from .tracer import start_compiling

    start_compiling()  # a first run: the shared kernels compile on the other core while the scene loads
    scene = load(args.input, args.allow_path)
    cam = camera_from_args(scene, args, args.width, args.height)
    with compiling.announced(compiling.scene_kind(scene)):
        res = render(scene, cam, args.width, args.height, args.mode, shadows=not args.no_shadows,
                     smooth=not args.flat_normals, accel=args.accel, appearance=not args.no_appearance)
    try:
        if ext == ".npy":
            save_npy(res.array(), out)
        else:
            save_png(res.rgb, out, camera_text(cam, args.input or default_scene_path(), args.mode,
                                               appearance=not args.no_appearance))
    except OSError as exc:
        raise CliError(f"{out}: cannot write: {exc.strerror or exc}") from None
    return 0


def cmd_info(args) -> int:
    scene = load(args.input, args.allow_path)
    print(plain_text(scene.describe()))
    return 0


def cmd_batch(args) -> int:
    try:
        from . import batch  # an optional extra: loaded for this command only
    except ImportError as exc:
        raise CliError(f"raycast batch needs the optional package {exc.name or 'zarr'}: "
                       "pip install 'raycaster[batch]' (in a checkout: pip install -e '.[batch]')") from None
    summary = batch.run(args.inputs, args.out, width=args.width, height=args.height, modes=args.modes or ["shaded"],
                        shadows=not args.no_shadows, smooth=not args.flat_normals, accel=args.accel,
                        allow=args.allow_path, views=args.views, elevation=args.elevation, cameras=args.cameras,
                        workers=args.workers, scheduler=args.scheduler, views_per_task=args.views_per_task,
                        threads=args.threads, progress=True)
    return 2 if summary.failed else 0


def cmd_bench(args) -> int:
    from .tools import bench  # measurement tooling: loaded for this command only

    return bench.run(quick=args.quick, out=args.out, stability=args.stability, cos426=args.cos426,
                     sections=args.section, against=args.against)


COMMANDS = {"render": cmd_render, "info": cmd_info, "batch": cmd_batch, "bench": cmd_bench}


def run(argv: list[str]) -> int:
    """``raycast ARGV`` for the headless commands; returns the exit status. A user's
    error is one line and status 2; Ctrl-C is left to the caller (KeyboardInterrupt)."""
    parser = build_parser()
    args = parser.parse_args(join_vector_options(argv))
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return COMMANDS[args.command](args)
    except CliError as exc:
        print_error(exc)
        return 2
    except MemoryError:
        print_error("out of memory (a smaller image, or a simpler scene, needs less)")
        return 2


def main(argv: list[str] | None = None) -> int:
    """``run`` with Ctrl-C as the one line ``raycast: interrupted`` and status 130."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        return run(argv)
    except KeyboardInterrupt:
        print("raycast: interrupted", file=sys.stderr)
        return 130
