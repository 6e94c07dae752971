"""Scenario validation: bad input is refused before simulating, naming file and key."""

import json
import subprocess
import sys
import textwrap

import pytest

from afc_mujoco.cli import main
from afc_mujoco.scenario import ScenarioError, load_scenario, scenario_schema

GOOD = """
name = "good"
duration = 0.5
[road]
kind = "step"
height = 0.06
[[controllers]]
kind = "passive"
"""


def _write(tmp_path, text, name="sc.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


BAD = [
    # (description, scenario text or edit, override list, expected words in the message)
    ("unknown top-level key", GOOD + "\nspeed = 3\n", [], ["speed", "unknown key"]),
    ("unknown road key", GOOD.replace("height = 0.06", "hieght = 0.06"), [], ["road.hieght", "unknown key"]),
    ("negative mass", GOOD + "\n[rig]\nsprung_mass = -290\n", [], ["rig.sprung_mass", "greater than 0"]),
    ("missing MJCF", GOOD + '\n[rig]\nmjcf = "no_such_rig.xml"\n', [], ["rig.mjcf", "not found"]),
    ("timestep not dividing control timestep", GOOD + "\n[sim]\ntimestep = 0.0007\ncontrol_timestep = 0.001\n", [],
     ["sim", "whole multiple"]),
    ("unknown road kind", GOOD.replace('kind = "step"', 'kind = "cobbles"'), [], ["road", "cobbles"]),
    ("unknown controller kind", GOOD.replace('kind = "passive"', 'kind = "magic"'), [], ["controllers.0", "magic"]),
    ("unknown parameter set", GOOD + '\n[rig]\nparam_set = "my_car"\n', [], ["rig.param_set", "my_car"]),
    ("bad override key", GOOD, ["rig.mass=3"], ["rig.mass", "unknown key"]),
    ("bad override value", GOOD, ["duration=-1"], ["duration", "greater than 0"]),
    ("override without =", GOOD, ["duration"], ["duration", "key=value"]),
    ("override of a missing controller", GOOD, ["controllers.pid.kp=1"], ["controllers.pid", "no entry"]),
    ("not TOML", "name = \n", [], ["not valid TOML"]),
    ("missing duration", GOOD.replace("duration = 0.5", ""), [], ["duration", "required"]),
]


@pytest.mark.parametrize("desc,text,overrides,words", BAD, ids=[b[0] for b in BAD])
def test_bad_scenarios_are_refused_with_file_and_key(tmp_path, desc, text, overrides, words):
    p = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p, overrides)
    msg = str(exc.value)
    assert str(p) in msg
    for w in words:
        assert w in msg, (w, msg)


def test_csv_road_with_non_monotonic_time_is_refused(tmp_path):
    (tmp_path / "road.csv").write_text("t,z_r\n0,0\n0.2,0.01\n0.1,0.0\n")
    p = _write(tmp_path, GOOD.replace('kind = "step"\nheight = 0.06', 'kind = "csv"\npath = "road.csv"'))
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p)
    assert "road" in str(exc.value) and "road.csv" in str(exc.value)


@pytest.mark.parametrize("desc,text,overrides,words", BAD[:6], ids=[b[0] for b in BAD[:6]])
def test_cli_refuses_bad_input_with_exit_2_and_writes_nothing(tmp_path, capsys, desc, text, overrides, words):
    p = _write(tmp_path, text)
    out = tmp_path / "out"
    sets = sum((["--set", o] for o in overrides), [])
    assert main(["run", str(p), "--out", str(out), *sets]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and str(p) in err
    assert "Traceback" not in err
    assert not out.exists()
    assert main(["validate", str(p), *sets]) == 2


def test_overrides_reach_every_level(tmp_path):
    p = _write(tmp_path, GOOD)
    sc = load_scenario(p, ["rig.sprung_mass=320", "road.height=0.03", "sim.timestep=0.0005",
                           "controllers.passive.name=baseline", "description=hello world"])
    assert sc.rig.sprung_mass == 320.0
    assert sc.road.height == 0.03
    assert sc.sim.timestep == 0.0005 and sc.sim.n_sub_steps == 2
    assert sc.controllers[0].name == "baseline"
    assert sc.description == "hello world"


def test_schema_lists_every_road_and_controller_kind(capsys):
    from afc_mujoco.roads import ROAD_KINDS
    from afc_mujoco.controllers import CONTROLLERS
    text = json.dumps(scenario_schema())
    for k in list(ROAD_KINDS) + list(CONTROLLERS):
        assert f'"{k}"' in text
    assert main(["schema"]) == 0
    assert json.loads(capsys.readouterr().out)["title"] == "Scenario"


@pytest.mark.slow
def test_every_shipped_scenario_validates():
    from afc_mujoco import assets
    files = assets.shipped_scenarios()
    assert len(files) >= 3
    for f in files:
        load_scenario(f)


def test_list_names_scenarios_roads_controllers_and_parameter_sets(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for word in ("passive_step.toml", "iso8608", "passive", "alleyne_hedrick", "utm_rig", "ideal"):
        assert word in out


@pytest.mark.slow
def test_console_script_reports_bad_input_without_traceback(tmp_path):
    p = _write(tmp_path, GOOD + "\nspeed = 3\n")
    r = subprocess.run([sys.executable, "-m", "afc_mujoco.cli", "validate", str(p)], capture_output=True, text=True)
    assert r.returncode == 2
    assert "speed" in r.stderr and "Traceback" not in r.stderr
