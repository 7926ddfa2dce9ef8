"""``power``: x**y for the kernels and numpy code alike (the tests' numpy pipeline), by one compiled function
(``raise_to``), so both give the same colours bit for bit on every machine.

numpy's ``power`` is not the C library's on every machine: on CPUs with AVX-512 numpy
evaluates it with its own vector code, which differs from ``pow`` in the last bit for
about one value in twenty (measured: 106,000 of 2,000,000 values in [0, 1) for
exponents 3 to 100; up to 0.69 ulp from the exact value against 0.51 for ``pow``). So
numpy code raises to powers through the kernels' own function.

Whole exponents n from 0 to ``SQUARING_MAX`` (Phong exponents are mostly whole: the
default material's is 10) are raised by repeated squaring, a few multiplications (for
10: x², x⁴, x⁸, x⁸·x²). The relative error is at most about (n − 1)·2⁻⁵³ (each
multiplication rounds once, and squaring carries a factor's error into the power):
2·10⁻¹⁵ for 10, 10⁻¹³ for 1024, far below what a float32 or 8-bit image shows. The C
library's ``pow`` (~12 ns a call by perf) was 4 % of a headlit frame of the
1M-triangle bench mesh. Other exponents go to ``pow``.

``lesser`` and ``greater`` are the kernels' ``min`` and ``max`` of two numbers: numba's
own code for them (the second where it compares less, or greater, else the first: a NaN
first stays), emitted where they are called, so no compile of numba's ``min``/``max``
for each pair of argument types (nor of a function of ours: numba's own inlining of
even a one-line function types its code again at every call, slower still).
"""
from __future__ import annotations

import math
import operator

import numpy as np
from numba.core import types, typing
from numba.extending import intrinsic

from .jit import helper, kernel


def _pick(cmp):
    """An intrinsic (a, b) -> b where ``cmp(b, a)`` else a, both cast to their common
    type: numba's own code for min (``operator.lt``) and max (``operator.gt``) of two
    numbers, emitted where it is called (no function of its own to compile)."""
    def pick(typingctx, a, b):
        ty = typingctx.unify_types(a, b)
        if not isinstance(ty, (types.Number, types.Boolean)):
            return None

        def codegen(context, builder, sig, args):
            x = context.cast(builder, args[0], sig.args[0], ty)
            y = context.cast(builder, args[1], sig.args[1], ty)
            pred = context.get_function(cmp, typing.signature(types.boolean, ty, ty))(builder, (y, x))
            return builder.select(pred, y, x)

        return ty(a, b), codegen

    return pick


#: ``min(a, b)`` of two numbers in compiled code (the same value)
lesser = intrinsic(_pick(operator.lt))
#: ``max(a, b)`` of two numbers in compiled code (the same value)
greater = intrinsic(_pick(operator.gt))


#: the largest whole exponent raised by squaring (at most 2·log2 of it multiplications)
SQUARING_MAX = 1024.0


@helper
def raise_to(x, y):  # pragma: no cover - compiled
    """x**y of float64 scalars: by squaring for whole y in [0, SQUARING_MAX], else by
    the C library's ``pow``."""
    if y >= 0.0 and y <= SQUARING_MAX and y == math.floor(y):
        e = np.int64(y)
        r = 1.0
        b = x
        while e:
            if e & 1:
                r = r * b
            e >>= 1
            if e:
                b = b * b
        return r
    return math.pow(x, y)


@kernel
def _power(x, y, out):  # pragma: no cover - compiled
    for i in range(len(x)):
        out[i] = raise_to(x[i], y[i])


def power(x, y) -> np.ndarray:
    """x**y elementwise (broadcasting) in float64 by ``raise_to``."""
    x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    out = np.empty(x.shape)
    if out.size:
        _power(np.ascontiguousarray(x).reshape(-1), np.ascontiguousarray(y).reshape(-1), out.reshape(-1))
    return out
