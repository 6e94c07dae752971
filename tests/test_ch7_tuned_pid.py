"""Chapter 7 against a PID tuned on the lab chain.

``scenarios/league/ch7_lab_pid.toml`` tunes a PID (kp, ki, kd) on the lab chain of
``scenarios/seed/ch7_experiment_*_lab.toml`` on training roads disjoint from the chapter's
test sines; its chosen gains are recorded in the pid scheme's ``note`` and copied into the
scenarios' ``pid_tuned_then_sanafc`` schedule (tuned PID 0-10 s, then the same SANAFC
10-20 s).  Running the league takes minutes, so the cheap tests check what ties the two
files together (the same chain, disjoint roads, the same gains, the same SANAFC) and the slow
one the numbers the README's chapter 7 table states, to the +-1 point it claims.
"""

from __future__ import annotations

import math
import os
import re
import tomllib

import numpy as np
import pytest

from afc_mujoco import assets
from afc_mujoco.scenario import load_scenario
from afc_mujoco.simulation import simulate
from afc_mujoco.studies.common import read_study
from afc_mujoco.studies.league.config import LeagueSuite

SUITE = assets.scenarios_dir() / "league" / "ch7_lab_pid.toml"
SEED = assets.scenarios_dir() / "seed"
LAB = {1.5: "ch7_experiment_sine_1p5hz_3p5cm_lab.toml", 0.8: "ch7_experiment_sine_0p8hz_1p25cm_lab.toml"}
#: The scenario keys of the measurement chain the suite's base must share with the scenarios.
CHAIN = ("sim", "rig", "actuator", "force_loop", "daq", "sensors", "output")


def _toml(path):
    with open(path, "rb") as f:
        return tomllib.load(f)


def _suite() -> LeagueSuite:
    return read_study(SUITE, None, LeagueSuite)


def _scheme(name):
    return next(s for s in _suite().schemes if s.name == name)


def _segments(raw, run):
    return next(c for c in raw["controllers"] if c.get("name") == run)["segments"]


def _recorded_gains() -> dict[str, float]:
    """The gains the suite's pid scheme records in its note (``kp = ..., ki = ..., kd = ...``)."""
    found = dict(re.findall(r"\b(kp|ki|kd) = ([-+0-9.eE]+)", _scheme("pid").note))
    assert set(found) == {"kp", "ki", "kd"}, _scheme("pid").note
    return {k: float(v) for k, v in found.items()}


@pytest.mark.parametrize("freq", sorted(LAB))
def test_the_suite_runs_on_the_chain_of_the_lab_scenario(freq):
    raw, base = _toml(SEED / LAB[freq]), _suite().base
    for key in CHAIN:
        assert base.get(key) == raw.get(key), key


@pytest.mark.parametrize("freq", sorted(LAB))
def test_the_training_roads_are_disjoint_from_the_test_sine(freq):
    road = _toml(SEED / LAB[freq])["road"]
    assert road["kind"] == "sine" and road["frequency"] == freq
    suite = _suite()
    train = [r.road for r in suite.train]
    sines = [r["frequency"] for r in train if r["kind"] == "sine"]
    assert sines, "no training sine"
    for f in sines:             # neither chapter sine is trained on (nor near it: 10 % apart)
        for test_f in LAB:
            assert abs(f - test_f) > 0.1 * test_f, (f, test_f)
    # the scenario's sine is one of the suite's test roads
    assert any(t.road == road for t in suite.test), road


@pytest.mark.parametrize("freq", sorted(LAB))
def test_the_scenario_runs_the_gains_the_suite_recorded(freq):
    raw = _toml(SEED / LAB[freq])
    tuned = _segments(raw, "pid_tuned_then_sanafc")
    seed = _segments(raw, "pid_then_sanafc")
    pid = dict(tuned[0]["controller"])
    assert pid.pop("kind") == "pid" and tuned[0]["until"] == seed[0]["until"] == 10.0
    assert pid == _recorded_gains()
    # the same SANAFC after either PID, and the one the suite runs
    assert tuned[1:] == seed[1:]
    assert tuned[1]["controller"] == _scheme("sanafc").controller
    assert seed[0]["controller"] == _scheme("pid_seed_gains").controller == {"kind": "pid"}


def test_the_recorded_gains_are_inside_their_bounds_not_at_one():
    """Tuned with log bounds wide enough that no gain is within 2 % of a bound (log coordinate)."""
    gains = _recorded_gains()
    for g in _scheme("pid").tune:
        u = (math.log(gains[g.key]) - math.log(g.low)) / (math.log(g.high) - math.log(g.low))
        assert g.scale == "log" and 0.02 < u < 0.98, (g.key, gains[g.key], g.low, g.high, u)


def _rms(ts, lo, hi, key):
    t = ts["t"]
    return float(np.sqrt(np.mean(np.square(ts[key][(t >= lo) & (t < hi)]))))


#: The README's chapter 7 table (% RMS reduction vs passive over the same window, body acc,
#: body disp): PID in 2-10 s, SANAFC in 12-20 s of the same run; held to +-1 point.
README = {
    1.5: {("pid_then_sanafc", "pid"): (29, 29), ("pid_tuned_then_sanafc", "pid"): (69, 69),
          ("pid_then_sanafc", "sanafc"): (79, 77), ("pid_tuned_then_sanafc", "sanafc"): (82, 78)},
    0.8: {("pid_then_sanafc", "pid"): (27, 28), ("pid_tuned_then_sanafc", "pid"): (60, 62),
          ("pid_then_sanafc", "sanafc"): (81, 64), ("pid_tuned_then_sanafc", "sanafc"): (80, 64)},
}
#: SANAFC's margin over the PID of its own run [%], 100 (1 - r_SANAFC / r_PID), r = RMS / passive
#: RMS over each one's window: (body acc, body disp), as the README states them, +-1 point.
MARGIN = {1.5: {"pid_then_sanafc": (71, 68), "pid_tuned_then_sanafc": (43, 29)},
          0.8: {"pid_then_sanafc": (74, 50), "pid_tuned_then_sanafc": (50, 5)}}
TOLERANCE = 1.0     # [points of %] as the README claims


@pytest.mark.slow
@pytest.mark.parametrize("freq", sorted(LAB))
def test_sanafc_against_the_seed_and_the_tuned_pid_as_the_readme_states(freq):
    r = simulate(load_scenario(os.path.join(SEED, LAB[freq]), ["output.record=false"]))
    passive = r.runs["passive"].timeseries
    ratio = {}
    for run in ("pid_then_sanafc", "pid_tuned_then_sanafc"):
        ts = r.runs[run].timeseries
        for label, (lo, hi) in (("pid", (2.0, 10.0)), ("sanafc", (12.0, 20.0))):
            ratio[run, label] = [_rms(ts, lo, hi, k) / _rms(passive, lo, hi, k) for k in ("body_acc", "z_s")]
    for case, want in README[freq].items():
        got = [100 * (1 - x) for x in ratio[case]]
        assert np.allclose(got, want, atol=TOLERANCE), (case, got, want)
    for run, want in MARGIN[freq].items():
        got = [100 * (1 - s / p) for s, p in zip(ratio[run, "sanafc"], ratio[run, "pid"])]
        assert np.allclose(got, want, atol=TOLERANCE), (run, got, want)
        assert min(got) > 0.0, (run, got)          # SANAFC ahead of either PID on both quantities
    # the tuned PID is the stronger baseline on both quantities
    assert all(t < s for t, s in zip(ratio["pid_tuned_then_sanafc", "pid"], ratio["pid_then_sanafc", "pid"]))


def test_the_suite_validates():
    """Every road, scheme and bound corner builds a valid scenario; no test road drives a training one."""
    from afc_mujoco.studies.league.config import load_league
    lg = load_league(SUITE)
    assert [s.name for s in lg.spec.schemes] == ["passive", "pid_seed_gains", "pid", "sanafc"]
