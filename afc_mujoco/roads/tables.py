"""Roads from a table: a CSV file of t [s], z_r [m] through a rest-to-rest quintic spline."""

from __future__ import annotations

import csv
import io
import math
from dataclasses import MISSING, dataclass
from typing import Any

import numpy as np

from .base import Array, Road, RoadError, _param, _private, register_road

__all__ = ["CsvRoad", "MAX_FILE_BYTES", "MAX_ROWS", "MAX_FIELD"]

#: Largest road file [bytes], rows and field [characters]: a road of a million
#: samples (an hour at 1 kHz with room to spare) is ~30 MB.
MAX_FILE_BYTES = 64 << 20
MAX_ROWS = 2_000_000
MAX_FIELD = 100


def _rest_spline(tau: Array, z: Array) -> tuple["BSpline", "BSpline", "BSpline"]:
    """Quintic interpolating spline with ż = z̈ = 0 at both ends, and its two derivatives.

    Quintic, not cubic: a cubic spline can clamp only ż at an end, so z̈ would jump
    where the road starts and ends; with both held at 0 the road is C² throughout.
    """
    from scipy.interpolate import make_interp_spline   # (here: scipy.interpolate costs 0.4 s to import)
    rest = [(1, 0.0), (2, 0.0)]
    spline = make_interp_spline(tau, z, k=5, bc_type=(rest, rest))
    return spline, spline.derivative(1), spline.derivative(2)


def _spline_eval(splines, tau: Array, end: float, hold: float):
    """Evaluate a rest-to-rest spline on [0, end]; zero before, ``hold`` [m] after."""
    spline, d1, d2 = splines
    x = np.clip(tau, 0.0, end)
    z, zd, zdd = spline(x), d1(x), d2(x)
    inside = (tau >= 0.0) & (tau <= end)
    z = np.where(tau < 0.0, 0.0, np.where(tau > end, hold, z))
    return z, np.where(inside, zd, 0.0), np.where(inside, zdd, 0.0)


@register_road("csv")
@dataclass(frozen=True)
class CsvRoad(Road):
    """Road read from a CSV file with columns ``t`` [s] and ``z_r`` [m].

    UTF-8 (a byte-order mark is allowed).  Lines starting with '#' are comments;
    the first other line is the header; further columns named in the header are
    ignored, and every row has exactly the header's number of fields.  Rows closer
    in time than the spline can resolve (``t = 1e-300`` after ``t = 0``) are
    refused naming their line.  Interpolated by a quintic spline through every
    row with ż = z̈ = 0 at the first and last row (``make_interp_spline(k=5)``), so
    z, ż, z̈ are the spline's and the road is C² where it starts and ends; z is
    held at its last value after the file ends.  The file's first z_r must be 0
    (the rig starts at equilibrium).  The road is zero before ``start`` plus the
    file's first t.  A relative path is taken from the current directory (the
    scenario layer resolves it against the scenario's folder).
    """

    path: str = _param(MISSING, "", "CSV file with columns t [s], z_r [m]", type_="path")
    start: float = _param(0.0, "s", "time shift added to the file's t", low=0.0)
    _splines: Any = _private()
    _t0: float = _private()
    _end: float = _private()
    _hold: float = _private()

    def _validate(self):
        t, z, line_of = _read_csv(self.path)
        splines = _checked_spline(self.path, t, z, line_of)
        for name, value in [("_splines", splines), ("_t0", float(t[0])),
                            ("_end", float(t[-1] - t[0])), ("_hold", float(z[-1]))]:
            object.__setattr__(self, name, value)

    def _eval(self, t):
        return _spline_eval(self._splines, t - self.start - self._t0, self._end, self._hold)


def _checked_spline(path: str, t: Array, z: Array, line_of: list[int]):
    """The rest-to-rest spline through the rows, or a RoadError naming the file and the line of the
    closest pair of rows when it is not finite: rows a few orders of magnitude closer in time than
    the rest (``t = 1e-300`` after ``t = 0``) make the spline's system singular in floating point and
    its slope and curvature ~ dz/dt, dz/dt^2 overflow."""
    dt = np.diff(t)
    i = int(np.argmin(dt))
    where = (f"line {line_of[i + 1]}: t = {t[i + 1]:g} s is only {dt[i]:g} s after the previous row "
             f"(line {line_of[i]}, t = {t[i]:g} s)")
    try:
        with np.errstate(all="ignore"):
            splines = _rest_spline(t - t[0], z)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError):
        splines = None
    if splines is None or not all(np.all(np.isfinite(s.c)) for s in splines):
        raise RoadError(f"road 'csv': {path}: {where}; the interpolating spline through rows that close "
                        f"is not finite (its slope and curvature overflow): drop or merge those rows")
    return splines


def _read_csv(path: str) -> tuple[Array, Array, list[int]]:
    """Parse and check a road file: (t [s], z_r [m], the file's line of each row); every error names
    the file and the line.  UTF-8, with or without a byte-order mark; a row must have as many fields
    as the header (columns other than t and z_r are named in the header and ignored)."""
    def fail(msg: str) -> RoadError:
        return RoadError(f"road 'csv': {path}: {msg}")

    from ..tomlio import read_regular
    try:
        text = read_regular(path, MAX_FILE_BYTES, "road file").decode("utf-8-sig")  # a BOM is not the header
    except OSError as exc:
        raise fail(f"cannot read: {exc.strerror or exc}") from None
    except ValueError as exc:       # not a regular file, too large, not UTF-8
        raise fail(f"cannot read: {exc}") from None
    if text.count("\n") > MAX_ROWS:
        raise fail(f"more than {MAX_ROWS} lines, the limit of a road file")
    try:
        lines = list(enumerate(csv.reader(io.StringIO(text, newline="")), start=1))
    except csv.Error as exc:        # e.g. a field over the csv module's limit
        raise fail(f"not a CSV table: {exc}") from None
    long = next(((n, len(c)) for n, row in lines for c in row if len(c) > MAX_FIELD), None)
    if long is not None:
        raise fail(f"line {long[0]}: a field of {long[1]} characters; at most {MAX_FIELD}")
    lines = [(n, row) for n, row in lines if row and "".join(row).strip() and not row[0].lstrip().startswith("#")]
    if not lines:
        raise fail("empty file (need a header 't,z_r' and at least 2 rows)")
    header_line, header = lines[0]
    names = [h.strip() for h in header]
    missing = [c for c in ("t", "z_r") if c not in names]
    if missing:
        raise fail(f"line {header_line}: missing column(s) {', '.join(repr(c) for c in missing)}; "
                   f"the header has {names}")
    it, iz = names.index("t"), names.index("z_r")
    t, z, line_of = [], [], []
    for n, row in lines[1:]:
        if len(row) != len(names):   # a missing or an extra field: the row does not match the header
            more = "an extra field" if len(row) > len(names) else "a missing field"
            raise fail(f"line {n}: {len(row)} field(s), the header has {len(names)} ({', '.join(names)}): {more}")
        line_of.append(n)
        for col, idx, out in (("t", it, t), ("z_r", iz, z)):
            try:
                value = float(row[idx])
            except ValueError:
                raise fail(f"line {n}: {col} = {row[idx].strip()!r} is not a number") from None
            if not math.isfinite(value):
                raise fail(f"line {n}: {col} is {row[idx].strip()}")
            out.append(value)
        if len(t) >= 2 and t[-1] <= t[-2]:
            raise fail(f"line {n}: t = {t[-1]:g} s is not greater than the previous t = {t[-2]:g} s "
                       "(time must be strictly increasing)")
    if len(t) < 2:
        raise fail(f"{len(t)} data row(s); need at least 2")
    if abs(z[0]) > 1e-9:
        raise fail(f"line {lines[1][0]}: the first z_r is {z[0]:g} m; it must be 0 (the rig starts "
                   "at equilibrium on a level road) — subtract it from the column")
    return np.array(t), np.array(z), line_of
