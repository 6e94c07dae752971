"""Property-based: every malformed scenario or override gets a clear message
and exit code 2 -- never a traceback (hypothesis, derandomised for CI)."""

import string
import textwrap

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
