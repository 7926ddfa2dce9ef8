"""The acceleration structures walked per ray, compiled: the nearest hit and the any-hit
test of one ray through the flat arrays ``raycaster.accel`` builds (BVH and octree as
trees of boxes, BSP as a kd-tree, the uniform grid), or over every shape where there
is no structure.

A structure only decides which shapes a ray meets, never the answer: every t comes
from ``kernels.shapes.hit`` (``Shape.intersect`` bit for bit), the nearest is the
smallest t with the lower primitive id at equal t, and pruning is conservative in the
manner of ``raycaster.accel`` (boxes padded there; here every comparison against the
best t so far carries the same relative slack, so rounding can only add tests). The
answers are therefore brute force's, whichever structure is walked.

Per ray, front to back:

* trees of boxes (BVH, octree): an ordered stack, children pushed far first, a node
  skipped once its entry lies beyond the best t;
* the kd-tree (BSP): the classic interval traversal against the splitting planes
  (near child with [t0, ts], far child with [ts, t1] stacked);
* the grid: 3D-DDA (Amanatides & Woo), the next boundary computed from the cell index.

Shapes outside the structure (unbounded: planes) are tested on every ray first.

Everything a walk reads is passed in: the ``Structure`` record (``structure``), the
``ShapeTable`` of ``kernels.shapes`` and a ``workspace`` (the traversal stack, one per
thread), so a tile kernel calls ``nearest``/``occluded`` per ray with its arguments.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba.extending import overload

from .maths import greater, lesser
from .shapes import INF, array_kernel, hit, inline, kernel, llvm_inline, permuted

#: ``Structure.kind``: every shape on every ray, a tree of boxes, a kd-tree, a grid
NONE, TREE, KD, GRID = range(4)
#: the ``skip`` of a nearest-hit walk (an any-hit walk skips a primitive id, or −1)
NEAREST = -2
#: relative slack of pruning: ``raycaster.accel`` pads item boxes by REL_SLACK × the
#: scene's size, and the walks widen every comparison against the best t by it, so that
#: rounding can only add shape tests, never drop one
REL_SLACK = 1e-9


class Structure(NamedTuple):
    """One acceleration structure as flat arrays (the same fields for every kind);
    arrays a kind's walk does not read are None (``unbounded``, ``leaf_start`` and
    ``leaf_items`` are arrays for every kind, empty where unused).

    kind : ``NONE``, ``TREE``, ``KD`` or ``GRID``.
    unbounded : (U,) int64 table rows tested on every ray (every shape for ``NONE``).
    node_lo, node_hi : (M, 3) float64 node boxes (trees; node 0 the root).
    children : (M, A) int64 child nodes, −1 none (A = 2 for the BVH and kd-tree, 8 for
        the octree).
    node_leaf : (M,) int64 the leaf of a node, −1 for an inner (or empty) node.
    split_axis, split_pos : (M,) int64 and float64, a kd-tree node's plane.
    leaf_start, leaf_items : a leaf's (or grid cell's) table rows are
        leaf_items[leaf_start[j]:leaf_start[j + 1]].
    grid_lo, grid_hi, grid_h : (3,) float64 the grid's bounds and cell size.
    grid_res : (3,) int64 cells per axis; a cell's index is (i·res1 + j)·res2 + k.
    tree_f, tree_i : (R, C) float64 and int64, one buffer seen twice (``packed_tree``):
        a tree of boxes as the walk reads it, a row per inner node holding its children's
        boxes and references, so that one row gives a node's whole visit; row 0 holds the
        root alone (the walk reads only its reference and starts there). A binary tree
        (the BVH) is walked four-wide: a row per inner node at an even depth, its
        children's children in place of its inner children.
    tree_arity : A, the children of a row (4 for a binary tree, 8 for the octree).
        Child c of row r: its box lo0 lo1 lo2 hi0 hi1 hi2 at tree_f[r, 6c:6c + 6]
        (lo <= hi per axis), its reference at tree_i[r, 6A + c]: the child's row (> 0),
        −1 − leaf for a leaf, or ``NULL`` (no child, its box inverted: +inf..−inf, never
        entered).
    stack_size : entries of the traversal stack a ray may need.
    """

    kind: int
    unbounded: np.ndarray
    node_lo: np.ndarray
    node_hi: np.ndarray
    children: np.ndarray
    node_leaf: np.ndarray
    split_axis: np.ndarray
    split_pos: np.ndarray
    leaf_start: np.ndarray
    leaf_items: np.ndarray
    grid_lo: np.ndarray
    grid_hi: np.ndarray
    grid_h: np.ndarray
    grid_res: np.ndarray
    tree_f: np.ndarray
    tree_i: np.ndarray
    tree_arity: int
    stack_size: int


# One subclass of the record per kind: numba types a record by its class, so each kind
# is compiled on its own (``walk`` picks the walk at compile time) and a scene pays
# the compile time of its own structure only.
class NoStructure(Structure):
    __slots__ = ()


class TreeStructure(Structure):
    __slots__ = ()


class KdStructure(Structure):
    __slots__ = ()


class GridStructure(Structure):
    __slots__ = ()


_RECORD = {NONE: NoStructure, TREE: TreeStructure, KD: KdStructure, GRID: GridStructure}


def _f64(a, shape=(0,)):
    return np.ascontiguousarray(np.empty(shape) if a is None else a, dtype=np.float64)


def _i64(a, shape=(0,)):
    return np.ascontiguousarray(np.empty(shape, np.int64) if a is None else a, dtype=np.int64)


#: the arrays a kind's walk never reads, None in its record: each array a kernel takes
#: from Python costs its entry code (a few milliseconds of compiling an array)
_KD_FIELDS = ("node_lo", "node_hi", "children", "node_leaf", "split_axis", "split_pos")
_GRID_FIELDS = ("grid_lo", "grid_hi", "grid_h", "grid_res")
_TREE_FIELDS = ("tree_f", "tree_i")
_UNUSED = {NONE: _KD_FIELDS + _GRID_FIELDS + _TREE_FIELDS, TREE: _KD_FIELDS + _GRID_FIELDS,
           KD: _GRID_FIELDS + _TREE_FIELDS, GRID: _KD_FIELDS + _TREE_FIELDS}


def record(kind: int, unbounded, stack_size: int = 1, tree_arity: int = 4, **arrays) -> Structure:
    """The ``Structure`` of ``kind`` (``NONE``, ``TREE``, ``KD``, ``GRID``) from its arrays
    (the fields of ``Structure``; those the kind's walk reads, the others are None): what
    each structure of ``raycaster.accel`` exports for the walk (``Accel.walk_record``)."""
    unknown = set(arrays) - set(Structure._fields)
    if unknown:
        raise TypeError(f"no Structure field {sorted(unknown)[0]!r}")
    p = dict.fromkeys(Structure._fields) | arrays
    tree_f, tree_i = p["tree_f"], p["tree_i"]
    if tree_f is None:
        tree_f, tree_i = _packed_views(np.empty((0, 32)))
    return _RECORD[kind](
        kind=kind, unbounded=_i64(unbounded),
        node_lo=_f64(p["node_lo"], (0, 3)), node_hi=_f64(p["node_hi"], (0, 3)),
        children=_i64(p["children"], (0, 2)), node_leaf=_i64(p["node_leaf"]),
        split_axis=_i64(p["split_axis"]), split_pos=_f64(p["split_pos"]),
        leaf_start=_i64(p["leaf_start"], (1,)) if p["leaf_start"] is None else _i64(p["leaf_start"]),
        leaf_items=_i64(p["leaf_items"]),
        grid_lo=_f64(p["grid_lo"], (3,)), grid_hi=_f64(p["grid_hi"], (3,)), grid_h=_f64(p["grid_h"], (3,)),
        grid_res=_i64(p["grid_res"], (3,)), tree_f=tree_f, tree_i=tree_i, tree_arity=int(tree_arity),
        stack_size=int(stack_size))._replace(**{name: None for name in _UNUSED[kind]})


def brute_force(count: int) -> Structure:
    """No structure: every one of ``count`` shapes on every ray."""
    return record(NONE, np.arange(count))


def in_leaf_order(s: Structure, table) -> tuple[Structure, object]:
    """(structure, table) with the table's rows in the order the walk reads them: the
    shapes outside the structure first, then each leaf's (or cell's) shapes where they
    first appear, then any the structure never reads; the structure's rows renumbered to
    match. The same answers (a walk's nearest t and its id do not depend on the rows'
    order: at equal t the lower primitive id wins), read from neighbouring memory: a
    leaf's shapes, their kinds and ids, in a few cache lines rather than scattered over
    the table (measured: the BVH over 100,000 spheres in random order, 5-8 % faster)."""
    n = len(table.kind)
    seq = np.concatenate([s.unbounded, s.leaf_items, np.arange(n)]).astype(np.int64)
    _, first = np.unique(seq, return_index=True)
    order = seq[np.sort(first)]  # each row at its first appearance
    if np.array_equal(order, np.arange(n)):
        return s, table
    new_row = np.empty(n, np.int64)
    new_row[order] = np.arange(n)
    return (s._replace(unbounded=np.ascontiguousarray(new_row[s.unbounded]),
                       leaf_items=np.ascontiguousarray(new_row[s.leaf_items])),
            permuted(table, order))


#: the reference of an empty child in ``Structure.tree_i``
NULL = -(2 ** 62)
#: the tree walk's reference of the shapes outside the structure
_UNBOUNDED = NULL + 1


def _packed_views(buf):
    """(float64, int64) views of one (R, C) float64 buffer."""
    return buf, buf.view(np.int64)


def packed_tree(node_lo, node_hi, children, node_leaf) -> tuple[np.ndarray, np.ndarray, int]:
    """(``Structure.tree_f``, ``tree_i``, ``tree_arity``) of a tree of boxes (``BoxTree``'s
    arrays): after row 0, the root's, a row per inner node (a node without a leaf and
    with a child) in node order, holding each child's box and reference. A binary tree
    is made four-wide: rows for the inner nodes at even depths only (the root at 0), an
    inner child replaced by its two children (a row visits the boxes of two levels at
    once: half the rows along a path, four independent box tests a row). A node with a
    leaf is a leaf (its children, if any, never walked, as before); an empty node is a
    ``NULL`` child. Each box is stored with lo <= hi per axis (the slab test of a box and
    of its axes swapped give the same t), and an axis where either side is NaN as
    −inf..+inf (that axis imposes no limit, as in ``box_entry``). Rows are 128-byte
    aligned. The walk's answers do not depend on the layout: which boxes a ray enters
    is decided by the same t, only the order of the visits may change."""
    lo = np.asarray(node_lo, dtype=np.float64).reshape(-1, 3)
    hi = np.asarray(node_hi, dtype=np.float64).reshape(-1, 3)
    children = np.asarray(children, dtype=np.int64).reshape(len(lo), -1)
    node_leaf = np.asarray(node_leaf, dtype=np.int64).reshape(len(lo))
    m, arity = children.shape
    nan = np.isnan(lo) | np.isnan(hi)
    blo = np.where(nan, -np.inf, np.minimum(lo, hi))
    bhi = np.where(nan, np.inf, np.maximum(lo, hi))
    leaf = node_leaf >= 0
    inner = ~leaf & (children >= 0).any(axis=1)
    if arity == 2:
        depth = np.zeros(m, np.int64)  # level by level from the root (a tree: each node met once)
        front = np.zeros(1, np.int64)
        level = 0
        while front.size:
            depth[front] = level
            below = children[front[inner[front]]].ravel()
            front = below[below >= 0]
            level += 1
        rows = np.flatnonzero(inner & (depth % 2 == 0))
        kids = np.full((len(rows), 4), -1, np.int64)
        for side in range(2):
            c = children[rows, side]
            cc = np.maximum(c, 0)
            expand = (c >= 0) & inner[cc]
            kids[:, 2 * side] = np.where(expand, children[cc, 0], c)
            kids[:, 2 * side + 1] = np.where(expand, children[cc, 1], -1)
        arity = 4
    else:
        rows = np.flatnonzero(inner)
        kids = children[rows]
    ref = np.full(m + 1, NULL, np.int64)  # ref[m]: a missing child (−1)
    ref[rows] = np.arange(1, len(rows) + 1)
    ref[:m][leaf] = -1 - node_leaf[leaf]
    width = -(-7 * arity // 8) * 8
    buf = _aligned((len(rows) + 1, width))
    f, i = _packed_views(buf)
    f[:] = 0.0
    # per row, its children as nodes (m: none); row 0 the root's parent
    kids = np.concatenate([np.array([[0] + [-1] * (arity - 1)]), kids])
    kids = np.where(kids >= 0, kids, m)
    cref = ref[kids]
    empty = cref == NULL
    box = np.empty((len(rows) + 1, arity, 6))
    box[..., :3] = np.concatenate([blo, np.full((1, 3), np.inf)])[kids]
    box[..., 3:] = np.concatenate([bhi, np.full((1, 3), -np.inf)])[kids]
    box[empty, :3] = np.inf
    box[empty, 3:] = -np.inf
    f[:, :6 * arity] = box.reshape(len(rows) + 1, 6 * arity)
    i[:, 6 * arity:7 * arity] = cref
    return f, i, arity


def _aligned(shape, align=128):
    """A C-contiguous float64 array of ``shape`` whose data starts at a multiple of
    ``align`` bytes."""
    n = int(np.prod(shape))
    raw = np.empty(n + align // 8)
    skip = (-raw.ctypes.data % align) // 8
    return raw[skip:skip + n].reshape(shape)


def workspace(s: Structure) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A ray's traversal stack for ``s``: (nodes int64, entry t, exit t); one per thread,
    reused for every ray."""
    n = max(int(s.stack_size), 1)
    return np.empty(n, np.int64), np.empty(n), np.empty(n)


# ------------------------------------------------------------------ helpers
@inline
def slacked(limit, onorm):  # pragma: no cover - compiled
    """``limit`` widened by the relative slack of every pruning comparison."""
    return limit + REL_SLACK * (limit + onorm) + 1e-300


@inline
def box_entry(lo, hi, j, o, inv):  # pragma: no cover - compiled
    """Entry and exit t of the ray (o, 1/d) into box j of (lo, hi), the entry clipped to
    0; an axis where 0·inf is NaN (the origin on a slab plane of a ray parallel to it)
    imposes no limit."""
    tn = 0.0
    tf = INF
    for a in range(3):
        t0 = (lo[j, a] - o[a]) * inv[a]
        t1 = (hi[j, a] - o[a]) * inv[a]
        if t0 != t0 or t1 != t1:
            continue
        if t0 > t1:
            t0, t1 = t1, t0
        if t0 > tn:
            tn = t0
        if t1 < tf:
            tf = t1
    return tn, tf


def _test_rows(table, rows, a, b, o, d, tmax, skip, best_t, best_k):  # pragma: no cover - compiled
    """Test the shapes rows[a:b] on the ray. Nearest (``skip`` is ``NEAREST``): fold hits
    at t <= tmax into (best_t, best_k), smaller t first, at equal t the lower id.
    Any-hit: stop at a hit at t < tmax, a convex shape whose id is ``skip`` passed by (it
    cannot shadow its own lit side). Returns (best_t, best_k, blocked).

    The kind of test comes from ``skip``, a number, rather than from a flag: numba
    compiles a function once per literal argument, and this one holds every shape's
    test."""
    anyhit = skip != NEAREST
    ids = table.ids
    for i in range(a, b):
        k = rows[i]
        if anyhit and table.convex[k] and ids[k] == skip:
            continue
        t = hit(table, k, o, d)  # one call site: the inlined dispatch typed and compiled once
        if anyhit:
            if t < tmax:
                return best_t, k, True
        elif t <= tmax and (t < best_t or (t == best_t and t < INF and ids[k] < ids[best_k])):
            best_t = t
            best_k = k
    return best_t, best_k, False


test_rows = kernel(_test_rows)
#: the same inlined by LLVM where the tree walk calls it (one call site for all its
#: rows): compiled once, and no call passing the table's arrays per leaf
_test_rows_inline = llvm_inline(_test_rows)


# -------------------------------------------------------------------- walks
# The tree walk's small helpers are compiled functions, not inlined by numba: LLVM
# inlines them all the same (measured: the same speed), while numba's inlining typed
# each of their five call sites again (4.5 s more of the first render's compiling).
@kernel
def _child_entry(f, r, b, near, o, inv):  # pragma: no cover - compiled
    """Entry and exit t of the ray (o, 1/d) into the box at tree_f[r, b:b + 6], the entry
    clipped to 0: ``box_entry`` with the near and far plane of each axis chosen by the
    sign of d beforehand (``near``: 0 or 3 per axis), so that no t needs a swap; a NaN t
    (0·inf: the origin on a slab plane of a ray parallel to it) imposes no limit, the
    other t of that axis being then ±inf on the side that imposes none."""
    n0, n1, n2 = near
    t0 = (f[r, b + n0] - o[0]) * inv[0]
    t1 = (f[r, b + 3 - n0] - o[0]) * inv[0]
    u0 = (f[r, b + 1 + n1] - o[1]) * inv[1]
    u1 = (f[r, b + 4 - n1] - o[1]) * inv[1]
    v0 = (f[r, b + 2 + n2] - o[2]) * inv[2]
    v1 = (f[r, b + 5 - n2] - o[2]) * inv[2]
    tn = 0.0
    tf = INF
    if t0 > tn:
        tn = t0
    if u0 > tn:
        tn = u0
    if v0 > tn:
        tn = v0
    if t1 < tf:
        tf = t1
    if u1 < tf:
        tf = u1
    if v1 < tf:
        tf = v1
    return tn, tf


@kernel
def _push(stack_n, stack_t, base, sp, tn, c):  # pragma: no cover - compiled
    """Stack c entered at tn among the entries stack_t[base:sp] (descending, the nearest
    on top); returns the new top."""
    m = sp  # insert, keeping stack_t[base:] descending
    while m > base and stack_t[m - 1] < tn:
        stack_t[m] = stack_t[m - 1]
        stack_n[m] = stack_n[m - 1]
        m -= 1
    stack_t[m] = tn
    stack_n[m] = c
    return sp + 1


def _tree(s, table, o, d, tmax, skip, ws):  # pragma: no cover - compiled
    """Ordered stack traversal of a tree of boxes through its packed rows
    (``Structure.tree_f``): at a row, of the children the ray enters before the limit,
    the nearest is visited next and the others are stacked, nearest on top; a stacked
    child whose entry now lies beyond the limit is passed by. A reference < 0 is a leaf."""
    anyhit = skip != NEAREST
    best_t = INF
    best_k = np.int64(-1)
    inv, onorm = _ray_constants(o, d)
    near = (0 if inv[0] >= 0 else 3, 0 if inv[1] >= 0 else 3, 0 if inv[2] >= 0 else 3)
    stack_n, stack_t, _ = ws
    lim = slacked(lesser(best_t, tmax), onorm)
    f = s.tree_f
    refs = s.tree_i
    arity = s.tree_arity
    at = 6 * arity  # the references' column
    # the shapes outside first, then the root's reference in row 0 (its row, or its leaf):
    # the root's own box is not tested, a ray entering one of its children's being in it
    root = refs[0, at]
    if root == NULL and not s.unbounded.shape[0]:
        return best_t, best_k, False
    node = np.int64(_UNBOUNDED if s.unbounded.shape[0] else root)
    sp = np.int64(0)  # not a literal: each literal argument would compile a callee again
    while True:
        if node < 0:  # rows of shapes, at one call site (the dispatch inlined once)
            if node == _UNBOUNDED:
                rows = s.unbounded
                a = np.int64(0)
                b = np.int64(rows.shape[0])
                node = root
            else:
                rows = s.leaf_items
                a = s.leaf_start[-1 - node]
                b = s.leaf_start[-node]
                node = NULL
            best_t, best_k, blocked = _test_rows_inline(table, rows, a, b, o, d, tmax, skip, best_t, best_k)
            if blocked:
                return best_t, best_k, True
            if not anyhit:
                lim = slacked(lesser(best_t, tmax), onorm)
        elif arity == 4:  # the four boxes first (independent: their arithmetic overlaps); empty ones are never entered
            r = node
            t0, f0 = _child_entry(f, r, np.int64(0), near, o, inv)
            t1, f1 = _child_entry(f, r, np.int64(6), near, o, inv)
            t2, f2 = _child_entry(f, r, np.int64(12), near, o, inv)
            t3, f3 = _child_entry(f, r, np.int64(18), near, o, inv)
            base = sp
            if t0 <= f0 and t0 <= lim:
                sp = _push(stack_n, stack_t, base, sp, t0, refs[r, at])
            if t1 <= f1 and t1 <= lim:
                sp = _push(stack_n, stack_t, base, sp, t1, refs[r, at + 1])
            if t2 <= f2 and t2 <= lim:
                sp = _push(stack_n, stack_t, base, sp, t2, refs[r, at + 2])
            if t3 <= f3 and t3 <= lim:
                sp = _push(stack_n, stack_t, base, sp, t3, refs[r, at + 3])
            node = NULL
        else:  # the octree's eight, the missing ones passed by
            r = node
            base = sp
            for j in range(arity):
                c = refs[r, at + j]
                if c == NULL:
                    continue
                tn, tf = _child_entry(f, r, 6 * j, near, o, inv)
                if tn <= tf and tn <= lim:
                    sp = _push(stack_n, stack_t, base, sp, tn, c)
            node = NULL
        if node == NULL:  # the next stacked node still worth entering
            while sp > 0:
                sp -= 1
                if stack_t[sp] <= lim:
                    node = stack_n[sp]
                    break
            if node == NULL:
                return best_t, best_k, False


def _kd(s, table, o, d, tmax, skip, ws):  # pragma: no cover - compiled
    """The kd-tree walk: at an inner node the ray's interval [t0, t1] meets the plane at
    ts; the near child alone if ts lies beyond t1 (or behind the origin), the far one
    alone if before t0, else the near child with [t0, ts] and later the far one with
    [ts, t1]. A ray parallel to a plane stays on its side (on it: the low side, which
    holds every shape touching the plane too)."""
    anyhit = skip != NEAREST
    best_t, best_k, blocked = _unbounded(s, table, o, d, tmax, skip)
    if blocked:
        return best_t, best_k, True
    inv, onorm = _ray_constants(o, d)
    stack_n, stack_t0, stack_t1 = ws
    lim = slacked(lesser(best_t, tmax), onorm)
    tn, tf = box_entry(s.node_lo, s.node_hi, 0, o, inv)
    if not (tn <= tf and tn <= lim):
        return best_t, best_k, False
    stack_n[0] = 0
    stack_t0[0] = tn
    stack_t1[0] = tf
    sp = 1
    children = s.children
    while sp > 0:
        sp -= 1
        node = stack_n[sp]
        t0 = stack_t0[sp]
        t1 = stack_t1[sp]
        if t0 > lim:
            continue
        while True:
            leaf = s.node_leaf[node]
            if leaf >= 0:
                best_t, best_k, blocked = test_rows(table, s.leaf_items, s.leaf_start[leaf], s.leaf_start[leaf + 1],
                                                    o, d, tmax, skip, best_t, best_k)
                if blocked:
                    return best_t, best_k, True
                if not anyhit:
                    lim = slacked(lesser(best_t, tmax), onorm)
                break
            if children[node, 0] < 0:  # an empty leaf
                break
            a = s.split_axis[node]
            p = s.split_pos[node]
            oa = o[a]
            ia = inv[a]
            if abs(ia) == INF:
                node = children[node, 0] if oa <= p else children[node, 1]
                continue
            below = oa < p or (oa == p and ia < 0)
            near = children[node, 0] if below else children[node, 1]
            far = children[node, 1] if below else children[node, 0]
            ts = (p - oa) * ia
            if ts > t1 or ts <= 0:
                node = near
            elif ts < t0:
                node = far
            else:
                if ts <= lim:
                    stack_n[sp] = far
                    stack_t0[sp] = ts
                    stack_t1[sp] = t1
                    sp += 1
                node = near
                t1 = ts
    return best_t, best_k, False


@inline
def _cell(x, lo, h, res):  # pragma: no cover - compiled
    """The grid cell index along one axis of a coordinate x, clipped to the grid."""
    return np.int64(lesser(greater(np.floor((x - lo) / h), 0.0), res - 1.0))


def _grid(s, table, o, d, tmax, skip, ws):  # pragma: no cover - compiled
    """3D-DDA from the cell where the ray enters the grid, until the entry of the next
    cell lies beyond the limit or the ray leaves the grid."""
    anyhit = skip != NEAREST
    best_t, best_k, blocked = _unbounded(s, table, o, d, tmax, skip)
    if blocked:
        return best_t, best_k, True
    inv, onorm = _ray_constants(o, d)
    glo = s.grid_lo
    h = s.grid_h
    res = s.grid_res
    tn = 0.0
    tf = INF
    for a in range(3):
        t0 = (glo[a] - o[a]) * inv[a]
        t1 = (s.grid_hi[a] - o[a]) * inv[a]
        if t0 != t0 or t1 != t1:
            continue
        tn = greater(tn, lesser(t0, t1))
        tf = lesser(tf, greater(t0, t1))
    tend = lesser(tf, slacked(lesser(best_t, tmax), onorm))
    if not tn <= tend:
        return best_t, best_k, False
    tcur = tn
    c0 = _cell(o[0] + tcur * d[0], glo[0], h[0], res[0])
    c1 = _cell(o[1] + tcur * d[1], glo[1], h[1], res[1])
    c2 = _cell(o[2] + tcur * d[2], glo[2], h[2], res[2])
    # the step along each axis, and which edge of the current cell the ray leaves by
    s0 = 1 if d[0] > 0 else (-1 if d[0] < 0 else 0)
    s1 = 1 if d[1] > 0 else (-1 if d[1] < 0 else 0)
    s2 = 1 if d[2] > 0 else (-1 if d[2] < 0 else 0)
    e0 = 1 if s0 > 0 else 0
    e1 = 1 if s1 > 0 else 0
    e2 = 1 if s2 > 0 else 0
    lim = tend
    while tcur <= lim:
        flat = (c0 * res[1] + c1) * res[2] + c2
        a = s.leaf_start[flat]
        b = s.leaf_start[flat + 1]
        if b > a:
            best_t, best_k, blocked = test_rows(table, s.leaf_items, a, b, o, d, tmax, skip, best_t, best_k)
            if blocked:
                return best_t, best_k, True
            if not anyhit:
                lim = lesser(slacked(lesser(best_t, tmax), onorm), tend)
        nxt = INF
        ax = -1
        if s0 != 0:
            t = (glo[0] + (c0 + e0) * h[0] - o[0]) * inv[0]
            if t < nxt:
                nxt = t
                ax = 0
        if s1 != 0:
            t = (glo[1] + (c1 + e1) * h[1] - o[1]) * inv[1]
            if t < nxt:
                nxt = t
                ax = 1
        if s2 != 0:
            t = (glo[2] + (c2 + e2) * h[2] - o[2]) * inv[2]
            if t < nxt:
                nxt = t
                ax = 2
        if ax < 0:
            break
        tcur = nxt
        if ax == 0:
            c0 += s0
            if c0 < 0 or c0 >= res[0]:
                break
        elif ax == 1:
            c1 += s1
            if c1 < 0 or c1 >= res[1]:
                break
        else:
            c2 += s2
            if c2 < 0 or c2 >= res[2]:
                break
    return best_t, best_k, False


def walk(s, table, o, d, tmax, skip, ws):  # pragma: no cover - compiled
    """The shapes outside the structure, then the structure: (best t, table row, blocked)
    (see ``nearest`` and ``occluded``; ``skip`` as in ``test_rows``). Compiled once for
    both, the walk of the record's class chosen when numba compiles the caller (below)."""
    raise NotImplementedError("compiled only")


@inline
def _ray_constants(o, d):  # pragma: no cover - compiled
    """1/d per axis (±inf along an axis the ray does not move on) and the size of o."""
    return (1.0 / d[0], 1.0 / d[1], 1.0 / d[2]), greater(greater(abs(o[0]), abs(o[1])), abs(o[2]))


@inline
def _unbounded(s, table, o, d, tmax, skip):  # pragma: no cover - compiled
    """``test_rows`` over the shapes outside the structure: (best t, table row, blocked)."""
    if s.unbounded.shape[0]:
        return test_rows(table, s.unbounded, np.int64(0), np.int64(s.unbounded.shape[0]), o, d, tmax, skip, INF,
                         np.int64(-1))
    return INF, np.int64(-1), False


def _no_structure(s, table, o, d, tmax, skip, ws):  # pragma: no cover - compiled
    return _unbounded(s, table, o, d, tmax, skip)


@overload(walk, jit_options=dict(nogil=True, error_model="numpy", _nrt=False, forceinline=True,
                                  no_cpython_wrapper=True, no_cfunc_wrapper=True))
def _walk_by_kind(s, table, o, d, tmax, skip, ws):
    """The walk of the record's class, one function compiled once and inlined by LLVM
    into each loop that calls it (``forceinline``): called instead, each call passed the
    record's and the table's two dozen arrays, a quarter of a walk's time; inlined by
    numba, it was typed and compiled again in each caller (2.6 s more of the first
    render's compiling)."""
    return {NoStructure: _no_structure, TreeStructure: _tree, KdStructure: _kd,
            GridStructure: _grid}.get(getattr(s, "instance_class", None))


@kernel
def nearest(s, table, o, d, tmax, ws):  # pragma: no cover - compiled
    """The nearest hit 0 < t <= tmax of the ray (o, d) (3-tuples, unit d) over the shapes
    of ``table`` through structure ``s``: (t, table row), (inf, −1) at a miss; at equal
    t the lower primitive id. ``ws`` from ``workspace(s)``."""
    t, k, _ = walk(s, table, o, d, tmax, np.int64(NEAREST), ws)
    return t, k


@kernel
def occluded(s, table, o, d, tmax, from_prim, ws):  # pragma: no cover - compiled
    """Whether some shape lies at 0 < t < tmax on the ray (o, d) (the shadow ray towards
    a light at distance tmax): ``Scene.occluded``'s rule, a convex shape whose primitive
    id is ``from_prim`` (the one the ray leaves from, on its lit side; −1 for none)
    skipped. ``ws`` from ``workspace(s)``."""
    return walk(s, table, o, d, tmax, np.int64(greater(from_prim, -1)), ws)[2]


# ------------------------------------------------------ over arrays of rays
@array_kernel
def walk_rays(s, table, o, d, tmax, skip, t_out, k_out, blocked, ws):  # pragma: no cover - compiled
    """``walk`` of rays (o[i] or o[0], d[i], tmax[i], skip[i]) into t_out[i], k_out[i],
    blocked[i]: ``nearest`` where skip[i] is ``NEAREST``, else ``occluded`` (from_prim
    skip[i] >= −1). One loop for both, so that a scene compiles one copy of the walks."""
    per_ray = o.shape[0] == d.shape[0]
    for i in range(d.shape[0]):
        j = i if per_ray else 0
        t, k, hit_ = walk(s, table, (o[j, 0], o[j, 1], o[j, 2]), (d[i, 0], d[i, 1], d[i, 2]), tmax[i], skip[i], ws)
        t_out[i] = t
        k_out[i] = k
        blocked[i] = hit_


def _ray_arrays(o, d):
    d = np.ascontiguousarray(d, dtype=np.float64).reshape(-1, 3)
    o = np.ascontiguousarray(o, dtype=np.float64).reshape(-1, 3)
    if len(o) not in (1, len(d)):
        raise ValueError(f"ray origins must be (3,) or ({len(d)}, 3), got {len(o)} rows")
    return o, d


def _per_ray(value, n, dtype):
    """``value`` (a scalar or (n,)) as a fresh writable (n,) array: the loops are compiled
    for writable arrays only (a read-only one, as ``broadcast_to`` gives, would compile
    them a second time)."""
    return np.array(np.broadcast_to(np.asarray(value, dtype=dtype), (n,)), dtype=dtype, order="C")


def trace_nearest(s: Structure, table, o, d, tmax=np.inf) -> tuple[np.ndarray, np.ndarray]:
    """``nearest`` over arrays: o (3,) or (N, 3), d (N, 3) unit float64, tmax scalar or
    (N,); returns (t (N,) float64, table row (N,) int64)."""
    o, d = _ray_arrays(o, d)
    n = len(d)
    tmax = _per_ray(tmax, n, np.float64)
    t = np.empty(n)
    k = np.empty(n, np.int64)
    walk_rays(s, table, o, d, tmax, np.full(n, NEAREST, np.int64), t, k, np.empty(n, np.bool_), workspace(s))
    return t, k


def trace_occluded(s: Structure, table, o, d, tmax, from_prim=None) -> np.ndarray:
    """``occluded`` over arrays: o (3,) or (N, 3), d (N, 3) unit, tmax scalar or (N,),
    from_prim None, a scalar or (N,); returns (N,) bool."""
    o, d = _ray_arrays(o, d)
    n = len(d)
    tmax = _per_ray(tmax, n, np.float64)
    skip = np.maximum(_per_ray(-1 if from_prim is None else from_prim, n, np.int64), -1)
    out = np.empty(n, np.bool_)
    walk_rays(s, table, o, d, tmax, skip, np.empty(n), np.empty(n, np.int64), out, workspace(s))
    return out


# ------------------------------------------------------ over a packet's lanes
#: the ``skip`` of a lane that ``walk_lanes`` passes by
OFF = -3


@kernel
def walk_lanes(s, table, ws, pk, n):  # pragma: no cover - compiled
    """``walk`` of lanes k < n of a tile kernel's packet (``records.Packet``): the ray
    (pk.wo[:, k], pk.wd[:, k]), pk.wtmax[k], pk.wskip[k] (``NEAREST``, a primitive id or
    −1 as in ``test_rows``; ``OFF``: the lane is passed by) into pk.wt[k], pk.wk[k],
    pk.wblocked[k].

    One call per packet, the walk inlined here (see ``walk``): a call per ray would pass
    the record's and the table's two dozen arrays each time."""
    o, d = pk.wo, pk.wd
    for k in range(n):
        sk = pk.wskip[k]
        if sk == OFF:
            continue
        t, kk, b = walk(s, table, (o[0, k], o[1, k], o[2, k]), (d[0, k], d[1, k], d[2, k]), pk.wtmax[k], sk, ws)
        pk.wt[k] = t
        pk.wk[k] = kk
        pk.wblocked[k] = b
