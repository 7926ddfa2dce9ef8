"""POV-Ray as a peer, where ``povray`` is installed: the spheres scene (N spheres of
random radius resting on a ground plane, scattered in a square whose side grows with
√N, one point light above casting shadows, Phong, a camera looking down on them)
written from one description both as our ``.scn`` and as POV-Ray's ``.pov``, with the
spheres sharing a palette of materials and with a material of its own for every
sphere; for each N POV-Ray's own parse, bounding and trace times (its ``+GS``
statistics) beside our load (reading + building the structure, in a new process) and
render times, both whole processes from scene file to PNG and their peak resident
memory, and the speed targets against it."""
from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

import numpy as np

from ..table import Table, fmt
from .config import Config, Skipped, verdict
from .scenes import image_error

#: sphere counts and image of a run (quick: the first two counts, a smaller image)
COUNTS = (1, 100, 10_000, 100_000)
QUICK_COUNTS = (1, 100)
SIZE = (1280, 720)
QUICK_SIZE = (320, 180)
#: rounds of a run (medians; ratios per round)
REPEATS = 3
QUICK_REPEATS = 1

#: the targets against POV-Ray on this scene (with N >= TARGET_FROM spheres): our render
#: at most this fraction of POV-Ray's trace time,
TARGET_RENDER = 0.5
TARGET_FROM = 100
#: our whole process (scene file to PNG) at most this fraction of POV-Ray's,
TARGET_PROCESS = 1.0
#: with N >= TARGET_LOAD_FROM our loading (reading + building the structure) at most this
#: fraction of POV-Ray's parse + bounding time,
TARGET_LOAD = 1.0
TARGET_LOAD_FROM = 10_000
#: and our whole process with TARGET_MEMORY_N spheres peaks at most at this resident size
TARGET_MEMORY_MB = 400.0
TARGET_MEMORY_N = 100_000

#: POV-Ray's command line: no anti-aliasing, quality 4 (shadows, no area lights, no
#: reflection), two threads, no display window, statistics on, no progress lines
POVRAY_FLAGS = ("-A", "+Q4", "+WT2", "-D", "+GS", "-V")

#: the palette of the spheres (linear RGB), one material each, and the ground's grey
PALETTE = ((0.8, 0.2, 0.2), (0.2, 0.6, 0.2), (0.2, 0.3, 0.8), (0.8, 0.7, 0.2),
           (0.6, 0.2, 0.7), (0.2, 0.7, 0.7), (0.9, 0.5, 0.2), (0.7, 0.7, 0.7))
GROUND = (0.6, 0.6, 0.6)
#: the finish of every surface: ambient and diffuse fractions of its colour, the
#: spheres' Phong highlight (white, ks and exponent), under a white ambient light
AMBIENT = 0.1
DIFFUSE = 0.7
PHONG = 0.5
PHONG_SIZE = 40
#: the camera's horizontal half-angle (radians) and its elevation above the ground
HALF_ANGLE = math.radians(30.0)
ELEVATION = math.radians(55.0)


@dataclass
class SpheresScene:
    """One description of the spheres scene, written by ``scn`` and ``pov``: centres
    (n, 3) and radii (n,) of the spheres (each resting on the ground y = 0, centre
    y = radius), each sphere's palette index, the camera (eye, towards, up, horizontal
    half-angle in radians) and the point light's position (white, no attenuation);
    ``own`` (n, 3) the linear RGB of each sphere's material of its own (its palette
    colour, darkened by a factor of its own in [0.75, 1]), or None where the spheres
    share the palette's materials."""

    centres: np.ndarray
    radii: np.ndarray
    colours: np.ndarray
    eye: np.ndarray
    towards: np.ndarray
    up: np.ndarray
    half_angle: float
    light: np.ndarray
    own: np.ndarray | None = None

    @property
    def count(self) -> int:
        return len(self.radii)


def spheres_scene(count: int, seed: int = 0, own: bool = False) -> SpheresScene:
    """``count`` spheres of radius uniform in [0.3, 1) resting on the ground plane y = 0,
    centres uniform in the square |x|, |z| <= side/2 with side = 4·√count (constant
    density: about one sphere in 16 square units); the camera looks down on the square's
    centre from ELEVATION above the ground, far enough back for the whole square to show
    in a 16:9 image (every primary ray meets the ground); the light stands above the square, off its centre;
    with ``own`` a material for every sphere."""
    rng = np.random.default_rng(seed)
    side = 4.0 * math.sqrt(count)
    radii = rng.uniform(0.3, 1.0, count)
    xz = rng.uniform(-side / 2, side / 2, (count, 2))
    centres = np.column_stack([xz[:, 0], radii, xz[:, 1]])
    colours = rng.integers(0, len(PALETTE), count)
    dist = 0.95 * side / math.tan(HALF_ANGLE) + 4.0
    eye = np.array([0.0, dist * math.sin(ELEVATION), dist * math.cos(ELEVATION)])
    light = np.array([0.3 * side, 0.8 * side + 6.0, 0.2 * side])
    rgb = np.array(PALETTE)[colours] * rng.uniform(0.75, 1.0, (count, 1)) if own else None
    return SpheresScene(centres, radii, colours, eye, -eye / np.linalg.norm(eye), np.array([0.0, 1.0, 0.0]),
                        HALF_ANGLE, light, rgb)


def _n(x: float) -> str:
    return f"{x:.6f}".rstrip("0").rstrip(".") if x != 0 else "0"


def _scn_material(c, ks: float) -> str:
    v = " ".join
    return (f"material {v(_n(AMBIENT * x) for x in c)}  {v(_n(DIFFUSE * x) for x in c)}  {_n(ks)} {_n(ks)} {_n(ks)}  "
            f"0 0 0  0 0 0  {PHONG_SIZE} 1 0")


def scn_text(s: SpheresScene) -> str:
    """The scene in our ``.scn`` format: a material per palette colour and one for the
    ground (ka = AMBIENT·colour under ambient 1, kd = DIFFUSE·colour, ks = PHONG,
    n = PHONG_SIZE), the point light without attenuation, the plane, then the spheres;
    with materials of their own, the ground's first and each sphere's before it."""
    v = " ".join
    lines = ["# the spheres scene of raycast bench (its POV-Ray twin is the .pov beside it)",
             f"camera {v(map(_n, s.eye))}  {v(map(_n, s.towards))}  {v(map(_n, s.up))}  {_n(s.half_angle)}  0.01 "
             f"{_n(10 * np.linalg.norm(s.eye))}",
             "background 0 0 0", "ambient 1 1 1"]
    spheres = zip(s.centres.tolist(), s.radii.tolist(), s.colours.tolist(), strict=True)
    if s.own is None:
        lines += [_scn_material(c, ks) for c, ks in [(c, PHONG) for c in PALETTE] + [(GROUND, 0.0)]]
        lines.append(f"point_light 1 1 1  {v(map(_n, s.light))}  1 0 0")
        lines.append(f"plane {len(PALETTE)}  0 0 0  0 1 0")
        lines += [f"sphere {k} {_n(c[0])} {_n(c[1])} {_n(c[2])} {_n(r)}" for c, r, k in spheres]
    else:
        lines += [_scn_material(GROUND, 0.0), f"point_light 1 1 1  {v(map(_n, s.light))}  1 0 0",
                  "plane 0  0 0 0  0 1 0"]
        for j, ((c, r, _), rgb) in enumerate(zip(spheres, s.own.tolist(), strict=True)):
            lines += [_scn_material(rgb, PHONG), f"sphere {j + 1} {_n(c[0])} {_n(c[1])} {_n(c[2])} {_n(r)}"]
    return "\n".join(lines) + "\n"


def pov_text(s: SpheresScene, width: int, height: int) -> str:
    """The same scene in POV-Ray's language. POV-Ray's axes are left-handed, ours
    right-handed: every point and direction is written with z negated, which shows the
    same picture (the right of the image is then towards × up in ours as in theirs).
    The camera's ``angle`` is the full horizontal angle in degrees, ``right``/``up``
    the image's aspect; finishes as in ``scn_text`` (ambient 1 light, no attenuation),
    linear working colours (assumed_gamma 1) and POV-Ray's default sRGB PNG output."""
    def p(a) -> str:
        return f"<{_n(a[0])}, {_n(a[1])}, {_n(-a[2])}>"

    look = s.eye + s.towards
    lines = ["// the spheres scene of raycast bench (its .scn twin is beside it)",
             "#version 3.7;",
             "global_settings { assumed_gamma 1.0 ambient_light rgb 1 }",
             "background { rgb 0 }",
             f"camera {{ perspective location {p(s.eye)} sky {p(s.up)} right x*{width}/{height} up y "
             f"angle {_n(2 * math.degrees(s.half_angle))} look_at {p(look)} }}",
             f"light_source {{ {p(s.light)} color rgb 1 }}"]
    finish = (f"finish {{ ambient {_n(AMBIENT)} diffuse {_n(DIFFUSE)} phong {_n(PHONG)} "
              f"phong_size {PHONG_SIZE} }}")
    if s.own is None:
        for k, c in enumerate(PALETTE):
            lines.append(f"#declare T{k} = texture {{ pigment {{ rgb <{', '.join(map(_n, c))}> }} {finish} }}")
    lines.append(f"plane {{ y, 0 texture {{ pigment {{ rgb <{', '.join(map(_n, GROUND))}> }} "
                 f"finish {{ ambient {_n(AMBIENT)} diffuse {_n(DIFFUSE)} }} }} }}")
    spheres = zip(s.centres.tolist(), s.radii.tolist(), s.colours.tolist(), strict=True)
    if s.own is None:
        lines += [f"sphere {{ <{_n(c[0])}, {_n(c[1])}, {_n(-c[2])}>, {_n(r)} texture {{ T{k} }} }}"
                  for c, r, k in spheres]
    else:  # a texture of its own in every sphere
        lines += [f"sphere {{ <{_n(c[0])}, {_n(c[1])}, {_n(-c[2])}>, {_n(r)} texture {{ pigment {{ rgb "
                  f"<{', '.join(map(_n, rgb))}> }} {finish} }} }}"
                  for (c, r, _), rgb in zip(spheres, s.own.tolist(), strict=True)]
    return "\n".join(lines) + "\n"


def write_scenes(count: int, folder: str, width: int, height: int, own: bool = False) -> tuple[str, str]:
    """The spheres scene of ``count`` written into ``folder`` as ``spheres_<count>.scn``
    and ``spheres_<count>.pov`` (``spheres_<count>_own.*`` with a material for every
    sphere); their paths."""
    s = spheres_scene(count, own=own)
    base = os.path.join(folder, f"spheres_{count}" + ("_own" if own else ""))
    with open(base + ".scn", "w") as fh:
        fh.write(scn_text(s))
    with open(base + ".pov", "w") as fh:
        fh.write(pov_text(s, width, height))
    return base + ".scn", base + ".pov"


_STAT = {"parse": "Parse Time", "bounding": "Bounding Time", "trace": "Trace Time"}


def povray_stats(text: str) -> dict[str, float]:
    """POV-Ray's parse, bounding and trace times in seconds from its statistics
    (``+GS``): lines such as ``Parse Time: 0 hours 0 minutes 0 seconds (0.421 seconds)``;
    a ValueError naming what is missing."""
    out = {}
    for key, label in _STAT.items():
        m = re.search(label + r":[^(\n]*\(\s*([0-9.]+)\s*seconds\)", text)
        if m is None:
            raise ValueError(f"no '{label}' in POV-Ray's statistics")
        out[key] = float(m.group(1))
    return out


#: the process launcher: Linux counts the resident size of the process that forked a
#: child into the child's peak (``ru_maxrss``), so a small Python forks each command and
#: reports its wall time, exit status and peak resident kilobytes
_LAUNCHER = """\
import os, sys, time
log = os.open(sys.argv[1], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
t0 = time.perf_counter()
pid = os.fork()
if pid == 0:
    os.dup2(log, 1)
    os.dup2(log, 2)
    try:
        os.execvp(sys.argv[2], sys.argv[2:])
    finally:
        os._exit(127)
_, status, usage = os.wait4(pid, 0)
print(time.perf_counter() - t0, os.waitstatus_to_exitcode(status), usage.ru_maxrss)
"""


def _process(cmd: list[str], cwd: str) -> tuple[float, float, str]:
    """Run ``cmd`` in ``cwd``: (wall seconds, its peak resident MB, stdout + stderr);
    a RuntimeError with the last line of its output where it fails."""
    with tempfile.NamedTemporaryFile("r", suffix=".log") as log:
        proc = subprocess.run([sys.executable, "-S", "-c", _LAUNCHER, log.name, *cmd], cwd=cwd,
                              capture_output=True, text=True, stdin=subprocess.DEVNULL)
        text = log.read()
    try:
        wall, code, kb = proc.stdout.split()
        wall, code, kb = float(wall), int(code), int(kb)
    except ValueError:
        raise RuntimeError(f"could not run {cmd[0]}: {proc.stderr.strip()[-300:]}") from None
    if code != 0:
        tail = (text.strip().splitlines() or ["(no output)"])[-1]
        raise RuntimeError(f"{os.path.basename(cmd[0])} exited with {code}: {tail}")
    return wall, kb / 1024.0, text  # ru_maxrss: kilobytes on Linux


def _raycast() -> list[str]:
    """Our command line: the ``raycast`` script beside this Python, else ``python -m raycaster``."""
    script = os.path.join(os.path.dirname(sys.executable), "raycast")
    return [script] if os.access(script, os.X_OK) else [sys.executable, "-m", "raycaster"]


#: our load in a new process: the scene read and its structure built, timed from the
#: call of load_scene (the modules imported before, the compiled code of ours loaded
#: within); numba's own start in a process (its compiler's registries and its typing of
#: arrays, which the first compiled function of any process pays, as POV-Ray's start is
#: outside its parse time) is paid first, by a function of its own, and reported beside
_LOAD = """\
import sys, time
import numpy as np
import raycaster.accel, raycaster.render, raycaster.scenefile
from numba import njit
t0 = time.perf_counter()
njit(lambda a: a[0] + 1)(np.zeros(1))
t1 = time.perf_counter()
scene = raycaster.scenefile.load_scene(sys.argv[1])
scene.compiled_walk("auto")
print(time.perf_counter() - t1, t1 - t0)
"""


def _load_process(scn: str, folder: str) -> tuple[float, float]:
    """(our load in a new process, numba's start there) in seconds."""
    proc = subprocess.run([sys.executable, "-c", _LOAD, os.path.basename(scn)], cwd=folder, capture_output=True,
                          text=True, stdin=subprocess.DEVNULL)
    try:
        load, start = map(float, proc.stdout.split())
    except ValueError:
        raise RuntimeError(f"could not load {os.path.basename(scn)}: {proc.stderr.strip()[-300:]}") from None
    return load, start


def _round(scn: str, pov: str, folder: str, width: int, height: int) -> dict[str, float]:
    """One round on one scene: POV-Ray's process, ours, our load in a new process, then
    our render in this process."""
    from raycaster.render import render
    from raycaster.scenefile import load_scene

    name = os.path.basename(pov)[:-4]
    wall, rss, text = _process(["povray", f"+I{name}.pov", f"+O{name}_povray.png", f"+W{width}", f"+H{height}",
                                *POVRAY_FLAGS], folder)
    try:
        stats = povray_stats(text)
    except ValueError as exc:
        raise RuntimeError(str(exc)) from None
    r = {f"pov {k}": v for k, v in stats.items()}
    r["pov process"], r["pov MB"] = wall, rss
    wall, rss, _ = _process(_raycast() + ["render", os.path.basename(scn), "-o", f"{name}_raycast.png",
                                          "--width", str(width), "--height", str(height)], folder)
    r["our process"], r["our MB"] = wall, rss
    r["our load"], r["numba start"] = _load_process(scn, folder)
    scene = load_scene(scn)
    scene.compiled_walk("auto")  # the structure and shape table render() would build on first use
    t1 = time.perf_counter()
    render(scene, scene.camera, width, height)
    r["our render"] = time.perf_counter() - t1
    return r


def _ratio(a: float, b: float) -> float | None:
    return a / b if b > 0 else None


def _median(values) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else None


def section_povray(cfg: Config, ctx: dict) -> list[Table]:
    """POV-Ray against us on the spheres scene, per N: its parse, bounding and trace
    times and whole process beside our load, render and whole process, the ratios of
    the targets per round (medians), the peak memory of both processes."""
    if shutil.which("povray") is None:
        raise Skipped("POV-Ray is not installed (no povray on PATH; Debian: apt-get install povray)")
    counts = QUICK_COUNTS if cfg.quick else COUNTS
    W, H = QUICK_SIZE if cfg.quick else SIZE
    repeats = QUICK_REPEATS if cfg.quick else REPEATS
    out = ctx.get("out")
    tmp = None
    if out is not None:
        folder = os.path.join(out, "povray")
        os.makedirs(folder, exist_ok=True)
    else:
        tmp = tempfile.TemporaryDirectory(prefix="raycast-bench-povray-")
        folder = tmp.name
    try:
        return _tables(counts, W, H, repeats, folder, out is not None, cfg.quick)
    except RuntimeError as exc:
        raise Skipped(f"POV-Ray or raycast render failed: {exc}") from None
    finally:
        if tmp is not None:
            tmp.cleanup()


def _tables(counts, W: int, H: int, repeats: int, folder: str, kept: bool, quick: bool) -> list[Table]:
    from PIL import Image

    probe = subprocess.run(["povray", "--version"], capture_output=True, text=True, stdin=subprocess.DEVNULL)
    version = (probe.stdout + probe.stderr).splitlines()
    version = next((ln for ln in version if ln.startswith("POV-Ray ")), "POV-Ray (version unknown)")
    load0 = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    warm = write_scenes(min(100, max(counts)), folder, W, H)
    _round(*warm, folder, W, H)  # untimed: the page cache, our compiled kernels and structure build
    tab = Table("povray", f"POV-Ray and raycast on N spheres on a ground plane, one point light with shadows, "
                f"Phong ({W}x{H}, one ray per pixel), the spheres sharing 8 materials or each with its own; seconds, "
                f"medians of {repeats} round{'s' * (repeats > 1)}, ratios per round",
                ["spheres", "materials", "POV parse", "POV bounding", "POV trace", "POV process", "our load",
                 "our render", "our process", "render/trace", "process/process", "load/(parse+bounding)", "POV MB",
                 "our MB", "image RMSE"])
    ratios = {}
    starts = []
    for own in (False, True):
        for n in counts:
            scn, pov = write_scenes(n, folder, W, H, own)
            runs = [_round(scn, pov, folder, W, H) for _ in range(repeats)]
            starts += [r["numba start"] for r in runs]
            med = {k: _median(r[k] for r in runs) for k in runs[0]}
            q_render = _median(_ratio(r["our render"], r["pov trace"]) for r in runs)
            q_process = _median(_ratio(r["our process"], r["pov process"]) for r in runs)
            q_load = (_median(_ratio(r["our load"], r["pov parse"] + r["pov bounding"]) for r in runs)
                      if n >= TARGET_LOAD_FROM else None)
            base = scn[:-4]
            ours = np.asarray(Image.open(base + "_raycast.png").convert("RGB"))
            theirs = np.asarray(Image.open(base + "_povray.png").convert("RGB"))
            rmse = image_error(ours, theirs)[0] if ours.shape == theirs.shape else None
            what = "own" if own else "shared"
            tab.add(n, what, med["pov parse"], med["pov bounding"], med["pov trace"], med["pov process"],
                    med["our load"], med["our render"], med["our process"], q_render, q_process, q_load, med["pov MB"],
                    med["our MB"], rmse)
            ratios[n, what] = (q_render, q_process, q_load, med["our MB"])
    load1 = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    tab.notes.append(f"{version}, {' '.join(POVRAY_FLAGS)}: parse, bounding and trace as its statistics report them; "
                     "process: the wall time of `povray` and of `raycast render` from scene file to PNG")
    tab.notes.append("our load: load_scene and building the acceleration structure render() uses, in a new process "
                     f"(after numba's own start there, {fmt(_median(starts))} s, which the process figures include); "
                     "our render: render() on the loaded scene; MB: peak resident memory of each process; image RMSE: "
                     "our PNG against POV-Ray's, in 8-bit levels")
    if load0 is not None:
        tab.notes.append(f"load average (1 min) {load0:.2f} before, {load1:.2f} after: on a shared machine the "
                         "ratios per round are what counts")
    if kept:
        tab.notes.append(f"scenes and images: {folder}")
    for (n, what), (q_render, q_process, q_load, _) in ratios.items():
        if n < TARGET_FROM:
            continue
        label = f"{n:,} spheres, {what} materials"
        tab.notes.append(_target(f"our render <= {TARGET_RENDER} x POV-Ray's trace time, {label}", q_render,
                                 TARGET_RENDER))
        tab.notes.append(_target(f"our whole process <= {TARGET_PROCESS} x POV-Ray's, {label}", q_process,
                                 TARGET_PROCESS))
        if n >= TARGET_LOAD_FROM:
            tab.notes.append(_target(f"our load <= {TARGET_LOAD} x POV-Ray's parse + bounding, {label}",
                                     q_load, TARGET_LOAD))
    line = f"target: raycast render of {TARGET_MEMORY_N:,} spheres peaks <= {TARGET_MEMORY_MB:.0f} MB resident"
    if (TARGET_MEMORY_N, "shared") in ratios:
        mb = ratios[TARGET_MEMORY_N, "shared"][3]
        tab.notes.append(f"{line}: {fmt(mb)} MB -> {verdict(mb <= TARGET_MEMORY_MB)}")
    else:
        tab.notes.append(f"{line}: not measured ({'--quick runs' if quick else 'this run has'} "
                         f"N = {', '.join(f'{n:,}' for n in counts)})")
    if W != SIZE[0] or H != SIZE[1]:
        tab.notes.append(f"(the targets are set at {SIZE[0]}x{SIZE[1]}; this run's image is {W}x{H})")
    return [tab]


def _target(what: str, value: float | None, limit: float) -> str:
    if value is None:
        return f"target: {what}: not measured (POV-Ray reported 0 s)"
    return f"target: {what}: {value:.2f} x -> {verdict(value <= limit)}"
