"""Whole-body sampled LQR with a steady-state Kalman filter for the half car (LQG).

The quarter car's ``lqr`` (:mod:`afc_mujoco.controllers.lqr`) on the whole
body: designed once, in ``__init__``, from the *nominal* half car on the linear
model of :func:`afc_mujoco.halfcar.linear.relative_state_space` (x = both
suspension and tyre deflections, heave and pitch rate, both wheel velocities;
inputs the two strut forces u_f, u_r [N], positive lifting the body; the two
road velocities as the disturbance).

Regulator: minimises the continuous cost

    J = ∫ (z̈/a_0)² + (θ̈/p_0)² + (z/z_0)² + (θ/θ_0)²
          + Σ_c [(d_c/d_0)² + ((z_uc − z_rc)/t_0)² + (u_c/f_0)²] dt

(z̈, θ̈ depend on u: a cross term) under a zero-order hold at the control
period: :func:`~afc_mujoco.controllers.discrete.sampled_cost` gives the exact
discrete weights and ``control.dlqr`` the gain K, u_k = −K x̂_k.  The scales
are Bryson's "largest acceptable value" of each term: a_0 ``acc_scale``
[m/s²], p_0 ``pitch_acc_scale`` [rad/s²], z_0 ``disp_scale`` [m] (the heave,
the body's displacement at the centre of mass), θ_0 ``pitch_scale`` [rad],
d_0 ``travel_scale``, t_0 ``tyre_scale`` [m] and f_0 ``force_scale`` [N]
(d_0, t_0, f_0 the same at both corners).  The dynamic tyre load is
k_tc (z_uc − z_rc), so t_0 is its scale too (t_0 k_tc [N]).  J / f_0² has the
same minimiser, so the gain depends only on the ratios a_0/f_0, p_0/f_0,
z_0/f_0, ...: a tuner should hold ``force_scale`` fixed and tune the others.

Heave and pitch (``disp_scale``, ``pitch_scale``; each None by default: no
term).  Both are absolute, z = (b z_sf + a z_sr)/(a + b) and
θ = (z_sf − z_sr)/(a + b) with the body at each corner z_sc = d_c +
(z_uc − z_rc) + z_rc (the metrics' heave and pitch), and their road part is a
mode no force moves (the road heights integrate the road velocities): weighted
as it is, the sampled Riccati equation has no stabilising solution (two
uncontrollable modes on the unit circle).  The design's choice, as the quarter
car's ``disp_scale`` (:mod:`afc_mujoco.controllers.lqr`): the regulator sees
each road height through a first-order high-pass at ``disp_corner`` f_r
(default :data:`~afc_mujoco.controllers.lqr.DEFAULT_DISP_CORNER` = 0.1 Hz,
ω_r = 2π f_r), e_c = s/(s + ω_r) z_rc, i.e. ė_c = ż_rc − ω_r e_c, a stable
mode, and z, θ in the cost take e_c for z_rc: the heave and pitch from a
slowly moving reference, the road low-passed at f_r (the body follows a slow
climb instead of holding against it with a constant force: the law's static
heave per metre of road lift is 1).  f_r sits below the body modes (~1 Hz)
and near the ISO 8608 band's low end (n_min v = 0.011 v: 0.17 Hz at 15 m/s).
The policy computes e_c from the Kalman filter's road estimates (the LVDTs
road_disp see them) with the sampled high-pass e_k = α e_{k−1} +
c (ẑ_r,k − ẑ_r,k−1), α = e^{−ω_r dt}, c = (1 − α)/(ω_r dt), and
u_k = −K [x̂_k; e_k]: two more policy states (at α, inside the unit circle).
Without either scale the design is the 8-state one on the relative state, to
the bit (K 0 on the road heights).  Measured on the closed form of the sampled
loop (1 ms, ISO 8608 class C at 20 m/s, du_zhang; tests/test_halfcar_lqr_weights.py):
z_0 = 1 cm lowers the heave RMS ×0.36 (13.7 → 4.9 mm) for travel ×1.20-1.27 and
strut force ×1.6-1.7; θ_0 = 0.01 rad lowers the pitch RMS ×0.49 (2.42 →
1.18 mrad) for travel ×0.87-1.11.

Estimator: a steady-state discrete Kalman filter (``control.dlqe``) on both
corners' accelerometers and LVDTs (:data:`KF_CHANNELS`), with both load cells'
forces as the known input of the accelerometers.  Its state adds both road
heights to x (the frame-referenced LVDTs see them).  The process noise is the
two road velocities, white and independent (the rear road is the front one
delayed by (a + b)/v, and a white signal is uncorrelated with its own delay:
without preview that is all the filter can use), each of one-sided PSD
``road_velocity_psd``.  Current-estimate form, as the quarter car's:

    x̂⁻_k = A_d x̂_{k−1} + B_d u_{k−1},   x̂_k = x̂⁻_k + M (y_k − C x̂⁻_k − D f_act,k)

Regulator and filter fold into one discrete LTI policy from the 12 readings
(:data:`afc_mujoco.halfcar.linear.LOOP_CHANNELS`) to the two commands (10
states; 12 with the heave or pitch term).
"""

from __future__ import annotations

import math
from typing import Mapping, Optional

import numpy as np
from pydantic import Field, model_validator

from ..controllers.lqr import LQRParams, disp_corner
from ..controllers.discrete import designed, sampled_cost, sampled_noise, sampled_plant
from . import linear
from .contract import CORNERS, HalfCarParams

__all__ = ["HalfCarLQR", "HalfCarLQRParams", "HalfCarLQGDesign", "HalfCarPolicy", "KF_CHANNELS",
           "ROAD_STATES", "cost_weights", "body_cost_weights", "road_plant", "body_plant", "measurement_model",
           "design_lqg", "loop_matrix"]

#: Each corner's estimator readings; the policy also reads each corner's f_act (the known input).
KF_CHANNELS = ("body_acc", "wheel_acc", "susp_defl", "body_disp", "road_disp")
#: The filter's state: linear.REL_STATES and both road heights [m].
ROAD_STATES = linear.REL_STATES + ("front_z_r", "rear_z_r")
# The filter's design units for ROAD_STATES: mm, cm/s (crad/s for the pitch rate).
_FILTER_SCALE = np.array([1e3] * 4 + [1e2] * 4 + [1e3] * 2)


class HalfCarLQRParams(LQRParams):
    """The quarter car's LQG parameters (scales per corner, the filter's noise and road PSD per
    wheel; ``disp_scale`` the heave's), the pitch acceleration and pitch angle scales of the
    whole-body cost."""

    pitch_acc_scale: float = Field(
        1.0, gt=0, description="pitch acceleration scale p_0 of the cost [rad/s^2] (1 rad/s^2 is 1.4 m/s^2 "
                               "at an axle 1.4 m from the centre of mass)")
    disp_scale: Optional[float] = Field(
        None, gt=0, description="heave scale z_0 of the cost [m]: the body's displacement at the centre of "
                                "mass from the road reference low-passed at disp_corner (default none: no term)")
    pitch_scale: Optional[float] = Field(
        None, gt=0, description="pitch angle scale θ_0 of the cost [rad] from the road reference low-passed "
                                "at disp_corner (default none: no term; 0.01 rad is 14 mm at an axle 1.4 m "
                                "from the centre of mass)")

    @model_validator(mode="after")
    def _corner_needs_disp(self):   # replaces the quarter car's check: disp_corner serves both terms here
        if self.disp_corner is not None and self.disp_scale is None and self.pitch_scale is None:
            raise ValueError("disp_corner: acts only on the heave and pitch terms; set disp_scale or "
                             "pitch_scale too")
        return self


def cost_weights(p: HalfCarParams, q: HalfCarLQRParams) -> np.ndarray:
    """W (10×10) of J = ∫ [x; u]ᵀ W [x; u] dt (x = linear.REL_STATES, u = (u_f, u_r))."""
    A, B, C, D = linear.relative_state_space(p)
    out = {y: np.hstack([C[i], D[i, 2:]]) for i, y in enumerate(linear.REL_OUTPUTS)}
    rows = [out["heave_acc"] / q.acc_scale, out["pitch_acc"] / q.pitch_acc_scale]
    for c in CORNERS:
        rows += [out[f"{c}_susp_defl"] / q.travel_scale, out[f"{c}_tyre_defl"] / q.tyre_scale]
    rows += [np.eye(10)[8] / q.force_scale, np.eye(10)[9] / q.force_scale]
    R = np.array(rows)
    return R.T @ R


def body_cost_weights(p: HalfCarParams, q: HalfCarLQRParams) -> np.ndarray:
    """W (12×12) of J = ∫ [x; e; u]ᵀ W [x; e; u] dt (x = linear.REL_STATES, e = both road heights
    high-passed at disp_corner [m], u = (u_f, u_r)): :func:`cost_weights` (0 on e) plus the heave and
    pitch terms of the scales that are set, with e_c for z_rc."""
    W = np.zeros((12, 12))
    ix = list(range(8)) + [10, 11]
    W[np.ix_(ix, ix)] = cost_weights(p, q)
    e = np.eye(12)
    z_s = {c: e[j] + e[2 + j] + e[8 + j] for j, c in enumerate(CORNERS)}  # d_c + (z_uc − z_rc) + e_c
    rows = []
    if q.disp_scale is not None:
        rows.append((p.b * z_s["front"] + p.a * z_s["rear"]) / (p.wheelbase * q.disp_scale))
    if q.pitch_scale is not None:
        rows.append((z_s["front"] - z_s["rear"]) / (p.wheelbase * q.pitch_scale))
    R = np.array(rows)
    return W + R.T @ R


def road_plant(p: HalfCarParams) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) with x = ROAD_STATES and u = linear.REL_INPUTS (road velocities [m/s], strut forces [N])."""
    A, B, _, _ = linear.relative_state_space(p)
    Ae = np.zeros((10, 10))
    Ae[:8, :8] = A
    Be = np.vstack([B, np.eye(4)[:2]])
    return Ae, Be


def body_plant(p: HalfCarParams, q: HalfCarLQRParams) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the regulator's model with the heave or pitch term: x = [linear.REL_STATES, e_f, e_r]
    with ė_c = ż_rc − ω_r e_c (e_c the road height high-passed at disp_corner [m]),
    u = linear.REL_INPUTS (road velocities [m/s], strut forces [N])."""
    Ae, Be = road_plant(p)
    Ae[8, 8] = Ae[9, 9] = -2.0 * math.pi * disp_corner(q)
    return Ae, Be


def _weights_body(q: HalfCarLQRParams) -> bool:
    return q.disp_scale is not None or q.pitch_scale is not None


def _regulator_gain(p: HalfCarParams, q: HalfCarLQRParams, dt: float) -> np.ndarray:
    """K of the sampled LQR of the module docstring: 2×10 over ROAD_STATES (0 on the road heights);
    with the heave or pitch term 2×12 over [ROAD_STATES, e_f, e_r] (0 on the road heights)."""
    import control

    if not _weights_body(q):
        A, B, _, _ = linear.relative_state_space(p)
        Ad, Bd = sampled_plant(A, B, dt)
        Qd, Rd, Nd = sampled_cost(A, B[:, 2:], cost_weights(p, q), dt)
        K, _, _ = control.dlqr(Ad, Bd[:, 2:], Qd, Rd, Nd)
        return np.hstack([np.asarray(K), np.zeros((2, 2))])  # the road heights do not enter the law
    A, B = body_plant(p, q)
    Ad, Bd = sampled_plant(A, B[:, 2:], dt)
    Qd, Rd, Nd = sampled_cost(A, B[:, 2:], body_cost_weights(p, q), dt)
    K = np.asarray(control.dlqr(Ad, Bd, Qd, Rd, Nd)[0])
    return np.hstack([K[:, :8], np.zeros((2, 2)), K[:, 8:]])


def measurement_model(p: HalfCarParams) -> tuple[np.ndarray, np.ndarray]:
    """(C_y, D_y): each corner's KF_CHANNELS, front then rear, = C_y x + D_y (f_act,f, f_act,r)
    (x = ROAD_STATES)."""
    _, _, C, D = linear.relative_state_space(p)
    out = {y: (np.append(C[i], [0.0, 0.0]), D[i, 2:]) for i, y in enumerate(linear.REL_OUTPUTS)}
    rows = []
    for j, c in enumerate(CORNERS):
        e = np.eye(10)
        out[f"{c}_body_disp"] = (e[j] + e[2 + j] + e[8 + j], np.zeros(2))  # z_s = d + (z_u − z_r) + z_r
        out[f"{c}_road_disp"] = (e[8 + j], np.zeros(2))
        rows += [out[f"{c}_{k}"] for k in KF_CHANNELS]
    return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])


class HalfCarPolicy:
    """u_k = C_c ξ_k + D_c y_k, ξ_{k+1} = A_c ξ_k + B_c y_k over y = linear.LOOP_CHANNELS (12 readings,
    front then rear), u = (u_f, u_r) [N]; stored as one matrix on [ξ; y]."""

    channels = linear.LOOP_CHANNELS

    def __init__(self, Ac, Bc, Cc, Dc):
        self.Ac, self.Bc, self.Cc, self.Dc = (np.asarray(m, dtype=float) for m in (Ac, Bc, Cc, Dc))
        n = self.Ac.shape[0]
        if self.Bc.shape != (n, 12) or self.Cc.shape != (2, n) or self.Dc.shape != (2, 12):
            raise ValueError(f"HalfCarPolicy: inconsistent shapes A {self.Ac.shape}, B {self.Bc.shape}, "
                             f"C {self.Cc.shape}, D {self.Dc.shape}")
        self._M = np.block([[self.Cc, self.Dc], [self.Ac, self.Bc]])
        self._n = n
        self._v = np.zeros(n + 12)
        self._keys = [ch.split("_", 1)[1] for ch in self.channels]

    def reset(self) -> None:
        self._v[:] = 0.0

    def __call__(self, obs_front: Mapping[str, float], obs_rear: Mapping[str, float]) -> tuple[float, float]:
        v, n = self._v, self._n
        for i, k in enumerate(self._keys[:6]):
            v[n + i] = obs_front[k]
            v[n + 6 + i] = obs_rear[k]
        out = self._M @ v
        v[:n] = out[2:]
        return float(out[0]), float(out[1])

    def transfer(self, z: np.ndarray) -> np.ndarray:
        """The policy's transfer from the readings to the commands at ``z``: (len(z), 2, 12)."""
        n = self._n
        z = np.atleast_1d(np.asarray(z, dtype=complex))
        X = np.linalg.solve(z[:, None, None] * np.eye(n) - self.Ac, np.broadcast_to(self.Bc, (len(z), n, 12)))
        return self.Cc @ X + self.Dc


class HalfCarLQGDesign:
    """The pieces of a design (SI, states ROAD_STATES): K (2×10, 0 on the road heights; with the heave
    or pitch term 2×12, the last two columns on the high-passed roads e_f, e_r), filter gain
    M (10×10), the sampled plant (A_d; B_d with columns ż_rf, ż_rr, u_f, u_r) and the policy."""

    def __init__(self, K, M, Ad, Bd, policy: HalfCarPolicy):
        self.K, self.M, self.Ad, self.Bd, self.policy = K, M, Ad, Bd, policy


def _filter_noise(Ae, Be, q: HalfCarLQRParams, dt: float):
    """(Q_n, R_n): the sampled road-velocity noise (two-sided intensity = one-sided PSD / 2) and the
    reading noise of KF_CHANNELS, front then rear."""
    Qn = sampled_noise(Ae, Be[:, :2], 0.5 * q.road_velocity_psd * np.eye(2), dt)
    Rn = np.diag(([q.acc_noise_std ** 2] * 2 + [q.lvdt_noise_std ** 2] * 3) * 2)
    return Qn, Rn


def design_lqg(p: HalfCarParams, q: HalfCarLQRParams, dt: float) -> HalfCarLQGDesign:
    """The sampled LQR and Kalman filter for half car ``p`` at control period dt [s]."""
    import control

    linear.check_params(p)
    if not (dt > 0 and np.isfinite(dt)):
        raise ValueError(f"half-car LQR: dt must be > 0 [s], got {dt!r}")
    K = _regulator_gain(p, q, dt)

    Ae, Be = road_plant(p)
    Aed, Bed = sampled_plant(Ae, Be, dt)
    Qn, Rn = _filter_noise(Ae, Be, q, dt)
    Cm, Dm = measurement_model(p)
    # Solved in mm and cm/s with each reading per its noise (in SI the covariances span ~1e-12..1e-5).
    T, Ti = np.diag(_FILTER_SCALE), np.diag(1.0 / _FILTER_SCALE)
    Sy = np.diag(1.0 / np.sqrt(np.diag(Rn)))
    Cs, Qs = Sy @ Cm @ Ti, T @ Qn @ T
    _, Ps, _ = control.dlqe(T @ Aed @ Ti, np.eye(10), Cs, 0.5 * (Qs + Qs.T), np.eye(10))
    Ps = np.asarray(Ps)
    M = Ti @ np.linalg.solve(Cs @ Ps @ Cs.T + np.eye(10), Cs @ Ps).T @ Sy

    # State s_k = x̂_{k−1}; readings in KF order (front 5, rear 5) then (f_act,f, f_act,r).
    Kx, Ke = K[:, :10], K[:, 10:]
    G = np.eye(10) - M @ Cm
    Ac = G @ (Aed - Bed[:, 2:] @ Kx)
    Bkf = np.hstack([M, -M @ Dm])
    # Reorder the columns to LOOP_CHANNELS: front (5 + f_act), rear (5 + f_act).
    Bc = Bkf[:, [0, 1, 2, 3, 4, 10, 5, 6, 7, 8, 9, 11]]
    if Ke.size:
        # State s_k = [x̂_{k−1}; e_{k−1}]: e_k = α e_{k−1} + c (ẑ_r,k − ẑ_r,k−1), the design's sampled
        # high-pass (α = e^{−ω_r dt}, c = (1 − α)/(ω_r dt): ż_r held as the increment / dt).
        w = 2.0 * math.pi * disp_corner(q)
        alpha = math.exp(-w * dt)
        c = (1.0 - alpha) / (w * dt)
        A12 = -G @ Bed[:, 2:] @ Ke
        r = np.eye(10)[8:]   # picks ẑ_rf, ẑ_rr
        Ac = np.block([[Ac, A12], [c * r @ (Ac - np.eye(10)), alpha * np.eye(2) + c * r @ A12]])
        Bc = np.vstack([Bc, c * r @ Bc])
    policy = HalfCarPolicy(Ac, Bc, -K @ Ac, -K @ Bc)
    return HalfCarLQGDesign(K, M, Aed, Bed, policy)


def loop_matrix(p: HalfCarParams, dt: float, policy: HalfCarPolicy) -> np.ndarray:
    """The sampled half car (linear.STATES, road heights held at 0) under ``policy`` with ideal struts
    and the rig's timing (readings at t_k with u_{k−1} acting): the matrix of the loop state
    [x, u_{k−1}, ξ].  The loop is stable iff its spectral radius is below 1."""
    from scipy.linalg import expm

    A, B, _, _ = linear.state_space(p)
    Mx = np.zeros((10, 10))
    Mx[:8, :8], Mx[:8, 8:] = A, B[:, 2:]
    Ex = expm(Mx * dt)
    Phi, Gf = Ex[:8, :8], Ex[:8, 8:]
    C, _, Df = linear._channel_rows(p)
    nc = policy.Ac.shape[0]
    U = np.hstack([policy.Dc @ C, policy.Dc @ Df, policy.Cc])   # u_k as a row over the loop state
    return np.vstack([np.hstack([Phi, np.zeros((8, 2 + nc))]) + Gf @ U, U,
                      np.hstack([policy.Bc @ C, policy.Bc @ Df, policy.Ac])])


class HalfCarLQR:
    """Whole-body sampled LQR on the Kalman estimate of the half car's state (LQG).

    ``HalfCarLQR(params, dt, rig)``: params a :class:`HalfCarLQRParams`, dt the control period [s],
    rig the *nominal* half car.  Each step ``(f_front, f_rear) = ctrl(obs_front, obs_rear)`` from
    each corner's readings (the quarter car's keys, SI, accelerations zeroed at rest) to the strut
    commands [N], positive lifting the body.
    """

    kind = "half_car_lqr"
    Params = HalfCarLQRParams
    signal_names: tuple[str, ...] = ()
    open_loop = False
    needs_actuator = True

    def __init__(self, params: HalfCarLQRParams, dt: float, rig: HalfCarParams):
        self.params, self.dt, self.rig = params, float(dt), rig
        self.design = designed("lqr", design_lqg, rig, params, self.dt)
        self.policy = self.design.policy

    def reset(self) -> None:
        self.policy.reset()

    def __call__(self, obs_front: Mapping[str, float], obs_rear: Mapping[str, float]) -> tuple[float, float]:
        return self.policy(obs_front, obs_rear)

    def signals(self) -> tuple:
        return ()
