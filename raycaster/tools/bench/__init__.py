"""``raycast bench [--quick] [--out DIR] [--stability [--cos426 DIR]]``: run time
against error, and peers side by side on the same rays.

Every timing is the median of repeats; every comparison is a ratio measured in the
same run on the same rays, with the contenders called in turn in each round (so a
load that comes and goes on a shared machine falls on all of them alike) and the
ratio taken per round before the median. The machine is printed first.

Sections, a module each: 1 ``convergence`` of the progressive renderer (with its
targets), 2 ``analytic`` against tessellated shapes, 3 ``antialiasing``, 4 ``peers``
on the same rays and mesh (the headlight and a point light with shadows on and off,
the speed targets, and the tile kernel's ``stages``), 5 ``scaling`` (the largest mesh
at the target size, its memory), 6 ``work`` skipped, then the
acceleration structures of the analytic shapes (``accel``), POV-Ray on a scene of
spheres written in both formats (``povray``, where it is installed), ``raycast batch``
against a loop over ``render`` (``batch``, where its extra is installed), ``firstrun``
(whole cold and warm ``raycast render`` processes, beside another checkout's with
``--against``) and, with
``--stability``, the table of the accuracy and stability checks
(``raycaster.tools.stability``; the COS 426 example scenes join it where ``--cos426``
names their folder). A section whose module or peer is not installed says "skipped"
and why; nothing is estimated in its place. With ``--out`` each table is also written
as CSV and the curves as PNG plots (matplotlib, the ``bench`` extra).

The helpers: ``config`` (sizes and targets), ``timing``, ``scenes`` (what is
measured), ``machine``, ``child`` (sections run in a memory-capped child process),
``plots``; tables print through ``raycaster.tools.table``.
"""
from __future__ import annotations

import os
import sys
import time

from raycaster.render import render
from raycaster.userio import CliError

from ..table import Table
from .accel import section_accel
from .analytic import section_analytic, unshared
from .antialiasing import section_aa
from .batch import section_batch
from .child import rows_in_child
from .config import Config, Skipped
from .convergence import section_convergence
from .firstrun import section_firstrun
from .machine import machine_lines
from .peers import section_peers
from .plots import write_plots
from .povray import section_povray
from .scaling import section_scaling
from .scenes import bumpy_sphere, image_error, mesh_camera, mesh_scene_of
from .textures import section_textures
from .timing import median_time, ratio, rounds
from .work import section_work

__all__ = [
    "SECTIONS", "Config", "Skipped", "bumpy_sphere", "image_error", "machine_lines", "median_time", "ratio",
    "rounds", "rows_in_child", "run", "unshared",
]

SECTIONS = [
    ("1. convergence of the progressive renderer", section_convergence),
    ("2. analytic against tessellated", section_analytic),
    ("3. anti-aliasing", section_aa),
    ("4. peers on the same rays and mesh", section_peers),
    ("5. scaling", section_scaling),
    ("6. work skipped", section_work),
    ("acceleration structures", section_accel),
    ("POV-Ray on the spheres scene", section_povray),
    ("textures", section_textures),
    ("raycast batch against a loop over render", section_batch),
    ("a first run", section_firstrun),
]


def chosen_sections(words: list[str] | None) -> list[tuple[str, object]]:
    """The sections whose number is one of ``words`` or whose title contains one (case
    aside); every section for None. A CliError names a word that matches none."""
    if not words:
        return list(SECTIONS)
    picked = []
    for word in words:
        w = word.strip().lower()
        hits = [s for s in SECTIONS if s[0].split(".")[0] == w or (not w.isdigit() and w and w in s[0].lower())]
        if not hits:
            names = "; ".join(title for title, _ in SECTIONS)
            raise CliError(f"--section {word}: no such section (the sections: {names})")
        picked += [s for s in hits if s not in picked]
    return [s for s in SECTIONS if s in picked]


def run(quick: bool = False, out: str | None = None, stability: bool = False, cos426: str | None = None,
        sections: list[str] | None = None, against: str | None = None) -> int:
    """Run the suite and print its tables; 0 on success. ``out``: a folder for the CSV
    files and plots (made if missing); ``stability``: also the stability table, over
    the COS 426 example scenes in the folder ``cos426`` where one is given;
    ``sections``: words that pick sections (``chosen_sections``); ``against``: another
    checkout whose first run the first-run section measures beside this one's. A CliError for an
    ``out`` that cannot be made, a ``cos426`` that is not a folder or a word that picks
    no section."""
    todo = chosen_sections(sections)
    if out is not None:
        try:
            os.makedirs(out, exist_ok=True)
        except OSError as exc:
            raise CliError(f"{out}: cannot create the output folder: {exc.strerror or exc}") from None
    if cos426 is not None and not os.path.isdir(cos426):
        raise CliError(f"--cos426 {cos426}: no such folder")
    if against is not None and not os.path.isdir(os.path.join(against, "raycaster")):
        raise CliError(f"--against {against}: no raycaster package in that folder (a checkout of the project)")
    cfg = Config.make(quick)
    print(f"raycast bench{' --quick' if cfg.quick else ''}"
          + "".join(f" --section {w}" for w in sections or ()))
    for line in machine_lines():
        print(line)
    t_start = time.perf_counter()
    v, f = bumpy_sphere(cfg.peer_triangles)
    ctx = {"plots": {}, "out": out, "peer_scene": mesh_scene_of(v, f, f"bumpy sphere {len(f)}"),
           "against": None if against is None else os.path.abspath(against)}
    # Load the compiled kernels and Embree's device before anything is timed or weighed.
    tiny = mesh_scene_of(*bumpy_sphere(64), "warm-up")
    render(tiny, mesh_camera(tiny), 16, 9)
    tables: list[Table] = []
    for title, fn in todo:
        print(f"\n## {title}")
        sys.stdout.flush()
        t0 = time.perf_counter()
        try:
            for tab in fn(cfg, ctx):
                print(tab.title)
                tab.print()
                tables.append(tab)
        except Skipped as exc:
            print(f"skipped: {exc}")
        print(f"({time.perf_counter() - t0:.1f} s)")
    print("\n## stability (--stability)")
    if stability:
        tables += _stability(cfg, cos426)
    else:
        print("skipped: run with --stability")
    if out is not None:
        written = [t.write_csv(out) for t in tables]
        try:
            written += write_plots(ctx["plots"], out)
        except ImportError as exc:
            print(f"plots: skipped: matplotlib is not installed ({exc}); pip install 'raycaster[bench]'")
        print(f"\nwrote {len(written)} files to {out}")
    print(f"\ntotal {time.perf_counter() - t_start:.1f} s")
    return 0


def _stability(cfg: Config, cos426: str | None) -> list[Table]:
    """The stability report, run in a memory-capped child process, printed."""
    sys.stdout.flush()
    try:
        rows = rows_in_child("raycaster.tools.stability", f"report({not cfg.quick}, {cos426!r})")
    except (Skipped, RuntimeError) as exc:
        print(f"skipped: {exc}")
        return []
    from .. import stability

    tab = stability.table(rows)
    if cos426 is None:
        tab.notes.append("COS 426 example scenes: skipped: give their folder with --cos426 DIR")
    tab.print()
    return [tab]
