"""The named records the tile kernel's stages pass one another, and the constants the
kernels share with the numpy code around them.

A record is a ``NamedTuple`` of arrays and numbers, made by numpy before the kernel
runs and read field by field in compiled code (``pk.normal[0, k]``), so no stage
depends on the position of a value in a tuple. A table whose fields all have a row per
item (the materials, the lights, the lattices) is one array of numpy records instead
(``lights[j].colour``): compiled code passes an array as several values, so a table of
one array rather than a dozen compiles faster into every function that takes it. The
per-scene records (``MeshTables``, ``Materials``) are made once per scene, the per-view
ones (``Rays``, ``Lights``, ``Options``) once per camera and options; ``Packet`` is one
thread's workspace, reused for every packet of every call; ``Lattices`` is the one
description of which pixels a call traces, from the progressive renderer's passes to the
kernel.

Every record's field types are the same for every scene (empty arrays where a scene
has no meshes or no lights), so the stages that read them compile once for all
scenes; only the driver and the walk of the shapes' structure come in variants.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .. import embree as E
from .colour import SRGB_GUESS, SRGB_THRESHOLDS
from .jit import helper
from .rays import WIDTH

#: the display modes, as the kernel reads them
SHADED, FLAT, NORMALS, IDS, DEPTH, UV = range(6)
MODE_CODES = {"shaded": SHADED, "flat": FLAT, "normals": NORMALS, "ids": IDS, "depth": DEPTH, "uv": UV}
#: the kinds of light (an area light shades as a point light at its centre)
DIRECTIONAL, POINT, SPOT = range(3)
LIGHT_CODES = {"directional": DIRECTIONAL, "point": POINT, "spot": SPOT}

# Shadow-ray origins are offset along the geometric normal by an amount that scales
# with the magnitudes involved (Ray Tracing Gems ch. 6): the error of a hit point is
# a few ulps of |origin| + |point| + t in the precision that computed it.
MESH_OFFSET = 2.0 ** -16    # hits computed by Embree in float32 (2^7 float32 ulps)
SHAPE_OFFSET = 2.0 ** -40   # hits computed here in float64 (2^12 float64 ulps)

#: the largest float32 far bound (Embree's rays are float32): 3e38
F32_MAX = np.float32(3.0e38)
#: the far bound of a primary ray that no shape has shortened: nextafter(3e38) in float32
TFAR = np.nextafter(F32_MAX, np.float32(np.inf))
#: the far bound of a shadow ray, clamped to float32 (3e38 in float64)
SHADOW_TFAR_MAX = float(F32_MAX)
#: the lanes of a packet
PW = WIDTH
#: the pixels of a packet of primary rays in a rectangle: BLOCK_W × BLOCK_H = WIDTH
BLOCK_W, BLOCK_H = 4, WIDTH // 4


@helper
def has_value(mode):  # pragma: no cover - compiled
    """Whether ``mode`` writes a float value (flat, normals, shaded: the colour; uv: the
    texture coordinates); from Python ``has_value.py_func``."""
    return mode <= NORMALS or mode == UV


@helper
def has_rgb(mode):  # pragma: no cover - compiled
    """Whether ``mode`` writes 8-bit colour in the kernel (all but depth, whose grey
    needs the whole image's range); from Python ``has_rgb.py_func``."""
    return mode != DEPTH


#: one strided lattice of pixels (a row of ``Lattices``; every field int64): the pixels
#: (x0 + i·dx, y0 + j·dy) for i < nx, j < ny, its pixel (i, j) written to row
#: dst + j·stride + i of the outputs; ``rx0, ry0, rx1, ry1`` the region of the image a
#: coarse sample stands for (read by the progressive renderer's scatter, not by the kernel)
LATTICE = np.dtype([(name, np.int64) for name in ("x0", "y0", "dx", "dy", "nx", "ny", "dst", "stride",
                                                  "rx0", "ry0", "rx1", "ry1")])
#: lattices one after another: a (R,) C-contiguous array of ``LATTICE`` records (one
#: argument to compiled code, read ``lat[r].nx``; from numpy ``lat["nx"]``). A rectangle of
#: a W-wide image into row-major framebuffers is the lattice (x0, y0, 1, 1, w, h, y0·W + x0, W).
Lattices = np.ndarray


def lattices(rows, dst=None, stride=None, regions=None) -> Lattices:
    """``Lattices`` of (R, 6) int rows (x0, y0, dx, dy, nx, ny); by default the samples of
    the lattices one after another, each row-major (dst the running count, stride nx),
    and each lattice's region its own bounding rectangle."""
    rows = np.asarray(rows, dtype=np.int64).reshape(-1, 6)
    x0, y0, dx, dy, nx, ny = (rows[:, c] for c in range(6))
    if dst is None:
        counts = nx * ny
        dst = np.cumsum(counts) - counts
    if stride is None:
        stride = nx
    if regions is None:
        regions = np.stack([x0, y0, x0 + (nx - 1) * dx + 1, y0 + (ny - 1) * dy + 1], axis=1)
    regions = np.asarray(regions, dtype=np.int64).reshape(-1, 4)
    lat = np.zeros(len(rows), LATTICE)
    for name, column in zip(LATTICE.names, (x0, y0, dx, dy, nx, ny, dst, stride, *regions.T), strict=True):
        lat[name] = column
    return lat


def lattice_count(lat: Lattices) -> int:
    """The samples of all the lattices."""
    return int(np.sum(lat["nx"] * lat["ny"]))


#: no lattices (a call that traces samples)
NO_LATTICES = lattices(np.empty((0, 6), np.int64))
#: no samples (a call that traces lattices)
NO_SAMPLES = np.empty(0, np.float64)


class Rays(NamedTuple):
    """What primary rays are made of (``kernels.camera``): ``cam`` the camera constants,
    ``a_tab`` the column table, ``eye32`` the eye in float32 (Embree's origin)."""

    cam: np.ndarray
    a_tab: np.ndarray
    eye32: np.ndarray


class MeshTables(NamedTuple):
    """The meshes as the kernel reads them (empty arrays in a scene without meshes):
    ``ids`` (G,) int32 the primitive id of Embree geometry g; ``face_offset`` (G,) int64
    its first global face; ``first_copy`` (F,) int64 the first copy of each face, or
    empty where no meshes share a triangle; ``corner`` (F, 9) float32 corner normals;
    ``face`` (F, 3) float32 face normals."""

    ids: np.ndarray
    face_offset: np.ndarray
    first_copy: np.ndarray
    corner: np.ndarray
    face: np.ndarray


#: one material as the kernel reads it (a row of ``Materials.rows``): ``base`` e +
#: ka·ambient; ``kd``, ``ks``, ``ka``, ``e`` (3,) float64; ``shiny`` the Phong exponent;
#: ``alpha`` the factor's alpha, below ``cutoff`` absent where ``cut_out`` (glTF
#: ``MASK``); ``normal_scale`` the normal map's scale; ``base_tex``, ``emissive_tex``,
#: ``normal_tex`` int32 texture slots (−1: none); flags (uint8, 0 or 1): ``specular``
#: (ks is not black), ``unlit`` (B + e, no lighting), ``cut_out``
MATERIAL = np.dtype([("base", np.float64, (3,)), ("kd", np.float64, (3,)), ("ks", np.float64, (3,)),
                     ("ka", np.float64, (3,)), ("e", np.float64, (3,)), ("shiny", np.float64),
                     ("alpha", np.float64), ("cutoff", np.float64), ("normal_scale", np.float64),
                     ("base_tex", np.int32), ("emissive_tex", np.int32), ("normal_tex", np.int32),
                     ("specular", np.uint8), ("unlit", np.uint8), ("cut_out", np.uint8)], align=True)


class Materials(NamedTuple):
    """The materials as the kernel reads them: ``of_prim`` (P,) int64 each primitive's
    material row; ``rows`` (M,) ``MATERIAL`` records (one array: compiled code passes
    one argument, not one per field)."""

    of_prim: np.ndarray
    rows: np.ndarray


class Appearance(NamedTuple):
    """The meshes' own appearance, in the global face order (each array empty where no
    mesh has the thing, or where the view draws every part in its ``.scn`` material):
    ``face_material`` (F,) int32 a face's own material (−1: the primitive's);
    ``corner_uv`` (F, 6), ``corner_colour`` (F, 12) RGBA, ``face_colour`` (F, 4) RGBA
    float64; ``corner_tangent`` (F, 12) float32 xyz and handedness per corner (where a
    part has a normal map). The textures: ``img_data`` uint8 RGBA8 rows of every image,
    ``img_offset`` (I,) int64, ``img_size`` (I, 2) int64 (width, height);
    ``slot_image`` (S,) int64, ``slot_wrap`` (S, 2) int8, ``slot_xform`` (S, 2, 3)
    float64; ``srgb`` (256,) the 8-bit sRGB decode; ``ambient`` (3,) the scene's;
    ``centre`` (3,) the scene's centre (a plane's texture counts in scene units)."""

    face_material: np.ndarray
    corner_uv: np.ndarray
    corner_colour: np.ndarray
    face_colour: np.ndarray
    corner_tangent: np.ndarray
    img_data: np.ndarray
    img_offset: np.ndarray
    img_size: np.ndarray
    slot_image: np.ndarray
    slot_wrap: np.ndarray
    slot_xform: np.ndarray
    srgb: np.ndarray
    ambient: np.ndarray
    centre: np.ndarray


#: one light as the kernel reads it (a row of ``Lights``): ``kind`` (``DIRECTIONAL``,
#: ``POINT``, ``SPOT``); ``colour``, ``position``, ``direction`` (the way the light
#: travels), ``attenuation`` (ca, la, qa) (3,) float64; ``cos_cut`` a spot's cosine of
#: the cutoff; ``dropoff``; ``casts`` (uint8, 0 or 1): it casts shadow rays
LIGHT = np.dtype([("kind", np.int64), ("colour", np.float64, (3,)), ("position", np.float64, (3,)),
                  ("direction", np.float64, (3,)), ("attenuation", np.float64, (3,)), ("cos_cut", np.float64),
                  ("dropoff", np.float64), ("casts", np.uint8)], align=True)
#: the lights of a view: a (L,) array of ``LIGHT`` records (none where the mode has no
#: lighting), read ``lights[j].colour`` in compiled code
Lights = np.ndarray


#: the view's options as the kernel reads them (``Options``): ``mode`` (``SHADED`` ...),
#: ``off_min`` the least shadow-ray offset, ``eye_max`` the eye's largest coordinate,
#: ``background`` (3,) float64, ``miss_rgb`` (3,) uint8 a miss's 8 bits,
#: ``thresholds``/``guess`` the sRGB tables of ``kernels.colour``; flags (uint8, 0 or 1):
#: ``smooth`` (interpolated mesh normals), ``cut_outs`` (some of the appearance drawn is
#: cut out)
OPTIONS = np.dtype([("mode", np.int64), ("off_min", np.float64), ("eye_max", np.float64),
                    ("background", np.float64, (3,)), ("thresholds", np.float64, SRGB_THRESHOLDS.shape),
                    ("guess", np.uint8, SRGB_GUESS.shape), ("miss_rgb", np.uint8, (3,)), ("smooth", np.uint8),
                    ("cut_outs", np.uint8)], align=True)
#: a (1,) array of one ``OPTIONS`` record; the stages take the record (``options[0]``)
Options = np.ndarray


def options(mode, smooth, cut_outs, off_min, eye_max, background, miss_rgb) -> Options:
    """The ``Options`` of a view."""
    opts = np.zeros(1, OPTIONS)
    opts[0] = (int(mode), float(off_min), float(eye_max), background, SRGB_THRESHOLDS, SRGB_GUESS, miss_rgb,
               bool(smooth), bool(cut_outs))
    return opts


class Outputs(NamedTuple):
    """Where samples are written, row i for sample i: ``t`` (N,) float64, ``ids`` (N,)
    int32, ``normals``, ``value`` (N, 3) float32 (the uv mode: u, v, 0), ``rgb`` (N, 3)
    uint8 (``value`` and ``rgb`` empty where the mode writes none)."""

    t: np.ndarray
    ids: np.ndarray
    normals: np.ndarray
    value: np.ndarray
    rgb: np.ndarray


class Tables(NamedTuple):
    """What the kernel reads of every view besides the pixels to trace, the shapes'
    table and the appearance (passed on their own: None where a view has none, so that
    their code is compiled only for the views that need it): ``rays``, ``meshes``
    (``MeshTables``), ``materials``, ``lights``, ``options``."""

    rays: Rays
    meshes: MeshTables
    materials: Materials
    lights: Lights
    options: Options


#: the fields of a ``Packet``: name, numpy type, shape (a flag is uint8: 0 or 1)
_FIELDS = (("ray", np.uint32, (E.packet_words(PW),)), ("ray32", np.float32, (E.packet_words(PW),)),
           ("valid", np.int32, (PW,)), ("shadow", np.uint32, (12 * PW,)), ("shadow32", np.float32, (12 * PW,)),
           ("svalid", np.int32, (PW,)), ("x", np.float64, (PW,)), ("y", np.float64, (PW,)), ("dst", np.int64, (PW,)),
           ("d", np.float64, (3, PW)), ("t", np.float64, (PW,)), ("pid", np.int64, (PW,)),
           ("face", np.int64, (PW,)), ("row", np.int64, (PW,)), ("p", np.float64, (3, PW)),
           ("normal", np.float64, (3, PW)), ("geometric", np.float64, (3, PW)), ("material", np.int64, (PW,)),
           ("hit", np.uint8, (PW,)), ("kd", np.float64, (3, PW)), ("flat", np.float64, (3, PW)),
           ("unlit", np.uint8, (PW,)), ("uv", np.float64, (2, PW)), ("colour", np.float64, (3, PW)),
           ("offset", np.float64, (PW,)), ("ldir", np.float64, (3, PW)), ("nl", np.float64, (PW,)),
           ("scale", np.float64, (PW,)), ("live", np.uint8, (PW,)), ("wo", np.float64, (3, PW)),
           ("wd", np.float64, (3, PW)), ("wtmax", np.float64, (PW,)), ("wskip", np.int64, (PW,)),
           ("wt", np.float64, (PW,)), ("wk", np.int64, (PW,)), ("wblocked", np.uint8, (PW,)),
           ("shadow_rays", np.int64, (1,)))
#: fields that are a float32 view of the one before them (the same bytes)
_VIEWS = ("ray32", "shadow32")


def _packet_dtype() -> np.dtype:
    """The record type of a ``Packet``: Embree's buffers first, each at a multiple of 64
    bytes from the record's start (the record itself 64-byte aligned), the views on their
    words, the lanes' values after them."""
    names, formats, offsets = [], [], []
    at = 0
    for name, kind, shape in _FIELDS:
        if name in _VIEWS:
            offsets.append(offsets[-1])
        else:
            step = E.ALIGN if kind in (np.uint32, np.int32) else 8
            at = -(-at // step) * step
            offsets.append(at)
            at += int(np.prod(shape)) * np.dtype(kind).itemsize
        names.append(name)
        formats.append((kind, shape))
    return np.dtype({"names": names, "formats": formats, "offsets": offsets,
                     "itemsize": -(-at // E.ALIGN) * E.ALIGN})


#: One thread's workspace: the values of a packet's PW lanes, reused for every packet, as
#: one record (compiled code passes a record as a pointer, where it passes a tuple of
#: arrays array by array, field by field, to every stage: seconds of compiling).
#:
#: Embree's packets: ``ray`` (RTCRayHit8, uint32 words) with ``ray32`` its float32 view
#: and ``valid``; ``shadow`` (RTCRay8) with ``shadow32`` and ``svalid`` (64-byte aligned).
#: Per lane: ``x``, ``y`` the image position and ``dst`` the output row; ``d`` (3, PW)
#: the direction; ``t``, ``pid``, ``face`` (−1: a shape), ``row`` (the shape table's,
#: −1: none) of the nearest hit; ``p`` the hit point, ``normal`` the shading normal,
#: ``geometric`` a shape's normal, ``material``, ``hit`` (a hit, shaded);
#: ``kd`` (3, PW) the base colour B, ``flat`` the flat mode's colour, ``unlit`` (B + e,
#: no lights), ``uv`` (2, PW) the texture coordinates (NaN: none);
#: ``colour`` (3, PW) the running colour, ``offset`` the shadow ray's; for the light at
#: hand ``ldir`` its unit direction, ``nl`` N·L, ``scale`` its attenuation and spot factor,
#: ``live`` still lit. The shapes' walk reads ``wo``, ``wd`` (3, PW), ``wtmax``,
#: ``wskip`` and writes ``wt``, ``wk``, ``wblocked``. ``shadow_rays`` (1,) counts the
#: shadow rays cast. ``hit``, ``unlit``, ``live`` and ``wblocked`` are flags (0 or 1).
Packet = _packet_dtype()

#: ``Packet.wskip`` of a lane the walk passes by (``kernels.walk.OFF``)
_OFF = -3


def packet() -> np.ndarray:
    """A fresh workspace: a (1,) array of one ``Packet`` record at a 64-byte aligned
    address (allocated by Python, kept alive by the caller for its calls); the driver
    passes its record (``pk[0]``) to the stages."""
    pk = E.aligned_zeros(1, Packet)
    pk["wskip"] = _OFF
    return pk
