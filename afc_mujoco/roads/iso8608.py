"""Random roads of the ISO 8608 classes: a sum of cosines with seeded random phases."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from ..assets import data_dir
from .base import Array, Road, _envelope, _param, _private, _zero_before, register_road

__all__ = ["Iso8608", "iso8608_classes"]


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
#: Largest profile grid [points] (length x n_max x 16): a few hundred MB of spline
#: coefficients while the road is built; the default road uses 181 000.
MAX_GRID_POINTS = 4_000_000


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
    from scipy.fft import irfft, next_fast_len        # (here: imported when a road is made, not with the kind)
    from scipy.interpolate import PPoly, make_interp_spline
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


@register_road("iso8608")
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
        points = _POINTS_PER_WAVELENGTH * k_hi
        if points > MAX_GRID_POINTS:
            raise self._fail(f"length x n_max = {L:g} m x {self.n_max:g} cycles/m needs {points:.3g} grid points; "
                             f"at most {MAX_GRID_POINTS:.0e} (length <= "
                             f"{MAX_GRID_POINTS / _POINTS_PER_WAVELENGTH / self.n_max:.4g} m at this n_max)")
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
