"""``Job``: what fixes a batch's store — the input files, the image size, the modes, the
render options and the cameras — checked at the boundary, small enough to send with
every task. Nothing here needs zarr or dask."""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..accel import check_kind as check_accel
from ..limits import image_size
from ..shading import MODES, check_mode
from ..userio import CliError, allowed_folders, check_image
from .cameras import check_elevation, turntable


@dataclass(frozen=True)
class Job:
    """Views of scenes to render into one store.

    files : absolute paths of the scenes (``.scn`` or mesh files), as workers open them.
    width, height : image size in pixels.
    modes : display modes, in the order of ``raycaster.MODES``, each once.
    shadows, smooth, accel, allow : as for ``raycast render`` (``allow``: absolute
        folders a scene may read from besides its own).
    views, elevation : a turntable of ``views`` cameras at ``elevation`` degrees per
        scene (``raycaster.batch.cameras.turntable``), or, where ``cameras`` is given,
    cameras : one tuple of rows (n, 10) for every scene (eye, towards, up, half-angle
        in radians).
    """

    files: tuple[str, ...]
    width: int
    height: int
    modes: tuple[str, ...]
    shadows: bool
    smooth: bool
    accel: str
    allow: tuple[str, ...]
    views: int
    elevation: float
    cameras: tuple[tuple[float, ...], ...] | None

    @classmethod
    def make(cls, files, *, width: int = 640, height: int = 480, modes=("shaded",), shadows: bool = True,
             smooth: bool = True, accel: str = "auto", allow=(), views: int = 8, elevation: float = 0.0,
             cameras: np.ndarray | None = None) -> Job:
        """A job from user values; a CliError for a bad one."""
        files = tuple(os.path.abspath(os.fspath(f)) for f in files)
        if not files:
            raise CliError("no input files")
        try:
            width, height = image_size(width, height)
            modes = {check_mode(m) for m in ([modes] if isinstance(modes, str) else modes)}
            accel = check_accel(accel)
        except (TypeError, ValueError) as exc:
            raise CliError(str(exc)) from None
        check_image(width, height)
        if not modes:
            raise CliError("no --mode given")
        allow = tuple(os.path.abspath(d) for d in allowed_folders(allow))
        if cameras is not None:
            rows = np.asarray(cameras, np.float64)
            if rows.ndim != 2 or rows.shape[1] != 10 or not len(rows):
                raise CliError(f"cameras: expected rows of 10 numbers, got an array of shape {rows.shape}")
            cams = tuple(tuple(float(x) for x in r) for r in rows)
            views, elevation = len(cams), 0.0
        else:
            cams = None
            if int(views) != views or views < 1:
                raise CliError(f"--views must be a positive whole number, got {views!r}")
            views, elevation = int(views), check_elevation(float(elevation))
        return cls(files, width, height, tuple(m for m in MODES if m in modes), bool(shadows), bool(smooth),
                   accel, allow, views, elevation, cams)

    @property
    def view_count(self) -> int:
        return len(self.cameras) if self.cameras is not None else self.views

    def camera_rows(self, scene) -> np.ndarray:
        """The (views, 10) camera rows of ``scene`` (loaded: a turntable fits its bounds)."""
        if self.cameras is not None:
            return np.array(self.cameras, np.float64)
        return turntable(scene.centre, scene.radius, self.views, self.elevation, self.width, self.height)

    def record(self) -> dict:
        """The job as JSON values: what a store records and compares."""
        cams = ({"list": [list(r) for r in self.cameras]} if self.cameras is not None
                else {"turntable": {"views": self.views, "elevation_degrees": self.elevation}})
        return {"files": list(self.files),
                "options": {"width": self.width, "height": self.height, "modes": list(self.modes),
                            "shadows": self.shadows, "smooth": self.smooth, "accel": self.accel,
                            "allow": list(self.allow), "cameras": cams}}
