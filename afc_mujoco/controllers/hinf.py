"""``hinf``: an H∞ output-feedback controller on suspension deflection and body acceleration.

Designed once, in ``__init__``, from the *nominal* rig (``context.rig``) on the
linear quarter car of :func:`afc_mujoco.linear.relative_state_space`, by
python-control's ``hinfsyn`` on the augmented plant

    disturbances  ż_r = r_0 w (road velocity),  n_d, n_a (sensor noise, unit)
    performance   z_acc   = W_a(s) z̈_s,         W_a = k_a ω_a/(s + ω_a)
                  z_defl  = k_d (z_s − z_u)
                  z_tyre  = k_t (z_u − z_r)
                  z_force = W_f(s) f,           W_f = k_f (1 + s/ω_f)/(1 + s/(ρ ω_f))
    measurements  y = [z_s − z_u + σ_d n_d,  z̈_s + σ_a n_a]

W_a weights the body acceleration in the comfort band below ω_a; W_f lets the
force act at low frequency and makes it ρ times dearer above ω_f, which keeps
the controller's bandwidth below what the sampling allows.  The plant is
solved in scaled units (mm for deflections and kN for the force: the SLICOT
Riccati solvers misjudge the optimal γ by an order of magnitude in SI here).

``hinfsyn`` gives the optimal γ*.  The optimal controller itself sits on the
edge (its Riccati solution is singular, its poles reach the right half plane),
so the controller used is SLICOT's central controller at ``gamma_factor`` × γ*
(``sb10ad`` with job 4: the routine ``hinfsyn`` calls, at a given γ).  It is
discretised at the control period with Tustin's rule (``control.c2d``) and run
as a discrete LTI policy (:class:`~afc_mujoco.controllers.discrete.LTIPolicy`).
The design is refused if its sampled closed loop with the nominal linear rig
is not stable.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from pydantic import Field

from .. import linear
from .base import Controller, ParamsBase, register
from .discrete import LTIPolicy, closed_loop, loop_eigenvalues

__all__ = ["HInf", "HInfParams", "HInfDesign", "augmented_plant", "design_hinf"]

#: The controller's measurements, in the order of y.
CHANNELS = ("susp_defl", "body_acc")

# Design units: deflections in mm, velocities in cm/s, force in kN.
_STATE_SCALE = np.array([1e3, 1e2, 1e3, 1e2])
_FORCE_UNIT = 1e3   # [N]
_DEFL_UNIT = 1e-3   # [m]


class HInfParams(ParamsBase):
    road_velocity_scale: float = Field(0.1, gt=0, description="road velocity r_0 per unit disturbance [m/s]")
    acc_weight: float = Field(2.0, gt=0, description="body acceleration weight k_a [1/(m/s^2)]")
    acc_corner: float = Field(4.0, gt=0, description="corner f_a of the body acceleration weight [Hz]")
    travel_weight: float = Field(33.3, ge=0, description="suspension travel weight k_d [1/m] (1/0.03 m)")
    tyre_weight: float = Field(125.0, ge=0, description="tyre deflection weight k_t [1/m] (1/0.008 m)")
    force_weight: float = Field(5e-4, gt=0, description="low-frequency force weight k_f [1/N] (1/2000 N)")
    force_corner: float = Field(10.0, gt=0, description="corner f_f above which force gets dearer [Hz]")
    force_rise: float = Field(10.0, gt=1, description="high- to low-frequency ratio ρ of the force weight [-]")
    defl_noise: float = Field(1e-3, gt=0, description="suspension LVDT noise scale σ_d [m]")
    acc_noise: float = Field(0.5, gt=0, description="accelerometer noise scale σ_a [m/s^2]")
    gamma_factor: float = Field(2.0, gt=1, description="design γ over the optimal γ* of hinfsyn [-]")


class HInfDesign:
    """A design: the continuous controller K (SI: [m, m/s^2] -> N, u = K y),
    the optimal γ* and the design γ [-], and the sampled policy."""

    def __init__(self, K, gamma_opt: float, gamma: float, policy: LTIPolicy):
        self.K, self.gamma_opt, self.gamma, self.policy = K, gamma_opt, gamma, policy


def augmented_plant(q: linear.QuarterCar, p: HInfParams):
    """The generalised plant P (scaled units), inputs [w, n_d, n_a, u_kN],
    outputs [z_acc, z_defl, z_tyre, z_force, y_defl_mm, y_acc]."""
    import control

    A, B, C, D = linear.relative_state_space(q)
    T = np.diag(_STATE_SCALE)
    Ti = np.diag(1.0 / _STATE_SCALE)
    Sy = np.diag([1.0, 1.0, 1.0 / _DEFL_UNIT, 1.0 / _DEFL_UNIT])  # outputs: mm for deflections
    Su = np.diag([1.0, _FORCE_UNIT])                              # inputs: force in kN
    G = control.ss(T @ A @ Ti, T @ B @ Su, Sy @ C @ Ti, Sy @ D @ Su,
                   inputs=list(linear.REL_INPUTS), outputs=list(linear.REL_OUTPUTS))
    wa, wf = 2.0 * math.pi * p.acc_corner, 2.0 * math.pi * p.force_corner
    rho = p.force_rise
    kf = p.force_weight * _FORCE_UNIT  # per kN
    Wa = control.ss(control.tf([p.acc_weight * wa], [1.0, wa]), inputs="body_acc", outputs="z_acc")
    Wf = control.ss(control.tf([kf * rho, kf * rho * wf], [1.0, rho * wf]), inputs="f_act", outputs="z_force")
    gain = lambda k, i, o: control.ss([], [], [], np.atleast_2d(k), inputs=i, outputs=o)
    parts = [G, Wa, Wf,
             gain(p.road_velocity_scale, "w_road", "zd_r"),
             gain(p.travel_weight * _DEFL_UNIT, "susp_defl", "z_defl"),
             gain(p.tyre_weight * _DEFL_UNIT, "tyre_defl", "z_tyre"),
             gain([[1.0, p.defl_noise / _DEFL_UNIT]], ["susp_defl", "n_defl"], "y_defl"),
             gain([[1.0, p.acc_noise]], ["body_acc", "n_acc"], "y_acc")]
    with warnings.catch_warnings():  # wheel_acc is not used: interconnect says so
        warnings.simplefilter("ignore", UserWarning)
        return control.interconnect(parts, inplist=["w_road", "n_defl", "n_acc", "f_act"],
                                    outlist=["z_acc", "z_defl", "z_tyre", "z_force", "y_defl", "y_acc"])


def design_hinf(q: linear.QuarterCar, p: HInfParams, dt: float) -> HInfDesign:
    """The H∞ controller for quarter car ``q``, sampled at period dt [s]."""
    import control
    from slycot import sb10ad
    from slycot.exceptions import SlycotError

    P = augmented_plant(q, p)
    _, _, gamma_opt, _ = control.hinfsyn(P, 2, 1)
    gamma = p.gamma_factor * float(gamma_opt)
    A, B, C, D = (np.asarray(m) for m in (P.A, P.B, P.C, P.D))
    try:
        _, Ak, Bk, Ck, Dk, *_ = sb10ad(P.nstates, P.ninputs, P.noutputs, 1, 2, gamma, A, B, C, D, job=4)
    except SlycotError as exc:
        raise ValueError(f"hinf: no stabilising controller at gamma = {gamma:.4g} "
                         f"({p.gamma_factor} x gamma* = {float(gamma_opt):.4g}); raise gamma_factor "
                         f"or change the weights ({str(exc).strip()})") from None
    # Back to SI: y = [m, m/s^2] -> [mm, m/s^2]; u kN -> N.
    Sy = np.diag([1.0 / _DEFL_UNIT, 1.0])
    K = control.ss(Ak, Bk @ Sy, _FORCE_UNIT * Ck, _FORCE_UNIT * Dk @ Sy,
                   inputs=list(CHANNELS), outputs=["f_cmd"], name="hinf")
    Kd = control.c2d(K, dt, "tustin")
    policy = LTIPolicy(Kd.A, Kd.B, Kd.C, Kd.D, CHANNELS)
    radius = float(np.max(np.abs(loop_eigenvalues(closed_loop(q, dt, policy)))))
    if not radius < 1.0:
        raise ValueError(f"hinf: the design sampled at {dt} s is unstable on the nominal linear rig "
                         f"(spectral radius {radius:.6f}); lower force_corner or raise force_weight")
    return HInfDesign(K, float(gamma_opt), gamma, policy)


@register
class HInf(Controller):
    """H∞ output feedback on suspension deflection and body acceleration."""

    kind = "hinf"
    Params = HInfParams

    def __init__(self, params, context):
        super().__init__(params, context)
        q = linear.QuarterCar.from_mapping(context.rig.as_dict())
        self.design = design_hinf(q, params, context.dt)
        self.policy = self.design.policy

    def reset(self):
        self.policy.reset()

    def __call__(self, obs) -> float:
        return self.policy(obs)
