"""``afc-mujoco identify`` (seed ch. 4): the data pipeline, the trainers' accounting, the
study's report of the BP-vs-PSO comparison (whichever way it falls), determinism.

References independent of the code under test: a known teacher network generating a
synthetic NARX system (the lagged features must make its loss exactly zero), counts of
evaluations from the study's own settings, the verdict re-derived from the per-seed numbers.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from afc_mujoco.studies import identify as idf
from afc_mujoco.intelligent import MLP
from afc_mujoco.scenario import ScenarioError

STUDIES = Path(__file__).resolve().parent.parent / "scenarios" / "studies"
SHIPPED = STUDIES / "ch4_identify_utm_rig_150kg.toml"

TINY = f"""
name = "tiny_identify"
seed = 7
[data]
sample_time = 0.01
test_fraction = 0.3
[[data.roads]]
name = "sine"
scenario = "{(STUDIES / 'data' / 'ch4_sine_utm_rig_150kg.toml').as_posix()}"
overrides = ["duration=2.0"]
[[data.roads]]
name = "square"
scenario = "{(STUDIES / 'data' / 'ch4_square_utm_rig_150kg.toml').as_posix()}"
overrides = ["duration=2.0"]
[[data.roads]]
name = "sine_check"
scenario = "{(STUDIES / 'data' / 'ch4_sine_utm_rig_150kg.toml').as_posix()}"
overrides = ["duration=1.0", "road.frequency=1.3"]
test_only = true
[pso]
n_particles = 10
[training]
seeds = [0, 1, 2]
evaluations = 600
budgets = [100, 300, 600]
"""


def _write(tmp_path, text, name="study.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _parser():
    p = argparse.ArgumentParser()
    idf.add_cli(p.add_subparsers(dest="command"))
    return p


# --------------------------------------------------------------------------- data pipeline

def _teacher_road(n=600, seed=5):
    """A known NARX system: y_k = teacher([u_(k-1), y_(k-1)]), noise-free."""
    rng = np.random.default_rng(seed)
    teacher = MLP((3, 3, 2), weights=rng.uniform(-1, 1, 20) * np.r_[np.ones(12), 0.5 * np.ones(8)])
    k = np.arange(n)
    u = np.sin(0.07 * k) + 0.5 * rng.uniform(-1, 1, n)     # rich input: every lag matters
    y = np.zeros((n, 2))
    for j in range(1, n):
        y[j] = teacher.forward(np.r_[u[j - 1], y[j - 1]])
    z = np.column_stack([u, y])
    return teacher, idf.RoadData("synthetic", 0.01 * k, z, z.copy(), int(0.7 * (n - 1)))


def test_lagged_pairs_inputs_at_k_minus_1_with_outputs_at_k():
    inputs = np.arange(12.0).reshape(6, 2)
    outputs = 100 + np.arange(6.0)[:, None]
    X, Y = idf.lagged(inputs, outputs)
    np.testing.assert_array_equal(X, inputs[:-1])
    np.testing.assert_array_equal(Y, outputs[1:])
    X2, Y2 = idf.lagged(inputs, outputs, lag=2)
    np.testing.assert_array_equal(X2[0], inputs[0])
    assert Y2[0, 0] == 102
    with pytest.raises(ValueError):
        idf.lagged(inputs, outputs[:-1])


def test_known_synthetic_system_identifies_to_near_zero_error():
    teacher, road = _teacher_road()
    ds = idf.build_dataset([road], margin=0.1)
    assert ds.X.shape == (road.n_train, 3) and ds.Y.shape == (road.n_train, 2)
    # The features line up: the generating network explains the training pairs exactly...
    assert teacher.loss(ds.X, ds.Y) < 1e-28
    # ...and not a pairing one sample off.
    X, Y = idf.lagged(road.measured, road.measured[:, 1:], lag=2)
    assert teacher.loss(X, Y) > 1e-3
    # BP from random weights (other normalisation ranges: the function is still representable).
    net = MLP((3, 3, 2), np.random.default_rng(0), in_norm=ds.in_norm, out_norm=ds.out_norm)
    curve = idf.bp_curve(net, ds.X, ds.Y, 5000, lr=0.5, momentum=0.9)
    assert curve.loss[-1] < 3e-5
    net.w = curve.weights
    Xt, Yt = idf.lagged(road.measured, road.measured[:, 1:])
    err = net(Xt[road.n_train:]) - Yt[road.n_train:]
    nrmse = np.sqrt(np.mean(err ** 2, axis=0)) / np.std(Yt[road.n_train:], axis=0)
    assert np.all(nrmse < 0.02), nrmse


def test_free_run_of_the_teacher_reproduces_the_record():
    teacher, road = _teacher_road(n=200)
    pred = idf.free_run(teacher, road, 50)
    np.testing.assert_allclose(pred, road.measured[51:, 1:], atol=1e-12)


# --------------------------------------------------------------------------- trainers

def test_budgets_are_counted_in_loss_evaluations_over_the_data():
    _, road = _teacher_road(n=300)
    ds = idf.build_dataset([road])
    study = idf.IdentifyStudy.model_validate({
        "name": "s", "data": {"roads": [{"name": "a", "scenario": "x.toml"}]},
        "pso": {"n_particles": 10}, "training": {"evaluations": 205, "pso_bp_split": 0.3}})
    mk = lambda: MLP((3, 3, 2), np.random.default_rng(1), in_norm=ds.in_norm, out_norm=ds.out_norm)  # noqa: E731
    bp = idf.bp_curve(mk(), ds.X, ds.Y, 205, 0.5, 0.9)
    np.testing.assert_array_equal(bp.evaluations, np.arange(1, 206))
    pso = idf.pso_curve(mk(), ds.X, ds.Y, 205, study.pso, np.random.default_rng(2))
    np.testing.assert_array_equal(pso.evaluations, 10 * np.arange(1, 21))   # 20 swarms: 200 <= 205
    hyb = idf.pso_bp_curve(mk(), ds.X, ds.Y, 205, study, np.random.default_rng(2))
    assert hyb.evaluations[-1] == 205 and np.all(np.diff(hyb.evaluations) > 0)
    # Its PSO phase is the pso run itself (same stream), for 0.3 x 205 -> 6 swarms.
    np.testing.assert_array_equal(hyb.loss[:6], pso.loss[:6])
    for c in (bp, pso, hyb):
        assert np.all(np.diff(c.loss) <= 0)
        net = mk()
        net.w = c.weights
        assert net.loss(ds.X, ds.Y) == pytest.approx(c.loss[-1], rel=1e-12)
    assert idf.best_within(pso, 9) != idf.best_within(pso, 9)   # nan: before the first swarm
    assert idf.best_within(pso, 35) == pso.loss[2]


@pytest.mark.parametrize("bp,pso,expect", [
    ([1.0, 0.5], [0.5, 0.1], "holds here"),
    ([0.1, 0.01], [0.5, 0.1], "is not reproduced"),
    ([1.0, 0.01], [0.5, 0.1], "mixed"),
])
def test_verdict_is_computed_from_the_numbers(bp, pso, expect):
    v = idf.verdict(["a", "b"], bp, pso, "loss evaluations")
    assert expect in v and f"BP {bp[1]:.3g} vs PSO {pso[1]:.3g}" in v


# --------------------------------------------------------------------------- study files

def test_shipped_study_validates_with_the_chapters_rig():
    study = idf.load_identify_study(SHIPPED)
    assert [r.name for r in study.data.roads] == ["sine", "square"]
    assert study.pso.n_particles == 50 and study.pso.c1 == study.pso.c2 == 1.25 and study.pso.w == 0.35
    assert len(study.training.seeds) >= 5
    for sc in study.scenarios:
        assert sc.rig.param_set == "utm_rig" and sc.rig.sprung_mass == 150.0 and sc.rig.unsprung_mass == 35.0
        assert sc.rig.k_t is None                       # the set's tyre
        assert [c.kind for c in sc.controllers] == ["passive"]
    assert MLP((3, study.network.hidden, 2), np.random.default_rng(0)).n_weights == 20


@pytest.mark.parametrize("edit,needle", [
    (lambda t: t + "\nbogus = 1\n", "bogus: unknown key"),
    (lambda t: t.replace("sample_time = 0.01", "sample_time = 0.0105"), "data.sample_time"),
    (lambda t: t.replace("ch4_square_utm_rig_150kg.toml", "nope.toml"), "data.roads.1 (square)"),
    (lambda t: t.replace("n_particles = 10", "n_particles = 400"), "training.evaluations"),
    (lambda t: t.replace('["duration=2.0"]', '["rig.sprung_mass=-3"]', 1), "rig.sprung_mass"),
    (lambda t: t.replace("[training]", "[training]\nmethods = [\"pso\", \"pso_bp\"]"), "training.methods"),
])
def test_bad_study_is_refused_naming_file_and_key(tmp_path, edit, needle):
    p = _write(tmp_path, edit(TINY))
    with pytest.raises(ScenarioError) as exc:
        idf.load_identify_study(p)
    text = str(exc.value)
    assert needle in text and str(p) in text


def test_recorded_data_are_seeded_and_noise_is_as_stated(tmp_path):
    study = idf.load_identify_study(_write(tmp_path, TINY), ["noise.body_acc=0.05"])
    a = idf.record_dataset(study)
    b = idf.record_dataset(study)
    c = idf.record_dataset(idf.load_identify_study(_write(tmp_path, TINY), ["noise.body_acc=0.05", "seed=8"]))
    for ra, rb, rc in zip(a, b, c):
        np.testing.assert_array_equal(ra.measured, rb.measured)
        np.testing.assert_array_equal(ra.clean, rc.clean)
        assert not np.array_equal(ra.measured, rc.measured)
    noise = np.vstack([r.measured - r.clean for r in a])
    np.testing.assert_allclose(noise.std(axis=0), [1e-4, 0.05, 1e-4], rtol=0.12)
    assert a[0].t.size == 201 and a[0].n_train == int(0.7 * 200) and a[2].n_train == 0
    np.testing.assert_allclose(np.diff(a[0].t), 0.01, rtol=1e-9)


# --------------------------------------------------------------------------- the study end to end

@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("identify")
    study = _write(d, TINY)
    args = _parser().parse_args(["identify", str(study), "--out", str(d / "out"), "--quiet"])
    assert args.func(args) == 0
    args = _parser().parse_args(["identify", str(study), "--out", str(d / "again"), "--quiet"])
    assert args.func(args) == 0
    return d


@pytest.mark.slow
def test_study_writes_models_curves_plots_and_report(tiny_run):
    out = tiny_run / "out"
    for name in ("model_bp.json", "model_pso.json", "model_pso_bp.json", "metrics.json", "report.md",
                 "training_curves.csv", "training_curves.png", "dataset.csv", "predictions.csv",
                 "identification.png", "identification_free_run.png", "manifest.json"):
        assert (out / name).is_file(), name
    assert not list(out.glob("*.tmp"))
    net = MLP.load(out / "model_pso.json")
    assert net.sizes == (3, 3, 2) and net.n_weights == 20
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["model"]["inputs"] == ["z_r(k-1)", "body_acc(k-1)", "susp_defl(k-1)"]
    assert doc["data"]["roads"]["sine_check"]["test_only"] is True
    with open(out / "training_curves.csv") as f:
        rows = list(csv.DictReader(f))
    assert {r["method"] for r in rows} == {"bp", "pso", "pso_bp"}
    assert {float(r["evaluations"]) for r in rows if r["method"] == "pso"} >= {10.0, 600.0}


@pytest.mark.slow
def test_report_states_the_measured_comparison_whichever_way_it_falls(tiny_run):
    doc = json.loads((tiny_run / "out" / "metrics.json").read_text())
    ee = doc["comparison"]["equal_evaluations"]
    assert ee["budgets"] == [100, 300, 600]
    for i, b in enumerate(ee["budgets"]):
        for m in ("bp", "pso"):
            by_seed = ee["loss_by_seed"][m][i]
            assert len(by_seed) == 3 and all(math.isfinite(x) for x in by_seed)
            assert ee["median_loss"][m][i] == pytest.approx(float(np.median(by_seed)))
    expected = idf.verdict([f"{b} evaluations" for b in ee["budgets"]], ee["median_loss"]["bp"],
                           ee["median_loss"]["pso"], "loss evaluations", ee["pso_lower_in_seeds"])
    assert ee["verdict"] == expected == doc["comparison"]["verdict"]
    report = (tiny_run / "out" / "report.md").read_text()
    assert expected in report and doc["comparison"]["equal_iterations"]["verdict"] in report
    ho = doc["held_out"]
    for road in ("sine", "square", "sine_check"):
        for m in ("bp", "pso", "pso_bp"):
            for mode in ("one_step", "free_run"):
                for o in ("body_acc", "susp_defl"):
                    assert math.isfinite(ho["roads"][road][m][mode][o]["rmse_vs_clean"])


def test_study_is_deterministic(tiny_run):
    a, b = tiny_run / "out", tiny_run / "again"
    for name in ("model_bp.json", "model_pso.json", "model_pso_bp.json", "dataset.csv", "predictions.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    ca = [(r["method"], r["evaluations"], r["best_loss"]) for r in csv.DictReader(open(a / "training_curves.csv"))]
    cb = [(r["method"], r["evaluations"], r["best_loss"]) for r in csv.DictReader(open(b / "training_curves.csv"))]
    assert ca == cb
