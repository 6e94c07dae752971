"""Mamdani fuzzy-logic controller of the suspension (seed ch. 2, FL / FLAFC outer loop).

Seed ch. 2 sec. 5 (and the FNAFC paper after it) fixes the structure only: two inputs,
*suspension deflection* and *suspension velocity*; seven Gaussian membership functions;
Mamdani min implication; centre-of-gravity defuzzification; the output is the force
command.  Everything numeric (widths, gains, rule table) is a choice made here::

    u1 = sat(defl_gain * susp_defl)        susp_defl = z_s - z_u [m]
    u2 = sat(vel_gain  * susp_vel)         susp_vel  = dz_s/dt - dz_u/dt [m/s]
    sat(u) = min(max(u, -1), 1)            inputs saturate on the universe [-1, 1]

    mu_A(u) = exp(-(u - c_A)^2 / (2 s^2))  MATLAB ``gaussmf``, centres c = -1, -2/3, ..., 1
                                           labels NB NM NS ZE PS PM PB
    w_r     = min(mu_Ai(u1), mu_Bj(u2))                       firing of rule r = (i, j)
    mu(y)   = max_r min(w_r, mu_{C(r)}(y)),  y in [-1, 1]      min implication, max aggregation
    v       = int y mu(y) dy / int mu(y) dy                   centre of gravity (normalised)
    force   = force_gain * v  [N]

The integrals are taken by the trapezoid rule on ``n_grid`` evenly spaced points of
[-1, 1] (default 101; ``tests/test_fuzzy.py`` shows the result within 1e-3 of the output
range of the continuous COG and converging as n_grid^-2).  The outer output sets
(NB, PB, centred on -1 and 1) are cut by the universe, so |v| stays below ~0.94 with
the default width: ``force_gain`` is the gain of the universe, not the largest force.

Default width ``s = (1/3) / (2 sqrt(2 ln 2))`` ~ 0.1416 makes neighbouring sets cross at
membership 0.5 (full width at half maximum = centre spacing).

Sign convention (the rig's, seed eq. 1): ``force > 0`` pushes body and wheel apart;
deflection and velocity are positive when the suspension extends.  The default rule
table is the PD-like anti-diagonal table ``C(i, j) = -sat3(i + j)`` (labels indexed
-3..3): an extending suspension (u2 > 0) gets a negative, contracting force — the force
opposes the suspension velocity like a damper — and an extended suspension (u1 > 0)
is pulled back like a spring.  The table is odd, so ``f(-x) = -f(x)``.  A negative
input gain mirrors the table along that input (e.g. ``defl_gain < 0`` gives a
diagonal, "negative stiffness" table); the lead tunes gains and signs in the loop::

    deflection \\ velocity   NB  NM  NS  ZE  PS  PM  PB
                    NB       PB  PB  PB  PB  PM  PS  ZE
                    NM       PB  PB  PB  PM  PS  ZE  NS
                    NS       PB  PB  PM  PS  ZE  NS  NM
                    ZE       PB  PM  PS  ZE  NS  NM  NB
                    PS       PM  PS  ZE  NS  NM  NB  NB
                    PM       PS  ZE  NS  NM  NB  NB  NB
                    PB       ZE  NS  NM  NB  NB  NB  NB

The per-call path (``__call__``, one scalar pair per 1 kHz control step) works in
preallocated numpy buffers (14 memberships, 49 firings, the max over the rules of each
output set, the 7 x n_grid clipped sets, two dot products); ``benchmarks/bench_fuzzy.py``
measures it.  The component is stateless: ``reset()`` does nothing and exists for the
component contract.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

__all__ = ["LABELS", "RULE_TABLE", "DEFAULT_WIDTH", "MamdaniFuzzy", "gaussmf"]

#: The seven linguistic labels, in order of their centres on [-1, 1].
LABELS: tuple[str, ...] = ("NB", "NM", "NS", "ZE", "PS", "PM", "PB")

#: Default rule table: row = suspension-deflection label, column = suspension-velocity
#: label, entry = output (force) label.  PD-like anti-diagonal, odd: C(i, j) = -sat3(i+j).
RULE_TABLE: tuple[tuple[str, ...], ...] = (
    #  velocity:  NB    NM    NS    ZE    PS    PM    PB         deflection
    ("PB", "PB", "PB", "PB", "PM", "PS", "ZE"),               # NB
    ("PB", "PB", "PB", "PM", "PS", "ZE", "NS"),               # NM
    ("PB", "PB", "PM", "PS", "ZE", "NS", "NM"),               # NS
    ("PB", "PM", "PS", "ZE", "NS", "NM", "NB"),               # ZE
    ("PM", "PS", "ZE", "NS", "NM", "NB", "NB"),               # PS
    ("PS", "ZE", "NS", "NM", "NB", "NB", "NB"),               # PM
    ("ZE", "NS", "NM", "NB", "NB", "NB", "NB"),               # PB
)

#: Gaussian sigma (normalised) at which neighbouring sets cross at membership 0.5.
DEFAULT_WIDTH: float = (2.0 / 6.0) / (2.0 * math.sqrt(2.0 * math.log(2.0)))

_CENTRES = np.linspace(-1.0, 1.0, 7)


def gaussmf(u: np.ndarray | float, centre: np.ndarray | float, width: float) -> np.ndarray:
    """Gaussian membership exp(-(u - centre)^2 / (2 width^2)) (normalised units)."""
    d = (np.asarray(u, dtype=float) - centre) / width
    return np.exp(-0.5 * d * d)


def _rule_indices(rules: Sequence[Sequence[str]]) -> np.ndarray:
    """7x7 label table -> 7x7 int array of output-set indices; ValueError if malformed."""
    rows = [tuple(r) for r in rules]
    if len(rows) != 7 or any(len(r) != 7 for r in rows):
        raise ValueError("MamdaniFuzzy: rules must be a 7x7 table of labels")
    index = {lab: k for k, lab in enumerate(LABELS)}
    try:
        return np.array([[index[lab] for lab in r] for r in rows], dtype=np.intp)
    except KeyError as exc:
        raise ValueError(f"MamdaniFuzzy: unknown label {exc.args[0]!r} in rules; use {LABELS}") from None


def _check_gain(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value == 0.0:
        raise ValueError(f"MamdaniFuzzy: {name} must be finite and non-zero, got {value!r}")
    return value


class MamdaniFuzzy:
    """Two-input Mamdani FL controller: (susp_defl, susp_vel) -> force command [N].

    defl_gain: input gain of the suspension deflection [1/m]; ``defl_gain * susp_defl``
      is the normalised input, saturated to [-1, 1].  Sign flips mirror the table.
    vel_gain: input gain of the suspension velocity [s/m], likewise.
    force_gain: output gain [N] mapping the normalised output universe [-1, 1] to force.
    input_width: Gaussian sigma of the 14 input sets [normalised, > 0].
    output_width: Gaussian sigma of the 7 output sets [normalised, > 0].
    n_grid: points of the discretised output universe (odd, >= 11).
    rules: 7x7 table of labels (rows: deflection, columns: velocity), default
      :data:`RULE_TABLE`.
    """

    def __init__(self, defl_gain: float, vel_gain: float, force_gain: float, *,
                 input_width: float = DEFAULT_WIDTH, output_width: float = DEFAULT_WIDTH,
                 n_grid: int = 101, rules: Sequence[Sequence[str]] = RULE_TABLE):
        self.defl_gain = _check_gain("defl_gain", defl_gain)
        self.vel_gain = _check_gain("vel_gain", vel_gain)
        self.force_gain = _check_gain("force_gain", force_gain)
        for name, w in (("input_width", input_width), ("output_width", output_width)):
            if not (math.isfinite(w) and w > 0.0):
                raise ValueError(f"MamdaniFuzzy: {name} must be finite and > 0, got {w!r}")
        if int(n_grid) != n_grid or n_grid < 11 or n_grid % 2 == 0:
            raise ValueError(f"MamdaniFuzzy: n_grid must be an odd integer >= 11, got {n_grid!r}")
        self.input_width = float(input_width)
        self.output_width = float(output_width)
        self.n_grid = int(n_grid)
        self.rule_index = _rule_indices(rules)
        self.rules = tuple(tuple(LABELS[k] for k in row) for row in self.rule_index)

        half = (self.n_grid - 1) // 2
        # Integer-symmetric grid: y[-1-j] == -y[j] exactly, so odd tables give odd outputs.
        self.grid = (np.arange(self.n_grid) - half) / half
        trap = np.ones(self.n_grid)
        trap[0] = trap[-1] = 0.5
        # Only output sets that some rule uses take part in the aggregation.
        used = np.unique(self.rule_index)
        self._out_sets = gaussmf(self.grid[None, :], _CENTRES[used, None], self.output_width)
        flat = np.searchsorted(used, self.rule_index.ravel())
        self._perm = np.argsort(flat, kind="stable")
        self._starts = np.searchsorted(flat[self._perm], np.arange(used.size))
        self._members = [np.flatnonzero(flat == k) for k in range(used.size)]
        # Columns: trapezoid-weighted y and weights -> (numerator, denominator) in one dot.
        self._moments = np.stack([self.grid * trap, trap], axis=1)

        # Preallocated buffers of the per-call path.
        self._u = np.empty((2, 1))
        self._mf = np.empty((2, 7))
        self._centres2 = np.vstack([_CENTRES, _CENTRES])
        self._fire = np.empty((7, 7))
        self._fire_flat = self._fire.reshape(-1)
        self._fire_sorted = np.empty(49)
        self._strength = np.empty(used.size)
        self._strength_col = self._strength.reshape(-1, 1)
        self._clipped = np.empty_like(self._out_sets)
        self._mu = np.empty(self.n_grid)
        self._mf_row = self._mf[0].reshape(7, 1)
        self._mf_col = self._mf[1].reshape(1, 7)
        self._neg_half_inv_w2 = -0.5 / (self.input_width * self.input_width)

    def reset(self) -> None:
        """No internal state; present for the component contract."""

    def normalise(self, susp_defl: float, susp_vel: float) -> tuple[float, float]:
        """Saturated normalised inputs (u1, u2) in [-1, 1] of a deflection [m] and velocity [m/s]."""
        u1 = self.defl_gain * susp_defl
        u2 = self.vel_gain * susp_vel
        return (1.0 if u1 > 1.0 else -1.0 if u1 < -1.0 else u1,
                1.0 if u2 > 1.0 else -1.0 if u2 < -1.0 else u2)

    def __call__(self, susp_defl: float, susp_vel: float) -> float:
        """Force command [N] for a suspension deflection [m] and velocity [m/s] (scalar path)."""
        u1, u2 = self.normalise(susp_defl, susp_vel)
        u = self._u
        u[0, 0] = u1
        u[1, 0] = u2
        mf = self._mf
        np.subtract(u, self._centres2, out=mf)
        np.square(mf, out=mf)
        np.multiply(mf, self._neg_half_inv_w2, out=mf)
        np.exp(mf, out=mf)
        np.minimum(self._mf_row, self._mf_col, out=self._fire)          # 49 firings (min)
        np.take(self._fire_flat, self._perm, out=self._fire_sorted)     # grouped by output set
        np.maximum.reduceat(self._fire_sorted, self._starts, out=self._strength)
        np.minimum(self._out_sets, self._strength_col, out=self._clipped)  # implication (min)
        np.maximum.reduce(self._clipped, axis=0, out=self._mu)             # aggregation (max)
        num, den = self._mu @ self._moments
        return self.force_gain * (num / den) if den > 0.0 else 0.0

    def surface(self, defl_grid: Sequence[float], vel_grid: Sequence[float]) -> np.ndarray:
        """Control surface for plotting: force [N], shape (len(defl_grid), len(vel_grid)).

        defl_grid: suspension deflections [m]; vel_grid: suspension velocities [m/s].
        Entry [a, b] equals ``self(defl_grid[a], vel_grid[b])`` (to round-off).
        """
        d = np.asarray(defl_grid, dtype=float).ravel()
        v = np.asarray(vel_grid, dtype=float).ravel()
        u1 = np.clip(self.defl_gain * d, -1.0, 1.0)
        u2 = np.clip(self.vel_gain * v, -1.0, 1.0)
        m1 = gaussmf(u1[:, None], _CENTRES, self.input_width)          # (A, 7)
        m2 = gaussmf(u2[:, None], _CENTRES, self.input_width)          # (B, 7)
        out = np.empty((d.size, v.size))
        rows_per_chunk = max(1, 4096 // max(1, v.size))
        for a0 in range(0, d.size, rows_per_chunk):
            a1 = min(d.size, a0 + rows_per_chunk)
            fire = np.minimum(m1[a0:a1, None, :, None], m2[None, :, None, :])  # (a, B, 7, 7)
            fire = fire.reshape(a1 - a0, v.size, 49)
            mu = None
            for k, members in enumerate(self._members):
                s = fire[:, :, members].max(axis=2)                  # strength of set k
                clipped = np.minimum(s[:, :, None], self._out_sets[k])
                mu = clipped if mu is None else np.maximum(mu, clipped, out=mu)
            num = mu @ self._moments[:, 0]
            den = mu @ self._moments[:, 1]
            out[a0:a1] = self.force_gain * np.divide(num, den, out=np.zeros_like(num), where=den > 0)
        return out

    def __repr__(self) -> str:
        return (f"MamdaniFuzzy(defl_gain={self.defl_gain!r}, vel_gain={self.vel_gain!r}, "
                f"force_gain={self.force_gain!r}, input_width={self.input_width!r}, "
                f"output_width={self.output_width!r}, n_grid={self.n_grid!r})")
