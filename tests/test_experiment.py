"""The seed's chapter 7 experiment on the lab measurement chain, and the saturating
hydraulic strut on the 4 cm bump.

Chapter 7 (``ch7_experiment_*_lab``: 100 Hz, 12-bit card, the ``lab`` profile):
SANAFC in its 12-20 s window beats PID in its 2-10 s window and passive (same
window) on RMS body acceleration and displacement, at both sines -- the seed's
qualitative result (against the seed's printed PID gains; against a PID tuned on the
lab chain: tests/test_ch7_tuned_pid.py).  Bump: with the slow position loop (``afc.position_gain``)
no AFC scheme is worse than passive on body acceleration or displacement.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from afc_mujoco.scenario import load_scenario
from afc_mujoco.simulation import simulate

SEED = os.path.join(os.path.dirname(__file__), "..", "scenarios", "seed")


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def _window(ts, lo, hi, key):
    t = ts["t"]
    return _rms(ts[key][(t >= lo) & (t < hi)])


def _experiment(name, run="pid_then_sanafc"):
    """Reductions (1 - RMS / passive RMS over the same window) of ``run``: its PID in 2-10 s,
    its SANAFC in 12-20 s."""
    r = simulate(load_scenario(os.path.join(SEED, name), ["output.record=false"]))
    passive, active = r.runs["passive"].timeseries, r.runs[run].timeseries
    out = {}
    for label, (lo, hi) in (("pid", (2.0, 10.0)), ("sanafc", (12.0, 20.0))):
        for key in ("body_acc", "z_s"):
            out[label, key] = 1.0 - _window(active, lo, hi, key) / _window(passive, lo, hi, key)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ch7_experiment_sine_1p5hz_3p5cm_lab.toml",
                                  "ch7_experiment_sine_0p8hz_1p25cm_lab.toml"])
def test_chapter7_ordering_on_the_lab_rig(name):
    red = _experiment(name)
    for key in ("body_acc", "z_s"):
        assert red["sanafc", key] > 0.0, (key, red)                   # beats passive
        assert red["sanafc", key] > red["pid", key] + 0.2, (key, red)  # beats PID by 20 points
    # measured: 1.5 Hz 79 / 77 % (PID 29 / 29 %), 0.8 Hz 81 / 64 % (PID 27 / 28 %)
    assert red["sanafc", "body_acc"] > 0.7


@pytest.mark.slow
def test_saturating_strut_on_the_bump_not_worse_than_passive():
    """The hydraulic strut saturates on the 50 ms edges (1.5 m/s against 1.0 m/s of
    valve flow); AFC cancels the spring, so without an outer position loop the
    body floats off after the edge (pid_afc: body displacement -112 %)."""
    _assert_afc_on_the_bump_not_worse_than_passive("afc={position_gain=3000.0}", [])


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "out of reach on the lab measurement chain: with the position loop (10 kN/m) and the bias estimate "
    "the AFC schemes keep the body's position on the bump (displacement +52 / +75 % vs passive) but the "
    "saturated valve transmits the edge whatever the command: body acceleration pid_afc -10.7 %, "
    "skyhook_afc -2.8 % vs passive (a zero-force demand alone is 16 % worse than passive)"))
def test_saturating_strut_on_the_bump_not_worse_than_passive_on_the_lab_chain():
    _assert_afc_on_the_bump_not_worse_than_passive("afc={position_gain=10000.0, bias_tau=1.0}",
                                                    ["sensors.profile=lab"])


def _assert_afc_on_the_bump_not_worse_than_passive(afc_table: str, sets: list[str]):
    """pid_afc and skyhook_afc with ``afc_table`` on the shipped 4 cm bump: RMS body
    acceleration and displacement below passive's."""
    runs = f'controllers=[{{kind="passive"}}, {{kind="pid_afc", {afc_table}}}, {{kind="skyhook_afc", {afc_table}}}]'
    r = simulate(load_scenario(os.path.join(SEED, "headline_hydraulic_bump_4cm.toml"),
                               ["output.record=false", *sets, runs]))
    p = r.runs["passive"].timeseries
    for name in ("pid_afc", "skyhook_afc"):
        ts = r.runs[name].timeseries
        for key in ("body_acc", "z_s"):
            assert _rms(ts[key]) < _rms(p[key]), (name, key)
