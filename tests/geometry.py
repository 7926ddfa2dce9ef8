"""Answers computed independently of the core, shared by the tests: the SCN-FORMAT.md
ray construction written out, and textbook ray/sphere roots."""
import math

import numpy as np


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def ray_grid(cam, W: int, H: int):
    """Unit directions (H, W, 3) from the SCN-FORMAT.md formula, written out here."""
    r = unit(np.cross(cam.towards, cam.up))
    u = np.cross(r, cam.towards)
    tx = math.tan(cam.half_angle)
    ty = tx * H / W
    i = np.arange(W)[None, :, None]
    j = np.arange(H)[:, None, None]
    D = cam.towards + (2 * (i + 0.5) / W - 1) * tx * r + (1 - 2 * (j + 0.5) / H) * ty * u
    return unit(D)


def sphere_t(o, d, c, r):
    """Nearest positive root of |o + t d − c| = r (textbook; fine near the sphere)."""
    f = o - c
    b = (d * f).sum(-1)
    disc = b * b - ((f * f).sum(-1) - r * r)
    with np.errstate(invalid="ignore"):
        s = np.sqrt(disc)
    t0, t1 = -b - s, -b + s
    return np.where(disc >= 0, np.where(t0 > 0, t0, np.where(t1 > 0, t1, np.inf)), np.inf)
