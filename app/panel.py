"""The viewer's imgui panel: render options, the frustum angle, stats, the file, the
last message. It draws from a ``PanelInfo`` snapshot and returns what the user asked
for as ``PanelActions``; it never touches the renderer or the camera itself.

The render options are a table (``OPTIONS``): each entry names a keyword of
``ProgressiveRenderer`` and says how to show it, so a new option (a choice of
acceleration structure, say) is one more entry here plus its default in the viewer.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

from imgui_bundle import imgui

from raycaster.accel import CHOICES as ACCEL_CHOICES
from raycaster.camera import AXES
from raycaster.shading import MODES

from .orbit import MAX_HALF_ANGLE_DEG, MIN_HALF_ANGLE_DEG

FONT_PIXELS = 15.0  # at content scale 1


@dataclass(frozen=True)
class Toggle:
    """An on/off render option: ``name`` is the ProgressiveRenderer keyword."""

    name: str
    label: str
    tip: str = ""


@dataclass(frozen=True)
class Choice:
    """A render option with named values: ``name`` is the ProgressiveRenderer keyword."""

    name: str
    label: str
    choices: tuple[str, ...]
    tip: str = ""


OPTIONS: list[Toggle | Choice] = [
    Choice("mode", "display mode", tuple(MODES), f"keys 1-{len(MODES)}"),
    Toggle("shadows", "shadows", "shadow rays in shaded mode"),
    Toggle("smooth", "smooth normals", "interpolated vertex normals on meshes (else face normals)"),
    Toggle("appearance", "own appearance", "a mesh's own textures, colours and materials (else its scene material)"),
    Toggle("aa", "anti-aliasing", "extra jittered samples at edges once the exact image is done"),
    Choice("accel", "acceleration", ACCEL_CHOICES,
           "structure over the analytic shapes for shadow rays, picks, sparse passes and big scenes "
           "(same image with each; auto: none for a handful of shapes, else BVH)"),
]

CONTROLS = """\
left drag        orbit around the target
right/middle drag, shift+left drag   pan
wheel            dolly towards the target
double-click     set the target to the surface point
F fit   R reset   [ ] half-angle -/+1 deg
1-5 display mode   F12 screenshot   Esc/Q quit
H hide or show this panel
drop a mesh or .scn file on the window to open it"""

#: the panel's width in font sizes (the text inside wraps or is cut at it)
WIDTH_EM = 17.0


@dataclass(frozen=True)
class RenderStats:
    """What the panel shows of the renderer's progress (seconds; None = not yet).
    ``first_frame_s``, ``finished_s`` and ``rays_per_second`` leave compile time out;
    ``compile_s`` is that time (0 when the kernels came from the cache)."""

    pass_label: str = ""
    fraction: float = 0.0
    rays: int = 0
    rays_per_second: float = 0.0
    first_frame_s: float | None = None
    finished_s: float | None = None
    compile_s: float = 0.0


@dataclass(frozen=True)
class PanelInfo:
    """A snapshot of the viewer's state for one frame of the panel (two equal snapshots
    draw the same panel: the viewer redraws only when the snapshot changes)."""

    options: tuple[tuple[str, object], ...]
    half_angle_deg: float
    file: str
    triangles: int
    shapes: int
    stats: RenderStats
    size: tuple[int, int]
    message: str = ""
    message_is_error: bool = False
    screenshot_waiting: bool = False
    #: whole seconds since the kernels started compiling, None when they are not
    compiling_s: int | None = None
    #: the model's up axis ('+Y', '+Z', ...; 'other' for a vector off the axes), None
    #: for a scene with a camera of its own (the choice is not offered)
    up_axis: str | None = None


@dataclass
class PanelActions:
    """What the user asked for in this frame of the panel, and where the panel is:
    ``rect`` (x, y, w, h) in window coordinates (None when it is hidden)."""

    options: dict[str, object] = field(default_factory=dict)
    half_angle_deg: float | None = None
    fit: bool = False
    reset: bool = False
    screenshot: bool = False
    up_axis: str | None = None  # a key of raycaster.camera.AXES
    rect: tuple[float, float, float, float] | None = None


def compiling_text(seconds: int) -> str:
    """The line shown while the kernels compile (``seconds`` elapsed)."""
    return f"compiling the kernels for this scene, first run only ... {seconds} s"


def stats_lines(s: RenderStats) -> list[str]:
    """The panel's lines of figures under the progress bar."""
    lines = [f"{_rate(s.rays_per_second)}rays/s   {s.rays} rays",
             f"first frame {_seconds(s.first_frame_s)}   finished {_seconds(s.finished_s)}"]
    if s.compile_s > 0:
        lines.append(f"compiling {_seconds(s.compile_s)} (not counted above)")
    return lines


def up_choices(current: str) -> list[str]:
    """The up-axis combo's entries: the six signed axes, and ``current`` where it is
    none of them (an ``--up`` vector off the axes)."""
    return list(AXES) + ([] if current in AXES else [current])


def contains(rect: tuple[float, float, float, float] | None, x: float, y: float, margin: float = 0.0) -> bool:
    """Whether window position (x, y) lies in ``rect`` (x, y, w, h) grown by ``margin``."""
    if rect is None:
        return False
    rx, ry, rw, rh = rect
    return rx - margin <= x < rx + rw + margin and ry - margin <= y < ry + rh + margin


def setup(ui_scale: float) -> None:
    """Fonts and sizes for the screen (call once after ``imgui.create_context``): a
    TrueType font at 15 × ``ui_scale`` window units, every size scaled by ``ui_scale``
    (the content scale over the framebuffer-to-window ratio: 2 on a 2× X11 or Windows
    screen, 1 on a Retina Mac, where imgui already draws at framebuffer pixels)."""
    io = imgui.get_io()
    io.set_ini_filename(None)  # no imgui.ini left in the user's folder
    scale = max(float(ui_scale), 0.5)
    font_file = _font_file()
    if font_file:
        io.fonts.add_font_from_file_ttf(font_file, FONT_PIXELS * scale)
    imgui.get_style().scale_all_sizes(scale)


def _font_file() -> str | None:
    import imgui_bundle

    path = os.path.join(os.path.dirname(imgui_bundle.__file__), "assets", "fonts", "Roboto",
                        "Roboto-Regular.ttf")
    return path if os.path.isfile(path) else None


def _seconds(v: float | None) -> str:
    return "-" if v is None else (f"{v * 1000:.0f} ms" if v < 1 else f"{v:.2f} s")


def _rate(v: float) -> str:
    return f"{v / 1e6:.2f} M" if v >= 1e5 else f"{v / 1e3:.1f} k"


def draw(info: PanelInfo) -> PanelActions:
    """Draw the panel (between ``imgui.new_frame`` and ``imgui.render``): the file and
    the progress always, the options and the controls in sections that start closed."""
    act = PanelActions()
    em = imgui.get_font_size()
    imgui.set_next_window_pos((8, 8), imgui.Cond_.once)
    imgui.set_next_window_size_constraints((WIDTH_EM * em, 0.0), (WIDTH_EM * em, 1e6))  # fixed width
    imgui.set_next_window_bg_alpha(0.75)
    expanded, _ = imgui.begin("raycaster (H hides)", None, imgui.WindowFlags_.always_auto_resize)
    pos, size = imgui.get_window_pos(), imgui.get_window_size()
    act.rect = (pos.x, pos.y, size.x, size.y)
    if not expanded:
        imgui.end()
        return act
    imgui.text(os.path.basename(info.file) or info.file)
    if imgui.is_item_hovered():
        imgui.set_tooltip(f"{info.file}\n{info.shapes} shapes, {info.triangles} triangles, "
                          f"{info.size[0]}×{info.size[1]} px")
    s = info.stats
    if info.compiling_s is not None:
        imgui.push_text_wrap_pos(0.0)
        imgui.text_colored((1.0, 0.85, 0.3, 1.0), compiling_text(info.compiling_s))
        imgui.pop_text_wrap_pos()
    imgui.progress_bar(min(max(s.fraction, 0.0), 1.0), (-1, 0), f"pass {s.pass_label}: {s.fraction * 100:.0f} %")
    for line in stats_lines(s):
        imgui.text(line)
    if info.screenshot_waiting:
        imgui.text_colored((1.0, 0.85, 0.3, 1.0), f"screenshot: waiting for the finished image "
                                                  f"({s.fraction * 100:.0f} %)")
    if info.message:
        colour = (1.0, 0.4, 0.35, 1.0) if info.message_is_error else (0.7, 0.9, 0.7, 1.0)
        imgui.push_text_wrap_pos(0.0)
        imgui.text_colored(colour, info.message)
        imgui.pop_text_wrap_pos()
    if imgui.collapsing_header("options"):
        _options(info, act)
    if imgui.collapsing_header("controls"):
        imgui.text_unformatted(CONTROLS)
    size = imgui.get_window_size()
    act.rect = (pos.x, pos.y, size.x, size.y)
    imgui.end()
    return act


def _options(info: PanelInfo, act: PanelActions) -> None:
    options = dict(info.options)
    imgui.push_item_width(-WIDTH_EM * imgui.get_font_size() * 0.45)
    for opt in OPTIONS:
        value = options.get(opt.name)
        if isinstance(opt, Choice):
            index = opt.choices.index(value) if value in opt.choices else 0
            changed, index = imgui.combo(opt.label, index, list(opt.choices))
            if changed:
                act.options[opt.name] = opt.choices[index]
        else:
            changed, on = imgui.checkbox(opt.label, bool(value))
            if changed:
                act.options[opt.name] = on
        if opt.tip and imgui.is_item_hovered():
            imgui.set_tooltip(opt.tip)
    if info.up_axis is not None:
        choices = up_choices(info.up_axis)
        changed, index = imgui.combo("up axis", choices.index(info.up_axis), choices)
        if changed and choices[index] in AXES:
            act.up_axis = choices[index]
        if imgui.is_item_hovered():
            imgui.set_tooltip("the model's up axis (--up): its default view is built around it and orbiting keeps "
                              "it up; +Z for files made Z-up")
    changed, deg = imgui.slider_float("half-angle", float(info.half_angle_deg), MIN_HALF_ANGLE_DEG,
                                      MAX_HALF_ANGLE_DEG, "%.1f deg")
    imgui.pop_item_width()
    if changed:
        act.half_angle_deg = deg
    if imgui.is_item_hovered():
        imgui.set_tooltip("horizontal frustum half-angle; keys [ and ]")
    act.fit = imgui.button("fit (F)")
    imgui.same_line()
    act.reset = imgui.button("reset (R)")
    imgui.same_line()
    act.screenshot = imgui.button("screenshot")
    if imgui.is_item_hovered():
        imgui.set_tooltip("save the finished image (F12)")


def draw_compiling_overlay(seconds: int, width: float, height: float) -> None:
    """A note over the middle of the image area (``width``×``height`` window units)
    while the kernels compile; it takes no input."""
    imgui.set_next_window_pos((width * 0.5, height * 0.5), imgui.Cond_.always, (0.5, 0.5))
    imgui.set_next_window_bg_alpha(0.6)
    f = imgui.WindowFlags_
    flags = (f.no_decoration | f.no_inputs | f.always_auto_resize | f.no_focus_on_appearing | f.no_nav
             | f.no_saved_settings)
    imgui.begin("##compiling", None, flags)
    imgui.text(compiling_text(seconds))
    imgui.text_disabled("later runs start at once: the compiled kernels are kept on disk")
    imgui.end()
