"""The one table printer of the benchmark and the stability checks: a title, column
names and rows of values, printed aligned (numbers right-aligned, the first column
left-aligned) and written as CSV."""
from __future__ import annotations

import csv
import io
import math
import os
import sys
from dataclasses import dataclass, field


@dataclass
class Table:
    """One printed table (and CSV file): a title, column names, rows of values, and
    notes printed under it."""

    name: str
    title: str
    columns: list[str]
    rows: list[list] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @classmethod
    def from_rows(cls, name: str, title: str, rows: list[dict], columns: list[str] | None = None) -> Table:
        """A table of row dicts; the columns are ``columns`` or the first row's keys."""
        cols = list(columns if columns is not None else (rows[0].keys() if rows else []))
        return cls(name, title, cols, [[r.get(c) for c in cols] for r in rows])

    def add(self, *values) -> None:
        self.rows.append(list(values))

    def print(self, file=None) -> None:
        file = file or sys.stdout
        cells = [[fmt(v) for v in r] for r in self.rows]
        widths = [max([len(c)] + [len(r[k]) for r in cells]) for k, c in enumerate(self.columns)]

        def line(values):
            cells = zip(values, widths, strict=False)  # a row's extra cells (beyond the columns) are not shown
            return "  ".join(v.rjust(w) if k else v.ljust(w) for k, (v, w) in enumerate(cells))

        print(line(self.columns).rstrip(), file=file)
        for r in cells:
            print(line(r).rstrip(), file=file)
        for n in self.notes:
            print(n, file=file)

    def write_csv(self, folder: str) -> str:
        from ..images import write_file  # whole or not at all: an old file stays intact on failure

        path = os.path.join(folder, f"{self.name}.csv")
        text = io.StringIO(newline="")
        w = csv.writer(text)
        w.writerow(self.columns)
        w.writerows(self.rows)
        write_file(path, lambda fh: fh.write(text.getvalue().encode("utf-8")))
        return path


def fmt(v) -> str:
    """A cell: ``-`` for None, thousands separated, about three significant digits."""
    if v is None:
        return "-"
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        if v == 0:
            return "0"
        a = abs(v)
        if a >= 1000:
            return f"{v:,.0f}"
        if a >= 100:
            return f"{v:.1f}"
        if a >= 0.01:
            return f"{v:.3g}"
        return f"{v:.2e}"
    if isinstance(v, int) and not isinstance(v, bool):
        return f"{v:,}"
    return str(v)
