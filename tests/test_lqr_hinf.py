"""The model-based baselines ``lqr`` and ``hinf``: their designs against independent
solvers, their sampled closed loops, and the MuJoCo rig against the linear prediction."""

import tomllib
from pathlib import Path

import control
import numpy as np
import pytest
from scipy.integrate import quad_vec
from scipy.linalg import expm, solve_continuous_are, solve_discrete_are

from afc_mujoco import linear
from afc_mujoco.controllers import ControlContext, make_controller
from afc_mujoco.controllers.discrete import (closed_loop, loop_eigenvalues, measurement_model, road_plant,
                                             sampled_cost, sampled_noise, sampled_plant)
from afc_mujoco.controllers.hinf import HInfParams, augmented_plant, design_hinf
from afc_mujoco.controllers.lqr import KF_CHANNELS, LQRParams, cost_weights, design_lqg
from afc_mujoco.rig.contract import RigParams
from afc_mujoco.scenario import parse_scenario
from afc_mujoco.simulation import simulate, simulate_run

ALLEYNE_HEDRICK = linear.QuarterCar(290.0, 59.0, 16812.0, 1000.0, 190000.0)
UTM_RIG = linear.QuarterCar(170.0, 25.0, 10520.0, 1130.0, 86240.0)
SETS = {"alleyne_hedrick": ALLEYNE_HEDRICK, "utm_rig": UTM_RIG}
SCENARIO = Path(__file__).parents[1] / "scenarios" / "examples" / "lqr_hinf_iso8608.toml"


def _dare_gain(Ad, Bd, Q, R, N):
    P = solve_discrete_are(Ad, Bd, Q, R, s=N)
    return np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad + N.T)


# ---- the sampling helpers --------------------------------------------------
def test_sampled_cost_is_the_integral_over_one_held_period():
    """Van Loan's weights against direct quadrature of e^{Fτ}ᵀ W e^{Fτ}."""
    A = np.array([[0.0, 1.0], [-40.0, -2.0]])
    B = np.array([[0.0], [1.0]])
    W = np.array([[3.0, 0.5, 0.2], [0.5, 1.0, -0.1], [0.2, -0.1, 0.7]])
    dt = 0.05
    F = np.zeros((3, 3))
    F[:2, :2], F[:2, 2:] = A, B
    direct, _ = quad_vec(lambda t: expm(F.T * t) @ W @ expm(F * t), 0.0, dt, epsabs=1e-14, epsrel=1e-12)
    Qd, Rd, Nd = sampled_cost(A, B, W, dt)
    np.testing.assert_allclose(np.block([[Qd, Nd], [Nd.T, Rd]]), direct, rtol=1e-9, atol=1e-14)
    G = np.array([[0.3], [1.0]])
    noise, _ = quad_vec(lambda t: expm(A * t) @ G @ G.T @ expm(A.T * t), 0.0, dt, epsabs=1e-14, epsrel=1e-12)
    np.testing.assert_allclose(sampled_noise(A, G, np.eye(1), dt), noise, rtol=1e-9, atol=1e-14)


# ---- LQR ---------------------------------------------------------------------
def test_lqr_gain_on_a_two_state_case_matches_scipy_dare():
    A = np.array([[0.0, 1.0], [-40.0, -2.0]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.0], [0.0, 1.0]])
    W = np.zeros((3, 3))
    W[:2, :2] = C.T @ np.diag([100.0, 1.0]) @ C
    W[2, 2] = 0.01
    W[0, 2] = W[2, 0] = 0.3
    dt = 0.01
    Ad, Bd = sampled_plant(A, B, dt)
    Qd, Rd, Nd = sampled_cost(A, B, W, dt)
    K, _, _ = control.dlqr(Ad, Bd, Qd, Rd, Nd)
    np.testing.assert_allclose(K, _dare_gain(Ad, Bd, Qd, Rd, Nd), rtol=1e-8)
    # The sampled design tends to the continuous one as dt -> 0.
    dt = 1e-5
    Ad, Bd = sampled_plant(A, B, dt)
    Kd, _, _ = control.dlqr(Ad, Bd, *sampled_cost(A, B, W, dt))
    Q, R, N = W[:2, :2], W[2:, 2:], W[:2, 2:]
    Pc = solve_continuous_are(A, B, Q, R, s=N)
    np.testing.assert_allclose(Kd, np.linalg.solve(R, B.T @ Pc + N.T), rtol=1e-3)


@pytest.mark.parametrize("name", sorted(SETS))
def test_lqr_design_on_the_quarter_car_matches_scipy(name):
    """Regulator gain against scipy's DARE on the same sampled weights, and
    against the continuous ARE for a short period; the filter's a-priori
    covariance against the dual DARE."""
    q, p = SETS[name], LQRParams()
    dt = 1e-3
    d = design_lqg(q, p, dt)
    A, B, _, _ = linear.relative_state_space(q)
    Ad, Bd = sampled_plant(A, B, dt)
    Qd, Rd, Nd = sampled_cost(A, B[:, 1:], cost_weights(q, p), dt)
    np.testing.assert_allclose(d.K[:, :4], _dare_gain(Ad, Bd[:, 1:], Qd, Rd, Nd), rtol=1e-7)
    assert d.K[0, 4] == 0.0
    W = cost_weights(q, p)
    Pc = solve_continuous_are(A, B[:, 1:], W[:4, :4], W[4:, 4:], s=W[:4, 4:])
    Kc = np.linalg.solve(W[4:, 4:], B[:, 1:].T @ Pc + W[:4, 4:].T)
    # First order in dt (the tyre deflection's gain converges slowest): 1 µs.
    Kfine, _, _ = control.dlqr(*sampled_plant(A, B[:, 1:], 1e-6), *sampled_cost(A, B[:, 1:], W, 1e-6))
    np.testing.assert_allclose(Kfine, Kc, rtol=2e-3, atol=1e-3 * np.abs(Kc).max())
    # Kalman filter: P solves the filter DARE; M = P Cᵀ (C P Cᵀ + R)⁻¹.
    Ae, Be = road_plant(q)
    Aed, _ = sampled_plant(Ae, Be, dt)
    Qn = sampled_noise(Ae, Be[:, :1], np.array([[0.5 * p.road_velocity_psd]]), dt)
    Cm, _ = measurement_model(q, KF_CHANNELS)
    Rn = np.diag([p.acc_noise_std ** 2] * 2 + [p.lvdt_noise_std ** 2] * 3)
    P = solve_discrete_are(Aed.T, Cm.T, Qn, Rn)
    M = P @ Cm.T @ np.linalg.inv(Cm @ P @ Cm.T + Rn)
    np.testing.assert_allclose(d.M, M, rtol=1e-6, atol=1e-9 * np.abs(M).max())


# ---- H∞ ----------------------------------------------------------------------
def test_hinf_closed_loop_norm_is_within_the_design_gamma():
    """The continuous controller on the augmented plant (in its scaled units):
    stable, and the peak gain from [w, n_d, n_a] to z over frequency does not
    exceed the design γ, which is gamma_factor x the optimum of hinfsyn."""
    q, p = ALLEYNE_HEDRICK, HInfParams()
    d = design_hinf(q, p, 1e-3)
    assert d.gamma == pytest.approx(p.gamma_factor * d.gamma_opt) and d.gamma_opt > 0
    P = augmented_plant(q, p)
    A, B, C, D = (np.asarray(m) for m in (P.A, P.B, P.C, P.D))
    # Controller in the plant's units: y [mm, m/s^2] -> u [kN].
    Ak, Bk, Ck, Dk = (np.asarray(m) for m in (d.K.A, d.K.B, d.K.C, d.K.D))
    Bk, Ck, Dk = Bk @ np.diag([1e-3, 1.0]), Ck / 1e3, Dk @ np.diag([1e-3, 1.0]) / 1e3
    B1, B2, C1, C2 = B[:, :3], B[:, 3:], C[:4], C[4:]
    D11, D12, D21, D22 = D[:4, :3], D[:4, 3:], D[4:, :3], D[4:, 3:]
    E = np.linalg.inv(np.eye(1) - Dk @ D22)
    # u = E (Ck xk + Dk (C2 x + D21 w)); y = C2 x + D21 w + D22 u
    Acl = np.block([[A + B2 @ E @ Dk @ C2, B2 @ E @ Ck],
                    [Bk @ (C2 + D22 @ E @ Dk @ C2), Ak + Bk @ D22 @ E @ Ck]])
    Bcl = np.vstack([B1 + B2 @ E @ Dk @ D21, Bk @ (D21 + D22 @ E @ Dk @ D21)])
    Ccl = np.hstack([C1 + D12 @ E @ Dk @ C2, D12 @ E @ Ck])
    Dcl = D11 + D12 @ E @ Dk @ D21
    assert np.all(np.linalg.eigvals(Acl).real < 0)
    w = np.geomspace(1e-2, 1e5, 3000)
    peak = max(np.linalg.norm(Ccl @ np.linalg.solve(1j * wi * np.eye(len(Acl)) - Acl, Bcl) + Dcl, 2) for wi in w)
    assert peak <= d.gamma * 1.001
    assert peak > d.gamma_opt * 0.99  # and the optimum is not beaten


# ---- both: sampled closed loops --------------------------------------------
@pytest.mark.parametrize("kind", ["lqr", "hinf"])
@pytest.mark.parametrize("name", sorted(SETS))
@pytest.mark.parametrize("dt", [1e-3, 1e-2])
def test_sampled_closed_loop_is_stable(kind, name, dt):
    q = SETS[name]
    policy = (design_lqg(q, LQRParams(), dt) if kind == "lqr" else design_hinf(q, HInfParams(), dt)).policy
    loop = closed_loop(q, dt, policy)
    assert np.max(np.abs(loop_eigenvalues(loop))) < 1.0
    # The road height is the one eigenvalue left out: exactly 1.
    assert np.min(np.abs(np.linalg.eigvals(np.asarray(loop.A)) - 1.0)) < 1e-12


def test_controllers_design_from_the_nominal_rig_only():
    """A controller built from a context behaves like its design from the same values."""
    rig = RigParams(290.0, 59.0, 16812.0, 1000.0, 190000.0, 9.81, 0.018, None)
    ctx = ControlContext(dt=1e-3, rig=rig)
    obs = dict(t=0.0, body_acc=0.3, wheel_acc=-2.0, susp_defl=0.004, body_disp=0.006, road_disp=0.001,
               f_act=12.0)
    for kind, design in (("lqr", design_lqg(ALLEYNE_HEDRICK, LQRParams(), 1e-3)),
                         ("hinf", design_hinf(ALLEYNE_HEDRICK, HInfParams(), 1e-3))):
        c = make_controller(kind, {}, ctx)
        c.reset()
        design.policy.reset()
        assert [c(obs) for _ in range(3)] == [design.policy(obs) for _ in range(3)]


# ---- the MuJoCo rig against the linear prediction ---------------------------
@pytest.fixture(scope="module")
def iso_runs():
    raw = tomllib.loads(SCENARIO.read_text())
    return simulate(parse_scenario(raw, str(SCENARIO), SCENARIO.parent))


def _rms(x, t, t0=5.0):
    return float(np.sqrt(np.mean(x[t >= t0] ** 2)))


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["lqr", "hinf"])
def test_rig_matches_the_linear_closed_loop_on_a_random_road(iso_runs, kind):
    """Ideal actuator, ISO 8608 class B at 10 m/s (the tyre never lifts off):
    the discrete closed loop of the linear model, driven by the same road
    samples, predicts the rig's RMS body acceleration within 5 %, and its
    suspension travel and force likewise."""
    run = iso_runs.runs[kind]
    ts = run.timeseries
    assert run.metrics["lift_off_time"] == 0.0
    rig = run.rig
    q = linear.QuarterCar.from_mapping(rig)
    dt = iso_runs.scenario.sim.control_timestep
    c = make_controller(kind, {}, ControlContext(dt=dt, rig=RigParams(**rig)))
    loop = closed_loop(q, dt, c.policy)
    zr = ts["z_r"]
    w = np.append(np.diff(zr) / dt, 0.0)
    y = control.forced_response(loop, U=w).outputs
    t = ts["t"]
    for i, key in enumerate(("body_acc", "susp_defl")):
        assert _rms(ts[key], t) == pytest.approx(_rms(y[i], t), rel=0.05), key
    assert _rms(ts["f_cmd"], t) == pytest.approx(_rms(y[3], t), rel=0.05)


def test_both_beat_passive_and_are_deterministic(iso_runs, make_scenario):
    t = iso_runs.runs["passive"].timeseries["t"]
    passive = _rms(iso_runs.runs["passive"].timeseries["body_acc"], t)
    for kind in ("lqr", "hinf"):
        assert _rms(iso_runs.runs[kind].timeseries["body_acc"], t) < 0.85 * passive, kind
    sc = make_scenario(road={"kind": "iso8608", "road_class": "B", "speed": 10.0}, duration=1.0, seed=3,
                       controllers=[{"kind": "lqr"}, {"kind": "hinf"}], output={"record": False})
    for i in (0, 1):
        a, b = simulate_run(sc, i), simulate_run(sc, i)
        for col, v in a.timeseries.items():
            assert np.array_equal(v, b.timeseries[col]), col
