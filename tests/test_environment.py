"""What the command line reads from its environment is checked before anything runs: the
environment variables (MUJOCO_GL, AFC_MUJOCO_NATIVE, AFC_MUJOCO_BATCH_THREADS), the size of a
process pool; and a damaged compiled-code cache is rebuilt, not kept."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from afc_mujoco.cli import main
from afc_mujoco.studies.executors import MAX_WORKERS_PER_CORE, default_workers


@pytest.mark.parametrize("var,value,words", [
    ("MUJOCO_GL", "banana", "MUJOCO_GL='banana': not a MuJoCo rendering back end"),
    ("MUJOCO_GL", "EGLX", "MUJOCO_GL='EGLX'"),
    ("AFC_MUJOCO_NATIVE", "banana", "AFC_MUJOCO_NATIVE='banana': give 1"),
    ("AFC_MUJOCO_BATCH_THREADS", "3", "AFC_MUJOCO_BATCH_THREADS='3': give 1 or 2"),
])
def test_an_unknown_environment_value_is_one_line_exit_2(tmp_path, capsys, monkeypatch, var, value, words):
    monkeypatch.setenv(var, value)
    assert main(["run", "passive_step", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and words in err[0], err
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_mujoco_gl_in_upper_case_is_the_back_end_it_names(tmp_path):
    # In a fresh process: dm_control reads MUJOCO_GL once, at its import.
    env = {**os.environ, "MUJOCO_GL": "DISABLE"}
    p = subprocess.run([sys.executable, "-m", "afc_mujoco", "run", "passive_step", "--set", "duration=0.2",
                        "--no-record", "--out", str(tmp_path / "out")], env=env, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr


def test_a_process_pool_larger_than_the_machine_is_refused(tmp_path, capsys):
    limit = MAX_WORKERS_PER_CORE * default_workers()
    sweep = Path(__file__).resolve().parent.parent / "scenarios" / "sweeps" / "payload.toml"
    assert main(["sweep", str(sweep), "--executor", f"process:{limit + 1}", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"at most {limit} workers" in err[0], err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_a_damaged_compiled_code_cache_is_removed_and_rebuilt(tmp_path):
    """A truncated cache file of the native stage callbacks: the next process warns once,
    removes the cache and compiles anew (native, not the Python fallback); the one after is silent."""
    env = {**os.environ, "MUJOCO_GL": "disable", "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    probe = ("import warnings, afc_mujoco.native as n\n"
             "with warnings.catch_warnings(record=True) as w:\n"
             "    warnings.simplefilter('always')\n"
             "    ok = n.enabled()\n"
             "print(ok, len(n.cache_files()), 'W:' + '|'.join(str(x.message) for x in w))\n")

    def run():
        p = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, p.stderr
        ok, n, messages = p.stdout.strip().split(" ", 2)
        return ok == "True", int(n), messages.removeprefix("W:")

    ok, n, messages = run()
    assert ok and n > 0 and messages == ""
    for f in (tmp_path / "cache").rglob("*.nbc"):
        f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    ok, n, messages = run()
    assert ok and n > 0, messages
    assert "cache was damaged" in messages and "compiling anew" in messages
    ok, _, messages = run()
    assert ok and messages == ""
