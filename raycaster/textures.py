"""Texture images, decoded once per scene into the flat tables the kernel samples.

A material names its textures by :class:`TextureRef` (an image, a wrap mode per
axis, a UV transform); a scene gathers the references of all its materials into
*slots* and decodes each image once into one flat array (:func:`build_tables`,
:class:`TextureTables`):

- ``img_data`` uint8, every image as RGBA8 rows, row 0 the top of the image, one
  image after another; ``img_offset`` (I,) int64 where image k starts in it (in
  bytes), ``img_size`` (I, 2) int64 its (width, height) in pixels. An image is stored
  once however many slots use it (an image file by its real path, an image embedded
  in a mesh file by that file and its index there; two sources of the same pixels are
  one image too).
- ``slot_image`` (S,) int64 the image of each slot; ``slot_wrap`` (S, 2) int8 the wrap
  mode in s (u) and t (v): ``REPEAT`` 0, ``CLAMP`` 1 (clamp to edge), ``MIRROR`` 2
  (mirrored repeat); ``slot_xform`` (S, 2, 3) float64 the affine map
  ``(u', v') = A @ (u, v, 1)`` of ``KHR_texture_transform`` in glTF's own UV space
  (v down: a kernel converts uv = (u, 1 − v), applies A, and converts back), the
  identity where a slot has none.

Sampling, the same in the kernel and in the tests' oracle: the texel T at (u, v)
(v up) is bilinear in *linear* colour over the four texels around it, texel (i, j)
(column i, row j from the top) centred at ((i + ½)/W, 1 − (j + ½)/H), each of the
four wrapped by the slot's modes; the 8-bit colour channels decode through
``SRGB_TO_LINEAR`` (sRGB, threshold 0.04045), alpha is a / 255, not decoded.

Every image's size is checked from its header (Pillow reads it without decoding)
against ``raycaster.limits.MAX_TEXTURE_PIXELS`` before it is decoded: a larger one,
an unreadable one or a missing file is a notice naming it, and its slots read as
absent (-1), never an error.
"""
from __future__ import annotations

import contextlib
import hashlib
import io
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

REPEAT, CLAMP, MIRROR = 0, 1, 2
#: glTF sampler wrap codes (the GL constants) to the modes above
GLTF_WRAP = {10497: REPEAT, 33071: CLAMP, 33648: MIRROR}
#: the image files a ``.scn`` material's texture may be (read with Pillow)
IMAGE_SUFFIXES = (".bmp", ".png", ".jpg", ".jpeg", ".tga")


def _srgb_to_linear(c: np.ndarray) -> np.ndarray:
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


#: the 8-bit sRGB value k decoded to linear, k = 0 … 255: k/255 ≤ 0.04045 → (k/255)/12.92,
#: else ((k/255 + 0.055)/1.055)^2.4 (float64). The one table the kernel and the oracle use.
SRGB_TO_LINEAR = _srgb_to_linear(np.arange(256, dtype=np.float64) / 255.0)
SRGB_TO_LINEAR.setflags(write=False)

IDENTITY_XFORM = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))


class TextureError(ValueError):
    """An image that cannot be used as a texture (the message names it)."""


@dataclass(frozen=True)
class ImageSource:
    """Where an image's bytes are: a file (``path``), bytes held in memory (``data``,
    e.g. an image embedded in a ``.glb``) or an image opened by Pillow (``image``).
    ``key`` identifies the image in a scene (two sources with the same key are one
    image); ``name`` is how messages show it."""

    key: tuple
    name: str
    path: str | None = None
    data: bytes | None = field(default=None, repr=False, compare=False)
    #: an image another reader has opened (trimesh's, for the formats whose materials it reads)
    image: Any = field(default=None, repr=False, compare=False)

    @classmethod
    def file(cls, path: str, name: str | None = None) -> ImageSource:
        real = os.path.realpath(path)
        return cls(("file", real), name or path, path=real)

    def open(self):
        """The image opened lazily with Pillow (nothing decoded yet), as a context."""
        from PIL import Image

        if self.image is not None:
            return contextlib.nullcontext(self.image)  # not ours to close
        return Image.open(self.path if self.path is not None else io.BytesIO(self.data))


def _wrap_problem(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def probe(source: ImageSource) -> tuple[int, int]:
    """(width, height) of ``source`` from its header, checked against
    ``MAX_TEXTURE_PIXELS``; TextureError naming the image otherwise."""
    from PIL import Image

    from . import limits as L

    try:
        with source.open() as img:
            w, h = img.size
    except FileNotFoundError:
        raise TextureError(f"texture {source.name}: not found") from None
    except Image.UnidentifiedImageError:
        raise TextureError(f"texture {source.name}: not an image that can be read "
                           "(.png, .jpg, .bmp and .tga are)") from None
    except Exception as exc:  # Pillow raises many kinds for what is not an image
        raise TextureError(f"texture {source.name}: not a readable image ({_wrap_problem(exc)})") from None
    if w * h > L.MAX_TEXTURE_PIXELS:
        raise TextureError(f"texture {source.name}: {w}×{h} pixels, more than the limit of "
                           f"{L.MAX_TEXTURE_PIXELS:,} (raycaster.limits.MAX_TEXTURE_PIXELS)")
    if w < 1 or h < 1:
        raise TextureError(f"texture {source.name}: an empty image ({w}×{h})")
    return w, h


def decode(source: ImageSource) -> np.ndarray:
    """(H, W, 4) uint8 RGBA, row 0 the top: the size checked from the header first
    (``probe``), then decoded. TextureError naming the image where it cannot be."""
    probe(source)
    try:
        with source.open() as img:
            img.load()
            rgba = np.asarray(img.convert("RGBA"), dtype=np.uint8)
    except Exception as exc:
        raise TextureError(f"texture {source.name}: cannot be decoded ({_wrap_problem(exc)})") from None
    return rgba


@dataclass(frozen=True)
class TextureRef:
    """A material's use of an image: the image, its wrap modes (s, t) and its UV
    transform (2×3, glTF's own UV space; the identity where absent)."""

    source: ImageSource
    wrap: tuple[int, int] = (REPEAT, REPEAT)
    xform: tuple = IDENTITY_XFORM


@dataclass
class TextureTables:
    """The decoded images and the slots of a scene (the module docstring gives the layout)."""

    img_data: np.ndarray
    img_offset: np.ndarray
    img_size: np.ndarray
    slot_image: np.ndarray
    slot_wrap: np.ndarray
    slot_xform: np.ndarray

    @property
    def slot_count(self) -> int:
        return len(self.slot_image)

    def image(self, k: int) -> np.ndarray:
        """Image k as an (H, W, 4) uint8 view of ``img_data``."""
        w, h = (int(x) for x in self.img_size[k])
        start = int(self.img_offset[k])
        return self.img_data[start:start + 4 * w * h].reshape(h, w, 4)


def empty_tables() -> TextureTables:
    return TextureTables(np.zeros(0, np.uint8), np.zeros(0, np.int64), np.zeros((0, 2), np.int64),
                         np.zeros(0, np.int64), np.zeros((0, 2), np.int8), np.zeros((0, 2, 3), np.float64))


def build_tables(refs: list[TextureRef | None]) -> tuple[TextureTables, list[int], list[str]]:
    """The tables of ``refs`` (one slot per distinct reference, each image decoded
    once), the slot of each reference (-1 for None or an image that cannot be used)
    and the notices: one per image that cannot be used, naming it."""
    slot_of: dict[TextureRef, int] = {}
    image_of: dict[tuple, int] = {}
    by_content: dict[tuple, int] = {}  # the same pixels from two sources (a file and its copy in a .glb)
    bad: set[tuple] = set()
    images: list[np.ndarray] = []
    notices: list[str] = []
    slots: list[TextureRef] = []
    slot_images: list[int] = []
    out = []
    for ref in refs:
        if ref is None or ref.source.key in bad:
            out.append(-1)
            continue
        found = slot_of.get(ref)
        if found is None:
            k = image_of.get(ref.source.key)
            if k is None:
                try:
                    pixels = decode(ref.source)
                except TextureError as exc:
                    bad.add(ref.source.key)
                    notices.append(f"{exc}: not drawn")
                    out.append(-1)
                    continue
                same = (pixels.shape, hashlib.sha256(pixels.tobytes()).digest())
                k = image_of[ref.source.key] = by_content.setdefault(same, len(images))
                if k == len(images):
                    images.append(pixels)
            found = slot_of[ref] = len(slots)
            slots.append(ref)
            slot_images.append(k)
        out.append(found)
    if not slots:
        return empty_tables(), out, notices
    sizes = np.array([(im.shape[1], im.shape[0]) for im in images], np.int64)
    nbytes = 4 * sizes[:, 0] * sizes[:, 1]
    offset = np.concatenate([[0], np.cumsum(nbytes)[:-1]]).astype(np.int64)
    data = np.empty(int(nbytes.sum()), np.uint8)
    for im, start, n in zip(images, offset.tolist(), nbytes.tolist(), strict=True):
        data[start:start + n] = im.reshape(-1)
    tables = TextureTables(
        img_data=data, img_offset=offset, img_size=sizes,
        slot_image=np.array(slot_images, np.int64),
        slot_wrap=np.array([s.wrap for s in slots], np.int8).reshape(-1, 2),
        slot_xform=np.array([s.xform for s in slots], np.float64).reshape(-1, 2, 3))
    return tables, out, notices


def texture_transform(info: dict | None) -> tuple:
    """The 2×3 affine map of a glTF ``KHR_texture_transform`` object (offset, rotation
    in radians, scale), as the extension defines it: T · R · S with R = [[cos, sin],
    [−sin, cos]], in glTF's own UV space; the identity for None."""
    if not info:
        return IDENTITY_XFORM
    ox, oy = (float(x) for x in info.get("offset", (0.0, 0.0)))
    r = float(info.get("rotation", 0.0))
    sx, sy = (float(x) for x in info.get("scale", (1.0, 1.0)))
    c, s = np.cos(r), np.sin(r)
    return ((float(c * sx), float(s * sy), ox), (float(-s * sx), float(c * sy), oy))
