"""The batch's Zarr (v3) group: its arrays, made once by the client, checked against
the job when the group exists, and written one view per chunk.

Every array has the leading axes (scene, view) and one view per chunk, so that no two
writers ever share a chunk (a chunk written by two processes would be read, changed
and written back by each, and one of the writes lost). ``done`` (scene, view) is set
for a view after all of the view's other chunks are written; a view without it is
rendered (again) by the next run. The group's attribute ``raycast_batch`` records the
project's version, the input files and the options; a group whose record differs from
the job's is refused, never mixed into.
"""
from __future__ import annotations

import asyncio
import os

import numpy as np
import zarr
from zarr.core.sync import sync

from .. import __version__
from ..userio import CliError
from .job import Job

ATTRIBUTE = "raycast_batch"

#: mode -> the arrays it writes: name, dtype, the shape per view (W, H filled in) and the names of those axes
MODE_ARRAYS = {
    "shaded": [("rgb", "uint8", ("y", "x", "channel"))],
    "flat": [("flat", "float32", ("y", "x", "channel"))],
    "normals": [("normals", "float32", ("y", "x", "channel"))],
    "depth": [("depth", "float64", ("y", "x")), ("zdepth", "float32", ("y", "x"))],
    "ids": [("ids", "int32", ("y", "x"))],
    "uv": [("uv", "float32", ("y", "x", "uv"))],
}
#: the arrays every store has, besides ``done``: the camera row (eye, towards, up, half-angle in radians),
#: the pinhole intrinsics K and the world-to-camera transform (raycaster.batch.cameras)
CAMERA_ARRAYS = [("cameras", "float64", (10,), ("camera_field",)),
                 ("intrinsics", "float64", (3, 3), ("k_row", "k_column")),
                 ("world_to_camera", "float64", (4, 4), ("m_row", "m_column"))]
AXIS_SIZES = {"channel": 3, "uv": 2}


def array_specs(job: Job) -> list[tuple[str, str, tuple[int, ...], tuple[str, ...]]]:
    """(name, dtype, shape per view, axis names per view) of every array of ``job``'s
    store but ``done``."""
    sizes = {"y": job.height, "x": job.width, **AXIS_SIZES}
    out = []
    for mode in job.modes:
        for name, dtype, axes in MODE_ARRAYS[mode]:
            out.append((name, dtype, tuple(sizes[a] for a in axes), axes))
    return out + CAMERA_ARRAYS


def record(job: Job) -> dict:
    """What the group's attribute ``raycast_batch`` holds for ``job`` (JSON types)."""
    return {"made_by": "raycast batch", "version": __version__, **job.record()}


def _is_local(out: str) -> bool:
    return "://" not in out


def _open_existing(out: str):
    """The group at ``out``, or None where there is none (nothing there, or for a local
    path an empty folder); a CliError for something else in its place."""
    try:
        return zarr.open_group(out, mode="r+")
    except (FileNotFoundError, zarr.errors.GroupNotFoundError):
        pass
    if _is_local(out) and os.path.exists(out) and not (os.path.isdir(out) and not os.listdir(out)):
        raise CliError(f"{out}: exists and is not a store made by raycast batch; refusing to write into it")
    return None


def open_store(out: str, job: Job):
    """The job's group at ``out`` (a local path or a URL zarr opens through fsspec):
    made with every array if there is none, else checked to have been made by
    ``raycast batch`` for the same job (a CliError naming the first difference)."""
    group = _open_existing(out)
    want = record(job)
    if group is not None:
        have = group.attrs.get(ATTRIBUTE)
        if not isinstance(have, dict) or have.get("made_by") != "raycast batch":
            raise CliError(f"{out}: exists and is not a store made by raycast batch; refusing to write into it")
        problem = _difference(have, want)
        if problem:
            raise CliError(f"{out}: made by raycast batch with {problem}; refusing to mix the two: use another "
                           "--out, or delete it")
        return group
    try:
        group = zarr.open_group(out, mode="w-", attributes={ATTRIBUTE: want})
    except (OSError, ValueError) as exc:
        raise CliError(f"{out}: cannot create the store: {exc}") from None
    lead = (len(job.files), job.view_count)
    for name, dtype, shape, axes in array_specs(job):
        group.create_array(name, shape=lead + shape, dtype=dtype, chunks=(1, 1) + shape,
                           dimension_names=("scene", "view") + axes,
                           fill_value=np.nan if dtype.startswith("float") else 0)
    group.create_array("done", shape=lead, dtype="bool", chunks=(1, 1), dimension_names=("scene", "view"),
                       fill_value=False)
    return group


def _difference(have: dict, want: dict) -> str | None:
    """The first difference between a store's record and the job's, in words."""
    if have.get("version") != want["version"]:
        return f"raycaster {have.get('version')}, this is {want['version']}"
    if have.get("files") != want["files"]:
        return f"other input files ({_short(have.get('files'))}, not {_short(want['files'])})"
    old = have.get("options") if isinstance(have.get("options"), dict) else {}
    for key, value in want["options"].items():
        if old.get(key) != value:
            return f"another {key} ({_short(old.get(key))}, not {_short(value)})"
    return None


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def open_for_writing(out: str) -> dict:
    """The arrays of an existing store by name, for a worker to write views into
    (opened once: each opening reads the array's metadata)."""
    group = zarr.open_group(out, mode="r+")
    return {name: group[name] for name in group.array_keys()}


async def _write_chunks(arrays: dict, s: int, v: int, values: dict[str, np.ndarray]) -> None:
    await asyncio.gather(*(arrays[name].async_array.setitem((s, v), value) for name, value in values.items()))


def write_view(arrays: dict, s: int, v: int, values: dict[str, np.ndarray]) -> None:
    """Write view ``v`` of scene ``s`` into the store's ``arrays``: each array's one
    chunk (all at once, on zarr's event loop), then its ``done`` flag."""
    sync(_write_chunks(arrays, s, v, values))
    arrays["done"][s, v] = True
