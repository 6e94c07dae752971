"""``afc-mujoco optimise`` (NSGA-II over a scheme's gains): the front is non-dominated,
failures are penalised and recorded, the written scenario validates and reproduces the
chosen point, serial and parallel runs write identical files.

References independent of the code under test: a brute-force dominance check over every
successful evaluation, tomllib for the TOML writer, a fresh simulation of the written file.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from afc_mujoco.studies import optimise as opt
from afc_mujoco.scenario import ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ROOT / "scenarios" / "studies" / "moga_pid_afc_bump_utm_rig.toml"
BASE = ROOT / "scenarios" / "seed" / "appA_bump_4cm_pid_afc_utm_rig.toml"

# Pop 6, 2 generations, 0.5 s (the bump moved to 0.1 s); Kp down to -2e6 N/m so that
# some points diverge (positive position feedback: e-folding in a few ms; 2 of 18 here).
TINY = f"""
name = "tiny_moga"
scenario = "{BASE.as_posix()}"
run = "pid_afc"
duration = 0.5
overrides = ["road.start=0.1"]
seed = 3
population = 6
generations = 2
objectives = ["body_acc_rms", "susp_defl_peak", "dynamic_tyre_load_ratio"]
compare = ["passive", "pid"]
[[variables]]
key = "pid.kp"
low = -2.0e6
high = 4.0e6
[[variables]]
key = "pid.kd"
low = 0.0
high = 2000.0
[[variables]]
key = "afc.estimator.mass_ratio"
low = 0.0
high = 1.5
[choice]
rule = "min"
metric = "body_acc_rms"
limits = {{ susp_defl_peak = 0.05 }}
"""


def _write(tmp_path, text, name="study.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _parser():
    p = argparse.ArgumentParser()
    opt.add_cli(p.add_subparsers(dest="command"))
    return p


def _dominates(a, b) -> bool:
    return all(x <= y for x, y in zip(a, b)) and any(x < y for x, y in zip(a, b))


# --------------------------------------------------------------------------- pure parts

@pytest.mark.parametrize("F,mask", [
    ([[1, 2], [2, 1], [2, 2]], [True, True, False]),
    ([[1, 1], [1, 1], [2, 0]], [True, True, True]),             # equal points do not dominate each other
    ([[0, 0, 0], [0, 0, 1], [1, 0, 0]], [True, False, False]),
    ([[3.0, 1.0]], [True]),
])
def test_non_dominated_reference_cases(F, mask):
    assert opt.non_dominated(np.array(F, dtype=float)).tolist() == mask


def test_non_dominated_matches_brute_force():
    F = np.random.default_rng(0).integers(0, 6, (60, 3)).astype(float)
    brute = [not any(_dominates(F[j], F[i]) for j in range(len(F))) for i in range(len(F))]
    assert opt.non_dominated(F).tolist() == brute


def test_choice_rules():
    F = np.array([[0.2, 0.08], [0.5, 0.05], [1.0, 0.03]])
    ms = [{"body_acc_rms": a, "susp_defl_peak": b} for a, b in F]
    i, note = opt.choose(F, ms, opt.ChoiceConfig(limits={"susp_defl_peak": 0.06}), ["body_acc_rms", "susp_defl_peak"])
    assert i == 1 and note["limits_met"]
    i, note = opt.choose(F, ms, opt.ChoiceConfig(limits={"susp_defl_peak": 0.01}), [])
    assert i == 2 and not note["limits_met"]                  # least violation
    i, _ = opt.choose(F, ms, opt.ChoiceConfig(rule="closest_to_ideal"), [])
    assert i == 1


def test_toml_writer_round_trips_exactly():
    doc = {"name": "x", "duration": 0.1 + 0.2, "seed": 3, "flag": True, "tiny": 5e-324, "quote": 'a "b" \\ c',
           "sim": {"timestep": 0.001, "integrator": "RK4"},
           "rig": {"params": "utm_rig", "sub": {"deep": [1, 2.5]}},
           "controllers": [{"kind": "passive"},
                           {"kind": "pid_afc", "name": "t", "pid": {"kp": 26.119206595390565},
                            "afc": {"estimator": {"mass_ratio": 1 / 3}}},
                           {"kind": "schedule", "segments": [{"until": 1.0, "controller": {"kind": "pid"}}]}]}
    assert tomllib.loads(opt.toml_document(doc, "header line\nsecond")) == doc


# --------------------------------------------------------------------------- study files

def test_shipped_study_validates():
    st = opt.load_optimise_study(SHIPPED)
    assert st.run_name == "pid_afc" and st.run_kind == "pid_afc"
    assert st.keys == ["pid.kp", "pid.ki", "pid.kd", "afc.estimator.mass_ratio"]
    assert st.spec.population * (st.spec.generations + 1) <= 200 and st.base_raw["duration"] == 3.0
    assert [c.get("name") or c["kind"] for c in st.run_raw["controllers"]] == ["pid_afc"]


@pytest.mark.parametrize("edit,needle", [
    (lambda t: t + "\nbogus = 1\n", "bogus: unknown key"),
    (lambda t: t.replace('run = "pid_afc"', 'run = "nope"'), "run: no run 'nope'"),
    (lambda t: t.replace('key = "pid.kd"', 'key = "pid.kq"'), "variables.1"),
    (lambda t: t.replace("low = 0.0\nhigh = 1.5", "low = -1.0\nhigh = 1.5"), "mass_ratio"),
    (lambda t: t.replace("high = 2000.0", "high = -5.0"), "variables.1"),
    (lambda t: t.replace('"dynamic_tyre_load_ratio"]', '"comfort"]'), "objectives"),
    (lambda t: t.replace('compare = ["passive", "pid"]', 'compare = ["passive", "magic"]'), "compare.1"),
    (lambda t: t.replace('rule = "min"', 'rule = "closest_to_ideal"'), "choice.limits"),
    (lambda t: t.replace("appA_bump_4cm_pid_afc_utm_rig.toml", "missing.toml"), "scenario: file not found"),
])
def test_bad_study_is_refused_naming_file_and_key(tmp_path, edit, needle):
    p = _write(tmp_path, edit(TINY))
    with pytest.raises(ScenarioError) as exc:
        opt.load_optimise_study(p)
    assert needle in str(exc.value) and str(p) in str(exc.value)


def test_a_diverging_point_is_a_recorded_failure(tmp_path):
    st = opt.load_optimise_study(_write(tmp_path, TINY))
    r = opt.evaluate(st.job([-5.0e6, 360.0, 0.8]))
    assert r["status"] == "failed" and "diverged" in r["message"] and r["metrics"] is None
    r = opt.evaluate(st.job([35.0, 360.0, 0.8]))
    assert r["status"] == "ok" and all(math.isfinite(r["metrics"][m]) for m in st.spec.objectives)


# --------------------------------------------------------------------------- a tiny search end to end

@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    d = tmp_path_factory.mktemp("optimise")
    study = _write(d, TINY)
    args = _parser().parse_args(["optimise", str(study), "--out", str(d / "serial"), "--quiet"])
    assert args.func(args) == 0
    return d


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_outputs_are_written(tiny):
    out = tiny / "serial"
    for name in ("evaluations.csv", "pareto_front.csv", "pareto.png", "chosen_scenario.toml", "metrics.json",
                 "report.md", "manifest.json"):
        assert (out / name).is_file(), name
    assert not list(out.glob("*.tmp"))
    assert len(_rows(out / "evaluations.csv")) == 6 * 3


def test_pareto_set_is_non_dominated_and_failures_are_penalised(tiny):
    out = tiny / "serial"
    objs = ["body_acc_rms", "susp_defl_peak", "dynamic_tyre_load_ratio"]
    evals = _rows(out / "evaluations.csv")
    failed = [e for e in evals if e["status"] != "ok"]
    assert failed, "the tiny study is meant to contain diverging points"
    for e in failed:
        assert [float(e[f"f_{m}"]) for m in objs] == [1.0e6] * 3 and e["message"]
    ok = [[float(e[m]) for m in objs] for e in evals if e["status"] == "ok"]
    front = _rows(out / "pareto_front.csv")
    ids_failed = {e["id"] for e in failed}
    assert front and not ids_failed & {r["id"] for r in front}
    pf = [[float(r[m]) for m in objs] for r in front]
    for p in pf:
        assert not any(_dominates(q, p) for q in ok)
    for q in ok:                                   # everything else is dominated by (or equal to) the front
        assert q in pf or any(_dominates(p, q) for p in pf)
    assert sum(int(r["chosen"]) for r in front) == 1
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["failed"] == len(failed) and len(doc["failures"]) == len(failed)


def test_written_scenario_validates_and_reproduces_the_chosen_point(tiny):
    out = tiny / "serial"
    sc = load_scenario(out / "chosen_scenario.toml")
    assert sc.run_names() == ["passive", "pid", "pid_afc"] and sc.duration == 0.5
    chosen = next(r for r in _rows(out / "pareto_front.csv") if r["chosen"] == "1")
    cfg = sc.controllers[2]
    assert cfg.pid.kp == float(chosen["pid.kp"]) and cfg.pid.kd == float(chosen["pid.kd"])
    assert cfg.afc.estimator.mass_ratio == float(chosen["afc.estimator.mass_ratio"])
    from afc_mujoco.simulation import simulate_run
    m = simulate_run(sc, 2).metrics
    for k in ("body_acc_rms", "susp_defl_peak", "dynamic_tyre_load_ratio", "body_disp_rms"):
        assert m[k] == pytest.approx(float(chosen[k]), rel=1e-12, abs=0), k
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["verification"]["reproduced"] is True
    lim = doc["choice"]["limits"]["susp_defl_peak"]
    if doc["choice"]["limits_met"]:
        assert float(chosen["susp_defl_peak"]) <= lim


@pytest.mark.slow
def test_parallel_workers_write_identical_results(tiny):
    study = tiny / "study.toml"
    args = _parser().parse_args(["optimise", str(study), "--out", str(tiny / "parallel"), "--workers", "2", "--quiet"])
    assert args.func(args) == 0
    for name in ("evaluations.csv", "pareto_front.csv", "chosen_scenario.toml", "metrics.json", "report.md",
                 "pareto.png"):
        assert (tiny / "serial" / name).read_bytes() == (tiny / "parallel" / name).read_bytes(), name
    assert json.loads((tiny / "parallel" / "manifest.json").read_text())["workers"] == 2


def test_bad_workers_is_a_usage_error(tiny):
    args = _parser().parse_args(["optimise", str(tiny / "study.toml"), "--workers", "0"])
    with pytest.raises(ScenarioError, match="--workers"):
        args.func(args)
