"""The league: every scheme tuned under one budget on training roads, evaluated on test roads
and plant changes.  Runs on the shipped CI suite (ideal strut, 1.5 s roads, 8 evaluations)."""

import tomllib

import pytest

from afc_mujoco import assets
from afc_mujoco.cli import main
from afc_mujoco.scenario import load_scenario
from afc_mujoco.studies.league import load_league, run_league, standings, league_rows, write_league_outputs
from afc_mujoco.studies.league import run as league_run

CI = assets.scenarios_dir() / "league" / "ci.toml"
DEFAULT = assets.scenarios_dir() / "league" / "default.toml"

CRIPPLED = """
[[schemes]]
name = "pid_crippled"
controller = { kind = "pid" }
tune = [{ key = "kp", low = 1.0e-6, high = 2.0e-6 }, { key = "kd", low = 1.0e-6, high = 2.0e-6 }]
"""


def _suite(tmp_path, extra: str = "", name: str = "suite.toml"):
    path = tmp_path / name
    path.write_text(CI.read_text() + extra)
    return path


def _files(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def ci_run(tmp_path_factory):
    """The CI suite plus a crippled scheme, serial, every task it submitted recorded."""
    tmp = tmp_path_factory.mktemp("league")
    tasks = []
    real = league_run.evaluate_cases

    def recording(chunk):
        tasks.extend(chunk)
        return real(chunk)

    lg = load_league(_suite(tmp, CRIPPLED))
    league_run.evaluate_cases = recording
    try:
        res = run_league(lg, "serial")
    finally:
        league_run.evaluate_cases = real
    return lg, res, tasks


@pytest.mark.slow
def test_the_optimiser_sees_only_training_roads(ci_run):
    lg, res, tasks = ci_run
    train = {r.name: r.road for r in lg.spec.train}
    test = {r.name: r.road for r in lg.spec.test}
    tuning = [t for t in tasks if t.phase in ("reference", "tuning")]
    assert len([t for t in tuning if t.phase == "tuning"]) == \
        (len(lg.spec.schemes) - 1) * lg.spec.tuning.budget * lg.spec.tuning.seeds
    for t in tuning:
        assert t.road in train and t.raw["road"] == train[t.road]
        assert t.raw["road"] not in test.values()
    assert res.tuning_roads == list(train.values())
    assert {t.road for t in tasks if t.phase == "test"} == set(test)


def test_every_tuned_scheme_gets_the_same_budget_under_every_seed(ci_run):
    lg, res, _ = ci_run
    assert lg.spec.tuning.seeds == 2 and res.seeds == [lg.spec.seed, lg.spec.seed + 1]
    for s in lg.spec.schemes:
        assert [t.seed for t in res.tuning[s.name]] == res.seeds
        for tu in res.tuning[s.name]:
            assert len(tu.evaluations) == (lg.spec.tuning.budget if s.tune else 0)


def test_a_crippled_scheme_ranks_last(ci_run):
    lg, res, _ = ci_run
    table = {st["scheme"]: st for st in standings(res, league_rows(res))}
    ranked = [n for n, st in table.items() if "rank" in st]
    assert "passive" not in ranked
    worst = max(ranked, key=lambda n: table[n]["rank"])
    assert worst == "pid_crippled" or not table["pid_crippled"]["feasible"]
    assert table["pid_crippled"]["score"] > 0.99        # no better than passive


def test_the_chosen_gains_reproduce_and_the_tuned_files_run(ci_run, tmp_path):
    lg, res, _ = ci_run
    for name, tus in res.tuning.items():
        for tu in tus:
            if tu.best is not None:
                assert res.train_check[(name, tu.seed)]["objective"] == tu.evaluations[tu.best]["objective"]
    write_league_outputs(res, tmp_path)
    doc = (tmp_path / "report.md").read_text()
    assert "## League" in doc and "The claim beside the measurement" in doc
    sc = load_scenario(tmp_path / "tuned" / "pid.toml")
    median = {st["scheme"]: st for st in standings(res, league_rows(res))}["pid"]["median_seed"]
    assert sc.controllers[1].kp == res.tuning["pid"][res.seeds.index(median)].gains["kp"]
    assert f"seed {median}: the median of 2 seed(s)" in (tmp_path / "tuned" / "pid.toml").read_text()


@pytest.mark.slow
def test_the_ci_suite_runs_end_to_end_from_the_command_line(tmp_path, capsys):
    assert main(["league", str(CI), "--executor", "serial", "--out", str(tmp_path), "--quiet"]) == 0
    files = _files(tmp_path)
    assert {"league.csv", "league.png", "report.md", "manifest.json", "tuned/pid.toml"} <= set(files)
    lg = load_league(CI)
    rows = files["league.csv"].decode().splitlines()
    assert len(rows) == 1 + len(lg.spec.schemes) * len(lg.spec.test) * (1 + len(lg.spec.plants)) * lg.spec.tuning.seeds
    assert rows[0].split(",")[:7] == ["scheme", "controller", "afc", "tuned", "design", "seed", "feasible"]
    assert "convergence.png" in files
    assert not list(tmp_path.rglob("*.tmp"))


@pytest.mark.slow
def test_same_suite_same_bytes_serial_and_two_processes(tmp_path):
    lg = load_league(CI)
    out = {}
    for spec in ("serial", "process:2"):
        write_league_outputs(run_league(lg, spec), tmp_path / spec.replace(":", "_"))
        out[spec] = _files(tmp_path / spec.replace(":", "_"))
    assert out["serial"].keys() == out["process:2"].keys()
    for name in out["serial"]:
        if name != "manifest.json":
            assert out["serial"][name] == out["process:2"][name], name


@pytest.mark.slow
def test_the_default_suite_validates():
    lg = load_league(DEFAULT)
    kinds = {s.kind for s in lg.spec.schemes}
    assert {"passive", "skyhook", "pid", "lqr", "hinf", "pid_afc", "skyhook_afc", "fl", "sanafc"} <= kinds
    assert set(lg.plant_overrides) == {"nominal", "payload_plus_50kg", "k_s_plus_30pct", "k_s_minus_30pct",
                                       "supply_minus_20pct"}
    with DEFAULT.open("rb") as f:
        t = tomllib.load(f)["tuning"]
    assert t["population"] * (t["generations"] + 1) == lg.spec.tuning.budget
    assert lg.spec.tuning.seeds >= 3


@pytest.mark.parametrize("suite", ["default.toml", "half_car.toml"])
def test_the_shipped_suites_test_on_independent_random_roads_with_repeated_tuning(suite):
    """Every random test road draws its own profile (a distinct seed), and the shipped suites tune
    every scheme with at least three optimiser seeds."""
    lg = load_league(assets.scenarios_dir() / "league" / suite)
    assert lg.spec.tuning.seeds >= 3
    random = [(r.road.get("seed", r.seed), r.name) for r in lg.spec.test if r.road["kind"] == "iso8608"]
    seeds = [k for k, _ in random]
    assert len(random) >= 2 and len(set(seeds)) == len(seeds), random


# ---- bad input: one line naming the key, exit 2, nothing written ---------------------------

BAD = [
    (["--set", "schemes.1.controller.kind=no_such_scheme"], "schemes.1"),
    (["--set", "schemes.2.tune.0.key=no_such_gain"], "no_such_gain"),
    (["--set", "tuning.population=0"], "tuning.population"),
    (["--set", "tuning.generations=-1"], "tuning.generations"),
    (["--set", "test.0.road={kind = \"iso8608\", road_class = \"C\", speed = 15.0}", "--set", "test.0.seed=101"],
     "must not overlap"),
    (["--set", "limits.no_such_metric=1"], "no_such_metric"),
    (["--executor", "threads:2"], "--executor"),
    (["--set", "tuning.seeds=0"], "tuning.seeds"),
    (["--set", "tuning.seeds=1.5"], "tuning.seeds"),
    (["--set", "schemes.2.tune.0.low=1e6"], "schemes.2.tune.0"),
    (["--set", "schemes.2.model_design=true"], "model_design"),
    (["--set", "schemes.1.model_margin=0.8"], "model_margin"),
]


@pytest.mark.parametrize("args, key", BAD, ids=[b[1] for b in BAD])
def test_bad_input_is_refused_naming_the_key(tmp_path, capsys, args, key):
    out = tmp_path / "out"
    assert main(["league", str(CI), "--out", str(out), "--quiet", "--executor", "serial"] + args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err and all(line.startswith("error: ") for line in err)
    assert any(key in line for line in err), err
    assert not out.exists()


@pytest.mark.slow
def test_limits_no_scheme_can_meet_are_reported_not_crashed(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["league", str(CI), "--out", str(out), "--quiet", "--executor", "serial",
                 "--set", "limits.susp_defl_peak=1e-5", "--set", "tuning.generations=0"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "limits: no scheme meets them" in err[0] and "susp_defl_peak" in err[0]
    assert not out.exists()


@pytest.mark.slow
def test_a_dask_address_that_does_not_answer_is_refused(tmp_path, capsys):
    pytest.importorskip("distributed")
    out = tmp_path / "out"
    assert main(["league", str(CI), "--out", str(out), "--quiet", "--executor", "dask://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot reach the Dask scheduler" in err[0]
    assert not out.exists()


def test_batched_cases_equal_their_single_runs(ci_run, monkeypatch):
    """evaluate_cases (the runs of a chunk stepped as one batch) gives each task's evaluate_case
    result, every metric to the bit, a failed case as failed with the same message."""
    lg, _, tasks = ci_run
    chunk = [t for t in tasks if t.phase == "tuning"][:12]
    bad = league_run.CaseTask({**chunk[0].raw, "duration": -1.0}, "bad case", chunk[0].base_dir, chunk[0].road, "tuning")
    undesignable = league_run.CaseTask({**chunk[1].raw, "name": "design_fails"}, "design fails", chunk[1].base_dir,
                                       chunk[1].road, "tuning")
    chunk += [bad, undesignable]
    from afc_mujoco import batch, simulation

    def parts(sc, *args, real=batch.run_parts, **kw):  # a design that fails (as an H-infinity one may)
        if sc.name == "design_fails":
            raise ValueError("no stabilising controller at gamma = 1")
        return real(sc, *args, **kw)
    monkeypatch.setattr(batch, "run_parts", parts)
    monkeypatch.setattr(simulation, "run_parts", parts)
    sizes, run = [], batch._Batch.run
    monkeypatch.setattr(batch._Batch, "run", lambda self: sizes.append(len(self.members)) or run(self))
    batched = league_run.evaluate_cases(chunk)
    assert sum(sizes) >= 2
    for t, b in zip(chunk, batched):
        one = league_run.evaluate_case(t)
        assert (b["status"], b["message"]) == (one["status"], one["message"]), t.source
        if one["metrics"] is not None:
            assert b["metrics"].keys() == one["metrics"].keys()
            assert all(b["metrics"][k] == one["metrics"][k] or (b["metrics"][k] != b["metrics"][k]
                                                                and one["metrics"][k] != one["metrics"][k])
                       for k in one["metrics"]), t.source
    assert batched[-2]["status"] == "failed" and batched[-1]["status"] == "failed"
    assert batched[-1]["message"] == "ValueError: no stabilising controller at gamma = 1"
