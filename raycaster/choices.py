"""The names the command line, the panel and the API accept for a render's mode and its
acceleration structure. This module imports nothing, so that the command line can be
read (and a first run's compiling started) before numpy and numba are loaded."""

#: what a render computes per pixel (``raycaster.shading``)
MODES = ("shaded", "flat", "normals", "depth", "ids", "uv")

#: the acceleration structures over the analytic shapes, in the order the CLI and the
#: panel list them (``raycaster.accel``)
ACCEL_KINDS = ("none", "bvh", "grid", "octree", "bsp")
#: every structure, and ``auto`` (the one a scene's shape count calls for)
ACCEL_CHOICES = ("auto",) + ACCEL_KINDS
