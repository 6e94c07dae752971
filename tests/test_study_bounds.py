"""Issue 28, bounds and overlap: the league's train/test overlap check on the roads as generated,
every study size bounded with its limit named, and the response command's settings checked
against the trace (Nyquist, run length, road travel) with divergence reported as exit 3."""

import textwrap
from pathlib import Path

import pytest

from afc_mujoco.cli import main
from afc_mujoco.errors import ScenarioError

ROOT = Path(__file__).resolve().parents[1]
LEAGUES = ROOT / "scenarios" / "league"
CI = LEAGUES / "ci.toml"
IDENTIFY = ROOT / "scenarios" / "studies" / "ch4_identify_utm_rig_150kg.toml"
MOGA = ROOT / "scenarios" / "studies" / "moga_pid_afc_bump_utm_rig.toml"
SEED = ROOT / "scenarios" / "seed" / "ch7_fig11_sine_1p5hz_3p5cm_alleyne_hedrick.toml"


def _error_lines(capsys) -> list[str]:
    err = capsys.readouterr().err.strip().splitlines()
    assert err and all(line.startswith("error: ") for line in err), err
    return err


# ---- 1. the league's train/test overlap: the roads as generated ------------------------------

ISO_C_101 = 'test.0.road={kind = "iso8608", road_class = "C", speed = 15.0, seed = 101}'


def test_a_test_road_with_its_own_seed_is_the_training_road(tmp_path, capsys):
    """The reported bypass: the training road's seed given in the road table, not the entry."""
    out = tmp_path / "out"
    assert main(["league", str(CI), "--out", str(out), "--quiet", "--executor", "serial",
                 "--set", ISO_C_101]) == 2
    err = _error_lines(capsys)
    assert len(err) == 1, err
    assert "test.0 (sine_1p5hz_3p5cm)" in err[0] and "train.0 (iso_c_15ms)" in err[0], err
    assert "the same iso8608 road (seed 101)" in err[0] and "must not overlap" in err[0]
    assert not out.exists()


OVERLAPS = {
    "entry seed": ['test.0.road={kind = "iso8608", road_class = "C", speed = 15.0}', "test.0.seed=101"],
    # a shorter run drives the first part of the same road; defaults spelled out change nothing
    "prefix, defaults spelled out": [
        'test.0.road={kind = "iso8608", road_class = "C", speed = 15.0, seed = 101, ramp_time = 1.0, '
        'length = 4000.0, n_max = 2.83}', "test.0.duration=0.7"],
    "longer run": [ISO_C_101, "test.0.duration=3.0"],
    # another kind, another spelling: the same profile over the time both run
    "same profile, another kind": [
        'train.0.road={kind = "bump", height = 0.03, start = 0.3, rise_time = 0.05, plateau = 0.4, fall_time = 0.05}',
        'test.0.road={kind = "three_bumps", heights = [0.03], start = 0.3, rise_time = 0.05, plateau = 0.4}'],
}


@pytest.mark.parametrize("sets", OVERLAPS.values(), ids=OVERLAPS.keys())
def test_the_same_road_however_spelled_is_refused(sets):
    from afc_mujoco.studies.league.config import load_league
    with pytest.raises(ScenarioError) as exc:
        load_league(CI, sets)
    msgs = [m for m in exc.value.messages if "must not overlap" in m]
    assert len(msgs) == 1, exc.value.messages
    assert "test.0 (sine_1p5hz_3p5cm)" in msgs[0] and "train.0 (iso_c_15ms)" in msgs[0]


DISTINCT = {
    "another seed": ['test.0.road={kind = "iso8608", road_class = "C", speed = 15.0, seed = 102}'],
    "another speed": ['test.0.road={kind = "iso8608", road_class = "C", speed = 10.0, seed = 101}'],
    "another entry seed": ['test.0.road={kind = "iso8608", road_class = "C", speed = 15.0}', "test.0.seed=7"],
}


@pytest.mark.parametrize("sets", DISTINCT.values(), ids=DISTINCT.keys())
def test_another_road_is_not_an_overlap(sets):
    from afc_mujoco.studies.league.config import load_league
    lg = load_league(CI, sets)
    assert lg.spec.test[0].road["kind"] == "iso8608"


def test_a_road_that_is_zero_over_the_common_time_is_not_an_overlap():
    """Two different roads agree where both are still zero: not the same road."""
    from afc_mujoco.roads import make_road
    from afc_mujoco.studies.league.config import DrivenRoad, same_road
    a = DrivenRoad(make_road("bump", {"start": 1.0}), 0.5, 1e-3)
    b = DrivenRoad(make_road("step", {"start": 1.0}), 2.0, 1e-3)
    assert same_road(a, b) is None
    c = DrivenRoad(make_road("step", {"start": 1.0, "height": 0.04, "rise_time": 0.05}), 2.0, 1e-3)
    d = DrivenRoad(make_road("bump", {"start": 1.0, "height": 0.04, "rise_time": 0.05, "plateau": 1.5}), 2.0, 1e-3)
    assert same_road(c, d) == "the same profile over the first 2 s"   # the bump falls after 2.55 s


# ---- 2. study sizes bounded, the limit named ------------------------------------------------

def test_league_budget_is_bounded(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["league", str(CI), "--out", str(out), "--quiet", "--executor", "serial",
                 "--set", "tuning.population=100000", "--set", "tuning.generations=99999"]) == 2
    err = _error_lines(capsys)
    assert len(err) == 1
    assert "tuning: population × (generations + 1) = 1e10 evaluations per scheme; at most 1e5" in err[0]
    assert not out.exists()


@pytest.mark.parametrize("sets, text", [
    (["tuning.population=5000", "tuning.generations=0"],
     "tuning: population = 5000 individuals per generation; at most 1000"),
    (["schemes.1.tune=[" + ", ".join(['{key = "b_sky", low = 1.0, high = 2.0}'] * 101) + "]"],
     "schemes.1.tune: List should have at most 100 items"),
])
def test_league_sizes_are_bounded(sets, text):
    from afc_mujoco.studies.league.config import load_league
    with pytest.raises(ScenarioError) as exc:
        load_league(CI, sets)
    assert len(exc.value.messages) == 1 and text in exc.value.messages[0], exc.value.messages


def test_league_total_simulations_are_bounded():
    from pydantic import ValidationError
    from afc_mujoco.studies.league.config import LeagueSuite
    from afc_mujoco.tomlio import read_toml
    raw = read_toml(CI)
    raw["tuning"].update(population=1000, generations=99)          # 1e5 evaluations per scheme: allowed
    assert LeagueSuite.model_validate(raw).simulations <= 1_000_000
    raw["train"] = [dict(raw["train"][0], name=f"train{i}") for i in range(3)]
    with pytest.raises(ValidationError) as exc:
        LeagueSuite.model_validate(raw)
    assert ("4 tuned schemes × 2 seeds × 100000 evaluations × 3 training roads + every design × 2 test roads "
            "× 2 plants = 2.4e6 simulations; at most 1e6") in str(exc.value)


def test_identify_sizes_are_bounded(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["identify", str(IDENTIFY), "--out", str(out), "--quiet", "--set", "network.hidden=100000000"]) == 2
    err = _error_lines(capsys)
    assert len(err) == 1 and "network.hidden: Input should be less than or equal to 1000" in err[0], err
    assert main(["identify", str(IDENTIFY), "--out", str(out), "--quiet",
                 "--set", "training.evaluations=100000000"]) == 2
    err = _error_lines(capsys)
    assert len(err) == 1 and "training.evaluations: Input should be less than or equal to 1000000" in err[0], err
    assert not out.exists()


@pytest.mark.parametrize("sets, text", [
    (["pso.n_particles=100000"], "pso.n_particles: Input should be less than or equal to 10000"),
    (["training.seeds=[" + ", ".join(str(i) for i in range(101)) + "]"],
     "training.seeds: List should have at most 100 items"),
    (["training.evaluations=1000000", "training.seeds=[" + ", ".join(str(i) for i in range(20)) + "]"],
     "training: evaluations × len(seeds) = 2e7 loss evaluations per method; at most 1e7"),
    (["network.hidden=1000"],   # 50 particles × 1000 neurons × 1400 pairs
     "pso.n_particles × network.hidden × training pairs (data.roads at data.sample_time) = 50 × 1000 × 1400 = "
     "7e7 activations; at most 2.5e7"),
])
def test_identify_memory_is_bounded(sets, text):
    from afc_mujoco.studies.identify.config import load_identify_study
    with pytest.raises(ScenarioError) as exc:
        load_identify_study(IDENTIFY, sets)
    assert len(exc.value.messages) == 1 and text in exc.value.messages[0], exc.value.messages


def test_optimise_population_is_bounded(tmp_path, capsys):
    """1e5 evaluations are allowed, but not as one generation of 50 000 (population² distances)."""
    out = tmp_path / "out"
    assert main(["optimise", str(MOGA), "--out", str(out), "--quiet",
                 "--set", "population=50000", "--set", "generations=1"]) == 2
    err = _error_lines(capsys)
    assert len(err) == 1 and "population = 50000 individuals per generation; at most 1000" in err[0], err
    assert not out.exists()


def test_a_sweep_range_whose_count_overflows_is_refused(tmp_path, capsys):
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'name = "s"\nscenario = "{SEED}"\n[grid]\n'
                     '"rig.sprung_mass" = {start = 0.0, stop = 1.0, step = 1e-320}\n')
    assert main(["sweep", str(sweep), "--dry-run"]) == 2
    err = _error_lines(capsys)
    assert len(err) == 1 and 'grid."rig.sprung_mass": (stop - start) / step' in err[0], err
    assert "at most 100000 cases in one sweep" in err[0] and "Value error" not in err[0]


def test_the_shipped_studies_are_far_within_the_limits():
    """Every limit leaves a real study room: the shipped ones use at most 1/10 of any."""
    from afc_mujoco.studies import common
    from afc_mujoco.studies.identify import config as ident
    from afc_mujoco.studies.common import read_study
    from afc_mujoco.studies.league.config import MAX_ROADS, MAX_SCHEMES, MAX_SIMULATIONS, LeagueSuite
    from afc_mujoco.studies.optimise.config import load_optimise_study
    for path in sorted(LEAGUES.glob("*.toml")):
        spec = read_study(path, None, LeagueSuite)
        assert spec.tuning.budget * 10 <= common.MAX_EVALUATIONS, path
        assert spec.tuning.population * 10 <= common.MAX_POPULATION, path
        assert spec.simulations * 10 <= MAX_SIMULATIONS, path
        assert max(len(spec.train), len(spec.test), len(spec.schemes)) * 5 <= min(MAX_ROADS, MAX_SCHEMES), path
    st = load_optimise_study(MOGA).spec
    assert st.population * (st.generations + 1) * 10 <= common.MAX_EVALUATIONS
    study = ident.load_identify_study(IDENTIFY)
    assert study.network.hidden * 10 <= ident.MAX_HIDDEN
    assert study.training.evaluations * 10 <= ident.MAX_TRAINING_EVALUATIONS
    assert study.training.evaluations * len(study.training.seeds) * 10 <= ident.MAX_CURVE_POINTS
    assert study.pso.n_particles * study.network.hidden * 1400 * 10 <= ident.MAX_ACTIVATIONS


@pytest.mark.slow
@pytest.mark.parametrize("name", ["default", "half_car", "ci", "half_car_ci"])
def test_the_shipped_leagues_have_no_overlap(name):
    from afc_mujoco.studies.league.config import load_league
    assert load_league(LEAGUES / f"{name}.toml").spec.test


# ---- 3-5. the response command ----------------------------------------------------------------

PASSIVE = textwrap.dedent("""
    name = "resp"
    duration = 1.0
    [road]
    kind = "sine"
    amplitude = 0.001
    [actuator]
    kind = "ideal"
    [[controllers]]
    kind = "passive"
    """)


@pytest.fixture
def passive(tmp_path):
    path = tmp_path / "resp.toml"
    path.write_text(PASSIVE)
    return path


@pytest.mark.parametrize("args, text", [
    (["--f-max", "600"], "--f-max: 600 Hz is not below the Nyquist limit of the trace, 500 Hz"),
    (["--f-max", "499.99"], "--f-max: 499.99 Hz rounds to a line at 500 Hz on the 1 / --period grid, not below the "
                            "Nyquist limit of the trace, 500 Hz"),
    (["--set", "sim.control_timestep=0.01", "--f-max", "60"], "Nyquist limit of the trace, 50 Hz"),
    (["--f-min", "0.05"], "--f-min: 0.05 Hz is below the line spacing 1 / --period = 0.1 Hz"),
    (["--f-min", "1", "--f-max", "1.04"], "--f-min, --f-max: only one line of the 1 / --period = 0.1 Hz grid"),
    (["--period", "2.0005"], "--period: 2.0005 s is not a whole number of trace samples"),
    (["--period", "1e9"], "--period, --periods: settle + periods × period = 10 + 3 × 1e+09 s is 3e+12 control steps "
                          "of 0.001 s; at most 2e+07 per run"),
    (["--velocity", "20"], "--velocity: 20 m/s per line drives the road to"),
    (["--lines", "100000000"], "--lines: must be a whole number >= 2 and <= 1000, got 100000000"),
    (["--f-min", "5", "--f-max", "1"], "--f-max: must be above --f-min = 5 Hz, got 1 Hz"),
    (["--velocity", "nan"], "--velocity: must be a finite number > 0, got nan"),
    (["--periods", "1"], "--periods: must be a whole number >= 2, got 1"),
])
def test_response_settings_are_checked_before_anything_runs(tmp_path, capsys, passive, args, text):
    out = tmp_path / "out"
    assert main(["response", str(passive), "--out", str(out)] + args) == 2
    err = _error_lines(capsys)
    assert len(err) == 1, err
    assert text in err[0], err
    assert "ResponseSettings(" not in err[0]          # the option named, not the settings object
    assert not out.exists()


def test_a_response_setting_error_is_one_line_naming_the_option():
    from afc_mujoco.response import ResponseSettings
    with pytest.raises(ValueError) as exc:
        ResponseSettings(f_min=5.0, f_max=1.0)
    assert str(exc.value) == "--f-max: must be above --f-min = 5 Hz, got 1 Hz"
    with pytest.raises(ValueError, match=r"^ramp: must be <= settle = 1 s, got 2 s$"):
        ResponseSettings(settle=1.0, ramp=2.0)


def test_a_diverged_response_run_exits_3_naming_run_and_time(tmp_path, capsys, passive):
    out = tmp_path / "out"
    code = main(["response", str(passive), "--out", str(out), "--period", "1", "--periods", "2", "--f-min", "1",
                 "--set", "sim.divergence_limit=0.0005"])
    err = _error_lines(capsys)
    assert code == 3, err
    assert len(err) == 1 and "run 'passive': the response run diverged in the control step from t = " in err[0], err
    assert "Traceback" not in err[0] and not out.exists()


def test_measure_run_raises_simulation_error(make_scenario):
    from afc_mujoco.response import ResponseSettings, measure_run
    from afc_mujoco.simulation import SimulationError
    sc = make_scenario(road={"kind": "sine", "amplitude": 0.001}, sim={"divergence_limit": 0.0005})
    with pytest.raises(SimulationError, match=r"run 'passive': the response run diverged .* t = \d"):
        measure_run(sc, "passive", ResponseSettings(f_min=1.0, period=1.0, n_periods=2, settle=2.0, ramp=1.0))
    with pytest.raises(ScenarioError, match="--f-max: 600 Hz is not below the Nyquist limit"):
        measure_run(sc, "passive", ResponseSettings(f_max=600.0))
