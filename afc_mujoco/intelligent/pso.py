"""Particle swarm optimisation (seed ch. 4 eqs. 3–6; Kennedy & Eberhart 1995).

Global-best PSO over a box ``[lo, hi]`` in ``dim`` dimensions, minimising a
*vectorised* objective ``f_batch(X) -> f`` that takes all particle positions at
once, X (n_particles, dim) → f (n_particles,).  Per iteration k::

    v ← w v + c1 r1 ∘ (pbest - x) + c2 r2 ∘ (gbest - x)      (eq. 5)
    v ← clip(v, -v_max, v_max)                                velocity clamp
    x ← x + v                                                 (eq. 6)
    x outside [lo, hi] → put on the bound, that velocity component ← 0

r1, r2 are independent U(0, 1) for every particle *and* dimension.  The seed's Δt
(eqs. 4–6) is the iteration, Δt = 1.  Defaults are the seed's settings: 50
particles, c1 = c2 = 1.25, w = 0.35.

Choices where the seed is vague or odd:
  * initial positions uniform in the box (eq. 3); initial velocities uniform in
    [-v_max, v_max] — eq. 4 prints v0 = (random *position*)/Δt, which for a box not
    centred on 0 gives every particle a drift towards +x;
  * v_max = ``v_max_frac`` (default 0.2) × (hi - lo) per dimension;
  * non-finite objective values count as +inf (such a particle never becomes best);
  * pbest is replaced only on strict improvement; ties for gbest go to the lowest index.

Deterministic: all randomness is drawn from the ``rng`` passed in, in a fixed order.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["minimise", "PSO_DEFAULTS"]

Array = np.ndarray

#: The seed's settings (ch. 4, §5): particles, cognitive c1, social c2, inertia w.
PSO_DEFAULTS = {"n_particles": 50, "c1": 1.25, "c2": 1.25, "w": 0.35}


def _bounds(bounds, dim: int) -> tuple[Array, Array]:
    b = np.asarray(bounds, dtype=float)
    if b.shape == (2,):
        lo, hi = np.full(dim, b[0]), np.full(dim, b[1])
    elif b.shape == (dim, 2):
        lo, hi = b[:, 0].copy(), b[:, 1].copy()
    elif b.shape == (2, dim):
        lo, hi = b[0].copy(), b[1].copy()
    else:
        raise ValueError(f"minimise: bounds must be (lo, hi), (dim, 2) or (2, dim); got shape {b.shape}")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
        raise ValueError(f"minimise: need finite bounds with hi > lo, got lo={lo.tolist()} hi={hi.tolist()}")
    return lo, hi


def _evaluate(f_batch: Callable[[Array], Array], X: Array) -> Array:
    f = np.asarray(f_batch(X), dtype=float).reshape(-1)
    if f.shape != (X.shape[0],):
        raise ValueError(f"minimise: f_batch must return ({X.shape[0]},) values, got {f.shape}")
    return np.where(np.isfinite(f), f, np.inf)


def minimise(f_batch: Callable[[Array], Array], dim: int, bounds, n_iter: int,
             rng: np.random.Generator, *, n_particles: int = 50, c1: float = 1.25, c2: float = 1.25,
             w: float = 0.35, v_max_frac: float = 0.2, x0: Array | None = None,
             target: float | None = None) -> tuple[Array, float, Array]:
    """Minimise ``f_batch`` over a box by particle swarm optimisation.

    f_batch: objective over all particles, (n_particles, dim) → (n_particles,).
    dim: number of decision variables.
    bounds: ``(lo, hi)`` scalars for every dimension, or per-dimension as (dim, 2) /
        (2, dim) [units of the variables].
    n_iter: number of velocity/position updates (the initial swarm is not counted).
    rng: ``numpy.random.Generator`` — the only source of randomness.
    n_particles, c1, c2, w: swarm size, cognitive and social factors, inertia (seed defaults).
    v_max_frac: velocity clamp as a fraction of each dimension's range (0, 1].
    x0: optional (dim,) position given to particle 0 (e.g. a back-propagation solution).
    target: stop early once the best value is <= target.

    Returns ``(best_x (dim,), best_f, history)``; ``history[k]`` is the best value after
    k iterations (``history[0]``: the initial swarm), length ``n_iter + 1`` unless stopped
    early.  ``history`` is non-increasing.
    """
    dim, n_iter, n_particles = int(dim), int(n_iter), int(n_particles)
    if dim < 1 or n_iter < 0 or n_particles < 1:
        raise ValueError(f"minimise: need dim >= 1, n_iter >= 0, n_particles >= 1; "
                         f"got {dim}, {n_iter}, {n_particles}")
    if not (w >= 0.0 and c1 >= 0.0 and c2 >= 0.0 and 0.0 < v_max_frac <= 1.0):
        raise ValueError(f"minimise: need w, c1, c2 >= 0 and 0 < v_max_frac <= 1; "
                         f"got w={w}, c1={c1}, c2={c2}, v_max_frac={v_max_frac}")
    lo, hi = _bounds(bounds, dim)
    v_max = v_max_frac * (hi - lo)

    x = lo + rng.random((n_particles, dim)) * (hi - lo)          # eq. 3
    v = (2.0 * rng.random((n_particles, dim)) - 1.0) * v_max
    if x0 is not None:
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != (dim,):
            raise ValueError(f"minimise: x0 must have shape ({dim},), got {x0.shape}")
        x[0] = np.clip(x0, lo, hi)
    f = _evaluate(f_batch, x)
    pbest, pbest_f = x.copy(), f.copy()
    g = int(np.argmin(pbest_f))
    gbest, gbest_f = pbest[g].copy(), float(pbest_f[g])
    history = [gbest_f]

    for _ in range(n_iter):
        if target is not None and gbest_f <= target:
            break
        r1 = rng.random((n_particles, dim))
        r2 = rng.random((n_particles, dim))
        v = w * v + c1 * r1 * (pbest - x) + c2 * r2 * (gbest - x)  # eq. 5
        np.clip(v, -v_max, v_max, out=v)
        x = x + v                                                   # eq. 6
        out = (x < lo) | (x > hi)
        if out.any():
            np.clip(x, lo, hi, out=x)
            v[out] = 0.0
        f = _evaluate(f_batch, x)
        better = f < pbest_f
        pbest[better], pbest_f[better] = x[better], f[better]
        g = int(np.argmin(pbest_f))
        if pbest_f[g] < gbest_f:
            gbest, gbest_f = pbest[g].copy(), float(pbest_f[g])
        history.append(gbest_f)
    return gbest, gbest_f, np.asarray(history)
