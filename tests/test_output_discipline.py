"""One output discipline for every command (run, sweep, optimise, league, identify, response,
tune-force, train-fnafc): the output is checked before anything runs (exit 2, nothing
written); a folder is replaced only when its manifest says it is a previous output of the
same command; every folder is staged and put in place whole (exit 4 naming the path on a
write error, the previous folder intact); no file is ever written through a planted link."""

from __future__ import annotations

import errno
import json
import os
import subprocess
from pathlib import Path

import pytest

from afc_mujoco.cli import main
from afc_mujoco.staging import COMMANDS, STAGING_MARK, folder_command

ROOT = Path(__file__).resolve().parent.parent
SEED = ROOT / "scenarios" / "seed"
STUDIES = ROOT / "scenarios" / "studies"

SCENARIO = """
name = "tiny"
duration = 0.3
[road]
kind = "sine"
amplitude = 0.035
frequency = 1.5
ramp_time = 0.1
[[controllers]]
kind = "passive"
[[controllers]]
kind = "pid"
"""

SWEEP = """
name = "tiny_sweep"
scenario = "tiny.toml"
[grid]
"rig.sprung_mass" = [250.0, 300.0]
"""

OPTIMISE = f"""
name = "tiny_moga"
scenario = "{(SEED / 'appA_bump_4cm_pid_afc_utm_rig.toml').as_posix()}"
run = "pid_afc"
duration = 0.3
overrides = ["road.start=0.1"]
population = 4
generations = 1
objectives = ["body_acc_rms", "susp_defl_peak"]
compare = ["passive"]
[[variables]]
key = "pid.kp"
low = 0.0
high = 4.0e4
[choice]
rule = "min"
metric = "body_acc_rms"
"""

IDENTIFY = f"""
name = "tiny_identify"
seed = 7
[data]
sample_time = 0.01
test_fraction = 0.3
[[data.roads]]
name = "sine"
scenario = "{(STUDIES / 'data' / 'ch4_sine_utm_rig_150kg.toml').as_posix()}"
overrides = ["duration=1.0"]
[pso]
n_particles = 10
[training]
seeds = [0]
evaluations = 60
budgets = [60]
[output]
figures = false
"""


def _files(tmp_path: Path) -> Path:
    (tmp_path / "tiny.toml").write_text(SCENARIO)
    (tmp_path / "sweep.toml").write_text(SWEEP)
    (tmp_path / "moga.toml").write_text(OPTIMISE)
    (tmp_path / "identify.toml").write_text(IDENTIFY)
    return tmp_path


def _train_file(tmp_path: Path) -> Path:
    """The FNAFC training scenario on the ideal strut (fast), its [force_loop] dropped."""
    text = (SEED / "ch3_fnafc_training_data.toml").read_text()
    head, rest = text.split("[force_loop]", 1)
    path = tmp_path / "train_ideal.toml"
    path.write_text(head.replace('kind = "hydraulic"', 'kind = "ideal"') + rest[rest.index("[[controllers]]"):])
    return path


#: Every command that writes a folder: its argv (given the folder of study files and --out).
FOLDER_COMMANDS = {
    "run": lambda d, out: ["run", str(d / "tiny.toml"), "--out", str(out), "--no-record"],
    "sweep": lambda d, out: ["sweep", str(d / "sweep.toml"), "--executor", "serial", "--out", str(out)],
    "optimise": lambda d, out: ["optimise", str(d / "moga.toml"), "--out", str(out), "--quiet"],
    "league": lambda d, out: ["league", str(ROOT / "scenarios" / "league" / "ci.toml"), "--executor", "serial",
                              "--out", str(out), "--quiet", "--set", "tuning.population=2",
                              "--set", "tuning.generations=0"],
    "identify": lambda d, out: ["identify", str(d / "identify.toml"), "--out", str(out), "--quiet"],
    "response": lambda d, out: ["response", str(d / "tiny.toml"), "--out", str(out), "--lines", "3",
                                "--period", "2", "--periods", "2"],
}

#: The function of each folder command that does the work: replaced by one that fails the test,
#: to show that a refused output folder is found before anything runs.
WORK = {
    "run": ("afc_mujoco.simulation", "simulate"),
    "sweep": ("afc_mujoco.studies.sweep.cli", "run_sweep"),
    "optimise": ("afc_mujoco.studies.optimise.cli", "run_optimise"),
    "league": ("afc_mujoco.studies.league.cli", "run_league"),
    "identify": ("afc_mujoco.studies.identify.cli", "run_identify"),
    "response": ("afc_mujoco.response", "frequency_responses"),
}


def test_every_folder_command_is_in_the_tables():
    assert set(FOLDER_COMMANDS) == set(WORK) == set(COMMANDS)


@pytest.fixture
def no_work(monkeypatch):
    import importlib

    def refuse(*a, **k):
        raise AssertionError("the command worked although its output was unusable")
    for module, name in WORK.values():
        monkeypatch.setattr(importlib.import_module(module), name, refuse)


def _one_error(capsys) -> str:
    err = [line for line in capsys.readouterr().err.strip().splitlines() if not line.startswith("note:")]
    assert len(err) == 1, err
    return err[0]


# ---- checked before anything runs ------------------------------------------------------

@pytest.mark.parametrize("command", sorted(FOLDER_COMMANDS))
@pytest.mark.parametrize("case,words", [
    ("file", "is a file"), ("foreign", "is not"), ("other_command", "holds the output of"),
    ("read_only", "read-only file system"),
])
def test_an_unusable_out_is_refused_before_anything_runs(tmp_path, capsys, no_work, command, case, words):
    d = _files(tmp_path)
    if case == "file":
        out = d / "a_file"
        out.write_text("mine")
    elif case == "foreign":
        out = d / "thesis"
        out.mkdir()
        (out / "thesis.tex").write_text("mine")
    elif case == "other_command":
        other = next(c for c in COMMANDS if c != command)
        out = d / "other"
        out.mkdir()
        (out / "manifest.json").write_text(json.dumps({"command": other}))
        (out / "results.csv").write_text("mine")
    else:
        ro = d / "ro"
        ro.mkdir()
        if subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(ro)],
                          capture_output=True).returncode != 0:
            pytest.skip("cannot mount a tmpfs here (needs root)")
        out = ro / "out"
    try:
        before = {p: p.read_bytes() for p in d.rglob("*") if p.is_file()}
        assert main(FOLDER_COMMANDS[command](d, out)) == 2
        line = _one_error(capsys)
        assert line.startswith("error: --out") and words in line, line
        assert {p: p.read_bytes() for p in d.rglob("*") if p.is_file()} == before
    finally:
        if case == "read_only":
            subprocess.run(["umount", str(d / "ro")])


def test_a_run_over_a_study_folder_refuses_and_keeps_it(tmp_path, capsys, no_work):
    # The README's reproduction of an optimisation: `run moga/chosen_scenario.toml --out moga`.
    study = tmp_path / "moga"
    study.mkdir()
    (study / "chosen_scenario.toml").write_text(SCENARIO)
    (study / "evaluations.csv").write_text("id\n0\n")
    # A manifest written before manifests named their command: told by its keys.
    (study / "manifest.json").write_text(json.dumps({"study": "x", "study_sha256": "0" * 64, "workers": 1}))
    assert folder_command(study) == "optimise"
    assert main(["run", str(study / "chosen_scenario.toml"), "--out", str(study)]) == 2
    assert "holds the output of `afc-mujoco optimise`" in _one_error(capsys)
    assert sorted(p.name for p in study.iterdir()) == ["chosen_scenario.toml", "evaluations.csv", "manifest.json"]


@pytest.mark.parametrize("doc,command", [
    ({"command": "league"}, "league"), ({"suite": "s", "suite_sha256": "0"}, "league"),
    ({"sweep": "s", "sweep_sha256": "0"}, "sweep"), ({"settings": {}, "lines_hz": []}, "response"),
    ({"study": "s", "study_sha256": "0", "training_seeds": [0]}, "identify"),
    ({"scenario": "s", "scenario_sha256": "0"}, "run"), ([1, 2], None), ({"command": "rm -rf"}, None), ({}, None),
])
def test_the_manifest_says_which_command_wrote_a_folder(tmp_path, doc, command):
    (tmp_path / "manifest.json").write_text(json.dumps(doc))
    assert folder_command(tmp_path) == command


def test_a_manifest_that_is_a_link_is_no_manifest(tmp_path):
    (tmp_path / "elsewhere.json").write_text(json.dumps({"command": "run"}))
    out = tmp_path / "out"
    out.mkdir()
    (out / "manifest.json").symlink_to(tmp_path / "elsewhere.json")
    assert folder_command(out) is None


# ---- every command's folder: staged whole, its manifest names it, no link followed -------

@pytest.mark.slow
@pytest.mark.parametrize("command", sorted(FOLDER_COMMANDS))
def test_every_command_replaces_only_its_own_folder_whole_never_through_a_link(tmp_path, capsys, command):
    d = _files(tmp_path)
    out = d / "out"
    out.mkdir()
    victim = d / "victim.txt"
    victim.write_text("precious")
    # A previous output of this command, with every name it might write planted as a link to
    # the victim, and a file of the previous output that the new one does not have.
    (out / "manifest.json").write_text(json.dumps({"command": command}))
    names = ["metrics.json", "results.csv", "summary.md", "league.csv", "report.md", "evaluations.csv",
             "response.csv", "timeseries.csv", "model_bp.json", "model_pso.json", "comparison.csv"]
    for n in names:
        (out / n).symlink_to(victim)
    (out / "stale_from_before.txt").write_text("old")
    assert main(FOLDER_COMMANDS[command](d, out)) == 0, capsys.readouterr().err
    assert victim.read_text() == "precious"
    assert not (out / "stale_from_before.txt").exists()          # replaced whole, not merged
    for p in out.rglob("*"):
        assert not p.is_symlink(), p
    assert json.loads((out / "manifest.json").read_text())["command"] == command
    assert folder_command(out) == command
    assert not [n for n in os.listdir(d) if STAGING_MARK in n or n.endswith(".tmp")]


# ---- single-file outputs -------------------------------------------------------------------

def _tune_force(d, out):
    return ["tune-force", str(SEED / "ch5_force_tracking_hydraulic.toml"), "--out", str(out), "--duration", "1.0"]


def _train_fnafc(d, out):
    return ["train-fnafc", str(_train_file(d)), "--out", str(out), "--epochs", "5", "--set", "duration=2",
            "--set", "sim.timestep=0.001"]


FILE_COMMANDS = {"tune-force": _tune_force, "train-fnafc": _train_fnafc}


@pytest.mark.slow
@pytest.mark.parametrize("command", sorted(FILE_COMMANDS))
def test_a_single_file_output_is_never_written_through_a_planted_link(tmp_path, capsys, command):
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    target = out_dir / "w.json"
    # The fixed temporary names a writer might use, and the target itself, planted.
    for name in ("w.json.tmp", ".w.json.tmp"):
        (out_dir / name).symlink_to(victim)
    target.symlink_to(victim)
    assert main(FILE_COMMANDS[command](tmp_path, target)) == 0, capsys.readouterr().err
    assert victim.read_text() == "precious"
    assert target.is_file() and not target.is_symlink()
    assert sorted(os.listdir(out_dir)) == [".w.json.tmp", "w.json", "w.json.tmp"]


@pytest.mark.parametrize("command", sorted(FILE_COMMANDS))
def test_a_folder_given_as_an_output_file_is_refused_before_anything_runs(tmp_path, capsys, command):
    out = tmp_path / "a_folder"
    out.mkdir()
    assert main(FILE_COMMANDS[command](tmp_path, out)) == 2
    line = _one_error(capsys)
    assert line.startswith("error: --out") and "is a folder" in line and ".tmp" not in line, line
    assert os.listdir(out) == [] and not [n for n in os.listdir(tmp_path) if n.endswith(".tmp")]


@pytest.mark.slow
def test_an_identify_model_file_is_written_inside_the_staged_folder_only(tmp_path, capsys):
    d = _files(tmp_path)
    out = d / "out"
    assert main(FOLDER_COMMANDS["identify"](d, out)) == 0, capsys.readouterr().err
    models = sorted(p.name for p in out.glob("model_*.json"))
    assert models and json.loads((out / "manifest.json").read_text())["files"][:len(models)] == models


# ---- write errors: exit 4 naming the path, the previous folder intact ---------------------

@pytest.mark.parametrize("err", [errno.ENOSPC, errno.EFBIG])
def test_a_study_write_error_names_the_path_and_keeps_the_previous_folder(tmp_path, capsys, monkeypatch, err):
    d = _files(tmp_path)
    out = d / "out"
    argv = FOLDER_COMMANDS["sweep"](d, out)
    assert main(argv) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    import afc_mujoco.fileio as fileio
    real = fileio.atomic_write

    def failing(path, data):
        if Path(path).name == "summary.md":
            raise OSError(err, os.strerror(err), str(path))
        return real(path, data)
    monkeypatch.setattr(fileio, "atomic_write", failing)
    assert main(argv) == 4
    line = _one_error(capsys)
    assert f"cannot write {out / 'summary.md'}" in line and os.strerror(err) in line, line
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert not [n for n in os.listdir(d) if STAGING_MARK in n]


@pytest.mark.slow
def test_a_file_size_limit_is_one_line_exit_4_in_a_real_process(tmp_path):
    d = _files(tmp_path)
    out = d / "out"
    env = {**os.environ, "MUJOCO_GL": "disable"}
    argv = " ".join(FOLDER_COMMANDS["sweep"](d, out))
    # 16 KiB a file: the results fit, the figure does not.
    p = subprocess.run(["bash", "-c", f"ulimit -f 16; exec python -m afc_mujoco {argv}"], capture_output=True,
                       text=True, env=env, timeout=300)
    assert p.returncode == 4, p.stderr
    lines = [x for x in p.stderr.strip().splitlines() if x.startswith("error:")]
    assert len(lines) == 1 and "File too large" in lines[0] and str(out) in lines[0], p.stderr
    assert not out.exists() and not [n for n in os.listdir(d) if STAGING_MARK in n]


def test_a_sigkilled_commands_staging_folder_is_removed_by_the_next_command_into_the_parent(tmp_path):
    d = _files(tmp_path)
    dead = subprocess.Popen(["true"])
    dead.wait()
    stale = d / f".somebody_else{STAGING_MARK}{dead.pid}-abcdefgh"
    stale.mkdir()
    (stale / "half.csv").write_text("1,2")
    assert main(FOLDER_COMMANDS["run"](d, d / "out")) == 0
    assert not stale.exists()
