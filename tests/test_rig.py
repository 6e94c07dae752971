"""The MuJoCo rig against an independent solution of the seed's eq. (1)."""


import mujoco
import numpy as np
import pytest

from afc_mujoco import assets, rig
from afc_mujoco.scenario import make_scenario_road
from afc_mujoco.simulation import simulate_run

from reference import quarter_car_reference

PARAM_SETS = ["alleyne_hedrick", "utm_rig"]
ROADS = {
    "step_6cm": {"kind": "step", "height": 0.06, "start": 0.5, "rise_time": 0.05},
    "sine_1.5Hz_3.5cm": {"kind": "sine", "amplitude": 0.035, "frequency": 1.5, "ramp_time": 1.0},
}


#: The published values of each set (an independent copy for the reference
#: solutions): Alleyne & Hedrick (1995) and the seed's chapter 7, Table 1.
PUBLISHED = {
    "alleyne_hedrick": {"sprung_mass": 290.0, "unsprung_mass": 59.0, "k_s": 16812.0, "b_s": 1000.0,
                        "k_t": 190000.0},
    "utm_rig": {"sprung_mass": 170.0, "unsprung_mass": 25.0, "k_s": 10520.0, "b_s": 1130.0, "k_t": 86240.0},
}


def _param_file(name):
    return PUBLISHED[name]


@pytest.mark.slow
@pytest.mark.parametrize("param_set", PARAM_SETS)
@pytest.mark.parametrize("road", list(ROADS))
def test_passive_rig_matches_independent_solution(make_scenario, param_set, road):
    """Default settings (RK4, 1 ms): max |z_s error| <= 1e-5 m and max body
    acceleration error <= 1e-2 m/s^2 against DOP853 at rtol 1e-11."""
    sc = make_scenario(road=ROADS[road], duration=4.0, rig={"params": param_set})
    run = simulate_run(sc)
    ts = run.timeseries
    ref = quarter_car_reference(_param_file(param_set), make_scenario_road(sc), ts["t"],
                                g=run.rig["gravity"])
    assert np.array_equal(ref["t"], ts["t"])
    err_z = np.max(np.abs(ts["z_s"] - ref["z_s"]))
    err_a = np.max(np.abs(ts["body_acc"] - ref["body_acc"]))
    assert np.max(np.abs(ref["z_s"])) > 0.01  # the test exercises real motion
    assert err_z <= 1e-5, err_z
    assert err_a <= 1e-2, err_a
    # The road piston follows the prescribed profile (not a lagging servo).
    z_r = make_scenario_road(sc)(ts["t"])[0]
    assert np.max(np.abs(ts["z_r"] - z_r)) <= 1e-9


def test_tyre_force_law_and_lift_off(make_scenario):
    """MuJoCo's tyre force (read from the tendon's force on the road piston) is
    k_t x compression within 1e-3 relative in contact, exactly zero off the
    ground; the lift-off time on the 6 cm step (50 ms rise) matches the
    reference solution within 2 ms."""
    p = _param_file("alleyne_hedrick")
    sc = make_scenario(road=ROADS["step_6cm"], duration=2.0)
    from afc_mujoco.actuation import NoStrut
    from afc_mujoco.rig import RigPhysics, compile_rig
    from afc_mujoco.task import RigTask
    from dm_control.rl import control

    model = compile_rig(spec_hook=NoStrut().spec_hook)
    physics = RigPhysics.from_mj_model(model)
    n = sc.n_control_steps
    road = make_scenario_road(sc)
    task = RigTask(road, n, 1e-3, 1, NoStrut())
    env = control.Environment(physics, task, time_limit=float("inf"))
    dof = model.jnt_dofadr[model.joint("road_z").id]
    W = (p["sprung_mass"] + p["unsprung_mass"]) * 9.81
    L0 = W / p["k_t"]
    mj_force, compression = [], []
    with task.callbacks(physics):
        env.reset()
        for _ in range(n):
            env.step(0.0)
            z_s, z_u, z_r = physics.z()
            mj_force.append(-physics.data.qfrc_passive[dof])  # the tyre pushes the piston down
            compression.append(L0 - (z_u - z_r))
    mj_force, compression = np.array(mj_force), np.array(compression)
    contact = compression > 0
    assert (~contact).sum() > 5, "the wheel must lift off on this road"
    expected = p["k_t"] * compression[contact]
    assert np.max(np.abs(mj_force[contact] - expected) / W) <= 1e-3
    assert np.all(mj_force[~contact] == 0.0)

    run = simulate_run(sc)
    ts = run.timeseries
    ref = quarter_car_reference(p, road, ts["t"], g=run.rig["gravity"])
    lift_mj = np.sum(ts["tyre_force"] == 0.0) * 1e-3
    lift_ref = np.sum(ref["tyre_force"] == 0.0) * 1e-3
    assert lift_ref > 0.005
    assert abs(lift_mj - lift_ref) <= 2e-3, (lift_mj, lift_ref)
    assert run.metrics["lift_off_time"] == pytest.approx(lift_mj, abs=1.5e-3)


@pytest.mark.parametrize("param_set", PARAM_SETS)
def test_qpos_zero_is_the_loaded_static_equilibrium(param_set):
    """With gravity on and no road input, qpos = 0 stays put (|qacc| ~ 0)."""
    model = rig.compile_rig(param_set=param_set)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("equilibrium").id)
    mujoco.mj_forward(model, data)
    body, wheel = model.joint("body_z").id, model.joint("wheel_z").id
    assert abs(data.qacc[body]) < 1e-9 and abs(data.qacc[wheel]) < 1e-9
    p = rig.RigParams.from_model(model)
    ref = _param_file(param_set)
    for k in ("sprung_mass", "unsprung_mass", "k_s", "b_s", "k_t"):
        assert getattr(p, k) == ref[k]


def test_alleyne_hedrick_set_is_read_from_the_mjcf(tmp_path):
    """The `alleyne_hedrick` values live in mjcf/ only: the set reads them from
    the shipped scene, equal to the values Alleyne & Hedrick (1995) print."""
    assert rig.load_param_set("alleyne_hedrick") == {
        "sprung_mass": 290.0, "unsprung_mass": 59.0, "k_s": 16812.0, "b_s": 1000.0, "k_t": 190000.0}
    # ... and applies them to another scene: a copy of the rig with other masses.
    mjcf = assets.mjcf_dir()
    for name in ("rig.xml", "quarter_car.xml"):
        text = (mjcf / name).read_text()
        if name == "quarter_car.xml":
            text = text.replace('mass="290"', 'mass="111"')
        (tmp_path / name).write_text(text)
    own = rig.RigParams.from_model(rig.compile_rig(tmp_path / "rig.xml", param_set=None))
    ah = rig.RigParams.from_model(rig.compile_rig(tmp_path / "rig.xml", param_set="alleyne_hedrick"))
    assert own.sprung_mass == 111.0 and ah.sprung_mass == 290.0


def test_travel_limit_is_a_bump_stop(make_scenario):
    """With travel_limit = 2 cm the suspension deflection stays near +/-2 cm on
    a road that deflects it by more without the stops."""
    road = {"kind": "step", "height": 0.06, "start": 0.2}
    free = simulate_run(make_scenario(road=road, duration=1.5))
    stopped = simulate_run(make_scenario(road=road, duration=1.5, rig={"travel_limit": 0.02}))
    assert free.metrics["susp_defl_peak"] > 0.03
    assert stopped.metrics["susp_defl_peak"] < 0.024


def test_bad_rig_parameters_are_refused():
    with pytest.raises(rig.RigError, match="sprung_mass"):
        rig.build_spec(params={"sprung_mass": -1.0})
    with pytest.raises(rig.RigError, match="unknown rig parameter"):
        rig.build_spec(params={"mass": 1.0})
    with pytest.raises(rig.RigError, match="not found"):
        rig.build_spec("/nonexistent/rig.xml")
    with pytest.raises(rig.RigError, match="unknown parameter set"):
        rig.load_param_set("nope")
