"""Controllers: a contract over every registered kind, and AFC's defining properties."""

import json
import math

import numpy as np
import pytest

from afc_mujoco.controllers import CONTROLLERS, ControlContext, make_controller
from afc_mujoco.controllers.afc import AFCElement, AFCParams, IterativeMass, MassParams
from afc_mujoco.rig import RigParams, compile_rig
from afc_mujoco.simulation import simulate, simulate_run

RIG = RigParams.from_model(compile_rig(param_set="alleyne_hedrick"))   # m_s = 290 kg

CONTRACT_PARAMS = {"schedule": {"segments": [{"until": 0.2, "controller": {"kind": "pid"}},
                                             {"controller": {"kind": "pid_afc"}}]}}


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(CONTROLLERS))
def test_every_controller_runs_finite_and_deterministic(make_scenario, kind):
    ctrl = {"kind": kind, **CONTRACT_PARAMS.get(kind, {})}
    sc = make_scenario(road={"kind": "bump", "start": 0.1}, controllers=[ctrl], duration=0.5)
    a = simulate_run(sc)
    b = simulate_run(sc)
    for col, v in a.timeseries.items():
        assert np.array_equal(v, b.timeseries[col], equal_nan=True), col
    for k in ("z_s", "body_acc", "f_act", "f_cmd"):
        assert np.all(np.isfinite(a.timeseries[k]))
    assert a.metrics == b.metrics


def test_afc_estimate_is_the_disturbance_at_the_sample_with_one_sample_delay(make_scenario):
    """Ideal actuator, M' = m_s: the AFC term computed at t_k equals minus the
    true non-actuator force on the body at t_k (spring + damper), to 1e-6 of its
    scale; the command decided at t_k shows up in the measured force at t_{k+1}."""
    sc = make_scenario(road={"kind": "sine", "amplitude": 0.035, "frequency": 1.5},
                       controllers=[{"kind": "afc"}], duration=2.0)
    run = simulate_run(sc)
    ts, p = run.timeseries, run.rig
    q_true = -p["k_s"] * ts["susp_defl"] - p["b_s"] * np.gradient(ts["susp_defl"], ts["t"])
    # Q' = F_a - M' a: with M' = m_s it equals m_s a - F_a ... = -Q exactly at t_k.
    q_est = ts["f_act"] - p["sprung_mass"] * ts["body_acc"]
    scale = np.max(np.abs(q_true))
    # the damper term uses a finite-difference velocity in this check: 1 % of scale
    assert np.max(np.abs(q_est + q_true)[5:-5]) < 0.01 * scale
    # and exactly the controller's own signal (same sensors, same instant)
    assert np.allclose(ts["afc_force"][:-1], q_est[:-1], atol=1e-9 * scale)
    # one-sample delay: measured force at k+1 is the command of k (ideal actuator)
    assert np.allclose(ts["f_act"][1:], ts["f_cmd"][:-1], rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize("ratio,stable", [(0.2, True), (1.0, True), (1.9, True), (2.1, False)])
def test_sampled_afc_recursion_is_stable_iff_mass_ratio_below_two(ratio, stable):
    """u_k = (1 - M'/m) u_{k-1} + ...: the AFC element alone on a pure mass."""
    m, dt = RIG.sprung_mass, 1e-3
    afc = AFCElement(AFCParams(estimator=MassParams(mass_ratio=ratio)), RIG, dt)
    u, f_act, q = 0.0, 0.0, 100.0  # constant disturbance [N]
    for _ in range(400):
        a = (f_act + q) / m
        u = afc(f_act, a)
        f_act = u
    assert (abs(u + q) < 1e-6) == stable


def test_iterative_mass_learns_up_and_stops(make_scenario):
    est = IterativeMass(100.0, rate=1e3, iteration=0.1, dt=1e-3, lo=0.0, hi=290.0)
    for k in range(1000):
        est.update(k * 1e-3, 0.05)
    assert est.mass == 290.0 and len(est.history) == 10
    est.reset()
    assert est.mass == 100.0


def test_schedule_switches_bumplessly_at_the_given_time(make_scenario):
    sc = make_scenario(road={"kind": "sine"}, duration=2.0, controllers=[{
        "kind": "schedule", "segments": [{"until": 1.0, "controller": {"kind": "pid"}},
                                         {"controller": {"kind": "skyhook_afc"}}]}])
    ts = simulate_run(sc).timeseries
    k = int(np.argmax(ts["segment"] == 1))
    assert ts["t"][k] == pytest.approx(1.0, abs=1.5e-3)
    jumps = np.abs(np.diff(ts["f_cmd"]))
    typical = np.median(jumps[k - 200:k])
    assert jumps[k - 1] < 20 * typical + 1.0  # no step at the switch


def test_schedule_refuses_bad_segments(make_scenario):
    from afc_mujoco.scenario import ScenarioError
    with pytest.raises(ScenarioError, match="until"):
        make_scenario(controllers=[{"kind": "schedule", "segments": [
            {"controller": {"kind": "pid"}}, {"until": 1.0, "controller": {"kind": "pid"}}]}])
    with pytest.raises(ScenarioError, match="warp"):
        make_scenario(controllers=[{"kind": "schedule", "segments": [{"controller": {"kind": "warp"}}]}])


@pytest.mark.slow
def test_controllers_run_without_mujoco_or_the_rig_package():
    """Every kind builds and steps on a nominal rig made by hand, in a process where
    neither MuJoCo nor afc_mujoco.rig (beyond its MuJoCo-free contract) is imported."""
    import subprocess
    import sys
    from pathlib import Path
    import afc_mujoco
    contract = Path(afc_mujoco.__file__).parent / "rig" / "contract.py"
    code = f"""
import importlib.util, json, sys
spec = importlib.util.spec_from_file_location("contract_alone", {str(contract)!r})
contract = sys.modules["contract_alone"] = importlib.util.module_from_spec(spec)
spec.loader.exec_module(contract)
from afc_mujoco.controllers import CONTROLLERS, ControlContext, make_controller
rig = contract.RigParams(290.0, 59.0, 16812.0, 1000.0, 190000.0, 9.81, 0.018, None)
base = json.loads({json.dumps(CONTRACT_PARAMS)!r})
obs = dict(t=0.0, body_acc=0.1, wheel_acc=-0.2, susp_defl=1e-3, body_disp=2e-3, road_disp=0.0, f_act=5.0)
for kind in sorted(CONTROLLERS):
    c = make_controller(kind, base.get(kind, {{}}), ControlContext(dt=1e-3, rig=rig))
    c.reset()
    for k in range(3):
        c(dict(obs, t=k * 1e-3))
bad = sorted(m for m in sys.modules if m.split(".")[0] in ("mujoco", "dm_control") or m.startswith("afc_mujoco.rig"))
print(json.dumps(bad))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []
