"""Issue 24, items 2 and 3: one path rule for every file argument, one executor flag for every
study, and one sign convention (change vs passive [%], negative = better) in every comparison file.
"""

import csv
import io
import json
import os
from pathlib import Path

import pytest

from afc_mujoco import assets
from afc_mujoco.cli import main
from afc_mujoco.metrics import CHANGE_CONVENTION, change_column, change_pct

ROOT = assets.scenarios_dir()


# ---- one path rule ---------------------------------------------------------------------------

def _forms(folder: str, stem: str, cwd: Path) -> list[str]:
    """Every form the README uses for one shipped file, as seen from working directory ``cwd``."""
    path = ROOT / folder / f"{stem}.toml"
    return [f"scenarios/{folder}/{stem}.toml", f"scenarios/{folder}/{stem}", f"{folder}/{stem}.toml",
            f"{folder}/{stem}", stem, str(path), os.path.relpath(path, cwd)]


#: command, shipped folder, file: each command's file argument by every form.
FILES = [("sweep", "sweeps", "payload"), ("league", "league", "ci"),
         ("optimise", "studies", "moga_pid_afc_bump_utm_rig"), ("identify", "studies", "ch4_identify_utm_rig_150kg"),
         ("response", "seed", "ch7_fig11_sine_1p5hz_3p5cm_utm_rig"),
         ("train-fnafc", "seed", "ch3_fnafc_training_data"), ("tune-force", "seed", "ch5_force_tracking_hydraulic"),
         ("run", "seed", "ch5_force_tracking_hydraulic"), ("validate", "examples", "passive_step")]


@pytest.mark.parametrize("command, folder, stem", FILES, ids=[f[0] for f in FILES])
def test_every_readme_form_finds_the_file_from_another_working_directory(tmp_path, monkeypatch, capsys,
                                                                          command, folder, stem):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "blocker").write_text("")   # --out under a file: refused once the file is read, nothing runs
    out = "blocker/x.json" if command in ("train-fnafc", "tune-force") else "blocker/x"
    for form in _forms(folder, stem, tmp_path):
        extra = {"sweep": ["--dry-run"], "validate": []}.get(command, ["--out", out])
        code = main([command, form, *extra])
        err = capsys.readouterr().err
        assert "file not found" not in err, (form, err)
        if command in ("sweep", "validate"):
            assert code == 0, (form, err)
        else:   # the file was found and read: the refusal is the --out one
            assert code == 2 and "blocker is a file, not a folder" in err, (form, err)


@pytest.mark.parametrize("command", ["sweep", "league", "optimise", "identify", "run", "validate", "response"])
def test_a_missing_file_is_one_line_naming_it(tmp_path, monkeypatch, capsys, command):
    monkeypatch.chdir(tmp_path)
    assert main([command, "league/nothere"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "file not found" in err[0] and "league/nothere" in err[0], err


def test_a_file_in_the_working_directory_comes_before_a_shipped_one(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "league").mkdir()
    (tmp_path / "league" / "ci.toml").write_text('name = "mine"\n')
    assert main(["league", "league/ci.toml", "--out", "o"]) == 2   # the local (incomplete) file is the one read
    err = capsys.readouterr().err
    assert "league/ci.toml" in err and str(ROOT) not in err, err


# ---- one executor flag -----------------------------------------------------------------------

def _parse(argv):
    from afc_mujoco.cli import _parser
    return _parser(argv[0]).parse_args(argv)


@pytest.mark.parametrize("command", ["sweep", "league", "optimise"])
def test_every_parallel_study_takes_executor_and_defaults_to_serial(command):
    from afc_mujoco.studies.executors import executor_spec
    args = _parse([command, "x.toml"])
    assert args.executor is None and executor_spec(args) == "serial"
    assert executor_spec(_parse([command, "x.toml", "--executor", "process:2"])) == "process:2"


def test_workers_is_a_deprecated_alias_of_process_n(capsys):
    from afc_mujoco.studies.executors import executor_spec
    assert executor_spec(_parse(["optimise", "x.toml", "--workers", "2"])) == "process:2"
    assert capsys.readouterr().err.strip() == "note: --workers is deprecated; use --executor process:2"
    assert executor_spec(_parse(["optimise", "x.toml", "--workers", "1"])) == "serial"


def test_workers_and_executor_together_are_refused(capsys):
    assert main(["optimise", "studies/moga_pid_afc_bump_utm_rig", "--workers", "2", "--executor", "serial"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--workers 2" in err[0] and "--executor serial" in err[0], err


def test_an_unknown_executor_is_one_line_naming_the_argument(tmp_path, capsys):
    assert main(["optimise", "studies/moga_pid_afc_bump_utm_rig", "--executor", "gpu", "--out",
                 str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --executor 'gpu': unknown"), err


def test_identify_has_no_parallel_work_and_refuses_executor(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["identify", "studies/ch4_identify_utm_rig_150kg", "--executor", "serial"])
    assert exc.value.code == 2 and "unrecognized arguments: --executor serial" in capsys.readouterr().err


def test_a_study_prints_which_executor_ran(tmp_path, capsys):
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'name = "s"\nscenario = "{ROOT / "examples" / "passive_step.toml"}"\n'
                     '[grid]\n"rig.sprung_mass" = [290.0]\n[plot]\nx = "rig.sprung_mass"\nmetric = "body_acc_rms"\n')
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "o"), "--set", "duration=0.3", "--no-progress"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err.count("note: executor serial") == 1, err


# ---- one sign convention ---------------------------------------------------------------------

SCENARIO = """
name = "conv"
duration = 1.0
[sim]
timestep = 0.001
control_timestep = 0.001
[rig]
param_set = "alleyne_hedrick"
[actuator]
kind = "ideal"
[road]
kind = "sine"
amplitude = 0.035
frequency = 1.5
ramp_time = 0.5
[[controllers]]
kind = "passive"
[[controllers]]
kind = "skyhook"
"""

LEAGUE = """
name = "conv_league"
description = "sign convention"
seed = 0
[base]
sim = { timestep = 0.001, control_timestep = 0.001 }
rig = { param_set = "alleyne_hedrick" }
actuator = { kind = "ideal" }
[tuning]
method = "ga"
population = 4
generations = 1
objective = { body_acc_rms = 1.0 }
[[train]]
name = "bump"
duration = 1.0
road = { kind = "bump", height = 0.04, start = 0.3, rise_time = 0.05, plateau = 0.3, fall_time = 0.05 }
[[test]]
name = "sine_test"
duration = 1.0
road = { kind = "sine", amplitude = 0.035, frequency = 1.5, ramp_time = 0.5 }
[[schemes]]
name = "passive"
controller = { kind = "passive" }
[[schemes]]
name = "skyhook"
controller = { kind = "skyhook" }
"""

SWEEP = """
name = "conv_sweep"
scenario = "conv.toml"
[grid]
"rig.sprung_mass" = [290.0]
[plot]
x = "rig.sprung_mass"
metric = "body_acc_wk_rms"
"""


def _csv(path):
    rows = list(csv.reader(io.StringIO(Path(path).read_text())))
    return [dict(zip(rows[0], r)) for r in rows[1:]]


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("conv")
    (tmp / "conv.toml").write_text(SCENARIO)
    (tmp / "sweep.toml").write_text(SWEEP)
    (tmp / "league.toml").write_text(LEAGUE)
    import contextlib
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["run", str(tmp / "conv.toml"), "--out", str(tmp / "run"), "--no-record"]) == 0
    terminal = buf.getvalue()
    assert main(["sweep", str(tmp / "sweep.toml"), "--out", str(tmp / "sweep"), "--no-progress"]) == 0
    assert main(["league", str(tmp / "league.toml"), "--out", str(tmp / "league"), "--quiet"]) == 0
    return tmp, terminal


def test_every_comparison_file_carries_the_same_sign(folders):
    tmp, terminal = folders
    doc = json.loads((tmp / "run" / "metrics.json").read_text())
    m = {k: r["metrics"] for k, r in doc["runs"].items()}
    key = "body_acc_wk_rms"
    improvement = change_pct(m["skyhook"][key], m["passive"][key])
    assert improvement is not None and improvement < 0   # skyhook is more comfortable: negative
    col = change_column(key, "passive")

    # the terminal: the "vs passive" column of the skyhook row
    row = next(line for line in terminal.splitlines() if line.startswith("skyhook"))
    assert f"{improvement:+.1f}" in row.split(), (row, improvement)
    assert "negative = better" in terminal
    # comparison.csv and .md
    by_run = {r["run"]: r for r in _csv(tmp / "run" / "comparison.csv")}
    assert float(by_run["skyhook"][col]) == pytest.approx(improvement, rel=1e-5)
    md = (tmp / "run" / "comparison.md").read_text()
    md_row = next(line for line in md.splitlines() if line.startswith("| skyhook |"))
    head = next(line for line in md.splitlines() if line.startswith("| run |"))
    cells = dict(zip([c.strip() for c in head.split("|")], [c.strip() for c in md_row.split("|")]))
    assert cells[f"{key} vs passive [%]"] == f"{improvement:+.1f}"
    assert CHANGE_CONVENTION in md.replace("Change", "change")
    # metrics.json: the change, under its own name, no "reductions"
    assert "reductions" not in doc
    assert doc["changes"]["vs_passive"]["change_pct"]["skyhook"][key] == pytest.approx(improvement, rel=1e-12)
    # a sweep of the same scenario: results.csv
    sweep = {r["run"]: r for r in _csv(tmp / "sweep" / "results.csv")}
    assert float(sweep["skyhook"][col]) == pytest.approx(improvement, rel=1e-9)
    assert not any("reduction" in c for c in sweep["skyhook"])
    assert (tmp / "sweep" / f"{key}_change_vs_passive.png").is_file()
    assert "negative = better" in (tmp / "sweep" / "summary.md").read_text()
    # the league on the same road: league.csv
    league = {r["scheme"]: r for r in _csv(tmp / "league" / "league.csv")}
    lg = float(league["skyhook"][change_column("body_acc_rms", "passive")])
    body = change_pct(m["skyhook"]["body_acc_rms"], m["passive"]["body_acc_rms"])
    assert lg < 0 and body < 0 and lg == pytest.approx(body, rel=1e-6)
    assert not any("red_vs" in c for c in league["skyhook"])
    report = (tmp / "league" / "report.md").read_text()
    assert "negative = better" in report and f"{lg:+.1f} %" in report


def test_the_wk_comfort_value_leads_comparison_md_and_csv(folders):
    tmp, terminal = folders
    head = (tmp / "run" / "comparison.csv").read_text().splitlines()[0].split(",")
    assert head[:2] == ["run", "body_acc_wk_rms"] and change_column("body_acc_wk_rms", "passive") in head
    md = (tmp / "run" / "comparison.md").read_text()
    assert md.startswith("| run | body_acc_wk_rms [m/s²] |") and "body_acc_wk_rms vs passive [%]" in md


def test_the_run_line_says_wall_clock_time(folders):
    _, terminal = folders
    last = " ".join(terminal.split("\n\n")[-1].split())
    assert "s of wall-clock time" in last and "simulated work" not in last, last
