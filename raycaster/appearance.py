"""A mesh's appearance as arrays, and a scene's appearance tables (what the tile
kernel's surface stage reads).

Per mesh (:class:`MeshAppearance`, ``Mesh.appearance``; None for a mesh whose file
has no appearance of its own), every array indexed like the mesh's ``faces`` (after
degenerate faces are dropped: the arrays are filtered the same way), each None where
no part of the file has the thing:

- ``materials``: the file's own materials (``raycaster.scene.Material``), local to the
  mesh; ``face_part`` (F,) int32 the local material of each face, −1 for a face whose
  part has no material of its own (it takes the ``.scn``/default material of the
  primitive).
- ``corner_uv`` (F, 6) float64: (u0, v0, u1, v1, u2, v2) per face, v up and image row 0
  at the top (glTF's v flipped; OBJ's as written), before any texture transform; NaN
  rows where a face's part has no UVs.
- ``corner_colour`` (F, 12) float64: RGBA per corner (8-bit values / 255, 16-bit ones
  / 65535, float ones as the file gives them); 1.0 where a part has none.
- ``face_colour`` (F, 4) float64 RGBA; 1.0 where a part has none.
- ``corner_tangent`` (F, 12) float32: xyz and handedness w per corner (glTF ``TANGENT``
  or computed from the UVs), only where a part's material has a normal map; rows of
  (0, 0, 0, 1) elsewhere.

Per scene (:class:`SceneAppearance`, ``Scene.appearance``): the same five arrays in
EmbreeMeshes' global face order (mesh g's faces start at ``face_offset[g]``), filled
with −1 / NaN / 1.0 / 1.0 / (0, 0, 0, 1) for meshes without them, None where no mesh
has the thing; ``face_material`` is then an index into the scene's material table
(the parts' materials follow the ``.scn`` materials and the default one), −1 = the
primitive's own material; and ``textures``, the scene's ``raycaster.textures``
tables. A scene's materials carry, beside ``mat_ka`` … ``mat_n``, the arrays of
:data:`MATERIAL_ARRAYS` (built by :func:`material_arrays`).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .textures import TextureTables, build_tables, empty_tables

#: alpha modes (glTF ``alphaMode``)
OPAQUE, MASK, BLEND = 0, 1, 2

_CORNER = {"corner_uv": 2, "corner_colour": 4, "corner_tangent": 4}
_FILL = {"face_part": -1, "corner_uv": np.nan, "corner_colour": 1.0, "face_colour": 1.0}
NO_TANGENT = np.array([0.0, 0.0, 0.0, 1.0], np.float32)


@dataclass
class MeshAppearance:
    """A mesh's own appearance (the module docstring gives the arrays)."""

    materials: list = field(default_factory=list)
    face_part: np.ndarray | None = None
    corner_uv: np.ndarray | None = None
    corner_colour: np.ndarray | None = None
    face_colour: np.ndarray | None = None
    corner_tangent: np.ndarray | None = None
    #: the file's parts for ``raycast info``: (name, triangles, local material or −1)
    parts: list = field(default_factory=list)
    #: what could not be read, one line each
    notices: list = field(default_factory=list)

    def arrays(self) -> dict:
        return {k: getattr(self, k) for k in ("face_part", "corner_uv", "corner_colour", "face_colour",
                                               "corner_tangent")}

    def check(self, faces: int) -> None:
        for k, a in self.arrays().items():
            if a is not None and len(a) != faces:
                raise ValueError(f"appearance array {k} has {len(a)} rows for {faces} faces")

    def take(self, keep: np.ndarray) -> MeshAppearance:
        """The appearance of the faces where ``keep`` (a boolean mask or indices)."""
        return replace(self, **{k: None if a is None else a[keep] for k, a in self.arrays().items()})

    def transformed(self, linear: np.ndarray, mirrored: bool) -> MeshAppearance:
        """Under a mesh's transform of linear part ``linear``: tangents turned with it
        (handedness flipped by a mirror) and, where ``mirrored`` (the winding reversed),
        each face's corners in reverse order."""
        out = {}
        for k, a in self.arrays().items():
            if a is not None and k in _CORNER:
                c = _CORNER[k]
                a = a.reshape(len(a), 3, c)
                if mirrored:
                    a = a[:, ::-1]
                if k == "corner_tangent":
                    t = a[..., :3].astype(np.float64) @ np.asarray(linear, np.float64).T
                    n = np.linalg.norm(t, axis=-1, keepdims=True)
                    with np.errstate(invalid="ignore", divide="ignore"):
                        t = np.where(n > 0, t / n, 0.0)
                    w = a[..., 3:] * (-1.0 if mirrored else 1.0)
                    a = np.concatenate([t, w], axis=-1).astype(np.float32)
                a = np.ascontiguousarray(a.reshape(len(a), 3 * c))
            out[k] = a
        return replace(self, **out)


@dataclass
class SceneAppearance:
    """A scene's appearance tables (the module docstring gives the arrays)."""

    face_material: np.ndarray | None = None
    corner_uv: np.ndarray | None = None
    corner_colour: np.ndarray | None = None
    face_colour: np.ndarray | None = None
    corner_tangent: np.ndarray | None = None
    textures: TextureTables = field(default_factory=empty_tables)


#: the per-material arrays of a scene beside mat_ka … mat_n: name -> (dtype, Material attribute)
MATERIAL_ARRAYS = {
    "mat_alpha": (np.float64, "alpha"),
    "mat_alpha_mode": (np.int8, "alpha_mode"),
    "mat_cutoff": (np.float64, "cutoff"),
    "mat_unlit": (np.bool_, "unlit"),
    "mat_normal_scale": (np.float64, "normal_scale"),
    "mat_base_tex": (np.int32, "base_tex"),
    "mat_emissive_tex": (np.int32, "emissive_tex"),
    "mat_normal_tex": (np.int32, "normal_tex"),
}


def material_arrays(materials: list) -> tuple[dict, TextureTables, list[str]]:
    """The arrays of :data:`MATERIAL_ARRAYS` over ``materials`` (one row each; a
    texture field is the slot of the material's ``TextureRef``, −1 without one), the
    texture tables those slots index and the notices of images that cannot be used."""
    tex = ("base_tex", "emissive_tex", "normal_tex")
    refs = [getattr(m, k, None) for m in materials for k in tex]
    tables, slots, notices = build_tables(refs)
    slots = np.array(slots, np.int32).reshape(len(materials), 3)
    out = {}
    for name, (dtype, attr) in MATERIAL_ARRAYS.items():
        if attr in tex:
            out[name] = np.ascontiguousarray(slots[:, tex.index(attr)], dtype=dtype)
        else:
            out[name] = np.array([getattr(m, attr) for m in materials], dtype=dtype).reshape(len(materials))
    return out, tables, notices


def scene_appearance(meshes: list, part_base: list[int], textures: TextureTables) -> SceneAppearance:
    """The scene's tables over ``meshes`` in order (the EmbreeMeshes face order);
    ``part_base[g]`` is where mesh g's own materials start in the scene's table."""
    apps = [m.appearance for m in meshes]
    counts = [m.triangle_count for m in meshes]
    out = SceneAppearance(textures=textures)
    for name in ("face_part", "corner_uv", "corner_colour", "face_colour", "corner_tangent"):
        if not any(a is not None and getattr(a, name) is not None for a in apps):
            continue
        pieces = []
        for a, n, base in zip(apps, counts, part_base, strict=True):
            x = None if a is None else getattr(a, name)
            if name == "face_part":
                x = np.full(n, -1, np.int32) if x is None else np.where(x >= 0, x + base, -1).astype(np.int32)
            elif name == "corner_tangent":
                x = np.tile(NO_TANGENT, (n, 3)) if x is None else x
            elif x is None:
                width = 4 if name == "face_colour" else 3 * _CORNER[name]
                x = np.full((n, width), _FILL[name], np.float64)
            pieces.append(x)
        setattr(out, "face_material" if name == "face_part" else name, np.ascontiguousarray(np.concatenate(pieces)))
    return out


def _material_words(m) -> str:
    kd = ", ".join(f"{x:.4g}" for x in m.kd)
    words = [f"{m.name!r}" if m.name else "unnamed", f"kd ({kd})"]
    if m.alpha != 1.0:
        words.append(f"alpha {m.alpha:.4g}")
    if np.any(m.e != 0):
        words.append("e (" + ", ".join(f"{x:.4g}" for x in m.e) + ")")
    for attr, what in (("base_tex", "base-colour texture"), ("emissive_tex", "emissive texture"),
                       ("normal_tex", "normal map")):
        ref = getattr(m, attr)
        if ref is not None:
            words.append(f"{what} {ref.source.name}")
    if m.alpha_mode == MASK:
        words.append(f"cut-out below alpha {m.cutoff:.4g}")
    elif m.alpha_mode == BLEND:
        words.append("blend (drawn opaque)")
    if m.unlit:
        words.append("unlit")
    return ", ".join(words)


def describe_parts(scene) -> list[str]:
    """``raycast info``'s lines on the meshes' parts, their materials and the textures."""
    lines = []
    for mesh in scene.meshes:
        app = mesh.appearance
        if app is None or not app.parts:
            continue
        lines.append(f"mesh {mesh.name}: {len(app.parts)} part(s)")
        for name, count, k in app.parts:
            what = _material_words(app.materials[k]) if k >= 0 else "no material of its own"
            lines.append(f"  part {name}: {count} triangle(s), {what}")
        have = [w for w, a in (("UVs", app.corner_uv), ("vertex colours", app.corner_colour),
                               ("face colours", app.face_colour), ("tangents", app.corner_tangent)) if a is not None]
        if have:
            lines.append("  per face: " + ", ".join(have))
    t = scene.appearance.textures
    if t.slot_count:
        sizes = ", ".join(f"{w}×{h}" for w, h in t.img_size.tolist())
        lines.append(f"textures: {t.slot_count} slot(s), {len(t.img_size)} image(s) ({sizes}), "
                     f"{t.img_data.nbytes:,} bytes decoded")
    return lines
