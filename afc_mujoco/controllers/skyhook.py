"""``skyhook``: F = -B_sky ż_s (Karnopp; seed ch. 7 eq. 11, B_sky ≈ 3000 N s/m).

A real rig has no absolute-velocity sensor: ż_s is estimated from the body
accelerometer by a leaky integrator

    v_{k+1} = λ v_k + dt a_k,   λ = exp(-dt / tau_leak)

i.e. 1/s above the corner 1/(2π tau_leak) (0.08 Hz for tau_leak = 2 s; the
phase error at the 1 Hz body mode is atan(1/(2π·1·2)) = 4.5°) and a bounded
drift below it (an accelerometer bias b gives at most b·tau_leak).
"""

from __future__ import annotations

import math

from pydantic import Field

from .base import Controller, ParamsBase, register

__all__ = ["Skyhook", "SkyhookParams", "LeakyIntegrator"]


class SkyhookParams(ParamsBase):
    b_sky: float = Field(3000.0, ge=0, description="skyhook damping B_sky [N s/m] (seed ch. 7: ~3000)")
    tau_leak: float = Field(2.0, gt=0, description="leaky-integrator time constant [s]")


class LeakyIntegrator:
    """Velocity [m/s] from acceleration samples [m/s^2] at period dt [s]."""

    def __init__(self, dt: float, tau_leak: float):
        self.dt = dt
        self.lam = math.exp(-dt / tau_leak)
        self.v = 0.0

    def reset(self):
        self.v = 0.0

    def __call__(self, a: float) -> float:
        self.v = self.lam * self.v + self.dt * a
        return self.v


@register
class Skyhook(Controller):
    """Skyhook damper with the body velocity estimated from the accelerometer."""

    kind = "skyhook"
    Params = SkyhookParams

    def __init__(self, params, context):
        super().__init__(params, context)
        self.vel = LeakyIntegrator(context.dt, params.tau_leak)

    def reset(self):
        self.vel.reset()

    def __call__(self, obs) -> float:
        return -self.params.b_sky * self.vel(obs["body_acc"])
