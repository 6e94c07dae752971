"""The linear quarter car: ISO 8608 closed form, state space vs transfer functions, modes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, signal

from afc_mujoco import linear
from afc_mujoco.assets import mjcf_dir
from afc_mujoco.linear import (
    OUTPUTS,
    QuarterCar,
    frequency_response,
    iso8608_response_rms,
    modes,
    road_psd_temporal,
    state_space,
)

# Alleyne & Hedrick (1995), the seed's chapters 2-6 (mjcf/params/alleyne_hedrick.toml).
ALLEYNE_HEDRICK = QuarterCar(sprung_mass=290.0, unsprung_mass=59.0, k_s=16812.0, b_s=1000.0, k_t=190000.0)
# The seed's chapter 7 laboratory rig, Table 1 (mjcf/params/utm_rig.toml).
UTM_RIG = QuarterCar(sprung_mass=170.0, unsprung_mass=25.0, k_s=10520.0, b_s=1130.0, k_t=86240.0)
GD_C = 256e-6  # ISO 8608 class C, Gd(n0) [m³]


# --------------------------------------------------------------------------- ISO 8608 closed form


def test_iso8608_class_c_20ms_matches_shared_data_reference():
    """shared/data/README.md: 1.317 m/s², 13.3 mm, 0.296 — within 0.5 %.

    Convention that reproduces them: one-sided Gd(n) = Gd(n0)(n/0.1)^-2, band
    0.011-2.83 cycles/m at 20 m/s (0.22-56.6 Hz), G_z(f) = Gd(f/v)/v, g = 9.81 m/s².
    Measured: 1.31672 m/s², 13.2767 mm, 0.295719 (0.295820 with g = 9.80665).
    """
    r = iso8608_response_rms(ALLEYNE_HEDRICK, GD_C, 20.0)
    assert r["body_acc_rms"] == pytest.approx(1.317, rel=0.005)
    assert r["susp_defl_rms"] == pytest.approx(13.3e-3, rel=0.005)
    assert r["dynamic_tyre_load_ratio"] == pytest.approx(0.296, rel=0.005)
    assert set(r) == {"body_disp_rms", "body_acc_rms", "susp_defl_rms", "tyre_defl_rms", "dynamic_tyre_load_ratio"}
    ratio_g = iso8608_response_rms(ALLEYNE_HEDRICK, GD_C, 20.0, g=9.80665)["dynamic_tyre_load_ratio"]
    assert ratio_g / r["dynamic_tyre_load_ratio"] == pytest.approx(9.81 / 9.80665, rel=1e-12)


@pytest.mark.parametrize("qc", [ALLEYNE_HEDRICK, UTM_RIG], ids=["alleyne_hedrick", "utm_rig"])
def test_iso8608_integral_converged(qc):
    """Trapezoid on a log grid: each doubling of the points from 401 changes the RMS by < 1e-5, and the
    default (4001) agrees with adaptive quad (split at the two modes) within 1e-6."""
    ns = (401, 801, 1601, 3201)
    results = [iso8608_response_rms(qc, GD_C, 20.0, n_points=n) for n in ns]
    for coarse, fine in zip(results, results[1:]):
        for k, v in fine.items():
            assert abs(v / coarse[k] - 1) < 1e-5, k
    default = iso8608_response_rms(qc, GD_C, 20.0)
    f_lo, f_hi = 0.011 * 20.0, 2.83 * 20.0
    breaks = sorted([f_lo, *(m.frequency for m in modes(qc)), f_hi])
    for key in ("body_acc", "susp_defl", "tyre_defl"):
        def integrand(f):
            return abs(frequency_response(qc, f)[key]) ** 2 * road_psd_temporal(f, GD_C, 20.0)
        var = sum(integrate.quad(integrand, a, b, epsrel=1e-12, limit=200)[0] for a, b in zip(breaks, breaks[1:]))
        assert default[f"{key}_rms"] == pytest.approx(math.sqrt(var), rel=1e-6)


def test_iso8608_scales_with_class_and_accepts_mapping():
    base = iso8608_response_rms(ALLEYNE_HEDRICK, GD_C, 20.0)
    d = iso8608_response_rms(vars(ALLEYNE_HEDRICK), 4 * GD_C, 20.0)  # one class rougher: ×2 RMS
    for k in base:
        assert d[k] == pytest.approx(2 * base[k], rel=1e-12)
    with pytest.raises(ValueError, match="band"):
        iso8608_response_rms(ALLEYNE_HEDRICK, GD_C, 20.0, band=(2.83, 0.011))


def test_params_file_maps_onto_quarter_car():
    path = mjcf_dir() / "params" / "alleyne_hedrick.toml"
    if not path.is_file():
        pytest.skip("mjcf/params/alleyne_hedrick.toml not present")
    # Through the loader: the set may take its values from the MJCF (from_mjcf).
    from afc_mujoco.rig.model import load_param_set
    assert QuarterCar.from_mapping(load_param_set("alleyne_hedrick")) == ALLEYNE_HEDRICK


def test_quarter_car_validation():
    with pytest.raises(ValueError, match="sprung_mass must be > 0"):
        QuarterCar(0.0, 59.0, 16812.0, 1000.0, 190000.0)
    with pytest.raises(ValueError, match="b_s must be >= 0"):
        QuarterCar(290.0, 59.0, 16812.0, -1.0, 190000.0)
    with pytest.raises(ValueError, match="missing parameter\\(s\\) k_t"):
        QuarterCar.from_mapping({"sprung_mass": 1, "unsprung_mass": 1, "k_s": 1, "b_s": 1})


# --------------------------------------------------------------------------- state space vs closed form


# scipy converts StateSpace to a transfer function for freqresp and warns when it trims the
# numerator's leading zeros (exact zeros here); the direct solve below needs no conversion.
@pytest.mark.filterwarnings("ignore::scipy.signal.BadCoefficients")
@pytest.mark.parametrize("qc", [ALLEYNE_HEDRICK, UTM_RIG], ids=["alleyne_hedrick", "utm_rig"])
def test_frequency_response_matches_state_space(qc):
    """Closed-form transfer functions vs the state-space model: scipy.signal.freqresp and
    C (jωI − A)⁻¹ B + D solved directly, 0.05-200 Hz, rtol 1e-9."""
    A, B, C, D = state_space(qc)
    f = np.geomspace(0.05, 200.0, 400)
    closed = frequency_response(qc, f)
    direct = np.array([C @ np.linalg.solve(2j * np.pi * fk * np.eye(4) - A, B[:, 0]) + D[:, 0] for fk in f])
    for i, name in enumerate(OUTPUTS):
        _, h = signal.freqresp(signal.StateSpace(A, B[:, :1], C[i:i + 1], D[i:i + 1, :1]), w=2 * np.pi * f)
        np.testing.assert_allclose(closed[name], h, rtol=1e-9, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(closed[name], direct[:, i], rtol=1e-9, atol=1e-12, err_msg=name)


def test_frequency_response_limits():
    low = frequency_response(ALLEYNE_HEDRICK, np.array([1e-4]))
    assert low["body_disp"][0] == pytest.approx(1.0, rel=1e-6)  # the car follows a slow road
    assert abs(low["susp_defl"][0]) < 1e-6 and abs(low["tyre_defl"][0]) < 1e-6
    high = frequency_response(ALLEYNE_HEDRICK, np.array([1e4]))
    assert high["tyre_defl"][0] == pytest.approx(-1.0, rel=1e-3)  # the wheel cannot follow


def test_lsim_steady_sine_matches_frequency_response():
    """The seed's ch. 7 sine (3.5 cm, 1.5 Hz) through lsim: after 30 s the responses are the
    frequency response's amplitude and phase (within 1e-4 of the amplitude)."""
    qc = ALLEYNE_HEDRICK
    A, B, C, D = state_space(qc)
    f, amp = 1.5, 0.035
    t = np.arange(0.0, 40.0, 5e-4)
    u = np.column_stack([amp * np.sin(2 * np.pi * f * t), np.zeros_like(t)])
    _, y, _ = signal.lsim(signal.StateSpace(A, B, C, D), u, t)
    h = frequency_response(qc, f)
    late = t >= 30.0
    for i, name in enumerate(OUTPUTS):
        expected = amp * np.abs(h[name]) * np.sin(2 * np.pi * f * t[late] + np.angle(h[name]))
        assert np.max(np.abs(y[late, i] - expected)) <= 1e-4 * amp * abs(h[name]), name


def test_actuator_force_static_response():
    """A constant actuator force f: susp_defl = f/k_s, the wheel and tyre do not move."""
    A, B, C, D = state_space(ALLEYNE_HEDRICK)
    dc = C @ np.linalg.solve(-A, B) + D
    f = 1000.0
    y = dict(zip(OUTPUTS, dc[:, 1] * f))
    assert y["susp_defl"] == pytest.approx(f / ALLEYNE_HEDRICK.k_s)
    assert y["body_disp"] == pytest.approx(f / ALLEYNE_HEDRICK.k_s)
    assert abs(y["tyre_defl"]) < 1e-12 and abs(y["body_acc"]) < 1e-9


# --------------------------------------------------------------------------- modes


def test_modes_undamped_match_closed_form():
    """b_s = 0: ω² roots of m_s m_u ω⁴ − (m_s (k_s + k_t) + m_u k_s) ω² + k_s k_t = 0."""
    q = QuarterCar(290.0, 59.0, 16812.0, 0.0, 190000.0)
    ms, mu, ks, kt = q.sprung_mass, q.unsprung_mass, q.k_s, q.k_t
    w2 = np.sort(np.roots([ms * mu, -(ms * (ks + kt) + mu * ks), ks * kt]))
    body, hop = modes(q)
    assert body.frequency == pytest.approx(math.sqrt(w2[0]) / (2 * math.pi), rel=1e-9)
    assert hop.frequency == pytest.approx(math.sqrt(w2[1]) / (2 * math.pi), rel=1e-9)
    assert body.damping_ratio == pytest.approx(0.0, abs=1e-9) and hop.damping_ratio == pytest.approx(0.0, abs=1e-9)


def test_modes_decoupled_limit():
    """m_u ≪ m_s and k_s ≪ k_t: body = ride mode sqrt(k_s k_t/(k_s+k_t)/m_s), ζ = b/(2 sqrt(k m_s));
    wheel hop sqrt((k_s+k_t)/m_u), ζ = b/(2 sqrt((k_s+k_t) m_u)); within 0.5 %."""
    q = QuarterCar(sprung_mass=300.0, unsprung_mass=0.3, k_s=10000.0, b_s=100.0, k_t=1.0e7)
    body, hop = modes(q)
    k_ride = q.k_s * q.k_t / (q.k_s + q.k_t)
    assert body.frequency == pytest.approx(math.sqrt(k_ride / q.sprung_mass) / (2 * math.pi), rel=5e-3)
    assert body.damping_ratio == pytest.approx(q.b_s / (2 * math.sqrt(q.k_s * q.sprung_mass)), rel=5e-3)
    k_hop = q.k_s + q.k_t
    assert hop.frequency == pytest.approx(math.sqrt(k_hop / q.unsprung_mass) / (2 * math.pi), rel=5e-3)
    assert hop.damping_ratio == pytest.approx(q.b_s / (2 * math.sqrt(k_hop * q.unsprung_mass)), rel=5e-3)


def test_modes_alleyne_hedrick_and_overdamped():
    body, hop = modes(ALLEYNE_HEDRICK)
    assert (body.name, hop.name) == ("body", "wheel_hop")
    assert body.frequency == pytest.approx(1.1694, abs=1e-4) and hop.frequency == pytest.approx(9.3590, abs=1e-4)
    assert body.damping_ratio == pytest.approx(0.2000, abs=1e-4)
    assert isinstance(body.frequency, float) and isinstance(body.damping_ratio, float)
    heavy = modes(QuarterCar(290.0, 59.0, 16812.0, 2.0e5, 190000.0))  # a damper that locks the strut
    assert all(m.frequency > 0 and math.isfinite(m.damping_ratio) for m in heavy)
    assert max(m.damping_ratio for m in heavy) > 1.0


def test_g_constant():
    assert linear.G == 9.81


# --------------------------------------------------------------------------- relative coordinates


@pytest.mark.parametrize("params", [ALLEYNE_HEDRICK, UTM_RIG], ids=["alleyne_hedrick", "utm_rig"])
def test_relative_state_space_is_the_same_quarter_car(params):
    """Same eigenvalues as state_space; from road displacement (ż_r = s z_r) to
    body_acc, susp_defl and tyre_defl it gives the closed-form responses."""
    A, B, C, D = linear.relative_state_space(params)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A)),
                               np.sort_complex(np.linalg.eigvals(state_space(params)[0])), rtol=1e-10)
    f = np.geomspace(0.1, 100.0, 50)
    ref = frequency_response(params, f)
    for i, key in enumerate(linear.REL_OUTPUTS):
        if key == "wheel_acc":
            continue
        s = 2j * math.pi * f
        h = np.array([(C[i] @ np.linalg.solve(si * np.eye(4) - A, B[:, 0]) + D[i, 0]) * si for si in s])
        np.testing.assert_allclose(h, ref[key], rtol=1e-9, err_msg=key)
    # The force input: f/m_s straight into body_acc.
    assert D[0, 1] == 1.0 / params.sprung_mass and D[1, 1] == -1.0 / params.unsprung_mass
    ss = linear.as_statespace(params)
    assert ss.input_labels == list(linear.REL_INPUTS) and ss.output_labels == list(linear.REL_OUTPUTS)
    np.testing.assert_array_equal(np.asarray(ss.A), A)


def test_road_velocity_psd_is_flat_and_matches_the_displacement_psd():
    f = np.array([0.5, 3.0, 20.0])
    g = road_psd_temporal(f, GD_C, 20.0) * (2 * math.pi * f) ** 2
    np.testing.assert_allclose(g, linear.road_velocity_psd(GD_C, 20.0), rtol=1e-12)
    with pytest.raises(ValueError, match="speed > 0"):
        linear.road_velocity_psd(GD_C, 0.0)
