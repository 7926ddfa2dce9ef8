"""Measurement tooling beside the core: the independent float64 reference tracer
(``reference``), the numpy oracle of the kernels (``numpy_shapes``: the analytic shapes'
intersection and normal; ``numpy_scene``: a scene's nearest hits, shadow rays and normals
over arrays of rays), the numerical stability checks (``stability``) and the benchmark
(``bench``), with the one table printer they share (``table``).

These modules import the core; the core never imports them, and ``import raycaster``
does not load them (``raycast bench`` loads the benchmark when it runs).
"""
