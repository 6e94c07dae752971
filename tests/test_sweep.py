"""Sweeps: case expansion and seeds, executors giving byte-identical results,
failed cases recorded, malformed sweep files refused, shipped sweeps valid."""

import argparse
import math
import os
from pathlib import Path

import numpy as np
import pytest

from afc_mujoco.studies.executors import ExecutorError, make_executor
from afc_mujoco.scenario import ScenarioError, apply_overrides
from afc_mujoco.studies.sweep import (CaseTask, add_cli, case_seed, cli_main, load_sweep, results_table, run_case,
                                      run_sweep, shipped_sweeps, write_sweep_outputs)
from afc_mujoco.tomlio import toml_value as _toml_value

# A 0.5 s scenario with passive + PID-AFC: ~50 ms a case.
SCENARIO = """
name = "tiny"
duration = 0.5
[road]
kind = "sine"
amplitude = 0.035
frequency = 1.5
ramp_time = 0.2
[[controllers]]
kind = "passive"
[[controllers]]
kind = "pid_afc"
"""


def _write(tmp_path: Path, sweep: str, name: str = "sweep.toml") -> Path:
    (tmp_path / "tiny.toml").write_text(SCENARIO)
    p = tmp_path / name
    p.write_text(sweep)
    return p


MIXED = """
name = "mixed"
scenario = "tiny.toml"
seed = 7
[grid]
"rig.sprung_mass" = [250, 330]
"controllers.pid_afc.afc.estimator.mass_ratio" = { start = 0.0, stop = 0.3, step = 0.1 }
[monte_carlo]
n = 3
"rig.b_s" = { dist = "uniform", low = 700, high = 1300 }
"rig.k_s" = { dist = "normal", mean = 16812, std = 2000, low = 15000 }
"""


# ---- expansion and seeds ------------------------------------------------------

def test_grid_and_monte_carlo_expansion_is_deterministic_from_the_root_seed(tmp_path):
    a = load_sweep(_write(tmp_path, MIXED))
    b = load_sweep(_write(tmp_path, MIXED))
    assert len(a.cases) == 2 * 4 * 3
    assert [(c.seed, c.values) for c in a.cases] == [(c.seed, c.values) for c in b.cases]
    # grid first key slowest, each grid point crossed with the same 3 samples
    assert [c.values["rig.sprung_mass"] for c in a.cases[:13:4]] == [250, 250, 250, 330]
    ratio = "controllers.pid_afc.afc.estimator.mass_ratio"
    assert [a.cases[i].values[ratio] for i in (0, 3, 6, 9)] == [0.0, 0.1, 0.2, 0.3]   # not 0.30000000000000004
    assert [c.values["rig.b_s"] for c in a.cases[0:3]] == [c.values["rig.b_s"] for c in a.cases[3:6]]
    assert all(700 <= c.values["rig.b_s"] < 1300 and c.values["rig.k_s"] >= 15000 for c in a.cases)
    # case i's seed: the SeedSequence child i, derived independently here
    children = np.random.SeedSequence(7).spawn(2)[0].spawn(len(a.cases))
    assert [c.seed for c in a.cases] == [int(s.generate_state(1, np.uint32)[0]) for s in children]
    assert len({c.seed for c in a.cases}) == len(a.cases)
    # another root seed: other seeds and other samples
    c = load_sweep(_write(tmp_path, MIXED.replace("seed = 7", "seed = 8")))
    assert all(x.seed != y.seed for x, y in zip(a.cases, c.cases))
    assert a.cases[0].values["rig.b_s"] != c.cases[0].values["rig.b_s"]


def _monte_carlo(n: int, *dists: str) -> str:
    return 'name = "mc"\nscenario = "tiny.toml"\nseed = 7\n[monte_carlo]\n' + f"n = {n}\n" + "\n".join(dists) + "\n"


B_S = '"rig.b_s" = { dist = "uniform", low = 700, high = 1300 }'
K_T = '"rig.k_t" = { dist = "loguniform", low = 1.5e5, high = 2.5e5 }'


def test_monte_carlo_samples_extend_with_n_and_do_not_depend_on_other_keys(tmp_path):
    small = load_sweep(_write(tmp_path, _monte_carlo(2, B_S)))
    big = load_sweep(_write(tmp_path, _monte_carlo(5, K_T, B_S)))
    assert [c.values["rig.b_s"] for c in big.cases[:2]] == [c.values["rig.b_s"] for c in small.cases]
    assert [c.seed for c in big.cases[:2]] == [c.seed for c in small.cases]
    # keys drawn from one distribution are independent streams, not copies of each other
    twins = load_sweep(_write(tmp_path, _monte_carlo(4, B_S, B_S.replace("rig.b_s", "rig.k_s"))))
    assert all(c.values["rig.b_s"] != c.values["rig.k_s"] for c in twins.cases)


def test_seed_by_sample_gives_every_grid_point_the_same_seeds(tmp_path):
    sw = load_sweep(_write(tmp_path, MIXED.replace("seed = 7", "seed = 7\nseed_by = \"sample\"")))
    assert [c.seed for c in sw.cases[:3]] == [c.seed for c in sw.cases[3:6]] == [case_seed(7, s) for s in range(3)]


@pytest.mark.parametrize("value", [0.1 + 0.2, 1e-300, 12345.678901234567, -0.0, 3, "utm_rig", True, [0.02, 0.03]])
def test_case_values_reach_the_scenario_bit_for_bit(value):
    out = apply_overrides({}, [f"x={_toml_value(value)}"])["x"]
    assert type(out) is type(value) and out == value
    if isinstance(value, float):
        assert math.copysign(1.0, out) == math.copysign(1.0, value)


# ---- executors ------------------------------------------------------------------

IDENTITY = """
name = "identity"
scenario = "tiny.toml"
seed = 3
[grid]
"controllers.pid_afc.afc.estimator.mass_ratio" = [1.0, 3.0]   # 3.0 diverges
duration = [0.5, 0.25]                                           # later cases finish first
[monte_carlo]
n = 2
"rig.b_s" = { dist = "uniform", low = 700, high = 1300 }
"""


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.name != "manifest.json"}


def _has(module: str) -> bool:
    import importlib.util
    return importlib.util.find_spec(module) is not None


def _need_dask():
    if os.environ.get("CI"):
        import distributed  # noqa: F401  (CI installs it: a missing Dask must fail there, not skip)
    else:
        pytest.importorskip("distributed")


@pytest.mark.slow
def test_serial_process_pool_and_dask_give_byte_identical_results(tmp_path, capsys):
    _need_dask()
    sw = load_sweep(_write(tmp_path, IDENTITY))
    assert len(sw.cases) == 8
    out = {}
    for spec in ("serial", "process:2", "dask-local:2"):
        res = run_sweep(sw, spec)
        write_sweep_outputs(res, tmp_path / spec.replace(":", "_"))
        out[spec] = (res, _files(tmp_path / spec.replace(":", "_")))
    ref = out["serial"][1]
    assert {"results.csv", "summary.md", "body_acc_rms.png", "body_acc_rms_change_vs_passive.png"} <= set(ref)
    assert ("results.parquet" in ref) == _has("pyarrow")
    # a running scheduler by address (here a local one whose worker has 2 threads:
    # still one simulation at a time in that process)
    import distributed
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True, host="127.0.0.1",
                                  dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}) as cl:
        spec = "dask://" + cl.scheduler_address.removeprefix("tcp://")
        res = run_sweep(sw, spec)
        write_sweep_outputs(res, tmp_path / "remote")
        out[spec] = (res, _files(tmp_path / "remote"))
    assert "--nthreads 1" in capsys.readouterr().err
    for spec in [k for k in out if k != "serial"]:
        assert out[spec][1].keys() == ref.keys()
        for name in ref:
            assert out[spec][1][name] == ref[name], f"{spec}: {name} differs from serial"
    for res, _ in out.values():
        assert [c.index for c in res.cases] == list(range(8))
    assert out["process:2"][0].executor.startswith("process:2")
    assert out["dask-local:2"][0].executor.startswith("dask-local:2")
    # the runs really happened in other processes
    assert len({c.worker for c in out["process:2"][0].cases}) >= 1
    assert all(c.worker.split(":")[-1] != str(os.getpid()) for c in out["dask-local:2"][0].cases)


def test_cases_grouped_per_task_give_the_same_results(tmp_path, monkeypatch):
    from afc_mujoco.studies.sweep import run as sweep_mod
    from afc_mujoco.studies.executors import SerialExecutor

    class Dasky(SerialExecutor):   # a per-task cost worth grouping for, 2 workers
        max_chunk, workers = 8, 2

    cases = list(range(1000))
    assert {len(c) for c in sweep_mod._chunks(cases, Dasky())} == {8}
    assert {len(c) for c in sweep_mod._chunks(cases[:40], Dasky())} == {2}        # >= 8 tasks a worker
    assert {len(c) for c in sweep_mod._chunks(cases, SerialExecutor())} == {1}
    sw = load_sweep(_write(tmp_path, FAILING.replace("[290, -1]", "[290, 330, -1]")))
    one = results_table(run_sweep(sw, "serial"))
    sizes = []
    monkeypatch.setattr(sweep_mod, "_chunks", lambda cs, ex: sizes.append(3) or [cs[i:i + 3] for i in range(0, len(cs), 3)])
    assert results_table(run_sweep(sw, "serial")) == one and sizes


@pytest.mark.parametrize("spec, message", [
    ("threads:2", "unknown"), ("process:0", ">= 1"), ("dask://nohost", "unknown"), ("process:x", "unknown")])
def test_bad_executor_specs_are_refused(spec, message):
    with pytest.raises(ExecutorError, match=message):
        make_executor(spec)


# ---- failures ------------------------------------------------------------------

FAILING = """
name = "failing"
scenario = "tiny.toml"
[grid]
"rig.sprung_mass" = [290, -1]                                   # -1: an invalid scenario
"controllers.pid_afc.afc.estimator.mass_ratio" = [1.0, 3.0]    # 3.0: PID-AFC diverges
"""


def test_failed_cases_are_recorded_and_the_others_complete(tmp_path):
    sw = load_sweep(_write(tmp_path, FAILING))
    res = run_sweep(sw, "serial")
    cols, rows = results_table(res)
    ix = {c: j for j, c in enumerate(cols)}
    by = {(r[ix["case"]], r[ix["run"]]): r for r in rows}
    assert len(rows) == 4 * 2
    ok = by[(0, "pid_afc")]
    assert ok[ix["error"]] is None and ok[ix["body_acc_rms"]] > 0
    assert ok[ix["body_acc_rms_change_vs_passive_pct"]] < -50   # negative = better
    diverged = by[(1, "pid_afc")]
    assert "SimulationError" in diverged[ix["error"]] and "diverged" in diverged[ix["error"]]
    assert diverged[ix["body_acc_rms"]] is None and diverged[ix["body_acc_rms_change_vs_passive_pct"]] is None
    assert by[(1, "passive")][ix["error"]] is None and by[(1, "passive")][ix["body_acc_rms"]] > 0
    for case in (2, 3):
        for run in ("passive", "pid_afc"):
            err = by[(case, run)][ix["error"]]
            assert "rig.sprung_mass" in err and f"case {case}" in err
    # validated up front, the invalid cases are never dispatched and fail the same way
    checked = load_sweep(sw.source, check_cases=True)
    assert [c.error is not None for c in checked.cases] == [False, False, True, True]
    assert checked.cases[2].error == res.cases[2].error
    bad = run_case(CaseTask(2, 1, sw.cases[2].raw, "x case 2", str(tmp_path)))
    assert bad.error and "rig.sprung_mass" in bad.error and not bad.runs
    csv = write_sweep_outputs(res, tmp_path / "out")[0].read_text()
    assert csv.count("SimulationError") == 1
    if _has("pyarrow"):   # the Parquet file holds the same table, typed
        import pyarrow.parquet as pq
        t = pq.read_table(tmp_path / "out" / "results.parquet")
        assert t.column_names == cols and t.num_rows == len(rows)
        assert t.column("body_acc_rms").to_pylist() == [r[ix["body_acc_rms"]] for r in rows]
        assert t.column("rig.sprung_mass").to_pylist() == [290, 290, 290, 290, -1, -1, -1, -1]


# ---- malformed sweep files ------------------------------------------------------------

BASE = 'name = "bad"\nscenario = "tiny.toml"\n'
GRID = '[grid]\n"rig.sprung_mass" = [250, 330]\n'


@pytest.mark.parametrize("text, key", [
    (BASE + "colour = 1\n" + GRID, "colour: unknown key"),
    (BASE + '[grid]\n"rig.sprung_mass" = []\n', "no values"),
    (BASE, "nothing to sweep"),
    (BASE + '[monte_carlo]\nn = 2\n"rig.b_s" = { dist = "beta", low = 1, high = 2 }\n', 'monte_carlo."rig.b_s"'),
    (BASE + '[monte_carlo]\nn = 2\n"rig.b_s" = { dist = "uniform", low = 2, high = 1 }\n', 'monte_carlo."rig.b_s"'),
    (BASE + '[monte_carlo]\nn = 2\n"rig.b_s" = { dist = "uniform", low = 1, hi = 2 }\n', 'monte_carlo."rig.b_s".hi: unknown key'),
    (BASE + '[monte_carlo]\n"rig.b_s" = { dist = "uniform", low = 1, high = 2 }\n', "monte_carlo.n"),
    (BASE + '[grid]\n"rig.k_s" = { start = 0, stop = 1, step = 0.3 }\n', 'grid."rig.k_s"'),
    (BASE + '[grid]\n"rig.sprung_mas" = [1, 2]\n', 'grid."rig.sprung_mas": not a key'),
    (BASE + '[grid]\n"controllers.pidd.pid.kp" = [1, 2]\n', 'grid."controllers.pidd.pid.kp"'),
    (BASE + 'runs = ["pid"]\n' + GRID, "runs: no run 'pid'"),
    (BASE + '[grid]\n"seed" = [1, 2]\n', "`seed` cannot be swept"),
    (BASE + '[plot]\nx = "rig.k_t"\n' + GRID, "plot.x"),
    (BASE + 'set = ["duration=-1"]\n' + GRID, "duration"),
    ('name = "bad"\nscenario = "missing.toml"\n' + GRID, "scenario: file not found"),
    (BASE + "[grid\n", "not valid TOML"),
])
def test_malformed_sweep_files_are_refused_naming_file_and_key(tmp_path, text, key):
    p = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as exc:
        load_sweep(p)
    assert str(p) in str(exc.value) and key in str(exc.value), str(exc.value)
    out = tmp_path / "out"
    args = argparse.Namespace(sweep=str(p), overrides=[], dry_run=False, executor="serial", out=out, progress=False)
    with pytest.raises(ScenarioError):
        cli_main(args)
    assert not out.exists()


# ---- the command line and the shipped sweeps -------------------------------------------

def _parse(argv):
    p = argparse.ArgumentParser()
    add_cli(p.add_subparsers(dest="command"))
    return p.parse_args(argv)


def test_cli_runs_a_sweep_and_lists_cases(tmp_path, capsys):
    p = _write(tmp_path, IDENTITY)
    assert cli_main(_parse(["sweep", str(p), "--dry-run"])) == 0
    assert capsys.readouterr().out.count("case ") == 8
    out = tmp_path / "out"
    args = _parse(["sweep", str(p), "--executor", "serial", "--out", str(out), "--no-progress", "--set", "road.amplitude=0.02"])
    assert args.func is cli_main and cli_main(args) == 0
    assert (out / "manifest.json").is_file() and (out / "results.csv").read_text().count("\n") == 1 + 8 * 2
    assert "road.amplitude=0.02" in (out / "manifest.json").read_text()
    assert not list(out.glob("*.tmp"))
    with pytest.raises(ScenarioError, match="--executor"):
        cli_main(_parse(["sweep", str(p), "--executor", "gpu", "--out", str(tmp_path / "o2")]))


def test_shipped_sweeps_validate():
    files = {p.name: p for p in shipped_sweeps()}
    assert {"payload.toml", "plant_monte_carlo.toml", "afc_mass_study.toml"} <= set(files)
    counts = {}
    for name, p in files.items():
        sw = load_sweep(p, check_cases=True)
        assert not [c.error for c in sw.cases if c.error], name
        counts[name] = len(sw.cases)
    assert counts["payload.toml"] >= 5 and counts["plant_monte_carlo.toml"] == 50
    study = load_sweep(files["afc_mass_study.toml"])
    key = "controllers.pid_afc.afc.estimator.mass_ratio"
    assert [c.values[key] for c in study.cases] == [round(0.1 * i, 1) for i in range(26)]   # 0 … 2, then past 2
    assert study.plot_x == key and study.spec.plot.log_y is True
