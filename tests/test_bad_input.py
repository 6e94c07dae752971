"""Property-based: every malformed scenario or override gets a clear message
and exit code 2 -- never a traceback (hypothesis, derandomised for CI)."""

import string
import textwrap
import pytest

from hypothesis import HealthCheck, given, settings, strategies as st

from afc_mujoco.cli import main

GOOD = textwrap.dedent("""
    name = "prop"
    duration = 0.05
    [road]
    kind = "bump"
    start = 0.0
    [actuator]
    kind = "ideal"
    [[controllers]]
    kind = "passive"
    [[controllers]]
    kind = "pid_afc"
    """)

KEYS = ["name", "duration", "seed", "description", "sim.timestep", "sim.control_timestep", "sim.integrator",
        "rig.param_set", "rig.mjcf", "rig.sprung_mass", "rig.k_s", "rig.travel_limit", "road.kind", "road.height",
        "road.start", "road.rise_time", "road.path", "actuator.kind", "actuator.tau", "actuator.params",
        "controllers.0.kind", "controllers.1.kind", "controllers.pid_afc.pid.kp", "controllers.1.afc.h_gain",
        "controllers.pid_afc.afc.estimator.method", "controllers.7.kind", "force_loop.kp", "sensors.body_acc.bias",
        "daq.bits", "faults", "output.record", "output.timeseries", "bogus", "sim", "road", "controllers"]
VALUES = st.one_of(
    st.sampled_from(["0", "-1", "1e308", "-1e-300", "nan", "inf", "-inf", "true", '"x"', "[1, 2]", "{a = 1}",
                     '""', "[]", "{}", "1.5", "0.0005", '"RK4"', '"hydraulic"', '"pneumatic"', '"csv"', '"sine"',
                     '"iso8608"', '"schedule"', '"../../etc/passwd"', "3", "2.5", "[[1]]", "'unterminated"]),
    st.text(alphabet=string.printable, max_size=12),
)
SETTINGS = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


def _check(code, err):
    assert code in (0, 2), code
    if code == 2:
        assert err.startswith("error: "), err
    assert "Traceback" not in err


@SETTINGS
@given(st.lists(st.tuples(st.sampled_from(KEYS), VALUES), min_size=1, max_size=3))
def test_overrides_never_crash(tmp_path, capsys, sets):
    p = tmp_path / "sc.toml"
    p.write_text(GOOD)
    args = ["validate", str(p)]
    for k, v in sets:
        args += ["--set", f"{k}={v}"]
    code = main(args)
    _check(code, capsys.readouterr().err)


@pytest.mark.slow
@SETTINGS
@given(st.lists(st.tuples(st.sampled_from(KEYS), VALUES), min_size=1, max_size=2))
def test_runs_with_overrides_never_crash(tmp_path, capsys, sets):
    import tempfile
    from pathlib import Path
    tmp = Path(tempfile.mkdtemp(dir=tmp_path))  # one folder per example
    p = tmp / "sc.toml"
    p.write_text(GOOD)
    args = ["run", str(p), "--out", str(tmp / "out"), "--no-record"]
    for k, v in sets:
        args += ["--set", f"{k}={v}"]
    code = main(args)
    err = capsys.readouterr().err
    assert code in (0, 2, 3), code
    assert "Traceback" not in err
    if code != 0:
        assert not (tmp / "out").exists() or not any((tmp / "out").iterdir())


@SETTINGS
@given(st.text(max_size=200))
def test_garbage_files_never_crash(tmp_path, capsys, text):
    p = tmp_path / "sc.toml"
    p.write_text(text)
    code = main(["validate", str(p)])
    err = capsys.readouterr().err
    assert code == 2
    _check(code, err)


@SETTINGS
@given(st.sampled_from(GOOD.splitlines()[1:]), st.sampled_from(["", "x = 1", "kind = 3", "[extra]", "duration = -2"]))
def test_edited_files_never_crash(tmp_path, capsys, line, replacement):
    p = tmp_path / "sc.toml"
    p.write_text(GOOD.replace(line, replacement, 1))
    code = main(["validate", str(p)])
    _check(code, capsys.readouterr().err)


# ---- sizes, file kinds, nesting, strict types and names: one line, exit 2, the limit named --------

import os  # noqa: E402




def _refused(tmp_path, capsys, args, *words):
    p = tmp_path / "sc.toml"
    if not p.exists():
        p.write_text(GOOD)
    code = main(["validate", str(p), *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) >= 1, err
    assert all(w in " ".join(err) for w in words), err
    return err


@pytest.mark.parametrize("args,words", [
    (["--set", 'road.kind="iso8608"', "--set", "road.length=1e8"], ["grid points", "at most"]),
    (["--set", 'road.kind="csv"', "--set", 'road.path="/dev/zero"'], ["not a regular file"]),
    (["--set", "duration=true"], ["duration", "expected a number", "--set"]),
    (["--set", 'rig.sprung_mass="290"'], ["rig.sprung_mass", "expected a number"]),
    (["--set", "output.record=1"], ["output.record", "true or false"]),
    (["--set", 'name=".."'], ["not a safe name"]),
    (["--set", 'controllers.0.name="a,b\\nc"'], ["not a safe name"]),
    (["--set", "duration=0.001"], ["at least two control steps"]),
    (["--set", 'faults=[{kind = "payload", start = 0.01, mass = -290}]'], ["faults.0.mass", "above 0"]),
    (["--set", 'road.kind="bmp"'], ["unknown kind 'bmp'", "did you mean 'bump'"]),
    (["--set", "rig.sprng_mass=3"], ["unknown key", "did you mean 'sprung_mass'"]),
    (["--set", "a=" + "[" * 3000 + "]" * 3000], ["nested too deep"]),
    (["--set", ".".join(["a"] * 3000) + "=1"], ["nested too deep"]),
])
def test_bad_sizes_types_and_names_are_one_line_each(tmp_path, capsys, args, words):
    err = _refused(tmp_path, capsys, args, *words)
    assert len(err) == 1, err


def test_deep_files_fifos_and_big_road_fields_are_refused_without_hanging(tmp_path, capsys):
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    assert main(["validate", str(deep)]) == 2
    assert "nested too deep" in capsys.readouterr().err
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    assert main(["validate", str(fifo)]) == 2
    assert "not a regular file" in capsys.readouterr().err
    os.mkfifo(tmp_path / "road.csv")
    _refused(tmp_path, capsys, ["--set", 'road.kind="csv"', "--set", 'road.path="road.csv"'], "not a regular file")
    (tmp_path / "big.csv").write_text("t,z_r\n0,0\n1," + "1" * 200_000 + "\n")
    _refused(tmp_path, capsys, ["--set", 'road.kind="csv"', "--set", 'road.path="big.csv"'], "big.csv")


def test_an_mjcf_without_the_rig_sensors_is_refused_at_validate(tmp_path, capsys):
    import re
    from afc_mujoco import assets
    src = assets.resolve_mjcf("rig.xml", None).parent
    for name in ("rig.xml", "quarter_car.xml"):
        text = (src / name).read_text()
        (tmp_path / name).write_text(re.sub(r"<sensor>.*?</sensor>", "", text, flags=re.S))
    _refused(tmp_path, capsys, ["--set", 'rig.mjcf="rig.xml"'], "rig.mjcf", "sensor 'body_acc'")


def test_study_sizes_are_bounded_with_the_limit_named(tmp_path, capsys):
    (tmp_path / "sc.toml").write_text(GOOD)
    grid = tmp_path / "grid.toml"
    grid.write_text('name = "g"\nscenario = "sc.toml"\n[grid]\n"rig.sprung_mass" = {start = 1.0, stop = 1e9, step = 1.0}\n'
                    '"rig.k_s" = {start = 1.0, stop = 10.0, num = 3}\n')
    assert main(["sweep", str(grid), "--dry-run"]) == 2
    assert "3e+09 cases; at most" in capsys.readouterr().err
    mc = tmp_path / "mc.toml"
    mc.write_text('name = "m"\nscenario = "sc.toml"\n[monte_carlo]\nn = 1000000000000\n'
                  '"rig.k_s" = {dist = "uniform", low = 1.0, high = 2.0}\n')
    assert main(["sweep", str(mc), "--dry-run"]) == 2
    assert "monte_carlo.n" in capsys.readouterr().err
    from afc_mujoco.studies.optimise.config import MAX_EVALUATIONS, OptimiseStudy
    from pydantic import ValidationError
    with pytest.raises(ValidationError, match="evaluations; at most"):
        OptimiseStudy.model_validate({"name": "o", "scenario": "sc.toml", "run": "pid_afc", "population": 10**9,
                                      "generations": 10**8, "variables": [{"key": "pid.kp", "low": 0, "high": 1}]})
    assert MAX_EVALUATIONS >= 150
