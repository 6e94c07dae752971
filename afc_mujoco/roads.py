"""Road profiles z_r(t) for the rig's road piston: displacement, velocity, acceleration.

A road is a named *kind* (a frozen dataclass of its parameters) that maps times
``t`` [s] to ``(z, zd, zdd)``: road displacement [m], velocity [m/s] and
acceleration [m/s²], arrays of the shape of ``t``.  The rig prescribes all three
to the road piston every physics step, so they are analytically consistent — zd
is the exact derivative of z and zdd of zd — not finite differences.

Every kind is exactly zero before its ``start`` time [s]: the rig starts at its
loaded static equilibrium with the road at z_r = 0.

Edges (steps, bumps, the square wave, potholes) and amplitude ramps use the
quintic smoothstep ``S(s) = 10 s³ − 15 s⁴ + 6 s⁵`` over the stated rise time:
S, S' and S'' are continuous with S' = S'' = 0 at both ends, so z, ż and z̈ are
continuous (C²).  A raised cosine would be only C¹ (z̈ jumps at the edge ends).
Peak values of an edge of height h and rise time T: ż = 1.875 h/T,
|z̈| = 5.774 h/T².

Defaults are the seed's road profiles where the seed gives them (chapter in each
field's doc); where it is silent (timings, rise times, the square/chirp/pothole
values) the default is a documented choice.

    >>> road = make_road("step", {"height": 0.06}, seed=None)
    >>> z, zd, zdd = road(np.linspace(0.0, 2.0, 201))
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import MISSING, dataclass, field, fields
from functools import lru_cache
from typing import Any, ClassVar, Mapping

import numpy as np
from scipy.fft import irfft, next_fast_len
from scipy.interpolate import BSpline, PPoly, make_interp_spline

from .assets import data_dir

__all__ = [
    "ROAD_KINDS", "Road", "RoadError", "make_road", "describe", "iso8608_classes", "smoothstep5",
    "Bump", "Step", "ThreeBumps", "BangBang", "Pothole", "Sine", "Square", "Chirp", "CsvRoad", "Iso8608",
]

Array = np.ndarray


class RoadError(ValueError):
    """A bad road kind, parameter or road file; the message names it."""


# --------------------------------------------------------------------------- helpers


def smoothstep5(s: Array) -> tuple[Array, Array, Array]:
    """Quintic smoothstep S(s) clipped to [0, 1] and its first two derivatives in s."""
    s = np.clip(s, 0.0, 1.0)
    s2 = s * s
    S = s2 * s * (10.0 + s * (-15.0 + 6.0 * s))
    dS = 30.0 * s2 * (1.0 - s) ** 2
    ddS = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s)
    return S, dS, ddS


def _edges(t: Array, edges: list[tuple[float, float, float]]) -> tuple[Array, Array, Array]:
    """Sum of smooth edges (t0 [s], rise time [s], height change [m])."""
    z = np.zeros_like(t)
    zd = np.zeros_like(t)
    zdd = np.zeros_like(t)
    for t0, T, h in edges:
        S, dS, ddS = smoothstep5((t - t0) / T)
        z += h * S
        zd += (h / T) * dS
        zdd += (h / (T * T)) * ddS
    return z, zd, zdd


def _envelope(tau: Array, ramp: float, length: float | None = None) -> tuple[Array, Array, Array]:
    """Amplitude ramp 0 → 1 over ``ramp`` [s] from tau = 0 (and back to 0 over the
    last ``ramp`` before ``length`` when given): e, de/dtau, d²e/dtau²."""
    a, da, dda = smoothstep5(tau / ramp)
    da, dda = da / ramp, dda / ramp**2
    if length is None:
        return a, da, dda
    b, db, ddb = smoothstep5((length - tau) / ramp)
    db, ddb = -db / ramp, ddb / ramp**2
    return a * b, da * b + a * db, dda * b + 2.0 * da * db + a * ddb


def _modulated(A: float, env, phase, dphase, ddphase) -> tuple[Array, Array, Array]:
    """z = A e(t) sin φ(t) and its exact time derivatives."""
    e, de, dde = env
    s, c = np.sin(phase), np.cos(phase)
    z = A * e * s
    zd = A * (de * s + e * dphase * c)
    zdd = A * (dde * s + 2.0 * de * dphase * c + e * (ddphase * c - dphase**2 * s))
    return z, zd, zdd


def _param(default: Any, unit: str, doc: str, *, low: float | None = None,
           strict: bool = False, type_: str = "float") -> Any:
    """A road parameter: default, SI unit, doc, lower bound (``strict``: > low)."""
    meta = {"unit": unit, "doc": doc, "low": low, "strict": strict, "type": type_}
    if isinstance(default, (list, tuple)):
        return field(default=tuple(default), metadata=meta)
    return field(default=default, metadata=meta)


def _private() -> Any:
    return field(init=False, repr=False, compare=False, default=None)


def _is_real(x: Any) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_))


class Road:
    """Base of every road kind: validated parameters, ``__call__(t) -> (z, zd, zdd)``."""

    kind: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for f in fields(self):
            if "type" in f.metadata:
                object.__setattr__(self, f.name, self._checked(f, getattr(self, f.name)))
        self._validate()

    def _fail(self, msg: str) -> RoadError:
        return RoadError(f"road {self.kind!r}: {msg}")

    def _checked(self, f, value: Any) -> Any:
        meta = f.metadata
        unit = f" [{meta['unit']}]" if meta["unit"] else ""
        kind = meta["type"]
        if kind == "path" and isinstance(value, os.PathLike):
            value = os.fspath(value)
        if kind in ("str", "path"):
            if not isinstance(value, str):
                raise self._fail(f"{f.name} must be a string, got {value!r}")
            return value
        if kind == "int":
            if not (_is_real(value) and float(value).is_integer()):
                raise self._fail(f"{f.name} must be an integer, got {value!r}")
            return int(value)
        if kind == "float?" and value is None:
            return None
        if kind == "floats":
            if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) == 0:
                raise self._fail(f"{f.name} must be a non-empty list of numbers{unit}, got {value!r}")
            return tuple(self._number(f.name, v, unit, meta) for v in value)
        return self._number(f.name, value, unit, meta)

    def _number(self, name: str, value: Any, unit: str, meta: Mapping) -> float:
        if not _is_real(value) or not math.isfinite(float(value)):
            raise self._fail(f"{name} must be a finite number{unit}, got {value!r}")
        value = float(value)
        low = meta["low"]
        if low is not None and (value <= low if meta["strict"] else value < low):
            op = ">" if meta["strict"] else ">="
            raise self._fail(f"{name} must be {op} {low:g}{unit}, got {value:g}")
        return value

    def _validate(self) -> None:
        """Checks between parameters (override)."""

    def __call__(self, t: Array) -> tuple[Array, Array, Array]:
        t = np.asarray(t, dtype=float)
        return self._eval(t)

    def _eval(self, t: Array) -> tuple[Array, Array, Array]:
        raise NotImplementedError


ROAD_KINDS: dict[str, type[Road]] = {}


def _register(cls: type[Road]) -> type[Road]:
    ROAD_KINDS[cls.kind] = cls
    return cls


# --------------------------------------------------------------------------- edge kinds

_RISE_DOC = "duration of each smoothed edge (quintic smoothstep)"


@_register
@dataclass(frozen=True)
class Bump(Road):
    """Single bump (seed ch. 2, 4 cm): smooth rise, plateau, smooth fall."""

    kind: ClassVar[str] = "bump"
    height: float = _param(0.04, "m", "bump height (seed ch. 2: 4 cm)")
    start: float = _param(1.0, "s", "time the rise begins", low=0.0)
    rise_time: float = _param(0.05, "s", "rise duration (quintic smoothstep)", low=0.0, strict=True)
    plateau: float = _param(0.5, "s", "time at full height", low=0.0)
    fall_time: float = _param(0.05, "s", "fall duration (quintic smoothstep)", low=0.0, strict=True)

    def _eval(self, t):
        down = self.start + self.rise_time + self.plateau
        return _edges(t, [(self.start, self.rise_time, self.height),
                          (down, self.fall_time, -self.height)])


@_register
@dataclass(frozen=True)
class Step(Road):
    """Step to a constant height (seed ch. 5, 6 cm) with a smoothed edge."""

    kind: ClassVar[str] = "step"
    height: float = _param(0.06, "m", "step height (seed ch. 5: 6 cm)")
    start: float = _param(1.0, "s", "time the edge begins", low=0.0)
    rise_time: float = _param(0.05, "s", _RISE_DOC, low=0.0, strict=True)

    def _eval(self, t):
        return _edges(t, [(self.start, self.rise_time, self.height)])


@_register
@dataclass(frozen=True)
class ThreeBumps(Road):
    """A train of bumps (seed ch. 3: 2, 3 and 1 cm), one every ``spacing`` seconds."""

    kind: ClassVar[str] = "three_bumps"
    heights: tuple[float, ...] = _param((0.02, 0.03, 0.01), "m",
                                        "bump heights in order (seed ch. 3: 2, 3, 1 cm)", type_="floats")
    start: float = _param(1.0, "s", "time the first bump begins", low=0.0)
    spacing: float = _param(2.0, "s", "start-to-start time between bumps", low=0.0, strict=True)
    rise_time: float = _param(0.05, "s", _RISE_DOC, low=0.0, strict=True)
    plateau: float = _param(0.5, "s", "time at full height of each bump", low=0.0)

    def _validate(self):
        width = 2.0 * self.rise_time + self.plateau
        if self.spacing < width:
            raise self._fail(f"spacing must be >= 2*rise_time + plateau = {width:g} [s] "
                             f"so the bumps do not overlap, got {self.spacing:g}")

    def _eval(self, t):
        edges = []
        for i, h in enumerate(self.heights):
            t0 = self.start + i * self.spacing
            edges += [(t0, self.rise_time, h), (t0 + self.rise_time + self.plateau, self.rise_time, -h)]
        return _edges(t, edges)


@_register
@dataclass(frozen=True)
class BangBang(Road):
    """Bang-bang profile (seed ch. 6, ±8 cm): 0 → +amplitude, hold, → −amplitude, hold, → 0."""

    kind: ClassVar[str] = "bang_bang"
    amplitude: float = _param(0.08, "m", "level of each half (seed ch. 6: +8 and -8 cm)")
    start: float = _param(1.0, "s", "time the first edge begins", low=0.0)
    hold: float = _param(1.0, "s", "time at each level between edges", low=0.0)
    rise_time: float = _param(0.05, "s", _RISE_DOC, low=0.0, strict=True)

    def _eval(self, t):
        A, T = self.amplitude, self.rise_time
        t1 = self.start + T + self.hold
        t2 = t1 + T + self.hold
        return _edges(t, [(self.start, T, A), (t1, T, -2.0 * A), (t2, T, A)])


@_register
@dataclass(frozen=True)
class Pothole(Road):
    """A pothole of ``depth``: smooth drop, flat bottom, smooth climb; total time ``width``.

    Give either ``width`` [s] or both ``length`` [m] and ``speed`` [m/s]
    (width = length/speed); with neither, width = 0.12 s (0.6 m at 5 m/s).
    The seed mentions 'holes' without numbers; the defaults are a choice.
    """

    kind: ClassVar[str] = "pothole"
    depth: float = _param(0.03, "m", "depth below the road (positive = down)")
    start: float = _param(1.0, "s", "time the drop begins", low=0.0)
    width: float | None = _param(None, "s", "time over the hole (or give length and speed)",
                                 low=0.0, strict=True, type_="float?")
    length: float | None = _param(None, "m", "hole length along the road", low=0.0, strict=True, type_="float?")
    speed: float | None = _param(None, "m/s", "vehicle speed over the hole", low=0.0, strict=True, type_="float?")
    rise_time: float = _param(0.03, "s", "duration of the drop and of the climb", low=0.0, strict=True)
    _width: float = _private()

    def _validate(self):
        if self.width is not None and (self.length is not None or self.speed is not None):
            raise self._fail("give either width or length and speed, not both")
        if (self.length is None) != (self.speed is None):
            raise self._fail("length and speed must be given together")
        if self.width is not None:
            width = self.width
        elif self.length is not None:
            width = self.length / self.speed
        else:
            width = 0.12
        if width < 2.0 * self.rise_time:
            raise self._fail(f"the hole's width {width:g} [s] must be >= 2*rise_time = "
                             f"{2 * self.rise_time:g} [s]")
        object.__setattr__(self, "_width", width)

    def _eval(self, t):
        up = self.start + self._width - self.rise_time
        return _edges(t, [(self.start, self.rise_time, -self.depth), (up, self.rise_time, self.depth)])


# --------------------------------------------------------------------------- periodic kinds


@_register
@dataclass(frozen=True)
class Sine(Road):
    """Sinusoid A sin(2πf(t − start)) with its amplitude ramped in over ``ramp_time``.

    The seed's experiment (ch. 7) starts from rest; the ramp (quintic smoothstep
    of the amplitude) makes z, ż and z̈ zero at ``start`` so there is no velocity
    jump.  Default ramp 1 s (1.5 periods at 1.5 Hz); the seed's other case is
    0.8 Hz, 1.25 cm.
    """

    kind: ClassVar[str] = "sine"
    amplitude: float = _param(0.035, "m", "amplitude (seed ch. 7: 3.5 cm at 1.5 Hz, 1.25 cm at 0.8 Hz)")
    frequency: float = _param(1.5, "Hz", "frequency (seed ch. 7: 1.5 Hz or 0.8 Hz)", low=0.0, strict=True)
    start: float = _param(0.0, "s", "time the ramp-in begins", low=0.0)
    ramp_time: float = _param(1.0, "s", "amplitude ramp-in duration (quintic smoothstep)", low=0.0, strict=True)

    def _eval(self, t):
        tau = t - self.start
        w = 2.0 * math.pi * self.frequency
        z, zd, zdd = _modulated(self.amplitude, _envelope(tau, self.ramp_time), w * tau, w, 0.0)
        return _zero_before(tau, z, zd, zdd)


@_register
@dataclass(frozen=True)
class Square(Road):
    """Square wave between +amplitude and −amplitude with smoothed edges.

    The first half-period rises from 0 to +amplitude (the rig starts at rest),
    then every half-period an edge of 2·amplitude.  The seed (ch. 4) uses a square
    wave road without giving values; the defaults are a choice.
    """

    kind: ClassVar[str] = "square"
    amplitude: float = _param(0.02, "m", "half the peak-to-peak height")
    frequency: float = _param(0.5, "Hz", "frequency", low=0.0, strict=True)
    start: float = _param(0.0, "s", "time the first edge begins", low=0.0)
    rise_time: float = _param(0.05, "s", _RISE_DOC, low=0.0, strict=True)

    def _validate(self):
        half = 0.5 / self.frequency
        if self.rise_time > half:
            raise self._fail(f"rise_time must be <= half a period = {half:g} [s], got {self.rise_time:g}")

    def _eval(self, t):
        A, T, P = self.amplitude, self.rise_time, 1.0 / self.frequency
        tau = t - self.start
        k = np.floor(tau / P)
        u = tau - k * P
        first = k <= 0
        base = np.where(first, 0.0, -A)
        up = np.where(first, A, 2.0 * A)
        S1, dS1, ddS1 = smoothstep5(u / T)
        S2, dS2, ddS2 = smoothstep5((u - 0.5 * P) / T)
        z = base + up * S1 - 2.0 * A * S2
        zd = (up * dS1 - 2.0 * A * dS2) / T
        zdd = (up * ddS1 - 2.0 * A * ddS2) / (T * T)
        return _zero_before(tau, z, zd, zdd)


@_register
@dataclass(frozen=True)
class Chirp(Road):
    """Linear sweep from f0 to f1 over ``duration``, ramped in and out, zero afterwards.

    z = A e(τ) sin(2π(f0 τ + (f1 − f0) τ²/(2 duration))), τ = t − start, with the
    envelope e rising over the first and falling over the last ``ramp_time``.
    """

    kind: ClassVar[str] = "chirp"
    amplitude: float = _param(0.01, "m", "amplitude")
    f0: float = _param(0.5, "Hz", "start frequency", low=0.0)
    f1: float = _param(10.0, "Hz", "end frequency", low=0.0)
    duration: float = _param(20.0, "s", "sweep duration", low=0.0, strict=True)
    start: float = _param(0.0, "s", "time the sweep begins", low=0.0)
    ramp_time: float = _param(0.5, "s", "amplitude ramp at each end (quintic smoothstep)", low=0.0, strict=True)

    def _validate(self):
        if 2.0 * self.ramp_time > self.duration:
            raise self._fail(f"2*ramp_time must be <= duration = {self.duration:g} [s], got "
                             f"ramp_time {self.ramp_time:g}")

    def _eval(self, t):
        tau = t - self.start
        rate = (self.f1 - self.f0) / self.duration
        phase = 2.0 * math.pi * (self.f0 * tau + 0.5 * rate * tau * tau)
        dphase = 2.0 * math.pi * (self.f0 + rate * tau)
        env = _envelope(tau, self.ramp_time, self.duration)
        z, zd, zdd = _modulated(self.amplitude, env, phase, dphase, 2.0 * math.pi * rate)
        return _zero_before(tau, z, zd, zdd)


def _zero_before(tau: Array, z: Array, zd: Array, zdd: Array) -> tuple[Array, Array, Array]:
    after = tau >= 0.0
    return np.where(after, z, 0.0), np.where(after, zd, 0.0), np.where(after, zdd, 0.0)


# --------------------------------------------------------------------------- spline-backed kinds


def _rest_spline(tau: Array, z: Array) -> tuple[BSpline, BSpline, BSpline]:
    """Quintic interpolating spline with ż = z̈ = 0 at both ends, and its two derivatives.

    Quintic, not cubic: a cubic spline can clamp only ż at an end, so z̈ would jump
    where the road starts and ends; with both held at 0 the road is C² throughout.
    """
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


@_register
@dataclass(frozen=True)
class CsvRoad(Road):
    """Road read from a CSV file with columns ``t`` [s] and ``z_r`` [m].

    Lines starting with '#' are comments; the first other line is the header;
    further columns are ignored.  Interpolated by a quintic spline through every
    row with ż = z̈ = 0 at the first and last row (``make_interp_spline(k=5)``), so
    z, ż, z̈ are the spline's and the road is C² where it starts and ends; z is
    held at its last value after the file ends.  The file's first z_r must be 0
    (the rig starts at equilibrium).  The road is zero before ``start`` plus the
    file's first t.  A relative path is taken from the current directory (the
    scenario layer resolves it against the scenario's folder).
    """

    kind: ClassVar[str] = "csv"
    path: str = _param(MISSING, "", "CSV file with columns t [s], z_r [m]", type_="path")
    start: float = _param(0.0, "s", "time shift added to the file's t", low=0.0)
    _splines: Any = _private()
    _t0: float = _private()
    _end: float = _private()
    _hold: float = _private()

    def _validate(self):
        t, z = _read_csv(self.path)
        for name, value in [("_splines", _rest_spline(t - t[0], z)), ("_t0", float(t[0])),
                            ("_end", float(t[-1] - t[0])), ("_hold", float(z[-1]))]:
            object.__setattr__(self, name, value)

    def _eval(self, t):
        return _spline_eval(self._splines, t - self.start - self._t0, self._end, self._hold)


def _read_csv(path: str) -> tuple[Array, Array]:
    """Parse and check a road file; every error names the file and the line."""
    def fail(msg: str) -> RoadError:
        return RoadError(f"road 'csv': {path}: {msg}")

    try:
        with open(path, newline="", encoding="utf-8") as fh:
            lines = list(enumerate(csv.reader(fh), start=1))
    except (OSError, UnicodeDecodeError) as exc:
        raise fail(f"cannot read: {exc}") from exc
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
    t, z = [], []
    for n, row in lines[1:]:
        if len(row) < len(names):
            raise fail(f"line {n}: {len(row)} field(s), the header has {len(names)}")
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
    return np.array(t), np.array(z)


_N0 = 0.1  # ISO 8608 reference spatial frequency [cycles/m]


def iso8608_classes() -> dict[str, float]:
    """ISO 8608 road classes A–H → Gd(n0) [m³] at n0 = 0.1 cycles/m (data/iso8608_classes.csv)."""
    path = data_dir() / "iso8608_classes.csv"
    with open(path, encoding="utf-8") as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].startswith("#")]
    return {r[0].strip(): float(r[1]) for r in rows[1:]}


class _UniformQuintic:
    """Piecewise quintic on a uniform grid over one period [0, L): value and two derivatives.

    Evaluated by direct indexing and Horner's rule (no search).
    """

    def __init__(self, coeffs: Array, dx: float):
        self.c = np.ascontiguousarray(coeffs.T)  # (intervals, 6), highest power first
        self.dx = dx

    def __call__(self, x: Array) -> tuple[Array, Array, Array]:
        i = np.clip((x / self.dx).astype(np.intp), 0, len(self.c) - 1)
        u = x - i * self.dx
        c0, c1, c2, c3, c4, c5 = np.moveaxis(self.c[i], -1, 0)
        p = ((((c0 * u + c1) * u + c2) * u + c3) * u + c4) * u + c5
        dp = (((5.0 * c0 * u + 4.0 * c1) * u + 3.0 * c2) * u + 2.0 * c3) * u + c4
        ddp = ((20.0 * c0 * u + 12.0 * c1) * u + 6.0 * c2) * u + 2.0 * c3
        return p, dp, ddp


_POINTS_PER_WAVELENGTH = 16  # grid points per wavelength of the band's highest frequency


@lru_cache(maxsize=4)
def _iso8608_profile(gd_n0: float, length: float, k_lo: int, k_hi: int, seed: int):
    """Cosines n_k = k/L (k = k_lo..k_hi): frequencies, amplitudes, phases, and the periodic
    profile p(x) [m] as a :class:`_UniformQuintic`.

    Cached: every run of a scenario builds the same road.  The sum is exact on the
    FFT grid; the quintic spline through it is built on the grid padded with 64
    wrapped points each side, which makes it periodic to round-off (the end
    conditions' influence decays below 1e-20 across the pad).
    """
    k = np.arange(k_lo, k_hi + 1)
    n = k / length
    amp = np.sqrt(2.0 * gd_n0 * (n / _N0) ** -2.0 / length)
    phase = np.random.default_rng(seed).uniform(0.0, 2.0 * math.pi, k.size)
    m = next_fast_len(int(math.ceil(_POINTS_PER_WAVELENGTH * k_hi)))
    spec = np.zeros(m // 2 + 1, dtype=complex)
    spec[k] = 0.5 * m * amp * np.exp(1j * phase)
    z = irfft(spec, n=m)
    pad, dx = 64, length / m
    x = np.arange(-pad, m + pad + 1) * dx
    pp = PPoly.from_spline(make_interp_spline(x, np.concatenate([z[-pad:], z, z[:pad + 1]]), k=5))
    first = int(np.searchsorted(pp.x, -0.5 * dx))  # the interval starting at x = 0
    for a in (n, amp, phase):
        a.flags.writeable = False
    return n, amp, phase, _UniformQuintic(pp.c[:, first:first + m], dx)


@_register
@dataclass(frozen=True)
class Iso8608(Road):
    """Random road of an ISO 8608 class: a sum of cosines with random phases.

    z(x) = Σ_k a_k cos(2π n_k x + φ_k), x = speed·(t − start) [m], with n_k = k/L
    every multiple of 1/L (L = ``length``) in the band [n_min, n_max],
    a_k = sqrt(2 Gd(n_k) Δn), Δn = 1/L, Gd(n) = Gd(n0) (n/n0)^-2, n0 = 0.1
    cycles/m, and φ_k uniform in [0, 2π) from ``numpy.random.default_rng(seed)``.
    The one-sided PSD of the profile is Gd(n) over the band; the profile repeats
    every L metres.  Its amplitude is ramped in over ``ramp_time`` (quintic
    smoothstep), so the road starts from zero height and rest (a random-phase
    start biases short runs); with ``duration`` set it is ramped out over the last
    ``ramp_time`` before ``start + duration`` and zero afterwards, otherwise it
    goes on.  The profile does not depend on ``duration`` or ``speed``: a shorter
    run sees the first part of the same road.

    The profile is evaluated exactly by an inverse FFT on a grid of 16 points per
    wavelength of n_max and represented by the periodic quintic spline through
    it; z, ż, z̈ are that spline's times the envelope (product rule), so exactly
    consistent, and within 1.4e-8 (z), 1.2e-6 (ż), 4e-5 (z̈) of the ideal sum
    relative to its RMS (measured in tests/test_roads.py).
    """

    kind: ClassVar[str] = "iso8608"
    road_class: str = _param("C", "", "ISO 8608 class A–H (data/iso8608_classes.csv)", type_="str")
    speed: float = _param(20.0, "m/s", "vehicle speed", low=0.0, strict=True)
    start: float = _param(0.0, "s", "time the ramp-in begins", low=0.0)
    ramp_time: float = _param(1.0, "s", "amplitude ramp-in (and ramp-out) duration", low=0.0, strict=True)
    duration: float | None = _param(None, "s", "ramp out and end here after start (None: no end)",
                                    low=0.0, strict=True, type_="float?")
    length: float = _param(4000.0, "m", "period of the profile; frequency spacing 1/length", low=0.0, strict=True)
    n_min: float = _param(0.011, "cycles/m", "lowest spatial frequency", low=0.0, strict=True)
    n_max: float = _param(2.83, "cycles/m", "highest spatial frequency", low=0.0, strict=True)
    seed: int = _param(0, "", "seed of the random phases (numpy default_rng)", type_="int")
    _gd_n0: float = _private()
    _n: Any = _private()
    _amp: Any = _private()
    _phase: Any = _private()
    _profile: Any = _private()

    def _validate(self):
        classes = iso8608_classes()
        if self.road_class not in classes:
            raise self._fail(f"road_class must be one of {', '.join(classes)}, got {self.road_class!r}")
        if self.n_max <= self.n_min:
            raise self._fail(f"n_max ({self.n_max:g}) must be > n_min ({self.n_min:g}) [cycles/m]")
        if self.duration is not None and 2.0 * self.ramp_time > self.duration:
            raise self._fail(f"2*ramp_time ({2 * self.ramp_time:g} s) must be <= duration = {self.duration:g} [s]")
        L = self.length
        k_lo, k_hi = math.ceil(self.n_min * L - 1e-9), math.floor(self.n_max * L + 1e-9)
        if k_hi - k_lo < 1:
            raise self._fail(f"length {L:g} m resolves fewer than 2 frequencies in the band; make it longer")
        gd_n0 = classes[self.road_class]
        n, amp, phase, profile = _iso8608_profile(gd_n0, L, k_lo, k_hi, self.seed)
        for name, value in [("_gd_n0", gd_n0), ("_n", n), ("_amp", amp), ("_phase", phase), ("_profile", profile)]:
            object.__setattr__(self, name, value)

    def components(self) -> tuple[Array, Array, Array]:
        """The cosines: spatial frequency n_k [cycles/m], amplitude a_k [m], phase φ_k [rad]."""
        return self._n.copy(), self._amp.copy(), self._phase.copy()

    @property
    def gd_n0(self) -> float:
        """Gd(n0) [m³] of the road's class."""
        return self._gd_n0

    def _eval(self, t):
        tau = t - self.start
        v = self.speed
        p, dp, ddp = self._profile(np.mod(v * np.maximum(tau, 0.0), self.length))
        e, de, dde = _envelope(tau, self.ramp_time, self.duration)
        z = e * p
        zd = de * p + e * dp * v
        zdd = dde * p + 2.0 * de * dp * v + e * ddp * v * v
        return _zero_before(tau, z, zd, zdd)


# --------------------------------------------------------------------------- public entry points


def make_road(kind: str, params: Mapping[str, Any] | None = None, seed: int | None = None) -> Road:
    """Build a road of a registered ``kind`` from ``params`` (missing ones take defaults).

    seed: the scenario's seed, passed to kinds with a ``seed`` parameter (iso8608);
    ignored by deterministic kinds.  Raises :class:`RoadError` (a ValueError)
    naming the unknown kind, the unknown parameter or the bad value.
    """
    if kind not in ROAD_KINDS:
        raise RoadError(f"unknown road kind {kind!r}; known kinds: {', '.join(sorted(ROAD_KINDS))}")
    cls = ROAD_KINDS[kind]
    params = dict(params or {})
    allowed = [f.name for f in fields(cls) if f.init]
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise RoadError(f"road {kind!r}: unknown parameter(s) {', '.join(unknown)}; "
                        f"allowed: {', '.join(allowed)}")
    if seed is not None and "seed" in allowed:
        if "seed" in params and params["seed"] != seed:
            raise RoadError(f"road {kind!r}: params seed {params['seed']!r} differs from the scenario seed {seed!r}")
        params["seed"] = seed
    required = [f.name for f in fields(cls) if f.init and f.default is MISSING and f.name not in params]
    if required:
        raise RoadError(f"road {kind!r}: missing required parameter(s) {', '.join(required)}")
    return cls(**params)


def describe() -> str:
    """Every road kind with its parameters, defaults and units (for ``afc-mujoco list``)."""
    out = []
    for kind in sorted(ROAD_KINDS):
        cls = ROAD_KINDS[kind]
        out.append(f"{kind}: {(cls.__doc__ or '').strip().splitlines()[0]}")
        for f in fields(cls):
            if not f.init:
                continue
            default = "(required)" if f.default is MISSING else repr(f.default)
            unit = f"[{f.metadata['unit']}]" if f.metadata.get("unit") else ""
            out.append(f"    {f.name:<10} = {default:<20} {unit:<11} {f.metadata.get('doc', '')}")
    return "\n".join(out)
