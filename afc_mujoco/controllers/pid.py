"""``pid``: the classic outer loop on body displacement.

    e = r - z_s           (r: the set value [m], 0 = the static equilibrium)
    F = Kp e + Ki ∫e dt - Kd ż_s_f

Sensors: ``body_disp`` (LVDT frame-to-body).  The derivative acts on the
measurement (no derivative kick at set-value changes) through a first-order
filter of time constant ``tau_d``; the integral is clamped so that |Ki ∫e| never
exceeds ``force_limit`` (anti-windup); the output is saturated at
±``force_limit`` when one is given.

Units of the gains: N per ``gain_unit`` metres of displacement.  The seed
prints its gains without units (K_p 35, K_i 1.9, K_d 360 in chapter 7; P 7,
I 13, D 48-55 in the appendix experiments).  Its simulation models are set up
in SI (every parameter table is in kg, N/m, N s/m, Pa), so the default reads
the printed gains as SI on the body displacement: ``gain_unit = 1`` gives
Kp = 35 N/m, Ki = 1.9 N/(m s), Kd = 360 N s/m -- a light loop beside the
suspension's own k_s and b_s, in line with B_sky = 3000 N s/m being the main
damping term of the same chapter.  ``gain_unit = 0.01`` reads them per
centimetre (x100: Kp = 3 500 N/m, Kd = 36 000 N s/m, a very stiff loop that
beats passive by ~95 % with an ideal actuator but asks more force bandwidth
than the hydraulic strut has); see the README's "Choices" section.
"""

from __future__ import annotations

import math
from typing import Optional

from pydantic import Field

from .base import Controller, ParamsBase, register

__all__ = ["PID", "PIDParams", "PIDCore"]


class PIDParams(ParamsBase):
    kp: float = Field(35.0, description="proportional gain [N per gain_unit of displacement]")
    ki: float = Field(1.9, description="integral gain [N/(gain_unit s)]")
    kd: float = Field(360.0, description="derivative gain [N s/gain_unit]")
    gain_unit: float = Field(1.0, gt=0, description="displacement unit of the gains [m] (1: SI; 0.01: per cm)")
    setpoint: float = Field(0.0, description="set value r of the body displacement [m]")
    setpoint_steps: list[tuple[float, float]] = Field(
        default_factory=list, description="set-value changes [[t [s], r [m]], ...]: r holds from each t on")
    tau_d: float = Field(0.005, gt=0, description="derivative filter time constant [s]")
    force_limit: Optional[float] = Field(None, gt=0, description="output saturation [N] (none: unlimited)")


class PIDCore:
    """A discrete PID on a measured displacement (SI gains), reusable by
    compositions.  ``__call__(y, r) -> F`` once per control period ``dt``."""

    def __init__(self, kp: float, ki: float, kd: float, dt: float, tau_d: float,
                 force_limit: float | None = None):
        self.kp, self.ki, self.kd, self.dt = kp, ki, kd, dt
        self.alpha = math.exp(-dt / tau_d)      # derivative filter pole
        self.limit = force_limit if force_limit is not None else math.inf
        self.reset()

    def reset(self):
        self.integral = 0.0
        self.y_prev = None
        self.dy = 0.0

    def __call__(self, y: float, r: float = 0.0) -> float:
        e = r - y
        if self.y_prev is not None:
            raw = (y - self.y_prev) / self.dt
            self.dy = self.alpha * self.dy + (1.0 - self.alpha) * raw
        self.y_prev = y
        self.integral += e * self.dt
        if self.ki != 0.0:
            cap = self.limit / abs(self.ki)
            if self.integral > cap:
                self.integral = cap
            elif self.integral < -cap:
                self.integral = -cap
        f = self.kp * e + self.ki * self.integral - self.kd * self.dy
        if f > self.limit:
            return self.limit
        if f < -self.limit:
            return -self.limit
        return f


def pid_core(p: PIDParams, dt: float) -> PIDCore:
    s = 1.0 / p.gain_unit
    return PIDCore(p.kp * s, p.ki * s, p.kd * s, dt, p.tau_d, p.force_limit)


@register
class PID(Controller):
    """PID on body displacement (seed chapter 7 gains K_p 35, K_i 1.9, K_d 360, SI)."""

    kind = "pid"
    Params = PIDParams

    def __init__(self, params, context):
        super().__init__(params, context)
        self.core = pid_core(params, context.dt)

    def reset(self):
        self.core.reset()

    def __call__(self, obs) -> float:
        return self.core(obs["body_disp"], setpoint_at(self.params, obs["t"]))


def setpoint_at(p: PIDParams, t: float) -> float:
    """The set value [m] at time t [s] (``setpoint``, then ``setpoint_steps``)."""
    r = p.setpoint
    for t_i, r_i in p.setpoint_steps:
        if t >= t_i - 1e-12:
            r = r_i
    return r
