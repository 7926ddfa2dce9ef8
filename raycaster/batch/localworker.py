"""Preloaded by the worker processes of ``raycast batch --workers N``: they ignore
Ctrl-C, which a terminal sends to the whole process group, so that only the command
answers it (and ends them)."""
from __future__ import annotations

import signal
import threading


def dask_setup(worker) -> None:
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
