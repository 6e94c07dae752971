"""Analogue filters of the measurement chain, run at the physics rate.

A transducer's own bandwidth and the anti-alias filter ahead of the A/D act on
the continuous signal, before it is sampled; the rig realises them as discrete
filters stepped at every physics step h (2 kHz on the 100 Hz experiment), far
above the corners they model, so the samples the controller reads carry their
gain and phase and whatever they let alias.

Both are bilinear (Tustin) transforms with the corner pre-warped,
K = tan(pi f_c h): the discrete response is exactly -3 dB at the stated corner
f_c [Hz] (and 0 dB at DC), whatever the physics step.

* :class:`FirstOrder` -- a transducer's bandwidth: H(s) = 1 / (1 + s/w_c);
* :class:`Butterworth2` -- the anti-alias filter: 2nd-order Butterworth,
  H(s) = 1 / (1 + sqrt(2) s/w_c + (s/w_c)^2), -12 dB/octave above f_c.

Each starts at rest on its first input (output = input: the rig starts at its
static equilibrium) and works on plain floats (a few hundred ns a step).
"""

from __future__ import annotations

import math

__all__ = ["FirstOrder", "Butterworth2", "prewarp"]


def prewarp(corner: float, h: float) -> float:
    """K = tan(pi f_c h) for a corner f_c [Hz] and step h [s]; f_c must be below 1/(2h)."""
    if not 0.0 < corner < 0.5 / h:
        raise ValueError(f"filter corner {corner!r} Hz must be in (0, {0.5 / h:g}) Hz "
                         f"(below half the {1.0 / h:g} Hz physics rate)")
    return math.tan(math.pi * corner * h)


class FirstOrder:
    """First-order low-pass, -3 dB at ``corner`` [Hz], stepped every ``h`` [s]."""

    def __init__(self, corner: float, h: float):
        k = prewarp(corner, h)
        self.a = k / (1.0 + k)
        self.b = (1.0 - k) / (1.0 + k)
        self.reset()

    def reset(self):
        self.x = None
        self.y = 0.0

    def __call__(self, x: float) -> float:
        if self.x is None:
            self.x = self.y = x
            return x
        self.y = self.a * (x + self.x) + self.b * self.y
        self.x = x
        return self.y


class Butterworth2:
    """Second-order Butterworth low-pass, -3 dB at ``corner`` [Hz], stepped every ``h`` [s]."""

    def __init__(self, corner: float, h: float):
        k = prewarp(corner, h)
        r2 = math.sqrt(2.0)
        n = 1.0 / (1.0 + r2 * k + k * k)
        self.b0 = k * k * n
        self.a1 = 2.0 * (k * k - 1.0) * n
        self.a2 = (1.0 - r2 * k + k * k) * n
        self.reset()

    def reset(self):
        self.s1 = self.s2 = 0.0
        self.started = False

    def __call__(self, x: float) -> float:
        # direct form II transposed, b = b0 (1, 2, 1)
        if not self.started:
            # at rest on x: y = x, and the states that keep it there
            self.started = True
            self.s1 = x * (1.0 - self.b0)
            self.s2 = x * (self.b0 - self.a2)
            return x
        y = self.b0 * x + self.s1
        self.s1 = 2.0 * self.b0 * x - self.a1 * y + self.s2
        self.s2 = self.b0 * x - self.a2 * y
        return y
