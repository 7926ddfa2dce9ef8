"""Limits on the image sizes a caller or a user can ask for, checked before anything is
allocated.

An image of W×H pixels is refused when a side is larger than ``MAX_IMAGE_SIDE`` or
W·H is larger than ``MAX_IMAGE_PIXELS``; ``image_size`` checks the arguments of
``render``, ``View`` and ``ProgressiveRenderer`` (a ``TypeError`` for what is not a
whole number: 64.7 or True is refused, not truncated; numpy integers are whole numbers).
The command line and the viewer also check that the framebuffers fit in the memory the
process can have (``image_memory_problem``: ``BYTES_PER_PIXEL`` for each pixel against
the physical memory and the address-space limit, ``ulimit -v``), and the viewer its
window against the OpenGL texture limit of the machine.

The limits are generous: ``MAX_IMAGE_PIXELS`` is more than a hundred 1920×1080 images.
They are constants, not options: an image past them is refused with a message naming
the limit. The memory one moves with the machine: more memory, or a wider ``ulimit -v``,
lets a larger image through.
"""
from __future__ import annotations

import operator
import os

#: the longest side of an image, in pixels
MAX_IMAGE_SIDE = 32768
#: the most pixels of an image (16384×16384, 2^28)
MAX_IMAGE_PIXELS = 2 ** 28
#: memory an image needs per pixel, in bytes: the one-shot render's framebuffers (8-bit
#: colour 3, depth 8, primitive id 4, normal 12 and linear colour 12: 39 bytes; the
#: progressive renderer's are fewer, 27) and room for the file's copy of the colours
BYTES_PER_PIXEL = 48


class ImageTooLarge(ValueError):
    """An image size past a limit of this module (the message names the limit)."""


def _side(value, name: str) -> int:
    if isinstance(value, bool) or type(value).__name__ == "bool_" or not hasattr(type(value), "__index__"):
        raise TypeError(f"image {name} must be a whole number of pixels, got {value!r}")
    return operator.index(value)


def image_size(width, height) -> tuple[int, int]:
    """``(width, height)`` as ints once they are a valid image size: ``TypeError`` for
    what is not a whole number (a float, even 64.0, a bool, a string), ``ValueError``
    (``ImageTooLarge`` past a limit) for a side below 1 or past ``MAX_IMAGE_SIDE``, or
    more than ``MAX_IMAGE_PIXELS`` pixels."""
    w, h = _side(width, "width"), _side(height, "height")
    for name, n in (("width", w), ("height", h)):
        if n < 1:
            raise ValueError(f"image size {w}×{h}: the {name} must be at least 1 pixel")
        if n > MAX_IMAGE_SIDE:
            raise ImageTooLarge(f"image size {w}×{h}: the {name} is larger than the limit of {MAX_IMAGE_SIDE} "
                                f"pixels a side (raycaster.limits.MAX_IMAGE_SIDE)")
    if w * h > MAX_IMAGE_PIXELS:
        raise ImageTooLarge(f"image size {w}×{h}: {w * h:,} pixels, more than the limit of {MAX_IMAGE_PIXELS:,} "
                            f"(raycaster.limits.MAX_IMAGE_PIXELS)")
    return w, h


def _gib(n: float) -> str:
    return f"{n / 2 ** 30:.1f} GiB"


def memory_available() -> tuple[int, str] | None:
    """The bytes this process can still take and what bounds them (the physical memory
    or the address-space limit, ``ulimit -v``, less what is in use), in words; None
    where neither is known."""
    bounds = []
    try:
        pages, page = os.sysconf("SC_PHYS_PAGES"), os.sysconf("SC_PAGE_SIZE")
        if pages > 0 and page > 0:
            bounds.append((pages * page, f"the {_gib(pages * page)} of the machine's physical memory"))
    except (ValueError, OSError, AttributeError):
        pass
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    except (ImportError, OSError, ValueError):
        soft = None
    if soft is not None and soft != resource.RLIM_INFINITY:
        used = 0
        try:
            with open("/proc/self/statm") as fh:
                used = int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
        except (OSError, ValueError, IndexError):
            pass
        left = max(soft - used, 0)
        bounds.append((left, f"the {_gib(left)} that the address-space limit (ulimit -v, {_gib(soft)}) leaves"))
    return min(bounds) if bounds else None


def image_memory_problem(width: int, height: int) -> str | None:
    """Why a ``width``×``height`` image does not fit in the memory this process can
    have (``BYTES_PER_PIXEL`` a pixel), as one line; None when it fits (or nothing is
    known about the memory)."""
    need = int(width) * int(height) * BYTES_PER_PIXEL
    have = memory_available()
    if have is None or need <= have[0]:
        return None
    return (f"a {width}×{height} image needs {_gib(need)} of memory ({BYTES_PER_PIXEL} bytes a pixel, "
            f"raycaster.limits.BYTES_PER_PIXEL), more than {have[1]}")


# ------------------------------------------------------------------ mesh files
# Checked by raycaster.meshfiles.load_mesh_file before (and, for archives, while) trimesh reads a
# mesh. Ten times the largest mesh the benchmark renders (4M triangles) fits each of them: a
# 40M-triangle mesh is about 1.6 GB as .obj, 2.0 GB as binary .stl, 0.8 GB as .ply or .glb,
# and unpacks to 3.5 GB from .3mf.

#: the largest mesh file, and the largest file it names (an .obj's .mtl, a .gltf's buffers), in bytes (4 GiB)
MAX_MESH_FILE_BYTES = 2 ** 32
#: the most that an archive (.zip, .3mf, .3dxml, .zae, .tar.gz, .bz2, a zipped .dae) and the archives
#: inside it may unpack to in all, in bytes (4 GiB); declared sizes are checked before anything is
#: unpacked, and the bytes are counted while they are
MAX_MESH_UNPACKED_BYTES = 2 ** 32
#: an archive may unpack to at most this many times its own size (mesh data compresses 3-10 times;
#: compression bombs a thousand times and more) ...
MAX_UNPACK_RATIO = 100
#: ... except that any archive may unpack to this many bytes (64 MiB), whatever its size
UNPACK_RATIO_FLOOR = 2 ** 26
#: the most triangles a mesh file may hold, every instance of a scene's node counted (2^26, 67,108,864)
MAX_MESH_TRIANGLES = 2 ** 26
#: a mesh's vertices, in world units (after the matrices of the groups around it), within
#: this of the origin, and its size (the largest side of its bounds) at least
#: MIN_MESH_SIZE. Meshes are intersected in float32 (Embree): measured on an icosphere
#: alone, hits were lost from a radius of 1e13 up and of 1e-19 down; the limits keep a
#: factor of 100 from those.
MAX_MESH_COORDINATE = 1e11
MIN_MESH_SIZE = 1e-17
#: the most pixels of one texture image (a material's texture file, an image a mesh file
#: names or embeds), checked from the image's header before it is decoded: 2^26, an 8192×8192
#: image (256 MiB as RGBA); a larger one is a notice and is not drawn
MAX_TEXTURE_PIXELS = 2 ** 26


# ------------------------------------------------------------------ scene files
# Checked by raycaster.scenefile while it reads a .scn file, each with a message naming
# the file, the line and the constant.

#: every number in a scene file is 0 or has a magnitude of at most this ...
MAX_COORDINATE = 1e30
#: ... and at least this. Within the range, the squares and cubes of coordinates, sizes
#: and their ratios that the intersection tests form stay finite and normal in float64
#: (a sphere of radius 1e155 squares to infinity; one of radius 1e-200 to zero)
MIN_MAGNITUDE = 1e-30
#: a group's matrix, with those of the groups around it, may scale by at most this and
#: by at least its inverse: the entries of its linear part and of that part's inverse
#: are at most this in magnitude
MAX_GROUP_SCALE = 1e10
#: the deepest nesting of begin … end groups (in all the files of a scene)
MAX_GROUP_DEPTH = 1000
#: the deepest nesting of included files (the opened file including one is depth 1)
MAX_INCLUDE_DEPTH = 50
#: the most include commands a scene may carry out, in all its files (a file that
#: includes another twice, which includes another twice, ... doubles at each level)
MAX_INCLUDED_FILES = 10_000
#: the most primitives a scene may hold: 200 times the benchmark's 100,000 spheres, or
#: 5 times its 4M triangles written as one tri command each
MAX_PRIMITIVES = 20_000_000
