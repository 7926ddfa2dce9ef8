"""The decorator of every kernel: ``nopython``, ``nogil``, cached on disk, compiled on
first call (a scene compiles only the kernels it uses).

numba keeps the cache beside the source where that folder is writable, else in
``NUMBA_CACHE_DIR`` or the user's cache folder. Where no folder can be written at all,
numba refuses ``cache=True`` when the function is decorated; then the kernel is
compiled in every process instead (slower to start, the same results).
"""
from __future__ import annotations

from numba import njit


def jit(fn=None, **options):
    """``numba.njit(nogil=True, cache=True, **options)``, without the cache where none
    can be kept. Use bare (``@jit``) or with options (``@jit(inline="always")``)."""
    def wrap(f):
        try:
            return njit(nogil=True, cache=True, **options)(f)
        except RuntimeError:  # "cannot cache function ...: no locator available"
            return njit(nogil=True, **options)(f)

    return wrap if fn is None else wrap(fn)

