"""The whole-body half-car LQG (afc_mujoco/halfcar/lqr.py): its design against scipy's Riccati
solvers, its sampled closed loop (stability, a time-stepped run of the controller object against the
closed-form loop response) and its ride on an ISO 8608 road against the passive car."""

import math

import numpy as np
import pytest
from pydantic import ValidationError
from scipy.linalg import expm, solve_discrete_are

from afc_mujoco.controllers.discrete import sampled_cost, sampled_noise, sampled_plant
from afc_mujoco.halfcar import linear as hl
from afc_mujoco.halfcar.lqr import (HalfCarLQR, HalfCarLQRParams, cost_weights, design_lqg, loop_matrix,
                                    measurement_model, road_plant)

from test_half_car_linear import SETS

CLASS_C, SPEED = 256e-6, 20.0  # Gd(n0) [m³] (data/iso8608_classes.csv), [m/s]


@pytest.mark.parametrize("name", sorted(SETS))
def test_design_matches_scipy_riccati(name):
    """K against scipy's DARE on the same sampled weights (with the cross term); the filter gain from
    the dual DARE, M = P Cᵀ (C P Cᵀ + R)⁻¹."""
    p, q, dt = SETS[name], HalfCarLQRParams(), 1e-3
    d = design_lqg(p, q, dt)
    A, B, _, _ = hl.relative_state_space(p)
    Ad, Bd = sampled_plant(A, B, dt)
    Qd, Rd, Nd = sampled_cost(A, B[:, 2:], cost_weights(p, q), dt)
    P = solve_discrete_are(Ad, Bd[:, 2:], Qd, Rd, s=Nd)
    K = np.linalg.solve(Rd + Bd[:, 2:].T @ P @ Bd[:, 2:], Bd[:, 2:].T @ P @ Ad + Nd.T)
    np.testing.assert_allclose(d.K[:, :8], K, rtol=1e-7, atol=1e-9 * np.abs(K).max())
    assert np.all(d.K[:, 8:] == 0.0)
    Ae, Be = road_plant(p)
    Aed, _ = sampled_plant(Ae, Be, dt)
    Qn = sampled_noise(Ae, Be[:, :2], 0.5 * q.road_velocity_psd * np.eye(2), dt)
    Cm, _ = measurement_model(p)
    Rn = np.diag(([q.acc_noise_std ** 2] * 2 + [q.lvdt_noise_std ** 2] * 3) * 2)
    Pf = solve_discrete_are(Aed.T, Cm.T, Qn, Rn)
    M = Pf @ Cm.T @ np.linalg.inv(Cm @ Pf @ Cm.T + Rn)
    np.testing.assert_allclose(d.M, M, rtol=1e-6, atol=1e-9 * np.abs(M).max())


@pytest.mark.parametrize("name", sorted(SETS))
@pytest.mark.parametrize("dt", [1e-3, 1e-2])
def test_sampled_closed_loop_is_stable(name, dt):
    """Spectral radius of the loop [x, u_{k-1}, ξ] below 1 (measured 0.996 at 1 ms, 0.96 at 10 ms:
    the body modes, lightly damped per sample at 1 ms), and the loop is not the open plant's."""
    p = SETS[name]
    d = design_lqg(p, HalfCarLQRParams(), dt)
    rho = np.max(np.abs(np.linalg.eigvals(loop_matrix(p, dt, d.policy))))
    assert rho < 1.0
    open_rho = np.max(np.abs(np.linalg.eigvals(expm(hl.state_space(p)[0] * dt))))
    assert abs(rho - open_rho) > 1e-6


def _corner_readings(p, x, zr, u_prev):
    """The quarter car's readings at each corner, from the contract's equations (not the package's)."""
    z, th, zuf, zur, vz, vth, vuf, vur = x
    lever, zu, vu = {"front": p.a, "rear": -p.b}, {"front": zuf, "rear": zur}, {"front": vuf, "rear": vur}
    F = {}
    for i, c in enumerate(("front", "rear")):
        zs, vs = z + lever[c] * th, vz + lever[c] * vth
        F[c] = -getattr(p, f"{c}_k_s") * (zs - zu[c]) - getattr(p, f"{c}_b_s") * (vs - vu[c]) + u_prev[i]
    heave_acc = (F["front"] + F["rear"]) / p.sprung_mass
    pitch_acc = (p.a * F["front"] - p.b * F["rear"]) / p.pitch_inertia
    obs = {}
    for i, c in enumerate(("front", "rear")):
        tyre = -getattr(p, f"{c}_k_t") * (zu[c] - zr[i])
        obs[c] = {"t": 0.0, "body_acc": heave_acc + lever[c] * pitch_acc,
                  "wheel_acc": (-F[c] + tyre) / getattr(p, f"{c}_unsprung_mass"),
                  "susp_defl": z + lever[c] * th - zu[c], "body_disp": z + lever[c] * th, "road_disp": zr[i],
                  "f_act": u_prev[i]}
    return obs, heave_acc, pitch_acc


@pytest.mark.parametrize("f0, dt", [(1.3, 1e-2), (6.0, 1e-3)])
def test_controller_object_on_a_sine_road_matches_the_closed_loop_response(f0, dt):
    """du_zhang under HalfCarLQR, stepped with the rig's timing on a road sin(ωt) at the front and
    sin(ω(t − τ)) at the rear (exact zero-order-hold propagation of the linear plant with the road as
    an oscillator), readings from the contract's equations: the steady-state phasors of the heave
    and pitch acceleration and both commands equal linear.sampled_loop_response (rel. 1e-6)."""
    p = SETS["du_zhang"]
    ctrl = HalfCarLQR(HalfCarLQRParams(), dt, p)
    ctrl.reset()
    w, tau = 2 * math.pi * f0, p.wheelbase / SPEED
    A, B, _, _ = hl.state_space(p)
    # Augmented state [x, c, s] with c = cos ωt, s = sin ωt; z_rf = s, z_rr = s cos ωτ − c sin ωτ.
    R = np.array([[0.0, 1.0], [-math.sin(w * tau), math.cos(w * tau)]])
    F = np.zeros((12, 12))
    F[:8, :8], F[:8, 8:10] = A, B[:, :2] @ R
    F[8, 9], F[9, 8] = -w, w
    G = np.zeros((12, 2))
    G[:8] = B[:, 2:]
    E = expm(np.block([[F, G], [np.zeros((2, 14))]]) * dt)
    Phi, Gam = E[:12, :12], E[:12, 12:]
    n = int(round((12.0 if dt > 5e-3 else 8.0) / dt))
    X = np.zeros(12)
    X[8] = 1.0
    u_prev = np.zeros(2)
    rec = np.zeros((n, 4))
    for k in range(n):
        zr = R @ X[8:10]
        obs, ha, pa = _corner_readings(p, X[:8], zr, u_prev)
        u = np.array(ctrl(obs["front"], obs["rear"]))
        rec[k] = ha, pa, *u
        X = Phi @ X + Gam @ u
        u_prev = u
    t = np.arange(n) * dt
    tail = t >= t[-1] - 3.0
    basis = np.column_stack([np.cos(w * t[tail]), np.sin(w * t[tail])])
    coef, *_ = np.linalg.lstsq(basis, rec[tail], rcond=None)
    measured = coef[1] + 1j * coef[0]              # y = Im(H e^{iωt}) = Im H cos + Re H sin
    H = hl.sampled_loop_response(p, dt, [f0], SPEED, gain=ctrl.policy.transfer)
    expected = np.array([H[k][0] for k in ("heave_acc", "pitch_acc", "front_f_cmd", "rear_f_cmd")])
    np.testing.assert_allclose(measured, expected, rtol=1e-6)
    assert np.abs(expected[2:]).min() > 1.0  # the struts do work: the test sees the controller


@pytest.mark.parametrize("name, better", [("du_zhang", 0.30), ("alleyne_hedrick_pair", 0.18)])
@pytest.mark.parametrize("dt", [1e-3, pytest.param(1e-2, marks=pytest.mark.slow)])
def test_lqg_rides_better_than_passive_on_class_c(name, better, dt):
    """Closed form of the sampled loop on ISO class C at 20 m/s, rear delayed by (a + b)/v.  Measured
    heave-acceleration RMS vs passive: du_zhang −35 % (1 ms), −32 % (10 ms); the pair −22 %, −19 %;
    pitch acceleration, suspension travel and the We-weighted pitch no worse; tyre deflection within
    1 %; strut force RMS ~140 N per corner (force scale 2000 N)."""
    p = SETS[name]
    d = design_lqg(p, HalfCarLQRParams(), dt)
    pas = hl.loop_iso8608_rms(p, dt, CLASS_C, SPEED)
    act = hl.loop_iso8608_rms(p, dt, CLASS_C, SPEED, gain=d.policy.transfer)
    assert act["heave_acc_rms"] < (1.0 - better) * pas["heave_acc_rms"]
    for k in ("pitch_acc_rms", "front_susp_defl_rms", "rear_susp_defl_rms", "pitch_acc_we_rms", "heave_acc_wk_rms"):
        assert act[k] <= pas[k], k
    for c in ("front", "rear"):
        assert act[f"{c}_tyre_defl_rms"] < 1.01 * pas[f"{c}_tyre_defl_rms"]
        assert 10.0 < act[f"{c}_f_cmd_rms"] < 2000.0
    # The passive loop is the continuous closed form (the period map is exact).
    closed = hl.iso8608_response_rms(p, CLASS_C, SPEED)
    assert pas["heave_acc_rms"] == pytest.approx(closed["heave_acc_rms"], rel=1e-9)


@pytest.mark.slow
def test_pitch_scale_trades_pitch_for_heave():
    """A tighter pitch scale (0.2 rad/s² instead of 1) lowers the pitch acceleration RMS."""
    p, dt = SETS["du_zhang"], 1e-3
    rms = {s: hl.loop_iso8608_rms(p, dt, CLASS_C, SPEED, gain=design_lqg(p, HalfCarLQRParams(pitch_acc_scale=s),
                                                                        dt).policy.transfer)
           for s in (1.0, 0.2)}
    assert rms[0.2]["pitch_acc_rms"] < 0.9 * rms[1.0]["pitch_acc_rms"]


def test_controller_interface_and_determinism():
    p = SETS["alleyne_hedrick_pair"]
    ctrl = HalfCarLQR(HalfCarLQRParams(), 1e-3, p)
    assert ctrl.signal_names == () and ctrl.signals() == () and ctrl.open_loop is False and ctrl.needs_actuator
    obs_f = dict(t=0.0, body_acc=0.3, wheel_acc=-2.0, susp_defl=0.004, body_disp=0.006, road_disp=0.001, f_act=10.0)
    obs_r = dict(obs_f, body_acc=-0.1, road_disp=0.0)
    first = [ctrl(obs_f, obs_r) for _ in range(3)]
    ctrl.reset()
    assert [ctrl(obs_f, obs_r) for _ in range(3)] == first
    assert all(isinstance(v, float) for v in first[0])
    # At rest at equilibrium the commands are zero; a symmetric car under a symmetric reading
    # commands the same force at both corners.
    ctrl.reset()
    rest = dict(t=0.0, body_acc=0.0, wheel_acc=0.0, susp_defl=0.0, body_disp=0.0, road_disp=0.0, f_act=0.0)
    assert ctrl(rest, rest) == (0.0, 0.0)
    ctrl.reset()
    ff, fr = ctrl(obs_f, obs_f)
    assert ff == pytest.approx(fr, rel=1e-7)  # measured 2.5e-9: the Riccati solvers' round-off
    with pytest.raises(ValidationError):
        HalfCarLQRParams(pitch_scale=0.0)
    with pytest.raises(ValueError, match="dt"):
        HalfCarLQR(HalfCarLQRParams(), 0.0, p)
