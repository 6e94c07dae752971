"""On-line adaptive Levenberg–Marquardt for a single-output network (seed ch. 7 eqs. 13–17).

Sign convention (the seed leaves it implicit): the error is ``e = y_d - y`` (target
minus network output) and ``J = ∂y/∂w`` is the 1×n Jacobian *row* of the output with
respect to the flat weight vector.  The Gauss–Newton/LM step on ½e² is then::

    Δw = (JᵀJ + μI)⁻¹ Jᵀ e                         (seed eq. 15 with Jᵀ, see below)

and the a-posteriori linearised output ``y + J Δw = y + e·s/(μ + s)`` (``s = J Jᵀ``)
moves towards ``y_d``: the step descends.  For one output the Sherman–Morrison form
(seed eq. 17) needs no matrix at all::

    Δw = (1/μ) [I - JᵀJ/(μ + J Jᵀ)] Jᵀ e  =  Jᵀ e / (μ + J Jᵀ)

(the bracket applied to Jᵀ gives Jᵀ(1 - s/(μ+s)) = Jᵀ μ/(μ+s)).  It costs O(n).

Corrections to the seed's printed formulas:
  * eq. 15 prints ``[JᵀJ + μI]⁻¹ J e``; with J a 1×n row, ``J e`` is a row and the
    product is undefined — it must be ``Jᵀ e`` (Hagan & Menhaj 1994).
  * eq. 17 prints the denominator ``μ + JᵀJ`` (an n×n matrix); for the scalar
    Sherman–Morrison denominator it must be ``μ + J Jᵀ``.
  * neither states ``e = y_d - y``; with ``e = y - y_d`` the same formula ascends.

Adaptive μ (on-line form of the Marquardt rule, stated because the seed only says
"adaptive"): the squared a-priori error in normalised units is smoothed,
``ē_k² = λ ē_{k-1}² + (1 - λ) e_k²`` (``error_smoothing`` λ, default 0.9, i.e. a
time constant of ~10 samples; λ = 0 compares raw samples), and compared with the
previous sample's value::

    ē_k² > ē_{k-1}²  →  μ ← min(μ · mu_inc, mu_max)     (defaults ×2,   μ ≤ 1e3)
    otherwise        →  μ ← max(μ · mu_dec, mu_min)     (defaults ×0.5, μ ≥ 1e-2)

and the step is then taken with the updated μ.  Large μ gives short, gradient-like
steps Jᵀe/μ; small μ approaches the normalised-LMS step that cancels the sample's
error.  Safety: the step's Euclidean norm is limited to ``max_step`` (weights in the
network's own unit-range units), scaling Δw down along its direction.

Everything is in the network's normalised output units: ``J`` and ``e`` are divided
by the output range half-width so μ is dimensionless and independent of the
physical output unit (kg, N, ...).  The update runs in plain Python floats over
the flat weights (10 for a 1-3-1 network): measured ≈ 4–6 µs per update here, see
``benchmarks/bench_neural.py``.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .neural import MLP

__all__ = ["sherman_morrison_step", "woodbury_step", "dense_lm_step", "OnlineLM"]

Array = np.ndarray


def sherman_morrison_step(J: Array, e: float, mu: float) -> Array:
    """LM step for one output: Δw = (1/μ)[I - JᵀJ/(μ + JJᵀ)] Jᵀ e = Jᵀe/(μ + JJᵀ).

    J: Jacobian row ∂y/∂w (n,) [output unit per weight unit]; e: error y_d - y
    [output unit]; mu: damping μ > 0 [output unit² per weight unit²]. Returns Δw (n,).
    """
    J = np.asarray(J, dtype=float).ravel()
    if not mu > 0.0:
        raise ValueError(f"sherman_morrison_step: mu must be > 0, got {mu}")
    return J * (float(e) / (mu + float(J @ J)))


def woodbury_step(J: Array, e: Array, mu: float) -> Array:
    """LM step for m outputs via Sherman–Morrison–Woodbury (seed eq. 16): Δw = Jᵀ(μI + JJᵀ)⁻¹ e.

    J: (m, n) Jacobian; e: (m,) errors y_d - y. Solves an m×m system instead of n×n.
    """
    J = np.atleast_2d(np.asarray(J, dtype=float))
    e = np.atleast_1d(np.asarray(e, dtype=float))
    return J.T @ np.linalg.solve(J @ J.T + mu * np.eye(J.shape[0]), e)


def dense_lm_step(J: Array, e: Array, mu: float) -> Array:
    """Reference LM step by a dense n×n solve: Δw = (JᵀJ + μI)⁻¹ Jᵀ e (seed eq. 15, corrected)."""
    J = np.atleast_2d(np.asarray(J, dtype=float))
    e = np.atleast_1d(np.asarray(e, dtype=float))
    return np.linalg.solve(J.T @ J + mu * np.eye(J.shape[1]), J.T @ e)


class OnlineLM:
    """Per-sample adaptive LM training of a single-output :class:`~.neural.MLP`, in place.

    mlp: network with ``n_out == 1`` (any n_in, n_hidden; intended for small ones).
    mu0: initial damping μ (dimensionless, normalised units) > 0.
    mu_inc, mu_dec: factors applied to μ when the error grows / does not grow (> 1, in (0, 1)).
    mu_min, mu_max: bounds on μ.
    max_step: limit on ‖Δw‖₂ per update (normalised weight units), > 0.
    error_smoothing: λ in [0, 1) of the smoothed squared error that drives μ.

    The network's normalisers are read once, here (they are fixed for a network's life).
    Attributes ``mu`` (current damping), ``last_error`` (last a-priori error, physical
    output unit) and ``n_updates``.
    """

    def __init__(self, mlp: MLP, mu0: float = 1.0, *, mu_inc: float = 2.0, mu_dec: float = 0.5,
                 mu_min: float = 1e-2, mu_max: float = 1e3, max_step: float = 0.5,
                 error_smoothing: float = 0.9):
        if mlp.n_out != 1:
            raise ValueError(f"OnlineLM: needs a single-output network, got sizes {mlp.sizes}")
        if not (mu_min > 0.0 and mu_max >= mu_min and mu_min <= mu0 <= mu_max):
            raise ValueError(f"OnlineLM: need 0 < mu_min <= mu0 <= mu_max, got {mu_min}, {mu0}, {mu_max}")
        if not (mu_inc > 1.0 and 0.0 < mu_dec < 1.0):
            raise ValueError(f"OnlineLM: need mu_inc > 1 and 0 < mu_dec < 1, got {mu_inc}, {mu_dec}")
        if not 0.0 <= error_smoothing < 1.0:
            raise ValueError(f"OnlineLM: error_smoothing must be in [0, 1), got {error_smoothing}")
        self.error_smoothing = float(error_smoothing)
        if not max_step > 0.0:
            raise ValueError(f"OnlineLM: max_step must be > 0, got {max_step}")
        self.mlp = mlp
        self.mu0, self.mu_inc, self.mu_dec = float(mu0), float(mu_inc), float(mu_dec)
        self.mu_min, self.mu_max, self.max_step = float(mu_min), float(mu_max), float(max_step)
        ni, nh = mlp.n_in, mlp.n_hidden
        self._ni, self._nh = ni, nh
        self._in_mid = [float(v) for v in mlp.in_norm.mid]
        self._in_half = [float(v) for v in mlp.in_norm.half]
        self._out_mid = float(mlp.out_norm.mid[0])
        self._out_half = float(mlp.out_norm.half[0])
        self._o1 = nh * ni
        self._o2 = nh * ni + nh
        self.reset()

    def reset(self, mu: float | None = None) -> None:
        """Restart the μ adaptation (μ ← mu or mu0) and the error memory; weights are kept."""
        self.mu = self.mu0 if mu is None else float(mu)
        self._prev_e2 = math.inf      # first sample counts as "error fell"
        self._e2 = 0.0
        self.last_error = 0.0
        self.n_updates = 0

    def step(self, x: Sequence[float] | float, y_target: float) -> float:
        """One update towards ``y_target`` [physical output unit] at input ``x`` [physical].

        Returns the network output *before* the update [physical output unit].
        """
        return self._update(x, float(y_target), True)

    def step_with_error(self, x: Sequence[float] | float, e: float) -> float:
        """One update with a given error ``e = y_d - y`` [physical output unit] at input ``x``.

        For targets that are implicit (e.g. an AFC force error mapped onto the network's
        output): the step moves the output at ``x`` by ``+e·s/(μ+s)`` (linearised).
        Returns the network output before the update [physical output unit].
        """
        return self._update(x, float(e), False)

    def _update(self, x, value: float, is_target: bool) -> float:
        ni, nh, o1, o2 = self._ni, self._nh, self._o1, self._o2
        if ni == 1 and isinstance(x, (float, int)):
            u = [(x - self._in_mid[0]) / self._in_half[0]]
        else:
            u = [(float(x[i]) - self._in_mid[i]) / self._in_half[i] for i in range(ni)]
        w = self.mlp.w.tolist()
        # forward pass and Jacobian row of the unit-range output, in the flat layout
        J = [0.0] * len(w)
        v = w[-1]
        tanh = math.tanh
        for j in range(nh):
            a = w[o1 + j]
            row = j * ni
            for i in range(ni):
                a += w[row + i] * u[i]
            h = tanh(0.5 * a)
            w2 = w[o2 + j]
            v += w2 * h
            g = 0.5 * w2 * (1.0 - h * h)
            for i in range(ni):
                J[row + i] = g * u[i]
            J[o1 + j] = g
            J[o2 + j] = h
        J[-1] = 1.0
        y = self._out_mid + self._out_half * v
        e_phys = value - y if is_target else value
        if not math.isfinite(e_phys):
            raise ValueError(f"OnlineLM: non-finite error {e_phys} (output {y}, input {x})")
        e = e_phys / self._out_half
        # adaptive damping: compare with the previous sample's squared error
        lam = self.error_smoothing
        e2 = e * e if lam == 0.0 or self.n_updates == 0 else lam * self._e2 + (1.0 - lam) * e * e
        self._e2 = e2
        mu = self.mu
        mu = min(mu * self.mu_inc, self.mu_max) if e2 > self._prev_e2 else max(mu * self.mu_dec, self.mu_min)
        self.mu, self._prev_e2 = mu, e2
        # Sherman–Morrison step Δw = J e/(μ + J·J), norm-limited
        s = 0.0
        for jk in J:
            s += jk * jk
        k = e / (mu + s)
        norm = abs(k) * math.sqrt(s)
        if norm > self.max_step:
            k *= self.max_step / norm
        self.mlp.w[:] = [wi + k * ji for wi, ji in zip(w, J)]
        self.last_error = e_phys
        self.n_updates += 1
        return y
