"""The compiled rig values on record (issue 24, item 1) and the half car's inertia and pothole
(item 7).

Every manifest records the values of the rig that ran, read back from the compiled model
(``rig``, ``rig_kind``, ``rig_units``); here they are checked against the run's MjModel read
independently (the mass matrix, the bodies' inertia, the tendons' arrays), for both rig kinds.
``afc_mujoco.rig_params`` returns the same values, ``afc-mujoco list --rig NAME`` prints them.
The half car takes any positive pitch inertia: 2100 kg m^2 (a 1200 kg car's, outside the old
MJCF's 900-1700 kg m^2) is held to the independent scipy half car of tests/ at the tolerances of
tests/test_half_car.py.
"""

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

import afc_mujoco
from afc_mujoco.cli import main
from afc_mujoco.outputs import manifest, write_outputs
from afc_mujoco.scenario import ScenarioError, make_scenario_road
from afc_mujoco.simulation import simulate, simulate_run

from test_half_car import _check_against_reference, _half, _reference_of

ROOT = Path(__file__).resolve().parents[1]
STEP = {"kind": "step", "height": 0.03, "start": 0.1}


def _mass_matrix(model):
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, d, M)
    return M


def _dof(model, joint):
    return model.jnt_dofadr[model.joint(joint).id]


def _quarter_car_of(model) -> dict:
    """A quarter car's values, read from the MjModel without the package's RigParams."""
    M = _mass_matrix(model)
    s, t = model.tendon("suspension").id, model.tendon("tyre").id
    return {"sprung_mass": M[_dof(model, "body_z"), _dof(model, "body_z")],
            "unsprung_mass": M[_dof(model, "wheel_z"), _dof(model, "wheel_z")],
            "k_s": model.tendon_stiffness[s], "b_s": model.tendon_damping[s], "k_t": model.tendon_stiffness[t],
            "gravity": -model.opt.gravity[2], "tyre_rest": model.tendon_lengthspring[t, 0]}


def _half_car_of(model) -> dict:
    """A half car's values, read from the MjModel without params_from_model: masses and inertia
    from the mass matrix and the body, lever arms from where the wheels were placed."""
    M = _mass_matrix(model)
    out = {"sprung_mass": M[_dof(model, "heave"), _dof(model, "heave")],
           "pitch_inertia": model.body_inertia[model.body("body").id][1],
           "a": model.body_pos[model.body("front_wheel").id, 0], "b": -model.body_pos[model.body("rear_wheel").id, 0],
           "gravity": -model.opt.gravity[2]}
    for c in ("front", "rear"):
        s, t = model.tendon(f"{c}_suspension").id, model.tendon(f"{c}_tyre").id
        out.update({f"{c}_unsprung_mass": M[_dof(model, f"{c}_wheel_z"), _dof(model, f"{c}_wheel_z")],
                    f"{c}_k_s": model.tendon_stiffness[s], f"{c}_b_s": model.tendon_damping[s],
                    f"{c}_k_t": model.tendon_stiffness[t]})
    return out


def _assert_values(recorded: dict, expected: dict):
    for k, v in expected.items():
        assert recorded[k] == pytest.approx(float(v), rel=1e-12, abs=1e-12), k


# ---- item 1: the values on record ------------------------------------------------------------------

def test_quarter_car_run_manifest_records_the_compiled_rig(make_scenario, tmp_path):
    sc = make_scenario(road=STEP, duration=0.3, rig={"param_set": "utm_rig", "sprung_mass": 210.0, "k_t": 90000.0},
                       controllers=[{"kind": "passive"}, {"kind": "skyhook"}], output={"figures": False})
    result = simulate(sc)
    write_outputs(result, tmp_path / "out", record=False)
    man = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert man["rig_kind"] == "quarter_car"
    assert list(man["rig"]) == ["sprung_mass", "unsprung_mass", "k_s", "b_s", "k_t", "gravity", "tyre_rest",
                                "travel_limit"]
    assert man["rig_units"] == {"sprung_mass": "kg", "unsprung_mass": "kg", "k_s": "N/m", "b_s": "N s/m",
                                "k_t": "N/m", "gravity": "m/s^2", "tyre_rest": "m", "travel_limit": "m"}
    for run in result.runs.values():   # every run's own model: one rig, recorded once
        _assert_values(man["rig"], _quarter_car_of(run.model))
        assert "rig" not in man["runs"][run.name]
    assert man["rig"]["sprung_mass"] == 210.0 and man["rig"]["k_t"] == 90000.0 and man["rig"]["k_s"] == 10520.0
    assert man["rig"]["travel_limit"] is None
    assert afc_mujoco.rig_params(sc) == man["rig"]


def test_travel_limit_is_recorded(make_scenario):
    sc = make_scenario(road=STEP, duration=0.1, rig={"travel_limit": 0.08})
    run = simulate_run(sc)
    doc = manifest(simulate(sc))
    assert doc["rig"]["travel_limit"] == pytest.approx(0.08)
    assert doc["rig"]["travel_limit"] == pytest.approx(run.model.tendon_range[run.model.tendon("suspension").id, 1])


def test_half_car_run_manifest_records_the_compiled_rig(make_scenario, tmp_path):
    sc = _half(make_scenario, road=STEP, duration=0.3, rig={"sprung_mass": 1200.0, "pitch_inertia": 2100.0,
                                                           "rear_k_t": 210000.0}, output={"figures": False})
    result = simulate(sc)
    write_outputs(result, tmp_path / "out", record=False)
    man = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert man["rig_kind"] == "half_car"
    assert set(man["rig_units"]) == set(man["rig"]) and man["rig_units"]["pitch_inertia"] == "kg m^2"
    assert man["rig_units"]["front_k_s"] == "N/m"
    run = result.runs["passive"]
    _assert_values(man["rig"], _half_car_of(run.model))
    assert man["rig"]["pitch_inertia"] == 2100.0 and man["rig"]["sprung_mass"] == 1200.0
    assert man["rig"]["rear_k_t"] == 210000.0
    assert afc_mujoco.rig_params(sc) == man["rig"]


def test_rig_params_of_a_scenario_file_and_of_a_shipped_name():
    hc = afc_mujoco.rig_params(ROOT / "scenarios/half_car/bump_4cm_hydraulic.toml")
    assert hc["sprung_mass"] == 690.0 and hc["pitch_inertia"] == 1222.0 and hc["a"] == pytest.approx(1.3)
    q = afc_mujoco.rig_params("passive_step")
    assert q["sprung_mass"] == 290.0 and q["k_t"] == 190000.0
    assert q["tyre_rest"] == pytest.approx((290.0 + 59.0) * 9.81 / 190000.0, rel=1e-12)


def test_a_response_manifest_records_the_compiled_rig(tmp_path):
    from afc_mujoco.response import ResponseSettings, analytic_run, write_response
    from afc_mujoco.scenario import load_scenario
    sc = load_scenario(ROOT / "scenarios/examples/response_schemes.toml", overrides=["rig.b_s=1200"])
    a = analytic_run(sc, "passive", np.geomspace(0.5, 20.0, 6))   # the analytic lines stand in for a measurement
    write_response(sc, {"passive": {"measured": a, "analytic": None}}, ResponseSettings(n_lines=6), tmp_path, 0.0)
    man = json.loads((tmp_path / "manifest.json").read_text())
    assert man["rig_kind"] == "quarter_car" and man["rig_units"]["b_s"] == "N s/m"
    from afc_mujoco.build import plant_model, PASSIVE
    from afc_mujoco.actuation import NoStrut
    _assert_values(man["rig"], _quarter_car_of(plant_model(sc, NoStrut(), PASSIVE)))
    assert man["rig"]["b_s"] == 1200.0


def test_a_sweep_manifest_records_each_case_rig(tmp_path):
    from afc_mujoco.studies.sweep import load_sweep, run_sweep, write_sweep_outputs
    (tmp_path / "tiny.toml").write_text('name = "tiny"\nduration = 0.2\n[road]\nkind = "step"\nstart = 0.05\n'
                                        '[[controllers]]\nkind = "passive"\n')
    (tmp_path / "sw.toml").write_text('name = "sw"\nscenario = "tiny.toml"\n[grid]\n"rig.sprung_mass" = [250, 330]\n')
    sw = load_sweep(tmp_path / "sw.toml")
    write_sweep_outputs(run_sweep(sw, "serial"), tmp_path / "out")
    man = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert [c["rig"]["sprung_mass"] for c in man["cases"]] == [250.0, 330.0]
    assert all(c["rig"]["k_s"] == 16812.0 for c in man["cases"])
    assert man["rig_units"]["sprung_mass"] == "kg"


def test_a_league_records_the_nominal_and_each_plant_rig():
    # The values write_league_outputs records: each plant's scenario's [rig], compiled.
    from afc_mujoco.build import rig_params_of_raw
    from afc_mujoco.studies.league.config import load_league
    lg = load_league(ROOT / "scenarios/league/ci.toml")
    rigs = {p: rig_params_of_raw(lg.raw(lg.passive, lg.spec.train[0], p), lg.base_dir) for p in lg.plant_overrides}
    assert all(v is not None and v["sprung_mass"] > 0 for v in rigs.values())
    nominal = rigs.pop(next(iter(lg.plant_overrides)))
    assert nominal["sprung_mass"] == 290.0
    assert rigs["payload_plus_50kg"]["sprung_mass"] == 340.0   # the plant change: rig.sprung_mass=340
    assert {k: v for k, v in rigs["payload_plus_50kg"].items() if k not in ("sprung_mass", "tyre_rest")} == \
        {k: v for k, v in nominal.items() if k not in ("sprung_mass", "tyre_rest")}


def test_list_rig_prints_the_compiled_values_with_units(capsys):
    assert main(["list", "--rig", "utm_rig"]) == 0
    out = capsys.readouterr().out
    assert "utm_rig (quarter car" in out
    for line in ("  sprung_mass    170 kg", "  k_s            10520 N/m", "  b_s            1130 N s/m",
                 "  k_t            86240 N/m", "  travel_limit   none (no bump stops)"):
        assert line in out.splitlines(), line
    rest = (170.0 + 25.0) * 9.81 / 86240.0
    assert f"  tyre_rest      {rest:.12g} m" in out
    assert main(["list", "--rig", "du_zhang"]) == 0
    out = capsys.readouterr().out
    assert "du_zhang (half car" in out and "  pitch_inertia        1222 kg m^2" in out.splitlines()
    assert "  rear_k_s             22000 N/m" in out.splitlines()


def test_list_rig_unknown_name_is_one_line_exit_2(capsys):
    assert main(["list", "--rig", "no_such_set"]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("error: list --rig: unknown parameter set 'no_such_set'; known: alleyne_hedrick")
    assert "du_zhang (half car)" in lines[0]


# ---- item 7: the half car's inertia, the pothole ------------------------------------------------------

@pytest.mark.parametrize("inertia", [50.0, 2100.0, 9000.0])
def test_any_positive_pitch_inertia_compiles(inertia):
    from afc_mujoco.halfcar.model import compile_half_car, params_from_model
    m = compile_half_car(param_set="du_zhang", overrides={"pitch_inertia": inertia})
    assert params_from_model(m).pitch_inertia == pytest.approx(inertia, rel=1e-12)
    assert list(m.body_inertia[m.body("body").id]) == [inertia] * 3


def test_non_positive_pitch_inertia_is_refused_naming_it(make_scenario):
    for bad in (0.0, -5.0, 1e-20):   # 1e-20: below what MuJoCo's compiler takes (it would name the body)
        with pytest.raises(ScenarioError) as exc:
            _half(make_scenario, rig={"pitch_inertia": bad})
        assert len(exc.value.messages) == 1
        assert ": rig.pitch_inertia: " in exc.value.messages[0] and "rig.mjcf" not in exc.value.messages[0]
    from afc_mujoco.halfcar.model import compile_half_car
    from afc_mujoco.rig.model import RigParamError
    with pytest.raises(RigParamError, match=r"pitch_inertia must be > 0") as exc:
        compile_half_car(param_set="du_zhang", overrides={"pitch_inertia": -1.0})
    assert exc.value.keys == ("pitch_inertia",)


def test_half_car_with_2100_kg_m2_pitch_inertia_matches_the_scipy_reference(make_scenario):
    sc = _half(make_scenario, duration=3.0, rig={"sprung_mass": 1200.0, "pitch_inertia": 2100.0})
    run = simulate_run(sc)
    p, ref = _reference_of(run, sc, breaks=(0.3, 0.3 + 2.8 / 10.0))
    assert p.pitch_inertia == 2100.0 and p.sprung_mass == 1200.0
    _check_against_reference(run.timeseries, ref)
    assert np.max(np.abs(run.timeseries["pitch"])) > 5e-3


def test_pothole_by_length_takes_the_half_car_speed(make_scenario):
    sc = _half(make_scenario, road={"kind": "pothole", "length": 1.2, "start": 0.2}, rig={"speed": 8.0})
    road = make_scenario_road(sc)
    assert road.speed == 8.0 and road._width == pytest.approx(1.2 / 8.0)
    z = road(np.array([0.2 + 0.5 * 1.2 / 8.0]))[0]
    assert z[0] == pytest.approx(-0.03)   # at the bottom mid-hole
    # the road's own speed, with no rig speed, is the forward speed
    sc = _half(make_scenario, road={"kind": "pothole", "length": 1.2, "speed": 6.0}, rig={"speed": None})
    assert sc.rig.forward_speed(sc.road) == 6.0 and make_scenario_road(sc)._width == pytest.approx(0.2)


def test_pothole_by_length_without_a_speed_is_refused(make_scenario):
    msg = "road: road 'pothole': length 1.2 m needs a speed [m/s] (width = length / speed): give speed"
    with pytest.raises(ScenarioError) as exc:
        make_scenario(road={"kind": "pothole", "length": 1.2})
    assert len(exc.value.messages) == 1 and msg in exc.value.messages[0]
    with pytest.raises(ScenarioError) as exc:
        _half(make_scenario, road={"kind": "pothole", "length": 1.2}, rig={"speed": None})
    assert any(msg in m for m in exc.value.messages)
    assert any("rig.speed: a half car needs the forward speed" in m for m in exc.value.messages)
