"""Controllers from the user's own code: a scenario's ``plugins`` (module name or
.py file next to the scenario), the entry-point group, schema, errors, workers."""

import json
import os
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from afc_mujoco.scenario import ScenarioError, load_scenario, parse_scenario, scenario_schema
from afc_mujoco.simulation import simulate

ROOT = Path(__file__).resolve().parents[1]

MODULE = '''
from pydantic import Field
from afc_mujoco.controllers import Controller, ParamsBase, register

@register
class {cls}(Controller):
    """A constant force (a test of user controllers)."""
    kind = "{kind}"
    open_loop = True

    class Params(ParamsBase):
        force: float = Field(100.0, description="constant force [N]")

    def __call__(self, obs):
        return self.params.force
'''


def _raw(kind, **top):
    return {"name": "user", "duration": 0.5, "road": {"kind": "step"},
            "controllers": [{"kind": "passive"}, {"kind": kind, "force": 250.0}], **top}


def test_module_by_name_runs(tmp_path, monkeypatch):
    (tmp_path / "my_user_ctrl_mod.py").write_text(MODULE.format(cls="ByName", kind="by_name_const"))
    monkeypatch.syspath_prepend(str(tmp_path))
    sc = parse_scenario(_raw("by_name_const", plugins=["my_user_ctrl_mod"]))
    assert sc.run_names() == ["passive", "by_name_const"]
    assert sc.controllers[1].force == 250.0
    result = simulate(sc)
    assert set(result.runs) == {"passive", "by_name_const"}
    assert result.runs["by_name_const"].metrics != result.runs["passive"].metrics
    # The schema documents the new kind; validation refuses its unknown keys by name.
    schema = json.dumps(scenario_schema())
    assert "by_name_const" in schema and "constant force [N]" in schema
    bad = _raw("by_name_const", plugins=["my_user_ctrl_mod"])
    bad["controllers"][1]["forse"] = 1.0
    with pytest.raises(ScenarioError, match=r"controllers\.1\.forse: unknown key \(did you mean 'force'\?\)"):
        parse_scenario(bad)


def test_py_file_next_to_the_scenario(tmp_path):
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "ctrl.py").write_text(MODULE.format(cls="ByFile", kind="by_file_const"))
    toml = folder / "s.toml"
    toml.write_text(textwrap.dedent('''
        name = "by_file"
        duration = 0.5
        plugins = ["ctrl.py"]
        [road]
        kind = "step"
        [[controllers]]
        kind = "by_file_const"
        '''))
    sc = load_scenario(toml)
    assert sc.controllers[0].kind == "by_file_const"
    assert simulate(sc).runs["by_file_const"].metrics


def test_scenario_pickles_to_a_fresh_process(tmp_path):
    """A worker (forkserver/spawn) imports the controller's module by itself."""
    folder = tmp_path / "w"
    folder.mkdir()
    (folder / "ctrl.py").write_text(MODULE.format(cls="Worker", kind="worker_const"))
    sc = parse_scenario(_raw("worker_const", plugins=["ctrl.py"]), base_dir=folder)
    blob = tmp_path / "sc.pickle"
    blob.write_bytes(pickle.dumps(sc))
    code = ("import pickle, sys; sc = pickle.loads(open(sys.argv[1], 'rb').read()); "
            "print(sc.controllers[1].kind, sc.controllers[1].force)")
    out = subprocess.run([sys.executable, "-c", code, str(blob)], capture_output=True, text=True,
                         env={**os.environ, "MUJOCO_GL": "disable"}, check=True)
    assert out.stdout.split() == ["worker_const", "250.0"]


def test_unknown_kind_and_missing_plugin_are_one_line_errors(tmp_path):
    with pytest.raises(ScenarioError, match=r"plugins: plugin file not found: .*nothere\.py"):
        parse_scenario(_raw("x", plugins=["nothere.py"]), base_dir=tmp_path)
    with pytest.raises(ScenarioError, match=r"plugins: plugin 'no_such_module_xyz': ModuleNotFoundError"):
        parse_scenario(_raw("x", plugins=["no_such_module_xyz"]))


def test_registered_in_user_code_is_accepted():
    """A class registered with @register before the scenario is read is a known kind."""
    from afc_mujoco.controllers import Controller, ParamsBase, register

    @register
    class Inline(Controller):
        """Zero force."""
        kind = "inline_zero"

        class Params(ParamsBase):
            pass

        def __call__(self, obs):
            return 0.0

    sc = parse_scenario(_raw("inline_zero") | {"controllers": [{"kind": "inline_zero"}]})
    assert sc.run_names() == ["inline_zero"]


def test_entry_point_group(tmp_path):
    """An installed package's module named in the ``afc_mujoco.controllers`` group."""
    (tmp_path / "ep_user_mod.py").write_text(MODULE.format(cls="ByEntryPoint", kind="ep_const"))
    dist = tmp_path / "ep_user-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: ep-user\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[afc_mujoco.controllers]\nep_const = ep_user_mod\n")
    code = textwrap.dedent('''
        from afc_mujoco.scenario import parse_scenario
        sc = parse_scenario({"name": "ep", "duration": 0.5, "road": {"kind": "step"},
                             "controllers": [{"kind": "ep_const", "force": 5.0}]})
        print(sc.controllers[0].kind)
        ''')
    env = {**os.environ, "MUJOCO_GL": "disable", "PYTHONPATH": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.strip() == "ep_const"


def test_shipped_example_runs():
    sc = load_scenario(ROOT / "scenarios/examples/user_controller.toml")
    result = simulate(sc)
    assert "v_body" in result.runs["clipped_skyhook"].timeseries
