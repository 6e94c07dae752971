"""``lqr``: sampled LQR with a steady-state Kalman filter on the rig's sensors (LQG).

Designed once, in ``__init__``, from the *nominal* rig (``context.rig``) on the
linear quarter car of :func:`afc_mujoco.linear.relative_state_space`
(x = z_s − z_u, ż_s, z_u − z_r, ż_u; input the strut force; the road velocity
ż_r as the disturbance).

Regulator: minimises the continuous cost

    J = ∫ (a_s/a_0)² + ((z_s − z_u)/d_0)² + ((z_u − z_r)/t_0)² + (f/f_0)² dt

(a_s = z̈_s, which depends on f: a cross term) under a zero-order hold at the
control period: :func:`~afc_mujoco.controllers.discrete.sampled_cost` gives
the exact discrete weights and ``control.dlqr`` the gain K, f_k = −K x̂_k.  The
scales a_0, d_0, t_0, f_0 are Bryson's "largest acceptable value" of each term.

Body displacement (optional, ``disp_scale`` z_0): the metrics' body_disp is
the absolute z_s = (z_s − z_u) + (z_u − z_r) + z_r, whose road part z_r is a
mode no force moves (an integrator of ż_r): weighted as it is, the sampled
Riccati equation has no stabilising solution (an uncontrollable mode on the
unit circle).  The regulator therefore sees the road through a first-order
high-pass at ``disp_corner`` f_r (ω_r = 2π f_r): e = s/(s + ω_r) z_r, i.e.
ė = ż_r − ω_r e, a stable mode, and the cost adds ((x_1 + x_3 + e)/z_0)² =
((z_s − L z_r)/z_0)² with L = ω_r/(s + ω_r): the body displacement from a slowly
moving reference, the road low-passed at f_r (f_r → 0 is the absolute z_s;
the reference lets the body follow a slow climb instead of fighting it with a
constant force).  The policy computes e from the filter's road estimate with
the sampled high-pass e_k = a e_{k−1} + c (ẑ_r,k − ẑ_r,k−1), a = e^{−ω_r dt},
c = (1 − a)/(ω_r dt) (the design model's own discretisation with the road
linear between samples), and f_k = −K [x̂_k; e_k]: one more state in the
policy.  Without ``disp_scale`` the design is the four-term one above, to the bit.

The gain depends only on the ratios a_0/f_0, z_0/f_0, d_0/f_0, t_0/f_0 (J
scaled by a constant has the same minimiser): scaling every scale by one
factor changes nothing, so a tuner should hold ``force_scale`` fixed and tune
the others.  The dynamic tyre load is k_t (z_u − z_r), a fixed multiple of the
tyre deflection: ``tyre_scale`` t_0 covers it (a tyre-load scale F_0 is
t_0 = F_0/k_t).

Estimator: a steady-state discrete Kalman filter (``control.dlqe``) on both
accelerometers and the three LVDTs, with the load cell's force as the known
input of the accelerometers.  Its state adds the road height z_r to x: the
body and road LVDTs are referenced to the rig's frame, so they pin the
absolute velocities (an accelerometer bias b would otherwise drift the
estimate of ż_s without bound; here it costs a bounded error).
The process noise is the road velocity, white for an ISO 8608 road (one-sided
PSD ``road_velocity_psd``; the default is class C at 20 m/s), sampled exactly
(:func:`~afc_mujoco.controllers.discrete.sampled_noise`).  The filter is the
current-estimate form, so f_k uses the readings of t_k:

    x̂⁻_k = A_d x̂_{k−1} + B_d f_{k−1},   x̂_k = x̂⁻_k + M (y_k − C x̂⁻_k − D f_act,k)

with M = P Cᵀ (C P Cᵀ + R)⁻¹ from the a-priori covariance P.  Regulator and
filter fold into one discrete LTI policy (:class:`~afc_mujoco.controllers.
discrete.LTIPolicy`): the per-step work is one 6×11 matrix-vector product (7×12 with the
body-displacement term).
"""

from __future__ import annotations

from typing import Optional

import numpy as np
from pydantic import Field, model_validator

from .. import linear
from .base import Controller, ParamsBase, register
from .discrete import LTIPolicy, designed, measurement_model, road_plant, sampled_cost, sampled_noise, sampled_plant

__all__ = ["LQR", "LQRParams", "LQGDesign", "design_lqg", "DEFAULT_DISP_CORNER", "disp_corner", "disp_plant"]

#: Corner f_r of the road high-pass in the body-displacement term when ``disp_corner`` is unset [Hz].
DEFAULT_DISP_CORNER = 0.1

#: The estimator's measurements; the policy also reads f_act (the known input).
KF_CHANNELS = ("body_acc", "wheel_acc", "susp_defl", "body_disp", "road_disp")
# The filter's design units for ROAD_STATES: mm and cm/s.
_FILTER_SCALE = np.array([1e3, 1e2, 1e3, 1e2, 1e3])


class LQRParams(ParamsBase):
    acc_scale: float = Field(1.0, gt=0, description="body acceleration scale a_0 of the cost [m/s^2]")
    travel_scale: float = Field(0.03, gt=0, description="suspension travel scale d_0 of the cost [m]")
    tyre_scale: float = Field(0.008, gt=0, description="tyre deflection scale t_0 of the cost [m]")
    force_scale: float = Field(2000.0, gt=0, description="strut force scale f_0 of the cost [N]")
    disp_scale: Optional[float] = Field(
        None, gt=0, description="body displacement scale z_0 of the cost [m] (absolute z_s, the metrics' "
                                "body_disp, from a road reference low-passed at disp_corner); "
                                "default none: no such term")
    disp_corner: Optional[float] = Field(
        None, gt=0, description="corner f_r of the road high-pass in the body-displacement term [Hz] "
                                f"(default {DEFAULT_DISP_CORNER}); only with disp_scale")
    road_velocity_psd: float = Field(
        2.02e-3, gt=0, description="one-sided PSD of the road velocity for the filter [(m/s)^2/Hz] "
                                   "(ISO 8608: (2π n0)² Gd(n0) v; class C at 20 m/s: 2.02e-3)")
    acc_noise_std: float = Field(0.05, gt=0, description="accelerometer noise per sample [m/s^2]")
    lvdt_noise_std: float = Field(1e-4, gt=0, description="LVDT noise per sample [m]")
    pitch_acc_scale: Optional[float] = Field(
        None, gt=0, description="half car only: pitch acceleration scale of the whole-body cost [rad/s^2] "
                                "(default 1); refused on the quarter car")
    pitch_scale: Optional[float] = Field(
        None, gt=0, description="half car only: pitch angle scale of the whole-body cost [rad] "
                                "(default none: no term); refused on the quarter car")

    @model_validator(mode="after")
    def _corner_needs_disp(self):
        if self.disp_corner is not None and self.disp_scale is None and self.pitch_scale is None:
            raise ValueError("disp_corner: acts only on the body-displacement term; set disp_scale too")
        return self


class LQGDesign:
    """The pieces of a design (SI, states ROAD_STATES of
    :mod:`~afc_mujoco.controllers.discrete`): K (1×5, 0 on z_r; with ``disp_scale``
    1×6, the last entry on the high-passed road e), filter gain
    M (5×5), the sampled plant (A_d, B_d with columns ż_r, f) and the policy."""

    def __init__(self, K, M, Ad, Bd, policy: LTIPolicy):
        self.K, self.M, self.Ad, self.Bd, self.policy = K, M, Ad, Bd, policy


def cost_weights(q: linear.QuarterCar, p: LQRParams) -> np.ndarray:
    """W (5×5) of J = ∫ [x; f]ᵀ W [x; f] dt for the scales of ``p``; with
    ``disp_scale`` W is 6×6 over [x; e; f] (e the high-passed road height [m])."""
    A, B, C, D = linear.relative_state_space(q)
    if p.disp_scale is not None:
        rows = np.vstack([
            np.hstack([C[0], 0.0, D[0, 1]]) / p.acc_scale,      # body acceleration
            np.hstack([C[2], 0.0, 0.0]) / p.travel_scale,        # suspension travel
            np.hstack([C[3], 0.0, 0.0]) / p.tyre_scale,          # tyre deflection
            np.array([1.0, 0.0, 1.0, 0.0, 1.0, 0.0]) / p.disp_scale,  # z_s − L z_r
            np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0]) / p.force_scale,
        ])
        return rows.T @ rows
    rows = np.vstack([
        np.hstack([C[0], D[0, 1]]) / p.acc_scale,       # body acceleration
        np.hstack([C[2], 0.0]) / p.travel_scale,         # suspension travel
        np.hstack([C[3], 0.0]) / p.tyre_scale,           # tyre deflection
        np.array([0.0, 0.0, 0.0, 0.0, 1.0]) / p.force_scale,
    ])
    return rows.T @ rows


def design_lqg(q: linear.QuarterCar, p: LQRParams, dt: float) -> LQGDesign:
    """The sampled LQR and Kalman filter for quarter car ``q`` at period dt [s]."""
    import control

    A, B, _, _ = linear.relative_state_space(q)
    if p.disp_scale is not None:
        A, B = disp_plant(q, p)
    Ad, Bd = sampled_plant(A, B, dt)
    Qd, Rd, Nd = sampled_cost(A, B[:, 1:], cost_weights(q, p), dt)
    K, _, _ = control.dlqr(Ad, Bd[:, 1:], Qd, Rd, Nd)
    K = np.asarray(K)
    # The road height does not enter the law (with disp_scale: K's last entry is e's).
    K = np.hstack([K, [[0.0]]]) if p.disp_scale is None else np.hstack([K[:, :4], [[0.0]], K[:, 4:]])

    # The filter runs on ROAD_STATES: the LVDTs body_disp and road_disp are
    # referenced to the frame, so they pin the absolute velocities that the
    # accelerometers alone would leave to drift.
    Ae, Be = road_plant(q)
    Aed, Bed = sampled_plant(Ae, Be, dt)
    # Road velocity: two-sided intensity = one-sided PSD / 2.
    Qn = sampled_noise(Ae, Be[:, :1], np.array([[0.5 * p.road_velocity_psd]]), dt)
    Cm, Dm = measurement_model(q, KF_CHANNELS)
    Rn = np.diag([p.acc_noise_std ** 2] * 2 + [p.lvdt_noise_std ** 2] * 3)
    # Solved in mm and cm/s with each reading per its noise: in SI the
    # covariances span 1e-12..1e-5 and the Riccati residual grows to 1e-7.
    T = np.diag(_FILTER_SCALE)
    Ti = np.diag(1.0 / _FILTER_SCALE)
    Sy = np.diag(1.0 / np.sqrt(np.diag(Rn)))
    Cs = Sy @ Cm @ Ti
    Qs = T @ Qn @ T
    _, Ps, _ = control.dlqe(T @ Aed @ Ti, np.eye(5), Cs, 0.5 * (Qs + Qs.T), np.eye(5))
    Ps = np.asarray(Ps)
    M = Ti @ np.linalg.solve(Cs @ Ps @ Cs.T + np.eye(5), Cs @ Ps).T @ Sy

    # State s_k = x̂_{k-1}; channels y_k = [KF_CHANNELS, f_act].
    if p.disp_scale is None:
        Ac = (np.eye(5) - M @ Cm) @ (Aed - Bed[:, 1:] @ K)
        Bc = np.hstack([M, -M @ Dm])
        policy = LTIPolicy(Ac, Bc, -K @ Ac, -K @ Bc, KF_CHANNELS + ("f_act",))
        return LQGDesign(K, M, Aed, Bed, policy)
    # State s_k = [x̂_{k-1}; e_{k-1}]: e_k = a e_{k-1} + c (ẑ_r,k − ẑ_r,k-1), the design's
    # sampled high-pass (a = e^{−ω_r dt}, c = (1 − a)/(ω_r dt): ż_r held as the increment / dt).
    a, c = Ad[4, 4], Bd[4, 0] / dt
    Kx, Ke = K[:, :5], K[:, 5:]
    G = np.eye(5) - M @ Cm
    A11 = G @ (Aed - Bed[:, 1:] @ Kx)
    A12 = -G @ Bed[:, 1:] @ Ke
    B1 = np.hstack([M, -M @ Dm])
    r = np.eye(5)[4:]   # picks ẑ_r
    Ac = np.block([[A11, A12], [c * r @ (A11 - np.eye(5)), a + c * r @ A12]])
    Bc = np.vstack([B1, c * r @ B1])
    policy = LTIPolicy(Ac, Bc, -K @ Ac, -K @ Bc, KF_CHANNELS + ("f_act",))
    return LQGDesign(K, M, Aed, Bed, policy)


def disp_corner(p: LQRParams) -> float:
    """The road high-pass corner f_r of the body-displacement term [Hz]."""
    return DEFAULT_DISP_CORNER if p.disp_corner is None else p.disp_corner


def disp_plant(q: linear.QuarterCar, p: LQRParams) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the regulator's design model with the body-displacement term:
    x = [REL_STATES, e] with ė = ż_r − ω_r e (e the road height high-passed at
    :func:`disp_corner` [m]), u = REL_INPUTS (ż_r [m/s], f [N])."""
    A, B, _, _ = linear.relative_state_space(q)
    Ae = np.zeros((5, 5))
    Ae[:4, :4] = A
    Ae[4, 4] = -2.0 * np.pi * disp_corner(p)
    return Ae, np.vstack([B, [1.0, 0.0]])


@register
class LQR(Controller):
    """Sampled LQR on the Kalman estimate of the quarter car's state (LQG)."""

    kind = "lqr"
    Params = LQRParams

    def __init__(self, params, context):
        super().__init__(params, context)
        if params.pitch_acc_scale is not None:
            raise ValueError("pitch_acc_scale: the quarter car has no pitch (a half-car key, [rig] kind = "
                             "\"half_car\")")
        if params.pitch_scale is not None:
            raise ValueError("pitch_scale: the quarter car has no pitch (a half-car key, [rig] kind = "
                             "\"half_car\")")
        q = linear.QuarterCar.from_mapping(context.rig.as_dict())
        self.design = designed("lqr", design_lqg, q, params, context.dt)
        self.policy = self.design.policy

    def reset(self):
        self.policy.reset()

    def __call__(self, obs) -> float:
        return self.policy(obs)
