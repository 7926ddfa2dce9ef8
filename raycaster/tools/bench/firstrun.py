"""A first run: whole ``raycast render`` processes from an empty kernel cache (a new
``NUMBA_CACHE_DIR`` each), then once more with that cache warm, for the torus knot
mesh and the showcase, and with ``--against DIR`` the same commands in another
checkout (say an older commit: ``git worktree add ../old COMMIT``) in the same rounds,
this tree and that one in turn, the ratio taken per round.

With ``--against`` the showcase is that checkout's own (an older one may not read
today's), so both render the same scene. A process's bytecode is its tree's: a fresh
clone has none, a tree that has run has it (a few tenths of a second).
"""
from __future__ import annotations

import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

from ...userio import asset_path, default_scene_path
from ..table import Table
from .config import Config, Skipped

#: rounds of a run, and the image
REPEATS, QUICK_REPEATS = 3, 1
SIZE, QUICK_SIZE = (640, 480), (320, 240)
#: the notice's target against another checkout: a cold first run at most this fraction of its
TARGET = 0.6


def _tree() -> str:
    """The folder holding this ``raycaster`` package."""
    return os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


def _seconds(tree: str, scene: str, size, cache: str, out: str) -> float:
    """Wall seconds of one ``python -m raycaster render`` of ``scene`` with ``tree``'s
    package and the kernel cache ``cache``; a Skipped naming the tree where it fails."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=tree)
    argv = [sys.executable, "-m", "raycaster", "render", scene, "-o", out,
            "--width", str(size[0]), "--height", str(size[1])]
    start = time.perf_counter()
    done = subprocess.run(argv, cwd=tree, env=env, capture_output=True, text=True, timeout=900)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no message"])[-1]
        raise Skipped(f"raycast render {os.path.basename(scene)} failed in {tree}: {last}")
    return seconds


def _cold_and_warm(tree: str, scene: str, size, work: str) -> tuple[float, float]:
    cache = tempfile.mkdtemp(prefix="cache-", dir=work)
    try:
        out = os.path.join(work, "first-run.png")
        return _seconds(tree, scene, size, cache, out), _seconds(tree, scene, size, cache, out)
    finally:
        shutil.rmtree(cache, ignore_errors=True)


def section_firstrun(cfg: Config, ctx: dict):
    """The cold and warm whole-process times of a first ``raycast render`` here (and,
    with ``ctx["against"]``, in that checkout, round by round)."""
    here, there = _tree(), ctx.get("against")
    repeats = QUICK_REPEATS if cfg.quick else REPEATS
    size = QUICK_SIZE if cfg.quick else SIZE
    scenes = [("torusknot.ply", asset_path("torusknot.ply"))]
    if not cfg.quick:
        showcase = default_scene_path() if there is None else os.path.join(there, "assets", "showcase.scn")
        scenes.append(("showcase.scn" + (" (--against's)" if there is not None else ""), showcase))
    trees = [("this", here)] + ([("against", there)] if there is not None else [])
    tab = Table("first_run", f"A first run: whole raycast render processes, {size[0]}x{size[1]}, "
                f"a new kernel cache each (cold), then that cache again (warm); {repeats} round(s), medians",
                ["scene", "tree", "cold s", "warm s", "cold / against's (per round)", "median ratio"])
    with tempfile.TemporaryDirectory(prefix="raycast-first-run-") as work:
        for name, scene in scenes:
            times = {label: [] for label, _ in trees}
            for _ in range(repeats):
                for label, tree in trees:
                    times[label].append(_cold_and_warm(tree, scene, size, work))
            for label, tree in trees:
                cold = [c for c, _ in times[label]]
                warm = [w for _, w in times[label]]
                ratios = median = ""
                if label == "this" and there is not None:
                    per_round = [c / a for (c, _), (a, _) in zip(times["this"], times["against"], strict=True)]
                    ratios = " ".join(f"{r:.2f}" for r in per_round)
                    median = statistics.median(per_round)
                    tab.notes.append(f"target: {name} cold first run <= {TARGET} x --against's: median "
                                     f"{median:.2f} {'met' if median <= TARGET else 'MISSED'}")
                tab.add(name, f"{label} ({tree})", " ".join(f"{c:.2f}" for c in cold),
                        f"{statistics.median(warm):.2f}", ratios, median)
    if there is None:
        tab.notes.append("no --against checkout: no ratio (e.g. git worktree add ../old COMMIT; "
                         "raycast bench --section first --against ../old)")
    return [tab]
