"""Accuracy and numerical stability of the fast path: the checks behind
``raycast bench --stability`` and tests/test_stability.py, tests/test_accuracy.py.

Every check returns rows ``{"test", "rays", "failures", "worst_error"}``: how many
rays it cast, how many failed its criterion (0 is a pass) and the worst error it
measured, in the unit its name says. ``report(full=False)`` runs the reduced counts
of CI, ``report(full=True)`` the full counts. The answers are independent of the
fast path: the reference tracer (``raycaster.tools.reference``), exact arithmetic
(``fractions``), or geometry known by construction (a ray from inside a closed mesh
must hit it).

The COS 426 example scenes are not part of the project: where the caller names their
folder (``cos426``), its scenes are checked against the reference and its teapot
joins the test meshes; without it those rows are left out.

Modules: ``common`` (the row, the limits), ``scenes`` (test meshes and primitives),
``accuracy``, ``watertight``, ``invariance`` (offset and scale), ``spheres`` (far and
tangent), ``grazing``, ``selfhit`` (self-intersection), ``degenerate``.
"""
from __future__ import annotations

from ..table import Table
from .accuracy import (
    accuracy,
    accuracy_rows,
    accuracy_scenes,
    analytic_edge_rays,
    cos426_accuracy,
    edge_rays,
    shadows,
)
from .common import EPS64, LATERAL_LIMIT, row
from .degenerate import degenerate, degenerate_mesh
from .grazing import grazing, grazing_targets, speckles
from .invariance import invariance
from .scenes import (
    analytic_primitives,
    icosphere,
    interior_points,
    jittered_uv_sphere,
    mixed_primitives,
    orbit_camera,
    subdivided_cube,
    teapot,
    torus,
    translated,
    unit_vectors,
    winding_number,
)
from .selfhit import self_intersection, self_intersection_inside
from .spheres import exact_sphere, far_spheres
from .watertight import shared_edges, watertight_meshes, watertightness

__all__ = [
    "EPS64", "LATERAL_LIMIT", "accuracy", "accuracy_rows", "accuracy_scenes", "analytic_edge_rays",
    "analytic_primitives", "cos426_accuracy", "degenerate", "degenerate_mesh", "edge_rays", "exact_sphere",
    "far_spheres", "grazing", "grazing_targets", "icosphere", "interior_points", "invariance", "jittered_uv_sphere",
    "mixed_primitives", "orbit_camera", "report", "row", "self_intersection", "self_intersection_inside",
    "shadows", "shared_edges", "speckles", "subdivided_cube", "table", "teapot", "torus", "translated",
    "unit_vectors", "watertight_meshes", "watertightness", "winding_number",
]

def report(full: bool = False, cos426: str | None = None) -> list[dict]:
    """Every check's rows: reduced counts (CI) or, with ``full``, the full counts;
    ``cos426`` is the folder of the COS 426 example scenes (None: their rows are left
    out and the teapot is not among the test meshes)."""
    rows = accuracy(full, cos426)[0]
    rows += cos426_accuracy(full, cos426)
    rows += shadows(full)
    rows += watertightness(full, cos426)
    for check in (shared_edges, invariance, far_spheres, grazing, self_intersection, self_intersection_inside,
                  degenerate):
        rows += check(full)
    return rows


def table(rows: list[dict]) -> Table:
    """The report as one table: test, rays, failures, worst error, and a count of the
    checks with failures."""
    tab = Table.from_rows("stability", "stability (raycaster.tools.stability.report)", rows,
                          ["test", "rays", "failures", "worst_error"])
    tab.columns[-1] = "worst error"
    bad = sum(1 for r in rows if r["failures"])
    tab.notes.append(f"{len(rows)} checks, {bad} with failures")
    return tab


def print_table(rows: list[dict], file=None) -> None:
    """Print ``table(rows)``."""
    table(rows).print(file)
