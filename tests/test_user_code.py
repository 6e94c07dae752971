"""User code contained (issue 28): a user controller that raises or returns no real number ends its
run as diverged; a plugin that exits or fails on import is one line; the Gymnasium and dm_control
environments refuse a step after the episode and malformed actions; load_run names what is wrong
with a damaged or foreign folder."""

import json
import math
import shutil
import textwrap
import uuid

import numpy as np
import pytest

from afc_mujoco import load_run
from afc_mujoco.cli import main
from afc_mujoco.results import RunFolderError
from afc_mujoco.scenario import load_scenario
from afc_mujoco.simulation import ControllerError, simulate

# ---- user controllers ---------------------------------------------------------------------------

#: A controller that outputs 0 N until t = 0.1 s, then does what ``{mode}`` says.
BAD_MODULE = '''
import sys
import numpy as np
from afc_mujoco.controllers import Controller, ParamsBase, register

OUT = {{"list": [1.0], "str": "100", "complex": 1 + 2j, "shape": np.zeros(2), "bool": True, "none": None,
        "int": 100, "float32": np.float32(100.0), "array0": np.array(100.0), "float": 100.0,
        "float64": np.float64(100.0)}}


@register
class Bad(Controller):
    kind = "{kind}"
    signal_names = {signals}

    class Params(ParamsBase):
        pass

    def reset(self):
        if "{mode}" == "reset":
            raise KeyError("no state")

    def __call__(self, obs):
        if obs["t"] < 0.1 - 1e-9:
            return 0.0
        if "{mode}" == "raise":
            raise ValueError("boom\\nsecond line")
        if "{mode}" == "exit":
            sys.exit(0)
        return OUT.get("{mode}", 0.0)

    def signals(self):
        if "{mode}" == "signals":
            raise RuntimeError("no signal")
        if "{mode}" == "signals_len":
            return (1.0, 2.0)
        return (1.0,)
'''

SCENARIO = '''
name = "uc"
duration = 0.3
plugins = ["bad.py"]
[road]
kind = "step"
start = 0.05
[sim]
timestep = 0.0005
control_timestep = 0.001
[actuator]
kind = "{actuator}"
[[controllers]]
kind = "passive"
[[controllers]]
kind = "{kind}"
name = "bad"
[output]
figures = false
record = false
'''


NOT_A_FORCE = "not a real number (the desired strut force [N])"


def _plugin(tmp_path, mode, signals=("s",), actuator="ideal"):
    """A scenario (passive + the bad controller) beside its plugin; returns (path, kind)."""
    kind = f"uc_{mode}_{uuid.uuid4().hex[:8]}"
    (tmp_path / "bad.py").write_text(BAD_MODULE.format(kind=kind, mode=mode, signals=tuple(signals)))
    path = tmp_path / "uc.toml"
    path.write_text(SCENARIO.format(kind=kind, actuator=actuator))
    return path, kind


@pytest.mark.parametrize("mode, what", [
    ("raise", "raised ValueError: boom second line"),
    ("list", f"returned a list ([1.0]), {NOT_A_FORCE}"),
    ("str", f"returned a str ('100'), {NOT_A_FORCE}"),
    ("complex", f"returned a complex ((1+2j)), {NOT_A_FORCE}"),
    ("shape", f"returned an array of shape (2,) and dtype float64, {NOT_A_FORCE}"),
    ("bool", f"returned a bool (True), {NOT_A_FORCE}"),
    ("none", f"returned None, {NOT_A_FORCE}"),
    ("exit", "called sys.exit(0)"),
])
def test_a_bad_user_controller_ends_its_run_as_diverged(tmp_path, capsys, mode, what):
    path, kind = _plugin(tmp_path, mode)
    out = tmp_path / "out"
    code = main(["run", str(path), "--out", str(out), "--no-record"])
    err = capsys.readouterr().err
    assert code == 3, err
    assert "Traceback" not in err
    line = next(x for x in err.splitlines() if "run 'bad'" in x)
    assert line == (f"error: scenario 'uc', run 'bad': at t = 0.1000 s (step 100) the controller {kind!r} "
                    f"{what}; the run ends there")
    assert "error: 1 run(s) diverged; the 1 complete run(s) are in" in err
    # The complete passive run is written; the failed one recorded with its error.
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["runs"]["passive"]["metrics"]["body_acc_rms"] > 0
    assert doc["runs"]["bad"]["controller"] == kind and what in doc["runs"]["bad"]["error"]
    assert json.loads((out / "manifest.json").read_text())["failed_runs"] == ["bad"]


@pytest.mark.parametrize("mode, signals, what", [
    ("reset", ("s",), "at t = 0.0000 s (step 0) the controller {kind!r} reset() raised KeyError: 'no state'"),
    ("signals", ("s",), "at t = 0.0000 s (step 0) the controller {kind!r} signals() raised RuntimeError: no signal"),
    ("signals_len", ("s",), "at t = 0.0000 s (step 0) the controller {kind!r} signals() returned a value that "
                            "does not fit its signal_names"),
])
@pytest.mark.parametrize("actuator", ["ideal", "hydraulic"])   # without and with a force loop
def test_reset_and_signals_of_a_user_controller_are_contained(tmp_path, mode, signals, what, actuator):
    path, kind = _plugin(tmp_path, mode, signals, actuator)
    result = simulate(load_scenario(path), keep_going=True)
    assert list(result.runs) == ["passive"]
    assert what.format(kind=kind) in result.failed["bad"]["error"]
    with pytest.raises(ControllerError, match=r"run 'bad'") as info:
        simulate(load_scenario(path))
    assert info.value.__cause__ is not None      # the controller's own exception, for a debugger


def test_real_outputs_other_than_float_are_the_same_force(tmp_path):
    """An int, a numpy real scalar and a 0-d array are the number they hold (as before)."""
    f_cmd = {}
    for mode in ("float", "float64", "int", "float32", "array0"):
        folder = tmp_path / mode
        folder.mkdir()
        path, _ = _plugin(folder, mode)
        result = simulate(load_scenario(path))
        f_cmd[mode] = result.runs["bad"].timeseries["f_cmd"]
        assert not result.failed
    assert f_cmd["float"].max() == 100.0
    for mode, v in f_cmd.items():
        np.testing.assert_array_equal(v, f_cmd["float"], err_msg=mode)


def test_a_batch_reports_a_bad_user_controller_as_the_single_path_does(tmp_path):
    from afc_mujoco.batch import simulate_batch
    path, kind = _plugin(tmp_path, "str")
    scenarios = [load_scenario(path), load_scenario(path, ["seed=1"])]
    single = simulate(scenarios[0], keep_going=True)
    for res in simulate_batch(scenarios, keep_going=True):
        assert list(res.runs) == ["passive"]
        assert res.failed["bad"]["error"] == single.failed["bad"]["error"]
        assert f"the controller {kind!r} returned a str ('100')" in res.failed["bad"]["error"]


def _on_half_car(path) -> None:
    """The plugin scenario at ``path`` moved onto the du_zhang half car at 10 m/s."""
    path.write_text(path.read_text().replace(
        "[sim]", '[rig]\nkind = "half_car"\nparam_set = "du_zhang"\nspeed = 10.0\n[sim]'))


def test_a_bad_user_controller_on_the_half_car_ends_its_run_as_diverged(tmp_path):
    path, kind = _plugin(tmp_path, "str")
    _on_half_car(path)
    result = simulate(load_scenario(path), keep_going=True)
    assert list(result.runs) == ["passive"]
    assert result.failed["bad"]["error"] == (f"scenario 'uc', run 'bad': at t = 0.1000 s (step 100) the controller "
                                             f"{kind!r} returned a str ('100'), {NOT_A_FORCE}; the run ends there")


def test_a_user_controller_that_cannot_be_built_is_a_validation_error(tmp_path, capsys):
    kind = f"uc_init_{uuid.uuid4().hex[:8]}"
    (tmp_path / "bad.py").write_text(textwrap.dedent(f'''
        from afc_mujoco.controllers import Controller, ParamsBase, register

        @register
        class BadInit(Controller):
            kind = "{kind}"

            class Params(ParamsBase):
                pass

            def __init__(self, params, context):
                raise RuntimeError("cannot design")
        '''))
    path = tmp_path / "uc.toml"
    path.write_text(SCENARIO.format(kind=kind, actuator="ideal"))
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == (f"error: {path}: controllers.1 (bad): building it raised RuntimeError: "
                                       "cannot design\n")
    assert not (tmp_path / "out").exists()


def test_a_nan_from_the_controller_is_named_in_the_divergence(make_scenario):
    from afc_mujoco.controllers import Controller, ParamsBase, register

    @register
    class NaNOut(Controller):
        kind = "uc_nan_out"

        class Params(ParamsBase):
            pass

        def __call__(self, obs):
            return math.nan

    result = simulate(make_scenario(duration=0.05, actuator={"kind": "ideal"},
                                    controllers=[{"kind": "passive"}, {"kind": "uc_nan_out"}]), keep_going=True)
    assert "the controller 'uc_nan_out' returned nan at step 0" in result.failed["uc_nan_out"]["error"]


# ---- plugins ------------------------------------------------------------------------------------

@pytest.mark.parametrize("body, what", [
    ("import sys\nsys.exit(0)\n", "the module called sys.exit(0) on import"),
    ("import sys\nsys.exit('bye')\n", "the module called sys.exit('bye') on import"),
    ("raise RuntimeError('nope')\n", "RuntimeError: nope"),
])
def test_a_plugin_that_exits_or_raises_on_import_is_one_line(tmp_path, capsys, body, what):
    (tmp_path / "exiting.py").write_text(body)
    path = tmp_path / "s.toml"
    path.write_text('name = "p"\nduration = 0.1\nplugins = ["exiting.py"]\n[road]\nkind = "step"\n'
                    '[[controllers]]\nkind = "passive"\n')
    code = main(["run", str(path), "--out", str(tmp_path / "out"), "--no-record"])
    err = capsys.readouterr().err
    assert code == 2
    assert err == f"error: {path}: plugins: plugin exiting.py: {what}\n"
    assert not (tmp_path / "out").exists()


def test_a_plugin_module_by_name_that_exits_is_one_line(tmp_path, capsys, monkeypatch):
    name = f"uc_exit_mod_{uuid.uuid4().hex[:8]}"
    (tmp_path / f"{name}.py").write_text("import sys\nsys.exit(0)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    path = tmp_path / "s.toml"
    path.write_text(f'name = "p"\nduration = 0.1\nplugins = ["{name}"]\n[road]\nkind = "step"\n'
                    '[[controllers]]\nkind = "passive"\n')
    assert main(["validate", str(path)]) == 2
    assert capsys.readouterr().err == (f"error: {path}: plugins: plugin {name!r}: the module called sys.exit(0) "
                                       "on import\n")


# ---- environments -------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def gym_env():
    pytest.importorskip("gymnasium")
    from afc_mujoco.gym_env import QuarterCarEnv
    env = QuarterCarEnv(scenario="lqr_hinf_iso8608", overrides=["duration=0.02"])
    yield env
    env.close()


def test_gym_step_after_the_episode_needs_a_reset(gym_env):
    from gymnasium.error import ResetNeeded
    from afc_mujoco.gym_env import QuarterCarEnv
    fresh = QuarterCarEnv(scenario="lqr_hinf_iso8608", overrides=["duration=0.02"])
    with pytest.raises(ResetNeeded,
                       match=r"^QuarterCarEnv\.step: no episode has started; call reset\(\) before step\(\)$"):
        fresh.step(np.zeros(1, np.float32))
    for _ in range(2):     # an episode, then another after reset()
        gym_env.reset()
        n = 0
        while True:
            _, reward, terminated, truncated, _ = gym_env.step(np.zeros(1, np.float32))
            n += 1
            assert math.isfinite(reward)
            if terminated or truncated:
                break
        assert truncated and n == 20
        with pytest.raises(ResetNeeded, match=r"the episode was truncated at the scenario's duration; "
                                              r"call reset\(\) before step\(\)"):
            gym_env.step(np.zeros(1, np.float32))


@pytest.mark.parametrize("action, got", [
    (np.zeros(2), "shape (2,)"),
    (np.zeros((1, 1)), "shape (1, 1)"),
    (0.5, "shape ()"),
    ("0.5", "a str ('0.5')"),
    (np.array([1j]), "dtype complex128"),
    ([True], "dtype bool"),
    (["a"], "dtype <U1"),
    ([[1.0], [2.0, 3.0]], "a list that is no array"),
    (np.array([np.nan]), "nan"),
    (np.array([np.inf], np.float32), "inf"),
])
def test_gym_refuses_a_malformed_action(gym_env, action, got):
    gym_env.reset()
    with pytest.raises(ValueError) as info:
        gym_env.step(action)
    assert str(info.value) == ("QuarterCarEnv.step: action must be a finite real array of shape (1,) in the "
                               f"action space Box(-1.0, 1.0, (1,), float32), got {got}")
    gym_env.step(np.array([0.5], np.float32))      # the episode goes on
    gym_env.step([2])                              # an integer array; clipped to the space


def test_dm_env_refuses_a_malformed_action(make_scenario):
    from afc_mujoco import make_env
    env = make_env(make_scenario(duration=0.02, actuator={"kind": "ideal"}, controllers=[{"kind": "skyhook"}]),
                   force_bound=500.0)
    env.reset()
    for action, got in ((np.zeros(2), "shape (2,)"), ("100", "a str ('100')"), ([1j], "dtype complex128")):
        with pytest.raises(ValueError) as info:
            env.step(action)
        assert str(info.value) == ("RigEnvironment.step: action must be one real number or an array of shape (1,) "
                                   f"(the desired strut force [N], clipped to ±500), got {got}")
    assert env.step(100.0).mid() and env.step([100]).mid() and env.step(np.array([1e9])).mid()
    assert env.step([math.nan]).last() and env.ended_by == "diverged"   # as documented: MuJoCo flags it


# ---- load_run on damaged folders --------------------------------------------------------------------

@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    from afc_mujoco.outputs import write_outputs
    from afc_mujoco.scenario import parse_scenario
    sc = parse_scenario({"name": "lr", "duration": 0.2, "road": {"kind": "bump", "height": 0.02, "start": 0.05},
                         "actuator": {"kind": "ideal"}, "controllers": [{"kind": "passive"}, {"kind": "skyhook"}],
                         "output": {"figures": False, "record": False}})
    out = tmp_path_factory.mktemp("lr") / "run"
    write_outputs(simulate(sc), out, record=False)
    return out


@pytest.fixture
def damaged(run_folder, tmp_path):
    """``damaged(edit)``: a copy of the run folder after ``edit(folder)``."""
    def make(edit):
        folder = tmp_path / "copy"
        shutil.copytree(run_folder, folder)
        edit(folder)
        return folder
    return make


def _json_edit(name, change):
    def edit(folder):
        doc = json.loads((folder / name).read_text())
        doc = change(doc)
        (folder / name).write_text(json.dumps(doc))
    return edit


def _text_edit(change):
    def edit(folder):
        path = folder / "timeseries.csv"
        path.write_text(change(path.read_text()))
    return edit


def _drop_run(doc):
    del doc["runs"]["skyhook"]
    return doc


def _rename_scenario(doc):
    doc["scenario"] = "other"
    return doc


def _drop_column(text):
    return "\n".join(",".join(f for j, f in enumerate(line.split(",")) if j != 3) for line in text.split("\n"))


DAMAGE = {
    "truncated mid-line": (_text_edit(lambda t: t[: len(t) // 2]),
                           r"timeseries\.csv: line \d+ has \d+ fields, the header 11 "
                           r"\(the file ends there: truncated\?\)"),
    "truncated at a line": (_text_edit(lambda t: "\n".join(t.split("\n")[:250]) + "\n"),
                            r"timeseries\.csv: run 'skyhook' has 48 rows, its scenario \(0\.2 s\) gives 201: "
                            r"the timeseries is truncated$"),
    "ragged row": (_text_edit(lambda t: t.replace("\n", "\n1,2\n", 1)),
                   r"timeseries\.csv: line 2 has 2 fields, the header 11$"),
    "not a number": (_text_edit(lambda t: t.replace("\npassive,0.001,", "\npassive,x,", 1)),
                     r"timeseries\.csv: line 3, column 't': 'x' is not a number"),
    "binary": (lambda f: (f / "timeseries.csv").write_bytes(b"run,t\n\xff\xfe\x00\x81" * 50),
               r"timeseries\.csv: not UTF-8 text \(byte 6\)"),
    "empty csv": (_text_edit(lambda t: ""),
                  r"timeseries\.csv: line 1: the first column must be 'run' \(the file is empty\)"),
    "missing column": (_text_edit(_drop_column), r"timeseries\.csv: no column 'z_s'"),
    "foreign metrics": (lambda f: (f / "metrics.json").write_text('{"hello": 1}'),
                        r"metrics\.json: no 'runs'; not the metrics.json of a run folder"),
    "metrics a list": (lambda f: (f / "metrics.json").write_text("[]"),
                       r"metrics\.json: a JSON array, not the object afc-mujoco run writes"),
    "metrics of other runs": (_json_edit("metrics.json", _drop_run),
                              r"metrics\.json: its runs do not match the manifest's "
                              r"\('skyhook' only in manifest\.json\)"),
    "metrics of another scenario": (_json_edit("metrics.json", _rename_scenario),
                                    r"metrics\.json: of scenario 'other', the manifest's is 'lr'"),
    "manifest a list": (lambda f: (f / "manifest.json").write_text("[1, 2]"),
                        r"manifest\.json: a JSON array, not the object afc-mujoco run writes"),
    "manifest binary": (lambda f: (f / "manifest.json").write_bytes(b"\x89PNG\r\n"),
                        r"manifest\.json: not UTF-8 text \(byte 0\)"),
    "manifest foreign": (lambda f: (f / "manifest.json").write_text('{"name": "x"}'),
                         r"manifest\.json: not a manifest of afc-mujoco run"),
    "no timeseries": (lambda f: (f / "timeseries.csv").unlink(), r"no timeseries\.csv or timeseries\.parquet"),
}


@pytest.mark.parametrize("case", list(DAMAGE))
def test_load_run_names_what_is_wrong(damaged, case):
    edit, message = DAMAGE[case]
    folder = damaged(edit)
    with pytest.raises(RunFolderError, match=message) as info:
        load_run(folder)
    assert str(folder) in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("manifest, command", [
    ({"command": "sweep", "sweep": "s"}, "sweep"),
    ({"sweep": "s", "sweep_sha256": "0" * 64, "files": []}, "sweep"),
    ({"suite": "l", "suite_sha256": "0" * 64}, "league"),
    ({"study": "o", "study_sha256": "0" * 64, "workers": 1}, "optimise"),
    ({"study": "i", "study_sha256": "0" * 64, "training_seeds": [1]}, "identify"),
    ({"scenario": "r", "scenario_sha256": "0" * 64, "lines_hz": [1.0], "settings": {}}, "response"),
])
def test_load_run_says_which_command_wrote_a_study_folder(tmp_path, manifest, command):
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "manifest.json").write_text(json.dumps(manifest))
    article = "an" if command[0] in "aeiou" else "a"
    with pytest.raises(RunFolderError, match=rf"^{folder}: this is {article} {command} folder \(written by "
                                             rf"`afc-mujoco {command}`, its manifest\.json says\), not a run folder"):
        load_run(folder)


def test_load_run_on_an_empty_missing_or_file_path(tmp_path):
    with pytest.raises(RunFolderError, match=rf"^{tmp_path}: an empty folder, not a run folder \(no manifest\.json\)$"):
        load_run(tmp_path)
    with pytest.raises(RunFolderError, match=r"nothere: no such folder$"):
        load_run(tmp_path / "nothere")
    (tmp_path / "f").write_text("x")
    with pytest.raises(RunFolderError, match=r"f: not a folder$"):
        load_run(tmp_path / "f")


def test_load_run_names_a_damaged_parquet_table(tmp_path):
    pytest.importorskip("pyarrow")
    from afc_mujoco.outputs import write_outputs
    from afc_mujoco.scenario import parse_scenario
    sc = parse_scenario({"name": "pq", "duration": 0.05, "road": {"kind": "step"},
                         "controllers": [{"kind": "passive"}],
                         "output": {"figures": False, "record": False, "timeseries": "parquet"}})
    out = tmp_path / "run"
    write_outputs(simulate(sc), out, record=False)
    assert list(load_run(out).runs) == ["passive"]
    table = out / "timeseries.parquet"
    table.write_bytes(table.read_bytes()[:200])
    with pytest.raises(RunFolderError, match=rf"^{table}: cannot read: Arrow"):
        load_run(out)


def test_an_undamaged_copy_still_loads(damaged):
    result = load_run(damaged(lambda f: None))
    assert list(result.runs) == ["passive", "skyhook"]
    assert len(result.runs["skyhook"].timeseries["t"]) == 201


@pytest.mark.parametrize("mode, what", [
    ("raise", "raised ValueError: boom second line"),
    ("str", f"returned a str ('100'), {NOT_A_FORCE}"),
])
def test_a_bad_user_controller_in_a_frequency_response_exits_3(tmp_path, capsys, mode, what):
    path, kind = _plugin(tmp_path, mode)
    out = tmp_path / "out"
    code = main(["response", str(path), "--runs", "bad", "--out", str(out), "--period", "2", "--periods", "2"])
    err = capsys.readouterr().err
    assert code == 3, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: scenario 'uc', run 'bad': at t = 0.1000 s (step 100) "
                                                   f"the controller {kind!r} {what}"), err
    assert not out.exists()


def test_a_failing_signals_on_the_half_car_ends_its_run_as_diverged(tmp_path):
    path, kind = _plugin(tmp_path, "signals")
    _on_half_car(path)
    result = simulate(load_scenario(path), keep_going=True)
    assert list(result.runs) == ["passive"]
    assert "signals() raised RuntimeError: no signal; the run ends there" in result.failed["bad"]["error"]
