"""The whole-body half-car LQR's heave and pitch terms (afc_mujoco/halfcar/lqr.py: ``disp_scale``,
``pitch_scale``, ``disp_corner``): without them the design is today's to the bit; their weights
against the contract's geometry and their gain against scipy's Riccati solver; each lowers its own
RMS on an ISO 8608 road (the linear half car's closed form of the sampled loop, and the rig); the
loop stays stable and follows a slow road lift; the scenario path runs them deterministically and
the quarter car refuses the half-car key."""

import math

import numpy as np
import pytest
from pydantic import ValidationError
from scipy.linalg import solve_discrete_are

from afc_mujoco.controllers.discrete import sampled_cost, sampled_plant
from afc_mujoco.errors import ScenarioError
from afc_mujoco.halfcar import linear as hl
from afc_mujoco.halfcar.lqr import (HalfCarLQRParams, body_cost_weights, body_plant, cost_weights, design_lqg,
                                    loop_matrix, measurement_model)
from afc_mujoco.simulation import simulate_run

from test_half_car_linear import SETS

CLASS_C, SPEED = 256e-6, 20.0  # Gd(n0) [m³] (data/iso8608_classes.csv), [m/s]
HALF_CAR = {"kind": "half_car", "param_set": "du_zhang", "speed": SPEED}


def _todays_design(p, q, dt):
    """K and the policy's matrices assembled as the design was before the heave and pitch terms."""
    import control

    A, B, _, _ = hl.relative_state_space(p)
    Ad, Bd = sampled_plant(A, B, dt)
    Qd, Rd, Nd = sampled_cost(A, B[:, 2:], cost_weights(p, q), dt)
    K, _, _ = control.dlqr(Ad, Bd[:, 2:], Qd, Rd, Nd)
    K = np.hstack([np.asarray(K), np.zeros((2, 2))])
    d = design_lqg(p, q, dt)        # the filter (M, A_d, B_d) is untouched by the change
    Cm, Dm = measurement_model(p)
    Ac = (np.eye(10) - d.M @ Cm) @ (d.Ad - d.Bd[:, 2:] @ K)
    Bc = np.hstack([d.M, -d.M @ Dm])[:, [0, 1, 2, 3, 4, 10, 5, 6, 7, 8, 9, 11]]
    return K, Ac, Bc, -K @ Ac, -K @ Bc


@pytest.mark.parametrize("name", sorted(SETS))
@pytest.mark.parametrize("dt", [1e-3, 1e-2])
def test_without_the_terms_the_design_is_todays_to_the_bit(name, dt):
    p = SETS[name]
    for q in (HalfCarLQRParams(), HalfCarLQRParams(disp_scale=None, pitch_scale=None)):
        d = design_lqg(p, q, dt)
        K, Ac, Bc, Cc, Dc = _todays_design(p, q, dt)
        assert d.K.shape == (2, 10) and np.array_equal(d.K, K)
        for got, want in zip((d.policy.Ac, d.policy.Bc, d.policy.Cc, d.policy.Dc), (Ac, Bc, Cc, Dc)):
            assert np.array_equal(got, want)


@pytest.mark.parametrize("name", sorted(SETS))
def test_heave_and_pitch_weights_match_the_contract_geometry(name):
    """[x; e; u]ᵀ (W − W_today) [x; e; u] = (z/z_0)² + (θ/θ_0)² for random absolute states, with the
    relative state built from the contract's corner heights z_sc = z + l_c θ (e_c = z_rc here)."""
    p = SETS[name]
    q = HalfCarLQRParams(disp_scale=0.01, pitch_scale=0.004)
    W = body_cost_weights(p, q)
    ix = list(range(8)) + [10, 11]
    W0 = np.zeros((12, 12))
    W0[np.ix_(ix, ix)] = cost_weights(p, q)
    rng = np.random.default_rng(3)
    for _ in range(5):
        z, th, zuf, zur, zrf, zrr = rng.normal(0.0, 0.02, 6)
        zsf, zsr = z + p.a * th, z - p.b * th
        v = np.r_[zsf - zuf, zsr - zur, zuf - zrf, zur - zrr, rng.normal(0.0, 0.3, 4), zrf, zrr,
                  rng.normal(0.0, 500.0, 2)]
        want = (z / q.disp_scale) ** 2 + (th / q.pitch_scale) ** 2
        assert v @ (W - W0) @ v == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("kw", [dict(disp_scale=0.01), dict(pitch_scale=0.01),
                                dict(disp_scale=0.003, pitch_scale=0.004, disp_corner=0.2)])
@pytest.mark.parametrize("dt", [1e-3, 1e-2])
def test_gain_matches_scipy_riccati_on_the_high_passed_road_model(kw, dt):
    """K against scipy's DARE on the same sampled weights of the regulator's model (both road heights
    high-passed at disp_corner: stable, so the equation has a stabilising solution); K is 0 on the
    raw road heights and acts through the high-passed ones."""
    p, q = SETS["du_zhang"], HalfCarLQRParams(**kw)
    d = design_lqg(p, q, dt)
    A, B = body_plant(p, q)
    Ad, Bd = sampled_plant(A, B[:, 2:], dt)
    Qd, Rd, Nd = sampled_cost(A, B[:, 2:], body_cost_weights(p, q), dt)
    P = solve_discrete_are(Ad, Bd, Qd, Rd, s=Nd)
    K = np.linalg.solve(Rd + Bd.T @ P @ Bd, Bd.T @ P @ Ad + Nd.T)
    assert d.K.shape == (2, 12) and np.all(d.K[:, 8:10] == 0.0)
    got = np.hstack([d.K[:, :8], d.K[:, 10:]])
    np.testing.assert_allclose(got, K, rtol=1e-6, atol=1e-9 * np.abs(K).max())
    assert np.abs(d.K[:, 10:]).min() > 100.0   # [N/m]: the high-passed roads enter the law


def _iso_rms(p, q, dt, speed=SPEED):
    return hl.loop_iso8608_rms(p, dt, CLASS_C, speed, gain=design_lqg(p, q, dt).policy.transfer)


@pytest.mark.parametrize("name", sorted(SETS))
def test_disp_scale_lowers_the_heave_rms(name):
    """Closed form of the sampled loop (1 ms) on ISO class C at 20 m/s: z_0 = 1 cm against no heave
    term.  Measured heave RMS ×0.356 (du_zhang, 13.7 -> 4.9 mm) and ×0.353 (the pair); the price
    is travel (×1.18-1.31) and force (×1.57-1.75); heave acceleration ×0.91-0.94, pitch ≤ ×1.07."""
    p, dt = SETS[name], 1e-3
    off, on = _iso_rms(p, HalfCarLQRParams(), dt), _iso_rms(p, HalfCarLQRParams(disp_scale=0.01), dt)
    assert on["heave_rms"] < 0.5 * off["heave_rms"]
    assert on["heave_acc_rms"] <= off["heave_acc_rms"]
    assert on["pitch_rms"] < 1.1 * off["pitch_rms"]
    for c in ("front", "rear"):
        assert off[f"{c}_susp_defl_rms"] < on[f"{c}_susp_defl_rms"] < 1.5 * off[f"{c}_susp_defl_rms"]


@pytest.mark.parametrize("name", sorted(SETS))
def test_pitch_scale_lowers_the_pitch_rms(name):
    """As above with θ_0 = 0.01 rad: pitch RMS measured ×0.487 (du_zhang, 2.42 -> 1.18 mrad) and
    ×0.499 (the pair); heave RMS within 0.1 %, pitch acceleration ×0.955-0.959."""
    p, dt = SETS[name], 1e-3
    off, on = _iso_rms(p, HalfCarLQRParams(), dt), _iso_rms(p, HalfCarLQRParams(pitch_scale=0.01), dt)
    assert on["pitch_rms"] < 0.6 * off["pitch_rms"]
    assert on["pitch_acc_rms"] <= off["pitch_acc_rms"]
    assert on["heave_rms"] < 1.01 * off["heave_rms"]


@pytest.mark.parametrize("name", sorted(SETS))
@pytest.mark.parametrize("dt", [1e-3, 1e-2])
@pytest.mark.parametrize("kw", [dict(disp_scale=0.01), dict(pitch_scale=0.01),
                                dict(disp_scale=0.003, pitch_scale=0.003)])
def test_the_loop_is_stable_and_follows_a_slow_road_lift(name, dt, kw):
    """Spectral radius of the loop [x, u_{k−1}, ξ] below 1 (measured e^{−2π f_r dt}: 0.99937 at 1 ms,
    0.9937 at 10 ms, the policy's high-pass states at f_r = 0.1 Hz); at 1e-4 Hz the body rises with
    a road lift under both wheels (heave per metre of road 1, measured within 5e-7: the high-pass
    washes the road out of the law), without pitch (< 5e-5 rad/m) and with only the high-pass's
    residual travel, ~f/f_r = 1e-3 per metre (measured 0.81-0.98e-3)."""
    p = SETS[name]
    d = design_lqg(p, HalfCarLQRParams(**kw), dt)
    rho = np.max(np.abs(np.linalg.eigvals(loop_matrix(p, dt, d.policy))))
    assert rho < 1.0
    assert rho == pytest.approx(math.exp(-2 * math.pi * 0.1 * dt), abs=1e-9)
    H = hl.sampled_loop_response(p, dt, [1e-4], 1e9, gain=d.policy.transfer)  # both wheels in phase
    assert abs(H["heave"][0]) == pytest.approx(1.0, abs=1e-3)
    assert abs(H["pitch"][0]) < 1e-4
    for c in ("front", "rear"):
        assert abs(H[f"{c}_susp_defl"][0]) < 2e-3


def test_disp_corner_acts_and_needs_a_term():
    p, dt = SETS["du_zhang"], 1e-2
    k01 = design_lqg(p, HalfCarLQRParams(pitch_scale=0.01), dt).K
    k02 = design_lqg(p, HalfCarLQRParams(pitch_scale=0.01, disp_corner=0.2), dt).K
    assert not np.allclose(k01, k02, rtol=1e-3)
    assert np.array_equal(k01, design_lqg(p, HalfCarLQRParams(pitch_scale=0.01, disp_corner=0.1), dt).K)
    with pytest.raises(ValidationError, match="disp_corner"):
        HalfCarLQRParams(disp_corner=0.1)
    for key in ("disp_scale", "pitch_scale"):
        for bad in (0.0, -0.01):
            with pytest.raises(ValidationError, match=key):
                HalfCarLQRParams(**{key: bad})


def _rig_runs(make_scenario, duration):
    sc = make_scenario(name="hc_lqr_weights", duration=duration, seed=5, rig=HALF_CAR,
                       road={"kind": "iso8608", "road_class": "C"}, actuator={"kind": "ideal"},
                       controllers=[{"kind": "lqr", "name": "plain"},
                                    {"kind": "lqr", "name": "heave", "disp_scale": 0.01},
                                    {"kind": "lqr", "name": "pitch", "pitch_scale": 0.01, "disp_corner": 0.1}])
    return {r.name: r for r in (simulate_run(sc, i) for i in range(3))}


def test_the_rig_runs_the_new_keys_deterministically(make_scenario):
    """The half car (MuJoCo, ideal struts) on 2 s of ISO class C at 20 m/s through
    simulate_run(parse_scenario(...)): two parses give bit-identical runs; measured heave RMS
    ×0.39 (5.7 -> 2.3 mm) with z_0 = 1 cm and pitch RMS ×0.51 (1.50 -> 0.77 mrad) with θ_0 = 0.01 rad
    against the plain design (the closed form's ×0.36 and ×0.49 on a long road)."""
    first, second = _rig_runs(make_scenario, 2.0), _rig_runs(make_scenario, 2.0)
    for name, run in first.items():
        assert set(run.timeseries) == set(second[name].timeseries)
        for col, v in run.timeseries.items():
            assert np.array_equal(v, second[name].timeseries[col]), (name, col)
    m = {name: run.metrics for name, run in first.items()}
    assert m["heave"]["body_disp_rms"] < 0.5 * m["plain"]["body_disp_rms"]
    assert m["pitch"]["pitch_rms"] < 0.65 * m["plain"]["pitch_rms"]


def test_the_quarter_car_refuses_pitch_scale(make_scenario):
    with pytest.raises(ScenarioError, match=r"pitch_scale: the quarter car has no pitch"):
        make_scenario(controllers=[{"kind": "lqr", "pitch_scale": 0.01}])
    # disp_scale is the quarter car's own key and runs there.
    make_scenario(controllers=[{"kind": "lqr", "disp_scale": 0.01}])
