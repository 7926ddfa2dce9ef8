"""Accuracy of the fast path against the independent reference (raycaster.tools.reference)
on meshes of 1k–10k triangles, every analytic primitive and mixed scenes, at the
CI counts of ``raycaster.tools.stability.accuracy`` (the full counts run in
``raycast bench --stability``)."""
import numpy as np
import pytest
from conftest import COS426

from raycaster.render import render
from raycaster.tools import reference as ref
from raycaster.tools import stability as st


@pytest.fixture(scope="module")
def measured():
    rows, per = st.accuracy(False, COS426)
    return rows, per


def find(rows, prefix, containing=""):
    (r,) = [r for r in rows if r["test"].startswith(prefix) and containing in r["test"]]
    return r


def test_enough_rays_and_small_meshes_in_ci(measured):
    rows, per = measured
    assert sum(a.rays for _, a in per) >= 20_000
    for name, sc, _ in st.accuracy_scenes(False):
        assert sc.triangle_count <= 10_000, name
    names = {n for n, _ in per}
    for prim in st.analytic_primitives():
        assert prim in names


def test_hit_miss_agreement(measured):
    rows, per = measured
    n = sum(a.rays for _, a in per)
    disagree = sum(a.hit_miss_disagreements for _, a in per)
    assert disagree <= 1e-4 * n
    assert find(rows, "accuracy: hit/miss")["failures"] == 0


def test_every_disagreement_is_within_a_float32_rounding_of_an_edge(measured):
    rows, per = measured
    for name, a in per:
        assert np.all(a.lateral <= st.LATERAL_LIMIT), name
    r = find(rows, "accuracy: rays aimed at mesh edges")
    assert r["rays"] >= 10_000 and r["failures"] == 0
    r = find(rows, "accuracy: rays at analytic edges and silhouettes", "distance to an edge")
    assert r["rays"] >= 10_000 and r["failures"] == 0
    r = find(rows, "accuracy: rays at analytic edges and silhouettes", "t difference")
    assert r["failures"] == 0 and r["worst_error"] <= 1e-6


def test_mesh_t_error(measured):
    rows, per = measured
    rel = np.concatenate([a.rel_t[a.mesh & ~np.isnan(a.rel_t)] for _, a in per])
    assert len(rel) > 3000
    assert np.median(rel) <= 1e-6
    assert rel.max() <= 1e-4


def test_analytic_t_error_away_from_tangency(measured):
    rows, per = measured
    for name, a in per:
        ok = ~a.mesh & ~a.tangent & ~np.isnan(a.rel_t)
        if ok.any():
            assert a.rel_t[ok].max() <= 1e-12, name


def test_normal_angles(measured):
    rows, per = measured
    mesh_angles = np.concatenate([a.angle[a.mesh & ~np.isnan(a.angle)] for _, a in per])
    assert np.median(mesh_angles) <= 1e-5
    assert find(rows, "accuracy: mesh normals")["failures"] == 0
    assert find(rows, "accuracy: analytic normals")["failures"] == 0


def test_a_broken_fast_path_is_caught():
    """The comparison itself: a fast image with one pixel's id wiped and one t
    perturbed by 1e-9 shows exactly those two errors."""
    (sc, cam), = [(sc, cam) for name, sc, cam in st.accuracy_scenes(False) if name == "sphere"]
    W, H = 24, 18
    fast = render(sc, cam, W, H, "normals")
    hit = np.argwhere(fast.ids.reshape(-1) >= 0)[:, 0]
    assert len(hit) > 20
    ids = fast.ids.copy().reshape(-1)
    t = fast.t.copy().reshape(-1)
    ids[hit[len(hit) // 2]] = -1
    t[hit[3]] *= 1 + 1e-9

    class Broken:
        pass

    b = Broken()
    b.ids, b.t, b.normals = ids.reshape(H, W), t.reshape(H, W), fast.normals
    a = ref.compare(sc, cam, W, H, b)
    np.testing.assert_array_equal(a.disagree, [hit[len(hit) // 2]])
    assert a.lateral[0] > st.LATERAL_LIMIT          # the middle of a sphere is no edge
    assert np.nanmax(a.rel_t) == pytest.approx(1e-9, rel=1e-3)


def test_shadows_through_every_structure_agree_with_the_reference():
    rows = st.shadows(False)
    from raycaster.accel import CHOICES

    assert len(rows) == len(CHOICES)
    assert [r for r in rows if r["failures"]] == []


def test_reference_shadows_are_the_closed_form():
    """Under a light straight above, a unit sphere resting on a plane shadows a disc
    of radius 1 on it: the reference's lit flags on the plane say so."""
    from raycaster import shapes as S
    from raycaster.scene import Scene

    sc = Scene([S.Sphere((0, 1, 0), 1.0), S.Plane((0, 0, 0), (0, 1, 0))])
    rng = np.random.default_rng(4)
    pts = np.c_[rng.uniform(-2, 2, 500), np.zeros(500), rng.uniform(-2, 2, 500)]
    eye = np.array([0.3, 5.0, 4.0])
    d = pts - eye
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    ids, lit = ref.lit(sc, eye - sc.centre, d, np.array([0.0, 1.0, 0.0]))
    on_plane = ids == 1
    r = np.hypot(pts[:, 0], pts[:, 2])
    sure = np.abs(r - 1.0) > 1e-6
    assert on_plane.sum() > 300
    np.testing.assert_array_equal(lit[on_plane & sure], r[on_plane & sure] > 1.0)


def test_cos426_scenes_agree_with_the_reference(cos426_dir):
    rows = st.cos426_accuracy(False, cos426_dir)
    assert len(rows) == 3
    assert [r for r in rows if r["failures"]] == []
    assert rows[0]["rays"] >= 15 * 48 * 36
