"""The compiled hot path (numba, ``nopython``, the GIL released).

* ``jit``: the decorator every kernel here uses (cached on disk, compiled on first use);
* ``colour``: sRGB and 8-bit by the exact thresholds of the formula;
* ``maths``: ``raise_to`` / ``power``, the specular power (whole exponents by squaring, others by
  the C library's ``pow``), which the kernels and the numpy shading share;
* ``camera``: the primary ray of an image position, as ``Camera.directions`` makes it;
* ``rays``: Embree queries over arrays of rays, in packets (``Scene.intersect``'s meshes);
* ``shapes``: the analytic primitives per ray (intersection and normal) over a flat table;
* ``walk``: the acceleration structures walked per ray, nearest hit and any hit;
* ``tile``: one kernel call per tile for every scene: primary rays, the shapes through
  their structure and the meshes through Embree in packets of 8, the nearer of both, the
  hit surface, every display mode, Phong with every kind of light and its shadow rays;
  ``TileView`` holds a view's constants and hands tiles to it.

Nothing here imports ``raycaster.render``; importing this package compiles nothing
and never loads Embree.
"""
