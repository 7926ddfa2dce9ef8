"""Stage 4 of the tile kernel: the scene format's Phong, light by light in the scene's
order, with the lights' shadow rays.

For the light at hand, ``light_lanes`` finds each lit lane's unit vector L towards
the light, N·L and the light's scale (attenuation over distance, a spot's cone and
dropoff); a lane with N·L <= 0 or a zero scale takes nothing from it. Where the light
casts shadows, the lane's shadow ray leaves the hit point offset along the geometric
normal (the face's, or the shape's) to the side of the light; a convex shape cannot
shadow its own outer side, so its ray skips it. The driver walks the shapes and asks
Embree's any-hit query for the rays no shape blocked (``shadow_rays``,
``shadow_blocked``); ``phong`` adds kd·(N·L) + ks·max(V·R, 0)^n of the lanes still lit.
"""
from __future__ import annotations

import math

import numpy as np

from .. import embree as E
from .jit import helper
from .maths import greater, lesser, raise_to
from .rays import set_ray
from .records import DIRECTIONAL, PW, SHADOW_TFAR_MAX, SPOT
from .walk import OFF

INF = np.inf


@helper
def shadow_ray(k, pk, mesh, L0, L1, L2, dist):  # pragma: no cover - compiled
    """Lane k's shadow ray towards a light along (L0, L1, L2) at ``dist``, for the walk
    (``pk.wo``, ``wd``, ``wtmax``, ``wskip``)."""
    f = pk.face[k]  # the geometric normal: the face's, or the shape's
    if f >= 0:
        g0 = np.float64(mesh.face[f, 0])
        g1 = np.float64(mesh.face[f, 1])
        g2 = np.float64(mesh.face[f, 2])
    else:
        g0 = pk.geometric[0, k]
        g1 = pk.geometric[1, k]
        g2 = pk.geometric[2, k]
    s = g0 * L0 + g1 * L1 + g2 * L2
    side = -1.0 if s < 0 else (1.0 if s >= 0 else np.nan)  # np.sign, with 0 -> 1
    so = pk.offset[k] * side
    pk.shadow_rays[0] += 1
    pk.wo[0, k] = pk.p[0, k] + so * g0
    pk.wo[1, k] = pk.p[1, k] + so * g1
    pk.wo[2, k] = pk.p[2, k] + so * g2
    pk.wd[0, k] = L0
    pk.wd[1, k] = L1
    pk.wd[2, k] = L2
    pk.wtmax[k] = dist
    # a convex shape cannot shadow its outer side; seen from inside (the light behind
    # the outward normal) its far wall may hide the light
    pk.wskip[k] = pk.pid[k] if side > 0 else np.int64(-1)


@helper
def light_lanes(j, pk, lights, mesh):  # pragma: no cover - compiled
    """Light j at each lit lane: ``pk.live``, ``pk.ldir``, ``pk.nl``, ``pk.scale``, and
    the lane's shadow ray where the light casts one."""
    kind = lights[j].kind
    for k in range(PW):
        pk.live[k] = pk.hit[k] and not pk.unlit[k]
        pk.svalid[k] = 0
        if not pk.live[k]:
            continue
        if kind == DIRECTIONAL:
            L0 = -lights[j].direction[0]
            L1 = -lights[j].direction[1]
            L2 = -lights[j].direction[2]
            dist = INF
            scale = 1.0
        else:
            v0 = lights[j].position[0] - pk.p[0, k]
            v1 = lights[j].position[1] - pk.p[1, k]
            v2 = lights[j].position[2] - pk.p[2, k]
            dist = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
            L0 = v0 / dist
            L1 = v1 / dist
            L2 = v2 / dist
            att = lights[j].attenuation[0] + lights[j].attenuation[1] * dist + lights[j].attenuation[2] * dist * dist
            scale = 1.0 / att if att != 0 else 1.0
            if kind == SPOT:
                cosa = -(L0 * lights[j].direction[0] + L1 * lights[j].direction[1] + L2 * lights[j].direction[2])
                spot = 0.0
                if cosa >= lights[j].cos_cut:
                    spot = raise_to(lesser(greater(cosa, 0.0), 1.0), lights[j].dropoff)
                scale = scale * spot
        nl = pk.normal[0, k] * L0 + pk.normal[1, k] * L1 + pk.normal[2, k] * L2
        if not nl > 0:
            pk.live[k] = False
            continue
        if kind != DIRECTIONAL and not (scale > 0 and dist > 0):
            pk.live[k] = False
            continue
        pk.ldir[0, k] = L0
        pk.ldir[1, k] = L1
        pk.ldir[2, k] = L2
        pk.nl[k] = nl
        pk.scale[k] = scale
        if lights[j].casts:
            shadow_ray(k, pk, mesh, L0, L1, L2, dist)


@helper
def shadow_rays(pk, shapes, meshes):  # pragma: no cover - compiled
    """After the shapes' walk of the shadow rays (with ``shapes``): a lane a shape blocks
    is dark; with ``meshes`` the others go into Embree's shadow packet. Returns the rays
    in that packet; every lane is passed by again."""
    count = 0
    for k in range(PW):
        if pk.wskip[k] == OFF:
            continue
        pk.wskip[k] = OFF
        if shapes:
            if pk.wblocked[k]:
                pk.live[k] = False
                continue
        if meshes:
            set_ray(pk.shadow, pk.shadow32, PW, k, np.float32(pk.wo[0, k]), np.float32(pk.wo[1, k]),
                    np.float32(pk.wo[2, k]), np.float32(pk.wd[0, k]), np.float32(pk.wd[1, k]),
                    np.float32(pk.wd[2, k]), np.float32(lesser(pk.wtmax[k], SHADOW_TFAR_MAX)))
            pk.svalid[k] = -1
            count += 1
    return count


@helper
def shadow_blocked(pk):  # pragma: no cover - compiled
    """The lanes Embree found occluded (their far bound set to −inf) are dark."""
    for k in range(PW):
        if pk.svalid[k] and not pk.shadow32[E.RAY_TFAR * PW + k] >= 0.0:
            pk.live[k] = False


@helper
def phong(j, pk, mats, lights):  # pragma: no cover - compiled
    """Light j's kd·(N·L) + ks·max(V·R, 0)^n (kd the lane's base colour B), times its
    colour (and scale), added to the colour of each lane still lit."""
    for k in range(PW):
        if not pk.live[k]:
            continue
        m = pk.material[k]
        nl = pk.nl[k]
        e0 = pk.kd[0, k] * nl
        e1 = pk.kd[1, k] * nl
        e2 = pk.kd[2, k] * nl
        if mats.rows[m].specular:
            # R = 2(N·L)N − L, V = −d
            q0 = 2.0 * nl * pk.normal[0, k] - pk.ldir[0, k]
            q1 = 2.0 * nl * pk.normal[1, k] - pk.ldir[1, k]
            q2 = 2.0 * nl * pk.normal[2, k] - pk.ldir[2, k]
            vr = greater(-pk.d[0, k] * q0 + -pk.d[1, k] * q1 + -pk.d[2, k] * q2, 0.0)
            pw = raise_to(vr, mats.rows[m].shiny)
            e0 = e0 + mats.rows[m].ks[0] * pw
            e1 = e1 + mats.rows[m].ks[1] * pw
            e2 = e2 + mats.rows[m].ks[2] * pw
        col = lights[j].colour
        if lights[j].kind == DIRECTIONAL:
            pk.colour[0, k] = pk.colour[0, k] + col[0] * e0
            pk.colour[1, k] = pk.colour[1, k] + col[1] * e1
            pk.colour[2, k] = pk.colour[2, k] + col[2] * e2
        else:
            sc = pk.scale[k]
            pk.colour[0, k] = pk.colour[0, k] + (col[0] * sc) * e0
            pk.colour[1, k] = pk.colour[1, k] + (col[1] * sc) * e1
            pk.colour[2, k] = pk.colour[2, k] + (col[2] * sc) * e2
