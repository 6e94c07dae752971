"""Ideal force actuator: the commanded force through a first-order lag.

Equations (one state, the force f [N]; command f_cmd [N]):

    f' = (clip(f_cmd, -f_max, f_max) - f) / tau        force = f

tau [s] is the force-loop time constant, f_max [N] the saturation.  tau must be
> 0 here: the lag-free ideal actuator (force = command, no state) needs no ODE,
and the rig realises it with MuJoCo's native ``motor`` (``afc_mujoco.actuation``,
which also offers the lag through MuJoCo's exact ``filterexact`` dynamics).
This model is the same lag written against the ActuatorModel protocol, for
comparisons, sweeps and the contract tests that treat all actuators alike.

Parameters (``params/ideal_default.toml``): tau = 0.0046 s, the servo-valve time
constant of the seed's chapter 5 table, so that "ideal" and "hydraulic" share
the bandwidth of the valve; f_max = A*P_s = 3464.7 N of the same table, the
largest force the seed's hydraulic strut can make.
"""

from __future__ import annotations

from dataclasses import dataclass

from .base import register_model
from .parameters import load_params, spec
from .stability import max_stable_timestep

__all__ = ["IdealParams", "IdealActuator"]


@dataclass(frozen=True)
class IdealParams:
    """Parameters of the ideal actuator (SI)."""

    tau: float = spec("s", ">0", "time constant of the force lag")
    force_max: float = spec("N", ">0", "saturation of the commanded force")


@register_model("ideal")
class IdealActuator:
    """Force = command through a first-order lag of time constant tau [s].

    States: (f [N],); command f_cmd [N] in [-force_max, force_max].
    """

    name = "ideal"
    n_states = 1
    state_names = ("f [N]",)
    command_name = "f_cmd [N]"
    supply_pressure_param = None
    supports_flow_feedforward = False

    def __init__(self, params: IdealParams):
        self.params = params
        f = params.force_max
        self.command_range = (-f, f)
        self.state_bounds = ((-f, f),)
        self.force_scale = f
        self._k = (1.0 / params.tau, -f, f)
        # the lag alone: lambda = -1/tau (independent of the operating point)
        self.recommended_timestep = 0.5 * max_stable_timestep(self)

    @classmethod
    def from_params(cls, param_set: str = "default", **overrides) -> "IdealActuator":
        """Build from ``params/ideal_<param_set>.toml`` with overrides (SI)."""
        return cls(load_params(IdealParams, "ideal", param_set, overrides))

    def initial_state(self, stroke: float = 0.0) -> list[float]:
        """Zero force at zero command, whatever the stroke [m]."""
        return [0.0]

    def derivative(self, states, command, stroke, stroke_velocity):
        """[f'] [N/s] for command f_cmd [N]; stroke [m] and its velocity [m/s] are unused."""
        inv_tau, lo, hi = self._k
        u = lo if command < lo else hi if command > hi else command
        return [(u - states[0]) * inv_tau]

    def force(self, states):
        """The force state [N]."""
        return states[0]

    def pressure_force(self, states):
        """None: no chambers to measure."""
        return None
