"""The passive rig on an ISO 8608 random road against the closed-form PSD integral."""

import numpy as np
import pytest

from afc_mujoco import linear
from afc_mujoco.simulation import simulate_run


@pytest.mark.slow
def test_passive_rig_on_class_c_matches_the_closed_form(make_scenario):
    """alleyne_hedrick on class C at 20 m/s, 120 s: RMS body acceleration within
    10 % of the linear model's PSD integral, suspension travel and dynamic tyre
    load ratio likewise.  With a dynamic load ratio of 0.3 the tyre force is a
    ~3.4-sigma event away from zero, so the wheel lifts off only for a few tens of
    ms in 120 s and the linear (always-in-contact) model applies.  The first and last 5 s (road ramp in/out and the
    start-up transient) are left out of the RMS."""
    sc = make_scenario(road={"kind": "iso8608", "road_class": "C", "speed": 20.0}, duration=120.0,
                       seed=7, output={"record": False})
    run = simulate_run(sc)
    ts = run.timeseries
    m = (ts["t"] >= 5.0) & (ts["t"] <= 115.0)
    closed = linear.iso8608_response_rms(run.rig, 256e-6, 20.0, g=run.rig["gravity"])
    assert closed["body_acc_rms"] == pytest.approx(1.317, rel=5e-3)  # shared/data/README.md
    rms = lambda x: float(np.sqrt(np.mean(x[m] ** 2)))
    assert rms(ts["body_acc"]) == pytest.approx(closed["body_acc_rms"], rel=0.10)
    assert rms(ts["susp_defl"]) == pytest.approx(closed["susp_defl_rms"], rel=0.10)
    dyn = ts["tyre_force"] - run.rig["k_t"] * run.rig["tyre_rest"]
    ratio = rms(dyn) / (run.rig["k_t"] * run.rig["tyre_rest"])
    assert ratio == pytest.approx(closed["dynamic_tyre_load_ratio"], rel=0.10)
    assert run.metrics["lift_off_time"] < 0.002 * 120.0
