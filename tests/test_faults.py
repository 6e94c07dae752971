"""Faults, sensors and the DAQ: the rig stays finite and AFC degrades towards passive."""

import numpy as np
import pytest

from afc_mujoco.controllers import CONTROLLERS
from afc_mujoco.simulation import SimulationError, simulate, simulate_run

FAULTS = {
    "accelerometer_stuck": {"kind": "sensor_dropout", "sensor": "body_acc", "start": 2.0, "mode": "stuck"},
    "accelerometer_zero": {"kind": "sensor_dropout", "sensor": "body_acc", "start": 2.0, "mode": "zero"},
    "load_cell_zero": {"kind": "sensor_dropout", "sensor": "f_act", "start": 2.0, "mode": "zero"},
    "accelerometer_bias": {"kind": "sensor_bias", "sensor": "body_acc", "start": 2.0, "bias": 0.5},
    "actuator_loss": {"kind": "actuator_loss", "start": 2.0},
    "payload_50kg": {"kind": "payload", "start": 2.0, "mass": 50.0},
}
AFC_SCHEMES = sorted(k for k in CONTROLLERS if "afc" in k)


@pytest.mark.slow
@pytest.mark.parametrize("fault", list(FAULTS))
@pytest.mark.parametrize("scheme", AFC_SCHEMES)
def test_afc_schemes_survive_every_fault_and_degrade_towards_passive(make_scenario, fault, scheme):
    """1.5 Hz 3.5 cm sine, fault at 2 s of 5 s, ideal actuator: the run is
    finite and after the fault the RMS body acceleration stays below 1.5 x the
    passive rig's over the same window (without the monitor an accelerometer
    fault makes the AFC loop an integrator: forces grow to >10 kN)."""
    sc = make_scenario(road={"kind": "sine", "amplitude": 0.035, "frequency": 1.5}, duration=5.0,
                       faults=[FAULTS[fault]], controllers=[{"kind": "passive"}, {"kind": scheme}])
    res = simulate(sc)
    ts_p, ts_a = res.runs["passive"].timeseries, res.runs[scheme].timeseries
    for c in ("z_s", "body_acc", "f_act"):
        assert np.all(np.isfinite(ts_a[c]))
    after = ts_a["t"] >= 2.5
    rms = lambda x: float(np.sqrt(np.mean(x[after] ** 2)))  # noqa: E731
    assert rms(ts_a["body_acc"]) < 1.5 * rms(ts_p["body_acc"]), (rms(ts_a["body_acc"]), rms(ts_p["body_acc"]))


def test_without_the_monitor_an_accelerometer_fault_runs_away(make_scenario):
    """The failure the monitor exists for (so the test above can fail)."""
    sc = make_scenario(road={"kind": "sine"}, duration=5.0, faults=[FAULTS["accelerometer_zero"]],
                       controllers=[{"kind": "pid_afc", "afc": {"monitor": False}}])
    assert simulate_run(sc).metrics["f_act_peak"] > 5000.0


@pytest.mark.parametrize("fault", ["actuator_loss", "payload_50kg"])
def test_physical_faults_act_on_the_plant(make_scenario, fault):
    sc = make_scenario(road={"kind": "sine"}, duration=4.0, faults=[FAULTS[fault]],
                       controllers=[{"kind": "pid_afc"}])
    ts = simulate_run(sc).timeseries
    after = ts["t"] > 2.01
    if fault == "actuator_loss":
        assert np.all(ts["f_act"][after] == 0.0) and np.any(ts["f_act"][~after] != 0.0)
    else:  # the heavier body sinks onto the spring: ~ -50 g / k_s without AFC; AFC holds it
        assert np.all(np.isfinite(ts["z_s"]))


def test_hydraulic_supply_pressure_drop_caps_the_force(make_scenario):
    base = dict(road={"kind": "sine", "amplitude": 0.035, "frequency": 1.5}, duration=3.0,
                sim={"timestep": 0.0005}, actuator={"kind": "hydraulic"},
                force_loop={"kp": 0.684, "ki": 84.0, "compensation": "flow"},
                controllers=[{"kind": "force_reference", "amplitude": 3000.0, "frequency": 1.5}])
    full = simulate_run(make_scenario(**base))
    low = simulate_run(make_scenario(**base, faults=[{"kind": "supply_pressure", "start": 1.0, "factor": 0.4}]))
    cap = 0.4 * 3.35e-4 * 10342500.0
    after = low.timeseries["t"] > 1.5
    assert np.max(np.abs(low.timeseries["f_act"][after])) <= 1.01 * cap
    assert np.max(np.abs(full.timeseries["f_act"][after])) > 1.5 * cap


def test_sensor_noise_bias_and_12_bit_quantisation(make_scenario):
    """The observations the controller sees: bias and noise std as configured
    (within 5 % over 5000 samples), LVDT readings on the 12-bit grid."""
    from afc_mujoco.sensors import DAQConfig, SensorModel, SensorsConfig
    cfg = SensorsConfig(body_acc={"bias": 0.2, "noise_std": 0.05},
                        susp_defl={"adc_range": 0.1})
    model = SensorModel(cfg, DAQConfig(bits=12), 1e-3, seed=4)
    acc, defl = [], []
    for k in range(5000):
        obs = {"body_acc": 0.0, "wheel_acc": 0.0, "susp_defl": 0.0123456, "body_disp": 0.0, "road_disp": 0.0,
               "f_act": 0.0}
        obs = model(obs)
        acc.append(obs["body_acc"])
        defl.append(obs["susp_defl"])
    acc = np.array(acc)
    assert abs(acc.mean() - 0.2) < 0.005 and abs(acc.std() - 0.05) < 0.0025
    step = 0.2 / 4096
    assert np.allclose(np.array(defl) / step, np.round(np.array(defl) / step))
    assert abs(defl[0] - 0.0123456) <= step / 2
    assert model.dac(1.23456, 5.0) == pytest.approx(round(1.23456 / (10 / 4096)) * 10 / 4096)


def test_noisy_runs_are_seeded_and_bit_identical(make_scenario):
    kw = dict(road={"kind": "sine"}, duration=1.0, sensors={"body_acc": {"noise_std": 0.05}},
              daq={"bits": 12, "dac_range": 5000.0}, controllers=[{"kind": "pid_afc"}])
    a = simulate_run(make_scenario(seed=1, **kw))
    b = simulate_run(make_scenario(seed=1, **kw))
    c = simulate_run(make_scenario(seed=2, **kw))
    assert np.array_equal(a.timeseries["f_cmd"], b.timeseries["f_cmd"])
    assert not np.array_equal(a.timeseries["f_cmd"], c.timeseries["f_cmd"])


def test_divergence_stops_with_scenario_time_and_state(make_scenario, tmp_path):
    from afc_mujoco.cli import main
    sc = make_scenario(road={"kind": "sine"}, duration=3.0, name="unstable",
                       controllers=[{"kind": "pid_afc", "afc": {"estimator": {"mass_ratio": 2.5}, "monitor": False}}])
    with pytest.raises(SimulationError) as exc:
        simulate_run(sc)
    msg = str(exc.value)
    assert "'unstable'" in msg and "diverged" in msg and "t = 0.1" in msg and "z_s = " in msg
    path = tmp_path / "unstable.toml"
    path.write_text('name = "unstable"\nduration = 3.0\n[road]\nkind = "sine"\n[[controllers]]\nkind = "pid_afc"\n'
                    '[controllers.afc]\nmonitor = false\n[controllers.afc.estimator]\nmass_ratio = 2.5\n')
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 3
    assert not (tmp_path / "out").exists()
