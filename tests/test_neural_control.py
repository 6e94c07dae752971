"""Neural and shaped AFC (seed chs. 3, 6, 7): fnafc, sanafc, afcis, their training and report.

References are independent of the code under test: numpy least squares for the learning
targets, scipy's Welch on a pure sinusoid for the band metric, the linear model's modes for
the shaper design.  The seed orderings are regression tests on the shipped scenarios
(simulated once per module); the shaper maths itself is tested in tests/test_shaping.py.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from afc_mujoco import assets
from afc_mujoco.controllers import ControlContext, make_controller
from afc_mujoco.controllers.afcis import design_modes, design_shaper
from afc_mujoco.controllers.fnafc import load_network, resolve_weights
from afc_mujoco.controllers.sanafc import BodyEquationRLS
from afc_mujoco.intelligent.shaping import Shaper, convolve, residual_vibration, shaper
from afc_mujoco.linear import modes
from afc_mujoco.report_shaping import band_rms, psd, vibration_metrics
from afc_mujoco.rig import RigParams, compile_rig, load_param_set
from afc_mujoco.scenario import ScenarioError, load_scenario
from afc_mujoco.simulation import simulate
from afc_mujoco.train_fnafc import body_equation_mass, residual_mass_target, train

RIGS = {s: RigParams.from_model(compile_rig(param_set=s)) for s in ("utm_rig", "alleyne_hedrick")}

SEED = assets.scenarios_dir() / "seed"
CH3 = SEED / "ch3_fig8_12_three_bumps_hydraulic.toml"
CH3_TRAIN = SEED / "ch3_fnafc_training_data.toml"
CH6 = SEED / "ch6_fig5_bang_bang_8cm_hydraulic.toml"
CH7_FIG11 = SEED / "ch7_sanafc_fig11_sine_1p5hz_3p5cm_pneumatic.toml"
CH7_FIG12 = SEED / "ch7_sanafc_fig12_sine_0p8hz_1p25cm_pneumatic.toml"
FOUR = ("body_disp_rms", "susp_defl_rms", "body_acc_rms", "tyre_defl_rms")


@pytest.fixture(scope="module")
def results():
    cache = {}

    def get(path):
        if path not in cache:
            cache[path] = simulate(load_scenario(path))
        return cache[path]

    return get


def _m(result, run, key):
    return result.runs[run].metrics[key]


# --------------------------------------------------------------------------- FNAFC (ch. 3)


def test_residual_mass_target_is_the_windowed_least_squares_mass():
    rng = np.random.default_rng(0)
    dt, n = 1e-3, 3000
    a = np.sin(np.arange(n) * dt * 2 * math.pi * 2.0) * np.where(np.arange(n) < 2000, 1.0, 0.0)
    f = 120.0 * a + rng.normal(0.0, 5.0, n)
    M = residual_mass_target(f, a, dt, window=0.2, min_acc=0.05)
    k = 1000                                   # reference: argmin_M sum (f - M a)^2 on the window
    w = slice(k - 100, k + 101)
    ref = np.linalg.lstsq(a[w, None], f[w], rcond=None)[0][0]
    assert M[k] == pytest.approx(ref, rel=1e-12)
    assert abs(np.nanmedian(M[:1800]) - 120.0) < 2.0
    assert np.all(np.isnan(M[2200:]))          # at rest: no information, no target


def test_body_equation_regression_recovers_mass_spring_damper():
    rng = np.random.default_rng(1)
    dt = 1e-3
    t = np.arange(0, 4, dt)
    x = 0.01 * np.sin(2 * math.pi * 1.3 * t) + 0.004 * np.sin(2 * math.pi * 7.1 * t)
    a = 2.0 * np.sin(2 * math.pi * 0.9 * t + 0.3) + rng.normal(0, 0.05, t.size)
    xd = np.gradient(x, dt)
    ts = {"body_acc": a, "susp_defl": x, "f_act": 290.0 * a + 16812.0 * x + 1000.0 * xd + 3.0}
    fit = body_equation_mass(ts, dt)
    assert fit["m"] == pytest.approx(290.0, rel=1e-6)
    assert fit["k"] == pytest.approx(16812.0, rel=1e-4)
    assert fit["b"] == pytest.approx(1000.0, rel=1e-3)


def test_shipped_weights_match_the_scenarios_fl_gains_and_load():
    net = load_network("seed/data/fnafc_weights.json")
    assert net.sizes == (2, 3, 1)
    meta = json.loads(resolve_weights("seed/data/fnafc_weights.json").read_text())["meta"]
    train_sc, run_sc = load_scenario(CH3_TRAIN), load_scenario(CH3)
    fl_train = train_sc.controllers[0].model_dump(exclude={"kind", "name"})
    fl_run = next(c for c in run_sc.controllers if c.kind == "fnafc").fl.model_dump()
    assert meta["fl"] == fl_train == fl_run
    assert meta["scenario"] == CH3_TRAIN.name and "train-fnafc" in meta["command"]
    # the physical mass from the same data, as the training command reports it
    assert meta["body_equation_mass"]["m"] == pytest.approx(290.0, rel=0.01)


def _ideal_training_file(tmp_path):
    """The training scenario with the ideal actuator, for speed: its [force_loop]
    table (which the ideal actuator refuses) dropped."""
    text = CH3_TRAIN.read_text()
    head, rest = text.split("[force_loop]", 1)
    tail = rest[rest.index("[[controllers]]"):]
    path = tmp_path / "ch3_train_ideal.toml"
    path.write_text(head.replace('kind = "hydraulic"', 'kind = "ideal"') + tail)
    return path


def test_training_is_deterministic_and_refuses_a_non_fl_run(tmp_path):
    short = ["duration=4", "sim.timestep=0.001"]
    path = _ideal_training_file(tmp_path)
    a, _ = train(path, tmp_path / "a.json", overrides=short, epochs=200)
    b, meta = train(path, tmp_path / "b.json", overrides=short, epochs=200)
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()
    assert np.array_equal(a.w, b.w) and meta["epochs"] == 200
    with pytest.raises(ScenarioError, match="FL outer loop"):
        train(CH3, tmp_path / "c.json", run="fnafc")


@pytest.mark.slow
def test_training_command_line(tmp_path):
    out = tmp_path / "w.json"
    cmd = [sys.executable, "-m", "afc_mujoco.train_fnafc", str(_ideal_training_file(tmp_path)), "--out", str(out),
           "--epochs", "50", "--set", "duration=3", "--set", "sim.timestep=0.001"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env={"MUJOCO_GL": "disable",
                                                                             "PATH": "/usr/bin:/bin"})
    assert p.returncode == 0, p.stderr
    assert load_network(out).sizes == (2, 3, 1)
    bad = subprocess.run(cmd[:3] + [str(CH3), "--out", str(tmp_path / "x.json")], capture_output=True,
                         text=True, timeout=60, env={"MUJOCO_GL": "disable", "PATH": "/usr/bin:/bin"})
    assert bad.returncode == 2 and "choose one with --run" in bad.stderr


@pytest.mark.slow
def test_fnafc_better_than_fl_better_than_passive_on_the_four_responses(results):
    res = results(CH3)
    for key in FOUR:
        assert _m(res, "fnafc", key) < _m(res, "fl", key) < _m(res, "passive", key), key


def test_fnafc_mass_estimate_comes_from_the_network(results):
    ts = results(CH3).runs["fnafc"].timeseries
    m = ts["mass_estimate"]
    net = load_network("seed/data/fnafc_weights.json")
    k = int(np.argmax(np.abs(ts["z_s"])))
    assert m[k] == pytest.approx(net.forward_sample((ts["z_s"][k], -ts["susp_defl"][k]))[0], rel=1e-9)
    assert 0.05 * 290 <= m.min() and m.max() <= 1.9 * 290 and np.ptp(m) > 1.0


# --------------------------------------------------------------------------- SANAFC (ch. 7)


def test_body_equation_rls_converges_to_least_squares():
    rng = np.random.default_rng(2)
    n, dt = 4000, 1e-3
    t = np.arange(n) * dt
    a = 3 * np.sin(2 * math.pi * 1.5 * t) + rng.normal(0, 0.3, n)
    x = 0.02 * np.sin(2 * math.pi * 1.5 * t + 1.0)
    xd = np.gradient(x, dt)
    f = 170 * a + 10520 * x + 1130 * xd + rng.normal(0, 1.0, n)
    rls = BodyEquationRLS(100.0, forgetting=1.0, p0=1e8)
    for k in range(n):
        rls.update(f[k], a[k], x[k], xd[k])
    ref = np.linalg.lstsq(np.column_stack([a, x, xd, np.ones(n)]), f, rcond=None)[0]
    assert rls.mass == pytest.approx(ref[0], rel=1e-3)
    assert rls.theta[1] / 0.01 == pytest.approx(ref[1], rel=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("path", [CH7_FIG11, CH7_FIG12])
def test_sanafc_better_than_pid_better_than_passive(results, path):
    res = results(path)
    keys = ("body_acc_rms", "body_disp_rms")
    if path == CH7_FIG11:
        keys += ("susp_defl_rms",)      # at 0.8 Hz isolating the body costs suspension travel
    for key in keys:
        assert _m(res, "sanafc", key) < _m(res, "pid", key) < _m(res, "passive", key), key
    assert _m(res, "sanafc", "tyre_defl_rms") < _m(res, "passive", "tyre_defl_rms")


@pytest.mark.slow
def test_sanafc_networks_learn_the_mass_and_the_inverse(results):
    ts = results(CH7_FIG11).runs["sanafc"].timeseries
    late = ts["t"] > 5.0
    assert np.all(np.abs(ts["mass_estimate"][late] / 170.0 - 1.0) < 0.03)     # utm_rig m_s = 170 kg
    assert np.all(np.abs(ts["mass_target"][late] / 170.0 - 1.0) < 0.02)
    assert abs(np.mean(ts["h_gain"][ts["t"] > 8.0]) - 1.0) < 0.1              # G_a ~ 1: H ~ 1


def test_sanafc_sees_observations_only_and_resets():
    ctx = ControlContext(dt=1e-3, rig=RIGS["utm_rig"])
    c = make_controller("sanafc", {}, ctx)
    rng = np.random.default_rng(3)
    obs = [{"t": k * 1e-3, "body_acc": float(rng.normal()), "wheel_acc": float(rng.normal()),
            "susp_defl": 0.01 * float(rng.normal()), "body_disp": 0.01 * float(rng.normal()),
            "road_disp": 0.0, "f_act": 100 * float(rng.normal())} for k in range(300)]
    first = [c(o) for o in obs]
    c.reset()
    assert [c(o) for o in obs] == first


# --------------------------------------------------------------------------- AFCIS (ch. 6)


def test_afcis_shaper_is_designed_from_the_linear_model():
    ctx = ControlContext(dt=1e-3, rig=RIGS["alleyne_hedrick"])
    c = make_controller("afcis", {"shaper": "zvd", "mode": "wheel_hop"}, ctx)
    wheel = modes(load_param_set("alleyne_hedrick"))[1]
    t, a = shaper("zvd", 2 * math.pi * wheel.frequency, wheel.damping_ratio)
    ref = Shaper(t, a, 1e-3)
    assert c.shaper.delays == ref.delays and np.allclose(c.shaper.amplitudes, ref.amplitudes, rtol=0, atol=1e-15)
    both = design_shaper("zv", "both", RIGS["alleyne_hedrick"])
    body_seq = shaper("zv", 2 * math.pi * modes(load_param_set("alleyne_hedrick"))[0].frequency,
                      modes(load_param_set("alleyne_hedrick"))[0].damping_ratio)
    wheel_seq = shaper("zv", 2 * math.pi * wheel.frequency, wheel.damping_ratio)
    exp = convolve(body_seq, wheel_seq)
    assert np.allclose(both[0], exp[0]) and np.allclose(both[1], exp[1])


def test_afcis_design_follows_the_nominal_rig_for_any_mass():
    assert design_modes("body", RIGS["utm_rig"])[0] == modes(load_param_set("utm_rig"))[0]
    assert design_modes("body", RIGS["alleyne_hedrick"])[0] == modes(load_param_set("alleyne_hedrick"))[0]
    # a mass no parameter set has: designed from the rig's own values
    odd = dataclasses.replace(RIGS["alleyne_hedrick"], sprung_mass=123.0)
    p = {**load_param_set("alleyne_hedrick"), "sprung_mass": 123.0}
    assert design_modes("both", odd) == list(modes(p))


def test_realised_wheel_hop_shapers_zvd_more_robust_than_zv():
    # the controller's realised (1 ms rounded) sequences on the design mode and +-20 % off it
    wheel = modes(load_param_set("alleyne_hedrick"))[1]
    w, z = 2 * math.pi * wheel.frequency, wheel.damping_ratio
    ctx = ControlContext(dt=1e-3, rig=RIGS["alleyne_hedrick"])
    V = {}
    for kind in ("zv", "zvd"):
        s = make_controller("afcis", {"shaper": kind}, ctx).shaper
        V[kind] = [residual_vibration(s.realised_times, s.amplitudes, w * e, z) for e in (0.8, 1.0, 1.2)]
    assert V["zv"][1] < 2.0 and V["zvd"][1] < 1.0          # rounding only (shaping.py's bound)
    assert V["zvd"][0] < V["zv"][0] and V["zvd"][2] < V["zv"][2]


def test_band_rms_of_a_sinusoid_is_its_rms():
    dt = 1e-3
    t = np.arange(0, 16.384, dt)
    y = 0.02 * np.sin(2 * math.pi * 9.36 * t)
    f, G = psd(y, dt, 4096)
    assert band_rms(f, G, 9.36) == pytest.approx(0.02 / math.sqrt(2), rel=0.02)
    assert band_rms(f, G, 1.17) < 1e-3 * 0.02


@pytest.mark.slow
def test_afcis_hybrid_better_than_afc_better_than_passive_at_the_body_mode(results):
    vib = vibration_metrics(results(CH6))["runs"]
    for hybrid in ("afcis_zv", "afcis_zvd", "afcis_zvdd"):
        assert vib[hybrid]["vib_body"] < vib["afc"]["vib_body"] < vib["passive"]["vib_body"], hybrid
        # at the wheel-hop mode the design mode: the shaped AFC also beats passive and AFC
        assert vib[hybrid]["vib_wheel_hop"] < vib["passive"]["vib_wheel_hop"] < vib["afc"]["vib_wheel_hop"]
    assert vib["afcis_zvdd"]["vib_body"] < vib["afcis_zvd"]["vib_body"] < vib["afcis_zv"]["vib_body"]


@pytest.mark.slow
def test_afcis_time_responses_beat_passive(results):
    res = results(CH6)
    for key in ("body_disp_rms", "body_acc_rms", "susp_defl_rms", "tyre_defl_rms"):
        assert _m(res, "afcis_zvd", key) < _m(res, "passive", key), key
