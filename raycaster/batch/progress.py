"""The batch's progress on stderr: on a terminal one line rewritten in place (views
done, views a second, time left), otherwise nothing until the one summary line."""
from __future__ import annotations

import sys
import time


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


class Progress:
    """Counts the views written of ``todo`` (``already`` were done before this run)."""

    def __init__(self, todo: int, already: int, scenes: int, out: str, stream=None, live: bool | None = None):
        self.todo, self.already, self.scenes, self.out = todo, already, scenes, out
        self.stream = stream or sys.stderr
        self.live = self.stream.isatty() if live is None else live
        self.done = 0
        self.start = time.perf_counter()
        self._shown = 0.0

    def rate(self) -> float:
        elapsed = time.perf_counter() - self.start
        return self.done / elapsed if elapsed > 0 else 0.0

    def add(self, n: int) -> None:
        self.done += n
        now = time.perf_counter()
        if self.live and (now - self._shown > 0.2 or self.done == self.todo):
            self._shown = now
            rate = self.rate()
            left = _clock((self.todo - self.done) / rate) if rate > 0 else "?"
            self.stream.write(f"\rraycast: {self.done}/{self.todo} views, {rate:.1f} views/s, {left} left ")
            self.stream.flush()

    def finish(self) -> None:
        if self.live and self.done:
            self.stream.write("\n")
        elapsed = time.perf_counter() - self.start
        before = f"; {self.already} were done already" if self.already else ""
        self.stream.write(f"raycast: {self.done} views of {self.scenes} scenes written to {self.out} in "
                          f"{elapsed:.1f} s ({self.rate():.1f} views/s){before}\n")
        self.stream.flush()
