"""Observed wound curves for a fit: a CSV file, or arrays, checked before anything runs.

A data file has a header and one row per observation: a `t` column, a `perimeter` and/or an
`area` column, optionally `curve` (several wounds or replicates, fitted jointly with shared
parameters) and `sigma` (the standard deviation of each observation; one per row, for every
measured column), in any order; other columns are ignored. Every problem is one
`vmjax.DataError` naming the file, the line and the column.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass, field

import numpy as np

from .._domains import ArgumentError, DataError

#: The wound measures a curve may hold.
MEASURES = ("perimeter", "area")
#: The largest magnitude of a value (and the smallest sigma): beyond it the squares of the
#: residuals overflow float64.
MAGNITUDE = 1e100


@dataclass(frozen=True)
class FitData:
    """Observed wound curves (host numpy; build with `load_data` or `FitData.from_arrays`).

    **Fields:**

    - `t`: `(n,)` observation times (the data's unit).
    - `values`: `{"perimeter": (n,), "area": (n,)}`, the measured columns (one or both).
    - `curve`: `(n,)` int, which curve each observation belongs to; `curve_names` its labels.
    - `sigma`: `(n,)` standard deviations, or `None` (then the fit estimates one common scale).
    - `source`: where the data came from (a path, or "arrays"), for messages.
    """

    t: np.ndarray
    values: dict
    curve: np.ndarray
    curve_names: tuple
    sigma: np.ndarray | None = None
    source: str = "arrays"
    lines: np.ndarray | None = field(default=None, repr=False)  # file line of each row

    @property
    def n(self) -> int:
        """Number of observations (rows)."""
        return int(self.t.size)

    @property
    def n_residuals(self) -> int:
        return self.n * len(self.values)

    @classmethod
    def from_arrays(cls, t, *, perimeter=None, area=None, curve=None, sigma=None) -> FitData:
        """Curves from arrays (checked as a file would be; `curve` may be names or ints)."""
        t = _column("t", t)
        values = {}
        for name, v in (("perimeter", perimeter), ("area", area)):
            if v is not None:
                values[name] = _column(name, v)
        labels = np.zeros(t.size, dtype=object) if curve is None else np.asarray(curve, object)
        names, index = np.unique(labels.astype(str).reshape(-1), return_inverse=True)
        sig = None if sigma is None else _column("sigma", sigma)
        names = tuple(str(n) for n in names)
        data = cls(t, values, index.astype(np.int64), names, sig, "arrays", None)
        _check(data)
        return data

    def window(self, t_start: float | None = None, t_end: float | None = None) -> FitData:
        """The observations with `t_start <= t <= t_end`.

        **Raises:** `vmjax.ArgumentError` naming `t_start` or `t_end` when none is left."""
        keep = np.ones(self.n, dtype=bool)
        if t_start is not None:
            keep &= self.t >= t_start
        if t_end is not None:
            keep &= self.t <= t_end
        if not keep.any():
            span = f"the data span t = {self.t.min():g} to {self.t.max():g} in {self.source}"
            if t_start is not None and t_start > self.t.max():
                raise ArgumentError("t_start", t_start, f"is after every observation ({span})")
            if t_end is not None and t_end < self.t.min():
                raise ArgumentError("t_end", t_end, f"is before every observation ({span})")
            raise ArgumentError(
                "t_start", t_start, f"to t_end = {t_end}: no observation in the window ({span})"
            )
        return FitData(
            self.t[keep],
            {k: v[keep] for k, v in self.values.items()},
            self.curve[keep],
            self.curve_names,
            None if self.sigma is None else self.sigma[keep],
            self.source,
            None if self.lines is None else self.lines[keep],
        )


def _column(name: str, values) -> np.ndarray:
    try:
        return np.asarray(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise DataError(f"arrays, column {name!r}: not an array of numbers") from None


def row_location(data: FitData, i: int, column: str | None = None) -> str:
    """Where row `i` (and `column`) of `data` is, for messages: the file and line, or the row."""
    where = data.source
    if data.lines is not None:
        where += f", line {int(data.lines[i])}"
    elif data.source == "arrays":
        where += f", row {i}"
    if column:
        where += f", column {column!r}"
    return where


def _check(data: FitData) -> None:
    if data.n == 0:
        raise DataError(f"{data.source}: no observations")
    if not data.values:
        raise DataError(f"{data.source}: needs a 'perimeter' or an 'area' column")
    columns = [("t", data.t), *data.values.items()]
    if data.sigma is not None:
        columns.append(("sigma", data.sigma))
    if data.curve.shape != data.t.shape:
        raise DataError(f"{data.source}: column 'curve' has {data.curve.size} values, t {data.n}")
    for name, col in columns:
        if col.shape != data.t.shape:
            raise DataError(f"{data.source}: column {name!r} has {col.size} values, t {data.n}")
        bad = np.flatnonzero(~np.isfinite(col))
        if bad.size:
            raise DataError(
                f"{row_location(data, bad[0], name)}: {col[bad[0]]} is not a finite number"
            )
        negative = np.flatnonzero(col < 0) if name != "t" else np.zeros(0, int)
        if negative.size:
            i = negative[0]
            raise DataError(f"{row_location(data, i, name)}: {col[i]:g} is negative (a size)")
        huge = np.flatnonzero(np.abs(col) > MAGNITUDE)
        if huge.size:
            i = huge[0]
            raise DataError(
                f"{row_location(data, i, name)}: {col[i]:g} is too large to compute with (beyond "
                f"{MAGNITUDE:g}): give the column in another unit"
            )
    if data.sigma is not None and np.any(data.sigma < 1 / MAGNITUDE):
        i = int(np.flatnonzero(data.sigma < 1 / MAGNITUDE)[0])
        what = "must be > 0" if data.sigma[i] <= 0 else f"is too small (below {1 / MAGNITUDE:g})"
        raise DataError(f"{row_location(data, i, 'sigma')}: {what}, got {data.sigma[i]:g}")
    # Times within each curve (rows of a curve in file order, curves one after the other).
    order = np.argsort(data.curve, kind="stable")
    same = data.curve[order][1:] == data.curve[order][:-1]
    back = np.flatnonzero(same & (np.diff(data.t[order]) <= 0))
    if back.size:
        j, prev = order[back[0] + 1], order[back[0]]
        what = "repeats" if data.t[j] == data.t[prev] else "goes back"
        label = data.curve_names[data.curve[j]]
        curve = f" of curve {label!r}" if len(data.curve_names) > 1 else ""
        raise DataError(
            f"{row_location(data, j, 't')}: the time {what} (t = {data.t[j]:g}){curve}: times "
            "must increase within a curve"
        )


def curve_starts(curve: np.ndarray, t: np.ndarray) -> np.ndarray:
    """`(n,)` the row of each row's curve's first (earliest) observation."""
    curve, t = np.asarray(curve), np.asarray(t)
    order = np.lexsort((t, curve))  # by curve, then time
    labels, at = np.unique(curve[order], return_index=True)
    first = np.zeros(int(labels.max()) + 1 if labels.size else 0, dtype=np.int64)
    first[labels] = order[at]
    return first[curve]


def load_data(path: str | os.PathLike) -> FitData:
    """Read observed curves from a CSV file (columns `t`, `perimeter` and/or `area`, optional
    `curve` and `sigma`).

    **Raises:** `OSError` if it cannot be read; `vmjax.DataError` naming the file, line and column
    of the first problem (a missing column, a value that is not a finite number, a negative
    size, times that do not increase within a curve).
    """
    path = os.fspath(path)
    with open(path, newline="", encoding="utf-8", errors="strict") as f:
        try:
            text = f.read()
        except UnicodeDecodeError:
            raise DataError(f"{path}: not a text (CSV) file") from None
    lines = [ln for ln in text.splitlines()]
    rows = list(csv.reader(lines))
    header_at = next((i for i, r in enumerate(rows) if any(c.strip() for c in r)), None)
    if header_at is None:
        raise DataError(f"{path}: empty file (expected a header line with t, perimeter or area)")
    header = [c.strip().lower() for c in rows[header_at]]
    if "t" not in header:
        raise DataError(f"{path}, line {header_at + 1}: no column 't' (the header is {header})")
    present = [m for m in MEASURES if m in header]
    if not present:
        raise DataError(f"{path}, line {header_at + 1}: needs a 'perimeter' or an 'area' column")
    wanted = ["t", *present] + [c for c in ("sigma",) if c in header]
    cols: dict[str, list[float]] = {c: [] for c in wanted}
    curve, line_no = [], []
    for i in range(header_at + 1, len(rows)):
        rec = rows[i]
        if not any(c.strip() for c in rec):
            continue
        if len(rec) != len(header):
            raise DataError(
                f"{path}, line {i + 1}: {len(rec)} fields, the header has {len(header)}"
            )
        for c in wanted:
            s = rec[header.index(c)].strip()
            try:
                v = float(s)
            except ValueError:
                raise DataError(
                    f"{path}, line {i + 1}, column {c!r}: {s!r} is not a number"
                ) from None
            if not math.isfinite(v):
                raise DataError(f"{path}, line {i + 1}, column {c!r}: {s} is not a finite number")
            cols[c].append(v)
        curve.append(rec[header.index("curve")].strip() if "curve" in header else "")
        line_no.append(i + 1)
    if not line_no:
        raise DataError(f"{path}: no observations after the header")
    names, index = np.unique(np.array(curve, dtype=str), return_inverse=True)
    data = FitData(
        t=np.array(cols["t"]),
        values={m: np.array(cols[m]) for m in present},
        curve=index.astype(np.int64),
        curve_names=tuple(str(n) for n in names),
        sigma=np.array(cols["sigma"]) if "sigma" in cols else None,
        source=path,
        lines=np.array(line_no),
    )
    _check(data)
    return data
