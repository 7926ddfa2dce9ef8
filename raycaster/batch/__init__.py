"""Many views of many scenes into one Zarr (v3) group: ``raycast batch`` and its
Python API, in this process or on dask.distributed.

    from raycaster import batch
    summary = batch.run(["a.ply", "b.scn"], "out.zarr", width=320, height=240,
                        modes=["shaded", "depth"], views=16)
    group = zarr.open_group("out.zarr")    # rgb, depth, zdepth, cameras, ..., done
    cam = batch.camera_of(group["cameras"][0, 3])   # renders view 3 of scene 0 again

The store's layout and conventions are ``raycaster.batch.store``'s and
``raycaster.batch.cameras``'s; how tasks run, ``raycaster.batch.runner``'s. This
package needs the optional ``zarr`` (and, for a cluster, ``dask.distributed``):
``pip install 'raycaster[batch]'``. ``import raycaster`` never loads it.
"""
from __future__ import annotations

from .cameras import camera_of, intrinsics, read_cameras, turntable, world_to_camera
from .job import Job
from .runner import Summary, run

__all__ = ["Job", "Summary", "camera_of", "intrinsics", "read_cameras", "run", "turntable", "world_to_camera"]
