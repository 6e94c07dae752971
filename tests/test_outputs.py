"""`afc-mujoco run`: the files it writes, determinism, and the recording."""

import csv
import json
import os
import shutil
import subprocess

import numpy as np
import pytest

from afc_mujoco.cli import main

SCENARIO = """
name = "two_runs"
description = "two passive runs of different damping"
duration = 1.5
seed = 3
[road]
kind = "bump"
height = 0.04
start = 0.2
[[controllers]]
kind = "passive"
[[controllers]]
kind = "passive"
name = "pid"
"""


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    sc = d / "sc.toml"
    sc.write_text(SCENARIO)
    assert main(["run", str(sc), "--out", str(d / "out")]) == 0
    return d


def test_run_writes_every_output(run_dir):
    out = run_dir / "out"
    names = {p.name for p in out.iterdir()}
    assert names == {"metrics.json", "timeseries.csv", "recording.rrd", "manifest.json", "comparison.md",
                     "comparison.csv", "responses.png"}
    assert not any(n.endswith(".tmp") for n in names)
    doc = json.loads((out / "metrics.json").read_text())
    assert set(doc["runs"]) == {"passive", "pid"}
    assert doc["runs"]["passive"]["metrics"]["body_acc_rms"] > 0
    assert "vs_passive" in doc["changes"] and "reductions" not in doc
    man = json.loads((out / "manifest.json").read_text())
    assert man["versions"]["mujoco"] == "4.0.1" and man["versions"]["dm-control"] == "1.0.52"
    assert man["versions"]["rerun-sdk"] == "0.41.0"
    assert man["seed"] == 3 and len(man["scenario_sha256"]) == 64
    # Every metric has its unit; the scenario as written is kept beside the validated one.
    assert set(doc["units"]) == set(doc["runs"]["passive"]["metrics"])
    assert doc["units"]["body_acc_rms"] == "m/s^2" and doc["units"]["body_acc_wk_rms"] == "m/s^2"
    assert man["scenario_as_set"]["seed"] == 3 and "sim" not in man["scenario_as_set"]
    with open(out / "timeseries.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["run", "t", "z_r", "z_s", "z_u", "body_acc", "susp_defl", "tyre_defl", "tyre_force",
                       "f_act", "f_cmd"]
    assert len(rows) == 1 + 2 * 1501
    assert (out / "responses.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_same_scenario_and_seed_give_bit_identical_results(run_dir, tmp_path):
    assert main(["run", str(run_dir / "sc.toml"), "--out", str(tmp_path / "again"), "--no-record"]) == 0
    a = (run_dir / "out" / "metrics.json").read_bytes()
    b = (tmp_path / "again" / "metrics.json").read_bytes()
    assert a == b
    assert (run_dir / "out" / "timeseries.csv").read_bytes() == (tmp_path / "again" / "timeseries.csv").read_bytes()


def test_python_api_matches_the_cli(run_dir):
    from afc_mujoco import load_scenario, simulate
    res = simulate(load_scenario(run_dir / "sc.toml"))
    doc = json.loads((run_dir / "out" / "metrics.json").read_text())
    for name, run in res.runs.items():
        assert run.metrics == doc["runs"][name]["metrics"]
        assert isinstance(run.timeseries["z_s"], np.ndarray)


def _rerun(*args, env):
    import sys
    from pathlib import Path
    local = Path(sys.executable).parent / "rerun"
    exe = str(local) if local.is_file() else shutil.which("rerun")
    if exe is None:
        pytest.skip("rerun CLI not on PATH")
    return subprocess.run([exe, *args], capture_output=True, text=True, env=env)


def test_recording_loads_back_with_its_blueprint(run_dir, tmp_path):
    env = dict(os.environ, XDG_CONFIG_HOME=str(tmp_path), HOME=str(tmp_path))
    _rerun("analytics", "disable", env=env)  # no network: never phone home
    rrd = run_dir / "out" / "recording.rrd"
    r = _rerun("rrd", "verify", str(rrd), env=env)
    assert r.returncode == 0, r.stderr
    r = _rerun("rrd", "print", "-v", str(rrd), env=env)
    assert r.returncode == 0, r.stderr
    text = r.stdout + r.stderr
    assert "Blueprint" in text
    for entity in ("/plots/body_acc/passive", "/plots/body_acc/pid", "/rig/passive/sprung_mass",
                   "/rig/pid/wheel"):
        assert entity in text, entity


def test_no_record_and_interrupted_runs_leave_no_half_files(tmp_path, monkeypatch):
    sc = tmp_path / "sc.toml"
    sc.write_text(SCENARIO)
    import afc_mujoco.simulation as sim

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(sim, "simulate_run", boom)
    assert main(["run", str(sc), "--out", str(tmp_path / "out")]) == 130
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_sigterm_during_a_run_exits_non_zero_and_leaves_no_half_file(tmp_path):
    """A real kill: the CLI in a subprocess gets SIGTERM mid-run."""
    import signal
    import sys
    import time
    sc = tmp_path / "sc.toml"
    sc.write_text(SCENARIO.replace("duration = 1.5", "duration = 120.0"))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "afc_mujoco.cli", "run", str(sc), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode != 0
    assert "interrupted" in err
    assert not out.exists() or not any(out.iterdir())


def test_no_learning_figure_for_a_fixed_mass_estimate():
    from types import SimpleNamespace

    from afc_mujoco.report_intelligent import signal_groups, signals_figure

    t = np.arange(50) * 0.01
    fixed = SimpleNamespace(timeseries={"t": t, "mass_estimate": np.full(50, 290.0), "afc_gain": np.ones(50)},
                            controller="pid_afc")
    assert signal_groups(fixed) == []
    assert signals_figure(SimpleNamespace(runs={"pid_afc": fixed}, scenario=None)) is None
    learning = SimpleNamespace(timeseries={"t": t, "mass_estimate": 290.0 + t}, controller="fnafc")
    assert [g[0] for g in signal_groups(learning)] == ["Estimated mass M' [kg]"]
