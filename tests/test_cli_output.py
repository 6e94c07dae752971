"""What a user reads on the terminal: the run summary fits the width, `list` fits
100 columns, --version, python -m, the one path rule, a quiet headless import."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from afc_mujoco.cli import _parser, main
from afc_mujoco.paths import find_scenario
from afc_mujoco.scenario import load_scenario
from afc_mujoco.simulation import simulate
from afc_mujoco.summary import summary_table

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "MUJOCO_GL": "disable", "COLUMNS": "100"}


def _run(*args, cwd=None, env=ENV):
    return subprocess.run([sys.executable, "-m", "afc_mujoco", *args], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=300)


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    toml = tmp_path_factory.mktemp("sc") / "s.toml"
    toml.write_text('name = "summary"\nduration = 1.0\n[road]\nkind = "bump"\nstart = 0.1\n'
                    '[[controllers]]\nkind = "passive"\n[[controllers]]\nkind = "skyhook"\n'
                    '[[controllers]]\nkind = "pid_afc"\nname = "a_rather_long_run_name_for_the_table_x"\n')
    return simulate(load_scenario(toml))


@pytest.mark.parametrize("width", [60, 80, 100, 160])
def test_summary_fits_the_width(result, width):
    text = summary_table(result, width=width)
    assert max(len(line) for line in text.splitlines()) <= width
    assert "run" in text.splitlines()[0]


def test_summary_has_wk_and_changes(result):
    text = summary_table(result, width=100)
    assert "Wk comfort" in text and "vs passive" in text and "vs best base" in text
    assert "best baseline: skyhook" in text
    assert "[m/s²]" in text


@pytest.mark.slow
def test_run_prints_the_summary_only(tmp_path):
    out = _run("run", "passive_step", "--out", str(tmp_path / "o"), "--no-record", "--set", "duration=1",
               cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert max(len(line) for line in out.stdout.splitlines()) <= 100
    assert "|" not in out.stdout   # the Markdown comparison is in the folder, not on the screen
    assert "Wk comfort" in out.stdout


@pytest.mark.slow
def test_list_fits_100_columns():
    out = _run("list")
    assert out.returncode == 0, out.stderr
    long = [line for line in out.stdout.splitlines() if len(line) > 100]
    assert not long, long[:3]


def test_version_and_python_m():
    from afc_mujoco import __version__
    out = _run("--version")
    assert out.returncode == 0 and out.stdout.strip() == f"afc-mujoco {__version__}"
    with pytest.raises(SystemExit):
        main(["--version"])


def test_help_has_no_sphinx_markup():
    from afc_mujoco.commands import STUDY_COMMANDS
    texts = [_parser().format_help()]
    for name in STUDY_COMMANDS:        # each study's own help, as `afc-mujoco NAME --help` shows it
        p = _parser(name)
        sub = next(a for a in p._actions if a.dest == "command").choices[name]
        texts.append(sub.format_help())
    for text in texts:
        assert "``" not in text and ":func:" not in text and ":mod:" not in text


def test_every_study_command_is_listed_with_its_help_without_loading_it():
    from afc_mujoco.commands import STUDY_COMMANDS
    stub = next(a for a in _parser()._actions if a.dest == "command")
    for name, study in STUDY_COMMANDS.items():
        full = next(a for a in _parser(name)._actions if a.dest == "command")
        helps = {c.dest: c.help for c in full._choices_actions}
        assert helps[name] == study.help == {c.dest: c.help for c in stub._choices_actions}[name]
        assert full.choices[name].get_default("func") is not None     # the study's own arguments


def test_path_rule(tmp_path, monkeypatch):
    shipped = ROOT / "scenarios" / "examples" / "passive_step.toml"
    monkeypatch.chdir(tmp_path)
    for name in ("passive_step", "passive_step.toml", "examples/passive_step",
                 "scenarios/examples/passive_step.toml"):
        assert find_scenario(name).resolve() == shipped.resolve(), name
    assert load_scenario("scenarios/examples/passive_step.toml").name == "passive_step"
    # A file in the working directory comes first.
    mine = tmp_path / "passive_step.toml"
    mine.write_text(shipped.read_text().replace('name = "passive_step"', 'name = "mine"'))
    assert load_scenario("passive_step.toml").name == "mine"
    assert find_scenario("no_such_scenario") == Path("no_such_scenario")


@pytest.mark.slow
def test_commands_share_the_path_rule(tmp_path):
    assert _run("validate", "passive_step", cwd=tmp_path).returncode == 0
    assert _run("validate", "scenarios/examples/passive_step.toml", cwd=tmp_path).returncode == 0
    args = _parser("train-fnafc").parse_args(["train-fnafc", "passive_step"])   # --out has a default
    assert args.out is None


def test_headless_import_is_quiet(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")}
    out = subprocess.run([sys.executable, "-c", "from afc_mujoco import simulate; import afc_mujoco.simulation"],
                         capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert out.returncode == 0 and "GLFW" not in out.stderr, out.stderr
