"""Make the meshes and textures of the project's own scenes (run from anywhere: writes
beside this file).

    python assets/make_assets.py

``torusknot.ply``: a (2, 3) torus knot tube, 480 × 24 quads = 23,040 triangles,
centred on the origin and fitting in the unit sphere, wound counter-clockwise seen
from outside, with the tube's exact vertex normals (binary little-endian PLY).

``textured-cube.glb``: a glTF 2.0 binary with three embedded PNG images and the
appearance features a glTF part can carry: a cube with a base-colour texture
(mirrored-repeat in t, a ``KHR_texture_transform``), a base-colour factor that is not
a multiple of 1/255, a normal map without ``TANGENT`` and an emissive factor; a
cut-out card (``MASK``, ``alphaCutoff`` 0.4, clamped sampler) with float ``COLOR_0``
and ``TANGENT``; under a second node, a plinth without a material whose ``COLOR_0`` is
normalised 16-bit, and an unlit strip with an emissive texture.

``textured-can.obj`` + ``.mtl`` + ``.png``: a 24-sided can whose side (``usemtl
label``) carries the texture and whose lids (``usemtl lid``) have no UVs.

``vertex-colours.ply``: an icosphere (trimesh's, 2 subdivisions) with 8-bit RGBA
vertex colours made from the position.

``checker.png``: the texture of the textured sphere of ``showcase.scn``
(also the cube's base colour).

Deterministic: the same bytes every run (PNGs are written without compression, so
the bytes do not depend on the zlib version).
"""
from __future__ import annotations

import io
import json
import os
import struct

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))


def torus_knot(p: int = 2, q: int = 3, segments: int = 480, sides: int = 24,
               major: float = 1.0, minor: float = 0.42, tube: float = 0.17):
    """(vertices (V, 3), faces (F, 3), normals (V, 3)) of a (p, q) torus-knot tube.

    The centre line winds p times around the z axis and q times through the torus
    hole; the tube's cross-section frame at each point is the direction from the
    torus core circle to the curve, made orthogonal to the tangent (smooth and
    periodic, so the tube closes without a twist).
    """
    phi = np.arange(segments) * (2.0 * np.pi / segments)
    rad = major + minor * np.cos(q * phi)
    curve = np.stack([rad * np.cos(p * phi), rad * np.sin(p * phi), minor * np.sin(q * phi)], axis=1)
    drad = -minor * q * np.sin(q * phi)
    tangent = np.stack([drad * np.cos(p * phi) - rad * p * np.sin(p * phi),
                        drad * np.sin(p * phi) + rad * p * np.cos(p * phi),
                        minor * q * np.cos(q * phi)], axis=1)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    core = np.stack([major * np.cos(p * phi), major * np.sin(p * phi), np.zeros_like(phi)], axis=1)
    n = curve - core
    n -= np.sum(n * tangent, axis=1, keepdims=True) * tangent
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    b = np.cross(tangent, n)
    theta = np.arange(sides) * (2.0 * np.pi / sides)
    ring = np.cos(theta)[None, :, None] * n[:, None, :] + np.sin(theta)[None, :, None] * b[:, None, :]
    vertices = (curve[:, None, :] + tube * ring).reshape(-1, 3)
    normals = ring.reshape(-1, 3)
    i = np.arange(segments)[:, None]
    j = np.arange(sides)[None, :]
    a = i * sides + j
    b_ = ((i + 1) % segments) * sides + j
    c = ((i + 1) % segments) * sides + (j + 1) % sides
    d = i * sides + (j + 1) % sides
    # (T, N, B) is right-handed: around by +theta, then along T, is counter-clockwise
    # seen from outside the tube, so (a, d, c), (a, c, b) face outward.
    faces = np.concatenate([np.stack([a, d, c], -1).reshape(-1, 3), np.stack([a, c, b_], -1).reshape(-1, 3)])
    scale = 1.0 / np.max(np.linalg.norm(vertices, axis=1))
    return vertices * scale, faces, normals


def _write_ply(path: str, vertices: np.ndarray, faces: np.ndarray, field: tuple, values: np.ndarray,
               properties: str) -> None:
    """Binary little-endian PLY with float32 positions, one more per-vertex field
    (``field`` its numpy dtype entry, ``properties`` its header lines) and uint8/int32 faces."""
    vert = np.empty(len(vertices), dtype=[("p", "<f4", 3), field])
    vert["p"] = vertices
    vert[field[0]] = values
    face = np.empty(len(faces), dtype=[("k", "u1"), ("v", "<i4", 3)])
    face["k"] = 3
    face["v"] = faces
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment raycaster assets/make_assets.py\n"
        f"element vertex {len(vertices)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"{properties}element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    with open(path, "wb") as fh:
        fh.write(header.encode("ascii"))
        fh.write(vert.tobytes())
        fh.write(face.tobytes())


def write_ply(path: str, vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray) -> None:
    """Binary little-endian PLY with float32 positions and normals, uint8/int32 faces."""
    _write_ply(path, vertices, faces, ("n", "<f4", 3), normals,
               "property float nx\nproperty float ny\nproperty float nz\n")


# ------------------------------------------------------------------ textures
def png_bytes(rgba: np.ndarray) -> bytes:
    """An (H, W, 4) uint8 image (row 0 at the top) as PNG bytes, uncompressed."""
    from PIL import Image

    out = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgba, dtype=np.uint8), "RGBA").save(out, "PNG", compress_level=0)
    return out.getvalue()


def checker(n: int = 64, cells: int = 8) -> np.ndarray:
    """An n×n checker of ``cells``² cells, warm and cool, brighter towards the top left,
    with a red mark in the top-left cell (to see which way is up)."""
    j, i = np.mgrid[0:n, 0:n]
    odd = ((i * cells // n) + (j * cells // n)) % 2
    ramp = 1.0 - 0.35 * (i + j) / (2 * n - 2)
    warm = np.array([240, 200, 120]) * ramp[..., None]
    cool = np.array([60, 110, 180]) * ramp[..., None]
    rgb = np.where(odd[..., None] == 1, cool, warm)
    mark = (i < n // cells // 2) & (j < n // cells // 2)
    rgb[mark] = (220, 30, 30)
    return np.dstack([np.rint(rgb), np.full((n, n), 255)]).astype(np.uint8)


def leaf(n: int = 32) -> np.ndarray:
    """A green disc with a hole: alpha 255 inside the ring, 0 outside (a cut-out)."""
    j, i = np.mgrid[0:n, 0:n]
    r = np.hypot(i + 0.5 - n / 2, j + 0.5 - n / 2) / (n / 2)
    inside = (r < 0.95) & (r > 0.35)
    rgb = np.stack([40 + 100 * r, 150 + 80 * (1 - r), 50 + 0 * r], -1)
    return np.dstack([np.rint(rgb), np.where(inside, 255, 0)]).astype(np.uint8)


def bumps(n: int = 32) -> np.ndarray:
    """A tangent-space normal map of a 4×4 grid of round bumps (RGB = 0.5·(N + 1))."""
    j, i = np.mgrid[0:n, 0:n]
    x = np.sin(2 * np.pi * 4 * (i + 0.5) / n)
    y = np.sin(2 * np.pi * 4 * (j + 0.5) / n)
    nrm = np.stack([0.5 * x, -0.5 * y, np.ones_like(x)], -1)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    return np.dstack([np.rint(127.5 * (nrm + 1)), np.full((n, n), 255)]).astype(np.uint8)


def can_label(w: int = 64, h: int = 32) -> np.ndarray:
    """A label of horizontal stripes with a dark vertical band at u = 0 (the seam)."""
    j, i = np.mgrid[0:h, 0:w]
    stripe = (j * 4 // h) % 2
    rgb = np.where(stripe[..., None] == 1, np.array([200, 40, 40]), np.array([245, 240, 225]))
    rgb = np.where((i < 4)[..., None], np.array([30, 30, 30]), rgb)
    return np.dstack([rgb, np.full((h, w), 255)]).astype(np.uint8)


# ------------------------------------------------------------------ glTF
def cube_arrays():
    """A unit cube's 24 vertices (4 per face), normals, UVs ([0, 1]² per face, glTF's v
    down) and 12 triangles, counter-clockwise seen from outside."""
    pos, nrm, uv, tri = [], [], [], []
    for axis in range(3):
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            a, b = np.roll(np.eye(3), -axis - 1, axis=0)[:2]  # the two other axes, (a, b, n) right-handed
            if sign < 0:
                a = -a
            base = len(pos)
            for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                pos.append(0.5 * n + (du - 0.5) * a + (dv - 0.5) * b)
                nrm.append(n)
                uv.append((du, 1 - dv))
            tri += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return (np.array(pos, np.float32), np.array(nrm, np.float32), np.array(uv, np.float32),
            np.array(tri, np.uint16))


def card_arrays():
    """A vertical quad (the cut-out card) facing +z, above the cube, with float COLOR_0
    and TANGENT along +x."""
    pos = np.array([(-0.6, 0.6, 0.0), (0.6, 0.6, 0.0), (0.6, 1.8, 0.0), (-0.6, 1.8, 0.0)], np.float32)
    nrm = np.tile(np.array([0, 0, 1], np.float32), (4, 1))
    uv = np.array([(0, 1), (1, 1), (1, 0), (0, 0)], np.float32)
    colour = np.array([(1.0, 0.9, 0.8, 1.0), (0.7, 1.0, 0.6, 1.0), (0.9, 0.95, 1.0, 1.0), (1.0, 1.0, 0.3, 1.0)],
                      np.float32)
    tangent = np.tile(np.array([1, 0, 0, 1], np.float32), (4, 1))
    return pos, nrm, uv, colour, tangent, np.array([(0, 1, 2), (0, 2, 3)], np.uint16)


def plinth_arrays():
    """A flat box (the plinth under the cube, the second node scales it) without UVs, with
    16-bit normalised COLOR_0 from the position; and a strip in front of it."""
    pos, nrm, _, tri = cube_arrays()
    colour = np.rint(65535 * np.clip(np.c_[pos + 0.5, np.ones(len(pos))], 0, 1)).astype(np.uint16)
    colour[:, 1] = 40000
    strip_pos = np.array([(-0.5, 0.0, 0.52), (0.5, 0.0, 0.52), (0.5, 0.4, 0.52), (-0.5, 0.4, 0.52)], np.float32)
    strip_uv = np.array([(0, 1), (4, 1), (4, 0), (0, 0)], np.float32)
    return pos, nrm, tri, colour, strip_pos, strip_uv, np.array([(0, 1, 2), (0, 2, 3)], np.uint16)


class _Buffer:
    """The binary chunk of a GLB, built view by view (each 4-byte aligned)."""

    def __init__(self):
        self.data = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def view(self, blob: bytes, target: int | None = None) -> int:
        while len(self.data) % 4:
            self.data += b"\0"
        v = {"buffer": 0, "byteOffset": len(self.data), "byteLength": len(blob)}
        if target is not None:
            v["target"] = target
        self.data += blob
        self.views.append(v)
        return len(self.views) - 1

    def accessor(self, a: np.ndarray, kind: str, normalized: bool = False, bounds: bool = False) -> int:
        ctype = {np.float32: 5126, np.uint16: 5123, np.uint8: 5121, np.uint32: 5125}[a.dtype.type]
        target = 34963 if kind == "SCALAR" else 34962
        acc = {"bufferView": self.view(np.ascontiguousarray(a).tobytes(), target), "componentType": ctype,
               "count": int(a.size if kind == "SCALAR" else len(a)), "type": kind}
        if normalized:
            acc["normalized"] = True
        if bounds:
            acc["min"] = [float(x) for x in a.min(axis=0)]
            acc["max"] = [float(x) for x in a.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def textured_glb() -> bytes:
    """The bytes of ``textured-cube.glb`` (see the module docstring)."""
    buf = _Buffer()
    images = [{"bufferView": buf.view(png_bytes(img)), "mimeType": "image/png"} for img in (checker(), leaf(), bumps())]
    pos, nrm, uv, tri = cube_arrays()
    cube = {"attributes": {"POSITION": buf.accessor(pos, "VEC3", bounds=True), "NORMAL": buf.accessor(nrm, "VEC3"),
                           "TEXCOORD_0": buf.accessor(uv, "VEC2")},
            "indices": buf.accessor(tri, "SCALAR"), "material": 0}
    pos, nrm, uv, colour, tangent, tri = card_arrays()
    card = {"attributes": {"POSITION": buf.accessor(pos, "VEC3", bounds=True), "NORMAL": buf.accessor(nrm, "VEC3"),
                           "TEXCOORD_0": buf.accessor(uv, "VEC2"), "COLOR_0": buf.accessor(colour, "VEC4"),
                           "TANGENT": buf.accessor(tangent, "VEC4")},
            "indices": buf.accessor(tri, "SCALAR"), "material": 1}
    pos, nrm, tri, colour, spos, suv, stri = plinth_arrays()
    plinth = {"attributes": {"POSITION": buf.accessor(pos, "VEC3", bounds=True), "NORMAL": buf.accessor(nrm, "VEC3"),
                             "COLOR_0": buf.accessor(colour, "VEC4", normalized=True)},
              "indices": buf.accessor(tri, "SCALAR")}
    strip = {"attributes": {"POSITION": buf.accessor(spos, "VEC3", bounds=True),
                            "TEXCOORD_0": buf.accessor(suv, "VEC2")},
             "indices": buf.accessor(stri, "SCALAR"), "material": 2}
    transform = {"KHR_texture_transform": {"offset": [0.25, 0.0], "scale": [2.0, 2.0]}}
    doc = {
        "asset": {"version": "2.0", "generator": "raycaster assets/make_assets.py"},
        "extensionsUsed": ["KHR_texture_transform", "KHR_materials_unlit"],
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [
            {"name": "root", "children": [1, 2], "translation": [0.0, 0.5, 0.0],
             "rotation": [0.0, float(np.sin(np.pi / 12)), 0.0, float(np.cos(np.pi / 12))]},
            {"name": "cube", "mesh": 0},
            {"name": "plinth", "mesh": 1, "translation": [0.0, -0.6, 0.0], "scale": [1.5, 0.2, 1.5]},
        ],
        "meshes": [{"name": "cube", "primitives": [cube, card]}, {"name": "plinth", "primitives": [plinth, strip]}],
        "materials": [
            {"name": "checker", "pbrMetallicRoughness": {"baseColorFactor": [1.0, 0.95, 0.9, 1.0],
                                                         "baseColorTexture": {"index": 0, "extensions": transform}},
             "normalTexture": {"index": 2, "scale": 0.8}, "emissiveFactor": [0.05, 0.02, 0.0]},
            {"name": "leaf", "pbrMetallicRoughness": {"baseColorTexture": {"index": 1}},
             "normalTexture": {"index": 2}, "alphaMode": "MASK", "alphaCutoff": 0.4, "doubleSided": True},
            {"name": "glow", "pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.6, 0.9, 0.5]},
             "emissiveTexture": {"index": 3}, "emissiveFactor": [1.0, 1.0, 1.0],
             "extensions": {"KHR_materials_unlit": {}}},
        ],
        "textures": [{"sampler": 0, "source": 0}, {"sampler": 1, "source": 1}, {"source": 2}, {"source": 0}],
        "samplers": [{"wrapS": 10497, "wrapT": 33648}, {"wrapS": 33071, "wrapT": 33071}],
        "images": images,
        "accessors": buf.accessors,
        "bufferViews": buf.views,
        "buffers": [{"byteLength": len(buf.data)}],
    }
    while len(buf.data) % 4:
        buf.data += b"\0"
    doc["buffers"][0]["byteLength"] = len(buf.data)
    text = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(buf.data), 0x004E4942)
    body += bytes(buf.data)
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


# ------------------------------------------------------------------ OBJ
def can_obj(sides: int = 24, radius: float = 0.5, height: float = 1.4) -> tuple[str, str]:
    """(OBJ text, MTL text) of the can: its side in ``usemtl label`` with UVs (u around
    from +x, v up; the seam's vertices repeated), its lids in ``usemtl lid`` without."""
    k = np.arange(sides + 1)
    phi = 2 * np.pi * k / sides
    x, z = radius * np.cos(phi), -radius * np.sin(phi)
    lines = ["# raycaster assets/make_assets.py: a textured can", "mtllib textured-can.mtl", "o can"]
    for y in (-height / 2, height / 2):
        lines += [f"v {a:.6f} {y:.6f} {b:.6f}" for a, b in zip(x[:-1], z[:-1], strict=True)]
    lines += ["v 0 %.6f 0" % (-height / 2), "v 0 %.6f 0" % (height / 2)]
    lines += [f"vt {u:.6f} {v:.6f}" for v in (0.0, 1.0) for u in k / sides]
    lines.append("usemtl label")
    for i in range(sides):
        a, b = i % sides + 1, (i + 1) % sides + 1  # bottom ring, 1-based
        ta, tb = i + 1, i + 2
        lines.append(f"f {a}/{ta} {b}/{tb} {b + sides}/{tb + sides + 1}")
        lines.append(f"f {a}/{ta} {b + sides}/{tb + sides + 1} {a + sides}/{ta + sides + 1}")
    lines.append("usemtl lid")
    bottom, top = 2 * sides + 1, 2 * sides + 2
    for i in range(sides):
        a, b = i % sides + 1, (i + 1) % sides + 1
        lines.append(f"f {bottom} {b} {a}")
        lines.append(f"f {top} {a + sides} {b + sides}")
    mtl = "\n".join([
        "# raycaster assets/make_assets.py",
        "newmtl label", "Ka 0.25 0.25 0.25", "Kd 1 1 1", "Ks 0.35 0.35 0.35", "Ns 48", "map_Kd textured-can.png",
        "", "newmtl lid", "Ka 0.2 0.2 0.2", "Kd 0.73 0.74 0.76", "Ks 0.9 0.9 0.9", "Ns 120", ""])
    return "\n".join(lines) + "\n", mtl


# ------------------------------------------------------------------ PLY
def vertex_colour_sphere():
    """(vertices, faces, colours (V, 4) uint8) of trimesh's icosphere (2 subdivisions,
    radius 1), coloured by position: r, g, b = 255·(p + 1)/2 rounded, alpha 255."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    v = np.asarray(sphere.vertices)
    colours = np.c_[np.rint(255 * (v + 1) / 2), np.full(len(v), 255)].astype(np.uint8)
    return v, np.asarray(sphere.faces), colours


def write_colour_ply(path: str, vertices: np.ndarray, faces: np.ndarray, colours: np.ndarray) -> None:
    """Binary little-endian PLY with float32 positions and uchar RGBA per vertex."""
    _write_ply(path, vertices, faces, ("c", "u1", 4), colours,
               "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n")


def write_appearance_assets(folder: str) -> list[str]:
    """Write the textured and coloured assets into ``folder``; their paths."""
    out = []

    def put(name: str, data: bytes) -> None:
        path = os.path.join(folder, name)
        with open(path, "wb") as fh:
            fh.write(data)
        out.append(path)

    put("textured-cube.glb", textured_glb())
    obj, mtl = can_obj()
    put("textured-can.obj", obj.encode("ascii"))
    put("textured-can.mtl", mtl.encode("ascii"))
    put("textured-can.png", png_bytes(can_label()))
    put("checker.png", png_bytes(checker()))
    path = os.path.join(folder, "vertex-colours.ply")
    write_colour_ply(path, *vertex_colour_sphere())
    out.append(path)
    return out


def main() -> None:
    v, f, n = torus_knot()
    out = os.path.join(HERE, "torusknot.ply")
    write_ply(out, v, f, n)
    print(f"{out}: {len(v)} vertices, {len(f)} triangles")
    for path in write_appearance_assets(HERE):
        print(path)


if __name__ == "__main__":
    main()
