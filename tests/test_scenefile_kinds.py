"""One table of primitive kinds drives the reader (raycaster.scenefile.KINDS): a command
of any kind read alone and a run of many of them read as one block make the same
arrays, bit for bit, at the top level, in one group and in a group each."""
from __future__ import annotations

import numpy as np
import pytest

from raycaster.scenefile import KINDS, load_scene

RNG = np.random.default_rng(11)
N = 40
MATERIALS = 3


def _numbers(kind: str, k: int) -> list[float]:
    """Numbers of a valid ``kind`` command (after its material index)."""
    c = RNG.normal(size=3) * 10
    size = RNG.uniform(0.1, 3, 3)
    if kind == "sphere":
        return [*c, size[0]]
    if kind == "box":
        return [*c, *(c + RNG.choice([-1, 1], 3) * size)]
    if kind in ("cylinder", "cone"):
        return [*c, size[0], size[1]]
    if kind == "ellipsoid":
        return [*c, *size]
    if kind == "tri":
        v = RNG.normal(size=9) * 5
        if k == 1:
            v[6:] = v[3:6]  # a degenerate one
        if k == 2:
            v[0] = -0.0
        return list(v)
    assert kind == "line"
    return list(RNG.normal(size=6) * 5)


def _matrix() -> str:
    M = np.eye(4)
    M[:3, :3] = RNG.normal(size=(3, 3)) * 0.3 + np.eye(3)
    M[:3, 3] = RNG.normal(size=3) * 4
    return " ".join(repr(float(x)) for x in M.reshape(-1))


def _text(kind: str, where: str) -> tuple[str, str]:
    """(the commands as one block, the same commands each on its own) as scene files."""
    mats = [f"material 0 0 0  {k / MATERIALS} 0.5 0.25  0 0 0  0 0 0  0 0 0  {k + 1} 1 0" for k in range(MATERIALS)]
    cmds = [f"{kind} {int(RNG.integers(-1, MATERIALS))}  " + " ".join(repr(float(x)) for x in _numbers(kind, k))
            for k in range(N)]
    group = f"begin {int(RNG.integers(-1, MATERIALS))}  {_matrix()}"
    # a plane between commands breaks a block: each command is read on its own
    alone = [line for c in cmds for line in (c, "plane -1  0 -50 0  0 1 0")]
    if where == "top level":
        run, one = cmds, alone
    elif where == "in one group":
        run, one = [group, *cmds, "end"], [group, *alone, "end"]
    else:  # a group each: as a run the groups follow each other, alone a plane between
        groups = [(f"begin {int(RNG.integers(-1, MATERIALS))}  {_matrix()}", c) for c in cmds]
        run = [line for g, c in groups for line in (g, c, "end")]
        one = [line for g, c in groups for line in (g, c, "end", "plane -1  0 -50 0  0 1 0")]
    return "\n".join(mats + run) + "\n", "\n".join(mats + one) + "\n"


def _same(a, b):
    assert np.shape(a) == np.shape(b)
    np.testing.assert_array_equal(a, b)
    assert np.array_equal(np.signbit(a), np.signbit(b))


@pytest.mark.parametrize("where", ["top level", "in one group", "a group each"])
@pytest.mark.parametrize("kind", sorted(KINDS))
def test_a_command_alone_and_a_run_of_them_make_the_same_arrays(tmp_path, kind, where):
    run_text, one_text = _text(kind, where)
    (tmp_path / "run.scn").write_text(run_text)
    (tmp_path / "one.scn").write_text(one_text)
    run, one = load_scene(tmp_path / "run.scn"), load_scene(tmp_path / "one.scn")
    keep = [k for k, name in enumerate(one.prim_kind) if name != "plane"]
    assert run.prim_kind == [one.prim_kind[k] for k in keep]
    _same(run.prim_material, one.prim_material[keep])
    assert len(run.lines) == len(one.lines) == (N if kind == "line" else 0)
    for x, y in zip(run.lines, one.lines, strict=True):
        _same(x, y)
    _same(run.mat_kd, one.mat_kd)
    if kind == "line":
        return
    # the shapes' table rows in the world (moved back by each scene's centre, which the
    # planes change), against the same rows of the other scene
    rows = np.searchsorted(one.shape_ids, keep)
    ta, tb = run.table, one.table
    _same(ta.kind, tb.kind[rows])
    _same(ta.xform >= 0, tb.xform[rows] >= 0)
    for k in range(N):
        a = run.shapes[k].shifted(run.centre)
        b = one.shapes[int(rows[k])].shifted(one.centre)
        assert type(a) is type(b) and a.material == b.material
        from raycaster.shapearrays import shape_table

        _same(shape_table([a]).params, shape_table([b]).params)
        _same(shape_table([a]).transforms, shape_table([b]).transforms)
        _same(np.array(a.bounds()), np.array(b.bounds()))
    if where != "top level" and not KINDS[kind].points:
        assert ta.xform.max() >= 0  # in a group: transformed, not moved into world coordinates
    if where == "a group each" and not KINDS[kind].points:
        assert len(run._runs) == 1  # a group each: one run, a matrix a row
