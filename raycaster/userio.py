"""What the command line and the viewer share: the user's errors, the project's own
assets, the camera options and loading a scene with its warnings printed.

A :class:`CliError` is a mistake of the user's (a missing file, a bad option value):
both front ends print it as one line and exit with status 2, never a traceback.

The assets (the showcase scene, the torus knot) live in the repository's top-level
``assets/`` folder and are installed as the package data ``raycaster/assets/``; they
are read through :mod:`importlib.resources`, so an installed ``raycast`` finds its
default scene from any folder. Headless: nothing here knows that a window exists.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import warnings
from importlib import resources

from .camera import vec3

DEFAULT_SCENE = "showcase.scn"
VECTOR_OPTIONS = ("--eye", "--towards", "--up")


class CliError(Exception):
    """A user error: printed as one line, exit status 2."""


def plain_text(text: str) -> str:
    """``text`` as valid Unicode that any UTF-8 output can carry: a file name that is
    not valid UTF-8 (a Linux name can be any bytes, which Python holds as surrogate
    escapes) gets each byte that is not part of a UTF-8 character written as ``\\xNN``;
    other text is returned unchanged. Used for messages, PNG text and window titles."""
    try:
        raw = text.encode("utf-8", "surrogateescape")
    except UnicodeEncodeError:  # a lone surrogate that is no escaped byte
        return text.encode("utf-8", "backslashreplace").decode("utf-8")
    return raw.decode("utf-8", "backslashreplace")


def print_error(message: object, prefix: str = "raycast: error: ") -> None:
    """Print one line of a user error to stderr, as ``plain_text``."""
    print(plain_text(f"{prefix}{message}"), file=sys.stderr)


# ----------------------------------------------------------------------- assets
def _assets_folder() -> str:
    """The installed package data ``raycaster/assets``, or in a source checkout (an
    editable install) the top-level ``assets/`` beside the package."""
    installed = resources.files("raycaster") / "assets"
    if installed.is_dir():
        return str(installed)
    return os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "assets")


def asset_path(name: str) -> str:
    """The path of one of the project's own assets (e.g. ``"torusknot.ply"``); a
    CliError when there is no such asset."""
    path = os.path.join(_assets_folder(), name)
    if not os.path.isfile(path):
        raise CliError(f"{name}: no such asset (looked in {os.path.dirname(path)})")
    return path


def default_scene_path() -> str:
    """The showcase scene: what ``raycast`` opens and renders without an input."""
    return asset_path(DEFAULT_SCENE)


# ---------------------------------------------------------------- option values
class Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line, exit status 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def join_vector_options(argv: list[str]) -> list[str]:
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


def parse_vector(text: str, name: str):
    """``"X,Y,Z"`` as a (3,) float64 vector; a CliError naming the option otherwise."""
    try:
        return vec3([float(p) for p in text.split(",")], name)
    except ValueError:
        raise CliError(f"{name} must be three finite numbers X,Y,Z, got {text!r}") from None


def positive_int(text: str) -> int:
    """argparse type: a whole number >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive whole number, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive whole number, got {text!r}")
    return v


def image_side(text: str) -> int:
    """argparse type: an image side in pixels, a whole number from 1 to
    ``raycaster.limits.MAX_IMAGE_SIDE``."""
    from .limits import MAX_IMAGE_SIDE

    v = positive_int(text)
    if v > MAX_IMAGE_SIDE:
        raise argparse.ArgumentTypeError(f"at most {MAX_IMAGE_SIDE} pixels (raycaster.limits.MAX_IMAGE_SIDE), "
                                         f"got {text}")
    return v


def check_image(width: int, height: int) -> None:
    """A CliError, before anything is allocated, for an image size past the limits of
    ``raycaster.limits``: the pixel count, and the memory the framebuffers need against
    what the process can have."""
    from .limits import image_memory_problem, image_size

    try:
        image_size(width, height)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    problem = image_memory_problem(width, height)
    if problem is not None:
        raise CliError(problem)


def finite_float(text: str) -> float:
    """argparse type: a finite number."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


# ----------------------------------------------------------------------- camera
def add_camera_options(p: argparse.ArgumentParser) -> None:
    """The camera options shared by ``raycast render`` and the viewer."""
    p.add_argument("--half-angle", type=finite_float, metavar="DEGREES",
                   help="horizontal frustum half-angle in degrees (replaces the scene camera's)")
    p.add_argument("--eye", metavar="X,Y,Z", help="eye point (replaces the camera's)")
    p.add_argument("--towards", metavar="X,Y,Z", help="towards direction (replaces the camera's)")
    p.add_argument("--up", metavar="AXIS|X,Y,Z",
                   help="up direction: a signed axis (+Y, +Z, -Z, ...) or a vector. A mesh file on its own is "
                        "seen from its default three-quarter view with this axis up (+Z for Z-up files); "
                        "in a scene with a camera it replaces the camera's up")


def parse_up(text: str):
    """``--up``: a signed axis (``+Z``, ``-y``, ``Y``) or ``X,Y,Z``, as a (3,) vector."""
    from .camera import parse_axis

    axis = parse_axis(text)
    if axis is not None:
        return axis
    try:
        return vec3([float(p) for p in text.split(",")], "--up")
    except ValueError:
        raise CliError(f"--up must be a signed axis (+X, -X, +Y, -Y, +Z, -Z) or three finite numbers X,Y,Z, "
                       f"got {text!r}") from None


def camera_from_args(scene, args, width: int, height: int):
    """``Scene.camera`` with each given option replacing only its own field; nothing is
    refit. A scene without a camera (a mesh file on its own) starts from its default
    view (``Scene.default_camera``) built around ``--up``. ``--half-angle`` is in degrees."""
    changes = {}
    up_text = getattr(args, "up", None)
    if up_text is not None:
        changes["up"] = parse_up(up_text)
    if scene.camera is None:
        try:
            cam = scene.default_camera(width, height, **({"up": changes.pop("up")} if "up" in changes else {}))
        except ValueError as exc:
            raise CliError(f"--up {up_text}: {exc}") from None
    else:
        cam = scene.camera
    for name in ("eye", "towards"):
        text = getattr(args, name, None)
        if text is not None:
            changes[name] = parse_vector(text, "--" + name)
    if getattr(args, "half_angle", None) is not None:
        changes["half_angle"] = math.radians(args.half_angle)
    try:
        return cam.replace(**changes) if changes else cam
    except ValueError as exc:
        raise CliError(str(exc)) from None


# ------------------------------------------------------------------------ scene
def add_allow_option(p: argparse.ArgumentParser) -> None:
    """``--allow-path DIR`` (repeatable), shared by ``render``, ``info`` and the viewer."""
    p.add_argument("--allow-path", action="append", default=[], metavar="DIR", dest="allow_path",
                   help="let a scene read files (meshes, includes, textures) from DIR as well as from its "
                        "own folder (repeatable)")


def allowed_folders(dirs) -> tuple[str, ...]:
    """The ``--allow-path`` folders as given; a CliError for one that is not a folder."""
    dirs = tuple(dirs or ())
    for d in dirs:
        if not os.path.isdir(d):
            raise CliError(f"--allow-path {d}: no such folder")
    return dirs


def load(path: str | None, allow=()):
    """The scene or mesh at ``path`` (default: the showcase), its warnings and notices
    printed to stderr one a line; a CliError when it cannot be read. The files a scene
    names must lie in its folder, or in one of the ``allow`` folders (``--allow-path``)."""
    from .scenefile import load_scene

    path = path or default_scene_path()
    allow = allowed_folders(allow)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            scene = load_scene(path, allow=allow)
    except (ValueError, OSError) as exc:
        raise CliError(str(exc)) from None
    for w in caught:
        print(f"raycast: warning: {w.message}", file=sys.stderr)
    for n in scene.notices:
        print(f"raycast: notice: {n}", file=sys.stderr)
    return scene


def start_compiling_early() -> bool:
    """On a first run (an empty kernel cache, a second core), start compiling the
    kernel's callees that every scene shares on the other core now, before numba is
    loaded here (``raycaster.kernels.ahead``); the first view's tracer takes it over.
    Whether a process was started."""
    from .kernels import ahead

    return ahead.start("raycaster.tracer:ahead_calls")
