"""The run folder of a half-car scenario: every file ``afc-mujoco run`` writes, read back.

References: the column names of ``halfcar.contract.TRACE_COLUMNS``, the rig values
compiled from ``mjcf/half_car.xml`` with the scenario's override, the wheelbase
delay (a + b) / v from those values, MuJoCo's own body orientation for the pose
the recording gives the body, and the in-memory result for ``load_run``.
"""

import json
import struct
from pathlib import Path

import numpy as np
import pytest

from afc_mujoco.halfcar.contract import PARAM_NAMES, TRACE_COLUMNS, HalfCarParams
from afc_mujoco.outputs import write_outputs
from afc_mujoco.results import load_run
from afc_mujoco.scenario import parse_scenario
from afc_mujoco.simulation import simulate
from afc_mujoco.summary import summary_table

SPEED = 12.0          # [m/s]
SPRUNG_MASS = 720.0   # [kg], an override of the du_zhang set's 690 kg
RUNS = ("passive", "skyhook", "pid_afc")


def _scenario(name="hc_out", duration=1.0, controllers=RUNS, **top):
    return parse_scenario({"name": name, "duration": duration,
                           "rig": {"kind": "half_car", "speed": SPEED, "sprung_mass": SPRUNG_MASS},
                           "road": {"kind": "step", "height": 0.02, "start": 0.2},
                           "controllers": [{"kind": k} for k in controllers], **top})


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    result = simulate(_scenario())
    out = tmp_path_factory.mktemp("hc") / "run"
    write_outputs(result, out)
    return out, result


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    return struct.unpack(">II", data[16:24])


def test_timeseries_has_the_half_car_columns_then_the_corner_signals(folder):
    out, result = folder
    header = (out / "timeseries.csv").read_text().split("\n", 1)[0].split(",")
    assert header[:1 + len(TRACE_COLUMNS)] == ["run", *TRACE_COLUMNS]
    extras = header[1 + len(TRACE_COLUMNS):]
    assert extras and all(c.startswith(("front_", "rear_")) for c in extras)   # each corner's controller
    assert "z_r" not in header and "susp_defl" not in header


def test_metrics_json_names_the_rig_and_the_unit_of_every_key(folder):
    out, result = folder
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["rig_kind"] == "half_car"
    units = doc["units"]
    assert None not in units.values(), [k for k, u in units.items() if u is None]
    assert units["pitch_rms"] == "rad" and units["pitch_acc_we_rms"] == "rad/s^2"
    assert units["front_susp_defl_peak"] == "m" and units["rear_dynamic_tyre_load_ratio"] == "-"
    m = doc["runs"]["skyhook"]["metrics"]
    assert m["susp_defl_peak"] == max(m["front_susp_defl_peak"], m["rear_susp_defl_peak"])
    assert set(doc["runs"]) == set(RUNS)


def test_comparison_has_pitch_and_both_corners(folder):
    out, _ = folder
    head = (out / "comparison.csv").read_text().split("\n", 1)[0].split(",")
    for key in ("body_acc_rms", "pitch_rms", "pitch_acc_we_rms", "front_susp_defl_peak", "rear_susp_defl_peak",
                "pitch_rms_change_vs_passive_pct"):
        assert key in head, key
    md = (out / "comparison.md").read_text()
    assert "pitch_rms [rad]" in md and "heave" in md


def test_manifest_records_the_simulated_half_car_speed_and_delay(folder):
    out, _ = folder
    man = json.loads((out / "manifest.json").read_text())
    assert man["rig_kind"] == "half_car"
    assert list(man["rig"]) == [*PARAM_NAMES, "gravity"]
    assert set(man["rig_units"]) == set(man["rig"])
    from afc_mujoco.halfcar.model import compile_half_car, params_from_model
    ref = params_from_model(compile_half_car(param_set="du_zhang", overrides={"sprung_mass": SPRUNG_MASS}))
    assert man["rig"] == ref.as_dict()
    assert man["rig"]["sprung_mass"] == SPRUNG_MASS
    timing = man["road_timing"]
    assert timing["forward_speed_m_s"] == SPEED
    assert timing["wheelbase_m"] == pytest.approx(ref.a + ref.b, rel=1e-12)
    assert timing["wheelbase_delay_s"] == pytest.approx((ref.a + ref.b) / SPEED, rel=1e-12)


def test_figures_are_the_half_car_figures(folder):
    out, _ = folder
    assert _png_size(out / "responses.png") == (1210, 1210)   # 11 x 11 in at 110 dpi: road + 3 x 2 panels
    w, h = _png_size(out / "force_tracking.png")              # two active runs, a column per corner
    assert w == 12 * 110 and h == round((2.4 * 2 + 0.6) * 110)
    assert not (out / "learning.png").exists()                # a fixed M' is no learning


def test_recording_holds_the_half_car_entities(folder, rrd_text):
    out, _ = folder
    text = rrd_text(out / "recording.rrd")
    for run in RUNS:
        for part in ("body", "front_wheel", "rear_wheel", "front_road_piston", "rear_road_piston", "road", "label",
                     "front_suspension_spring", "rear_suspension_spring", "front_damper_strut", "rear_tyre_spring"):
            assert f"/rig/{run}/{part}" in text, (run, part)
        for q in ("heave", "pitch", "front_susp_defl", "rear_susp_defl", "front_tyre_force", "rear_tyre_force"):
            assert f"/plots/{q}/{run}" in text, (run, q)
        assert f"/plots/road/{run}/rear_z_r" in text
    assert "/signals/pid_afc/front_mass_estimate" in text
    assert "Transform3D:quaternion" in text                     # the body is posed, not only moved
    assert "/plots/body_disp" not in text                       # no quarter-car panel of a column it lacks


def test_body_pose_is_mujocos_orientation_of_the_pitch_hinge():
    """The quaternion the recording gives the body equals MuJoCo's body orientation at that pitch
    (the hinge's axis is 0 -1 0: nose up positive), to 1e-12."""
    import mujoco

    from afc_mujoco.halfcar.model import compile_half_car
    from afc_mujoco.recording_half_car import body_quaternions
    m = compile_half_car(param_set="du_zhang")
    d = mujoco.MjData(m)
    pitch = np.array([-0.05, 0.0, 0.012, 0.3])
    q = body_quaternions(pitch)
    for theta, (x, y, z, w) in zip(pitch, q):
        d.qpos[:] = 0.0
        d.qpos[m.jnt_qposadr[m.joint("pitch").id]] = theta
        mujoco.mj_kinematics(m, d)
        ref = d.xquat[m.body("body").id]                        # w x y z
        assert np.allclose([w, x, y, z], ref, atol=1e-12), (theta, ref)
        nose = d.xpos[m.body("body").id] + d.xmat[m.body("body").id].reshape(3, 3) @ [1.0, 0.0, 0.0]
        assert np.sign(nose[2] - d.xpos[m.body("body").id][2]) == np.sign(theta)   # nose up for theta > 0


def test_load_run_round_trips_the_folder(folder):
    out, result = folder
    back = load_run(out)
    assert list(back.runs) == list(result.runs)
    for name, run in result.runs.items():
        got = back.runs[name]
        assert got.metrics == json.loads(json.dumps(run.metrics))
        assert got.rig == run.rig
        assert set(got.timeseries) == set(run.timeseries)
        for col, v in run.timeseries.items():
            np.testing.assert_allclose(got.timeseries[col], v, rtol=1e-11, atol=1e-15, err_msg=col)
        assert got.model.nbody == run.model.nbody and got.model.nu == run.model.nu
    assert back.comparison == ((out / "comparison.md").read_text(), (out / "comparison.csv").read_text())
    assert HalfCarParams(**back.runs["passive"].rig).sprung_mass == SPRUNG_MASS


def test_summary_names_pitch_and_the_worse_corner(folder):
    _, result = folder
    text = summary_table(result, width=120)
    assert "pitch We" in text and "heave acc" in text and "worse corner" in text
    head = text.splitlines()[0]
    assert "body acc" not in head and "pitch We" in head
    assert all(len(line) <= 120 for line in text.splitlines())


def test_input_shaping_files_per_corner(tmp_path):
    """vibration.json and psd.png of a half car with an afcis run: each corner's suspension
    deflection at its quarter car's modes; 5 s so that the Welch bins resolve the body mode."""
    result = simulate(_scenario("hc_shaping", duration=5.0, controllers=("passive", "afcis")))
    write_outputs(result, tmp_path / "run", record=False)
    doc = json.loads((tmp_path / "run" / "vibration.json").read_text())
    assert doc["rig_kind"] == "half_car"
    p = HalfCarParams(**result.runs["passive"].rig)
    from afc_mujoco.linear import QuarterCar, modes
    for corner in ("front", "rear"):
        c = doc["corners"][corner]
        assert c["column"] == f"{corner}_susp_defl"
        body, _ = modes(QuarterCar.from_mapping(p.corner(corner).as_dict()))
        assert c["modes"]["body"]["frequency_hz"] == pytest.approx(body.frequency, rel=1e-12)
        assert set(c["runs"]) == {"passive", "afcis"}
        assert c["runs"]["passive"]["vib_body"] > 0
    assert _png_size(tmp_path / "run" / "psd.png") == (1100, 990)   # 10 x 9 in: a panel per corner
