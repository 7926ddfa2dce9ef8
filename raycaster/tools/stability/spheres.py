"""Far and tangent spheres (also as ellipsoids and transformed unit spheres) against
the exact discriminant in rational arithmetic."""
from __future__ import annotations

import math
from decimal import Decimal, getcontext
from fractions import Fraction

import numpy as np

from raycaster import shapes as S

from ..numpy_shapes import intersect
from .common import EPS64, row
from .scenes import unit_vectors


def exact_sphere(o, d, c, r):
    """(discriminant margin Δ/a ≈ r² − distance², nearest positive root or None) of
    |o + t·d − c| = r, exact in rational arithmetic (the root to 40 digits)."""
    F = [Fraction(float(x)) for x in o]
    D = [Fraction(float(x)) for x in d]
    C = [Fraction(float(x)) for x in c]
    R = Fraction(float(r))
    f = [a - b for a, b in zip(F, C, strict=True)]
    a = sum(x * x for x in D)
    b = sum(x * y for x, y in zip(f, D, strict=True))
    cc = sum(x * x for x in f) - R * R
    disc = b * b - a * cc
    margin = disc / a
    if disc < 0:
        return margin, None
    getcontext().prec = 40
    sq = (Decimal(disc.numerator) / Decimal(disc.denominator)).sqrt()
    bd = Decimal(b.numerator) / Decimal(b.denominator)
    ad = Decimal(a.numerator) / Decimal(a.denominator)
    for t in ((-bd - sq) / ad, (-bd + sq) / ad):
        if t > 0:
            return margin, float(t)
    return margin, None


def _round_shapes(c: np.ndarray, r: float) -> dict[str, S.Shape]:
    """The same sphere three ways: a Sphere, an Ellipsoid with equal radii and a unit
    sphere under a uniform scale."""
    M = np.diag([r, r, r, 1.0])
    M[:3, 3] = c
    return {"sphere": S.Sphere(c, r), "ellipsoid": S.Ellipsoid(c, (r, r, r)),
            "transformed sphere": S.Transformed(S.Sphere((0.0, 0.0, 0.0), 1.0), M)}


def far_spheres(full: bool) -> list[dict]:
    """Spheres (also as ellipsoids and transformed unit spheres) at distance/radius up
    to 1e6 and rays grazing their silhouette, against the exact discriminant: no false
    miss where Δ > 1e-9·r² (and no false hit where Δ < −1e-9·r²), and t within
    16·ε·(|f|·r/√Δ + t) of the exact root."""
    rng = np.random.default_rng(7)
    n = 20_000 if full else 1_500
    kinds = list(_round_shapes(np.zeros(3), 1.0))
    false = dict.fromkeys(kinds, 0)
    bad_t = dict.fromkeys(kinds, 0)
    worst = dict.fromkeys(kinds, 0.0)
    hits = dict.fromkeys(kinds, 0)
    for _ in range(n):
        r = 10.0 ** rng.uniform(-3, 3)
        rho = 10.0 ** rng.uniform(0.3, 6)
        o = rng.normal(size=3) * r * 10.0 ** rng.uniform(-1, 2)
        w = unit_vectors(1, rng)[0]
        c = o + rho * r * w
        e = np.cross(w, unit_vectors(1, rng)[0])
        e /= np.linalg.norm(e)
        u = rng.uniform()
        if u < 0.4:
            s = 1.0 - 10.0 ** -rng.uniform(0, 12)
        elif u < 0.8:
            s = 1.0 + 10.0 ** -rng.uniform(0, 12)
        else:
            s = rng.uniform(0, 1)
        d = c + s * r * e - o
        d /= np.linalg.norm(d)
        margin, t_exact = exact_sphere(o, d, c, r)
        tol = 1e-9 * r * r
        for kind, shape in _round_shapes(c, r).items():
            t = float(intersect(shape, o, d[None])[0])
            if t_exact is not None and margin > tol and not math.isfinite(t):
                false[kind] += 1
            elif margin < -tol and math.isfinite(t):
                false[kind] += 1
            if t_exact is not None and math.isfinite(t) and margin > 0:
                hits[kind] += 1
                fl = float(np.linalg.norm(o - c))
                ratio = abs(t - t_exact) / (16 * EPS64 * (fl * r / math.sqrt(float(margin)) + t_exact))
                worst[kind] = max(worst[kind], ratio)
                bad_t[kind] += ratio > 1.0
    rows = []
    for kind in kinds:
        rows.append(row(f"far/tangent {kind}s: false misses or hits vs the exact discriminant", n, false[kind],
                        false[kind] / n))
        rows.append(row(f"far/tangent {kind}s: t error over the bound 16eps(|f|r/sqrtD + t)", hits[kind],
                        bad_t[kind], worst[kind]))
    return rows
