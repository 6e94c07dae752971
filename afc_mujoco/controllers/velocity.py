"""Velocities from the rig's sensors: there is no velocity sensor on the rig.

:class:`RateEstimator` blends the difference of a displacement sensor (an LVDT) with
the integral of the matching acceleration (accelerometers), so its estimate has
neither the LVDT difference's noise at high frequency nor the integral's drift at low
frequency.  Used by the fuzzy schemes (:mod:`.fl`, :mod:`.af`), ``fnafc`` and
``sanafc``.
"""

from __future__ import annotations

import math

__all__ = ["RateEstimator"]


class RateEstimator:
    """Rate of a displacement sensor [m/s]: complementary filter of its difference
    (below 1/tau) and of an integrated acceleration (above), no lag at the crossover.

    ``__call__(x, a)``: x the displacement [m], a its second derivative [m/s^2].
    """

    def __init__(self, dt: float, tau: float):
        self.dt = dt
        self.alpha = math.exp(-dt / tau)
        self.reset()

    def reset(self):
        self.x_prev = None
        self.v = 0.0

    def __call__(self, x: float, a: float) -> float:
        if self.x_prev is not None:
            self.v = self.alpha * (self.v + self.dt * a) + (1.0 - self.alpha) * (x - self.x_prev) / self.dt
        self.x_prev = x
        return self.v
