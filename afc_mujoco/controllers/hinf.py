"""``hinf``: an H∞ output-feedback controller on suspension deflection and body acceleration.

Designed once, in ``__init__``, from the *nominal* rig (``context.rig``) on the
linear quarter car of :func:`afc_mujoco.linear.relative_state_space`, by
python-control's ``hinfsyn`` on the augmented plant

    disturbances  ż_r = r_0 w (road velocity),  n_d, n_a (sensor noise, unit)
    performance   z_acc   = W_a(s) z̈_s,         W_a = k_a ω_a/(s + ω_a)
                  z_defl  = k_d (z_s − z_u)
                  z_tyre  = k_t (z_u − z_r)
                  z_force = W_f(s) f,           W_f = k_f (1 + s/ω_f)/(1 + s/(ρ ω_f))
                  z_disp  = k_z (z_s − L z_r)     (only with disp_weight k_z > 0)
    measurements  y = [z_s − z_u + σ_d n_d,  z̈_s + σ_a n_a]   (with disp_weight: + [e + σ_d n_r])

W_a weights the body acceleration in the comfort band below ω_a; W_f lets the
force act at low frequency and makes it ρ times dearer above ω_f, which keeps
the controller's bandwidth below what the sampling allows.

z_disp weights the body displacement (the metrics' absolute z_s = (z_s − z_u) +
(z_u − z_r) + z_r) from a slowly moving reference, the road low-passed at
``disp_corner`` f_r: L = ω_r/(s + ω_r), so z_s − L z_r = (z_s − z_u) + (z_u − z_r)
+ e with e = s/(s + ω_r) z_r, a stable state ė = ż_r − ω_r e added to the
generalised plant.  The absolute z_s itself cannot be weighted: with the road
velocity as the disturbance, z_s ≈ z_r = ż_r/s at low frequency for any
controller (no strut force moves the road), so the closed-loop H∞ norm is
infinite, and the road height is an uncontrollable mode on the imaginary axis
(hinfsyn needs (A, B_2) stabilisable).  With the high-pass the norm is finite
(|e/ż_r| <= 1/ω_r) and the mode stable.  e does not show in the suspension
LVDT or the body accelerometer, so a controller on those alone cannot act on it
(γ* >= r_0 k_z/ω_r, the whole z_disp at DC); the term therefore adds the road
LVDT: the controller reads ``road_disp`` and passes it through the same
high-pass, so its third measurement is e (noise σ_d, the LVDTs' scale).
disp_weight 0 (the default) leaves the plant, the measurements and the
controller as they were, to the bit.  The plant is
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
from typing import Optional

from pydantic import Field, model_validator

from .. import linear
from .base import Controller, ParamsBase, register
from .discrete import LTIPolicy, designed, closed_loop, loop_eigenvalues
from .lqr import DEFAULT_DISP_CORNER

__all__ = ["HInf", "HInfParams", "HInfDesign", "augmented_plant", "design_hinf"]

#: The controller's measurements, in the order of y.
CHANNELS = ("susp_defl", "body_acc")
#: With the body-displacement term: the road LVDT too (high-passed inside the controller).
DISP_CHANNELS = ("susp_defl", "body_acc", "road_disp")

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
    disp_weight: float = Field(0.0, ge=0, description="body displacement weight k_z [1/m] (absolute z_s "
                                                      "from a road reference low-passed at disp_corner); "
                                                      "0: no such term")
    disp_corner: Optional[float] = Field(None, gt=0, description="corner f_r of the road high-pass in the "
                                         f"body-displacement term [Hz] (default {DEFAULT_DISP_CORNER}); only "
                                         "with disp_weight > 0")

    @model_validator(mode="after")
    def _corner_needs_disp(self):
        if self.disp_corner is not None and not self.disp_weight > 0:
            raise ValueError("disp_corner: acts only on the body-displacement term; set disp_weight > 0 too")
        return self


class HInfDesign:
    """A design: the continuous controller K (SI: [m, m/s^2] -> N, u = K y),
    the optimal γ* and the design γ [-], and the sampled policy."""

    def __init__(self, K, gamma_opt: float, gamma: float, policy: LTIPolicy):
        self.K, self.gamma_opt, self.gamma, self.policy = K, gamma_opt, gamma, policy


def augmented_plant(q: linear.QuarterCar, p: HInfParams):
    """The generalised plant P (scaled units), inputs [w, n_d, n_a, u_kN],
    outputs [z_acc, z_defl, z_tyre, z_force, y_defl_mm, y_acc]; with
    ``disp_weight`` > 0 also z_disp after z_force (and the state e)."""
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
    perf, inputs, meas = ["z_acc", "z_defl", "z_tyre", "z_force"], ["w_road", "n_defl", "n_acc"], ["y_defl", "y_acc"]
    if p.disp_weight > 0:
        # e = s/(s + ω_r) z_r [mm] from ż_r [m/s]; z_disp = k_z (susp + tyre + e), all in mm; the road
        # LVDT through the same high-pass measures e (noise σ_d, the LVDTs' scale).
        parts += [control.ss([[-_disp_omega(p)]], [[1.0]], [[1.0 / _DEFL_UNIT]], [[0.0]], inputs="zd_r",
                             outputs="e_road"),
                  gain([[p.disp_weight * _DEFL_UNIT] * 3], ["susp_defl", "tyre_defl", "e_road"], "z_disp"),
                  gain([[1.0, p.defl_noise / _DEFL_UNIT]], ["e_road", "n_road"], "y_road")]
        perf, inputs, meas = perf + ["z_disp"], inputs + ["n_road"], meas + ["y_road"]
    with warnings.catch_warnings():  # wheel_acc is not used: interconnect says so
        warnings.simplefilter("ignore", UserWarning)
        return control.interconnect(parts, inplist=inputs + ["f_act"], outlist=perf + meas)


def _disp_omega(p: HInfParams) -> float:
    """ω_r = 2π f_r of the road high-pass [rad/s]."""
    return 2.0 * math.pi * (DEFAULT_DISP_CORNER if p.disp_corner is None else p.disp_corner)


def design_hinf(q: linear.QuarterCar, p: HInfParams, dt: float) -> HInfDesign:
    """The H∞ controller for quarter car ``q``, sampled at period dt [s]."""
    import control
    from slycot import sb10ad
    from slycot.exceptions import SlycotError

    P = augmented_plant(q, p)
    nmeas = 3 if p.disp_weight > 0 else 2
    _, _, gamma_opt, _ = control.hinfsyn(P, nmeas, 1)
    gamma = p.gamma_factor * float(gamma_opt)
    A, B, C, D = (np.asarray(m) for m in (P.A, P.B, P.C, P.D))
    try:
        _, Ak, Bk, Ck, Dk, *_ = sb10ad(P.nstates, P.ninputs, P.noutputs, 1, nmeas, gamma, A, B, C, D, job=4)
    except SlycotError as exc:
        raise ValueError(f"hinf: no stabilising controller at gamma = {gamma:.4g} "
                         f"({p.gamma_factor} x gamma* = {float(gamma_opt):.4g}); raise gamma_factor "
                         f"or change the weights ({str(exc).strip()})") from None
    if p.disp_weight > 0:
        # y = [m, m/s^2, m (e)] -> [mm, m/s^2, mm]; then e from the road LVDT through the high-pass.
        Sy = np.diag([1.0 / _DEFL_UNIT, 1.0, 1.0 / _DEFL_UNIT])
        Ke = control.ss(Ak, Bk @ Sy, _FORCE_UNIT * Ck, _FORCE_UNIT * Dk @ Sy)
        wr = _disp_omega(p)
        # [susp_defl, body_acc, road_disp] -> [susp_defl, body_acc, e]: s/(s + ω_r) = 1 − ω_r/(s + ω_r).
        hp = control.ss([[-wr]], [[0.0, 0.0, 1.0]], [[0.0], [0.0], [-wr]], np.eye(3))
        Kt = Ke * hp
        K = control.ss(Kt.A, Kt.B, Kt.C, Kt.D, inputs=list(DISP_CHANNELS), outputs=["f_cmd"], name="hinf")
        channels = DISP_CHANNELS
    else:
        # Back to SI: y = [m, m/s^2] -> [mm, m/s^2]; u kN -> N.
        Sy = np.diag([1.0 / _DEFL_UNIT, 1.0])
        K = control.ss(Ak, Bk @ Sy, _FORCE_UNIT * Ck, _FORCE_UNIT * Dk @ Sy,
                       inputs=list(CHANNELS), outputs=["f_cmd"], name="hinf")
        channels = CHANNELS
    Kd = control.c2d(K, dt, "tustin")
    policy = LTIPolicy(Kd.A, Kd.B, Kd.C, Kd.D, channels)
    radius = float(np.max(np.abs(loop_eigenvalues(closed_loop(q, dt, policy)))))
    if not radius < 1.0:
        raise ValueError(f"hinf: the design sampled at {dt} s is unstable on the nominal linear rig "
                         f"(spectral radius {radius:.6f}); lower force_corner or raise force_weight")
    return HInfDesign(K, float(gamma_opt), gamma, policy)


@register
class HInf(Controller):
    """H∞ output feedback on suspension deflection and body acceleration (and the road LVDT
    with the body-displacement term)."""

    kind = "hinf"
    Params = HInfParams

    def __init__(self, params, context):
        super().__init__(params, context)
        q = linear.QuarterCar.from_mapping(context.rig.as_dict())
        self.design = designed("hinf", design_hinf, q, params, context.dt)
        self.policy = self.design.policy

    def reset(self):
        self.policy.reset()

    def __call__(self, obs) -> float:
        return self.policy(obs)
