"""``raycast [view] [FILE]``: the desktop viewer loop.

events (GLFW callbacks) -> camera (app.orbit) -> ``ProgressiveRenderer.restart`` ->
dirty rectangles -> texture (app.display) -> frame with the panel (app.panel) on top.

The window's framebuffer size (not its size in screen coordinates: high-DPI screens)
is the render size; cursor positions are mapped to framebuffer pixels. Input is
coalesced: however many events arrive between two frames, the renderer restarts at
most once per frame, so a drag or a held key shows the coarse pass at once and the
image refines as soon as the input stops. A frame is drawn only when something on
screen changes (new rectangles of the image, the panel's snapshot, an input the panel
or the camera takes: motion over the picture with no button held is none of them), and
at most once per display refresh: on a software OpenGL each drawn frame is CPU the
tracing threads need. When the image is finished and nothing moves, the loop sleeps in
GLFW's event wait and draws nothing (no CPU), returning to Python four times a second
only so that Ctrl-C in the terminal works. While the kernels compile (a first run), the
panel and a note over the picture say so, with the seconds elapsed.
"""
from __future__ import annotations

import ctypes
import math
import os
import sys
import threading
import time

# imgui_bundle first: the libglfw loaded first is the one the process keeps, and only
# imgui-bundle's GLFW 3.5.1 runs on the null platform with EGL.
import imgui_bundle  # noqa: F401  (import order)

# isort: split
import glfw
import moderngl
import numpy as np
from imgui_bundle import imgui

from raycaster import compiling, images, userio
from raycaster.camera import AXES, Camera, axis_name
from raycaster.limits import MAX_IMAGE_SIDE, image_memory_problem, image_size
from raycaster.progressive import ProgressiveRenderer
from raycaster.render import View
from raycaster.scene import Scene
from raycaster.shading import MODES
from raycaster.userio import CliError, allowed_folders, check_image, default_scene_path, plain_text, print_error

from . import orbit, panel
from .display import Display
from .loader import SceneLoader
from .options import DEFAULT_SIZE, build_parser
from .screenshots import save_screenshot

DOUBLE_CLICK_S = 0.35
DOUBLE_CLICK_PX = 4.0
#: frames drawn after an event or a change of the panel before blocking again (imgui's hover and
#: capture flags and its layout lag one frame)
SETTLE_FRAMES = 2
#: while the image refines, the loop wakes at least this often to upload new tiles (seconds)
REFINE_POLL_S = 1 / 60
#: when idle, the loop still returns to Python this often, so that Ctrl-C works (seconds)
IDLE_WAKE_S = 0.25
MODE_KEYS = {getattr(glfw, f"KEY_{i + 1}"): m for i, m in enumerate(MODES)}
DEFAULT_OPTIONS = {"mode": "shaded", "shadows": True, "smooth": True, "aa": False, "appearance": True}

#: how long an interrupted viewer waits for its renderer's workers to stop (seconds)
INTERRUPT_WAIT_S = 1.0


def decode_dropped(count: int, c_paths) -> list[str]:
    """The paths of a GLFW drop (``count`` C strings at ``c_paths``) as file names,
    decoded as Python decodes every file name (``os.fsdecode``): bytes that are not
    UTF-8 are kept as surrogate escapes, so such a file opens like any other. A NULL
    entry is skipped."""
    paths = []
    for i in range(int(count)):
        raw = c_paths[i]
        if raw is not None:
            paths.append(os.fsdecode(raw))
    return paths


def set_drop_callback(window, on_drop) -> None:
    """``glfw.set_drop_callback(window, on_drop)``, but with the paths decoded by
    :func:`decode_dropped`: pyGLFW's own wrapper decodes them as UTF-8, and a file name
    that is not UTF-8 raises in the callback (the exception ends the event loop at the
    next GLFW call). The wrapper is kept where pyGLFW keeps its own, with the viewer's
    function as its default argument as pyGLFW's has, so that ``glfw.set_drop_callback``
    replaces and returns it as usual."""
    fun_type = getattr(glfw, "_GLFWdropfun", None)
    repository = getattr(glfw, "_window_drop_callback_repository", None)
    if fun_type is None or repository is None:  # another pyGLFW: its own wrapper
        glfw.set_drop_callback(window, on_drop)
        return

    def cb_wrapper(window, count, c_paths, cbfun=on_drop):
        cbfun(window, decode_dropped(count, c_paths))

    c_fun = fun_type(cb_wrapper)
    address = ctypes.cast(ctypes.pointer(window), ctypes.POINTER(ctypes.c_long)).contents.value
    repository[address] = (cb_wrapper, c_fun)  # keeps the C function alive with the window
    glfw._glfw.glfwSetDropCallback(window, c_fun)


class NoWindow(RuntimeError):
    """No display or no OpenGL 3.3 context: the viewer cannot open."""


class WindowTooLarge(RuntimeError):
    """The window asked for is larger than this machine's OpenGL can show (or than the
    image limits of ``raycaster.limits``)."""


def max_window_side(ctx: moderngl.Context) -> int:
    """The longest framebuffer side the viewer can show on ``ctx``: the GL texture
    limit (``GL_MAX_TEXTURE_SIZE``; the image is one texture), at most
    ``raycaster.limits.MAX_IMAGE_SIDE``."""
    try:
        gl_limit = int(ctx.info["GL_MAX_TEXTURE_SIZE"])
    except (KeyError, TypeError, ValueError):
        gl_limit = MAX_IMAGE_SIDE
    return max(1, min(gl_limit, MAX_IMAGE_SIDE))


def window_size_problem(width: int, height: int, max_side: int) -> str | None:
    """Why a ``width``×``height`` framebuffer cannot be shown (one line), or None."""
    if width > max_side or height > max_side:
        return (f"a {width}×{height} window is larger than the {max_side} pixels a side that this machine's "
                f"OpenGL can show (GL_MAX_TEXTURE_SIZE)")
    try:
        image_size(width, height)
    except ValueError as exc:
        return str(exc)
    return image_memory_problem(width, height)


def open_window(width: int, height: int, title: str, *, null_platform: bool = False,
                scale_framebuffer: bool = True):
    """Initialise GLFW and open a window with a current OpenGL 3.3 core context.

    ``null_platform`` uses GLFW's null platform with an EGL context (no X server; tests).
    ``scale_framebuffer=False`` keeps the framebuffer at the window's size in screen
    coordinates on macOS and Wayland high-DPI screens (where it would be larger).
    Raises NoWindow with GLFW's reason when there is no display or no GL 3.3.
    """
    glfw.ERROR_REPORTING = "ignore"  # errors are read with get_error and reported once
    if null_platform:
        glfw.init_hint(glfw.PLATFORM, glfw.PLATFORM_NULL)
    if not glfw.init():
        raise NoWindow(f"cannot open a window: {_glfw_error() or 'GLFW failed to initialise'}")
    glfw.default_window_hints()
    glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
    glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
    glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
    glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
    if null_platform:
        glfw.window_hint(glfw.CONTEXT_CREATION_API, glfw.EGL_CONTEXT_API)
    glfw.window_hint(glfw.SCALE_FRAMEBUFFER, bool(scale_framebuffer))
    window = glfw.create_window(int(width), int(height), title, None, None)
    if not window:
        reason = _glfw_error() or "no OpenGL 3.3 core context"
        glfw.terminate()
        raise NoWindow(f"cannot open an OpenGL 3.3 window: {reason}")
    glfw.make_context_current(window)
    return window


def _glfw_error() -> str:
    code, text = glfw.get_error()
    if not code:
        return ""
    return text.decode(errors="replace") if isinstance(text, bytes) else str(text)


class Viewer:
    """The window, its GL context and panel, the camera state and the renderer.

    Parameters
    ----------
    scene, scene_path : what is shown and where it came from (recorded in screenshots).
    camera : the starting camera; ``R`` returns to it. None: the scene's camera.
    width, height : the window size in screen coordinates.
    options : ProgressiveRenderer keywords (mode, shadows, smooth, aa, ...).
    screenshot_dir : where F12 / the button save ``raycast-YYYYMMDD-HHMMSS.png``.
    screenshot_path : if given, save the first finished image there (replacing it) and
        close: the ``--screenshot`` path for scripts.
    null_platform : GLFW's null platform with EGL (tests, no X server).
    allow : folders besides a scene's own that the files it names may lie in
        (``--allow-path``); files opened or dropped later are read with them too.
    model_up : the up axis of a scene without a camera of its own (``--up``; default
        +y), kept for the meshes opened later.
    """

    def __init__(self, scene: Scene, scene_path: str, *, camera: Camera | None = None,
                 width: int = DEFAULT_SIZE[0], height: int = DEFAULT_SIZE[1],
                 options: dict[str, object] | None = None, screenshot_dir: str = ".",
                 screenshot_path: str | None = None, null_platform: bool = False, allow: tuple[str, ...] = (),
                 model_up=None):
        self.options = dict(DEFAULT_OPTIONS)
        self.options.update(options or {})
        self.screenshot_dir = screenshot_dir
        self.screenshot_path = screenshot_path
        self.message = ""
        self.message_is_error = False
        self.last_screenshot: str | None = None
        self.exit_code = 0
        self.renderer: ProgressiveRenderer | None = None
        self.panel_visible = True
        self._closed = False
        compiling.watch()  # the panel says when the kernels compile

        # --screenshot asks for W×H pixels: no high-DPI framebuffer scaling then.
        self.window = open_window(width, height, self._title(scene_path), null_platform=null_platform,
                                  scale_framebuffer=screenshot_path is None)
        self._address = ctypes.cast(self.window, ctypes.c_void_p).value
        try:
            self.ctx = moderngl.create_context(require=330)
        except Exception as exc:
            self._terminate_glfw()
            raise NoWindow(f"cannot use OpenGL 3.3: {exc}") from None
        glfw.swap_interval(1)
        self.max_side = max_window_side(self.ctx)
        self.fb_size = self._framebuffer_size()
        problem = window_size_problem(*self.fb_size, self.max_side)
        if problem is not None:  # before any texture or buffer of that size exists
            self.ctx.release()
            self._terminate_glfw()
            raise WindowTooLarge(problem)
        self.display = Display(self.ctx, *self.fb_size)
        imgui.create_context()
        # Content scale 2 with a framebuffer twice the window (macOS) already draws imgui
        # at twice the pixels; with window = framebuffer (Windows, X11) sizes must grow.
        xs, ys = glfw.get_window_content_scale(self.window)
        ww = max(glfw.get_window_size(self.window)[0], 1)
        panel.setup(max(xs, ys) * ww / self.fb_size[0])
        imgui.backends.glfw_init_for_opengl(self._address, False)
        imgui.backends.opengl3_init("#version 330")
        self._install_callbacks()

        self._drag: dict | None = None
        self._last_click = (-math.inf, 0.0, 0.0)
        self._cursor = self._to_framebuffer(*glfw.get_cursor_pos(self.window))
        self._pending_size: tuple[int, int] | None = None
        self._pending_drop: list[str] | None = None
        self._loader = SceneLoader(wake=glfw.post_empty_event, allow=allow)  # wake: thread-safe in GLFW
        self._dropped_extra = ""
        self._restart: dict[str, object] = {}
        self._settle = SETTLE_FRAMES
        self._woken = False
        self._panel_rect: tuple[float, float, float, float] | None = None  # window coordinates
        self._over_panel = False
        self._drawn: panel.PanelInfo | None = None  # the snapshot the screen shows
        self._drawn_at = -math.inf  # time.monotonic() of the last draw
        self._refresh_s = 1.0 / display_refresh_hz()
        self._screenshot_wanted = screenshot_path is not None
        self._screenshot_time = time.time()
        #: the up axis of models that have no camera of their own (a mesh file): their
        #: default view is built around it (``--up``, the panel's choice)
        self.model_up = np.array((0.0, 1.0, 0.0) if model_up is None else model_up, dtype=np.float64)
        self._set_scene(scene, scene_path, camera)

    # ------------------------------------------------------------ scene and camera
    @staticmethod
    def _title(path: str) -> str:
        """The window title (UTF-8 for GLFW: a file name that is not is escaped)."""
        return plain_text(f"raycast view - {os.path.basename(path)}")

    def _set_scene(self, scene: Scene, path: str, camera: Camera | None) -> None:
        """Show ``scene``: a fresh renderer, home camera, orbit target and up."""
        self.scene, self.scene_path = scene, path
        W, H = self.fb_size
        if camera is None:
            camera = scene.camera if scene.camera is not None else scene.default_camera(W, H, self.model_up)
        self.home = camera
        self.world_up = np.array(self.home.up)
        self.min_distance = 1e-3 * scene.radius
        self.camera = self.home
        self.target = orbit.default_target(self.home, scene.centre, scene.radius)
        if self.renderer is not None:
            self.renderer.close()
        self.renderer = ProgressiveRenderer(scene, self.camera, W, H, **self.options)
        self.rendered_camera, self.rendered_options = self.camera, dict(self.options)
        self._restart = {}
        self.display.resize(W, H)
        glfw.set_window_title(self.window, self._title(path))

    def set_camera(self, camera: Camera, target: np.ndarray | None = None) -> None:
        """Move the camera (and the orbit target); the renderer restarts next frame."""
        self.camera = camera
        if target is not None:
            self.target = np.asarray(target, dtype=np.float64)
        self._restart["camera"] = camera

    def set_options(self, **changes) -> None:
        """Change render options (ProgressiveRenderer keywords); restarts next frame."""
        for k, v in changes.items():
            if self.options.get(k) != v:
                self.options[k] = v
                self._restart[k] = v

    def set_model_up(self, up) -> None:
        """Make ``up`` the up axis of a scene without a camera of its own: its default
        view is built around it and the view returns there (no effect on a scene with a
        camera, whose up is its camera's)."""
        self.model_up = np.array(up, dtype=np.float64)
        if self.scene.camera is None:
            W, H = self.fb_size
            self.home = self.scene.default_camera(W, H, self.model_up)
            self.world_up = np.array(self.home.up)
            self.reset()

    def fit(self) -> None:
        W, H = self.fb_size
        cam, target = orbit.fit(self.camera, self.scene.bounds_lo, self.scene.bounds_hi, W, H)
        self.set_camera(cam, target)

    def reset(self) -> None:
        self.set_camera(self.home, orbit.default_target(self.home, self.scene.centre, self.scene.radius))

    def step_half_angle(self, degrees: float) -> None:
        self.set_camera(orbit.with_half_angle(self.camera, math.degrees(self.camera.half_angle) + degrees))

    def pick(self, x: float, y: float) -> np.ndarray | None:
        """The world point of the surface under framebuffer position (x, y) (pixel units
        from the top-left corner), by one ray through the core; None on a miss."""
        W, H = self.fb_size
        view = View(self.scene, self.camera, W, H, "ids")
        t = float(view.trace(np.array([x]), np.array([y])).t[0])
        if not math.isfinite(t):
            return None
        d = self.camera.directions(W, H, np.array([x]), np.array([y]))[0]
        return self.camera.eye + t * d

    def request_screenshot(self) -> None:
        """Save the finished image at the next opportunity (waiting for it if needed)."""
        self._screenshot_wanted = True
        self._screenshot_time = time.time()

    def open_file(self, path: str) -> None:
        """Open a mesh or .scn file in the background: the current scene stays on screen
        (and can be orbited) while it loads, and stays if the file fails to load."""
        self._say(f"loading {path} ...")
        self._loader.request(path, str(self.options.get("accel", "auto")))

    @property
    def loading(self) -> bool:
        """True while a file opened with ``open_file`` is still being read."""
        return self._loader.busy

    def _apply_loaded(self) -> bool:
        """Show a scene the loader has finished (only the newest one asked for)."""
        result = self._loader.take()
        if result is None:
            return False
        if result.error is not None:
            self._say(f"not opened (the current scene stays): {result.error}", error=True)
        else:
            self._set_scene(result.scene, result.path, None)
            self._say(f"opened {result.path}" + "".join(f"\nnote: {n}" for n in result.notes)
                      + self._dropped_extra)
        self._dropped_extra = ""
        return True

    def _say(self, text: str, error: bool = False) -> None:
        self.message, self.message_is_error = plain_text(text), error

    # ------------------------------------------------------------------- callbacks
    def _install_callbacks(self) -> None:
        w = self.window
        glfw.set_key_callback(w, self.on_key)
        glfw.set_char_callback(w, self.on_char)
        glfw.set_mouse_button_callback(w, self.on_mouse_button)
        glfw.set_cursor_pos_callback(w, self.on_cursor_pos)
        glfw.set_scroll_callback(w, self.on_scroll)
        glfw.set_framebuffer_size_callback(w, self.on_framebuffer_size)
        set_drop_callback(w, self.on_drop)  # file names of any bytes (pyGLFW decodes UTF-8 only)
        glfw.set_window_focus_callback(w, self.on_focus)
        glfw.set_cursor_enter_callback(w, self.on_cursor_enter)
        glfw.set_window_refresh_callback(w, self.on_refresh)

    def _wake(self) -> None:
        self._settle = SETTLE_FRAMES
        self._woken = True

    def _to_framebuffer(self, x: float, y: float) -> tuple[float, float]:
        """Window (screen-coordinate) position -> framebuffer pixels."""
        ww, wh = glfw.get_window_size(self.window)
        W, H = self.fb_size
        return x * W / max(ww, 1), y * H / max(wh, 1)

    def on_key(self, window, key: int, scancode: int, action: int, mods: int) -> None:
        imgui.backends.glfw_key_callback(self._address, key, scancode, action, mods)
        self._wake()
        if action == glfw.RELEASE or imgui.get_io().want_capture_keyboard:
            return
        if key == glfw.KEY_LEFT_BRACKET:
            self.step_half_angle(-1.0)
        elif key == glfw.KEY_RIGHT_BRACKET:
            self.step_half_angle(+1.0)
        elif action == glfw.REPEAT:
            return  # only the angle keys repeat
        elif key in (glfw.KEY_ESCAPE, glfw.KEY_Q):
            glfw.set_window_should_close(window, True)
        elif key == glfw.KEY_F:
            self.fit()
        elif key == glfw.KEY_R:
            self.reset()
        elif key == glfw.KEY_F12:
            self.request_screenshot()
        elif key == glfw.KEY_H:
            self.panel_visible = not self.panel_visible
        elif key in MODE_KEYS:
            self.set_options(mode=MODE_KEYS[key])

    def on_char(self, window, codepoint: int) -> None:
        imgui.backends.glfw_char_callback(self._address, codepoint)
        self._wake()

    def on_mouse_button(self, window, button: int, action: int, mods: int) -> None:
        imgui.backends.glfw_mouse_button_callback(self._address, button, action, mods)
        self._wake()
        if action == glfw.RELEASE:
            if self._drag is not None and self._drag["button"] == button:
                self._drag = None
            return
        if imgui.get_io().want_capture_mouse or self._drag is not None:
            return
        x, y = self._cursor  # from the cursor callback, in the order GLFW delivered the events
        panning = button in (glfw.MOUSE_BUTTON_RIGHT, glfw.MOUSE_BUTTON_MIDDLE) or (
            button == glfw.MOUSE_BUTTON_LEFT and mods & glfw.MOD_SHIFT)
        if button == glfw.MOUSE_BUTTON_LEFT and not panning:
            t0, x0, y0 = self._last_click
            now = time.monotonic()
            if now - t0 <= DOUBLE_CLICK_S and math.hypot(x - x0, y - y0) <= DOUBLE_CLICK_PX:
                self._last_click = (-math.inf, 0.0, 0.0)
                self._double_click(x, y)
                return
            self._last_click = (now, x, y)
        if button in (glfw.MOUSE_BUTTON_LEFT, glfw.MOUSE_BUTTON_RIGHT, glfw.MOUSE_BUTTON_MIDDLE):
            self._drag = {"button": button, "pan": bool(panning), "x": x, "y": y}

    def _double_click(self, x: float, y: float) -> None:
        p = self.pick(x, y)
        if p is None:
            self._say("double-click: no surface under the cursor; the orbit target is unchanged")
            return
        self.target = p
        self._say(f"orbit target ({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g})")

    def on_cursor_pos(self, window, x: float, y: float) -> None:
        imgui.backends.glfw_cursor_pos_callback(self._address, x, y)
        fx, fy = self._to_framebuffer(x, y)
        self._cursor = (fx, fy)
        d = self._drag
        if d is None:
            # Motion over the picture changes nothing on screen: only the panel (its
            # hover highlights, tooltips, a slider held) needs a frame.
            over = panel.contains(self._panel_rect, x, y, margin=4.0)
            if over or self._over_panel or imgui.get_io().want_capture_mouse:
                self._wake()
            self._over_panel = over
            return
        self._wake()
        dx, dy = fx - d["x"], fy - d["y"]
        d["x"], d["y"] = fx, fy
        if dx == 0 and dy == 0:
            return
        W, H = self.fb_size
        if d["pan"]:
            cam, target = orbit.pan(self.camera, self.target, dx, dy, W, H)
            self.set_camera(cam, target)
        else:
            self.set_camera(orbit.drag_orbit(self.camera, self.target, dx, dy, H, self.world_up))

    def on_scroll(self, window, xoffset: float, yoffset: float) -> None:
        imgui.backends.glfw_scroll_callback(self._address, xoffset, yoffset)
        self._wake()
        if imgui.get_io().want_capture_mouse or yoffset == 0:
            return
        self.set_camera(orbit.dolly(self.camera, self.target, yoffset, self.min_distance))

    def on_framebuffer_size(self, window, width: int, height: int) -> None:
        self._wake()
        if width > 0 and height > 0:  # 0×0 while minimised: keep the last size
            self._pending_size = (int(width), int(height))

    def on_drop(self, window, paths: list[str]) -> None:
        self._wake()
        self._pending_drop = list(paths)

    def on_focus(self, window, focused: int) -> None:
        imgui.backends.glfw_window_focus_callback(self._address, int(focused))
        self._wake()

    def on_cursor_enter(self, window, entered: int) -> None:
        imgui.backends.glfw_cursor_enter_callback(self._address, int(entered))
        self._wake()

    def on_refresh(self, window) -> None:
        self._wake()

    # ------------------------------------------------------------------------ loop
    def _framebuffer_size(self) -> tuple[int, int]:
        w, h = glfw.get_framebuffer_size(self.window)
        return max(int(w), 1), max(int(h), 1)

    def _apply_pending(self) -> bool:
        """Turn the input gathered since the last frame into at most one restart;
        True if anything changed."""
        changed = bool(self._pending_drop or self._pending_size or self._restart)
        if self._pending_drop:
            paths, self._pending_drop = self._pending_drop, None
            self._dropped_extra = f"\n({len(paths) - 1} more dropped files ignored)" if len(paths) > 1 else ""
            self.open_file(paths[0])
        changed |= self._apply_loaded()
        if self._pending_size is not None:
            size, self._pending_size = self._pending_size, None
            problem = window_size_problem(*size, self.max_side) if size != self.fb_size else None
            if problem is not None:  # keep rendering at the size that works
                self._say(f"{problem}; the image stays {self.fb_size[0]}×{self.fb_size[1]}", error=True)
            elif size != self.fb_size:
                self.fb_size = size
                self.display.resize(*size)  # black until the new size's tiles arrive
                self._restart["width"], self._restart["height"] = size
        if self._restart:
            changes, self._restart = self._restart, {}
            self.renderer.restart(**changes)
            if "camera" in changes:
                self.rendered_camera = changes["camera"]
            self.rendered_options = dict(self.options)
        return changed

    def frame(self) -> bool:
        """One frame: apply input, upload dirty rectangles, save a screenshot that is
        due, and draw if anything changed (on llvmpipe the full-screen quad is what a
        frame costs). Returns True while there is work left for later frames (the
        image is refining or a screenshot is waiting for it)."""
        woken, self._woken = self._woken, False
        changed = self._apply_pending()
        done = self.renderer.done  # read before poll(): then poll() has every last rectangle
        try:
            rects = self.renderer.poll()
        except Exception as exc:  # a failed tile: say so, keep the window and what it shows
            if not self.message_is_error:
                self._say(f"rendering failed: {exc}", error=True)
            rects, done = [], True
            self._screenshot_wanted = False  # never save an unfinished image
        if rects:
            image = self.renderer.image
            if image.shape[:2] == (self.fb_size[1], self.fb_size[0]):
                self.display.upload(image, rects)
        if self._screenshot_wanted and done:
            self._save_screenshot()
            changed = True
        info = self._panel_info()
        if info != self._drawn:
            self._settle = SETTLE_FRAMES  # imgui's layout (the panel's height) settles a frame later
        if changed or rects or woken or self._settle > 0:
            self._draw(info)
        self._settle = max(self._settle - 1, 0)
        return not done or bool(rects) or self._screenshot_wanted or self.loading

    def _draw(self, info: panel.PanelInfo) -> None:
        imgui.backends.opengl3_new_frame()
        imgui.backends.glfw_new_frame()
        imgui.new_frame()
        if self.panel_visible:
            actions = panel.draw(info)
        else:
            actions = panel.PanelActions()
        self._panel_rect = actions.rect
        if info.compiling_s is not None:
            ww, wh = glfw.get_window_size(self.window)
            panel.draw_compiling_overlay(info.compiling_s, ww, wh)
        imgui.render()
        self._drawn, self._drawn_at = info, time.monotonic()
        W, H = self.fb_size
        self.ctx.screen.use()
        self.ctx.viewport = (0, 0, W, H)
        self.ctx.clear(0.0, 0.0, 0.0)
        self.display.draw((0, 0, W, H))
        imgui.backends.opengl3_render_draw_data(imgui.get_draw_data())
        glfw.swap_buffers(self.window)
        self._apply_actions(actions)

    def _apply_actions(self, act: panel.PanelActions) -> None:
        if act.options:
            self.set_options(**act.options)
        if act.up_axis is not None:
            self.set_model_up(AXES[act.up_axis])
        if act.half_angle_deg is not None:
            self.set_camera(orbit.with_half_angle(self.camera, act.half_angle_deg))
        if act.fit:
            self.fit()
        if act.reset:
            self.reset()
        if act.screenshot:
            self.request_screenshot()
        if (act.options or act.half_angle_deg is not None or act.fit or act.reset or act.screenshot
                or act.up_axis is not None):
            self._wake()

    def _panel_info(self) -> panel.PanelInfo:
        busy = compiling.compiling_for()
        return panel.PanelInfo(
            options=tuple(self.options.items()), half_angle_deg=math.degrees(self.camera.half_angle),
            file=plain_text(self.scene_path), triangles=self.scene.triangle_count, shapes=len(self.scene.shapes),
            stats=render_stats(self.renderer), size=self.fb_size, message=self.message,
            message_is_error=self.message_is_error, screenshot_waiting=self._screenshot_wanted,
            compiling_s=None if busy is None else int(busy),
            up_axis=(axis_name(self.model_up) or "other") if self.scene.camera is None else None)

    def _save_screenshot(self) -> None:
        self._screenshot_wanted = False
        rgb = np.array(self.renderer.image, copy=True)
        text = images.camera_text(self.rendered_camera, self.scene_path, str(self.rendered_options["mode"]),
                                  appearance=bool(self.rendered_options.get("appearance", True)))
        try:
            path = save_screenshot(rgb, text, named=self.screenshot_path, folder=self.screenshot_dir,
                                   when=self._screenshot_time)
        except OSError as exc:
            self._say(f"screenshot not saved: {exc}", error=True)
            if self.screenshot_path is not None:
                print_error(f"{self.screenshot_path}: cannot write: {exc.strerror or exc}")
                self.exit_code = 2
                glfw.set_window_should_close(self.window, True)
            return
        self.last_screenshot = path
        self._say(f"saved {path}")
        if self.screenshot_path is not None:
            glfw.set_window_should_close(self.window, True)

    def run(self) -> int:
        """The event loop until the window closes; returns the exit status."""
        while not glfw.window_should_close(self.window):
            # At most one drawn frame per display refresh: input that comes sooner
            # waits for the next one, coalesced (drawing on a software GL costs the
            # tracing threads' CPU).
            early = self._drawn_at + self._refresh_s - time.monotonic()
            if early > 0:
                time.sleep(early)
                glfw.poll_events()
            busy = self.frame()
            if busy:
                glfw.wait_events_timeout(REFINE_POLL_S)
            elif self._settle > 0:
                glfw.poll_events()
            else:
                # Finished and still: sleep until an event. The timeout only lets a
                # Ctrl-C in the terminal through; a wake-up without events draws nothing.
                while not (self._woken or glfw.window_should_close(self.window)):
                    glfw.wait_events_timeout(IDLE_WAKE_S)
        if self.screenshot_path is not None and self.last_screenshot is None and self.exit_code == 0:
            print(f"raycast: the window was closed before {self.screenshot_path} was saved",
                  file=sys.stderr)
            self.exit_code = 1
        return self.exit_code

    def close(self, interrupted: bool = False) -> None:
        """Stop the renderer's workers and free the window, GL and imgui (idempotent).
        ``interrupted`` (Ctrl-C): the window goes at once and the workers are given
        ``INTERRUPT_WAIT_S`` to stop, a load in progress none (the process is ending).
        During a compile the workers are not waited for at all (see
        ``raycaster.interrupts.ending``)."""
        if self._closed:
            return
        self._closed = True
        # A worker that is compiling a kernel cannot stop until the compile ends
        # (seconds): then the window goes at once and the process does not wait for it.
        compiling_now = compiling.compiling_for() is not None
        if interrupted or compiling_now:
            glfw.hide_window(self.window)
        if self.renderer is not None:
            if interrupted or compiling_now:
                stopper = threading.Thread(target=self.renderer.close, name="raycast-stop", daemon=True)
                stopper.start()
                stopper.join(0 if compiling_now else INTERRUPT_WAIT_S)
            else:
                self.renderer.close()
        # a load in progress: let it end (no stray thread), unless the process is ending anyway
        self._loader.close(timeout=0 if interrupted or compiling_now else 30)
        imgui.backends.opengl3_shutdown()
        imgui.backends.glfw_shutdown()
        imgui.destroy_context()
        self.display.release()
        self.ctx.release()
        self._terminate_glfw()

    def _terminate_glfw(self) -> None:
        glfw.destroy_window(self.window)
        glfw.terminate()


def render_stats(renderer: ProgressiveRenderer) -> panel.RenderStats:
    """The panel's view of ``ProgressiveRenderer.stats`` (a ``ProgressStats``)."""
    s = renderer.stats
    what = f"{s.step}×{s.step} blocks" if s.step else "anti-aliasing"
    return panel.RenderStats(
        pass_label=f"{s.pass_index + 1} of {s.passes} ({what})", fraction=float(s.fraction),
        rays=int(s.rays), rays_per_second=float(s.rays_per_second),
        first_frame_s=s.first_frame_seconds, finished_s=s.finished_seconds, compile_s=float(s.compile_seconds))


def display_refresh_hz() -> float:
    """The primary monitor's refresh rate (60 where GLFW cannot tell: Xvfb, the null
    platform)."""
    monitor = glfw.get_primary_monitor()
    mode = glfw.get_video_mode(monitor) if monitor else None
    rate = getattr(mode, "refresh_rate", 0) if mode else 0
    return float(rate) if rate and 10 <= rate <= 1000 else 60.0


# ---------------------------------------------------------------------- command line
def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(userio.join_vector_options(argv))
    try:
        if args.screenshot is not None:
            if not args.screenshot.lower().endswith(".png"):
                raise CliError(f"{args.screenshot}: --screenshot must name a .png file")
            folder = os.path.dirname(os.path.abspath(args.screenshot))
            if not os.path.isdir(folder):
                raise CliError(f"{args.screenshot}: folder {folder} does not exist")
        if not os.path.isdir(args.screenshot_dir):
            raise CliError(f"--screenshot-dir {args.screenshot_dir}: no such folder")
        path = args.input or default_scene_path()
        allow = allowed_folders(args.allow_path)
        from raycaster.tracer import start_compiling

        start_compiling()  # a first run: the shared kernels compile on the other core while the scene loads
        scene = userio.load(path, allow)
        camera = userio.camera_from_args(scene, args, args.width, args.height)
        model_up = None if args.up is None else userio.parse_up(args.up)
        check_image(args.width, args.height)  # the framebuffer is checked again once the window is open
    except CliError as exc:
        print_error(exc)
        return 2
    options = {"mode": args.mode, "shadows": not args.no_shadows, "smooth": not args.flat_normals,
               "aa": args.aa, "appearance": not args.no_appearance}
    try:
        viewer = Viewer(scene, path, camera=camera, width=args.width, height=args.height, options=options,
                        screenshot_dir=args.screenshot_dir, screenshot_path=args.screenshot, allow=allow,
                        model_up=model_up)
    except NoWindow as exc:
        print(plain_text(f"raycast: {exc}; without a screen use `raycast render` or run under Xvfb "
                         f"(xvfb-run raycast FILE)"), file=sys.stderr)
        return 2
    except WindowTooLarge as exc:
        print_error(f"--width {args.width} --height {args.height}: {exc}")
        return 2
    try:
        return viewer.run()
    except KeyboardInterrupt:  # closed quickly here; the caller prints the line and exits 130
        viewer.close(interrupted=True)
        raise
    finally:
        viewer.close()
