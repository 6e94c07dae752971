r"""Adaptive Takagi-Sugeno fuzzy system with on-line back-propagation (seed ch. 5, AF1/AF2).

The system (Wang 1994, seed ch. 5 eq. 5 with a_i^l = 1): product inference, singleton
fuzzifier, centre-average defuzzifier, Gaussian antecedents, on *normalised* inputs and
output::

    u_i   = sat(K_i x_i)                     x_i: physical input i, K_i its gain;
                                             sat clips to the universe [-1, 1]
    z^l   = prod_i exp(-((u_i - xb_i^l) / s_i^l)^2)       firing of rule l = 1..M
    a     = sum_l yb^l z^l,   b = sum_l z^l
    f     = a / b                            normalised output, in [-1, 1]
    y     = y_mid + K_0 f                    physical output, K_0 = (y_hi - y_lo)/2

Rules: a full grid of ``n_mf`` sets per input (3 -> N, Z, P as the seed's Fig. 7), centres
evenly on [-1, 1], each rule with its *own* copy of centres xb_i^l and widths s_i^l (as
Wang; M = prod n_mf).  Default width s0 = spacing / (2 sqrt(ln 2)) (neighbours cross at
0.5).  The consequents yb^l start from ``y_init`` (physical) or mid-range.

Gradients (derived here; seed eqs. 8-10 print x̄ where σ belongs).  With a loss L whose
derivative g = dL/df with respect to the normalised output is known::

    df/dyb^l   = z^l / b
    df/dz^l    = (yb^l - f) / b
    dz^l/dxb_i = z^l * 2 (u_i - xb_i^l) / (s_i^l)^2
    dz^l/ds_i  = z^l * 2 (u_i - xb_i^l)^2 / (s_i^l)^3

    dL/dyb^l   = g z^l / b
    dL/dxb_i^l = g (yb^l - f) z^l / b * 2 (u_i - xb_i^l) / (s_i^l)^2
    dL/ds_i^l  = g (yb^l - f) z^l / b * 2 (u_i - xb_i^l)^2 / (s_i^l)^3

For the seed's e = 1/2 (f - d)^2 (eq. 6), g = f - d, which gives Wang's updates; the seed's
eqs. (9)-(10) divide by xb(k)^2 and xb(k)^3 -- a misprint (the derivative of the Gaussian
brings the width, not the centre, into the denominator; ``tests/test_fuzzy.py`` checks the
formulas above against central finite differences).  The text also cites "equation 2"
(the hydraulic flow equation) for the learning rule; it means eq. 7.

One update is gradient descent with rates (alpha_y, alpha_x, alpha_s), all gradients
taken at the parameters before the step, then projected: yb clipped to [-1, 1] (so the
output can never leave [y_lo, y_hi]: f is a convex combination of the yb), widths kept
>= ``sigma_min`` (finite memberships; widths shrinking to 0 would make the rules
crisp and the gradient blow up).  Centres are not clipped (a centre just outside the
universe still describes an edge rule).

What to minimise in the loop (the target y is not available on the rig; pass the
gradient to :meth:`AdaptiveFuzzy.update` instead, computed from measured signals):

* **AF1, outer controller** (inputs e = z_ref - body_disp [m] and its change de,
  gains K_e, K_de; output force in +-2000 N, K_01 = 2000 N).  Minimise
  L = 1/2 eps^2 with the measured, normalised error eps = K_e e + K_de de.  Through an
  approximate plant Jacobian whose *sign* only is known (a larger force pushes the body
  up, so e and de fall: d eps/dF < 0), dL/df = -eps * j with j > 0 lumped into the
  learning rate: pass ``dL_df = -eps`` for the output given at the previous step.  With
  these inputs a PD-like start is ``y_init = lambda c: 2000*np.clip(c[:, 0] + c[:, 1], -1, 1)``
  (body too low -> push up); note the opposite sign to :mod:`.fuzzy`'s table, whose
  inputs are deflection and velocity, not an error.
* **AF2, AFC mass estimator** (inputs body_acc [m/s^2] and susp_defl [m], gains K_sa,
  K_sd; output mass in [0, 100] kg, K_02 = 50 kg).  AFC's premise is a disturbance
  Q' = F - m'a that varies slowly compared with the strut force, so minimise the
  per-step change of the estimated disturbance, which the load cell and accelerometer
  measure: r = dF - m' da (dF, da: increments of f_act and body_acc over one control
  step), L = 1/2 (r / F_ref)^2, dL/dm' = -r da / F_ref^2, hence
  ``dL_df = -K_02 * r * da / F_ref**2`` (F_ref a force scale, e.g. the actuator's
  2000 N).  The demo test streams a synthetic a = (F + Q)/m and recovers m.  The
  estimate is biased where the disturbance changes as fast as the force (a road step):
  gate the update (or set the rate to 0) there.  Note the seed's 0-100 kg range lies
  below its own m_s = 290 kg (ch. 5 parameter table): ``output_range`` is a parameter,
  choose it to contain the mass the AFC loop needs.

Two interchangeable kernels compute the per-call path (measured in
``benchmarks/bench_fuzzy.py``): plain Python floats and lists, whose cost grows
~0.7 us per rule, and preallocated numpy arrays with ~17 in-place ufunc calls, whose
cost is ~flat up to ~50 rules.  ``backend="auto"`` takes Python for M <= 12 rules (the
seed's 3x3 = 9), numpy above; both give the same numbers to round-off (tested).
``update(x, g)`` right after ``evaluate(x)`` at the same x reuses its forward pass.
Deterministic: no randomness anywhere.
"""

from __future__ import annotations

import itertools
import math
from typing import Callable, Sequence

import numpy as np

__all__ = ["AdaptiveFuzzy", "PYTHON_MAX_RULES"]

#: ``backend="auto"`` uses the plain-Python kernel up to this many rules (measured
#: cross-over with the numpy kernel, benchmarks/bench_fuzzy.py).
PYTHON_MAX_RULES = 12

_TINY = 1e-250   # below this the firing sum is recomputed with a shifted exponent


def _as_rates(learning_rate) -> tuple[float, float, float]:
    rates = (learning_rate,) * 3 if np.ndim(learning_rate) == 0 else tuple(learning_rate)
    if len(rates) != 3 or not all(math.isfinite(r) and r >= 0.0 for r in rates):
        raise ValueError("AdaptiveFuzzy: learning_rate must be a finite rate >= 0 or a "
                         f"(ybar, xbar, sigma) triple of them, got {learning_rate!r}")
    return tuple(float(r) for r in rates)


class _PythonKernel:
    """Per-rule Python lists; forward() then step() on the cached forward state."""

    def __init__(self, m: int, n: int, rates: tuple[float, float, float], sigma_min: float):
        self.m, self.n = m, n
        self.rates, self.sigma_min = rates, sigma_min
        self.z = [0.0] * m
        self.q = [0.0] * m
        self.r = [0.0] * (m * n)           # (u_i - xbar_i^l)/sigma_i^l, rule-major

    def load(self, ybar: np.ndarray, xbar: np.ndarray, sigma: np.ndarray) -> None:
        self.y = [float(v) for v in ybar]
        self.x = [[float(v) for v in row] for row in xbar]
        self.s = [[float(v) for v in row] for row in sigma]

    def dump(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.array(self.y), np.array(self.x), np.array(self.s)

    def forward(self, u: tuple[float, ...]) -> tuple[float, float]:
        exp, n, z, q, r, ys = math.exp, self.n, self.z, self.q, self.r, self.y
        a = b = 0.0
        j = 0
        for l in range(self.m):
            xl, sl = self.x[l], self.s[l]
            ql = 0.0
            for i in range(n):
                d = (u[i] - xl[i]) / sl[i]
                r[j] = d
                j += 1
                ql -= d * d
            q[l] = ql
            zl = exp(ql)
            z[l] = zl
            a += ys[l] * zl
            b += zl
        if b < _TINY:   # every rule underflowed: rescale by the largest firing (f unchanged)
            qmax = max(q)
            for l in range(self.m):
                z[l] = exp(q[l] - qmax)
            a = sum(y * zl for y, zl in zip(ys, z))
            b = sum(z)
        return a / b, b

    def step(self, f: float, b: float, g: float) -> None:
        ay, ax, as_ = self.rates
        smin, n, z, r, ys = self.sigma_min, self.n, self.z, self.r, self.y
        k = g / b
        j = 0
        for l in range(self.m):
            zl, yl = z[l], ys[l]
            c = 2.0 * k * (yl - f) * zl
            yl -= ay * k * zl
            ys[l] = 1.0 if yl > 1.0 else -1.0 if yl < -1.0 else yl
            xl, sl = self.x[l], self.s[l]
            for i in range(n):
                d = r[j]
                j += 1
                si = sl[i]
                gx = c * d / si                      # dL/dxbar; dL/dsigma = gx * d
                si -= as_ * gx * d
                sl[i] = si if si > smin else smin
                xl[i] -= ax * gx


class _NumpyKernel:
    """Preallocated arrays, one *column* per rule so that each block is a contiguous
    slice (strided views make these tiny ufuncs ~50 % slower); all writes in place."""

    def __init__(self, m: int, n: int, rates: tuple[float, float, float], sigma_min: float):
        ay, ax, as_ = rates
        # P = [xbar^T (n rows) | sigma^T (n) | ybar | 1]; the ones row gives (a, b) in one dot.
        self.p = np.ones((2 * n + 2, m))
        self.xbar, self.sigma, self.ybar = self.p[:n], self.p[n:2 * n], self.p[2 * n]
        self.yb_ones = self.p[2 * n:]
        # Gradient in the same layout divided by 2 g/b; the last row stays 0.
        self.g = np.zeros((2 * n + 2, m))
        self.gx, self.gs, self.gy = self.g[:n], self.g[n:2 * n], self.g[2 * n]
        self.rates = np.array([ax] * n + [as_] * n + [ay, 0.0]).reshape(-1, 1)
        self.scale = np.empty((2 * n + 2, 1))
        self.lo = np.array([-np.inf] * n + [sigma_min] * n + [-1.0, 1.0]).reshape(-1, 1)
        self.hi = np.array([np.inf] * (2 * n) + [1.0, 1.0]).reshape(-1, 1)
        self.u = np.empty((n, 1))
        self.r = np.empty((n, m))                      # (u - xbar)/sigma
        self.t = np.empty((n, m))
        self.q = np.empty(m)
        self.z = np.empty(m)
        self.c = np.empty(m)
        self.ab = np.empty(2)
        self.neg_ones = -np.ones(n)

    def load(self, ybar: np.ndarray, xbar: np.ndarray, sigma: np.ndarray) -> None:
        self.ybar[:] = ybar
        self.xbar[:] = xbar.T
        self.sigma[:] = sigma.T

    def dump(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.ybar.copy(), self.xbar.T.copy(), self.sigma.T.copy()

    def forward(self, u: tuple[float, ...]) -> tuple[float, float]:
        r, q, z, uu, ab = self.r, self.q, self.z, self.u, self.ab
        for i, v in enumerate(u):
            uu[i, 0] = v
        np.subtract(uu, self.xbar, r)
        np.divide(r, self.sigma, r)
        np.multiply(r, r, self.t)
        np.dot(self.neg_ones, self.t, out=q)            # q = -sum_i r_i^2
        np.exp(q, z)
        np.dot(self.yb_ones, z, out=ab)
        a = ab[0]
        b = ab[1]
        if b < _TINY:   # every rule underflowed: rescale by the largest firing (f unchanged)
            np.subtract(q, q.max(), q)
            np.exp(q, z)
            np.dot(self.yb_ones, z, out=ab)
            a = ab[0]
            b = ab[1]
        return a / b, b

    def step(self, f: float, b: float, g: float) -> None:
        c = self.c
        np.subtract(self.ybar, f, c)
        np.multiply(c, self.z, c)                       # (yb - f) z
        np.multiply(self.r, c, self.gx)
        np.divide(self.gx, self.sigma, self.gx)         # dL/dxbar  / (2 g/b)
        np.multiply(self.gx, self.r, self.gs)           # dL/dsigma / (2 g/b)
        np.multiply(self.z, 0.5, self.gy)               # dL/dybar  / (2 g/b)
        np.multiply(self.rates, 2.0 * g / b, self.scale)
        np.multiply(self.g, self.scale, self.g)
        np.subtract(self.p, self.g, self.p)
        np.maximum(self.p, self.lo, out=self.p)             # sigma >= sigma_min, ybar >= -1
        np.minimum(self.p, self.hi, out=self.p)             # ybar <= 1


class AdaptiveFuzzy:
    """Adaptive TS fuzzy system: physical inputs -> physical output, learning on-line.

    input_gains: gain K_i of each input [1/unit of input i]; ``K_i x_i`` is saturated to
      [-1, 1].  The number of gains sets the number of inputs n.
    output_range: (y_lo, y_hi) of the output [unit of the output], y_hi > y_lo;
      K_0 = (y_hi - y_lo)/2 is the output scaling (seed K_01, K_02).
    n_mf: membership functions per input (int or one per input, >= 2); M = prod(n_mf).
    sigma0: initial width of every Gaussian [normalised]; default spacing/(2 sqrt(ln 2)).
    sigma_min: floor on the widths [normalised, > 0].
    learning_rate: alpha [dimensionless, normalised universe], or a triple
      (alpha_ybar, alpha_xbar, alpha_sigma); 0 freezes a group.
    y_init: initial consequents [unit of the output]: None (mid-range), a number, an
      array of M, or a callable mapping the (M, n) normalised rule centres to M outputs.
    backend: "auto" (Python up to :data:`PYTHON_MAX_RULES` rules, numpy above),
      "python" or "numpy".
    """

    def __init__(self, input_gains: Sequence[float], output_range: tuple[float, float], *,
                 n_mf: int | Sequence[int] = 3, sigma0: float | None = None,
                 sigma_min: float = 0.05, learning_rate: float | Sequence[float] = 0.1,
                 y_init: float | Sequence[float] | Callable[[np.ndarray], np.ndarray] | None = None,
                 backend: str = "auto"):
        gains = [float(k) for k in np.atleast_1d(input_gains)]
        if not gains or not all(math.isfinite(k) and k != 0.0 for k in gains):
            raise ValueError(f"AdaptiveFuzzy: input_gains must be finite and non-zero, got {input_gains!r}")
        lo, hi = (float(v) for v in output_range)
        if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
            raise ValueError("AdaptiveFuzzy: output_range must be finite (lo, hi) with hi > lo, "
                             f"got {output_range!r}")
        n = len(gains)
        counts = [int(n_mf)] * n if np.ndim(n_mf) == 0 else [int(c) for c in n_mf]
        if len(counts) != n or min(counts) < 2:
            raise ValueError(f"AdaptiveFuzzy: n_mf must be >= 2 per input ({n} inputs), got {n_mf!r}")
        if not (math.isfinite(sigma_min) and sigma_min > 0.0):
            raise ValueError(f"AdaptiveFuzzy: sigma_min must be finite and > 0, got {sigma_min!r}")
        if backend not in ("auto", "python", "numpy"):
            raise ValueError(f"AdaptiveFuzzy: backend must be 'auto', 'python' or 'numpy', got {backend!r}")
        self.input_gains = tuple(gains)
        self.output_range = (lo, hi)
        self.output_gain = 0.5 * (hi - lo)
        self.output_mid = 0.5 * (hi + lo)
        self.n_mf = tuple(counts)
        self.sigma_min = float(sigma_min)
        self.learning_rate = _as_rates(learning_rate)

        axes = [np.linspace(-1.0, 1.0, c) for c in counts]
        centres = np.array(list(itertools.product(*axes)), dtype=float)        # (M, n)
        widths = np.array([2.0 / (c - 1) / (2.0 * math.sqrt(math.log(2.0))) for c in counts])
        if sigma0 is not None:
            if not (math.isfinite(sigma0) and sigma0 >= self.sigma_min):
                raise ValueError(f"AdaptiveFuzzy: sigma0 must be finite and >= sigma_min, got {sigma0!r}")
            widths[:] = sigma0
        m = centres.shape[0]
        self._init = (self._initial_consequents(y_init, centres), centres,
                      np.tile(np.maximum(widths, self.sigma_min), (m, 1)))
        if backend == "auto":
            backend = "python" if m <= PYTHON_MAX_RULES else "numpy"
        self.backend = backend
        kernel = _PythonKernel if backend == "python" else _NumpyKernel
        self._kernel = kernel(m, n, self.learning_rate, self.sigma_min)
        self.n_rules = m
        self.reset()

    def _initial_consequents(self, y_init, centres: np.ndarray) -> np.ndarray:
        m = centres.shape[0]
        if y_init is None:
            y = np.full(m, self.output_mid)
        elif callable(y_init):
            y = np.asarray(y_init(centres.copy()), dtype=float)
        elif np.ndim(y_init) == 0:
            y = np.full(m, float(y_init))
        else:
            y = np.asarray(y_init, dtype=float)
        if y.shape != (m,) or not np.all(np.isfinite(y)):
            raise ValueError(f"AdaptiveFuzzy: y_init must give {m} finite outputs, got shape {y.shape}")
        lo, hi = self.output_range
        if np.any(y < lo) or np.any(y > hi):
            raise ValueError(f"AdaptiveFuzzy: y_init outside output_range [{lo}, {hi}]")
        return (y - self.output_mid) / self.output_gain

    # -- state ----------------------------------------------------------------------

    @property
    def n_inputs(self) -> int:
        return len(self.input_gains)

    def reset(self) -> None:
        """Restore the initial parameters (forget everything learned)."""
        self._kernel.load(*self._init)
        self._cached_u = None

    def parameters(self) -> dict[str, np.ndarray]:
        """Copies of the normalised parameters: ybar (M,), xbar (M, n), sigma (M, n)."""
        ybar, xbar, sigma = self._kernel.dump()
        return {"ybar": ybar, "xbar": xbar, "sigma": sigma}

    def set_parameters(self, ybar=None, xbar=None, sigma=None) -> None:
        """Overwrite normalised parameters (shapes as :meth:`parameters`); sigma > 0."""
        current = self.parameters()
        for name, value in (("ybar", ybar), ("xbar", xbar), ("sigma", sigma)):
            if value is None:
                continue
            value = np.asarray(value, dtype=float)
            if value.shape != current[name].shape or not np.all(np.isfinite(value)):
                raise ValueError(f"AdaptiveFuzzy.set_parameters: {name} must be finite, "
                                 f"shape {current[name].shape}")
            if name == "sigma" and np.any(value <= 0.0):
                raise ValueError("AdaptiveFuzzy.set_parameters: sigma must be > 0")
            current[name] = value
        self._kernel.load(current["ybar"], current["xbar"], current["sigma"])
        self._cached_u = None

    # -- per-call path --------------------------------------------------------------

    def normalise(self, x: Sequence[float]) -> tuple[float, ...]:
        """Saturated normalised inputs u = sat(K x) of physical inputs x."""
        out = []
        for k, xi in zip(self.input_gains, x, strict=True):
            v = k * xi
            if not math.isfinite(v):
                raise ValueError(f"AdaptiveFuzzy: non-finite input {xi!r}")
            out.append(1.0 if v > 1.0 else -1.0 if v < -1.0 else v)
        return tuple(out)

    def _forward(self, u: tuple[float, ...]) -> float:
        self._f, self._b = self._kernel.forward(u)
        self._cached_u = u
        return self._f

    def evaluate(self, x: Sequence[float]) -> float:
        """Physical output [unit of the output] at physical inputs x (one per input)."""
        return self.output_mid + self.output_gain * self._forward(self.normalise(x))

    __call__ = evaluate

    def update(self, x: Sequence[float], dL_df: float) -> float:
        """One gradient step on L given g = dL/df at inputs x; returns the output before it.

        x: physical inputs at which the output being corrected was produced.
        dL_df: derivative of the loss w.r.t. the *normalised* output f [loss unit]; for an
          error e_y in output units use ``dL_df = e_y / output_gain`` (see module docstring).
        Returns the output at x before the step [unit of the output].
        """
        g = float(dL_df)
        if not math.isfinite(g):
            raise ValueError(f"AdaptiveFuzzy.update: non-finite dL_df {dL_df!r}")
        u = self.normalise(x)
        f = self._f if u == self._cached_u else self._forward(u)
        self._kernel.step(f, self._b, g)
        self._cached_u = None
        return self.output_mid + self.output_gain * f

    def learn(self, x: Sequence[float], target: float) -> float:
        """Supervised step on e = 1/2 (f - d)^2, d the normalised target [unit of the output].

        Returns the output before the step [unit of the output].
        """
        u = self.normalise(x)
        f = self._f if u == self._cached_u else self._forward(u)
        d = (float(target) - self.output_mid) / self.output_gain
        return self.update(x, f - d)

    # -- analysis -------------------------------------------------------------------

    def gradients(self, x: Sequence[float], dL_df: float = 1.0) -> dict[str, np.ndarray]:
        """dL/d(parameter) at x for a given dL/df, without updating (keys as parameters()).

        Computed in numpy from the formulas of the module docstring, independently of the
        per-call kernels.
        """
        p = self.parameters()
        u = np.asarray(self.normalise(x))
        r = (u - p["xbar"]) / p["sigma"]                         # (M, n)
        q = -np.sum(r * r, axis=1)
        zb = np.exp(q - q.max())
        zb /= zb.sum()                                           # z^l / b
        f = zb @ p["ybar"]
        gx = (2.0 * dL_df * (p["ybar"] - f) * zb)[:, None] * r / p["sigma"]
        return {"ybar": dL_df * zb, "xbar": gx, "sigma": gx * r}

    def __repr__(self) -> str:
        return (f"AdaptiveFuzzy(input_gains={self.input_gains!r}, output_range={self.output_range!r}, "
                f"n_mf={self.n_mf!r}, sigma_min={self.sigma_min!r}, "
                f"learning_rate={self.learning_rate!r}, backend={self.backend!r})")
