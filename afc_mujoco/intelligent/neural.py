"""Small one-hidden-layer perceptrons: forward, analytic Jacobian, back-propagation, files.

The network used throughout the seed (ch. 2 FN-AFC mass estimator, ch. 4 suspension
identification, ch. 7 SANAFC NN1/NN2) is ``n_in - n_hidden - n_out`` with a
*bipolar sigmoid* hidden layer and a linear output layer, on inputs and outputs
normalised to [-1, 1] from given physical ranges::

    u   = N_in(x)                    x: physical input  [unit of each input]
    a   = W1 u + b1                  (n_hidden,)
    h   = f(a),  f(a) = 2/(1 + e^-a) - 1 = tanh(a/2)      bipolar sigmoid, f' = (1 - f²)/2
    v   = W2 h + b2                  (n_out,)  network output in unit range
    y   = N_out⁻¹(v)                 physical output [unit of each output]

``N(x) = 2 (x - lo)/(hi - lo) - 1`` maps ``[lo, hi]`` onto [-1, 1] (values outside
the range are mapped linearly, not clipped).

Flat weight vector ``w`` (length ``n_weights``), the order used by the Jacobian,
the optimisers (:mod:`.lm`, :mod:`.pso`) and the data files::

    w = [ W1 (n_hidden × n_in, row-major) | b1 (n_hidden) | W2 (n_out × n_hidden, row-major) | b2 (n_out) ]

Training error (seed ch. 4 eq. 1, as a *mean* over the p patterns so that a learning
rate does not scale with the batch size), in unit output range::

    E = 1/(2p) Σ_k Σ_o (v_ko - d_ko)²

Back-propagation with momentum (seed ch. 4 eq. 2 and ch. 2/3 eq. 5), with the sign that
descends — the seed prints ``Δw = +α ∂E/∂w`` (ch. 4) and ``w += η ∂(y_d - y_a)/∂w``
(ch. 3, the derivative of the error itself, not of its square); both are corrected to::

    Δw(t) = -α ∂E/∂w + β Δw(t-1),      w(t+1) = w(t) + Δw(t)

Trained weights are *data*: :meth:`MLP.save` writes a small JSON file (architecture,
normalisation ranges, weights, free-form ``meta`` such as the command and seed that
produced it) and :meth:`MLP.load` reads it back bit-exactly.  Weight files are
produced by the identification/training study (the lead's ``identify`` command),
never typed into code.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

__all__ = [
    "bipolar_sigmoid", "Normaliser", "MLP", "BackProp", "train_bp", "batch_loss",
    "WEIGHTS_FORMAT",
]

Array = np.ndarray

#: Format tag written into every weight file (bumped if the layout ever changes).
WEIGHTS_FORMAT = "afc_mujoco.mlp/1"


def bipolar_sigmoid(a: Array | float) -> Array | float:
    """f(a) = 2/(1 + e^-a) - 1 = tanh(a/2), range (-1, 1); f'(a) = (1 - f(a)²)/2."""
    return np.tanh(0.5 * np.asarray(a, dtype=float))


class Normaliser:
    """Affine map of a physical range ``[lo, hi]`` (per channel) onto [-1, 1].

    lo, hi: lower and upper physical value of each channel [unit of the channel];
    scalars or sequences of equal length, ``hi > lo`` and finite.
    """

    def __init__(self, lo: float | Sequence[float], hi: float | Sequence[float]):
        lo_a = np.atleast_1d(np.asarray(lo, dtype=float)).copy()
        hi_a = np.atleast_1d(np.asarray(hi, dtype=float)).copy()
        if lo_a.ndim != 1 or lo_a.shape != hi_a.shape:
            raise ValueError(f"Normaliser: lo {lo_a.shape} and hi {hi_a.shape} must be equal-length 1-D")
        if not (np.all(np.isfinite(lo_a)) and np.all(np.isfinite(hi_a))):
            raise ValueError(f"Normaliser: non-finite range lo={lo_a.tolist()} hi={hi_a.tolist()}")
        if np.any(hi_a <= lo_a):
            raise ValueError(f"Normaliser: need hi > lo per channel, got lo={lo_a.tolist()} hi={hi_a.tolist()}")
        self.lo, self.hi = lo_a, hi_a
        self.mid = 0.5 * (lo_a + hi_a)      # physical value mapped to 0
        self.half = 0.5 * (hi_a - lo_a)     # physical units per unit of the normalised value
        self.mid_list = self.mid.tolist()   # plain floats for the per-sample paths
        self.half_list = self.half.tolist()

    @classmethod
    def identity(cls, n: int) -> "Normaliser":
        """The map of [-1, 1] onto itself for ``n`` channels."""
        return cls(-np.ones(n), np.ones(n))

    @property
    def n(self) -> int:
        return self.lo.size

    def to_unit(self, x: Array) -> Array:
        """Physical values (..., n) → normalised values (..., n)."""
        return (np.asarray(x, dtype=float) - self.mid) / self.half

    def from_unit(self, u: Array) -> Array:
        """Normalised values (..., n) → physical values (..., n)."""
        return self.mid + self.half * np.asarray(u, dtype=float)

    def to_dict(self) -> dict[str, list[float]]:
        return {"lo": self.lo.tolist(), "hi": self.hi.tolist()}

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, Normaliser) and np.array_equal(self.lo, other.lo)
                and np.array_equal(self.hi, other.hi))

    def __repr__(self) -> str:
        return f"Normaliser(lo={self.lo.tolist()}, hi={self.hi.tolist()})"


class MLP:
    """``n_in - n_hidden - n_out`` perceptron, bipolar-sigmoid hidden layer, linear output.

    sizes: ``(n_in, n_hidden, n_out)``.
    rng: ``numpy.random.Generator`` for the initial weights (required unless ``weights``
        is given): every weight and bias uniform in ±1/√fan_in of its layer, b2 = 0.
    in_norm, out_norm: :class:`Normaliser` of the physical input / output ranges
        (default: identity, i.e. the data are already in [-1, 1]).
    weights: flat weight vector (layout in the module docstring) to start from.

    ``w`` is the live flat weight buffer; ``W1, b1, W2, b2`` are views into it.
    """

    def __init__(self, sizes: Sequence[int], rng: np.random.Generator | None = None, *,
                 in_norm: Normaliser | None = None, out_norm: Normaliser | None = None,
                 weights: Sequence[float] | Array | None = None):
        sizes = tuple(int(s) for s in sizes)
        if len(sizes) != 3 or min(sizes) < 1:
            raise ValueError(f"MLP: sizes must be (n_in, n_hidden, n_out) with every size >= 1, got {sizes}")
        self.sizes = sizes
        self.n_in, self.n_hidden, self.n_out = sizes
        ni, nh, no = sizes
        self.n_weights = nh * ni + nh + no * nh + no
        self.in_norm = in_norm if in_norm is not None else Normaliser.identity(ni)
        self.out_norm = out_norm if out_norm is not None else Normaliser.identity(no)
        if self.in_norm.n != ni or self.out_norm.n != no:
            raise ValueError(f"MLP: normaliser sizes ({self.in_norm.n}, {self.out_norm.n}) "
                             f"do not match n_in={ni}, n_out={no}")
        self._w = np.zeros(self.n_weights)
        o1, o2, o3 = nh * ni, nh * ni + nh, nh * ni + nh + no * nh
        self.W1 = self._w[:o1].reshape(nh, ni)
        self.b1 = self._w[o1:o2]
        self.W2 = self._w[o2:o3].reshape(no, nh)
        self.b2 = self._w[o3:]
        if weights is not None:
            self.w = weights
        elif rng is None:
            raise ValueError("MLP: pass a numpy Generator `rng` or initial `weights`")
        else:
            a1, a2 = 1.0 / math.sqrt(ni), 1.0 / math.sqrt(nh)
            self.W1[:] = rng.uniform(-a1, a1, (nh, ni))
            self.b1[:] = rng.uniform(-a1, a1, nh)
            self.W2[:] = rng.uniform(-a2, a2, (no, nh))

    # ------------------------------------------------------------------ weights

    @property
    def w(self) -> Array:
        """The flat weight vector (the live buffer; assigning copies into it)."""
        return self._w

    @w.setter
    def w(self, value: Sequence[float] | Array) -> None:
        v = np.asarray(value, dtype=float)
        if v.shape != (self.n_weights,):
            raise ValueError(f"MLP: weight vector must have shape ({self.n_weights},), got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError("MLP: non-finite weights")
        self._w[:] = v

    def copy(self) -> "MLP":
        return MLP(self.sizes, in_norm=self.in_norm, out_norm=self.out_norm, weights=self._w)

    # ------------------------------------------------------------------ forward / Jacobian

    def _hidden(self, u: Array) -> Array:
        return np.tanh(0.5 * (u @ self.W1.T + self.b1))

    def forward(self, x: Array, *, unit: bool = False) -> Array:
        """Network output for inputs ``x`` of shape (n_in,) or (N, n_in) [physical units].

        Returns (n_out,) or (N, n_out): physical output, or the normalised one if ``unit``.
        """
        x = np.asarray(x, dtype=float)
        single = x.ndim == 1
        u = self.in_norm.to_unit(np.atleast_2d(x))
        if u.shape[1] != self.n_in:
            raise ValueError(f"MLP.forward: expected {self.n_in} inputs, got shape {x.shape}")
        v = self._hidden(u) @ self.W2.T + self.b2
        y = v if unit else self.out_norm.from_unit(v)
        return y[0] if single else y

    __call__ = forward

    def forward_sample(self, x: Sequence[float]) -> list[float]:
        """One sample in plain Python floats (no numpy temporaries): physical in, physical out.

        Same maths as :meth:`forward` (agrees to rounding, ~1e-15 relative); several times
        cheaper for one sample of a small network inside a 1 ms control loop.
        """
        ni, nh, no = self.sizes
        w = self._w.tolist()
        mid, half = self.in_norm.mid_list, self.in_norm.half_list
        u = [(float(x[i]) - mid[i]) / half[i] for i in range(ni)]
        o1 = nh * ni
        h = []
        for j in range(nh):
            a = w[o1 + j]
            row = j * ni
            for i in range(ni):
                a += w[row + i] * u[i]
            h.append(math.tanh(0.5 * a))
        o2, o3 = o1 + nh, o1 + nh + no * nh
        omid, ohalf = self.out_norm.mid_list, self.out_norm.half_list
        out = []
        for k in range(no):
            v = w[o3 + k]
            row = o2 + k * nh
            for j in range(nh):
                v += w[row + j] * h[j]
            out.append(omid[k] + ohalf[k] * v)
        return out

    def jacobian(self, x: Array, *, unit: bool = False) -> Array:
        """Analytic ∂y/∂w at inputs ``x`` (n_in,) → (n_out, n_weights), or (N, n_in) → (N, n_out, n_weights).

        ``y`` is the physical output [output unit per weight unit], or the normalised
        output ``v`` if ``unit`` (then ∂v_k/∂W2[k,j] = h_j, ∂v_k/∂b2[k] = 1,
        ∂v_k/∂W1[j,i] = W2[k,j] (1 - h_j²)/2 u_i, ∂v_k/∂b1[j] = W2[k,j] (1 - h_j²)/2).
        """
        x = np.asarray(x, dtype=float)
        single = x.ndim == 1
        u = self.in_norm.to_unit(np.atleast_2d(x))
        n = u.shape[0]
        ni, nh, no = self.sizes
        h = self._hidden(u)                                   # (N, nh)
        g = self.W2[None, :, :] * (0.5 * (1.0 - h * h))[:, None, :]   # (N, no, nh)
        J = np.zeros((n, no, self.n_weights))
        o1, o2, o3 = nh * ni, nh * ni + nh, nh * ni + nh + no * nh
        J[:, :, :o1] = (g[:, :, :, None] * u[:, None, None, :]).reshape(n, no, o1)
        J[:, :, o1:o2] = g
        for k in range(no):
            J[:, k, o2 + k * nh:o2 + (k + 1) * nh] = h
            J[:, k, o3 + k] = 1.0
        if not unit:
            J *= self.out_norm.half[None, :, None]
        return J[0] if single else J

    # ------------------------------------------------------------------ loss / gradient

    def loss_and_gradient(self, X: Array, Y: Array) -> tuple[float, Array]:
        """E = 1/(2N) Σ (v - d)² in unit output range and ∂E/∂w (back-propagation).

        X: inputs (N, n_in) [physical]; Y: targets (N, n_out) [physical].
        """
        U, D = self._unit_data(X, Y)
        n = U.shape[0]
        H = self._hidden(U)
        R = H @ self.W2.T + self.b2 - D                      # residual (N, no)
        dH = (R @ self.W2) * (0.5 * (1.0 - H * H))            # (N, nh)
        grad = np.concatenate([(dH.T @ U).ravel(), dH.sum(0), (R.T @ H).ravel(), R.sum(0)]) / n
        return 0.5 * float(np.sum(R * R)) / n, grad

    def loss(self, X: Array, Y: Array) -> float:
        """E = 1/(2N) Σ (v - d)² in unit output range (dimensionless)."""
        U, D = self._unit_data(X, Y)
        R = self._hidden(U) @ self.W2.T + self.b2 - D
        return 0.5 * float(np.sum(R * R)) / U.shape[0]

    def _unit_data(self, X: Array, Y: Array) -> tuple[Array, Array]:
        X = np.atleast_2d(np.asarray(X, dtype=float))
        Y = np.asarray(Y, dtype=float).reshape(X.shape[0], -1)
        if X.shape[1] != self.n_in or Y.shape[1] != self.n_out:
            raise ValueError(f"MLP: data shapes {X.shape}, {Y.shape} do not match sizes {self.sizes}")
        return self.in_norm.to_unit(X), self.out_norm.to_unit(Y)

    # ------------------------------------------------------------------ files

    def to_dict(self, meta: Mapping[str, Any] | None = None) -> dict[str, Any]:
        return {"format": WEIGHTS_FORMAT, "sizes": list(self.sizes),
                "hidden_activation": "bipolar_sigmoid", "output_activation": "linear",
                "layout": "W1 (n_hidden x n_in, row-major), b1, W2 (n_out x n_hidden, row-major), b2",
                "in_range": self.in_norm.to_dict(), "out_range": self.out_norm.to_dict(),
                "weights": self._w.tolist(), "meta": dict(meta or {})}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], source: str = "<dict>") -> "MLP":
        if d.get("format") != WEIGHTS_FORMAT:
            raise ValueError(f"{source}: not an MLP weight file (format {d.get('format')!r}, "
                             f"expected {WEIGHTS_FORMAT!r})")
        try:
            return cls(d["sizes"], in_norm=Normaliser(d["in_range"]["lo"], d["in_range"]["hi"]),
                       out_norm=Normaliser(d["out_range"]["lo"], d["out_range"]["hi"]),
                       weights=d["weights"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{source}: bad MLP weight file: {exc}") from exc

    def to_json(self, meta: Mapping[str, Any] | None = None) -> str:
        """The weight file's text (what :meth:`save` writes)."""
        return json.dumps(self.to_dict(meta), indent=1, allow_nan=False) + "\n"

    def save(self, path: str | os.PathLike, meta: Mapping[str, Any] | None = None) -> Path:
        """Write the network to a JSON file, atomically and never through a planted link
        (:func:`afc_mujoco.fileio.atomic_write`: a new file of an unpredictable name, then a rename).

        Floats are written with ``repr`` (shortest round-trip form), so :meth:`load`
        restores the weights and ranges bit-exactly.  ``meta``: JSON-able provenance,
        e.g. ``{"command": "afc-mujoco identify ...", "seed": 3}``.
        """
        from ..fileio import atomic_write
        path = Path(path)
        atomic_write(path, self.to_json(meta))
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> "MLP":
        """Read a network written by :meth:`save`; a bad file raises ``ValueError`` naming it."""
        path = Path(path)
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: not JSON: {exc}") from exc
        return cls.from_dict(d, source=str(path))

    def __repr__(self) -> str:
        return f"MLP(sizes={self.sizes}, in_norm={self.in_norm}, out_norm={self.out_norm})"


class BackProp:
    """Gradient descent with momentum (seed ch. 4 eq. 2, sign corrected to descend).

    mlp: the network to train (its weights are updated in place).
    lr: learning rate α > 0 (the seed: 0 < α < 1), dimensionless — E and w are in normalised units.
    momentum: β in [0, 1).
    """

    def __init__(self, mlp: MLP, lr: float = 0.1, momentum: float = 0.9):
        if not lr > 0.0:
            raise ValueError(f"BackProp: lr must be > 0, got {lr}")
        if not 0.0 <= momentum < 1.0:
            raise ValueError(f"BackProp: momentum must be in [0, 1), got {momentum}")
        self.mlp, self.lr, self.momentum = mlp, float(lr), float(momentum)
        self.dw = np.zeros(mlp.n_weights)

    def reset(self) -> None:
        """Forget the previous step (the momentum memory)."""
        self.dw[:] = 0.0

    def step_batch(self, X: Array, Y: Array) -> float:
        """One update on a batch (N, n_in), (N, n_out) [physical]; returns E before the step."""
        E, grad = self.mlp.loss_and_gradient(X, Y)
        self.dw *= self.momentum
        self.dw -= self.lr * grad
        self.mlp.w = self.mlp.w + self.dw
        return E

    def step(self, x: Array, y: Array) -> float:
        """One per-sample update: x (n_in,), y (n_out,) [physical]; returns E before the step."""
        return self.step_batch(np.asarray(x, dtype=float)[None, :], np.asarray(y, dtype=float)[None, :])


def train_bp(mlp: MLP, X: Array, Y: Array, *, epochs: int, lr: float = 0.1, momentum: float = 0.9,
             batch_size: int | None = None, rng: np.random.Generator | None = None) -> Array:
    """Back-propagation training over ``epochs`` passes of (X, Y) [physical units].

    batch_size: None = full-batch updates; 1 = per-sample; else mini-batches. When
        smaller than N, the pattern order is shuffled every epoch with ``rng`` (required).
    Returns the loss E (unit range, as :meth:`MLP.loss`) after every epoch, shape (epochs,).
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    Y = np.asarray(Y, dtype=float).reshape(X.shape[0], -1)
    n = X.shape[0]
    bs = n if batch_size is None else int(batch_size)
    if bs < 1:
        raise ValueError(f"train_bp: batch_size must be >= 1, got {batch_size}")
    if bs < n and rng is None:
        raise ValueError("train_bp: mini-batch training shuffles the patterns: pass `rng`")
    opt = BackProp(mlp, lr=lr, momentum=momentum)
    history = np.empty(int(epochs))
    for ep in range(int(epochs)):
        order = rng.permutation(n) if bs < n else np.arange(n)
        for s in range(0, n, bs):
            idx = order[s:s + bs]
            opt.step_batch(X[idx], Y[idx])
        history[ep] = mlp.loss(X, Y)
    return history


def batch_loss(mlp: MLP, weights: Array, X: Array, Y: Array) -> Array:
    """Loss E (as :meth:`MLP.loss`) of many weight vectors at once — a PSO objective.

    weights: (P, n_weights) candidate flat weight vectors (one per particle);
    X (N, n_in), Y (N, n_out) [physical]. Returns (P,); non-finite losses become +inf.
    Uses ``mlp`` for its architecture and normalisation only (its weights are untouched).
    """
    Wt = np.atleast_2d(np.asarray(weights, dtype=float))
    if Wt.shape[1] != mlp.n_weights:
        raise ValueError(f"batch_loss: weights must be (P, {mlp.n_weights}), got {Wt.shape}")
    U, D = mlp._unit_data(X, Y)
    ni, nh, no = mlp.sizes
    p = Wt.shape[0]
    o1, o2, o3 = nh * ni, nh * ni + nh, nh * ni + nh + no * nh
    W1 = Wt[:, :o1].reshape(p, nh, ni)
    W2 = Wt[:, o2:o3].reshape(p, no, nh)
    with np.errstate(over="ignore", invalid="ignore"):
        H = np.tanh(0.5 * (np.einsum("pji,ni->pnj", W1, U) + Wt[:, None, o1:o2]))
        R = np.einsum("pkj,pnj->pnk", W2, H) + Wt[:, None, o3:] - D[None]
        E = 0.5 * np.sum(R * R, axis=(1, 2)) / U.shape[0]
    return np.where(np.isfinite(E), E, np.inf)
