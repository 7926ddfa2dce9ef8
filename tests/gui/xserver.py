"""A private Xvfb server for the end-to-end GUI test and the README screenshot, and
small xdotool / xwd helpers.

The server is started with ``-displayfd`` (it writes its display number when it is
ready: no polling, no guessed display numbers) and with ``PR_SET_PDEATHSIG`` so that
it dies with the process that started it, even when that process crashes.
"""
from __future__ import annotations

import ctypes
import os
import shutil
import signal
import subprocess
import time

from .xwd import read_xwd

TOOLS = {"Xvfb": "xvfb", "xdotool": "xdotool", "xwd": "x11-apps"}


def missing_tools() -> str | None:
    """Why the X tools cannot be used here (the Debian package to install), or None."""
    for tool, package in TOOLS.items():
        if shutil.which(tool) is None:
            return f"{tool} not installed: apt-get install {package}"
    return None


def _die_with_parent() -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


class Xvfb:
    """``with Xvfb() as display:`` — a fresh virtual X server; ``display`` is ":N"."""

    def __init__(self, size: str = "1280x800x24"):
        self.size = size
        self.proc: subprocess.Popen | None = None
        self.display = ""

    def __enter__(self) -> str:
        read_fd, write_fd = os.pipe()
        self.proc = subprocess.Popen(
            ["Xvfb", "-displayfd", str(write_fd), "-screen", "0", self.size, "-nolisten", "tcp"],
            pass_fds=(write_fd,), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            preexec_fn=_die_with_parent)
        os.close(write_fd)
        with os.fdopen(read_fd) as f:
            number = f.readline().strip()
        if not number:
            err = self.proc.stderr.read().decode(errors="replace").strip().splitlines()
            self.proc.wait()
            raise RuntimeError("Xvfb did not start: " + (err[-1] if err else "no output"))
        self.display = f":{number}"
        return self.display

    def __exit__(self, *exc) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def xdotool(display: str, *args: str, timeout: float = 30.0) -> str:
    """Run xdotool on ``display``; its stdout."""
    proc = subprocess.run(["xdotool", *args], env=dict(os.environ, DISPLAY=display), capture_output=True,
                          text=True, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"xdotool {' '.join(args)}: {proc.stderr.strip()}")
    return proc.stdout


def find_window(display: str, name: str, timeout: float = 30.0) -> str:
    """The id of the first visible window whose title contains ``name``, waiting for it."""
    deadline = time.monotonic() + timeout
    while True:
        proc = subprocess.run(["xdotool", "search", "--onlyvisible", "--name", name],
                              env=dict(os.environ, DISPLAY=display), capture_output=True, text=True)
        ids = proc.stdout.split()
        if ids:
            return ids[0]
        if time.monotonic() > deadline:
            raise TimeoutError(f"no window named {name!r} on {display} after {timeout} s")
        time.sleep(0.05)


def grab_window(display: str, window: str):
    """The window's pixels as (H, W, 3) uint8, read with xwd."""
    data = subprocess.run(["xwd", "-silent", "-id", window], env=dict(os.environ, DISPLAY=display),
                          capture_output=True, check=True, timeout=30).stdout
    return read_xwd(data)
