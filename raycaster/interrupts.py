"""Ctrl-C for the command-line entry points: exit status 130 and the one line
``raycast: interrupted``, never a traceback, at any moment.

The handler ends the process at once: the temporaries of files being written are
removed first (an output file is replaced only when complete, so the old one stays
intact), and worker threads and a viewer's window end with the process. It does not
unwind by an exception because libraries swallow one: trimesh catches
``BaseException`` around its optional imports and in its loaders, where a
KeyboardInterrupt would be lost and the command would run on.

This module imports nothing slow (``import raycaster`` loads its submodules lazily),
so an entry point can install the handler before numpy and numba are imported.
"""
from __future__ import annotations

import os
import signal
import sys

INTERRUPTED = "raycast: interrupted"
INTERRUPT_STATUS = 130


def exit_interrupted(signum=None, frame=None) -> None:
    """End the process after Ctrl-C (also the SIGINT handler): temporaries of files
    being written removed, the one line, exit status 130, without waiting for threads."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C cannot cut this short
    images = sys.modules.get("raycaster.images")
    remove = getattr(images, "remove_temporaries", None)
    if remove is not None:
        remove()
    try:
        sys.stdout.flush()
    except (OSError, ValueError):
        pass
    try:
        os.write(2, (INTERRUPTED + "\n").encode())
    except OSError:
        pass
    os._exit(INTERRUPT_STATUS)


def install() -> None:
    """Make Ctrl-C end the process through ``exit_interrupted`` (unless the process
    already handles SIGINT its own way)."""
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, exit_interrupted)


def ending(status: int) -> None:
    """Call when an entry point's work is done and the process is about to exit with
    ``status``. The objects alive now are left out of the garbage collector's passes at
    interpreter shutdown (``gc.freeze``): those passes walk everything numba and LLVM
    keep once a kernel is compiled or loaded, half a second of every exit, and the
    memory goes with the process either way. Where a thread is still compiling a
    kernel (a window closed during a first run), the process ends at once with
    ``status`` (stdout and stderr flushed): a compile cannot be stopped, and its result
    would be thrown away."""
    import gc

    compiling = sys.modules.get("raycaster.compiling")
    if compiling is not None and compiling.compiling_for() is not None:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(status)
    gc.freeze()
