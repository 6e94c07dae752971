"""Input shaping: ZV/ZVD/ZVDD sequences, residual vibration, the streaming shaper.

The independent reference is a second-order mode G(s) = ω²/(s² + 2ζωs + ω²) simulated
with ``scipy.signal.lsim`` (zero-order hold: exact for the piecewise-constant shaped
command) and its residual oscillation measured by a least-squares fit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from afc_mujoco.intelligent import SHAPER_KINDS, Shaper, convolve, residual_vibration, shaper

BODY = (2 * math.pi * 1.2, 0.1)     # a sprung-mass (body) mode: 1.2 Hz, ζ = 0.1
WHEEL = (2 * math.pi * 10.0, 0.05)  # a wheel-hop-like mode
MODES = [BODY, WHEEL, (2 * math.pi * 13.0, 0.0), (5.0, 0.5), (30.0, 0.9)]
DT = 1e-3                           # control period [s]


@pytest.mark.parametrize("kind", list(SHAPER_KINDS))
@pytest.mark.parametrize("omega,zeta", MODES)
def test_shaper_sequences(kind, omega, zeta):
    t, a = shaper(kind, omega, zeta)
    half = math.pi / (omega * math.sqrt(1 - zeta**2))
    assert len(t) == len(a) == SHAPER_KINDS[kind]
    assert t[0] == 0.0
    np.testing.assert_allclose(t, np.arange(len(t)) * half, rtol=1e-15)
    assert a.sum() == pytest.approx(1.0, abs=1e-15)
    assert np.all(a > 0)
    assert residual_vibration(t, a, omega, zeta) < 1e-10


@pytest.mark.parametrize("kind,expected", [
    ("zv", [1 / 2, 1 / 2]), ("zvd", [1 / 4, 1 / 2, 1 / 4]), ("zvdd", [1 / 8, 3 / 8, 3 / 8, 1 / 8]),
])
def test_undamped_amplitudes_are_binomial(kind, expected):
    np.testing.assert_allclose(shaper(kind, 10.0, 0.0)[1], expected, rtol=1e-15)


def test_zv_amplitudes_follow_seed_eq6():
    omega, zeta = BODY
    K = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    np.testing.assert_allclose(shaper("zv", omega, zeta)[1], [1 / (1 + K), K / (1 + K)], rtol=1e-15)


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="kind"):
        shaper("zvx", 1.0, 0.1)
    with pytest.raises(ValueError, match="omega"):
        shaper("zv", 0.0, 0.1)
    with pytest.raises(ValueError, match="zeta"):
        shaper("zv", 1.0, 1.0)


# --------------------------------------------------------------------------- simulation reference


def simulate_step(shp: Shaper | None, omega, zeta, t_end=6.0):
    """Shaped (or plain) unit step through G(s); returns t [s], y [-]."""
    t = np.arange(0.0, t_end, DT)
    if shp is None:
        u = np.ones_like(t)
    else:
        shp.reset(0.0)
        u = np.array([shp(1.0) for _ in t])
    _, y, _ = signal.lsim(([omega**2], [1.0, 2 * zeta * omega, omega**2]), u, t, interp=False)
    return t, y


def residual_ratio(t, y, omega, zeta, t_last):
    """Amplitude of y - 1 after t_last relative to an unshaped step applied at t_last.

    Fits y - 1 = e^(-ζωt)(a cos ω_d t + b sin ω_d t) for t > t_last; an unshaped unit step
    at t_last leaves amplitude e^(ζω t_last)/√(1-ζ²) in the same basis.
    """
    wd = omega * math.sqrt(1 - zeta**2)
    m = t > t_last + DT
    env = np.exp(-zeta * omega * t[m])
    A = np.column_stack([env * np.cos(wd * t[m]), env * np.sin(wd * t[m])])
    (a, b), *_ = np.linalg.lstsq(A, y[m] - 1.0, rcond=None)
    return math.hypot(a, b) * math.sqrt(1 - zeta**2) * math.exp(-zeta * omega * t_last)


def test_zv_shaped_step_leaves_under_one_percent_at_design_frequency():
    omega, zeta = BODY
    shp = Shaper(*shaper("zv", omega, zeta), DT)
    t, y = simulate_step(shp, omega, zeta)
    shaped = residual_ratio(t, y, omega, zeta, shp.delay)
    t0, y0 = simulate_step(None, omega, zeta)
    plain = residual_ratio(t0, y0, omega, zeta, 0.0)
    assert plain == pytest.approx(1.0, rel=1e-6)           # the measure itself
    assert shaped <= 0.01
    # the rounding of t2 to the 1 ms grid is all that is left, as the module states
    assert 100 * shaped == pytest.approx(residual_vibration(shp.realised_times, shp.amplitudes, omega, zeta),
                                         rel=1e-8)


@pytest.mark.parametrize("kind", ["zv", "zvd"])
@pytest.mark.parametrize("freq_error", [0.8, 1.2])
def test_residual_vibration_formula_matches_simulation_off_design(kind, freq_error):
    omega, zeta = BODY
    shp = Shaper(*shaper(kind, omega, zeta), DT)
    actual = omega * freq_error
    t, y = simulate_step(shp, actual, zeta)
    sim = 100 * residual_ratio(t, y, actual, zeta, shp.delay)
    assert sim == pytest.approx(residual_vibration(shp.realised_times, shp.amplitudes, actual, zeta), rel=1e-8)


@pytest.mark.parametrize("omega,zeta", MODES)
@pytest.mark.parametrize("freq_error", [0.8, 1.2])
def test_robustness_increases_zv_to_zvd_to_zvdd(omega, zeta, freq_error):
    V = {k: residual_vibration(*shaper(k, omega, zeta), omega * freq_error, zeta) for k in SHAPER_KINDS}
    assert V["zvdd"] < V["zvd"] < V["zv"] < 100.0


def test_residual_vibration_is_100_percent_for_no_shaping_and_vectorises():
    assert residual_vibration([0.0], [1.0], 7.0, 0.2) == pytest.approx(100.0)
    t, a = shaper("zvd", *BODY)
    w = BODY[0] * np.linspace(0.5, 1.5, 11)
    V = residual_vibration(t, a, w, BODY[1])
    assert V.shape == (11,) and V[5] < 1e-10
    assert residual_vibration(t, a, w[3], BODY[1]) == pytest.approx(V[3], rel=1e-14)


def test_convolved_shaper_cancels_both_modes():
    t, a = convolve(shaper("zvd", *BODY), shaper("zv", *WHEEL))
    assert len(t) == 6 and t[0] == 0.0 and np.all(np.diff(t) > 0)
    assert a.sum() == pytest.approx(1.0, abs=1e-15)
    assert residual_vibration(t, a, *BODY) < 1e-10
    assert residual_vibration(t, a, *WHEEL) < 1e-10
    # coincident impulse times are merged: ZV * ZV of one mode = ZVD of it
    tm, am = convolve(shaper("zv", *BODY), shaper("zv", *BODY))
    tz, az = shaper("zvd", *BODY)
    np.testing.assert_allclose(tm, tz, rtol=1e-15)
    np.testing.assert_allclose(am, az, rtol=1e-14)


# --------------------------------------------------------------------------- streaming


@pytest.mark.parametrize("kind", list(SHAPER_KINDS))
def test_streaming_shaper_equals_offline_convolution(kind):
    times, amps = convolve(shaper(kind, *BODY), shaper("zv", *WHEEL)) if kind == "zvdd" \
        else shaper(kind, *BODY)
    shp = Shaper(times, amps, DT)
    u = np.random.default_rng(0).normal(size=3000)
    streamed = np.array([shp(v) for v in u])
    h = np.zeros(int(round(times[-1] / DT)) + 1)
    for ti, ai in zip(times, amps):
        h[int(round(ti / DT))] += ai
    offline = np.convolve(u, h)[: u.size]
    np.testing.assert_allclose(streamed, offline, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(shp.taps(), h)


def test_streaming_shaper_reset_holds_a_constant_and_rounds_times():
    t, a = shaper("zv", *BODY)
    shp = Shaper(t, a, DT, initial=2.5)
    assert all(shp(2.5) == pytest.approx(2.5, rel=1e-15) for _ in range(1000))
    assert shp.delays == [0, round(t[1] / DT)]
    assert abs(shp.realised_times[1] - t[1]) <= DT / 2
    assert shp.delay == shp.realised_times[-1]


def test_shaper_too_fast_for_the_control_period_raises():
    t, a = shaper("zvd", 2 * math.pi * 2000.0, 0.0)    # half period 0.25 ms < dt/2
    with pytest.raises(ValueError, match="shorter dt"):
        Shaper(t, a, DT)
