"""The machine a run is on, printed first: date, CPU and cores, load, Python and the
versions of the libraries measured."""
from __future__ import annotations

import os
import platform
import time


def _version(dist: str) -> str:
    from importlib import metadata

    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def machine_lines() -> list[str]:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    load = " ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "n/a"
    libs = ["numpy", "trimesh", "embreex", "numba", "llvmlite", "matplotlib", "open3d-cpu", "open3d",
            "mitsuba"]
    vers = ", ".join(f"{d} {_version(d)}" for d in libs)
    return [
        f"date: {time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}",
        f"cpu: {cpu}; cores: {os.cpu_count()} ({usable} usable); load average {load}",
        f"python {platform.python_version()} on {platform.system()} {platform.release()} ({platform.machine()})",
        f"libraries: {vers}",
    ]
