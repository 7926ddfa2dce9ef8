"""Files dropped on the viewer whose names are not UTF-8 (a Linux name can be any bytes):
the drop callback decodes them as Python decodes file names, where pyGLFW's own wrapper
raises (and the exception would end the event loop)."""
import ctypes
import os
import subprocess
import sys
import textwrap

from gui.support import ROOT

NAME = b"/tmp/caf\xe9 \xff.obj"  # Latin-1 bytes: not UTF-8


def c_strings(items):
    return ctypes.cast((ctypes.c_char_p * len(items))(*items), ctypes.POINTER(ctypes.c_char_p))


def test_decode_dropped_keeps_any_bytes_as_surrogate_escapes():
    from app.viewer import decode_dropped

    paths = decode_dropped(3, c_strings([NAME, "/tmp/été.scn".encode(), None]))
    assert paths == [os.fsdecode(NAME), "/tmp/été.scn"]  # the NULL entry skipped
    assert os.fsencode(paths[0]) == NAME  # the same bytes reach open()
    assert decode_dropped(0, c_strings([NAME])) == []


SESSION = textwrap.dedent(r"""
    import ctypes, json, os, sys
    import imgui_bundle  # noqa: F401  (its GLFW 3.5.1 first, as the viewer does)
    import glfw
    from app.viewer import set_drop_callback

    glfw.init_hint(glfw.PLATFORM, glfw.PLATFORM_NULL)
    assert glfw.init()
    glfw.window_hint(glfw.CLIENT_API, glfw.NO_API)
    glfw.window_hint(glfw.VISIBLE, False)
    win = glfw.create_window(64, 64, "drop", None, None)
    name = os.fsencode(sys.argv[1])
    got = []

    def drop(names):
        # what GLFW does on a drop: calls the registered C function with (window, count, char**)
        address = ctypes.cast(ctypes.pointer(win), ctypes.POINTER(ctypes.c_long)).contents.value
        c_fun = glfw._window_drop_callback_repository[address][1]
        c_fun(win, len(names), (ctypes.c_char_p * len(names))(*names))
        glfw.poll_events()  # where pyGLFW re-raises an exception of a callback

    out = {}
    glfw.set_drop_callback(win, lambda w, paths: got.append(paths))  # pyGLFW's own wrapper
    try:
        drop([name])
        out["pyglfw"] = "ok"
    except UnicodeDecodeError:
        out["pyglfw"] = "UnicodeDecodeError"
    set_drop_callback(win, lambda w, paths: got.append(paths))
    drop([name, b"/tmp/x.off"])
    out["ours"] = got[-1]
    # glfw.set_drop_callback still replaces it and hands back the viewer's wrapper
    previous = glfw.set_drop_callback(win, None)
    out["default_is_the_viewers"] = previous.__defaults__[0] is not None
    glfw.destroy_window(win)
    glfw.terminate()
    print(json.dumps(out))
""")


def test_the_registered_callback_delivers_names_that_are_not_utf8(tmp_path):
    name = os.fsdecode(b"caf\xe9.obj")
    env = {**os.environ, "PYTHONPATH": ROOT}
    env.pop("DISPLAY", None)
    proc = subprocess.run([sys.executable, "-c", SESSION, name], capture_output=True, text=True, timeout=120,
                          env=env, cwd=str(tmp_path), errors="surrogateescape")
    assert proc.returncode == 0, proc.stderr
    import json

    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["pyglfw"] == "UnicodeDecodeError"  # the failure this wrapper exists for
    assert out["ours"] == [name, "/tmp/x.off"]
    assert out["default_is_the_viewers"]
