"""A mesh file's parts and their appearance, read into arrays (``raycaster.appearance``).

trimesh reads the geometry of every format and decides whether a file can be read at
all (``raycaster.meshfiles``); what it rounds or drops is read here from the file
itself:

- **glTF / GLB**: the JSON (and the buffers it names, through the confining resolver)
  is read here whole: every triangle primitive under its node (the node matrices or
  TRS applied, a mirroring node reversing the winding), with its exact
  ``baseColorFactor``, ``COLOR_0`` (float, or normalised 8/16-bit), ``TEXCOORD_0``,
  ``TANGENT``, its material's samplers (wrap modes), ``KHR_texture_transform``,
  ``normalTexture``, ``emissiveFactor`` / ``emissiveTexture``
  (``KHR_materials_emissive_strength``), ``alphaMode`` / ``alphaCutoff`` and
  ``KHR_materials_unlit``. trimesh keeps factors and colours to 8 bits, and its v is
  flipped here the same way (v up).
- **OBJ**: trimesh's parts (one per ``usemtl`` group) and UVs; each group's material
  from the ``.mtl`` files themselves (``Ka``, ``Kd``, ``Ks``, ``Ns``, ``Ke``, ``d``,
  ``map_Kd``, ``map_Ke``), since trimesh keeps them to 8 bits.
- **everything else** (PLY, OFF, STL, COLLADA, 3MF, …): trimesh's vertex or face
  colours (a file without colours has none: trimesh's default grey is not the file's)
  and, where trimesh reads a material, its factors and base-colour texture; a PLY's
  float colours, an OBJ's vertex colours and an OFF's vertex and face colours (which
  trimesh rounds to 8 bits or does not read) from the file itself.

A part without a material of its own takes the primitive's ``.scn`` or default
material. Where a part's material has a normal map and the file gives no tangents,
they are computed from the UVs (per face from the UV derivatives, summed at the
vertices, made orthogonal to the normal; handedness from the UV orientation). What
cannot be read (a second UV set, an image format Pillow does not read, a texture
option) is one notice naming it, and the rest is read.
"""
from __future__ import annotations

import base64
import json
import os
import re
import struct

import numpy as np

from .appearance import BLEND, MASK, OPAQUE, MeshAppearance
from .textures import GLTF_WRAP, IDENTITY_XFORM, REPEAT, ImageSource, TextureRef, texture_transform


class _Part:
    """One part's geometry and per-vertex attributes (before concatenation)."""

    def __init__(self, name, vertices, faces, normals=None, material=-1, uv=None, colour=None, face_colour=None,
                 tangent=None):
        self.name, self.vertices, self.faces, self.normals = name, vertices, faces, normals
        self.material, self.uv, self.colour, self.face_colour, self.tangent = material, uv, colour, face_colour, tangent


def _material(**kw):
    from .scene import Material

    return Material(**kw)


def _unread(exc: BaseException) -> str | None:
    """What a texture file that could not be read is told as, or None for a refused
    one (``raycaster.meshfiles`` warns about those once)."""
    from .confine import PathRefused

    if isinstance(exc, PathRefused):
        return exc.phrase("texture file") if exc.reason == "missing" else None
    if type(exc).__name__ == "MeshError":
        return None  # past MAX_MESH_FILE_BYTES: the resolver has recorded it, and it is warned about
    return " ".join(str(exc).split()) or type(exc).__name__


# ------------------------------------------------------------------ glTF
_COMPONENT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


class _GltfProblem(ValueError):
    pass


class _Gltf:
    """A glTF document with its buffers, read through ``resolver``."""

    def __init__(self, path: str, resolver):
        import mmap

        self.path, self.resolver = path, resolver
        with open(path, "rb") as fh:
            # mapped, not read: a large .glb's binary chunk is not copied (the map closes with
            # the last array that views it)
            data = memoryview(mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)) if os.path.getsize(path) \
                else memoryview(b"")
        self.bin = None
        if data[:4] == b"glTF":
            (length,) = struct.unpack_from("<I", data, 12)
            self.doc = json.loads(bytes(data[20:20 + length]).decode("utf-8"))
            rest = 20 + length
            if rest + 8 <= len(data):
                blen, kind = struct.unpack_from("<II", data, rest)
                if kind == 0x004E4942:
                    self.bin = data[rest + 8:rest + 8 + blen]
        else:
            self.doc = json.loads(bytes(data).decode("utf-8-sig"))
        self._buffers: dict[int, bytes] = {}
        self._accessors: dict[int, np.ndarray] = {}

    def _uri(self, uri: str) -> bytes:
        if uri.startswith("data:"):
            return base64.b64decode(uri.split(",", 1)[1])
        from urllib.parse import unquote

        return self.resolver.get(unquote(uri))

    def buffer(self, k: int) -> bytes:
        if k not in self._buffers:
            b = self.doc["buffers"][k]
            self._buffers[k] = self._uri(b["uri"]) if "uri" in b else self.bin
        return self._buffers[k]

    def view(self, k: int) -> tuple[bytes, int, int, int | None]:
        v = self.doc["bufferViews"][k]
        return self.buffer(v["buffer"]), v.get("byteOffset", 0), v["byteLength"], v.get("byteStride")

    def accessor(self, k: int, normalise: bool = True) -> np.ndarray:
        """Accessor k as float64 (normalised integers divided by their maximum, as glTF
        defines them) or, with ``normalise`` False, as stored (indices)."""
        key = (k, normalise)
        if key in self._accessors:
            return self._accessors[key]
        a = self.doc["accessors"][k]
        dtype = np.dtype(_COMPONENT[a["componentType"]]).newbyteorder("<")
        width, count = _WIDTH[a["type"]], a["count"]
        if "bufferView" in a:
            data, start, length, stride = self.view(a["bufferView"])
            start += a.get("byteOffset", 0)
            item = dtype.itemsize * width
            stride = stride or item
            if count and start + (count - 1) * stride + item > len(data):
                raise _GltfProblem(f"accessor {k} runs past its buffer")
            raw = np.lib.stride_tricks.as_strided(np.frombuffer(data, np.uint8, count=0 if not count else
                                                                (count - 1) * stride + item, offset=start),
                                                  (count, item), (stride, 1))
            out = np.ascontiguousarray(raw).view(dtype).reshape(count, width)
        else:
            out = np.zeros((count, width), dtype)
        if "sparse" in a:
            s = a["sparse"]
            idx_acc = {"bufferView": s["indices"]["bufferView"], "byteOffset": s["indices"].get("byteOffset", 0),
                       "componentType": s["indices"]["componentType"], "count": s["count"], "type": "SCALAR"}
            val_acc = {"bufferView": s["values"]["bufferView"], "byteOffset": s["values"].get("byteOffset", 0),
                       "componentType": a["componentType"], "count": s["count"], "type": a["type"]}
            doc_acc = self.doc["accessors"]
            doc_acc.extend([idx_acc, val_acc])
            try:
                idx = self.accessor(len(doc_acc) - 2, False).reshape(-1).astype(np.int64)
                vals = self.accessor(len(doc_acc) - 1, False)
            finally:
                del doc_acc[-2:]
            out = out.copy()
            out[idx] = vals
        if normalise and out.dtype.kind in "iu":
            if a.get("normalized"):
                top = float(np.iinfo(out.dtype).max)
                out = out.astype(np.float64) / top
                if dtype.kind == "i":
                    out = np.maximum(out, -1.0)
            else:
                out = out.astype(np.float64)
        elif normalise:
            out = out.astype(np.float64)
        self._accessors[key] = out
        return out

    def world_matrices(self):
        """(node, 4×4 world matrix) of every node with a mesh, depth first from the scene's roots."""
        nodes = self.doc.get("nodes", [])
        scenes = self.doc.get("scenes")
        if scenes:
            roots = scenes[self.doc.get("scene", 0)].get("nodes", [])
        else:
            children = {c for n in nodes for c in n.get("children", [])}
            roots = [i for i in range(len(nodes)) if i not in children]
        out = []
        stack = [(r, np.eye(4)) for r in reversed(roots)]
        seen = 0
        while stack:
            k, parent = stack.pop()
            seen += 1
            if seen > 10 * len(nodes) + 10:
                raise _GltfProblem("its node hierarchy has a cycle")
            n = nodes[k]
            world = parent @ _local_matrix(n)
            if "mesh" in n:
                out.append((k, world))
            for c in reversed(n.get("children", [])):
                stack.append((c, world))
        return out


def _local_matrix(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.asarray(node["matrix"], np.float64).reshape(4, 4).T  # column-major
    t = np.asarray(node.get("translation", (0, 0, 0)), np.float64)
    x, y, z, w = (float(v) for v in node.get("rotation", (0, 0, 0, 1)))
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    s = np.asarray(node.get("scale", (1, 1, 1)), np.float64)
    m = np.eye(4)
    m[:3, :3] = r * s[None, :]
    m[:3, 3] = t
    return m


def _triangles(mode: int, idx: np.ndarray) -> np.ndarray | None:
    if mode == 4:
        return idx[: len(idx) // 3 * 3].reshape(-1, 3)
    if mode == 5:  # strip: every other triangle reversed
        k = np.arange(max(len(idx) - 2, 0))
        tri = np.stack([idx[k], idx[k + 1], idx[k + 2]], 1)
        tri[1::2] = tri[1::2][:, [1, 0, 2]]
        return tri
    if mode == 6:  # fan
        k = np.arange(1, max(len(idx) - 1, 1))
        return np.stack([np.full(len(k), idx[0]), idx[k], idx[k + 1]], 1) if len(idx) >= 3 else idx[:0].reshape(0, 3)
    return None


class _GltfMaterials:
    """The materials of a glTF document as ``Material`` objects, made on first use."""

    def __init__(self, g: _Gltf, path: str, notes: list[str]):
        self.g, self.path, self.notes = g, path, notes
        self.made: dict[int, int] = {}
        self.materials: list = []
        self._sources: dict[int, ImageSource | None] = {}

    def note(self, text: str) -> None:
        if text not in self.notes:
            self.notes.append(text)

    def source(self, k: int) -> ImageSource | None:
        if k in self._sources:
            return self._sources[k]
        img = self.g.doc["images"][k]
        name = f"{os.path.basename(self.path)} image {k}" + (f" ({img['name']})" if img.get("name") else "")
        src = None
        try:
            if "bufferView" in img:
                data, start, length, _ = self.g.view(img["bufferView"])
                blob = bytes(data[start:start + length])
                src = ImageSource(("gltf", os.path.realpath(self.path), k), name, data=blob)
            elif "uri" in img:
                uri = img["uri"]
                if not uri.startswith("data:"):
                    name = f"{os.path.basename(self.path)}: {uri}"
                src = ImageSource(("gltf", os.path.realpath(self.path), k), name, data=self.g._uri(uri))
        except Exception as exc:  # a refused or missing file: the resolver's words
            text = _unread(exc)
            if text:
                self.note(f"{self.path}: {text}: not drawn")
        self._sources[k] = src
        return src

    def texture(self, info: dict | None, what: str) -> TextureRef | None:
        if not info:
            return None
        try:
            tex = self.g.doc["textures"][info["index"]]
        except (KeyError, IndexError, TypeError):
            self.note(f"{self.path}: a {what} names a texture that does not exist: not drawn")
            return None
        if info.get("texCoord", 0) != 0:
            self.note(f"{self.path}: a {what} uses TEXCOORD_{info['texCoord']}, where TEXCOORD_0 is read: not drawn")
            return None
        if "source" not in tex:
            found = [e for e in tex.get("extensions", {})]
            self.note(f"{self.path}: a {what} in an image format Pillow does not read "
                      f"({', '.join(found) or 'no source'}): not drawn")
            return None
        src = self.source(tex["source"])
        if src is None:
            return None
        sampler = self.g.doc.get("samplers", [])[tex["sampler"]] if "sampler" in tex else {}
        wrap = (GLTF_WRAP.get(sampler.get("wrapS", 10497), REPEAT), GLTF_WRAP.get(sampler.get("wrapT", 10497), REPEAT))
        xf = info.get("extensions", {}).get("KHR_texture_transform")
        if xf and xf.get("texCoord", 0) != 0:
            self.note(f"{self.path}: a texture transform onto TEXCOORD_{xf['texCoord']}: not read")
        return TextureRef(src, wrap, texture_transform(xf) if xf else IDENTITY_XFORM)

    def __call__(self, k: int | None) -> int:
        if k is None:
            return -1
        if k in self.made:
            return self.made[k]
        m = self.g.doc["materials"][k]
        name = m.get("name") or f"material {k}"
        pbr = m.get("pbrMetallicRoughness", {})
        factor = [float(x) for x in pbr.get("baseColorFactor", (1.0, 1.0, 1.0, 1.0))]
        ext = m.get("extensions", {})
        e = np.asarray(m.get("emissiveFactor", (0.0, 0.0, 0.0)), np.float64)
        if "KHR_materials_emissive_strength" in ext:
            e = e * float(ext["KHR_materials_emissive_strength"].get("emissiveStrength", 1.0))
        mode = {"OPAQUE": OPAQUE, "MASK": MASK, "BLEND": BLEND}.get(m.get("alphaMode", "OPAQUE"), OPAQUE)
        normal = m.get("normalTexture")
        mat = _material(kd=factor[:3], e=e, alpha=factor[3], alpha_mode=mode,
                        cutoff=float(m.get("alphaCutoff", 0.5)), unlit="KHR_materials_unlit" in ext,
                        base_tex=self.texture(pbr.get("baseColorTexture"), "base-colour texture"),
                        emissive_tex=self.texture(m.get("emissiveTexture"), "emissive texture"),
                        normal_tex=self.texture(normal, "normal map"),
                        normal_scale=float(normal.get("scale", 1.0)) if normal else 1.0, name=name)
        skipped = [w for w in ("metallicRoughnessTexture",) if w in pbr] + [w for w in ("occlusionTexture",) if w in m]
        skipped += [x for x in ext if x not in ("KHR_materials_unlit", "KHR_materials_emissive_strength")]
        if skipped:
            self.note(f"{self.path}: material {name!r}: {', '.join(skipped)} not drawn")
        self.materials.append(mat)
        self.made[k] = len(self.materials) - 1
        return self.made[k]


def _gltf_parts(path: str, resolver, notes: list[str]) -> tuple[list[_Part], list]:
    g = _Gltf(path, resolver)
    mats = _GltfMaterials(g, path, notes)
    for ext in g.doc.get("extensionsRequired", []):
        if ext not in ("KHR_texture_transform", "KHR_materials_unlit", "KHR_materials_emissive_strength",
                       "KHR_mesh_quantization"):
            mats.note(f"{path}: needs the glTF extension {ext}, which is not read")
    parts = []
    for node, world in g.world_matrices():
        mesh = g.doc["meshes"][g.doc["nodes"][node]["mesh"]]
        linear = world[:3, :3]
        det = np.linalg.det(linear)
        inv_t = np.linalg.inv(linear).T if det != 0 else np.zeros((3, 3))
        for p, prim in enumerate(mesh.get("primitives", [])):
            attr = prim.get("attributes", {})
            if "POSITION" not in attr:
                continue
            v = g.accessor(attr["POSITION"])
            idx = (g.accessor(prim["indices"], False).reshape(-1).astype(np.int64) if "indices" in prim
                   else np.arange(len(v), dtype=np.int64))
            tri = _triangles(prim.get("mode", 4), idx)
            if tri is None or not len(tri):
                continue
            if det < 0:
                tri = tri[:, ::-1]
            vw = v[:, :3] @ linear.T + world[:3, 3]
            normals = None
            if "NORMAL" in attr:
                n = g.accessor(attr["NORMAL"])[:, :3] @ inv_t.T
                ln = np.linalg.norm(n, axis=1, keepdims=True)
                with np.errstate(invalid="ignore", divide="ignore"):
                    normals = np.where(ln > 0, n / ln, 0.0)
            uv = None
            if "TEXCOORD_0" in attr:
                t = g.accessor(attr["TEXCOORD_0"])
                uv = np.stack([t[:, 0], 1.0 - t[:, 1]], 1)  # v up
            colour = None
            if "COLOR_0" in attr:
                c = g.accessor(attr["COLOR_0"])
                colour = c if c.shape[1] == 4 else np.c_[c, np.ones(len(c))]
            tangent = None
            if "TANGENT" in attr:
                t = g.accessor(attr["TANGENT"])
                xyz = t[:, :3] @ linear.T
                ln = np.linalg.norm(xyz, axis=1, keepdims=True)
                with np.errstate(invalid="ignore", divide="ignore"):
                    xyz = np.where(ln > 0, xyz / ln, 0.0)
                tangent = np.c_[xyz, t[:, 3] * (-1.0 if det < 0 else 1.0)]
            extra = sorted(k for k in attr if k.startswith("TEXCOORD_") and k != "TEXCOORD_0")
            extra += sorted(k for k in attr if k.startswith("COLOR_") and k != "COLOR_0")
            if extra:
                mats.note(f"{path}: vertex attributes {', '.join(extra)} are not read")
            name = f"{mesh.get('name') or 'mesh ' + str(g.doc['nodes'][node]['mesh'])}[{p}]"
            parts.append(_Part(name, vw, tri, normals, mats(prim.get("material")), uv, colour, None, tangent))
    return parts, mats.materials


# ------------------------------------------------------------------ OBJ
def _mtl_names(path: str) -> list[str]:
    import mmap

    names = []
    with open(path, "rb") as fh:
        if os.path.getsize(path) == 0:
            return names
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            for m in re.finditer(rb"^[ \t]*mtllib[ \t]+([^\r\n#]+)", mm, re.M):
                names.append(m.group(1).decode("utf-8", "replace").strip())
    return names


def _floats(words: list[str], n: int = 3) -> list[float] | None:
    try:
        v = [float(x) for x in words[:n]]
    except ValueError:
        return None
    if len(v) == 1 and n == 3:
        v = v * 3
    return v if len(v) == n else None


def _read_mtl(text: str, where: str, resolver, notes: list[str]) -> dict[str, dict]:
    """The materials of an MTL file: name -> {Ka, Kd, Ks, Ke, Ns, d, map_Kd, map_Ke, …}."""
    out: dict[str, dict] = {}
    cur = None
    for line in text.splitlines():
        words = line.split("#", 1)[0].split()
        if not words:
            continue
        key, rest = words[0], words[1:]
        if key == "newmtl":
            cur = out.setdefault(" ".join(rest), {})
        elif cur is None:
            continue
        elif key in ("Ka", "Kd", "Ks", "Ke"):
            v = _floats(rest)
            if v is not None:
                cur[key] = v
        elif key in ("Ns", "d", "Tr"):
            v = _floats(rest, 1)
            if v is not None:
                cur[key] = v[0]
        elif key in ("map_Kd", "map_Ke"):
            if len(rest) > 1:
                notes.append(f"{where}: texture options of {key} ({' '.join(rest[:-1])}) are not read")
            if rest:
                cur[key] = rest[-1]
        elif key.startswith("map_") or key in ("bump", "disp", "decal", "refl", "norm"):
            notes.append(f"{where}: {key} is not drawn")
    return out


def _obj_materials(path: str, resolver, notes: list[str]) -> dict[str, dict]:
    found: dict[str, dict] = {}
    for name in _mtl_names(path):
        try:
            text = resolver.get(name).decode("utf-8", "replace")
        except Exception:
            continue  # trimesh's reading has said what is wrong with it
        found.update(_read_mtl(text, f"{path}: {name}", resolver, notes))
    return found


def _obj_vertex_colours(path: str, vertices: np.ndarray) -> np.ndarray | None:
    """(V, 4) the exact colours of ``vertices`` (trimesh's, in any order) from the OBJ
    file's ``v x y z r g b`` lines, each matched by its position; None where a
    position is missing or two vertices at one position differ in colour."""
    import mmap

    rows = []
    with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        for m in re.finditer(rb"^[ \t]*v[ \t]+([^\r\n#]+)", mm, re.M):
            w = m.group(1).split()
            if len(w) not in (6, 7):
                return None
            rows.append([float(x) for x in w])
    if not rows:
        return None
    a = np.array(rows, np.float64)
    pos, col = np.ascontiguousarray(a[:, :3]), a[:, 3:]
    if col.shape[1] == 3:
        col = np.c_[col, np.ones(len(col))]
    void = np.dtype((np.void, 24))
    keys = np.concatenate([pos.view(void).ravel(), np.ascontiguousarray(vertices, np.float64).view(void).ravel()])
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    owner = first[inverse]  # the first row with the same position: a file vertex if any has it
    if np.any(owner[len(pos):] >= len(pos)):
        return None
    if np.any(col[owner[:len(pos)]] != col):
        return None
    return col[owner[len(pos):]]


def _obj_texture(name: str | None, resolver, path: str, notes: list[str]) -> TextureRef | None:
    if not name:
        return None
    try:
        data = resolver.get(name)
    except Exception as exc:
        text = _unread(exc)
        if text:
            notes.append(f"{path}: {text}: not drawn")
        return None
    key = ("file", os.path.realpath(os.path.join(os.path.dirname(path), name)))
    return TextureRef(ImageSource(key, f"{os.path.basename(path)}: {name}", data=data))


def _obj_material(spec: dict, name: str, resolver, path: str, notes: list[str]):
    kw = {"name": name}
    for key, attr in (("Ka", "ka"), ("Kd", "kd"), ("Ks", "ks"), ("Ke", "e")):
        if key in spec:
            kw[attr] = spec[key]
    if "Ns" in spec:
        kw["n"] = spec["Ns"]
    if "d" in spec:
        kw["alpha"] = spec["d"]
    elif "Tr" in spec:
        kw["alpha"] = 1.0 - spec["Tr"]
    kw["base_tex"] = _obj_texture(spec.get("map_Kd"), resolver, path, notes)
    kw["emissive_tex"] = _obj_texture(spec.get("map_Ke"), resolver, path, notes)
    if kw.get("alpha", 1.0) < 1.0:
        notes.append(f"{path}: material {name!r} is transparent (d < 1): drawn opaque")
    return _material(**kw)


# ------------------------------------------------------------------ any format through trimesh
def _pil_source(image, key: tuple, name: str) -> ImageSource | None:
    """An image trimesh opened (Pillow opens lazily: its size is checked before it is decoded)."""
    return None if image is None else ImageSource(key, name, image=image)


def _trimesh_material(material, key: tuple, name: str):
    """A ``Material`` from trimesh's (8-bit factors: trimesh rounds them)."""
    if material is None:
        return None
    if type(material).__name__ == "PBRMaterial":
        f = material.baseColorFactor
        f = np.ones(4) if f is None else np.asarray(f, np.float64) / 255.0
        e = material.emissiveFactor
        e = np.zeros(3) if e is None else np.asarray(e, np.float64)[:3]
        tex = _pil_source(material.baseColorTexture, key, name)
        mode = {"OPAQUE": OPAQUE, "MASK": MASK, "BLEND": BLEND}.get(material.alphaMode or "OPAQUE", OPAQUE)
        return _material(kd=f[:3], e=e, alpha=f[3], alpha_mode=mode,
                         cutoff=float(material.alphaCutoff if material.alphaCutoff is not None else 0.5),
                         base_tex=None if tex is None else TextureRef(tex), name=material.name or name)
    if type(material).__name__ == "SimpleMaterial":
        kw = {"name": material.name or name}
        for attr, src in (("ka", material.ambient), ("kd", material.diffuse), ("ks", material.specular)):
            if src is not None:
                kw[attr] = np.asarray(src, np.float64)[:3] / 255.0
        tex = _pil_source(material.image, key, name)
        kw["base_tex"] = None if tex is None else TextureRef(tex)
        return _material(**kw)
    return None


_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def _ply_float_colours(path: str, count: int) -> np.ndarray | None:
    """(V, 4) the exact vertex colours of a PLY file whose colours are floats (trimesh
    keeps them to 8 bits), or None where they are not floats or the vertex element is
    not the first with scalar properties only (then trimesh's stand)."""
    with open(path, "rb") as fh:
        head = fh.read(1 << 16)
    end = head.find(b"end_header")
    if end < 0:
        return None
    stop = head.index(b"\n", end) + 1
    lines = head[:stop].decode("ascii", "replace").splitlines()
    fmt = next((ln.split()[1] for ln in lines if ln.startswith("format")), None)
    props, n, first = [], None, None
    for ln in lines:
        w = ln.split()
        if w[:1] == ["element"]:
            if first is not None:
                break
            first, n = w[1], int(w[2])
        elif w[:1] == ["property"] and first == "vertex":
            if w[1] == "list" or w[1] not in _PLY_TYPES:
                return None
            props.append((w[2], _PLY_TYPES[w[1]]))
    names = [p for p, _ in props]
    if first != "vertex" or n != count or not {"red", "green", "blue"} <= set(names):
        return None
    if not all(t.startswith("f") for p, t in props if p in ("red", "green", "blue", "alpha")):
        return None
    keys = [k for k in ("red", "green", "blue", "alpha") if k in names]
    if fmt == "ascii":
        with open(path, "rb") as fh:
            fh.seek(stop)
            rows = [fh.readline().split() for _ in range(n)]
        data = np.array([[float(r[names.index(k)]) for k in keys] for r in rows], np.float64)
    else:
        order = "<" if fmt == "binary_little_endian" else ">"
        dtype = np.dtype([(p, order + t) for p, t in props])
        raw = np.fromfile(path, dtype=dtype, count=n, offset=stop)
        data = np.stack([raw[k].astype(np.float64) for k in keys], 1)
    return data if data.shape[1] == 4 else np.c_[data, np.ones(n)]


def _colour_tokens(rows: list[list[str]]) -> np.ndarray | None:
    """(N, 4) colours from rows of 3 or 4 numbers: a row of whole numbers is 8-bit
    (/ 255), another as written; alpha 1 where absent. None unless every row has one."""
    if not rows or any(len(r) < 3 for r in rows):
        return None
    width = min(len(r) for r in rows)
    width = 4 if width >= 4 else 3
    try:
        a = np.array([[float(x) for x in r[:width]] for r in rows], np.float64)
    except ValueError:
        return None
    whole = np.array([all(re.fullmatch(r"[+-]?\d+", x) for x in r[:width]) for r in rows])
    a[whole] /= 255.0
    return a if width == 4 else np.c_[a, np.ones(len(a))]


def _off_colours(path: str, vcount: int, fcount: int):
    """(vertex colours (V, 4) or None, face colours (F, 4) or None) of an OFF file (the
    numbers after a vertex's xyz, after a face's indices; trimesh reads neither), F its
    triangles as trimesh splits its faces."""
    from trimesh.geometry import triangulate_quads
    from trimesh.util import comment_strip, decode_text

    with open(path, "rb") as fh:
        text = comment_strip(decode_text(fh.read())).strip()
    parts = re.split("(COFF|OFF)", text, maxsplit=1)
    if len(parts) < 3:
        return None, None
    raw = [ln for ln in parts[2].splitlines() if ln.strip()]
    if not raw:
        return None, None
    nv, nf = (int(x) for x in raw[0].split()[:2])
    if nv != vcount or len(raw) < nv + nf + 1 or nf == 0:
        return None, None
    first_face = raw[nv + 1].split()
    if len(raw[1].split()) < 6 and len(first_face) < int(first_face[0]) + 4:
        return None, None  # no colours (the usual file): not split line by line
    verts = [ln.split() for ln in raw[1:nv + 1]]
    faces = [ln.split() for ln in raw[nv + 1:nv + nf + 1]]
    vc = _colour_tokens([r[3:] for r in verts]) if all(len(r) >= 6 for r in verts) else None
    fc = None
    counts = [int(r[0]) for r in faces]
    if faces and all(len(r) >= n + 4 for r, n in zip(faces, counts, strict=True)):
        per_face = _colour_tokens([r[n + 1:] for r, n in zip(faces, counts, strict=True)])
        if per_face is not None:
            which = np.asarray(triangulate_quads([[k] * n for k, n in enumerate(counts)]))  # each corner its face
            if which.ndim == 2 and len(which) == fcount:
                fc = per_face[which[:, 0]]
    return vc, fc


def _trimesh_parts(path: str, geoms: list, resolver, notes: list[str], obj: bool) -> tuple[list[_Part], list]:
    mtl = _obj_materials(path, resolver, notes) if obj else {}
    materials: list = []
    by_name: dict[str, int] = {}
    parts = []
    rounded = False
    for k, geom in enumerate(geoms):
        v = np.asarray(geom.vertices, np.float64)
        f = np.asarray(geom.faces, np.int64)
        normals = geom._cache.cache.get("vertex_normals")
        normals = None if normals is None else np.asarray(normals, np.float64)
        visual = geom.visual
        kind = getattr(visual, "kind", None)
        uv = colour = face_colour = None
        material = -1
        if kind == "vertex":
            colour = np.asarray(visual.vertex_colors, np.float64) / 255.0
            if path.lower().endswith(".ply") and len(geoms) == 1:
                exact = _ply_float_colours(path, len(v))
                colour = colour if exact is None else exact
            elif obj:
                exact = _obj_vertex_colours(path, v)
                if exact is None:
                    notes.append(f"{path}: vertex colours are read to 8 bits")
                else:
                    colour = exact
        elif kind == "face":
            face_colour = np.asarray(visual.face_colors, np.float64) / 255.0
        elif kind == "texture":
            if getattr(visual, "uv", None) is not None and len(visual.uv) == len(v):
                uv = np.asarray(visual.uv, np.float64)[:, :2]
            mat = visual.material
            mname = getattr(mat, "name", None)
            if obj:
                if mname in mtl:
                    if mname not in by_name:
                        materials.append(_obj_material(mtl[mname], mname, resolver, path, notes))
                        by_name[mname] = len(materials) - 1
                    material = by_name[mname]
            elif mat is not None:
                key = ("trimesh", os.path.realpath(path), mname or k)
                if key not in by_name:
                    made = _trimesh_material(mat, key, f"{os.path.basename(path)}: {mname or 'material'}")
                    if made is not None:
                        materials.append(made)
                        by_name[key] = len(materials) - 1
                        rounded = True
                material = by_name.get(key, -1)
        if path.lower().endswith(".off") and len(geoms) == 1 and kind is None:
            try:
                colour, face_colour = _off_colours(path, len(v), len(f))
            except (ValueError, IndexError):  # a line trimesh reads and this does not: no colours
                colour = face_colour = None
        name = geom.metadata.get("name") or (os.path.basename(path) if len(geoms) == 1 else f"part {k}")
        parts.append(_Part(str(name), v, f, normals, material, uv, colour, face_colour, None))
    if rounded:
        notes.append(f"{path}: material colours are read to 8 bits (as trimesh reads this format)")
    return parts, materials


# ------------------------------------------------------------------ tangents
def tangents_from_uv(vertices: np.ndarray, faces: np.ndarray, uv: np.ndarray,
                     normals: np.ndarray | None) -> np.ndarray:
    """(V, 4) per-vertex tangents (xyz unit, w = ±1 the handedness) from the UVs (v
    up): each face's ∂p/∂u from its UV derivatives, summed at its vertices (weighted
    by the face's size in both spaces, as the formula gives it), made orthogonal to the
    vertex normal (the face normals' sum where there is none); w = sign of
    (N × T) · ∂p/∂v. A vertex whose faces have degenerate UVs gets (0, 0, 0, 1)."""
    p = vertices[faces]
    t = uv[faces]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    r = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    ok = np.isfinite(r) & (r != 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        sdir = np.where(ok[:, None], (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) / r[:, None], 0.0)
        tdir = np.where(ok[:, None], (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) / r[:, None], 0.0)
    tan = np.zeros_like(vertices)
    bit = np.zeros_like(vertices)
    fn = np.cross(e1, e2)
    nsum = np.zeros_like(vertices)
    for c in range(3):
        for k in range(3):
            tan[:, c] += np.bincount(faces[:, k], weights=sdir[:, c], minlength=len(vertices))
            bit[:, c] += np.bincount(faces[:, k], weights=tdir[:, c], minlength=len(vertices))
            nsum[:, c] += np.bincount(faces[:, k], weights=fn[:, c], minlength=len(vertices))
    n = normals if normals is not None else nsum
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = np.where(ln > 0, n / ln, 0.0)
        tan = tan - n * np.sum(n * tan, axis=1, keepdims=True)
        lt = np.linalg.norm(tan, axis=1, keepdims=True)
        good = (lt[:, 0] > 0) & np.isfinite(lt[:, 0])
        tan = np.where(good[:, None], tan / np.where(lt > 0, lt, 1.0), 0.0)
    w = np.where(np.sum(np.cross(n, tan) * bit, axis=1) < 0, -1.0, 1.0)
    return np.c_[tan, w]


# ------------------------------------------------------------------ together
def _gather(path: str, parts: list[_Part], materials: list, notes: list[str]):
    """(vertices, faces, normals or None, MeshAppearance or None) of the parts."""
    blend = [m.name for m in materials if m.alpha_mode == BLEND]
    if blend:
        notes.append(f"{path}: material{'s' if len(blend) > 1 else ''} {', '.join(map(repr, blend))} "
                     f"blend{'' if len(blend) > 1 else 's'} (alphaMode BLEND): drawn opaque")
    base = 0
    verts, faces = [], []
    for p in parts:
        verts.append(p.vertices)
        faces.append(p.faces + base)
        base += len(p.vertices)
    v, f = np.concatenate(verts), np.concatenate(faces)
    vn = np.concatenate([p.normals for p in parts]) if all(p.normals is not None for p in parts) else None
    counts = [len(p.faces) for p in parts]
    app = MeshAppearance(materials=list(materials), notices=notes,
                         parts=[(p.name, len(p.faces), p.material) for p in parts])

    def corners(get, width, fill, dtype=np.float64):
        if not any(get(p) is not None for p in parts):
            return None
        rows = []
        for p in parts:
            a = get(p)
            rows.append(np.full((len(p.faces), 3 * width), fill, dtype) if a is None
                        else np.asarray(a, dtype)[p.faces].reshape(len(p.faces), 3 * width))
        return np.ascontiguousarray(np.concatenate(rows))

    if materials:
        app.face_part = np.repeat(np.array([p.material for p in parts], np.int32), counts)
    app.corner_uv = corners(lambda p: p.uv, 2, np.nan)
    app.corner_colour = corners(lambda p: p.colour, 4, 1.0)
    if any(p.face_colour is not None for p in parts):
        app.face_colour = np.concatenate([np.ones((len(p.faces), 4)) if p.face_colour is None
                                          else np.asarray(p.face_colour, np.float64) for p in parts])
    mapped = [p.material >= 0 and materials[p.material].normal_tex is not None for p in parts]
    if any(mapped):
        for p, m in zip(parts, mapped, strict=True):
            if m and p.tangent is None:
                if p.uv is None:
                    notes.append(f"part {p.name!r}: a normal map without UVs: not drawn")
                    p.tangent = np.tile([0.0, 0.0, 0.0, 1.0], (len(p.vertices), 1))
                else:
                    p.tangent = tangents_from_uv(p.vertices, p.faces, p.uv, p.normals)
        app.corner_tangent = corners(lambda p: p.tangent if p.material >= 0
                                     and materials[p.material].normal_tex is not None else None,
                                     4, 0.0, np.float32)
        none = np.all(app.corner_tangent.reshape(-1, 3, 4)[..., :3] == 0, axis=2)
        app.corner_tangent.reshape(-1, 3, 4)[..., 3][none] = 1.0
    if not materials and all(a is None for a in app.arrays().values()) and not notes:
        return v, f, vn, None
    return v, f, vn, app


def bare_part(path: str, vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray | None):
    """``read_parts``' answer for a file of one part with no appearance of its own (a
    bare PLY file read without trimesh)."""
    return _gather(path, [_Part(os.path.basename(path), vertices, faces, normals)], [], [])


def read_parts(path: str, geoms: list, resolver, notes: list[str]):
    """(vertices (V, 3) float64, faces (F, 3) int64, vertex normals or None,
    MeshAppearance or None) of the mesh file at ``path``, whose trimesh parts are
    ``geoms`` (``Trimesh`` objects, node transforms applied); ``notes`` gathers what
    cannot be read. A glTF file whose own reading disagrees with trimesh's triangles
    falls back on trimesh's parts (one notice)."""
    name = os.path.basename(path).lower()
    if name.endswith((".glb", ".gltf")):
        try:
            parts, materials = _gltf_parts(path, resolver, notes)
        except Exception as exc:  # a file trimesh read and this reader does not: trimesh's reading stands
            parts, materials = [], []
            why = " ".join(str(exc).split()) or type(exc).__name__
            notes.append(f"{path}: its materials could not be read ({why})")
        want = sum(len(g.faces) for g in geoms)
        if parts and sum(len(p.faces) for p in parts) == want:
            return _gather(path, parts, materials, notes)
        if parts:
            notes.append(f"{path}: its materials could not be matched to its triangles: not drawn")
        parts, materials = _trimesh_parts(path, geoms, resolver, [], obj=False)
        return _gather(path, [_Part(p.name, p.vertices, p.faces, p.normals) for p in parts], [], notes)
    parts, materials = _trimesh_parts(path, geoms, resolver, notes, obj=name.endswith(".obj"))
    return _gather(path, parts, materials, notes)
