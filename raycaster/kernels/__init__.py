"""The compiled hot path (numba, ``nopython``, the GIL released).

* ``jit``: the decorator every kernel here uses (cached on disk, compiled on first use);
* ``colour``: sRGB and 8-bit by the exact thresholds of the formula;
* ``maths``: ``raise_to`` / ``power``, the specular power (whole exponents by squaring, others by
  the C library's ``pow``), which the kernels and the numpy path share;
* ``camera``: the primary ray of an image position, as ``Camera.directions`` makes it;
* ``rays``: Embree queries over arrays of rays, in packets (the numpy path's meshes);
* ``mesh``: one kernel call per tile for a scene of meshes only: primary rays in
  packets of 16 through ``rtcIntersect16``, the hit surface, every display mode, Phong
  with every kind of light and shadow rays in packets through ``rtcOccluded16``;
  ``MeshView`` holds a view's constants and hands tiles to it.

Nothing here imports ``raycaster.render``; importing this package compiles nothing
and never loads Embree.
"""
