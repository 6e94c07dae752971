"""``force_reference``: an open-loop desired-force signal, for force-tracking
tests of an actuator and its force loop on the rig (seed ch. 5 and 7: "the
validation of the force tracking capability is based on sinusoidal, square
wave, saw tooth [and chirp] input forcing functions").

    shape = "sine" | "square" | "sawtooth" | "chirp"
    f_cmd(t) = bias + amplitude · w(t - start)     (0 before start)

``chirp`` sweeps linearly from ``frequency`` to ``frequency_end`` over
``duration``.  The square wave's edges are ideal steps (a force command may
jump; the actuator cannot).
"""

from __future__ import annotations

import math
from typing import Literal, Optional

from pydantic import Field

from .base import Controller, ParamsBase, register

__all__ = ["ForceReference"]


@register
class ForceReference(Controller):
    """Open-loop force command: sine, square, sawtooth or chirp (force tracking)."""

    kind = "force_reference"
    open_loop = True

    class Params(ParamsBase):
        shape: Literal["sine", "square", "sawtooth", "chirp"] = "sine"
        amplitude: float = Field(1000.0, description="[N]")
        frequency: float = Field(1.5, gt=0, description="[Hz] (chirp: start frequency)")
        frequency_end: float = Field(10.0, gt=0, description="chirp: end frequency [Hz]")
        duration: Optional[float] = Field(None, gt=0, description="chirp: sweep time [s] (default 10 s)")
        bias: float = Field(0.0, description="[N]")
        start: float = Field(0.0, ge=0, description="[s]")

    def __call__(self, obs) -> float:
        p = self.params
        tau = obs["t"] - p.start
        if tau < 0:
            return 0.0
        if p.shape == "sine":
            w = math.sin(2 * math.pi * p.frequency * tau)
        elif p.shape == "square":
            w = 1.0 if math.sin(2 * math.pi * p.frequency * tau) >= 0 else -1.0
        elif p.shape == "sawtooth":
            ph = (p.frequency * tau) % 1.0
            w = 2.0 * ph - 1.0
        else:
            T = p.duration or 10.0
            tt = min(tau, T)
            w = math.sin(2 * math.pi * (p.frequency * tt + 0.5 * (p.frequency_end - p.frequency) / T * tt * tt))
            if tau > T:
                w = 0.0
        return p.bias + p.amplitude * w
