"""Outputs that scale with the run: timeseries.csv by a columnar writer (every float's shortest
round-trip form, read back bit for bit) and figures drawn from per-bin minima and maxima of long
series (every extreme kept, at most LINE_POINTS points a line)."""

from __future__ import annotations

import csv
import io
import math

import numpy as np
import pytest

from afc_mujoco.fileio import LINE_POINTS, line_points
from afc_mujoco.outputs import timeseries_csv, timeseries_table
from afc_mujoco.scenario import parse_scenario
from afc_mujoco.simulation import simulate

SPECIAL = [0.0, -0.0, 1.0, 0.1, 1e-05, 2.5e-07, 123456789.12345679, 1e16, -1.5e300, 5e-324,
           0.30000000000000004, 2.0 ** -1074, float.fromhex("0x1.fffffffffffffp+1023")]


def _digits(text: str) -> int:
    """Significant digits of a decimal number's text (``-1.50e+03`` -> 2)."""
    return len(text.lower().split("e")[0].lstrip("-").replace(".", "").strip("0")) or 1


def _cells(text: str) -> list[list[str]]:
    return list(csv.reader(io.StringIO(text)))


def test_the_csv_holds_every_float_exactly_in_its_shortest_form():
    rng = np.random.default_rng(3)
    values = np.concatenate([np.array(SPECIAL), rng.standard_normal(500) * 10.0 ** rng.integers(-12, 12, 500)])
    values = np.column_stack([values, values[::-1]])
    values[5, 1] = np.nan                             # a run without the column: an empty cell
    names = ["passive"] * 300 + ["pid_afc.2"] * (len(values) - 300)
    text = timeseries_csv(["t", "z_s"], names, values).decode()
    assert text.startswith("run,t,z_s\n") and text.endswith("\n") and '"' not in text
    rows = _cells(text)
    assert rows[0] == ["run", "t", "z_s"] and len(rows) == 1 + len(values)
    for row, name, v in zip(rows[1:], names, values):
        assert row[0] == name
        for cell, x in zip(row[1:], v):
            if math.isnan(x):
                assert cell == ""
                continue
            assert float(cell) == x and math.copysign(1.0, float(cell)) == math.copysign(1.0, x), (cell, x)
            assert _digits(cell) <= _digits(repr(float(x))), (cell, repr(float(x)))   # shortest: no padding


def test_a_run_folders_csv_reads_back_as_the_simulation_bit_for_bit():
    sc = parse_scenario({"name": "csv_exact", "duration": 0.5, "road": {"kind": "bump"},
                         "controllers": [{"kind": "passive"}, {"kind": "pid_afc"}]})
    result = simulate(sc)
    cols, names, values = timeseries_table(result)
    rows = _cells(timeseries_csv(cols, names, values).decode())
    for name, run in result.runs.items():
        mine = [r for r in rows[1:] if r[0] == name]
        for j, c in enumerate(rows[0][1:], start=1):
            if c in run.timeseries:
                got = np.array([float(r[j]) for r in mine])
                np.testing.assert_array_equal(got, run.timeseries[c], err_msg=f"{name}.{c}")


# ---- figures from per-bin extremes --------------------------------------------------------

@pytest.mark.parametrize("n", [10, LINE_POINTS, LINE_POINTS + 1, 30_001, 300_001])
def test_line_points_keep_every_extreme_in_time_order(n):
    rng = np.random.default_rng(n)
    t = np.arange(n) * 1e-3
    y = np.cumsum(rng.standard_normal(n)) + 50.0 * (rng.random(n) < 1e-3)   # a walk with rare spikes
    tp, yp = line_points(t, y)
    if n <= LINE_POINTS:
        assert tp is t or np.array_equal(tp, t)
        assert np.array_equal(yp, y)
        return
    assert len(tp) <= LINE_POINTS and np.all(np.diff(tp) >= 0)
    assert yp.max() == y.max() and yp.min() == y.min()
    # Every point is a sample of the series, and every bin's extremes are kept.
    idx = np.searchsorted(t, tp)
    assert np.array_equal(t[idx], tp) and np.array_equal(y[idx], yp)
    edges = np.linspace(0, n, LINE_POINTS // 2 + 1).astype(int)
    for a, b in zip(edges[:-1:97], edges[1::97]):
        inside = (idx >= a) & (idx < b)
        assert yp[inside].max() == y[a:b].max() and yp[inside].min() == y[a:b].min()


def test_line_points_skip_nan_and_keep_a_gap():
    y = np.sin(np.arange(20_000) * 1e-3)
    y[5_000:9_000] = np.nan
    tp, yp = line_points(np.arange(y.size), y)
    assert np.nanmax(yp) == np.nanmax(y) and np.nanmin(yp) == np.nanmin(y)
    assert np.isnan(yp).any()                       # the gap is drawn as one


def test_a_long_runs_figure_plots_its_extremes_from_a_bounded_number_of_points(monkeypatch):
    import afc_mujoco.report as report
    figures = []
    real = report.png_bytes
    monkeypatch.setattr(report, "png_bytes", lambda fig, dpi=110: (figures.append(fig), real(fig, dpi))[1])
    sc = parse_scenario({"name": "long", "duration": 30.0, "road": {"kind": "sine", "amplitude": 0.035},
                         "controllers": [{"kind": "passive"}, {"kind": "skyhook"}]})
    result = simulate(sc)
    report.responses_figure(result)
    report.force_tracking_figure(result)
    lines = [line for fig in figures for ax in fig.axes for line in ax.get_lines()]
    assert lines and all(len(line.get_ydata()) <= LINE_POINTS for line in lines)
    series = [r.timeseries[c] for r in result.runs.values() for c in ("z_r", "z_s", "susp_defl", "body_acc",
                                                                      "tyre_defl", "f_cmd", "f_act")]
    for line in lines:      # each line is one series, drawn with its own extremes
        y = np.asarray(line.get_ydata())
        assert any(y.max() == s.max() and y.min() == s.min() for s in series)


# ---- [output] trace_every: a decimated timeseries file ------------------------------------

def test_trace_every_keeps_every_nth_row_in_the_file_and_every_row_elsewhere(tmp_path):
    from afc_mujoco import load_run
    from afc_mujoco.cli import main
    text = ('name = "every"\nduration = 1.0\n[road]\nkind = "bump"\n[[controllers]]\nkind = "passive"\n'
            '[[controllers]]\nkind = "skyhook"\n[output]\nrecord = false\nfigures = false\ntrace_every = {n}\n')
    for n in (1, 7):
        (tmp_path / f"s{n}.toml").write_text(text.format(n=n))
        assert main(["run", str(tmp_path / f"s{n}.toml"), "--out", str(tmp_path / f"out{n}")]) == 0
    full, every = load_run(tmp_path / "out1"), load_run(tmp_path / "out7")
    for name, run in full.runs.items():
        assert every.runs[name].metrics == run.metrics                 # metrics of every row
        for c, v in run.timeseries.items():
            np.testing.assert_array_equal(every.runs[name].timeseries[c], v[::7], err_msg=c)
        assert len(every.runs[name].timeseries["t"]) == len(range(0, 1001, 7))


@pytest.mark.parametrize("value", [0, -3, 1.5, '"2"', "true", 2_000_000])
def test_a_trace_every_that_is_no_whole_positive_number_is_refused(value):
    from afc_mujoco.scenario import ScenarioError
    import tomllib
    raw = tomllib.loads(f'name = "x"\n[road]\nkind = "bump"\n[[controllers]]\nkind = "passive"\n'
                        f'[output]\ntrace_every = {value}\n')
    with pytest.raises(ScenarioError, match="output.trace_every"):
        parse_scenario(raw)
