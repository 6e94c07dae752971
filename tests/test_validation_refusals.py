"""Options that cannot act are refused at validation, and errors blame the right key (issue 28).

Each refusal is one line naming the key (the one ``--set`` gave, or ``sensors.profile`` when the
value is the profile's), exit 2 before anything runs; the accepted neighbour of each refused value
is checked too, so a refusal cannot grow over valid inputs.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "disable")

from afc_mujoco import actuation  # noqa: E402
from afc_mujoco.assets import file_problem  # noqa: E402
from afc_mujoco.cli import main  # noqa: E402
from afc_mujoco.roads import RoadError, make_road  # noqa: E402
from afc_mujoco.scenario import ScenarioError, load_scenario  # noqa: E402
from afc_mujoco.sensors import DAQConfig, SensorModel, SensorsConfig  # noqa: E402

IDEAL = "seed/ch7_fig11_sine_1p5hz_3p5cm_alleyne_hedrick"   # ideal strut, 1 kHz physics and control
HALF_CAR = "half_car/iso8608_class_c"                          # rig.speed = 20 m/s, iso8608 road


def _validate(capsys, scenario, *sets):
    args = ["validate", scenario]
    for s in sets:
        args += ["--set", s]
    code = main(args)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


def _refused(capsys, scenario, *sets) -> str:
    code, err = _validate(capsys, scenario, *sets)
    assert code == 2, err
    assert err.startswith("error: "), err
    return err


def _accepted(capsys, scenario, *sets):
    code, err = _validate(capsys, scenario, *sets)
    assert code == 0, err


# ---- 1. a D/A converter on the ideal strut -------------------------------------------------------

def test_dac_bits_on_the_ideal_strut_needs_a_full_scale(capsys):
    err = _refused(capsys, IDEAL, "duration=0.5", "daq.bits=12")
    assert "--set daq.bits=12" in err
    assert "daq.bits: 12 bits put a D/A converter on the strut command" in err
    assert "give daq.dac_range [N]" in err


def test_lab_profile_on_the_ideal_strut_blames_the_profile(capsys):
    err = _refused(capsys, IDEAL, "duration=0.5", "sensors.profile=lab")
    lines = err.strip().splitlines()
    assert len(lines) == 2, err
    assert all("--set sensors.profile=lab" in line for line in lines)
    assert 'sensors.profile: "lab" sets daq.bits = 12' in lines[0] and "daq.dac_range" in lines[0]
    assert 'sets sensors.f_act.source = "pressure"' in lines[1] and "ideal actuator has none" in lines[1]


def test_dac_with_a_stated_full_scale_acts_on_the_ideal_strut(capsys):
    _accepted(capsys, IDEAL, "duration=0.5", "daq.bits=12", "daq.dac_range=2000")
    from afc_mujoco.simulation import simulate_run
    sc = load_scenario(IDEAL, ["duration=0.5", "daq.bits=12", "daq.dac_range=2000", "output.record=false"])
    f = simulate_run(sc, sc.run_names().index("pid")).timeseries["f_act"]
    assert np.max(np.abs(f)) > 10.0                      # not clamped to 0
    step = 2 * 2000.0 / 2 ** 12                          # every force a step of the 12-bit D/A
    assert np.allclose(np.round(f / step) * step, f, rtol=0, atol=1e-6)


def test_a_converter_without_full_scale_never_clamps_to_zero():
    model = SensorModel(SensorsConfig(), DAQConfig(bits=12), dt=1e-3, seed=0)
    assert actuation.IdealForce().command_range is None
    with pytest.raises(ValueError, match="give daq.dac_range"):
        model.dac(100.0, actuation.IdealForce().command_range)
    with pytest.raises(ValueError, match="give daq.dac_range"):
        model.dac(100.0, 0.0)
    assert model.dac(100.0, actuation.NoStrut.command_range) == 100.0   # no strut: nothing to convert
    ranged = SensorModel(SensorsConfig(), DAQConfig(bits=12, dac_range=1000.0), dt=1e-3, seed=0)
    assert ranged.dac(100.0, None) == pytest.approx(100.0, abs=2000.0 / 4096)
    assert ranged.dac(5000.0, None) == 1000.0


def test_passive_only_scenario_keeps_its_a_d_bits(capsys):
    # no run drives the strut: the converter's bits act on the A/D alone, nothing to refuse
    _accepted(capsys, "passive_step", "daq.bits=12", "sensors.body_acc.adc_range=50")


# ---- 2. a latency the run never reaches ----------------------------------------------------------

def test_latency_longer_than_the_run_is_refused(capsys):
    err = _refused(capsys, IDEAL, "duration=1", "daq.latency=5.0")
    assert "--set daq.latency=5.0" in err
    assert "daq.latency: a latency of 5 s is not shorter than the run (duration = 1 s)" in err


def test_latency_of_the_whole_run_is_refused_and_one_step_less_accepted(capsys):
    assert "not shorter than the run" in _refused(capsys, IDEAL, "duration=1", "daq.latency=1.0")
    _accepted(capsys, IDEAL, "duration=1", "daq.latency=0.999")


def test_latency_below_half_a_physics_step_is_refused(capsys):
    err = _refused(capsys, IDEAL, "duration=0.5", "daq.latency=0.0002")
    assert "daq.latency: a latency of 0.0002 s rounds to no delay" in err
    assert "sim.timestep = 0.001 s" in err


# ---- 3. an anti-alias corner beyond the physics grid; pressures that do not exist -----------------

@pytest.mark.parametrize("corner", ["500", "600", "1e6"])
def test_anti_alias_at_or_above_the_physics_nyquist_is_refused(capsys, corner):
    err = _refused(capsys, IDEAL, "duration=0.5", f"daq.anti_alias={corner}")
    assert f"--set daq.anti_alias={corner}" in err
    assert "daq.anti_alias: a corner of" in err and "(1 / (2 sim.timestep) = 500 Hz)" in err


def test_anti_alias_below_the_physics_nyquist_is_accepted(capsys):
    _accepted(capsys, IDEAL, "duration=0.5", "daq.anti_alias=499")


def test_pressure_sourced_force_on_the_ideal_strut_is_refused(capsys):
    err = _refused(capsys, IDEAL, "duration=0.5", "sensors.f_act.source=pressure")
    assert 'sensors.f_act.source: "pressure" reads the strut force from chamber pressures' in err
    assert "the ideal actuator has none" in err and "hydraulic" in err


def test_pressure_sourced_force_on_a_passive_only_scenario_is_refused(capsys):
    err = _refused(capsys, "passive_step", "sensors.f_act.source=pressure")
    assert "sensors.f_act.source" in err and "ideal actuator has none" in err


def test_pressure_sourced_force_on_a_hydraulic_strut_is_accepted(capsys):
    _accepted(capsys, "seed/ch2_bump_4cm_flafc_hydraulic", "duration=0.5", "sensors.f_act.source=pressure")


# ---- 4. CSV roads ---------------------------------------------------------------------------------

def _csv(tmp_path, text: str, name="road.csv", bom=False) -> Path:
    p = tmp_path / name
    p.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode())
    return p


ROWS = "t,z_r\n0.0,0.0\n0.5,0.0\n0.6,0.02\n1.0,0.02\n"


def test_csv_extra_field_is_refused_with_file_and_line(tmp_path):
    p = _csv(tmp_path, "t,z_r\n0.0,0.0\n0.5,0.0,7\n0.6,0.02\n")
    with pytest.raises(RoadError) as exc:
        make_road("csv", {"path": str(p)})
    msg = str(exc.value)
    assert str(p) in msg and "line 3: 3 field(s), the header has 2 (t, z_r): an extra field" in msg


def test_csv_with_a_byte_order_mark_is_read(tmp_path):
    plain = make_road("csv", {"path": str(_csv(tmp_path, ROWS))})
    bom = make_road("csv", {"path": str(_csv(tmp_path, ROWS, "bom.csv", bom=True))})
    t = np.linspace(0.0, 1.5, 301)
    for a, b in zip(plain(t), bom(t)):
        assert np.array_equal(a, b)


def test_csv_rows_too_close_in_time_name_file_and_line(tmp_path, capsys):
    p = _csv(tmp_path, "t,z_r\n0.0,0.0\n1e-300,0.0\n0.6,0.02\n")
    with pytest.raises(RoadError) as exc:
        make_road("csv", {"path": str(p)})
    msg = str(exc.value)
    assert str(p) in msg and "line 3: t = 1e-300 s is only 1e-300 s after the previous row (line 2" in msg
    assert "infs or NaNs" not in msg
    sc = tmp_path / "sc.toml"
    sc.write_text('name = "csv"\nduration = 0.5\n[road]\nkind = "csv"\npath = "road.csv"\n'
                  '[[controllers]]\nkind = "passive"\n')
    err = _refused(capsys, str(sc))
    assert "road: road 'csv':" in err and "line 3" in err


# ---- 5. the half car's two speeds -----------------------------------------------------------------

def test_near_equal_speeds_agree(capsys):
    _accepted(capsys, HALF_CAR, "duration=0.2", "road.speed=20.0000000001")


def test_different_speeds_disagree(capsys):
    err = _refused(capsys, HALF_CAR, "duration=0.2", "road.speed=20.1")
    assert "--set road.speed=20.1" in err and "road.speed: 20.1 m/s and rig.speed 20 m/s must agree" in err


def test_negative_road_speed_is_refused_by_its_sign(capsys):
    err = _refused(capsys, HALF_CAR, "duration=0.2", "road.speed=-5")
    assert "road.speed: must be a finite speed > 0 [m/s], got -5" in err
    assert "must agree" not in err


# ---- 6. an MJCF that is not a regular file -------------------------------------------------------

def test_mjcf_link_loop_is_named(tmp_path, capsys):
    a, b = tmp_path / "a.xml", tmp_path / "b.xml"
    a.symlink_to(b)
    b.symlink_to(a)
    err = _refused(capsys, "passive_step", f"rig.mjcf={a}")
    assert f"rig.mjcf: the MJCF is a link loop (too many levels of symbolic links): {a}" in err
    assert "not found" not in err


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero")
def test_mjcf_device_is_not_a_regular_file(capsys):
    err = _refused(capsys, "passive_step", "rig.mjcf=/dev/zero")
    assert "rig.mjcf: the MJCF is not a regular file (a character device): /dev/zero" in err


def test_file_problem_says_what_the_path_is(tmp_path):
    (tmp_path / "f").write_text("x")
    (tmp_path / "dangling").symlink_to(tmp_path / "nothing")
    assert file_problem(tmp_path / "f") is None
    assert file_problem(tmp_path) == f"not a regular file (a directory): {tmp_path}"
    assert file_problem(tmp_path / "nothing") == f"file not found: {tmp_path / 'nothing'}"
    assert file_problem(tmp_path / "dangling").startswith("a dangling link (to ")


def test_missing_mjcf_is_still_not_found(capsys):
    err = _refused(capsys, "passive_step", "rig.mjcf=/nonexistent/rig.xml")
    assert "rig.mjcf: MJCF file not found: /nonexistent/rig.xml" in err


# ---- 7. absurd rig parameters name the parameter -------------------------------------------------

def test_huge_sprung_mass_names_the_mass_not_the_mjcf(capsys):
    err = _refused(capsys, "passive_step", "rig.sprung_mass=1e30")
    assert "--set rig.sprung_mass=1e30" in err
    assert "rig.sprung_mass: the suspension's static deflection m_s g / k_s = 5.84e+26 m" in err
    assert "at most 10 m" in err and "springlength" not in err and "rig.mjcf" not in err


def test_soft_tyre_names_the_tyre_stiffness(capsys):
    err = _refused(capsys, "passive_step", "rig.sprung_mass=300", "rig.k_t=1e-9")
    line, = err.strip().splitlines()
    assert "--set rig.k_t=1e-9" in line and "rig.k_t: the tyre's static deflection (m_s + m_u) g / k_t" in line


def test_half_car_huge_mass_is_refused_by_name(capsys):
    # the half car edits its rest lengths after compiling: this was accepted before
    err = _refused(capsys, HALF_CAR, "duration=0.2", "rig.sprung_mass=1e30")
    assert "rig.sprung_mass: the front suspension's static deflection" in err and "at most 10 m" in err
    err = _refused(capsys, HALF_CAR, "duration=0.2", "rig.rear_k_t=1e-6")
    assert "rig.rear_k_t: the rear tyre's static deflection" in err


def test_static_deflection_bound_keeps_real_rigs(capsys):
    # the shipped payload sweep's heaviest body, and a soft 2 m sag, still compile
    _accepted(capsys, "passive_step", "rig.sprung_mass=406")
    _accepted(capsys, "passive_step", "rig.k_s=1500")


def test_load_scenario_raises_scenario_error_naming_the_key():
    with pytest.raises(ScenarioError) as exc:
        load_scenario(IDEAL, ["duration=0.5", "daq.latency=3"])
    assert any("daq.latency: a latency of 3 s is not shorter than the run" in m for m in exc.value.messages)
