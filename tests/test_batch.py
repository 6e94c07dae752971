"""simulate_batch: every batched run equals its single run; structures split; refusals."""

from __future__ import annotations

import math

import pytest

from afc_mujoco import native
from afc_mujoco.batch import BatchError, _Batch, batch_key, simulate_batch
from afc_mujoco.simulation import simulate

pytestmark = pytest.mark.skipif(native.load() is None, reason="numba not available")

KINDS = ["passive", "pid", "skyhook", "afc", "pid_afc", "skyhook_afc", "lqr"]


def _cases(make_scenario, actuator, n=3):
    extra = {}
    if actuator == "hydraulic":
        extra = dict(sim={"timestep": 0.0005}, actuator={"kind": "hydraulic"},
                     force_loop={"kp": 0.684, "ki": 84.0, "compensation": "flow"})
    return [make_scenario(name=f"c{i}", duration=1.0, road={"kind": "sine", "amplitude": 0.01 + 0.01 * i,
                                                             "frequency": 1.5},
                          rig={"k_s": 16000.0 + 500.0 * i}, controllers=[{"kind": k} for k in KINDS], **extra)
            for i in range(n)]


def _close(a, b):
    for name, run in b.runs.items():
        for key, v in run.metrics.items():
            w = a.runs[name].metrics[key]
            if v is None or (isinstance(v, float) and math.isnan(v)):
                assert w is None or math.isnan(w), (name, key)
            else:
                assert math.isclose(w, v, rel_tol=1e-9, abs_tol=1e-15), (name, key, w, v)


@pytest.mark.parametrize("actuator", ["ideal", "hydraulic"])
def test_every_batched_run_equals_its_single_run(make_scenario, actuator):
    cases = _cases(make_scenario, actuator)
    batched = simulate_batch(cases)
    for b, sc in zip(batched, cases):
        _close(b, simulate(sc))
        assert set(b.runs) == set(sc.run_names())


def test_structures_are_split_and_unbatchable_runs_go_single(make_scenario):
    a = make_scenario(name="ideal", duration=0.5, road={"kind": "sine"}, controllers=[{"kind": "pid_afc"}])
    h = make_scenario(name="hyd", duration=0.5, road={"kind": "sine"}, sim={"timestep": 0.0005},
                      actuator={"kind": "hydraulic"}, controllers=[{"kind": "pid_afc"}])
    s = make_scenario(name="noisy", duration=0.5, road={"kind": "sine"}, sensors={"body_acc": {"noise_std": 0.05}},
                      controllers=[{"kind": "pid_afc"}])
    assert batch_key(a) != batch_key(h) and batch_key(s) is None
    cases = [a, h, s, a, h]
    for b, sc in zip(simulate_batch(cases), cases):
        _close(b, simulate(sc))


def test_a_model_of_mixed_structure_is_refused(make_scenario):
    a = make_scenario(name="ideal", duration=0.5, road={"kind": "sine"}, controllers=[{"kind": "pid_afc"}])
    h = make_scenario(name="hyd", duration=0.5, road={"kind": "sine"}, sim={"timestep": 0.0005},
                      actuator={"kind": "hydraulic"}, controllers=[{"kind": "pid_afc"}])
    with pytest.raises(BatchError, match="different structure"):
        _Batch([(a, 0), (h, 0)])


def test_a_diverging_batch_is_reported_as_its_single_runs(make_scenario):
    ok = make_scenario(name="ok", duration=2.0, road={"kind": "sine"}, controllers=[{"kind": "pid_afc"}])
    bad = make_scenario(name="unstable", duration=3.0, road={"kind": "sine"},
                        controllers=[{"kind": "pid_afc", "afc": {"estimator": {"mass_ratio": 2.5}, "monitor": False}}])
    out = simulate_batch([bad, bad], keep_going=True)
    assert all(r.failed and "diverged" in next(iter(r.failed.values()))["error"] for r in out)
    _close(simulate_batch([ok])[0], simulate(ok))
