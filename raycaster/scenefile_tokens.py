"""A scene file's tokens, all at once: found, converted to numbers and looked up as
command names by one compiled pass over the bytes (``raycaster.scanner``), without a
Python object per token; the text and the line of a token are worked out from its
offset only when a message needs them.

The rules (docs/scene-format.md, Grammar): tokens are separated by ASCII white space
(space, tab, line feed, carriage return, vertical tab, form feed); a token that begins
with ``#`` comments out the rest of its line; lines end at ``\\n``, ``\\r\\n`` or
``\\r`` and nowhere else (not at a vertical tab, form feed, ``\\x1c``–``\\x1e``,
``\\x85``, U+2028 or U+2029, where Python's ``str.splitlines`` would end one); a
UTF-8 byte-order mark at the start of the file is skipped. A number is a C decimal
number (``1``, ``-.5``, ``1e-3``, ``+2.``), correctly rounded (as ``float`` and
``strtod``); ``inf``, ``nan``, ``1_000`` and the like are not numbers.
"""
from __future__ import annotations

import os
import re

import numpy as np

from .scanner import POWERS, scan

BOM = b"\xef\xbb\xbf"
#: a token from its first byte: bytes.split()'s white space ends it
_TOKEN = re.compile(rb"[^\t\n\x0b\x0c\r ]+")
#: numbers the scanner leaves longer than this are converted one by one
_WIDE = 64


class Tokens:
    """The tokens of one file.

    ``starts`` (T,) int32 (int64 for a file of 2 GB or more): the byte offset of each
    token in ``data``; ``code`` (T,) int8: the index of each token in ``names`` where it is a command name, else −1;
    ``nums`` (T,) float64: each token's value where it is a number (±inf where it
    overflows), NaN where it is not one.
    """

    def __init__(self, data: bytes, names):
        self.data = data
        self.names = tuple(names)
        words = [x.encode() for x in self.names]
        width = max(map(len, words))
        table = np.zeros((len(words), width), np.uint8)
        for k, w in enumerate(words):
            table[k, :len(w)] = np.frombuffer(w, np.uint8)
        lengths = np.array([len(w) for w in words], np.int64)
        a = np.frombuffer(data, np.uint8)
        n = len(a)
        i = len(BOM) if data.startswith(BOM) else 0
        # The arrays are made for the tokens a file of numbers of a few digits holds and
        # grow (in place, by realloc) where it holds more; the pages never written are
        # never touched, and touching memory costs more than the scan here.
        cap = min((n - i) // 2 + 1, (n - i) // 6 + 4096)
        starts = np.empty(cap, np.int32 if n < 2**31 - 1 else np.int64)
        nums, code, slow = np.empty(cap), np.empty(cap, np.int8), np.empty(1024, np.int64)
        nt = ns = 0
        while True:
            i, nt, ns = scan(a, i, nt, ns, table, lengths, POWERS, starts, nums, code, slow)
            if i >= n:
                break
            if nt == len(starts):
                cap = min(2 * cap, nt + (n - i) // 2 + 1)
                for x in (starts, nums, code):
                    x.resize(cap, refcheck=False)
            if ns == len(slow):
                slow.resize(2 * ns, refcheck=False)
        for x in (starts, nums, code):
            x.resize(nt, refcheck=False)
        self.starts, self.nums, self.code = starts, nums, code
        self._breaks = None
        if ns:
            self._convert(slow[:ns])

    def _convert(self, idx: np.ndarray) -> None:
        """Convert the numbers ``idx`` the scanner left (long mantissas, large
        exponents): numpy's string conversion, correctly rounded, for those of up to
        ``_WIDE`` bytes, ``float`` for the rest."""
        lengths = self._lengths(idx)
        short = lengths <= _WIDE
        if short.any():
            rows = idx[short]
            width = int(lengths[short].max())
            a = np.frombuffer(self.data + bytes(width), np.uint8)
            cells = self.starts[rows, None].astype(np.int64) + np.arange(width)
            b = a[cells]
            b[np.arange(width) >= lengths[short, None]] = 0
            with np.errstate(over="ignore"):
                self.nums[rows] = b.view(f"S{width}").reshape(-1).astype(np.float64)
        for i in idx[~short]:
            self.nums[i] = float(self.raw(int(i)))

    def _lengths(self, idx: np.ndarray) -> np.ndarray:
        """The byte lengths of tokens ``idx`` (each ends at the white space after it)."""
        a = np.frombuffer(self.data, np.uint8)
        if len(idx) < 64:
            return np.array([self._end(int(i)) - int(self.starts[i]) for i in idx], np.int64)
        ws = np.flatnonzero(_WS[a])
        s = self.starts[idx].astype(np.int64)
        at = np.searchsorted(ws, s)
        ends = np.where(at < len(ws), ws[np.minimum(at, len(ws) - 1)], len(a))
        return ends - s

    def _end(self, i: int) -> int:
        return _TOKEN.match(self.data, int(self.starts[i])).end()

    def __len__(self) -> int:
        return len(self.starts)

    def line(self, i: int) -> int:
        """The line (from 1) of token ``i`` (the last token's past the end)."""
        if not len(self.starts):
            return 1
        if self._breaks is None:
            a = np.frombuffer(self.data, np.uint8)
            cr = a == 13
            lf = a == 10
            cr[:-1] &= ~lf[1:]  # the \r of \r\n is not a break of its own
            self._breaks = np.flatnonzero(lf | cr)
        s = self.starts[min(i, len(self.starts) - 1)]
        return int(np.searchsorted(self._breaks, s, side="right")) + 1

    def raw(self, i: int) -> bytes:
        """Token ``i``'s bytes."""
        s = int(self.starts[i])
        return self.data[s:self._end(i)]

    def is_zero(self, idx: np.ndarray) -> np.ndarray:
        """Whether each token of ``idx`` is the one character ``0``."""
        a = np.frombuffer(self.data + b" ", np.uint8)
        s = self.starts[idx].astype(np.int64)
        return (a[s] == 48) & _WS[a[s + 1]]

    def text(self, i: int) -> str:
        """Token ``i`` as text for a message (undecodable bytes replaced)."""
        return self.raw(i).decode("utf-8", "replace")

    def name(self, i: int) -> str:
        """Token ``i`` as a file name (any bytes, as the file system takes them)."""
        return os.fsdecode(self.raw(i))


#: bytes.split()'s white space
_WS = np.zeros(256, bool)
_WS[[9, 10, 11, 12, 13, 32]] = True


def _grown(x: np.ndarray, cap: int) -> np.ndarray:
    out = np.empty(cap, x.dtype)
    out[:len(x)] = x
    return out
