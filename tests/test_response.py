"""Frequency response: measured on the rig against the linear quarter car."""

import csv

import numpy as np
import pytest

from afc_mujoco import linear
from afc_mujoco.response import QUANTITIES, ResponseSettings, analytic_run, measure_run, write_response
from afc_mujoco.scenario import load_scenario


@pytest.fixture(scope="module")
def schemes():
    return load_scenario("scenarios/examples/response_schemes.toml")


@pytest.mark.slow
def test_passive_transmissibility_matches_the_closed_form_within_2_percent(schemes):
    s = ResponseSettings(f_min=0.5, f_max=20.0, n_lines=30)
    m = measure_run(schemes, "passive", s)
    rig = m["env"].physics.rig
    q = linear.QuarterCar(rig.sprung_mass, rig.unsprung_mass, rig.k_s, rig.b_s, rig.k_t)
    f = m["frequency_hz"]
    assert f[0] == 0.5 and f[-1] == 20.0
    ref = linear.frequency_response(q, f)
    expected = {"body_acc": ref["body_acc"], "susp_defl": ref["susp_defl"],
                "dynamic_tyre_load": -q.k_t * ref["tyre_defl"]}
    for name, h in expected.items():
        np.testing.assert_allclose(np.abs(m[name]), np.abs(h), rtol=0.02, err_msg=name)
        np.testing.assert_allclose(np.angle(m[name] / h), 0.0, atol=0.02, err_msg=name)
        assert np.min(m[f"coherence_{name}"]) > 0.999
    a = analytic_run(schemes, "passive", f)
    for name in QUANTITIES:
        np.testing.assert_allclose(a[name], expected[name], rtol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("run", ["skyhook", "lqr"])
def test_controlled_transmissibility_matches_the_sampled_linear_loop(schemes, run):
    s = ResponseSettings(n_lines=20)
    m = measure_run(schemes, run, s)
    a = analytic_run(schemes, run, m["frequency_hz"], controller=m["env"].controller)
    assert a is not None
    for name in QUANTITIES:
        np.testing.assert_allclose(m[name], a[name], rtol=1e-3, err_msg=name)


@pytest.mark.slow
def test_response_files(schemes, tmp_path):
    s = ResponseSettings(n_lines=8, period=4.0, settle=4.0, n_periods=2, n_analytic=20)
    m = measure_run(schemes, "passive", s)
    m.pop("env")
    responses = {"passive": {"measured": m, "analytic": analytic_run(schemes, "passive", np.geomspace(0.5, 20, 20))},
                 "skyhook_afc": {"measured": m, "analytic": None}}
    write_response(schemes, responses, s, tmp_path, 0.0)
    with open(tmp_path / "response.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0])[:6] == ["run", "quantity", "source", "frequency_hz", "magnitude", "phase_deg"]
    assert {(r["run"], r["source"]) for r in rows} == {("passive", "measured"), ("passive", "analytic"),
                                                      ("skyhook_afc", "measured")}
    assert (tmp_path / "response.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "manifest.json").is_file()


def test_linear_rig_as_statespace():
    pytest.importorskip("control")
    q = linear.QuarterCar(290.0, 59.0, 16812.0, 1000.0, 190000.0)
    ss = linear.road_statespace(q)
    assert ss.input_labels == ["z_r", "f_act"] and "body_acc" in ss.output_labels
    h = ss(2j * np.pi * 3.0)[1, 0]
    assert h == pytest.approx(linear.frequency_response(q, [3.0])["body_acc"][0], rel=1e-12)
