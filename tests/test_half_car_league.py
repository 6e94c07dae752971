"""The league on the half car: the CI suite (du_zhang, ideal struts, short roads) end to end, and the
full half-car suite's contents."""

import csv

import pytest

from afc_mujoco import assets
from afc_mujoco.scenario import load_scenario
from afc_mujoco.studies.league import load_league, run_league, write_league_outputs

CI = assets.scenarios_dir() / "league" / "half_car_ci.toml"
FULL = assets.scenarios_dir() / "league" / "half_car.toml"


@pytest.mark.slow
def test_the_half_car_ci_league_runs_and_its_tuned_files_are_half_car_scenarios(tmp_path):
    lg = load_league(CI)
    res = run_league(lg, "serial")
    write_league_outputs(res, tmp_path)
    rows = list(csv.DictReader((tmp_path / "league.csv").open()))
    assert len(rows) == len(lg.spec.schemes) * len(lg.spec.test) * (1 + len(lg.spec.plants))
    schemes = {r["scheme"] for r in rows}
    assert {"passive", "skyhook", "pid", "lqr", "pid_afc"} <= schemes
    passive = [r for r in rows if r["scheme"] == "passive" and r["plant"] == "nominal"]
    assert all(float(r["body_acc_rms"]) > 0 for r in passive)
    assert all(float(r["pitch_acc_rms"]) > 0 and float(r["pitch_acc_we_rms"]) > 0 for r in passive)
    assert "pitch_acc_rms" in (tmp_path / "report.md").read_text()
    for name in ("pid", "lqr"):
        sc = load_scenario(tmp_path / "tuned" / f"{name}.toml")
        assert sc.rig.half_car and sc.rig.speed == 15.0
    # the tuned whole-body LQR beats passive on heave acceleration on every test road (nominal plant)
    acc = {(r["scheme"], r["road"]): float(r["body_acc_rms"]) for r in rows if r["plant"] == "nominal"}
    for road in {r for _, r in acc}:
        assert acc[("lqr", road)] < acc[("passive", road)], road


def test_the_half_car_suite_validates():
    lg = load_league(FULL)
    kinds = {s.kind for s in lg.spec.schemes}
    assert {"passive", "skyhook", "pid", "lqr", "pid_afc", "skyhook_afc", "afcis"} == kinds
    assert set(lg.plant_overrides) == {"nominal", "payload_plus_100kg", "springs_minus_30pct", "supply_minus_20pct"}
    assert "rig.front_k_s=12600.0" in " ".join(lg.plant_overrides["springs_minus_30pct"])


def test_a_model_design_on_the_half_car_is_refused_naming_the_key():
    from afc_mujoco.errors import ScenarioError
    with pytest.raises(ScenarioError, match=r"schemes\.3\.model_design: the linear-model design .* quarter car"):
        load_league(CI, ["schemes.3.model_design=true"])
