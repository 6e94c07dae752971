"""Compile once: a scenario's runs share compiled rigs without sharing state."""

import pickle
from pathlib import Path

import numpy as np
import pytest

from afc_mujoco import actuation, build, rig
from afc_mujoco.scenario import load_scenario, parse_scenario
from afc_mujoco.simulation import simulate, simulate_run

HEADLINE = Path(__file__).resolve().parents[1] / "scenarios" / "seed" / "headline_hydraulic_sine_1p5hz_3p5cm.toml"


@pytest.fixture
def count_compiles(monkeypatch):
    calls = []
    real = build.compile_rig

    def counting(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(build, "compile_rig", counting)
    return calls


def test_the_four_run_headline_compiles_three_rigs(count_compiles):
    """Validation's passive rig is reused by the passive run, the nominal rig is
    compiled once (validation designs the controllers on it), and the three
    strut runs share one model: 3 compiles."""
    sc = load_scenario(HEADLINE, overrides=["duration=0.05"])
    assert len(count_compiles) == 2  # validation: the passive rig and the nominal rig
    result = simulate(sc)
    assert len(result.runs) == len(sc.controllers)
    assert len(count_compiles) == 3
    simulate(sc)  # a second simulate of the same scenario compiles nothing
    assert len(count_compiles) == 3


def test_a_payload_fault_does_not_leak_into_the_next_run():
    """Each run has its own copy of the shared model: a run with a +80 kg payload
    fault, then the same scenario without it, equals the clean run alone."""
    raw = {"name": "payload_leak", "duration": 0.6, "road": {"kind": "bump", "height": 0.02, "start": 0.1},
           "controllers": [{"kind": "passive"}]}
    clean = simulate_run(parse_scenario(raw))
    faulty = parse_scenario({**raw, "faults": [{"kind": "payload", "start": 0.0, "mass": 80.0}]})
    hit = simulate_run(faulty)
    assert not np.array_equal(hit.timeseries["z_s"], clean.timeseries["z_s"])
    again = simulate_run(faulty)  # the same scenario object, its cached model reused
    assert np.array_equal(again.timeseries["z_s"], hit.timeseries["z_s"])
    m = build.plant_model(faulty, actuation.NoStrut(), build.PASSIVE)
    assert m.body_mass[m.body(rig.BODY).id] == 290.0  # the cache still holds the unloaded rig


def test_nominal_rig_ignores_the_overrides():
    """Controllers are designed for the named set, not the perturbed plant."""
    sc = load_scenario(HEADLINE, overrides=["rig.sprung_mass=350", "rig.k_s=20000"])
    nominal = build.nominal_rig(sc)
    assert nominal.sprung_mass == 290.0 and nominal.k_s == 16812.0 and nominal.gravity == 9.81


def test_a_pickled_scenario_leaves_its_compiled_models_behind():
    sc = load_scenario(HEADLINE, overrides=["duration=0.05"])
    assert sc._compiled
    copy = pickle.loads(pickle.dumps(sc))
    assert copy._compiled == {}
    assert copy.model_dump() == sc.model_dump() and copy._base_dir == sc._base_dir
    a, b = simulate_run(sc, 2), simulate_run(copy, 2)
    assert a.metrics == b.metrics


def test_old_rig_params_key_is_accepted_with_a_note():
    raw = {"name": "old_key", "duration": 0.1, "rig": {"params": "utm_rig"},
           "road": {"kind": "step", "height": 0.01}, "controllers": [{"kind": "passive"}]}
    sc = parse_scenario(raw, source="old.toml")
    assert sc.rig.param_set == "utm_rig"
    assert sc.notes == ["old.toml: note: rig.params is now called rig.param_set"]
    with pytest.raises(Exception, match="rig.param_set only"):
        parse_scenario({**raw, "rig": {"params": "utm_rig", "param_set": "utm_rig"}}, source="old.toml")


def test_each_controller_is_designed_once_per_scenario(monkeypatch):
    """Validation designs the controllers; the first simulate uses those (never
    stepped) instances, a second simulate designs new ones."""
    from afc_mujoco import controllers
    built = []
    real = controllers.make_controller

    def counting(kind, params, context):
        built.append(kind)
        return real(kind, params, context)

    monkeypatch.setattr(build, "make_controller", counting)
    sc = load_scenario(HEADLINE, overrides=["duration=0.05"])
    assert len(built) == len(sc.controllers)
    first = simulate(sc)
    assert len(built) == len(sc.controllers)
    second = simulate(sc)
    assert len(built) == 2 * len(sc.controllers)
    assert {k: r.metrics for k, r in first.runs.items()} == {k: r.metrics for k, r in second.runs.items()}
