"""The fused mesh pipeline: ``View.trace`` for a scene of meshes only.

Where a scene has no analytic shape, only Embree's float32 precision counts
(DESIGN.md, Precision), and the general path's many numpy passes (directions,
casts, gathers, normalisation, flip, Phong, sRGB, 8-bit) cost as much as the trace
itself (notes/performance.md). Here three numba kernels do the work in a pass each,
releasing the GIL so that the render's threads run them on both cores:

* ``_directions``: the ray directions exactly as ``Camera.directions`` computes
  them in float64 (kept for shading), and their float32 cast that Embree traces;
* ``_surface``: from Embree's hits, t, ids and the shading normal (the face or the
  interpolated corner normal, in float32, normalised in float64, as
  ``Scene.normals``) turned to the viewer; the finished colour in flat, normals
  and ids modes;
* ``_phong``: COS 426 Phong for directional lights (SCN-FORMAT.md), the clamp, sRGB
  and ``rint(255·clamp)`` — the sRGB curve by a table of the exact 8-bit thresholds
  of shading.py's formula, the specular power by numpy's own ``power`` between the
  two kernels.

Every operation is the general path's, in its order and precision, so the samples
are the general path's bit for bit (tests/test_fastpath.py checks this). Scenes
the kernels do not cover (an analytic shape, a point or spot light, a light that
casts shadows with ``shadows=True``) go the general way.
"""
from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from .shading import srgb_encode, to_u8

#: the stages that ``FastView.trace(clock=...)`` times
STAGES = ("rays", "Embree", "surface", "specular power", "Phong + sRGB")
MODE_CODES = {"shaded": 0, "flat": 1, "normals": 2, "ids": 3, "depth": 4}

#: the far bound the general path gives Embree where no analytic shape was hit:
#: nextafter(3e38) in float32 (scene.F32_MAX rounded up)
_TFAR = np.nextafter(np.float32(3.0e38), np.float32(np.inf))
_EMPTY_F32 = np.empty((0, 3), np.float32)
_EMPTY_U8 = np.empty((0, 3), np.uint8)
#: rays per task of the one-shot render (whole rows: 13 rows at 1280 wide)
BAND_RAYS = 128 * 128


def applies(view) -> bool:
    """True where ``view`` can be traced by the fused kernels: meshes only, and in
    shaded mode directional lights only, none of them casting a shadow ray."""
    scene = view.scene
    if scene.shapes or not scene.meshes:
        return False
    if view.mode != "shaded":
        return True
    for kind, _col, _pos, _dir, _att, _cut, _drop, casts in view.lights:
        if kind != "directional" or (casts and view.shadows):
            return False
    return True


def column_table(width: int, tx: float) -> np.ndarray:
    """(W,) float64: Camera.directions' horizontal coordinate a = (2x/W − 1)·tanΘ at
    the pixel centres x = i + 0.5, by the same operations (the kernels look it up
    there instead of dividing per ray)."""
    x = np.arange(width, dtype=np.float64) + 0.5
    return (2.0 * x / float(width) - 1.0) * tx


class FastView:
    """The per-view constants of the kernels (camera basis, lights, material tables)."""

    def __init__(self, view):
        scene = view.scene
        cam = view.camera
        self.view = view
        self.emb = scene.embree
        self.W = float(view.width)
        self.H = float(view.height)
        self.tx, self.ty = cam.tan_half_angles(view.width, view.height)
        self.a_tab = column_table(view.width, self.tx)
        self.basis = np.ascontiguousarray(np.stack([cam.right, cam.up, cam.towards]), dtype=np.float64)
        self.eye32 = np.asarray(view.eye, dtype=np.float32)
        self.mode = MODE_CODES[view.mode]
        lights = [(l[1], -l[3]) for l in view.lights if np.any(l[1] > 0)]
        self.light_col = np.array([c for c, _ in lights], dtype=np.float64).reshape(-1, 3)
        self.light_dir = np.array([d for _, d in lights], dtype=np.float64).reshape(-1, 3)
        mat = np.arange(len(scene.materials))
        self.mat_base = scene.mat_e[mat] + scene.mat_ka[mat] * scene.ambient
        self.mat_kd = np.ascontiguousarray(scene.mat_kd, dtype=np.float64)
        self.mat_ks = np.ascontiguousarray(scene.mat_ks, dtype=np.float64)
        self.mat_n = np.ascontiguousarray(scene.mat_n, dtype=np.float64)
        self.mat_spec = np.any(scene.mat_ks > 0, axis=1)
        self.prim_material = np.ascontiguousarray(scene.prim_material, dtype=np.int64)
        self.mesh_ids = np.ascontiguousarray(scene.mesh_ids, dtype=np.int32)
        self.face_offset = np.ascontiguousarray(self.emb.face_offset, dtype=np.int64)
        self.corner = self.emb.corner_normals
        self.face = self.emb.face_normals
        bg = scene.background
        self.bg = np.asarray(bg, dtype=np.float64)
        miss = np.clip(bg, 0.0, 1.0)
        self.miss_rgb = to_u8(srgb_encode(miss) if view.mode == "shaded" else bg)
        self.smooth = bool(view.smooth)

    def trace(self, x: np.ndarray, y: np.ndarray, out=None, clock: dict | None = None):
        """Samples at image positions x, y (contiguous float64, pixel units): see
        ``View.trace``. ``out`` may give the arrays to fill, (t, ids, normals, value,
        rgb) of the shapes and dtypes of ``Samples`` (value, rgb None where the mode
        has none): the one-shot render passes views of its framebuffers. ``clock``, if
        given, gathers the seconds spent in each stage (for ``raycast bench``)."""
        from .render import Samples

        tick = time.perf_counter
        t0 = tick()

        n = len(x)
        want_value = self.mode <= 2
        want_rgb = self.mode <= 3
        if out is None:
            out = (np.empty(n, np.float64), np.empty(n, np.int32), np.empty((n, 3), np.float32),
                   np.empty((n, 3), np.float32) if want_value else None,
                   np.empty((n, 3), np.uint8) if want_rgb else None)
        t, ids, normals, value, rgb = out
        d32 = np.empty((n, 3), np.float32)
        d64 = np.empty((n, 3), np.float64)
        _directions(x, y, self.W, self.H, self.tx, self.ty, self.basis, self.a_tab, d64, d32)
        t1 = tick()
        res = self.emb.intersect(self.eye32, d32, np.full(n, _TFAR, np.float32))
        t2 = tick()
        nl = len(self.light_col) if self.mode == 0 else 0
        hit_rows = np.empty(n if self.mode == 0 else 0, np.int32)
        nl_buf = np.empty((nl, n))
        vr_buf = np.empty((nl, n))
        ex_buf = np.empty((nl, n))
        nh = _surface(d64, res["tfar"], res["primID"], res["geomID"], res["u"], res["v"],
                      self.mesh_ids, self.face_offset, self.corner, self.face, self.smooth,
                      self.prim_material, self.mat_kd, self.mat_n, self.mat_spec, self.light_dir,
                      self.bg, self.miss_rgb, self.mode, t, ids, normals,
                      _EMPTY_F32 if value is None else value, _EMPTY_U8 if rgb is None else rgb,
                      hit_rows, nl_buf, vr_buf, ex_buf)
        t3 = t4 = tick()
        if self.mode == 0 and nh:
            # numpy's power, as shading.phong calls it (array ** array), so that the
            # specular term is the general path's to the last bit.
            pw_buf = np.empty((nl, nh))
            for j in range(nl):
                np.power(vr_buf[j, :nh], ex_buf[j, :nh], out=pw_buf[j])
            t4 = tick()
            _phong(nh, hit_rows, ids, self.prim_material, self.mat_base, self.mat_kd, self.mat_ks,
                   self.mat_spec, self.light_col, nl_buf, pw_buf, SRGB_THRESHOLDS, _SRGB_GUESS, value, rgb)
        if clock is not None:
            t5 = tick()
            for stage, dt in zip(STAGES, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4)):
                clock[stage] = clock.get(stage, 0.0) + dt
        return Samples(t, ids, normals, value, rgb)

    def render_into(self, executor, t, ids, normals, value, rgb) -> None:
        """The whole image into (H, W, ...) framebuffers, in bands of whole rows of at
        least BAND_RAYS rays: a band is contiguous in every framebuffer, so the kernels
        write their results in place (no copy), and each task is large enough for two
        threads to scale (notes/performance.md)."""
        W, H = self.view.width, self.view.height
        rows = max(1, -(-BAND_RAYS // W))
        bands = [(y0, min(H, y0 + rows)) for y0 in range(0, H, rows)]
        xs = np.arange(W, dtype=np.float64) + 0.5
        flat = lambda a, y0, y1: None if a is None else a[y0:y1].reshape((y1 - y0) * W, *a.shape[2:])  # noqa: E731

        def run(band):
            y0, y1 = band
            x = np.tile(xs, y1 - y0)
            y = np.repeat(np.arange(y0, y1, dtype=np.float64) + 0.5, W)
            self.trace(x, y, tuple(flat(a, y0, y1) for a in (t, ids, normals, value, rgb)))

        if len(bands) == 1:
            run(bands[0])
        else:
            list(executor.map(run, bands))


def _srgb_thresholds() -> np.ndarray:
    """(257,) float64: entry k (1..255) is the least float64 c whose shaded 8-bit value
    ``to_u8(srgb_encode(clip(c, 0, 1)))`` is at least k, found by bisection on the bit
    patterns of the non-negative doubles with shading.py's own functions; entry 0 is
    −inf and entry 256 +inf (sentinels). The kernel's table lookup is therefore that
    formula exactly, given that it never decreases (tests/test_fastpath.py checks)."""
    k = np.arange(1, 256)
    lo = np.full(255, np.float64(0.0).view(np.int64))
    hi = np.full(255, np.float64(1.0).view(np.int64))
    while np.any(hi - lo > 1):
        mid = (lo + hi) // 2
        ok = to_u8(srgb_encode(np.clip(mid.view(np.float64), 0.0, 1.0))) >= k
        hi = np.where(ok, mid, hi)
        lo = np.where(ok, lo, mid)
    return np.concatenate([[-np.inf], hi.view(np.float64), [np.inf]])


#: bins of [0, 1] for the first guess of the sRGB lookup: fine enough that a bin
#: holds at most one threshold (the steepest step, 1/(12.92·255), is wider than 1/4096)
_BINS = 4096
SRGB_THRESHOLDS = _srgb_thresholds()
_SRGB_GUESS = (np.searchsorted(SRGB_THRESHOLDS, np.arange(_BINS + 1) / _BINS, side="right") - 1).astype(np.uint8)


@njit(nogil=True, cache=True)
def srgb_u8(c, thresholds, guess):  # pragma: no cover - compiled
    """``to_u8(srgb_encode(clip(c, 0, 1)))`` of a float64 linear colour, by table."""
    c = min(max(c, 0.0), 1.0)
    if c != c:  # NaN: the formula gives 0 (rint(NaN) casts to 0); keeps the index in bounds
        c = 0.0
    k = np.int64(guess[np.int64(c * 4096.0)])
    while c >= thresholds[k + 1]:
        k += 1
    return np.uint8(k)


@njit(nogil=True, cache=True)
def _u8(c):  # pragma: no cover - compiled
    return np.uint8(np.rint(255.0 * min(max(c, 0.0), 1.0)))


@njit(nogil=True, cache=True)
def _directions(x, y, W, H, tx, ty, basis, a_tab, out, out32):  # pragma: no cover - compiled
    # Camera.directions, operation for operation (its comments say why); the basis
    # is read into scalars first so that the loop keeps them in registers.
    r0, r1, r2 = basis[0, 0], basis[0, 1], basis[0, 2]
    u0, u1, u2 = basis[1, 0], basis[1, 1], basis[1, 2]
    w0, w1, w2 = basis[2, 0], basis[2, 1], basis[2, 2]
    y_last = np.nan
    b = 0.0
    for i in range(len(x)):
        xv = x[i]
        if xv >= 0.0 and xv < W and xv == math.floor(xv) + 0.5:  # a pixel centre: by table
            a = a_tab[np.int64(xv)]
        else:
            a = (2.0 * xv / W - 1.0) * tx
        if y[i] != y_last:  # rows of samples share y: one division per row
            y_last = y[i]
            b = (1.0 - 2.0 * y_last / H) * ty
        inv = 1.0 / math.sqrt(1.0 + a * a + b * b)
        d0 = (w0 + a * r0 + b * u0) * inv
        d1 = (w1 + a * r1 + b * u1) * inv
        d2 = (w2 + a * r2 + b * u2) * inv
        out[i, 0] = d0
        out[i, 1] = d1
        out[i, 2] = d2
        out32[i, 0] = np.float32(d0)
        out32[i, 1] = np.float32(d1)
        out32[i, 2] = np.float32(d2)


@njit(nogil=True, cache=True)
def _surface(d64, tfar, prim_id, geom_id, bu, bv,
             mesh_ids, face_offset, corner, face, smooth,
             prim_material, mat_kd, mat_n, mat_spec, light_dir, bg, miss_rgb, mode,
             t_out, ids_out, n_out, value_out, rgb_out, hit_rows, nl_buf, vr_buf, ex_buf):  # pragma: no cover
    """Everything but the specular power: t, ids, the viewer-facing normal; the
    finished colour in flat, normals and ids modes; in shaded mode, per light, N·L
    and max(V·R, 0) with its exponent for the hit rows (compacted: entry h of the
    buffers is ray hit_rows[h]). ``d64`` are the rays' float64 directions. Returns
    the number of hits."""
    one32 = np.float32(1.0)
    nlights = light_dir.shape[0]
    nh = 0
    for i in range(len(prim_id)):
        pm = prim_id[i]
        if pm < 0:
            t_out[i] = np.inf
            ids_out[i] = -1
            for k in range(3):
                n_out[i, k] = 0.0
                if mode <= 2:
                    value_out[i, k] = bg[k]
                if mode <= 3:
                    rgb_out[i, k] = miss_rgb[k]
            continue
        g = geom_id[i]
        pid = mesh_ids[g]
        f = face_offset[g] + pm
        t_out[i] = np.float64(tfar[i])
        ids_out[i] = pid
        d0 = d64[i, 0]
        d1 = d64[i, 1]
        d2 = d64[i, 2]
        # Scene.normals: corner normals interpolated in float32, normalised in float64.
        ln = s0 = s1 = s2 = 0.0
        if smooth:
            u = bu[i]
            v = bv[i]
            w = one32 - u - v
            s0 = np.float64(corner[f, 0] * w + corner[f, 3] * u + corner[f, 6] * v)
            s1 = np.float64(corner[f, 1] * w + corner[f, 4] * u + corner[f, 7] * v)
            s2 = np.float64(corner[f, 2] * w + corner[f, 5] * u + corner[f, 8] * v)
            ln = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
        if ln > 0:
            n0 = s0 / ln
            n1 = s1 / ln
            n2 = s2 / ln
        else:
            n0 = np.float64(face[f, 0])
            n1 = np.float64(face[f, 1])
            n2 = np.float64(face[f, 2])
        # Turn the shading normal to face the viewer (N·V <= 0 with V the ray).
        if n0 * d0 + n1 * d1 + n2 * d2 > 0:
            n0 = n0 * -1.0
            n1 = n1 * -1.0
            n2 = n2 * -1.0
        n_out[i, 0] = np.float32(n0)
        n_out[i, 1] = np.float32(n1)
        n_out[i, 2] = np.float32(n2)
        if mode == 3:
            h = ((np.int64(pid) + 1) * 0x9E3779B1) & 0xFFFFFF
            rgb_out[i, 0] = np.uint8((h >> 16) & 0xFF)
            rgb_out[i, 1] = np.uint8((h >> 8) & 0xFF)
            rgb_out[i, 2] = np.uint8(h & 0xFF)
        elif mode == 2:
            c0 = 0.5 * (n0 + 1.0)
            c1 = 0.5 * (n1 + 1.0)
            c2 = 0.5 * (n2 + 1.0)
            value_out[i, 0] = np.float32(c0)
            value_out[i, 1] = np.float32(c1)
            value_out[i, 2] = np.float32(c2)
            rgb_out[i, 0] = _u8(c0)
            rgb_out[i, 1] = _u8(c1)
            rgb_out[i, 2] = _u8(c2)
        elif mode == 1:
            m = prim_material[pid]
            for k in range(3):
                value_out[i, k] = np.float32(mat_kd[m, k])
                rgb_out[i, k] = _u8(mat_kd[m, k])
        elif mode == 0:
            m = prim_material[pid]
            hit_rows[nh] = i
            for j in range(nlights):
                L0 = light_dir[j, 0]
                L1 = light_dir[j, 1]
                L2 = light_dir[j, 2]
                nl = n0 * L0 + n1 * L1 + n2 * L2
                nl_buf[j, nh] = nl
                vr_buf[j, nh] = 0.0
                ex_buf[j, nh] = 1.0
                if nl > 0 and mat_spec[m]:
                    # shading.phong: R = 2(N·L)N − L, V = −d
                    q0 = 2.0 * nl * n0 - L0
                    q1 = 2.0 * nl * n1 - L1
                    q2 = 2.0 * nl * n2 - L2
                    vr_buf[j, nh] = max(-d0 * q0 + -d1 * q1 + -d2 * q2, 0.0)
                    ex_buf[j, nh] = mat_n[m]
            nh += 1
    return nh


@njit(nogil=True, cache=True)
def _phong(nh, hit_rows, ids, prim_material, mat_base, mat_kd, mat_ks, mat_spec, light_col,
           nl_buf, pw_buf, thresholds, guess, value_out, rgb_out):  # pragma: no cover - compiled
    """shading.phong for directional lights without shadow rays, from N·L and the
    specular powers of ``_surface``; then the clamp, sRGB and 8 bits."""
    nlights = light_col.shape[0]
    for h in range(nh):
        i = hit_rows[h]
        m = prim_material[ids[i]]
        spec = mat_spec[m]
        c0 = mat_base[m, 0]
        c1 = mat_base[m, 1]
        c2 = mat_base[m, 2]
        for j in range(nlights):
            nl = nl_buf[j, h]
            if not nl > 0:
                continue
            e0 = mat_kd[m, 0] * nl
            e1 = mat_kd[m, 1] * nl
            e2 = mat_kd[m, 2] * nl
            if spec:
                p = pw_buf[j, h]
                e0 = e0 + mat_ks[m, 0] * p
                e1 = e1 + mat_ks[m, 1] * p
                e2 = e2 + mat_ks[m, 2] * p
            c0 = c0 + light_col[j, 0] * e0
            c1 = c1 + light_col[j, 1] * e1
            c2 = c2 + light_col[j, 2] * e2
        value_out[i, 0] = np.float32(c0)
        value_out[i, 1] = np.float32(c1)
        value_out[i, 2] = np.float32(c2)
        rgb_out[i, 0] = srgb_u8(c0, thresholds, guess)
        rgb_out[i, 1] = srgb_u8(c1, thresholds, guess)
        rgb_out[i, 2] = srgb_u8(c2, thresholds, guess)
