"""Textures: the cost of a mesh's own appearance in the finished frame.

The bench's bumpy sphere (the peers' mesh, headlight) rendered untextured, with a
1024×1024 base-colour texture on spherical UVs, and with vertex colours, each frame
``Tracer.render_into`` on two threads into framebuffers allocated once, in rounds that
time every variant in turn (medians of per-round ratios against the untextured frame).
"""
from __future__ import annotations

import io
import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from raycaster.appearance import MeshAppearance
from raycaster.meshes import Mesh
from raycaster.render import View
from raycaster.scene import Material, Scene, headlight
from raycaster.textures import ImageSource, TextureRef

from ..table import Table
from .config import Config
from .scenes import bumpy_sphere, mesh_camera
from .stages import _Frame
from .timing import ratio, rounds

#: the target: the textured frame at most this many times the untextured one
TARGET_TEXTURED = 1.25
TEXTURE_SIDE = 1024


def _texture_png(side: int) -> bytes:
    from PIL import Image

    rng = np.random.default_rng(3)
    img = Image.fromarray(rng.integers(0, 256, (side, side, 4), dtype=np.uint8), "RGBA")
    buf = io.BytesIO()
    img.save(buf, "PNG")
    return buf.getvalue()


def _scene(v, f, appearance, name) -> Scene:
    return Scene([Mesh(v, f, name=name, appearance=appearance)], [], [headlight()], None, (0, 0, 0),
                 (0.3, 0.3, 0.3), path=name)


def textured_scenes(triangles: int) -> dict[str, Scene]:
    """The bumpy sphere untextured, textured (spherical UVs, one 1024² image) and
    vertex-coloured."""
    v, f = bumpy_sphere(triangles)
    n = v / np.linalg.norm(v, axis=1)[:, None]
    uv = np.stack([(np.arctan2(-n[:, 2], n[:, 0]) + math.pi) / (2 * math.pi), np.arccos(-n[:, 1]) / math.pi], -1)
    corner_uv = np.ascontiguousarray(uv[f].reshape(len(f), 6))
    ref = TextureRef(ImageSource(("bench", "texture"), "the bench's texture", data=_texture_png(TEXTURE_SIDE)))
    tex = MeshAppearance(materials=[Material(kd=np.ones(3), base_tex=ref)], face_part=np.zeros(len(f), np.int32),
                         corner_uv=corner_uv)
    rgba = np.concatenate([0.5 + 0.5 * n, np.ones((len(v), 1))], axis=1)
    coloured = MeshAppearance(corner_colour=np.ascontiguousarray(rgba[f].reshape(len(f), 12)))
    return {"untextured": _scene(v, f, None, "bumpy sphere"), "textured": _scene(v, f, tex, "textured sphere"),
            "vertex colours": _scene(v, f, coloured, "coloured sphere")}


def section_textures(cfg: Config, ctx: dict) -> list[Table]:
    """The finished frame of the bumpy sphere with and without its own appearance."""
    W, H = cfg.peer_size
    scenes = textured_scenes(cfg.peer_triangles)
    cam = mesh_camera(scenes["untextured"])
    frames = {name: _Frame(View(s, cam, W, H)) for name, s in scenes.items()}
    with ThreadPoolExecutor(2) as pool:
        times = rounds({name: (lambda fr=fr: fr.frame(pool)) for name, fr in frames.items()}, cfg.repeats)
    tab = Table("textures", f"textures: the finished shaded frame at {W}x{H}, {cfg.peer_triangles:,}-triangle mesh, "
                "headlight, 2 threads (medians of rounds)", ["frame", "ms", "x untextured"])
    for name in frames:
        tab.add(name, 1e3 * float(np.median(times[name])), ratio(times, "untextured", name))
    got = ratio(times, "untextured", "textured")
    tab.notes.append(f"target: textured frame <= {TARGET_TEXTURED} x the untextured one: {got:.2f} x -> "
                     + ("met" if got <= TARGET_TEXTURED else "MISSED"))
    return [tab]
