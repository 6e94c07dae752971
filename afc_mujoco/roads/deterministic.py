"""The deterministic road kinds: the seed's edges (bump, step, three bumps,
bang-bang, pothole) and periodic profiles (sine, square, chirp).

Edges use the quintic smoothstep over their rise time, so z, ż and z̈ are
continuous; the periodic kinds ramp their amplitude in from rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .base import Road, _edges, _envelope, _modulated, _param, _private, _zero_before, register_road, smoothstep5

__all__ = ["Bump", "Step", "ThreeBumps", "BangBang", "Pothole", "Sine", "Square", "Chirp"]


_RISE_DOC = "duration of each smoothed edge (quintic smoothstep)"


@register_road("bump")
@dataclass(frozen=True)
class Bump(Road):
    """Single bump (seed ch. 2, 4 cm): smooth rise, plateau, smooth fall."""

    height: float = _param(0.04, "m", "bump height (seed ch. 2: 4 cm)")
    start: float = _param(1.0, "s", "time the rise begins", low=0.0)
    rise_time: float = _param(0.05, "s", "rise duration (quintic smoothstep)", low=0.0, strict=True)
    plateau: float = _param(0.5, "s", "time at full height", low=0.0)
    fall_time: float = _param(0.05, "s", "fall duration (quintic smoothstep)", low=0.0, strict=True)

    def _eval(self, t):
        down = self.start + self.rise_time + self.plateau
        return _edges(t, [(self.start, self.rise_time, self.height),
                          (down, self.fall_time, -self.height)])


@register_road("step")
@dataclass(frozen=True)
class Step(Road):
    """Step to a constant height (seed ch. 5, 6 cm) with a smoothed edge."""

    height: float = _param(0.06, "m", "step height (seed ch. 5: 6 cm)")
    start: float = _param(1.0, "s", "time the edge begins", low=0.0)
    rise_time: float = _param(0.05, "s", _RISE_DOC, low=0.0, strict=True)

    def _eval(self, t):
        return _edges(t, [(self.start, self.rise_time, self.height)])


@register_road("three_bumps")
@dataclass(frozen=True)
class ThreeBumps(Road):
    """A train of bumps (seed ch. 3: 2, 3 and 1 cm), one every ``spacing`` seconds."""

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


@register_road("bang_bang")
@dataclass(frozen=True)
class BangBang(Road):
    """Bang-bang profile (seed ch. 6, ±8 cm): 0 → +amplitude, hold, → −amplitude, hold, → 0."""

    amplitude: float = _param(0.08, "m", "level of each half (seed ch. 6: +8 and -8 cm)")
    start: float = _param(1.0, "s", "time the first edge begins", low=0.0)
    hold: float = _param(1.0, "s", "time at each level between edges", low=0.0)
    rise_time: float = _param(0.05, "s", _RISE_DOC, low=0.0, strict=True)

    def _eval(self, t):
        A, T = self.amplitude, self.rise_time
        t1 = self.start + T + self.hold
        t2 = t1 + T + self.hold
        return _edges(t, [(self.start, T, A), (t1, T, -2.0 * A), (t2, T, A)])


@register_road("pothole")
@dataclass(frozen=True)
class Pothole(Road):
    """A pothole of ``depth``: smooth drop, flat bottom, smooth climb; total time ``width``.

    Give either ``width`` [s] or ``length`` [m] and ``speed`` [m/s]
    (width = length/speed); with neither, width = 0.12 s (0.6 m at 5 m/s).
    On a rig with a speed (a half car's ``rig.speed``) ``length`` alone takes
    the rig's speed (the scenario passes it in as ``speed``).
    The seed mentions 'holes' without numbers; the defaults are a choice.
    """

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
        if self.length is not None and self.speed is None:
            raise self._fail(f"length {self.length:g} m needs a speed [m/s] (width = length / speed): give speed "
                             "(a half car takes rig.speed when the road sets none), or width [s] instead")
        if self.speed is not None and self.length is None:
            raise self._fail("speed needs length [m] (width = length / speed), or give width [s] alone")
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


@register_road("sine")
@dataclass(frozen=True)
class Sine(Road):
    """Sinusoid A sin(2πf(t − start)) with its amplitude ramped in over ``ramp_time``.

    The seed's experiment (ch. 7) starts from rest; the ramp (quintic smoothstep
    of the amplitude) makes z, ż and z̈ zero at ``start`` so there is no velocity
    jump.  Default ramp 1 s (1.5 periods at 1.5 Hz); the seed's other case is
    0.8 Hz, 1.25 cm.
    """

    amplitude: float = _param(0.035, "m", "amplitude (seed ch. 7: 3.5 cm at 1.5 Hz, 1.25 cm at 0.8 Hz)")
    frequency: float = _param(1.5, "Hz", "frequency (seed ch. 7: 1.5 Hz or 0.8 Hz)", low=0.0, strict=True)
    start: float = _param(0.0, "s", "time the ramp-in begins", low=0.0)
    ramp_time: float = _param(1.0, "s", "amplitude ramp-in duration (quintic smoothstep)", low=0.0, strict=True)

    def _eval(self, t):
        tau = t - self.start
        w = 2.0 * math.pi * self.frequency
        z, zd, zdd = _modulated(self.amplitude, _envelope(tau, self.ramp_time), w * tau, w, 0.0)
        return _zero_before(tau, z, zd, zdd)


@register_road("square")
@dataclass(frozen=True)
class Square(Road):
    """Square wave between +amplitude and −amplitude with smoothed edges.

    The first half-period rises from 0 to +amplitude (the rig starts at rest),
    then every half-period an edge of 2·amplitude.  The seed (ch. 4) uses a square
    wave road without giving values; the defaults are a choice.
    """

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


@register_road("chirp")
@dataclass(frozen=True)
class Chirp(Road):
    """Linear sweep from f0 to f1 over ``duration``, ramped in and out, zero afterwards.

    z = A e(τ) sin(2π(f0 τ + (f1 − f0) τ²/(2 duration))), τ = t − start, with the
    envelope e rising over the first and falling over the last ``ramp_time``.
    """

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
