"""The compiled hot path (numba, ``nopython``, the GIL released). It imports nothing of
``raycaster`` but its own modules and ``raycaster.embree``: what compiled code reads comes
in as flat records.

* ``jit``: the decorators every kernel here uses (cached on disk, compiled on first use);
* ``colour``: sRGB and 8-bit by the exact thresholds of the formula;
* ``maths``: ``raise_to`` / ``power``, the specular power (whole exponents by squaring, others by
  the C library's ``pow``), which the kernels and the numpy shading share;
* ``camera``: the primary ray of an image position, as ``Camera.directions`` makes it;
* ``rays``: Embree queries over arrays of rays, in packets (``Scene.intersect``'s meshes);
* ``shapes``: the analytic primitives per ray (intersection and normal) over a flat table;
* ``walk``: the acceleration structures walked per ray, nearest hit and any hit, and the
  ``Structure`` record each structure of ``raycaster.accel`` exports;
* ``records``: the named records the tile kernel's stages pass, and the constants the kernels
  share with the numpy code;
* the tile kernel's stages, in the order a ray lives: ``primary`` (rays), ``nearest`` (the
  nearest hit of shapes and meshes), ``surface``, ``lights`` (Phong and shadow rays),
  ``write``; ``tile`` the driver over them;
* ``precompile``: a cold variant of the driver compiled on both cores.

Importing this package compiles nothing and never loads Embree.
"""
