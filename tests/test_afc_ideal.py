"""AFC with an ideal actuator at 1 kHz: the properties that make it worth having."""

import pytest

from afc_mujoco.rig import RigParams, compile_rig
from afc_mujoco.simulation import simulate

SINES = {"1.5Hz_3.5cm": {"kind": "sine", "amplitude": 0.035, "frequency": 1.5},
         "0.8Hz_1.25cm": {"kind": "sine", "amplitude": 0.0125, "frequency": 0.8}}
RUNS = [{"kind": "passive"}, {"kind": "pid"}, {"kind": "pid_afc"}]


def _acc(make_scenario, road, rig):
    res = simulate(make_scenario(road=road, rig=rig, controllers=RUNS, duration=10.0))
    return {k: r.metrics["body_acc_rms"] for k, r in res.runs.items()}


@pytest.mark.slow
@pytest.mark.parametrize("param_set", ["alleyne_hedrick", "utm_rig"])
@pytest.mark.parametrize("road", list(SINES))
def test_pid_afc_cancels_the_road_and_is_robust_to_the_plant(make_scenario, param_set, road):
    """Body RMS acceleration under pid_afc <= 5 % of passive; a +30 % k_s,
    -30 % b_s plant change moves it by < 1 % of the passive RMS."""
    base = RigParams.from_model(compile_rig(param_set=param_set))
    nominal = _acc(make_scenario, SINES[road], {"param_set": param_set})
    changed = _acc(make_scenario, SINES[road], {"param_set": param_set, "k_s": 1.3 * base.k_s,
                                                "b_s": 0.7 * base.b_s})
    assert nominal["pid_afc"] <= 0.05 * nominal["passive"]
    assert abs(changed["pid_afc"] - nominal["pid_afc"]) < 0.01 * nominal["passive"]
    # the plant change is real: PID moves by more than AFC does
    assert abs(changed["pid"] - nominal["pid"]) > abs(changed["pid_afc"] - nominal["pid_afc"])


def test_sharp_edge_leaks_through_for_one_sample_and_falls_with_the_control_rate(make_scenario):
    """On the 4 cm bump (50 ms quintic edges) the sampled loop lets each edge
    through for one control period: pid_afc's RMS body acceleration, in % of
    passive, is 71.7 / 29.4 / 11.2 / 6.1 % at 250 Hz / 500 Hz / 1 kHz / 2 kHz
    (measured; 3.4 % at 4 kHz); it must fall at least 1.8x per doubling."""
    road = {"kind": "bump", "height": 0.04, "start": 0.5, "plateau": 1.0}
    figures = []
    for dt in (0.004, 0.002, 0.001, 0.0005):
        sc = make_scenario(road=road, duration=4.0, sim={"timestep": min(dt, 0.001), "control_timestep": dt},
                           controllers=[{"kind": "passive"}, {"kind": "pid_afc"}])
        r = simulate(sc)
        figures.append(r.runs["pid_afc"].metrics["body_acc_rms"] / r.runs["passive"].metrics["body_acc_rms"])
    assert figures[2] == pytest.approx(0.112, abs=0.01)  # 1 kHz: the reported figure
    for slow, fast in zip(figures, figures[1:]):
        assert fast < slow / 1.8
