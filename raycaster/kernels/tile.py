"""The tile kernel: one compiled call traces and colours a set of pixels, every scene,
every mode, with the GIL released; Python only allocates the outputs and hands out
tiles (``raycaster.tracer``).

``trace`` is a short driver over the stages a ray lives through, a packet of PW lanes
at a time:

1. rays (``kernels.primary``): the packet's image positions and directions;
2. nearest hit (``kernels.nearest``): the shapes through the compiled walk of their
   structure (``kernels.walk``), the meshes through Embree's packet query
   (``rtcIntersect8``, again beyond a cut-out surface), the nearer of both;
3. surface (``kernels.surface``): the point, the normals, the shadow rays' offset;
4. lights (``kernels.lights``, shaded mode): Phong light by light, with shadow rays
   through the walk and then Embree's ``rtcOccluded8`` for those no shape blocked;
5. write (``kernels.write``): every mode's values into the outputs.

The stages take named records (``kernels.records``) whose types are the same for every
scene, so each is compiled once and shared by every variant of the driver; they are
inlined by LLVM into the driver (``jit.helper``). The driver comes in variants by what a
scene needs, and only those are compiled: a scene without meshes passes no Embree
function, one without shapes no walker (the structure's kind picks the walk), and a
scene of meshes whose view casts no shadow ray no occluded function, so numba drops
that code. The mode, the lights and whether shadows are on are read at run time.

Every primary ray goes through the same code whichever call made it: whole images
(rectangles as lattices of step 1), the progressive passes (strided lattices) and
samples at image positions (anti-aliasing, picks). A ray's answer does not depend on
the other rays of its packet (Embree's, tests/test_embree.py; the walk is per ray), so
all give the same pixels.
"""
from __future__ import annotations

import numpy as np

from . import precompile, walk
from .jit import driver, unmanaged
from .lights import light_lanes, phong, shadow_blocked, shadow_rays
from .nearest import (
    MAX_LAYERS,
    beyond_cut_outs,
    end_walks,
    mesh_rays,
    nearest,
    prefetch_corners,
    shadows_as_hits,
    shadows_beyond_cut_outs,
)
from .primary import lattice_packet, lattice_packets, primary, sample_packet
from .records import PW, SHADED
from .surface import surface
from .write import record, shaded


@driver
def trace(isect, occl, scene, walker, table, app, sx, sy, lat, tables, out, pk):  # pragma: no cover - compiled
    """Trace and colour samples: with samples (``sx`` not empty) the image positions
    (sx[i], sy[i]) into row i of ``out``, PW consecutive samples to a packet; else the
    ``Lattices`` ``lat`` one after another, in packets of BLOCK_W × BLOCK_H lattice points.

    ``isect``/``occl``: Embree's packet functions (None: no meshes, or no shadow ray to
    them) and ``scene`` the Embree scene's address; ``walker``: (structure, traversal
    stack) of the shapes (None: no shapes), for primary and shadow rays alike;
    ``table`` the shapes' ``ShapeTable`` and ``app`` the meshes' ``Appearance`` (None:
    no shapes, no appearance drawn: their code is not compiled); ``tables`` the view's
    ``Tables``; ``out`` the ``Outputs``; ``pk`` this thread's workspace (``records.packet``)."""
    # numba drops the code of ``walker is not None`` (``app``, ``table``) at compile time
    # only while it is the argument itself, never assigned: the stripped copy has another name
    wk, tab, ap, sx, sy, lat, tables, out, work = unmanaged((walker, table, app, sx, sy, lat, tables, out, pk))
    pk = work[0]  # the record: passed on as a pointer
    rays, mesh, mats, lights, options = tables
    opts = options[0]  # the record: passed on as a pointer
    count = sx.shape[0]
    for r in range(1 if count else lat.shape[0]):
        packets = (count + PW - 1) // PW if count else lattice_packets(lat, r)
        for q in range(packets):
            n = sample_packet(sx, sy, q, pk) if count else lattice_packet(lat, r, q, pk)
            primary(pk, n, rays)
            if walker is not None:
                walk.walk_lanes(wk[0], tab, wk[1], pk, np.int64(n))
            end_walks(pk, n)
            if isect is not None:
                mesh_rays(pk, n, rays)
                isect(pk.valid.ctypes.data, scene, pk.ray.ctypes.data, 0)
                if app is not None and opts.cut_outs:
                    for _ in range(MAX_LAYERS):
                        if not beyond_cut_outs(pk, n, mesh, ap, mats):
                            break
                        isect(pk.valid.ctypes.data, scene, pk.ray.ctypes.data, 0)
                if opts.smooth:
                    prefetch_corners(pk, n, mesh)
            nearest(pk, n, tab, mesh, isect is not None)
            surface(pk, n, rays, tab, mesh, mats, ap, opts)
            record(pk, n, out, opts)
            if opts.mode != SHADED:
                continue
            for j in range(lights.shape[0]):
                light_lanes(j, pk, lights, mesh)
                if walker is not None:
                    walk.walk_lanes(wk[0], tab, wk[1], pk, np.int64(PW))
                cast = shadow_rays(pk, walker is not None, occl is not None)
                if occl is not None and cast:
                    if app is not None and opts.cut_outs:  # the first surface met may be cut out: layer by layer
                        shadows_as_hits(pk)
                        for _ in range(MAX_LAYERS):
                            isect(pk.valid.ctypes.data, scene, pk.ray.ctypes.data, 0)
                            if not shadows_beyond_cut_outs(pk, mesh, ap, mats):
                                break
                    else:
                        occl(pk.svalid.ctypes.data, scene, pk.shadow.ctypes.data, 0)
                        shadow_blocked(pk)
                phong(j, pk, mats, lights)
            shaded(pk, n, out, opts)


#: rough compile times of the callees, relative (for splitting them over two processes)
WEIGHTS = {"surface": 5.5, "walk_lanes": 5.0, "shadows_beyond_cut_outs": 1.7, "light_lanes": 1.2, "record": 0.7,
           "phong": 0.6, "primary": 0.6, "nearest": 0.5, "lattice_packet": 0.4, "mesh_rays": 0.3, "shadow_rays": 0.3,
           "sample_packet": 0.3, "beyond_cut_outs": 0.3, "shadows_as_hits": 0.3}


def calls(walker, table, app, sx, lat, tables, out, pk) -> list:
    """(callee, example arguments) of every compiled function ``trace`` calls, with the
    types it calls them with (``precompile`` compiles them ahead of the driver)."""
    i, yes = np.int64(0), True
    rays, mesh, mats, lights, opts = tables
    pk, opts = pk[0], opts[0]  # the stages take the records
    found = [(lattice_packets, (lat, i)), (lattice_packet, (lat, i, i, pk)), (sample_packet, (sx, sx, i, pk)),
             (primary, (pk, i, rays)), (end_walks, (pk, i)), (mesh_rays, (pk, i, rays)),
             (prefetch_corners, (pk, i, mesh)), (record, (pk, i, out, opts)),
             (light_lanes, (i, pk, lights, mesh)), (shadow_rays, (pk, yes, yes)), (shadow_blocked, (pk,)),
             (phong, (i, pk, mats, lights)), (shaded, (pk, i, out, opts)), (nearest, (pk, i, table, mesh, yes)),
             (surface, (pk, i, rays, table, mesh, mats, app, opts))]
    if app is not None:
        found += [(beyond_cut_outs, (pk, i, mesh, app, mats)), (shadows_as_hits, (pk,)),
                  (shadows_beyond_cut_outs, (pk, mesh, app, mats))]
    if walker is not None:
        found.append((walk.walk_lanes, (walker[0], table, walker[1], pk, i)))
    return found


#: the callees whose argument types depend on the scene (its shapes' table and structure,
#: its meshes' appearance); the others' types are the same for every scene
BY_SCENE = frozenset({"nearest", "surface", "walk_lanes", "beyond_cut_outs", "shadows_as_hits",
                      "shadows_beyond_cut_outs"})


def ahead_of_scene(found: list) -> list:
    """``calls``' list in the order to compile it before the scene is known: the
    callees every scene shares, then the others, each part the heaviest first."""
    def order(c):
        name = c[0].py_func.__name__
        return name in BY_SCENE, -WEIGHTS.get(name, 0.3)

    return sorted(found, key=order)


def compile_trace(isect, occl, scene, walker, table, app, sx, sy, lat, tables, out, pk) -> bool:
    """Compile the variant of ``trace`` for these arguments unless it is compiled or
    cached, its callees on both cores (``precompile``); whether anything was compiled."""
    return precompile.compile_variant(trace, (isect, occl, scene, walker, table, app, sx, sy, lat, tables, out, pk),
                                      calls(walker, table, app, sx, lat, tables, out, pk), WEIGHTS)

