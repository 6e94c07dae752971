"""load_run reads a run folder back into the Result of simulate; data frames; metric units."""

import json

import numpy as np
import pytest

from afc_mujoco import load_run, simulate
from afc_mujoco.metrics import metric_unit
from afc_mujoco.outputs import write_outputs
from afc_mujoco.results import RunFolderError
from afc_mujoco.scenario import load_scenario, scenario_hash


def _scenario(make_scenario, timeseries):
    return make_scenario(road={"kind": "bump", "height": 0.02, "start": 0.1}, duration=0.6,
                         actuator={"kind": "ideal"},
                         controllers=[{"kind": "passive"}, {"kind": "skyhook"}, {"kind": "lqr"}],
                         output={"figures": False, "record": False, "timeseries": timeseries})


def _assert_same(loaded, result):
    assert scenario_hash(loaded.scenario) == scenario_hash(result.scenario)
    assert list(loaded.runs) == list(result.runs)
    for name, r in result.runs.items():
        got = loaded.runs[name]
        assert got.name == r.name and got.controller == r.controller
        assert got.metrics == r.metrics                      # JSON floats read back exactly
        assert got.rig == r.rig
        assert list(got.timeseries) == list(r.timeseries)
        for c, v in r.timeseries.items():      # either format reads back bit for bit
            np.testing.assert_array_equal(got.timeseries[c], v, err_msg=c)
        assert got.model is not None
    assert loaded.comparison == result.comparison
    assert loaded.failed == result.failed


@pytest.mark.parametrize("timeseries", ["csv", "parquet"])
def test_load_run_round_trip_equals_simulate(make_scenario, tmp_path, timeseries):
    result = simulate(_scenario(make_scenario, timeseries))
    write_outputs(result, tmp_path / "out", record=False)
    _assert_same(load_run(tmp_path / "out"), result)


def test_load_run_prefers_the_unchanged_scenario_file(tmp_path):
    # An ISO road takes its seed from the scenario's: only the file knows the key was unset.
    path = tmp_path / "iso.toml"
    path.write_text('name = "iso"\nduration = 0.3\nseed = 3\n[road]\nkind = "iso8608"\nroad_class = "B"\n'
                    '[actuator]\nkind = "ideal"\n[[controllers]]\nkind = "passive"\n[[controllers]]\n'
                    'kind = "skyhook"\n[output]\nfigures = false\nrecord = false\n', encoding="utf-8")
    sc = load_scenario(path)
    result = simulate(sc)
    write_outputs(result, tmp_path / "out", record=False)
    loaded = load_run(tmp_path / "out")
    assert loaded.scenario.road_seed() == sc.road_seed() == 3
    assert scenario_hash(loaded.scenario) == scenario_hash(sc)
    assert loaded.scenario.source == str(path)
    # Without the file, the recorded scenario gives the same road seed.
    path.unlink()
    assert load_run(tmp_path / "out").scenario.road_seed() == 3


def test_load_run_refuses_a_folder_that_is_not_a_run(tmp_path):
    with pytest.raises(RunFolderError, match="manifest.json"):
        load_run(tmp_path)


def test_dataframes(make_scenario):
    pd = pytest.importorskip("pandas")
    result = simulate(_scenario(make_scenario, "csv"))
    m = result.to_dataframe()
    assert list(m.index) == list(result.runs) and m.index.name == "run"
    assert m.loc["skyhook", "body_acc_rms"] == result.runs["skyhook"].metrics["body_acc_rms"]
    assert m.loc["lqr", "controller"] == "lqr"
    ts = result.to_dataframe("timeseries")
    assert list(ts.columns[:2]) == ["run", "t"]
    assert len(ts) == sum(len(r.timeseries["t"]) for r in result.runs.values())
    one = result.runs["passive"].to_dataframe()
    assert isinstance(one, pd.DataFrame)
    np.testing.assert_array_equal(one["z_s"].to_numpy(), result.runs["passive"].timeseries["z_s"])
    with pytest.raises(ValueError, match="what"):
        result.to_dataframe("bogus")


def test_every_metric_has_a_unit(make_scenario, tmp_path):
    result = simulate(_scenario(make_scenario, "csv"))
    write_outputs(result, tmp_path / "out", record=False)
    doc = json.loads((tmp_path / "out" / "metrics.json").read_text())
    keys = {k for run in doc["runs"].values() for k in run["metrics"]}
    assert keys and all(metric_unit(k) for k in keys)
    assert metric_unit("force_phase_lag_5hz") == "deg"
