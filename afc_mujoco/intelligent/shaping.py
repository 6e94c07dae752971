"""Input shaping: ZV, ZVD, ZVDD impulse sequences and a streaming shaper (seed ch. 6 eqs. 5–8).

Singer & Seering (1990).  For a mode of natural frequency ω [rad/s] and damping
ratio ζ (0 ≤ ζ < 1), with ω_d = ω √(1 - ζ²) and K = exp(-ζπ/√(1 - ζ²)), the
shapers place impulses at multiples of the damped half period T = π/ω_d::

    ZV    t = 0, T          A ∝ 1, K                     (eq. 6)
    ZVD   t = 0, T, 2T      A ∝ 1, 2K, K²                (eq. 7)
    ZVDD  t = 0, T, 2T, 3T  A ∝ 1, 3K, 3K², K³           (eq. 8)

normalised so that Σ A = 1 (same rigid-body motion as the unshaped command), the
first at t = 0 (no extra delay).  ZVD/ZVDD add zero first/second derivatives of the
residual vibration with respect to ω: more robust to a wrong ω, at one more T of delay each.

Percentage residual vibration (eq. 5, normalised)::

    V(ω, ζ) = 100 · e^(-ζω t_N) √(C² + S²)  [%],
    C = Σ A_i e^(+ζω t_i) cos(ω_d t_i),  S = Σ A_i e^(+ζω t_i) sin(ω_d t_i)

i.e. the amplitude of the vibration left after the last impulse t_N relative to that
of one unshaped unit impulse, both measured the same time after their last impulse.
The seed prints ``e^(-ζω t_i)`` inside C and S: that is a misprint (with it the ZV
shaper would not zero V); the plus sign is Singer & Seering's and is what the
derivation gives (B_i ∝ e^(-ζω(t_N - t_i))).  The seed's prefactor ω/√(1-ζ²) is the
absolute amplitude of a unit impulse's response and cancels in the ratio.

Streaming (:class:`Shaper`): on a sampled control loop of period ``dt`` every impulse
time is rounded to the nearest sample, ``n_i = round(t_i/dt)`` (ties to even), so the
realised times ``n_i·dt`` are off by at most dt/2.  The residual at the design point
is then no longer zero: for ZV it is ≈ 100·|sin(ω_d δ/2)| % for a timing error δ ≤ dt/2,
i.e. ≤ 100·ω_d·dt/4 % — 0.19 % for a 1.2 Hz body mode and 2.0 % for a 13 Hz mode
(seed ch. 6) at dt = 1 ms.  Check a real design with
``residual_vibration(shaper.realised_times, shaper.amplitudes, omega, zeta)``.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

__all__ = ["SHAPER_KINDS", "shaper", "convolve", "residual_vibration", "Shaper"]

Array = np.ndarray

#: Shaper kinds and their number of impulses.
SHAPER_KINDS = {"zv": 2, "zvd": 3, "zvdd": 4}


def _check_mode(omega: float, zeta: float) -> None:
    if not (math.isfinite(omega) and omega > 0.0):
        raise ValueError(f"shaper: natural frequency omega must be finite and > 0 rad/s, got {omega}")
    if not (0.0 <= zeta < 1.0):
        raise ValueError(f"shaper: damping ratio zeta must be in [0, 1), got {zeta}")


def shaper(kind: str, omega: float, zeta: float) -> tuple[Array, Array]:
    """Impulse sequence of a ZV / ZVD / ZVDD shaper for one mode.

    kind: ``"zv"``, ``"zvd"`` or ``"zvdd"`` (case-insensitive).
    omega: natural frequency of the mode [rad/s]; zeta: its damping ratio [-], 0 ≤ ζ < 1.
    Returns ``(times [s], amplitudes [-])``, ascending times from 0, amplitudes summing to 1.
    """
    key = str(kind).lower()
    if key not in SHAPER_KINDS:
        raise ValueError(f"shaper: unknown kind {kind!r}; expected one of {sorted(SHAPER_KINDS)}")
    omega, zeta = float(omega), float(zeta)
    _check_mode(omega, zeta)
    n = SHAPER_KINDS[key] - 1                       # binomial order: (1 + K)^n
    root = math.sqrt(1.0 - zeta * zeta)
    K = math.exp(-zeta * math.pi / root)
    half_period = math.pi / (omega * root)         # π/ω_d [s]
    coeff = np.array([math.comb(n, i) * K**i for i in range(n + 1)])
    return np.arange(n + 1) * half_period, coeff / coeff.sum()


def convolve(shaper_a: tuple[Array, Array], shaper_b: tuple[Array, Array], *,
             time_tol: float = 1e-12) -> tuple[Array, Array]:
    """Convolve two impulse sequences (a shaper for several modes).

    Each argument is ``(times [s], amplitudes)``.  Impulses whose times agree within
    ``time_tol`` [s] are merged (amplitudes added).  Returns sorted ``(times, amplitudes)``;
    Σ A is the product of the two sums (1 for two normalised shapers).
    """
    ta, aa = (np.asarray(v, dtype=float).ravel() for v in shaper_a)
    tb, ab = (np.asarray(v, dtype=float).ravel() for v in shaper_b)
    if ta.shape != aa.shape or tb.shape != ab.shape:
        raise ValueError("convolve: times and amplitudes must have equal lengths")
    t = (ta[:, None] + tb[None, :]).ravel()
    a = (aa[:, None] * ab[None, :]).ravel()
    order = np.argsort(t, kind="stable")
    t, a = t[order], a[order]
    times, amps = [t[0]], [a[0]]
    for ti, ai in zip(t[1:], a[1:]):
        if ti - times[-1] <= time_tol:
            amps[-1] += ai
        else:
            times.append(ti)
            amps.append(ai)
    return np.array(times), np.array(amps)


def residual_vibration(times: Sequence[float], amps: Sequence[float], omega, zeta) -> Array | float:
    """Percentage residual vibration V(ω, ζ) [%] of an impulse sequence on a mode (ω, ζ).

    times [s], amps [-]: the sequence; omega [rad/s], zeta [-]: the *actual* mode
    (scalars or broadcastable arrays, e.g. an ω sweep for a sensitivity curve).
    100 % is the vibration of the unshaped command. Computed as
    |Σ A_i e^(-ζω(t_N - t_i)) e^(iω_d t_i)| so nothing overflows for large ζωt.
    """
    t = np.asarray(times, dtype=float).ravel()
    a = np.asarray(amps, dtype=float).ravel()
    if t.shape != a.shape or t.size == 0:
        raise ValueError("residual_vibration: need equal-length, non-empty times and amplitudes")
    w = np.asarray(omega, dtype=float)[..., None]
    z = np.asarray(zeta, dtype=float)[..., None]
    if np.any(w <= 0.0) or np.any(z < 0.0) or np.any(z >= 1.0):
        raise ValueError("residual_vibration: need omega > 0 rad/s and 0 <= zeta < 1")
    wd = w * np.sqrt(1.0 - z * z)
    decay = np.exp(-z * w * (t.max() - t))
    C = np.sum(a * decay * np.cos(wd * t), axis=-1)
    S = np.sum(a * decay * np.sin(wd * t), axis=-1)
    V = 100.0 * np.hypot(C, S)
    return float(V) if V.ndim == 0 else V


class Shaper:
    """Causal streaming input shaper for a control loop of period ``dt``.

    times [s], amps [-]: impulse sequence (e.g. from :func:`shaper`), times ≥ 0.
    dt: control period [s] > 0.  Impulse times are rounded to the nearest sample
    (module docstring: realised times are within dt/2 of the design); impulses that
    share a sample after rounding are merged only if their design times are equal —
    two *distinct* design times on one sample mean the shaper cannot be realised at
    this dt (π/ω_d too short), which raises ``ValueError``.

    ``__call__(u) -> Σ A_i u[k - n_i]``, the shaped command [unit of u], from a ring
    buffer of the last ``max(n_i) + 1`` inputs in plain Python floats (~1 µs a call).
    """

    def __init__(self, times: Sequence[float], amps: Sequence[float], dt: float, *, initial: float = 0.0):
        t = np.asarray(times, dtype=float).ravel()
        a = np.asarray(amps, dtype=float).ravel()
        if t.shape != a.shape or t.size == 0:
            raise ValueError("Shaper: need equal-length, non-empty times and amplitudes")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"Shaper: control period dt must be > 0 s, got {dt}")
        if np.any(t < 0.0) or not np.all(np.isfinite(t)) or not np.all(np.isfinite(a)):
            raise ValueError(f"Shaper: impulse times must be finite and >= 0 s, got {t.tolist()}")
        n = np.rint(t / dt).astype(int)
        merged: dict[int, tuple[float, float]] = {}
        for ni, ti, ai in zip(n.tolist(), t.tolist(), a.tolist()):
            if ni in merged:
                t_first, a_sum = merged[ni]
                if abs(ti - t_first) > 1e-12:
                    raise ValueError(f"Shaper: impulses at {t_first:.6g} s and {ti:.6g} s both round to "
                                     f"sample {ni} at dt = {dt:g} s; the shaper needs a shorter dt")
                merged[ni] = (t_first, a_sum + ai)
            else:
                merged[ni] = (ti, ai)
        self.dt = float(dt)
        self.delays = sorted(merged)                                   # [samples]
        self.amplitudes = np.array([merged[d][1] for d in self.delays])
        self.realised_times = np.array(self.delays, dtype=float) * self.dt   # [s]
        self._taps = list(zip([-d for d in self.delays], self.amplitudes.tolist()))
        self._n = self.delays[-1] + 1
        self.reset(initial)

    @property
    def delay(self) -> float:
        """Time of the last realised impulse [s] (the shaper's added settling delay)."""
        return float(self.realised_times[-1])

    def taps(self) -> Array:
        """The equivalent FIR impulse response h[k] (length max delay + 1)."""
        h = np.zeros(self._n)
        for d, amp in zip(self.delays, self.amplitudes):
            h[d] += amp
        return h

    def reset(self, value: float = 0.0) -> None:
        """Fill the history with ``value`` [unit of u] (a held command passes unchanged if Σ A = 1)."""
        self._buf = [float(value)] * self._n
        self._i = 0

    def __call__(self, u: float) -> float:
        """Push the command u [any unit] of this control step; return the shaped command."""
        buf = self._buf
        i = self._i + 1
        if i == self._n:
            i = 0
        self._i = i
        buf[i] = float(u)
        y = 0.0
        for neg_d, amp in self._taps:
            y += amp * buf[i + neg_d]          # negative index wraps round the ring
        return y
