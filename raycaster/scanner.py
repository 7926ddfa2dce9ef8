"""The compiled scanner of a scene file: one pass over its bytes that finds every
token, converts every number and looks up every command name, without a Python
object per token (``raycaster.scenefile_tokens.Tokens`` wraps what it finds).

A token is a run of bytes other than ASCII white space (space, tab, line feed, carriage
return, vertical tab, form feed); a token that begins with ``#`` comments out the rest
of its line (to the next line feed or carriage return). A number is a C decimal number,
``[+-]?(digits[.digits?]|.digits)([eE][+-]?digits)?`` over ASCII digits. A number
whose digits make an integer m <= 2**53 (leading zeros, and zeros past the 19th digit,
aside) times a power of ten 10**e with |e| <= 22 is converted here exactly as strtod
would: m and 10**|e| are both exact in float64, so one multiplication or division,
correctly rounded, gives the correctly rounded value (Clinger's fast path). The rest
(long mantissas, large exponents) are listed for the caller to convert.

Per token the scan keeps only its value and its code; the tokens that are not numbers
in the range every coordinate must lie in (command names, file names, anything else,
and numbers out of range) are listed with their byte offsets: they are what the
reader checks and what its messages name.
"""
from __future__ import annotations

import numpy as np

from .kernels.jit import jit

#: 10**k exactly, k = 0..22 (the powers of ten a float64 holds exactly)
POWERS = np.array([float(10**k) for k in range(23)])
#: the largest integer below which every integer is exact in float64
EXACT = np.uint64(2**53)
#: a token's code where it is not a command name: the one character ``0``, anything else
ZERO, OTHER = -2, -1


@jit
def scan(a, i, nt, ns, no, names, lengths, powers, lo, hi, nums, code, slow, odd, odd_at):
    """Scan bytes ``a`` from offset ``i``, token ``nt`` on. Writes each token's value
    into ``nums`` (NaN where it is not a number, or is one left to the caller, listed
    from entry ``ns`` of ``slow`` on), its code into ``code`` (the index of the command
    name it is in ``names``, (K, W) bytes of ``lengths`` each, else ``ZERO`` or
    ``OTHER``), and, from entry ``no`` on, the tokens that are not numbers 0 or of a
    magnitude in [lo, hi] (NaN is not) into ``odd``, their offsets into ``odd_at``.
    Stops at the end of ``a`` or where an array is full; returns (the offset it stopped
    at, the token count, the count in ``slow``, the count in ``odd``)."""
    n = len(a)
    width = names.shape[1]
    cap, cap_slow, cap_odd = len(nums), len(slow), len(odd)
    while i < n and nt < cap and ns < cap_slow and no < cap_odd:
        c = a[i]
        if c == 32 or (9 <= c <= 13):
            i += 1
            continue
        if c == 35:  # '#': a comment to the end of the line
            while i < n and a[i] != 10 and a[i] != 13:
                i += 1
            continue
        s = i
        # the number grammar, byte by byte: sign, digits, point, digits, e, sign, digits
        j = i
        neg = False
        if c == 43 or c == 45:
            neg = c == 45
            j += 1
        mant = np.uint64(0)
        sig = 0  # significant digits taken into mant
        exact = True
        scale = 0  # the power of ten of mant's last digit
        digits = 0
        point = False  # past the decimal point
        while j < n:
            if a[j] == 46 and not point:
                point = True
                j += 1
                continue
            if not 48 <= a[j] <= 57:
                break
            d = a[j] - 48
            digits += 1
            if sig < 19:
                if sig > 0 or d != 0:
                    mant = mant * np.uint64(10) + np.uint64(d)
                    sig += 1
                if point:
                    scale -= 1
            else:
                if not point:
                    scale += 1
                if d != 0:
                    exact = False
            j += 1
        ok = digits > 0
        if ok and j < n and (a[j] == 101 or a[j] == 69):
            j += 1
            eneg = False
            if j < n and (a[j] == 43 or a[j] == 45):
                eneg = a[j] == 45
                j += 1
            edigits = 0
            e = 0
            while j < n and 48 <= a[j] <= 57:
                if e < 100000:
                    e = e * 10 + (a[j] - 48)
                edigits += 1
                j += 1
            ok = edigits > 0
            scale += -e if eneg else e
        # the token runs to the next white space
        k = j
        while k < n and not (a[k] == 32 or (9 <= a[k] <= 13)):
            k += 1
        code[nt] = OTHER
        value = np.nan
        listed = False
        if ok and k == j:
            if mant == 0:
                value = 0.0
                if k - s == 1:
                    code[nt] = ZERO
            elif exact and mant <= EXACT and -22 <= scale <= 22:
                value = float(mant)
                if scale > 0:
                    value = value * powers[scale]
                elif scale < 0:
                    value = value / powers[-scale]
            else:
                slow[ns] = nt
                ns += 1
                listed = True
            if neg:
                value = -value
        elif k - s <= width:
            # a command name?
            for q in range(names.shape[0]):
                if lengths[q] == k - s:
                    same = True
                    for p in range(k - s):
                        if names[q, p] != a[s + p]:
                            same = False
                            break
                    if same:
                        code[nt] = q
                        break
        nums[nt] = value
        m = abs(value)
        if listed or not (value == 0 or (lo <= m <= hi)):
            odd[no] = nt
            odd_at[no] = s
            no += 1
        nt += 1
        i = k
    return i, nt, ns, no
