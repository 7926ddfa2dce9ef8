"""A scene file's tokens, all at once: the bytes split on white space, the numbers
converted in bulk by numpy, the command names looked up in bulk, and the line of a
token worked out only when a message needs it.

The rules (docs/scene-format.md, Grammar): tokens are separated by ASCII white space
(space, tab, line feed, carriage return, vertical tab, form feed); a token that begins
with ``#`` comments out the rest of its line; lines end at ``\\n``, ``\\r\\n`` or
``\\r`` and nowhere else (not at a vertical tab, form feed, ``\\x1c``–``\\x1e``,
``\\x85``, U+2028 or U+2029, where Python's ``str.splitlines`` would end one); a
UTF-8 byte-order mark at the start of the file is skipped. A number is a C decimal
number (``1``, ``-.5``, ``1e-3``, ``+2.``): numpy converts the tokens made only of
digits, signs, points and exponent letters, correctly rounded (as ``float`` and
``strtod``); ``inf``, ``nan`` and the like are not numbers.
"""
from __future__ import annotations

import functools
import re

import numpy as np

#: a C-style decimal number as strtod reads it (no inf, nan or Python's 1_000)
NUMBER = re.compile(rb"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
BOM = b"\xef\xbb\xbf"
#: bytes.split()'s white space
_WS = np.zeros(256, bool)
_WS[[9, 10, 11, 12, 13, 32]] = True
_LETTER = np.zeros(256, bool)
_LETTER[list(b"abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ_")] = True
_STARTS_NUMBER = np.zeros(256, bool)
_STARTS_NUMBER[list(b"0123456789+-.")] = True
#: tokens longer than this are converted one by one (numpy's strings have one width)
_WIDE = 32


def _strip_comments(data: bytes) -> bytes:
    """``data`` with every comment (a token beginning with ``#``, to the end of its
    line) blanked to spaces; line breaks are kept, so lines keep their numbers."""
    if b"#" not in data:
        return data
    a = np.frombuffer(data, np.uint8)
    hashes = np.flatnonzero(a == 35)
    at_start = np.ones(len(hashes), bool)
    inner = hashes > 0
    at_start[inner] = _WS[a[hashes[inner] - 1]]
    starts = hashes[at_start]
    if not len(starts):
        return data
    breaks = np.flatnonzero((a == 10) | (a == 13))
    k = np.searchsorted(breaks, starts)
    ends = np.full(len(starts), len(a))
    ends[k < len(breaks)] = breaks[k[k < len(breaks)]]
    # the first comment of each line runs to the line's end, over any others on it
    first = np.ones(len(starts), bool)
    first[1:] = ends[1:] != ends[:-1]
    starts, ends = starts[first], ends[first]
    sizes = ends - starts
    offsets = np.repeat(starts - np.concatenate([[0], np.cumsum(sizes)[:-1]]), sizes)
    out = a.copy()
    out[np.arange(int(sizes.sum())) + offsets] = 32
    return out.tobytes()


def _key(w: np.ndarray) -> np.ndarray:
    """One uint64 per 16-byte string given as its two 8-byte words (N, 2), to search the
    command names by (a match is then checked word for word)."""
    return w[:, 0] * np.uint64(0x9E3779B97F4A7C15) ^ w[:, 1]


class Tokens:
    """The tokens of one file.

    ``toks`` the tokens (bytes); ``code`` (T,) int16: the index of each token in
    ``names`` where it is a command name, else −1; ``nums`` (T,) float64: each token's
    value where it is a number (±inf where it overflows), NaN where it is not one.
    """

    def __init__(self, data: bytes, names):
        if data.startswith(BOM):
            data = data[len(BOM):]
        self.data = _strip_comments(data)
        self.toks = self.data.split()
        n = len(self.toks)
        self.names = tuple(names)
        self._lines = None
        if not n:
            self.code = np.zeros(0, np.int16)
            self.nums = np.zeros(0)
            return
        longest = max(map(len, self.toks))
        width = min(longest, _WIDE)
        fixed = np.array(self.toks, dtype=f"S{width}")  # each cut to ``width`` bytes
        first = fixed.view(np.uint8).reshape(n, width)[:, 0]
        cut = (np.fromiter(map(len, self.toks), np.int64, n) > width) if longest > width else np.zeros(n, bool)
        odd = np.zeros(n, bool)  # tokens numpy would misread: NULs (dropped at the end of its strings)
        if b"\0" in self.data:
            odd = np.fromiter((b"\0" in t for t in self.toks), bool, n)
        # command names: the letter-initial tokens of at most 16 bytes, looked up as two 8-byte words
        self.code = np.full(n, -1, np.int16)
        words = np.flatnonzero(_LETTER[first] & ~cut & ~odd)
        if len(words):
            w = fixed[words].astype("S16").view("<u8").reshape(-1, 2)
            keys, order, nw = self._keys
            at = np.minimum(np.searchsorted(keys, _key(w)), len(keys) - 1)
            hit = (nw[at, 0] == w[:, 0]) & (nw[at, 1] == w[:, 1])  # the very name, not just its key
            self.code[words[hit]] = order[at[hit]]
        # numbers (numpy reads 1_000 as a number: tokens with a '_' that is not in a command
        # name are left to the one-by-one check)
        underscores = self.data.count(b"_")
        in_names = np.array([x.count("_") for x in self.names], np.int64)[self.code[self.code >= 0]].sum()
        if underscores != in_names:
            odd = odd | (fixed.view(np.uint8).reshape(n, width) == 95).any(axis=1)
        self.nums = np.full(n, np.nan)
        idx = np.flatnonzero(_STARTS_NUMBER[first] & ~cut & ~odd)
        try:
            with np.errstate(over="ignore"):
                self.nums[idx] = fixed[idx].astype(np.float64)
        except ValueError:  # some token is not a number after all: one by one
            self.nums[idx] = [self._one(self.toks[i]) for i in idx]
        # numpy reads inf, nan and infinity too: only an overflowing C number may be ±inf
        for i in np.flatnonzero(np.isinf(self.nums)):
            self.nums[i] = self._one(self.toks[i])
        for i in np.flatnonzero((cut | odd) & _STARTS_NUMBER[first]):
            self.nums[i] = self._one(self.toks[i])

    @functools.cached_property
    def _keys(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The command names' keys (sorted), their indices in ``names`` and their two
        8-byte words."""
        w = np.array([x.encode() for x in self.names], dtype="S16").view("<u8").reshape(-1, 2)
        keys = _key(w)
        order = np.argsort(keys)
        return keys[order], order.astype(np.int16), w[order]

    @staticmethod
    def _one(tok: bytes) -> float:
        return float(tok) if NUMBER.fullmatch(tok) else np.nan

    def __len__(self) -> int:
        return len(self.toks)

    def line(self, i: int) -> int:
        """The line (from 1) of token ``i``."""
        if self._lines is None:
            a = np.frombuffer(self.data, np.uint8)
            ws = _WS[a]
            start = ~ws
            start[1:] &= ws[:-1]
            starts = np.flatnonzero(start)
            cr = a == 13
            lf = a == 10
            cr[:-1] &= ~lf[1:]  # the \r of \r\n is not a break of its own
            breaks = np.flatnonzero(lf | cr)
            self._lines = np.searchsorted(breaks, starts, side="right") + 1
        if not len(self._lines):
            return 1
        return int(self._lines[min(i, len(self._lines) - 1)])

    def is_zero(self, idx: np.ndarray) -> np.ndarray:
        """Whether each token of ``idx`` is the one character ``0``."""
        return np.fromiter((self.toks[i] == b"0" for i in idx), bool, len(idx))

    def text(self, i: int) -> str:
        """Token ``i`` as text for a message (undecodable bytes replaced)."""
        return self.toks[i].decode("utf-8", "replace")

    def name(self, i: int) -> str:
        """Token ``i`` as a file name (any bytes, as the file system takes them)."""
        import os

        return os.fsdecode(self.toks[i])
