"""A league verdict that survives a second look: limits on the test roads carried into the score and
the verdict, gains at their bounds reported, seeds that tune differently into one table format, and
the statistics' rules (afc_mujoco.studies.league.stats) on cases with a known answer."""

import csv
import io
import math

import numpy as np
import pytest

from afc_mujoco import assets
from afc_mujoco.studies.league import load_league, run_league
from afc_mujoco.studies.league import stats
from afc_mujoco.studies.league.report import league_rows, report_markdown, standings, tuning_summary

CI = assets.scenarios_dir() / "league" / "ci.toml"

# A test road no scheme can drive within the 8 cm travel limit while holding the body: a 12 cm step.
STEP = """
[[test]]
name = "step_12cm"
duration = 1.5
road = { kind = "step", height = 0.12, start = 0.3, rise_time = 0.05 }
"""


@pytest.fixture(scope="module")
def verdict_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("verdict") / "suite.toml"
    path.write_text(CI.read_text() + STEP)
    lg = load_league(path, ["tuning.generations=0"])
    res = run_league(lg, "serial")
    rows = league_rows(res)
    return lg, res, rows, standings(res, rows)


def test_a_test_road_limit_breach_is_in_the_standings_the_score_and_the_verdict(verdict_run):
    lg, res, rows, table = verdict_run
    limits = lg.spec.limits
    by = {st["scheme"]: st for st in table}
    breached_somewhere = False
    for s in res.schemes:
        mine = [r for r in rows if r["scheme"] == s.name and r["plant"] == "nominal"]
        # the breach recomputed from the metrics and the limits, independently of the rows' flags
        broke = {r["road"] for r in mine if any(r[k] > lim for k, lim in limits.items())}
        assert set(by[s.name]["test_limit_roads"]) == broke, s.name
        breached_somewhere |= "step_12cm" in broke
        for r in mine:
            excess = sum(max(0.0, r[k] / lim - 1.0) for k, lim in limits.items())
            assert r["score_charged"] == pytest.approx(r["score"] * (1.0 + excess), rel=1e-12)
            assert (r["score_charged"] > r["score"]) == any(r[k] > lim for k, lim in limits.items())
        # the score of record is the median over the seeds of the mean charged score over the roads
        per_seed = [np.mean([r["score_charged"] for r in mine if r["seed"] == k]) for k in res.seeds]
        assert by[s.name]["score"] == pytest.approx(float(np.median(per_seed)), rel=1e-12)
    assert breached_somewhere
    doc = report_markdown(res, rows, table)
    claim = doc.split("## The claim beside the measurement")[1].split("## Tuning")[0]
    for st in table:
        if st["kind"] == "pid_afc" and st["feasible"]:
            line = next(ln for ln in claim.splitlines() if ln.startswith(f"- {st['scheme']}:"))
            if st["test_limit_roads"]:
                assert "not granted" in line and "holds" not in line, line
                assert "step_12cm" in line
    league = doc.split("## League (nominal plant")[1].split("###")[0]
    assert any("step_12cm" in ln for ln in league.splitlines() if ln.startswith("|"))


def test_two_seeds_tune_differently_into_one_table_format(verdict_run):
    lg, res, rows, table = verdict_run
    assert res.seeds == [0, 1]
    pid = res.tuning["pid"]
    assert pid[0].x != pid[1].x                            # the seeds explored differently
    header = list(rows[0])
    for seed in res.seeds:
        mine = [r for r in rows if r["seed"] == seed]
        assert len(mine) == len(res.schemes) * len(lg.spec.test) * (1 + len(lg.spec.plants))
        assert all(list(r) == header for r in mine)
    # each row's score is that seed's design's: the two seeds' pid rows differ
    a = [r["score"] for r in rows if r["scheme"] == "pid" and r["seed"] == 0]
    b = [r["score"] for r in rows if r["scheme"] == "pid" and r["seed"] == 1]
    assert a != b
    # an untuned scheme runs once: its rows are the same under both seeds
    p0 = [r["body_acc_rms"] for r in rows if r["scheme"] == "passive" and r["seed"] == 0]
    p1 = [r["body_acc_rms"] for r in rows if r["scheme"] == "passive" and r["seed"] == 1]
    assert p0 == p1


def test_a_gain_at_its_bound_is_reported(verdict_run):
    lg, res, rows, table = verdict_run
    tu = res.tuning["pid"][1]
    e = tu.evaluations[tu.best]
    saved = list(e["x"])
    try:
        e["x"][0] = 0.995                                     # kp at 99.5 % of its (log) interval
        summ = tuning_summary(res)
        assert summ["pid"]["at_bounds"] == {1: [f"kp = {lg.spec.schemes[2].tune[0].value(0.995):.4g} "
                                                f"(high bound {lg.spec.schemes[2].tune[0].high:g})"]}
        doc = report_markdown(res, rows, table)
        line = next(ln for ln in doc.split("## Tuning")[1].splitlines() if ln.startswith("| pid |"))
        assert "seed 1: kp = " in line and "high bound 100000" in line
    finally:
        e["x"][:] = saved


# ---- the rules on cases with a known answer ---------------------------------------------------

def test_charged_and_limit_excess():
    assert stats.limit_excess({"a": 1.0, "b": 3.0}, {"a": 2.0, "b": 2.0}) == pytest.approx(0.5)
    assert stats.limit_excess({"a": 1.0}, {"a": 2.0}) == 0.0
    assert stats.charged(0.4, 0.5) == pytest.approx(0.6)


def test_the_bootstrap_interval_covers_a_known_shift_and_ties_equal_schemes():
    rng = np.random.default_rng(0)
    a = rng.normal(0.5, 0.05, size=(9, 3))
    d, lo, hi = stats.bootstrap(a, a, np.random.default_rng(1))
    assert d == 0.0 and lo < 0.0 < hi                          # a scheme against itself: tied
    one_seed = a[:, :1]
    assert stats.bootstrap(one_seed, one_seed, np.random.default_rng(1)) == (0.0, 0.0, 0.0)   # paired roads
    b = a + 0.2
    d, lo, hi = stats.bootstrap(b, a, np.random.default_rng(1))
    assert d == pytest.approx(0.2, abs=1e-12) and lo > 0.0       # a clear shift: not tied
    noisy = a + rng.normal(0.0, 0.3, size=a.shape)
    d, lo, hi = stats.bootstrap(noisy, a, np.random.default_rng(1))
    assert lo < d < hi
    # the same generator seed gives the same interval (the league's are reproducible)
    assert stats.bootstrap(noisy, a, np.random.default_rng(7)) == stats.bootstrap(noisy, a, np.random.default_rng(7))


def test_the_bootstrap_covers_at_its_level_and_still_separates_a_real_difference():
    """200 synthetic leagues of 9 roads x 3 seeds (a road effect both schemes share, seed-to-seed noise
    0.3 per road): the 95 % interval covers the true difference in at least 95 % of them (the
    seed resampling of 3 seeds makes it conservative, stats' docstring), and a difference of 0.4
    (about 2.4 standard deviations of the statistic's difference) is not called a tie in most."""
    rng = np.random.default_rng(3)
    for shift, covered_at_least, separated_at_least in ((0.1, 190, None), (0.4, 190, 120)):
        covered = separated = 0
        for _ in range(200):
            road = rng.normal(0.0, 1.0, size=(9, 1))
            a = shift + road + rng.normal(0, 0.3, size=(9, 3))
            b = road + rng.normal(0, 0.3, size=(9, 3))
            _, lo, hi = stats.bootstrap(a, b, rng, n=500)
            covered += lo <= shift <= hi
            separated += lo > 0.0
        assert covered >= covered_at_least
        if separated_at_least is not None:
            assert separated >= separated_at_least


def test_convergence_rule():
    flat = [1.0] * 25 + [0.9] * 15                              # last improvement before 75 %: converged
    late = [1.0] * 35 + [0.8] * 5                               # moved 20 % in the last quarter
    assert stats.convergence([flat, flat])["converged"]
    c = stats.convergence([flat, late])
    assert not c["converged"] and c["late_improvement"] == pytest.approx(0.25)
    assert c["spread"] == pytest.approx((0.9 - 0.8) / 0.85)
    assert not stats.convergence([[math.nan] * 40])["converged"]   # never feasible


def test_at_bounds_in_the_optimisers_coordinate():
    from afc_mujoco.studies.league.config import Gain, Scheme
    s = Scheme(name="pid", controller={"kind": "pid"},
               tune=[Gain(key="kp", low=10.0, high=1e5, scale="log"), Gain(key="kd", low=0.0, high=1.0)])
    assert stats.at_bounds(s, [0.5, 0.5]) == []
    assert stats.at_bounds(s, [0.019, 0.981]) == ["kp = 11.91 (low bound 10)", "kd = 0.981 (high bound 1)"]


# ---- designed on the model, tuned on the rig -------------------------------------------------

MODEL_LQR = """
[[schemes]]
name = "lqr4"
controller = { kind = "lqr", force_scale = 2000.0 }
tune = [{ key = "acc_scale", low = 0.05, high = 20.0, scale = "log" },
        { key = "disp_scale", low = 0.002, high = 1.0, scale = "log" },
        { key = "travel_scale", low = 0.003, high = 1.0, scale = "log" },
        { key = "tyre_scale", low = 0.0005, high = 0.2, scale = "log" }]
model_design = true
model_margin = 0.8
"""


@pytest.mark.slow
def test_a_model_design_starts_every_seed_and_is_reported_on_its_own(tmp_path):
    path = tmp_path / "suite.toml"
    path.write_text(CI.read_text() + MODEL_LQR)
    lg = load_league(path, ["tuning.generations=0"])
    res = run_league(lg, "serial")
    d = res.model_designs["lqr4"]
    names = [s.name for s in res.schemes]
    assert names[names.index("lqr4") + 1] == "lqr4_model"            # reported beside its scheme
    model = res.schemes[names.index("lqr4_model")]
    assert not model.tune and all(model.controller[k] == v for k, v in d.gains.items())
    for tu in res.tuning["lqr4"]:                                     # every seed starts from it
        assert tu.evaluations[0]["x"] == d.u
        assert tu.evaluations[0]["gains"] == pytest.approx(d.gains, rel=1e-12)
    # the model design met the limits x 0.8 on the linear model
    assert d.feasible and all(v <= 0 for v in d.model_constraints.values())
    rows = league_rows(res)
    assert {r["design"] for r in rows if r["scheme"] == "lqr4_model"} == {"model"}
    doc = report_markdown(res, rows, standings(res, rows))
    assert "### Designed on the model, tuned on the rig" in doc and "| lqr4 |" in doc.split("### Designed")[1]
    # a seed's tuning never ends worse on the training roads than the design it started from
    for tu in res.tuning["lqr4"]:
        if tu.evaluations[0]["ok"] and tu.evaluations[0]["violation"] <= 0:
            assert tu.evaluations[tu.best]["objective"] <= tu.evaluations[0]["objective"]
