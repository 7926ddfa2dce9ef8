"""Make docs/viewer.png: the viewer on the showcase scene under a private Xvfb, the
window read with xwd once the image is finished (a screenshot request waits for it),
panel and all.

Usage: python tests/gui/readme_screenshot.py [OUT.png] [--width 1024 --height 640] [--file FILE]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.dirname(HERE))

from gui.xserver import Xvfb, find_window, grab_window, missing_tools, xdotool  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out", nargs="?", default=os.path.join(ROOT, "docs", "viewer.png"))
    p.add_argument("--width", type=int, default=1024)
    p.add_argument("--height", type=int, default=640)
    p.add_argument("--file", help="the scene or mesh to open (default: the showcase)")
    p.add_argument("--hide-panel", action="store_true", help="press H first: the model alone")
    args = p.parse_args()
    why = missing_tools()
    if why:
        print(why, file=sys.stderr)
        return 2
    from PIL import Image

    with Xvfb() as display, tempfile.TemporaryDirectory() as shots:
        env = dict(os.environ, DISPLAY=display, PYTHONPATH=ROOT)
        scene = [] if args.file is None else [os.path.abspath(args.file)]
        proc = subprocess.Popen([sys.executable, "-m", "app", *scene, "--width", str(args.width), "--height",
                                 str(args.height), "--screenshot-dir", shots], env=env, cwd=shots)
        try:
            win = find_window(display, "raycast view")
            xdotool(display, "mousemove", "--window", win, str(args.width - 40), str(args.height - 40))
            if args.hide_panel:
                xdotool(display, "key", "h")
            xdotool(display, "key", "F12")
            while not os.listdir(shots):
                if proc.poll() is not None:
                    raise SystemExit(f"the viewer exited ({proc.returncode})")
                time.sleep(0.1)
            time.sleep(0.5)  # the frame that shows the "saved" message
            os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
            Image.fromarray(grab_window(display, win)).save(args.out, optimize=True)
            xdotool(display, "key", "Escape")
            proc.wait(30)
        finally:
            if proc.poll() is None:
                proc.kill()
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
