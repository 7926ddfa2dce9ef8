"""Make the meshes of the project's own scenes (run from anywhere: writes beside this file).

    python assets/make_assets.py

``torusknot.ply``: a (2, 3) torus knot tube, 480 × 24 quads = 23,040 triangles,
centred on the origin and fitting in the unit sphere, wound counter-clockwise seen
from outside, with the tube's exact vertex normals. Deterministic: the same file
every run (binary little-endian PLY).
"""
from __future__ import annotations

import os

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


def write_ply(path: str, vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray) -> None:
    """Binary little-endian PLY with float32 positions and normals, uint8/int32 faces."""
    vert = np.empty(len(vertices), dtype=[("p", "<f4", 3), ("n", "<f4", 3)])
    vert["p"] = vertices
    vert["n"] = normals
    face = np.empty(len(faces), dtype=[("k", "u1"), ("v", "<i4", 3)])
    face["k"] = 3
    face["v"] = faces
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment raycaster assets/make_assets.py\n"
        f"element vertex {len(vertices)}\nproperty float x\nproperty float y\nproperty float z\n"
        "property float nx\nproperty float ny\nproperty float nz\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    with open(path, "wb") as fh:
        fh.write(header.encode("ascii"))
        fh.write(vert.tobytes())
        fh.write(face.tobytes())


def main() -> None:
    v, f, n = torus_knot()
    out = os.path.join(HERE, "torusknot.ply")
    write_ply(out, v, f, n)
    print(f"{out}: {len(v)} vertices, {len(f)} triangles")


if __name__ == "__main__":
    main()
