"""Relay auto-tuning of the force loop (Åström & Hägglund 1984; seed ch. 7 eq. 8).

The experiment runs on the rig itself (body free, road as in the scenario,
usually flat): the force loop is replaced by a relay with hysteresis on the
force error,

    u = +d  if e_n > +eps,   u = -d  if e_n < -eps,   (else hold)
    e_n = (f_ref - f_act) / F_ref

(plus the force loop's feed-forward compensation, if the scenario has one),
which drives the strut force into a limit cycle of amplitude a (normalised by
F_ref) and period P_u.  The describing function of the relay gives the
critical gain K_u = 4 d / (π a) (eq. 8), and Ziegler-Nichols' PI rule the
force-loop gains in the normalised units of :mod:`afc_mujoco.controllers.force_loop`:

    Kp = 0.45 K_u,    Ki = Kp / T_i,  T_i = P_u / 1.2.

``afc-mujoco tune-force SCENARIO.toml`` runs it and writes the gains as a
scenario fragment (``[force_loop]`` table) to merge into a scenario.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .controllers.force_loop import ForceLoop
from .scenario import ActuatorConfig, Scenario, parse_scenario

__all__ = ["RelayResult", "relay_experiment", "fragment"]


@dataclass
class RelayResult:
    relay_amplitude: float     # d, normalised command [-]
    hysteresis: float          # eps, normalised force [-]
    amplitude: float           # a, normalised force oscillation amplitude [-]
    period: float              # P_u [s]
    k_u: float                 # critical gain [-]
    kp: float                  # Ziegler-Nichols PI, normalised [-]
    ki: float                  # [1/s]
    f_ref: float               # force scale F_ref [N]
    cycles: int                # limit cycles measured


class _Relay:
    """The relay, plus the force loop's feed-forward compensation when the
    scenario uses one (so the experiment sees the loop the PI will close)."""

    def __init__(self, model, d, eps, loop_params, dt):
        self.f_ref = model.force_scale
        self.u_max = max(abs(model.command_range[0]), abs(model.command_range[1]))
        self.d, self.eps = d, eps
        self.ff = ForceLoop(loop_params, model, dt)
        self.state = 1.0

    def reset(self):
        self.state = 1.0
        self.ff.reset()

    def __call__(self, f_cmd, obs):
        e = (f_cmd - obs["f_act"]) / self.f_ref
        if e > self.eps:
            self.state = 1.0
        elif e < -self.eps:
            self.state = -1.0
        u = (self.state * self.d + self.ff.feedforward(obs)) * self.u_max
        return max(-self.u_max, min(self.u_max, u))


def relay_experiment(sc: Scenario, d: float = 0.1, eps: float = 0.005, settle: float = 0.5,
                     duration: float = 2.0, bias: float = 0.0) -> RelayResult:
    """Run the relay on the scenario's rig and actuator (its first controller is
    replaced by a constant force reference ``bias`` [N])."""
    from .simulation import simulate_run

    if not sc.actuator.dynamic:
        raise ValueError("tune-force needs a dynamic actuator model ([actuator] kind: "
                         f"{', '.join(ActuatorConfig.DYNAMIC)})")
    raw = sc.model_dump(mode="json")
    # only the actuator keys the file set: the others do not apply to its kind
    raw["actuator"] = sc.actuator.model_dump(mode="json", exclude_unset=True)
    raw["duration"] = duration
    raw["controllers"] = [{"kind": "force_reference", "amplitude": 0.0, "bias": bias, "name": "relay"}]
    raw["output"] = {"record": False, "figures": False, "timeseries": "csv"}
    exp = parse_scenario(raw, source=sc.source, base_dir=sc.base_dir)
    holder = {}

    def factory(model):
        holder["relay"] = _Relay(model, d, eps, exp.force_loop, exp.sim.control_timestep)
        return holder["relay"]

    run = simulate_run(exp, force_loop=factory)
    relay = holder["relay"]
    ts = run.timeseries
    m = ts["t"] >= settle
    t, f = ts["t"][m], (ts["f_act"][m] - bias) / relay.f_ref
    f = f - np.mean(f)
    up = np.where((f[:-1] < 0) & (f[1:] >= 0))[0]
    if len(up) < 3:
        raise ValueError(f"the relay produced no sustained oscillation in {duration} s "
                         f"(crossings: {len(up)}); try a larger relay amplitude d")
    # interpolated upward zero crossings -> period; amplitude from peaks per cycle
    tc = t[up] + (t[up + 1] - t[up]) * (-f[up]) / (f[up + 1] - f[up])
    period = float(np.mean(np.diff(tc)))
    amps = [0.5 * (f[a:b].max() - f[a:b].min()) for a, b in zip(up[:-1], up[1:])]
    a = float(np.mean(amps))
    k_u = 4.0 * d / (math.pi * a)
    kp = 0.45 * k_u
    ki = kp / (period / 1.2)
    return RelayResult(d, eps, a, period, k_u, kp, ki, relay.f_ref, len(up) - 1)


def fragment(res: RelayResult, scenario_name: str) -> str:
    """The ``[force_loop]`` scenario fragment with the tuned gains."""
    return (
        f"# Force-loop gains from a relay experiment on {scenario_name} (afc-mujoco tune-force):\n"
        f"# relay d = {res.relay_amplitude:g}, hysteresis {res.hysteresis:g} (normalised), "
        f"limit cycle a = {res.amplitude:.4g} x F_ref ({res.f_ref:.1f} N), P_u = {res.period * 1e3:.2f} ms, "
        f"K_u = 4d/(pi a) = {res.k_u:.4g}\n"
        f"# Ziegler-Nichols PI: Kp = 0.45 K_u, Ki = Kp / (P_u / 1.2)  (normalised units)\n"
        f"[force_loop]\nkp = {res.kp:.6g}\nki = {res.ki:.6g}\n")
