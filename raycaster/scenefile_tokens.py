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

from . import limits as L
from .scanner import POWERS, ZERO, scan

BOM = b"\xef\xbb\xbf"
#: white space, a comment, or a token, from where the last ended
_PIECE = re.compile(rb"[\t\n\x0b\x0c\r ]+|#[^\n\r]*|[^\t\n\x0b\x0c\r ]+")
_TOKEN = re.compile(rb"[^\t\n\x0b\x0c\r ]+")
#: numbers the scanner leaves longer than this are converted one by one
_WIDE = 64


#: files of fewer bytes are scanned by ``scan``'s Python code (a few milliseconds)
INTERPRETED_BYTES = 16 * 1024


class Tokens:
    """The tokens of one file.

    ``code`` (T,) int8: the index of each token in ``names`` where it is a command
    name, else −1 (−2 for the token ``0``); ``nums`` (T,) float64: each token's value
    where it is a number (±inf where it overflows), NaN where it is not one; ``odd``
    (increasing) the tokens that are not numbers 0 or of a magnitude in
    [``limits.MIN_MAGNITUDE``, ``limits.MAX_COORDINATE``] (every command name among
    them), ``odd_at`` their byte offsets in ``data``.
    """

    def __init__(self, data: bytes, names):
        self.data = data
        self.names = tuple(names)
        words = [x.encode() for x in self.names]
        table = np.zeros((len(words), max(map(len, words))), np.uint8)
        for k, w in enumerate(words):
            table[k, :len(w)] = np.frombuffer(w, np.uint8)
        lengths = np.array([len(w) for w in words], np.int64)
        a = np.frombuffer(data, np.uint8)
        n = len(a)
        self.first = i = len(BOM) if data.startswith(BOM) else 0
        # The arrays are made for the tokens a file of numbers of a few digits holds and
        # grow (in place, by realloc) where it holds more; the pages never written are
        # never touched, and touching memory costs more than the scan here.
        cap = min((n - i) // 2 + 1, (n - i) // 6 + 4096)
        nums, code = np.empty(cap), np.empty(cap, np.int8)
        slow, odd, odd_at = np.empty(1024, np.int64), np.empty(cap // 8 + 1024, np.int64), np.empty(cap // 8 + 1024,
                                                                                                      np.int64)
        nt = ns = no = 0
        # a small file by the scanner's own Python code, over the bytes as Python ints:
        # the same steps and values, in milliseconds, where compiling the scanner on a
        # first run takes a second or more
        fn, src = (scan.py_func, data) if n < INTERPRETED_BYTES else (scan, a)
        while True:
            i, nt, ns, no = fn(src, i, nt, ns, no, table, lengths, POWERS, L.MIN_MAGNITUDE, L.MAX_COORDINATE,
                               nums, code, slow, odd, odd_at)
            if i >= n:
                break
            if nt == len(nums):
                cap = min(2 * cap, nt + (n - i) // 2 + 1)
                for x in (nums, code):
                    x.resize(cap, refcheck=False)
            if ns == len(slow):
                slow.resize(2 * ns, refcheck=False)
            if no == len(odd):
                for x in (odd, odd_at):
                    x.resize(2 * no, refcheck=False)
        for x in (nums, code):
            x.resize(nt, refcheck=False)
        for x in (odd, odd_at):
            x.resize(no, refcheck=False)
        self.nums, self.code, self.odd, self.odd_at = nums, code, odd, odd_at
        self._breaks = None
        if ns:
            self._convert(slow[:ns])

    def _convert(self, idx: np.ndarray) -> None:
        """Convert the numbers ``idx`` the scanner left (long mantissas, large
        exponents; all of them in ``odd``): numpy's string conversion, correctly
        rounded, for those of up to ``_WIDE`` bytes, ``float`` for the rest; then
        ``odd`` keeps those out of range."""
        starts = self.odd_at[np.searchsorted(self.odd, idx)]
        ends = np.array([_TOKEN.match(self.data, int(s)).end() for s in starts], np.int64) if len(idx) < 64 else \
            self._ends(starts)
        lengths = ends - starts
        short = lengths <= _WIDE
        if short.any():
            width = int(lengths[short].max())
            a = np.frombuffer(self.data, np.uint8)
            cells = np.minimum(starts[short, None] + np.arange(width), len(a) - 1)
            b = a[cells]
            b[np.arange(width) >= lengths[short, None]] = 0
            with np.errstate(over="ignore"):
                self.nums[idx[short]] = b.view(f"S{width}").reshape(-1).astype(np.float64)
        for k in np.flatnonzero(~short):
            self.nums[idx[k]] = float(self.data[starts[k]:ends[k]])
        v = self.nums[self.odd]
        a = np.abs(v)
        keep = ~((v == 0) | ((a >= L.MIN_MAGNITUDE) & (a <= L.MAX_COORDINATE)))
        self.odd, self.odd_at = self.odd[keep], self.odd_at[keep]

    def _ends(self, starts: np.ndarray) -> np.ndarray:
        """Where each token beginning at ``starts`` ends (at the white space after it)."""
        a = np.frombuffer(self.data, np.uint8)
        ws = np.flatnonzero(_WS[a])
        at = np.searchsorted(ws, starts)
        return np.where(at < len(ws), ws[np.minimum(at, len(ws) - 1)], len(a))

    def drop_numbers(self) -> None:
        """Free ``nums`` and ``code`` once the file is read: the lines and text of its
        tokens (what messages need) come from ``data`` and the odd tokens alone."""
        self._count = len(self.nums)
        self.nums = self.code = None

    def __len__(self) -> int:
        return len(self.nums) if self.nums is not None else self._count

    def offset(self, i: int) -> int:
        """The byte offset of token ``i``: listed where it is odd, else found by
        stepping over the tokens from the odd one before it."""
        k = int(np.searchsorted(self.odd, i, side="right")) - 1
        if k >= 0 and self.odd[k] == i:
            return int(self.odd_at[k])
        j, at = (int(self.odd[k]), int(self.odd_at[k])) if k >= 0 else (0, self.first)
        for m in _PIECE.finditer(self.data, at):
            if m.group()[0] in b"\t\n\x0b\x0c\r #":  # white space, or a comment (only a token's start gets here)
                continue
            if j == i:
                return m.start()
            j += 1
        raise IndexError(f"no token {i}")

    def line(self, i: int) -> int:
        """The line (from 1) of token ``i`` (the last token's past the end)."""
        if not len(self):
            return 1
        if self._breaks is None:
            a = np.frombuffer(self.data, np.uint8)
            cr = a == 13
            lf = a == 10
            cr[:-1] &= ~lf[1:]  # the \r of \r\n is not a break of its own
            self._breaks = np.flatnonzero(lf | cr)
        s = self.offset(min(i, len(self) - 1))
        return int(np.searchsorted(self._breaks, s, side="right")) + 1

    def raw(self, i: int) -> bytes:
        """Token ``i``'s bytes."""
        s = self.offset(i)
        return self.data[s:_TOKEN.match(self.data, s).end()]

    def is_zero(self, idx: np.ndarray) -> np.ndarray:
        """Whether each token of ``idx`` is the one character ``0``."""
        return self.code[idx] == ZERO

    def text(self, i: int) -> str:
        """Token ``i`` as text for a message (undecodable bytes replaced)."""
        return self.raw(i).decode("utf-8", "replace")

    def name(self, i: int) -> str:
        """Token ``i`` as a file name (any bytes, as the file system takes them)."""
        return os.fsdecode(self.raw(i))


#: bytes.split()'s white space
_WS = np.zeros(256, bool)
_WS[[9, 10, 11, 12, 13, 32]] = True
