"""The measurement chain, each imperfection against its definition.

Transducer bandwidth and anti-alias filter: -3 dB at the stated corner on the
physics grid; offset and drift: reading = value + bias + drift t; pressure
transducers: offsets per chamber times the areas; latency: the command
computed at t_k is applied exactly at t_k + latency; the ``lab`` profile: its
defaults under every key a scenario gives; same seed, same numbers.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "disable")

from afc_mujoco import actuation
from afc_mujoco.analog import Butterworth2, FirstOrder
from afc_mujoco.scenario import load_scenario
from afc_mujoco.sensor_profiles import LAB
from afc_mujoco.sensors import DAQConfig, SensorModel, SensorsConfig
from afc_mujoco.simulation import simulate_run

SEED = os.path.join(os.path.dirname(__file__), "..", "scenarios", "seed")


def _gain(flt_factory, f: float, h: float) -> float:
    """Steady-state amplitude ratio of a filter on a unit sine of f [Hz] sampled every h [s]."""
    flt = flt_factory()
    n = int(round(40.0 / (f * h)))  # 40 periods, the last 10 measured
    t = np.arange(n) * h
    x = np.sin(2 * np.pi * f * t)
    y = np.array([flt(float(v)) for v in x])
    tail = t > t[-1] - 10.0 / f
    w = 2 * np.pi * f * t[tail]   # least-squares sine fit: exact on any sampling
    coef, *_ = np.linalg.lstsq(np.column_stack([np.sin(w), np.cos(w)]), y[tail], rcond=None)
    return float(np.hypot(*coef))


@pytest.mark.parametrize("corner,h", [(25.0, 5e-4), (300.0, 5e-4), (250.0, 1e-3)])
def test_first_order_minus_3db_at_its_corner(corner, h):
    g = _gain(lambda: FirstOrder(corner, h), corner, h)
    assert 20 * math.log10(g) == pytest.approx(-3.0103, abs=0.01)
    assert _gain(lambda: FirstOrder(corner, h), corner / 50.0, h) == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("corner,h", [(25.0, 5e-4), (40.0, 1e-3)])
def test_butterworth_minus_3db_at_its_corner_and_12db_per_octave(corner, h):
    g = _gain(lambda: Butterworth2(corner, h), corner, h)
    assert 20 * math.log10(g) == pytest.approx(-3.0103, abs=0.01)
    # at 3 f_c the analogue Butterworth gives 1/sqrt(1 + 3^4); the bilinear map
    # compresses frequency, so the discrete filter attenuates at least as much
    g3 = _gain(lambda: Butterworth2(corner, h), 3 * corner, h)
    assert 0.8 / math.sqrt(82.0) < g3 <= 1 / math.sqrt(82.0)


def test_filters_start_at_rest_on_their_first_input():
    for flt in (FirstOrder(10.0, 1e-3), Butterworth2(10.0, 1e-3)):
        assert [flt(2.5) for _ in range(5)] == pytest.approx([2.5] * 5, abs=1e-12)


def _obs(t=0.0, **values):
    o = {"t": t, "body_acc": 0.0, "wheel_acc": 0.0, "susp_defl": 0.0, "body_disp": 0.0, "road_disp": 0.0,
         "f_act": 0.0}
    o.update(values)
    return o


def test_offset_and_drift_rate():
    s = SensorsConfig.model_validate({"body_acc": {"bias": 0.05, "drift": 0.002}})
    m = SensorModel(s, DAQConfig(), 0.01, 0)
    for t in (0.0, 1.0, 10.0, 100.0):
        assert m(_obs(t, body_acc=1.0))["body_acc"] == pytest.approx(1.0 + 0.05 + 0.002 * t, abs=1e-12)


def test_pressure_transducer_offsets_and_drift_enter_through_the_areas():
    s = SensorsConfig.model_validate({"f_act": {"source": "pressure", "pressure_offset": [300.0, -200.0],
                                                "pressure_drift": [10.0, 0.0]}})
    m = SensorModel(s, DAQConfig(), 0.01, 0)
    area_a, area_b = 1.2e-3, 1.0e-3
    for t in (0.0, 5.0):
        got = m(_obs(t), pressure_force=(100.0, area_a, area_b))["f_act"]
        assert got == pytest.approx(100.0 + area_a * (300.0 + 10.0 * t) - area_b * (-200.0), abs=1e-12)


def test_channel_bandwidth_filters_the_continuous_signal_before_sampling():
    # a 20 Hz accelerometer signal through a 20 Hz transducer: the samples carry -3 dB
    h, dt, f = 5e-4, 0.005, 20.0
    s = SensorsConfig.model_validate({"body_acc": {"bandwidth": 20.0}})
    m = SensorModel(s, DAQConfig(), dt, 0, physics_dt=h)
    n_sub = int(round(dt / h))
    out = []
    for k in range(int(4.0 / h)):
        t = k * h
        raw = _obs(t, body_acc=math.sin(2 * math.pi * f * t))
        if (k + 1) % n_sub:      # physics step between samples
            m.analog_step(raw)
        else:
            out.append((t, m(raw)["body_acc"]))
    t, y = np.array(out).T
    y = y[t > 2.0]
    # samples of a sine: the amplitude from the RMS over whole periods
    assert math.sqrt(2 * np.mean(y ** 2)) == pytest.approx(1 / math.sqrt(2), rel=0.01)


def test_lab_profile_fills_every_key_not_given():
    s = SensorsConfig.model_validate({"profile": "lab", "body_acc": {"noise_density": 0.0}})
    assert s.body_acc.noise_density == 0.0                           # the scenario's own key wins
    assert s.body_acc.bandwidth == LAB["body_acc"]["bandwidth"]      # the rest from the profile
    assert s.f_act.source == "pressure"
    assert s.susp_defl.adc_range == LAB["susp_defl"]["adc_range"]
    m = SensorModel(s, DAQConfig(), 0.01, 0, physics_dt=5e-4, force_scale=754.0)
    assert m.daq.bits == 12
    assert dict((c[0], c[4]) for c in m.chan)["f_act"] == 754.0      # full scale = the strut's force scale
    assert SensorModel(s, DAQConfig(bits=16), 0.01, 0).daq.bits == 16


def test_ideal_profile_is_exact():
    assert SensorsConfig.model_validate({"profile": "ideal"}).ideal


@pytest.mark.parametrize("latency,n_sub", [(0.001, 1), (0.0015, 2), (0.0005, 2), (0.003, 2)])
def test_latency_is_exactly_the_stated_time(monkeypatch, latency, n_sub):
    """Every command the controller computes at t_k reaches the actuator at t_k + latency."""
    applied = []
    original = actuation.IdealForce.apply

    def spy(self, action, physics):
        applied.append((physics.data.ptr.time, action))
        original(self, action, physics)

    monkeypatch.setattr(actuation.IdealForce, "apply", spy)
    sc = load_scenario(os.path.join(SEED, "ch2_bump_4cm_flafc_ideal.toml"),
                       ["duration=0.8", f"sim.timestep={0.001 / n_sub}", "sim.control_timestep=0.001",
                        f"daq.latency={latency}", "controllers=[{kind = \"pid_afc\"}]", "output.record=false"])
    run = simulate_run(sc, 0)
    f_cmd, t = run.timeseries["f_cmd"], run.timeseries["t"]
    when = {round(ti, 9): v for ti, v in applied}
    n_check = 0
    for k in range(len(t) - 1):
        due = round(t[k] + latency, 9)
        if due < t[-1] - 1e-9:
            assert when[due] == f_cmd[k]
            n_check += 1
    assert n_check > 700
    assert any(v != 0.0 for v in f_cmd)


def test_same_seed_same_numbers_with_the_lab_chain():
    sets = ["duration=3", "sensors.profile=lab", "daq.latency=0.0025", "daq.anti_alias=30.0"]
    path = os.path.join(SEED, "ch7_experiment_sine_1p5hz_3p5cm.toml")
    a = simulate_run(load_scenario(path, sets), 1).timeseries
    b = simulate_run(load_scenario(path, sets), 1).timeseries
    for key in a:
        assert np.array_equal(a[key], b[key], equal_nan=True), key


def test_flow_feedforward_uses_the_nominal_strut_not_the_plant_override():
    from afc_mujoco.build import run_parts
    path = os.path.join(SEED, "headline_hydraulic_bump_4cm.toml")
    sets = ["actuator.params={ gamma = 1.2e9, supply_pressure = 9.0e6 }"]
    sc = load_scenario(path, sets)
    _, adapter, _, loop = run_parts(sc, sc.controllers[2])
    assert adapter.model.params.gamma == 1.2e9                 # the plant deviates
    assert loop._flow_ff.__self__.params.gamma == 1.545e9      # the loop knows the data sheet
    assert loop.f_ref == pytest.approx(3.35e-4 * 10342500.0)
    sc = load_scenario(path, sets + ["force_loop.feedforward=plant"])
    _, _, _, loop = run_parts(sc, sc.controllers[2])
    assert loop._flow_ff.__self__.params.gamma == 1.2e9
