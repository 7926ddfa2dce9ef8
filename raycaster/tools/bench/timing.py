"""Timing and memory: medians of repeats, contenders called in turn in each round and
their ratios taken per round, the peak resident memory of a block."""
from __future__ import annotations

import os
import threading
import time

import numpy as np


def median_time(fn, repeats: int, warmup: bool = True) -> float:
    """Median wall time of ``fn()`` in seconds over ``repeats`` calls (after one
    untimed call unless ``warmup`` is False)."""
    if warmup:
        fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def rounds(contenders: dict, repeats: int) -> dict[str, list[float]]:
    """Wall times of each contender over ``repeats`` rounds, each round calling every
    contender once in turn (after one untimed warm-up round)."""
    for fn in contenders.values():
        fn()
    times: dict[str, list[float]] = {k: [] for k in contenders}
    for _ in range(repeats):
        for name, fn in contenders.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return times


def ratio(times: dict[str, list[float]], a: str, b: str) -> float:
    """Median over rounds of time(b) / time(a): how many times faster a is than b."""
    return float(np.median(np.asarray(times[b]) / np.asarray(times[a])))


class PeakRSS:
    """Peak resident memory of this process while the block runs, sampled from
    /proc/self/statm every 2 ms (None where /proc is absent); ``peak_mb`` is the
    peak above the resident size at entry."""

    def __init__(self):
        self.peak_mb: float | None = None

    @staticmethod
    def _rss() -> int | None:
        try:
            with open("/proc/self/statm") as fh:
                return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
        except (OSError, ValueError):
            return None

    def __enter__(self):
        self._base = self._rss()
        self._peak = self._base
        self._stop = threading.Event()
        if self._base is not None:
            self._thread = threading.Thread(target=self._sample, daemon=True)
            self._thread.start()
        return self

    def _sample(self):
        while not self._stop.wait(0.002):
            r = self._rss()
            if r is not None and r > self._peak:
                self._peak = r

    def __exit__(self, *exc):
        self._stop.set()
        if self._base is not None:
            self._thread.join()
            r = self._rss()
            self._peak = max(self._peak, r or 0)
            self.peak_mb = (self._peak - self._base) / 2 ** 20
