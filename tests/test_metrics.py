"""Metrics: the ISO 2631-1 Wk filter against the standard's table, run metrics, comparisons."""

from __future__ import annotations

import csv
import io
import math
import warnings

import numpy as np
import pytest
from scipy import signal

from afc_mujoco.assets import data_dir
from afc_mujoco.metrics import (
    METRIC_KEYS,
    TABLE_METRICS,
    WkBandLimitWarning,
    comparison_table,
    compute_metrics,
    changes,
    reductions,
    undefined_reason,
    wk_analog,
    wk_filter,
    wk_magnitude,
    wk_weight,
    wk_weighted_rms,
)

WK_TABLE = np.loadtxt(data_dir() / "iso2631_wk.csv", delimiter=",", comments="#", skiprows=1 + 5)
WK_ROWS = [tuple(r) for r in WK_TABLE]


def test_wk_table_is_the_shipped_one():
    assert len(WK_ROWS) == 11 and WK_ROWS[0] == (0.5, 0.418) and WK_ROWS[-1] == (63.0, 0.186)


# --------------------------------------------------------------------------- Wk


@pytest.mark.parametrize("f, wk", WK_ROWS)
def test_wk_analog_matches_iso2631_table(f, wk):
    """Analog Annex A filter vs Table 3: within 1 % (the table has 3 significant digits, ±0.27 %
    at 63 Hz; measured deviation <= 0.1 %)."""
    assert wk_magnitude(f) == pytest.approx(wk, rel=0.01)
    b, a = wk_analog()
    _, h = signal.freqs(b, a, worN=[2 * math.pi * f])
    assert abs(h[0]) == pytest.approx(wk, rel=0.01)


@pytest.mark.parametrize("f, wk", WK_ROWS)
def test_wk_digital_1khz_matches_iso2631_table(f, wk):
    """Digital filter at fs = 1000 Hz vs Table 3: within 2 % — the analog's 1 % plus the
    bilinear transform's compression between pre-warped corners (measured: −0.75 % at
    63 Hz, <= 0.3 % below)."""
    _, h = signal.sosfreqz(wk_filter(1000.0), worN=[f], fs=1000.0)
    assert abs(h[0]) == pytest.approx(wk, rel=0.02)


def test_wk_digital_stable_and_pass_dc_zero():
    for fs in (1000.0, 500.0, 250.0):
        sos = wk_filter(fs)
        assert np.all(np.abs(np.roots(sos[0, 3:])) < 1)
        for sec in sos:
            assert np.all(np.abs(np.roots(sec[3:])) < 1)
        _, h = signal.sosfreqz(sos, worN=[0.0], fs=fs)
        assert abs(h[0]) < 1e-12  # the 0.4 Hz high-pass blocks a static offset


def test_wk_100hz_drops_upper_band_limit_with_warning():
    """The seed's rig sampled at 100 Hz: the 100 Hz low-pass is above Nyquist and left out;
    below 10 Hz the weighting stays within 1 % of the table."""
    with pytest.warns(WkBandLimitWarning, match="100 Hz band limit"):
        sos = wk_filter(100.0)
    assert sos.shape == (3, 6)
    for f, wk in WK_ROWS:
        if f <= 10.0:
            _, h = signal.sosfreqz(sos, worN=[f], fs=100.0)
            assert abs(h[0]) == pytest.approx(wk, rel=0.01)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert wk_filter(250.0).shape == (4, 6)


@pytest.mark.parametrize("fs", [25.0, 10.0, float("nan"), -1.0])
def test_wk_rejects_too_low_fs(fs):
    with pytest.raises(ValueError, match="fs must be > 25 Hz"):
        wk_filter(fs)


@pytest.mark.parametrize("f", [1.0, 5.0, 16.0])
def test_wk_weighted_sine(f):
    """A steady sine of amplitude A comes out with RMS A |Wk(f)|/√2 (after 20 s of settling)."""
    fs, A = 1000.0, 2.0
    t = np.arange(0.0, 60.0, 1.0 / fs)
    aw = wk_weight(A * np.sin(2 * np.pi * f * t), fs)[t >= 20.0]
    assert np.sqrt(np.mean(aw**2)) == pytest.approx(A * wk_magnitude(f) / math.sqrt(2), rel=2e-3)
    assert wk_weighted_rms(np.zeros(100), fs) == 0.0


# --------------------------------------------------------------------------- compute_metrics


def _run(n=20001, dt=1e-3, static=3423.69):
    t = np.arange(n) * dt
    w = 2 * np.pi * 2.0
    return {
        "t": t,
        "z_r": 0.01 * np.sin(w * t),
        "z_s": 0.02 * np.sin(w * t),
        "z_u": 0.015 * np.sin(w * t),
        "body_acc": -0.02 * w * w * np.sin(w * t),
        "susp_defl": 0.005 * np.sin(w * t),
        "tyre_defl": -0.003 * np.cos(w * t),
        "tyre_force": static + 500.0 * np.sin(w * t),
        "f_act": 100.0 * np.cos(w * t),
        "f_cmd": 100.0 * np.cos(w * t),
    }, static


def test_compute_metrics_sines():
    ts, static = _run()
    m = compute_metrics(ts, static_tyre_load=static, dt=1e-3)
    assert tuple(m) == METRIC_KEYS
    assert all(isinstance(v, float) for v in m.values())
    r2 = 1 / math.sqrt(2)
    w2 = (2 * np.pi * 2.0) ** 2
    expected = {
        "body_disp_rms": 0.02 * r2, "body_disp_peak": 0.02,
        "body_acc_rms": 0.02 * w2 * r2, "body_acc_peak": 0.02 * w2,
        "susp_defl_rms": 0.005 * r2, "susp_defl_peak": 0.005,
        "tyre_defl_rms": 0.003 * r2, "tyre_defl_peak": 0.003,
        "dynamic_tyre_load_ratio": 500.0 * r2 / static,
        "f_act_rms": 100.0 * r2, "f_act_peak": 100.0, "lift_off_time": 0.0,
    }
    for k, v in expected.items():
        assert m[k] == pytest.approx(v, rel=1e-4), k  # 10 s = 20 whole periods (+1 sample)
    assert m["body_acc_wk_rms"] == pytest.approx(wk_weighted_rms(ts["body_acc"], 1000.0))
    assert m["body_acc_wk_rms"] == pytest.approx(m["body_acc_rms"] * wk_magnitude(2.0), rel=0.05)


def test_compute_metrics_lift_off_and_t_start():
    ts, static = _run()
    force = ts["tyre_force"].copy()
    force[5000:5250] = 0.0  # 250 samples = 0.25 s airborne
    ts["tyre_force"] = force
    ts["z_s"] = np.where(ts["t"] < 5.0, 1.0, ts["z_s"])
    m = compute_metrics(ts, static_tyre_load=static, dt=1e-3)
    assert m["lift_off_time"] == pytest.approx(0.25)
    assert m["body_disp_peak"] == 1.0
    late = compute_metrics(ts, static_tyre_load=static, dt=1e-3, t_start=5.5)
    assert late["lift_off_time"] == 0.0
    assert late["body_disp_peak"] == pytest.approx(0.02, rel=1e-6)
    # RMS about zero (displacements from equilibrium), not about the mean:
    ts2, _ = _run()
    ts2["z_s"] = ts2["z_s"] + 0.01
    m2 = compute_metrics(ts2, static_tyre_load=static, dt=1e-3)
    assert m2["body_disp_rms"] == pytest.approx(math.sqrt(0.02**2 / 2 + 0.01**2), rel=1e-4)


@pytest.mark.parametrize("change, kwargs, expected", [
    (lambda ts: ts.pop("tyre_force"), {}, r"missing column\(s\) tyre_force"),
    (lambda ts: ts.update(f_act=ts["f_act"][:-1]), {}, r"column 'f_act' has shape \(20000,\), 't' has \(20001,\)"),
    (lambda ts: ts["body_acc"].__setitem__(7, np.nan), {},
     r"'body_acc' has non-finite values \(first at t = 0.007 s\)"),
    (lambda ts: ts.update(t=ts["t"] * 1.5), {}, r"not sampled uniformly at dt = 0.001"),
    (lambda ts: None, {"static_tyre_load": 0.0}, r"static_tyre_load must be > 0 \[N\]"),
    (lambda ts: None, {"dt": -1e-3}, r"dt must be > 0 \[s\]"),
    (lambda ts: None, {"t_start": 30.0}, r"no samples at t >= t_start = 30 s"),
])
def test_compute_metrics_errors(change, kwargs, expected):
    ts, static = _run()
    change(ts)
    args = {"static_tyre_load": static, "dt": 1e-3} | kwargs
    with pytest.raises(ValueError, match=expected):
        compute_metrics(ts, **args)


# --------------------------------------------------------------------------- reductions and table


RUNS = {
    "passive": {"body_acc_rms": 2.0, "body_disp_rms": 0.02, "lift_off_time": 0.0, "tyre_defl_peak": 0.004},
    "pid": {"body_acc_rms": 1.0, "body_disp_rms": 0.03, "lift_off_time": 0.1, "tyre_defl_peak": 0.004},
    "afc": {"body_acc_rms": 0.5, "body_disp_rms": 0.005, "lift_off_time": 0.0},
}


def test_changes_values_sign_and_undefined():
    red = changes(RUNS, "passive")
    assert red["passive"]["body_acc_rms"] == 0.0
    assert red["pid"]["body_acc_rms"] == pytest.approx(-50.0)   # half the baseline: -50 % (better)
    assert red["afc"]["body_acc_rms"] == pytest.approx(-75.0)
    assert red["pid"]["body_disp_rms"] == pytest.approx(50.0)   # worse than the baseline: positive
    assert reductions(RUNS, "passive")["afc"]["body_acc_rms"] == pytest.approx(75.0)   # the deprecated opposite
    assert red["pid"]["lift_off_time"] is None
    assert undefined_reason(0.1, 0.0) == "baseline is 0"
    assert red["afc"]["tyre_defl_peak"] is None
    assert undefined_reason(None, 0.004) == "missing in the run"
    assert undefined_reason(1.0, None) == "missing in the baseline"
    assert undefined_reason(float("nan"), 1.0) == "not finite"
    assert undefined_reason(1.0, 2.0) is None
    with pytest.raises(ValueError, match="baseline run 'skyhook' not among passive, pid, afc"):
        changes(RUNS, "skyhook")


def _full(scale):
    return {k: scale * (i + 1) for i, k in enumerate(METRIC_KEYS)}


def test_comparison_table_columns_and_values():
    runs = {"passive": _full(1.0), "pid": _full(0.5), "sanafc": _full(0.25)}
    md, text = comparison_table(runs)
    rows = list(csv.reader(io.StringIO(text)))
    head = rows[0]
    assert head[:1 + len(TABLE_METRICS)] == ["run", *TABLE_METRICS]
    assert "body_acc_rms_change_vs_passive_pct" in head and "body_acc_rms_change_vs_pid_pct" in head
    assert not any("reduction" in h for h in head)
    assert len(head) == 1 + 3 * len(TABLE_METRICS)
    by_run = {r[0]: dict(zip(head, r)) for r in rows[1:]}
    assert float(by_run["sanafc"]["body_acc_rms_change_vs_passive_pct"]) == pytest.approx(-75.0)
    assert float(by_run["sanafc"]["body_acc_rms_change_vs_pid_pct"]) == pytest.approx(-50.0)
    assert float(by_run["pid"]["body_acc_rms"]) == pytest.approx(0.5 * (METRIC_KEYS.index("body_acc_rms") + 1))
    lines = [line for line in md.strip().splitlines() if line.startswith("|")]
    assert len(lines) == 2 + 3
    assert lines[0].startswith("| run | body_acc_wk_rms [m/s²] | body_disp_rms [m] |") \
        and "body_acc_rms vs passive [%]" in lines[0]
    assert all(line.count("|") == lines[0].count("|") for line in lines)
    assert "| sanafc |" in md and "-75.0" in md and "negative = better" in md


def test_comparison_table_baselines_by_controller_kind_and_na():
    runs = {"open_loop": _full(1.0), "tuned": _full(0.5), "afc": _full(0.25)}
    runs["open_loop"]["dynamic_tyre_load_ratio"] = 0.0
    md, text = comparison_table(runs, controllers={"open_loop": "passive", "tuned": "pid", "afc": "afc"})
    assert "body_acc_rms vs open_loop [%]" in md and "body_acc_rms vs tuned [%]" in md
    rows = list(csv.reader(io.StringIO(text)))
    by_run = {r[0]: dict(zip(rows[0], r)) for r in rows[1:]}
    assert by_run["afc"]["dynamic_tyre_load_ratio_change_vs_passive_pct"] == ""
    assert "n/a" in md
    md_none, text_none = comparison_table({"a": _full(1.0), "b": _full(2.0)})
    assert "change" not in text_none and "%" not in md_none
