"""Fuzzy controllers of seed chapters 2 and 5 (fl, flafc, af, af_afc): components
against independent references, the learning signals and their convergence, and
each chapter's ordering on the shipped scenarios (what holds is asserted; what the
physics forbids is a strict xfail with the measured numbers)."""

import math

import numpy as np
import pytest

from afc_mujoco import assets
from afc_mujoco.controllers import ControlContext, make_controller
from afc_mujoco.controllers.af import AF2, RLS3, MassFuzzyParams, RoadReference
from afc_mujoco.controllers.velocity import RateEstimator
from afc_mujoco.intelligent.fuzzy import MamdaniFuzzy
from afc_mujoco.rig import RigParams, compile_rig
from afc_mujoco.report_intelligent import signal_groups, signals_figure
from afc_mujoco.scenario import ScenarioError, load_scenario
from afc_mujoco.simulation import simulate

SEED = assets.scenarios_dir() / "seed"
METRICS = ("body_disp_rms", "susp_defl_rms", "body_acc_rms", "tyre_defl_rms")
CTX = ControlContext(dt=1e-3, rig=RigParams.from_model(compile_rig(param_set="alleyne_hedrick")))


def _obs(**kw):
    o = dict(t=0.0, body_acc=0.0, wheel_acc=0.0, susp_defl=0.0, body_disp=0.0, road_disp=0.0, f_act=0.0)
    o.update(kw)
    return o


# -- components ------------------------------------------------------------------------

def test_rate_estimator_recovers_velocity_of_a_sine_without_lag():
    """x = A sin(wt), a = -A w^2 sin(wt): the complementary filter gives A w cos(wt)
    to 0.1 % of the amplitude once the start-up has decayed (no lag at any frequency)."""
    dt, tau = 1e-3, 0.02
    for f in (0.5, 1.5, 9.0):
        w, A = 2 * math.pi * f, 0.01
        est = RateEstimator(dt, tau)
        t = np.arange(0, 3.0, dt)
        v = np.array([est(A * math.sin(w * tk), -A * w * w * math.sin(w * tk)) for tk in t])
        true = A * w * np.cos(w * t)
        err = np.max(np.abs(v - true)[t > 1.0])
        assert err < 1e-3 * A * w + 0.5 * A * w * w * dt, (f, err)


def test_road_reference_is_critically_damped():
    """Unit step of the road: no overshoot, 1 - (1 + wt) e^{-wt} to 1e-3."""
    w, dt = 10.0, 1e-4
    ref = RoadReference("road", 0.0, w, dt)
    t = np.arange(1, 20001) * dt
    r = np.array([ref(1.0)[0] for _ in t])
    assert r.max() <= 1.0 + 1e-9
    assert np.max(np.abs(r - (1 - (1 + w * t) * np.exp(-w * t)))) < 1e-3
    const = RoadReference("setpoint", 0.02, w, dt)
    assert const(0.5) == (0.02, 0.0)


def test_rls3_matches_least_squares():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(400, 3)) * [2.0, 0.02, 0.2]
    theta = np.array([290.0, 16812.0, 1000.0])
    y = X @ theta + rng.normal(scale=1.0, size=400)
    rls = RLS3((450.0, 0.0, 0.0), (1e4, 1e7, 1e6))
    for phi, yk in zip(X, y):
        rls.update(tuple(phi), yk)
    ls = np.linalg.lstsq(X, y, rcond=None)[0]
    assert np.allclose(rls.theta, ls, rtol=1e-4)


def test_af2_learns_the_body_mass_from_newtons_law():
    """Synthetic strut force, disturbance Q = -(k d + b v) and a = (F + Q)/m: the
    identifier finds m, k, b (the rate comes from the velocity filter: 1 %), the AF2
    output follows from the top of its range to within 5 % of m."""
    m, k, b, dt = 290.0, 16812.0, 1000.0, 1e-3
    af2 = AF2(MassFuzzyParams(), dt)
    assert af2.mass == pytest.approx(450.0)
    t = np.arange(0, 3.0, dt)
    d = 0.02 * np.sin(2 * math.pi * 1.3 * t)
    v = np.gradient(d, dt)
    dd = np.gradient(v, dt)
    F = 400 * np.sin(2 * math.pi * 2.1 * t + 0.3)
    a = (F - k * d - b * v) / m
    wheel = a - dd                     # body_acc - wheel_acc = d''
    out = [af2(_obs(f_act=F[i], body_acc=a[i], wheel_acc=wheel[i], susp_defl=d[i])) for i in range(len(t))]
    assert af2.rls.theta[0] == pytest.approx(m, rel=0.01)
    assert af2.rls.theta[1] == pytest.approx(k, rel=0.01) and af2.rls.theta[2] == pytest.approx(b, rel=0.02)
    assert np.max(np.abs(np.array(out[-500:]) - m)) < 0.05 * m
    assert abs(af2.residual) < 0.01 * np.max(np.abs(F))


def test_fl_is_the_mamdani_controller_on_deflection_and_filtered_velocity():
    fl = make_controller("fl", {"defl_gain": 5.0, "vel_gain": 2.0, "force_gain": 1000.0}, CTX)
    ref = MamdaniFuzzy(5.0, 2.0, 1000.0)
    vel = RateEstimator(1e-3, 0.02)
    for k in range(200):
        d = 0.03 * math.sin(0.05 * k)
        o = _obs(susp_defl=d, body_acc=0.5 * math.cos(0.05 * k))
        assert fl(o) == pytest.approx(ref(d, vel(d, o["body_acc"])), abs=1e-9)
    # sign: an extending, extended suspension gets a contracting (negative) force
    fl.reset()
    fl(_obs(susp_defl=0.0))
    assert fl(_obs(susp_defl=0.02)) < 0.0


def test_flafc_adds_the_afc_term():
    p = {"fl": {"defl_gain": 5.0, "vel_gain": 2.0, "force_gain": 1000.0}}
    flafc = make_controller("flafc", p, CTX)
    fl = make_controller("fl", p["fl"], CTX)
    o = _obs(susp_defl=0.01, f_act=150.0, body_acc=0.3)
    assert flafc(o) == pytest.approx(fl(o) + 150.0 - 290.0 * 0.3)


def test_af_starts_as_a_pd_table_and_pushes_a_low_body_up():
    af = make_controller("af", {"reference": "setpoint", "learn": False}, CTX)
    assert af(_obs(body_disp=-0.05)) > 0.0
    af.reset()
    assert af(_obs(body_disp=0.05)) < 0.0
    af.reset()
    assert af(_obs()) == pytest.approx(0.0, abs=1e-9)


def test_af1_learning_removes_a_steady_error():
    """A mass-spring plant with a constant 300 N disturbance under AF1 (set value 0):
    the fixed table leaves a steady error; learning on eps drives it below 5 %."""
    def run(learn):
        ctl = make_controller("af", {"reference": "setpoint", "learn": learn,
                                     "learning_rate": [0.05, 0.0, 0.0]}, CTX)
        m, k, c, z, v, dt = 290.0, 16812.0, 1000.0, 0.0, 0.0, 1e-3
        for i in range(20000):
            a = (-k * z - c * v + 300.0 + ctl(_obs(t=i * dt, body_disp=z, body_acc=(0 if i == 0 else a)))) / m
            v += a * dt
            z += v * dt
        return z
    fixed, learned = run(False), run(True)
    assert fixed > 0.003
    assert abs(learned) < 0.05 * fixed


def test_bad_parameters_are_refused(make_scenario):
    with pytest.raises(ScenarioError, match="defl_gain"):
        make_scenario(controllers=[{"kind": "fl", "defl_gain": 0.0}])
    with pytest.raises(ScenarioError, match="mass_range"):
        make_scenario(controllers=[{"kind": "af_afc", "mass": {"mass_range": [300.0, 100.0]}}])
    with pytest.raises(ValueError, match="mass_init"):
        make_controller("af_afc", {"mass": {"mass_init": 600.0}}, CTX)


# -- the chapters' scenarios -----------------------------------------------------------

@pytest.fixture(scope="module")
def ch5():
    return simulate(load_scenario(SEED / "ch5_step_6cm_af_afc_hydraulic.toml"))


@pytest.fixture(scope="module")
def ch2():
    return simulate(load_scenario(SEED / "ch2_bump_4cm_flafc_hydraulic.toml"))


def _better(res, a, b, key):
    return res.runs[a].metrics[key] < res.runs[b].metrics[key]


@pytest.mark.parametrize("key", METRICS)
def test_ch5_af_and_af_afc_beat_passive_on_all_four(ch5, key):
    """Measured (RMS vs passive): AF -2.6 / -32 / -25 / -18 %, AF-AFC -4.0 / -20 / -48 / -24 %."""
    assert _better(ch5, "af", "passive", key)
    assert _better(ch5, "af_afc", "passive", key)


@pytest.mark.parametrize("key", ["body_disp_rms", "body_acc_rms", "tyre_defl_rms"])
def test_ch5_af_afc_beats_af(ch5, key):
    assert _better(ch5, "af_afc", "af", key)


@pytest.mark.xfail(strict=True, reason=(
    "physics: at low frequency the AFC loop removes the passive spring and damper from the body, "
    "so AF = AF-AFC + the passive suspension in parallel: AF is the stiffer follower of the new "
    "road level and keeps the smaller suspension deflection while AF-AFC wins body acceleration "
    "(measured susp_defl_rms vs passive: AF -32 %, AF-AFC -20 %)"))
def test_ch5_af_afc_beats_af_on_suspension_deflection(ch5):
    assert _better(ch5, "af_afc", "af", "susp_defl_rms")


def test_ch5_learning_converges_on_measured_signals(ch5):
    ts = ch5.runs["af_afc"].timeseries
    t = ts["t"]
    early, late = (t > 0.5) & (t < 1.5), t > 4.0
    # AF2: M' starts high, settles within 2 % of the rig's body mass; residual dies away
    m = ts["mass_estimate"]
    assert m[0] == pytest.approx(450.0) and abs(m[-1] - 290.0) < 0.02 * 290.0
    assert np.ptp(m[late]) < 1.0
    rms = lambda x: float(np.sqrt(np.mean(x * x)))  # noqa: E731
    assert rms(ts["af2_residual"][late]) < 0.01 * rms(ts["af2_residual"][early])
    # AF1 (both runs): eps dies away and the consequents stop moving
    for run in ("af", "af_afc"):
        r = ch5.runs[run].timeseries
        assert rms(r["af1_error"][late]) < 0.05 * rms(r["af1_error"][early]), run
        y = np.stack([r[f"af1_y{i}"] for i in range(9)])
        assert np.max(np.ptp(y[:, late], axis=1)) < 0.02 * np.max(np.ptp(y[:, early], axis=1)), run
    assert np.all(ts["afc_gain"] == 1.0)       # the health monitor never tripped


@pytest.mark.parametrize("key", METRICS)
def test_ch2_flafc_beats_passive_on_all_four(ch2, key):
    """Measured (RMS vs passive): FLAFC -25 / -2 / -66 / -36 %, with ILC -13 / -9 / -50 / -26 %."""
    assert _better(ch2, "flafc", "passive", key)
    assert _better(ch2, "flafc_ilc", "passive", key)


@pytest.mark.parametrize("key", ["body_disp_rms", "body_acc_rms", "tyre_defl_rms"])
def test_ch2_flafc_beats_fl(ch2, key):
    assert _better(ch2, "flafc", "fl", key)
    assert _better(ch2, "flafc_ilc", "fl", key)


@pytest.mark.parametrize("key", ["body_disp_rms", "susp_defl_rms", "body_acc_rms"])
def test_ch2_fl_beats_passive(ch2, key):
    """Measured: -5.7 / -33 / -5.1 %."""
    assert _better(ch2, "fl", "passive", key)


@pytest.mark.xfail(strict=True, reason=(
    "FL (the suspension-deflection/-velocity table with these gains: a damper of ~960 N s/m "
    "saturating at ~750 N) adds damping to the passive suspension, which passes more of the bump "
    "to the wheel: tyre deflection RMS +0.8 % vs passive"))
def test_ch2_fl_beats_passive_on_tyre_deflection(ch2):
    assert _better(ch2, "fl", "passive", "tyre_defl_rms")


@pytest.mark.xfail(strict=True, reason=(
    "physics, as in ch. 5: with M' = m_s the AFC loop removes k_s and b_s from the body, so FL = "
    "FLAFC + the passive suspension in parallel and keeps the smaller suspension deflection "
    "(measured susp_defl_rms vs passive: FL -33 %, FLAFC -2 %)"))
def test_ch2_flafc_beats_fl_on_suspension_deflection(ch2):
    assert _better(ch2, "flafc", "fl", "susp_defl_rms")


def test_ch2_iterative_learning_raises_the_mass_to_its_clip(ch2):
    ts = ch2.runs["flafc_ilc"].timeseries
    m = ts["mass_estimate"]
    assert m[0] == pytest.approx(145.0) and m[-1] == pytest.approx(290.0)
    assert np.all(np.diff(m) >= 0.0)
    assert ts["ilc_error_rms"].max() > 0.0


def test_ch2_ideal_actuator_50ms_edges():
    """The seed's sharp bump with an ideal strut: FLAFC still beats FL and passive on
    body displacement and acceleration (measured -43 % / -38 % vs passive); with
    50 ms edges it loses suspension and tyre deflection (the wheel keeps only the
    FL's damping), see scenarios/README.md."""
    res = simulate(load_scenario(SEED / "ch2_bump_4cm_flafc_ideal.toml"))
    for key in ("body_disp_rms", "body_acc_rms"):
        assert _better(res, "flafc", "fl", key) and _better(res, "flafc", "passive", key)


# -- determinism and the figure ----------------------------------------------------------

def test_af_afc_run_is_bit_reproducible():
    sc = load_scenario(SEED / "ch5_step_6cm_af_afc_hydraulic.toml",
                       ["duration=1.0", "controllers.0.kind=af_afc", "controllers.0.name=again"])
    a, b = simulate(sc), simulate(sc)
    for run in a.runs:
        for col, v in a.runs[run].timeseries.items():
            assert np.array_equal(v, b.runs[run].timeseries[col]), (run, col)


def test_signals_figure(ch5):
    png = signals_figure(ch5)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    labels = [g[0] for g in signal_groups(ch5.runs["af_afc"])]
    assert labels[0].startswith("Estimated mass") and any("AF2 learning" in x for x in labels)
    assert signal_groups(ch5.runs["passive"]) == []
