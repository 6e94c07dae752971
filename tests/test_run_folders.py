"""Run folders you can trust: `afc-mujoco run --out DIR` checks DIR before simulating,
stages every file in a private folder and puts it in place whole; interrupts, kills,
full disks, planted links, divergence and concurrent runs never leave a mixed or
half-written folder."""

import errno
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, assume, given, settings, strategies as st

from afc_mujoco.cli import main
from afc_mujoco.errors import ScenarioError
from afc_mujoco.staging import STAGING_MARK, StagedFolder, check_out_dir

ONE = """
name = "{name}"
duration = {duration}
[road]
kind = "bump"
[[controllers]]
kind = "passive"
"""
TWO = ONE + '[[controllers]]\nkind = "passive"\nname = "other"\n'


def _scenario(tmp_path, text=TWO, name="first", duration=0.3) -> Path:
    p = tmp_path / f"{name}.toml"
    p.write_text(text.format(name=name, duration=duration))
    return p


def _snapshot(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _leftovers(parent: Path) -> list[str]:
    return sorted(n for n in os.listdir(parent) if STAGING_MARK in n or n.endswith(".tmp"))


def _complete(folder: Path) -> str:
    """The scenario of a folder that holds one run's complete, consistent set."""
    man = json.loads((folder / "manifest.json").read_text())
    met = json.loads((folder / "metrics.json").read_text())
    assert man["scenario"] == met["scenario"]
    assert set(man["runs"]) == set(met["runs"])
    names = {p.name for p in folder.iterdir()}
    assert ("comparison.md" in names) == (len(met["runs"]) > 1)
    assert not any(n.endswith(".tmp") for n in names)
    return man["scenario"]


@pytest.fixture
def no_simulation(monkeypatch):
    import afc_mujoco.simulation as sim

    def refuse(*a, **k):
        raise AssertionError("simulated although the output folder is unusable")
    monkeypatch.setattr(sim, "simulate", refuse)


# ---- 1. the output folder is checked before simulating ---------------------------

@pytest.mark.parametrize("out,words", [
    ("file", "is a file"), ("file/sub", "is a file, not a folder"), (".", "not a folder of its own"),
    ("", "not a folder of its own"), ("..", "not a folder of its own"), ("x" * 250, "bytes; at most"),
    ("foreign", "not a run folder"),
])
def test_an_unusable_out_is_refused_in_one_line_before_the_run(tmp_path, capsys, monkeypatch, no_simulation,
                                                              out, words):
    monkeypatch.chdir(tmp_path)
    sc = _scenario(tmp_path)
    (tmp_path / "file").write_text("mine")
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "thesis.tex").write_text("mine")
    before = sorted(os.listdir(tmp_path))
    assert main(["run", str(sc), "--out", out]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --out") and words in err[0], err
    assert sorted(os.listdir(tmp_path)) == before
    assert (tmp_path / "foreign" / "thesis.tex").read_text() == "mine"


def test_a_read_only_file_system_is_refused_before_the_run(tmp_path, capsys, no_simulation):
    ro = tmp_path / "ro"
    ro.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(ro)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        assert main(["run", str(_scenario(tmp_path)), "--out", str(ro / "out")]) == 2
        assert "read-only file system" in capsys.readouterr().err
    finally:
        subprocess.run(["umount", str(ro)])


# ---- 2. staged and put in place whole ------------------------------------------------

def test_a_rerun_replaces_the_folder_whole(tmp_path):
    out = tmp_path / "out"
    assert main(["run", str(_scenario(tmp_path)), "--out", str(out)]) == 0
    assert {"recording.rrd", "comparison.md"} <= {p.name for p in out.iterdir()}
    second = _scenario(tmp_path, ONE, name="second")
    assert main(["run", str(second), "--out", str(out), "--no-record"]) == 0
    names = {p.name for p in out.iterdir()}
    assert "recording.rrd" not in names and "comparison.md" not in names and "comparison.csv" not in names
    assert _complete(out) == "second"
    assert _leftovers(tmp_path) == []


def test_a_planted_link_is_never_written_through(tmp_path):
    out = tmp_path / "out"
    assert main(["run", str(_scenario(tmp_path)), "--out", str(out), "--no-record"]) == 0
    victim = tmp_path / "victim.txt"
    victim.write_text("untouched")
    for name in ("metrics.json.tmp", ".metrics.json.tmp", "recording.rrd.tmp", "timeseries.csv"):
        (out / name).unlink(missing_ok=True)
        (out / name).symlink_to(victim)
    (tmp_path / f".out{STAGING_MARK}1-x").symlink_to(victim)
    assert main(["run", str(_scenario(tmp_path)), "--out", str(out)]) == 0
    assert victim.read_text() == "untouched"
    assert not any(p.is_symlink() for p in out.iterdir())
    assert _complete(out) == "first"
    # A manifest that is a link says nothing of the folder: not taken for a run folder's.
    (out / "manifest.json").unlink()
    (out / "manifest.json").symlink_to(victim)
    assert main(["run", str(_scenario(tmp_path)), "--out", str(out)]) == 2
    assert victim.read_text() == "untouched" and (out / "manifest.json").is_symlink()


def test_an_out_that_is_a_link_is_replaced_as_the_link(tmp_path):
    real = tmp_path / "real"
    assert main(["run", str(_scenario(tmp_path)), "--out", str(real), "--no-record"]) == 0
    before = _snapshot(real)
    (tmp_path / "link").symlink_to(real)
    assert main(["run", str(_scenario(tmp_path, ONE, name="second")), "--out", str(tmp_path / "link")]) == 0
    assert _snapshot(real) == before           # the link's target is not written
    assert not (tmp_path / "link").is_symlink() and _complete(tmp_path / "link") == "second"
    assert _leftovers(tmp_path) == []


@pytest.mark.slow
def test_two_concurrent_runs_into_one_folder_each_end_cleanly(tmp_path):
    out = tmp_path / "out"
    a, b = _scenario(tmp_path, TWO, "alpha"), _scenario(tmp_path, ONE, "beta")
    for _ in range(2):
        procs = [subprocess.Popen([sys.executable, "-m", "afc_mujoco.cli", "run", str(s), "--out", str(out)],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) for s in (a, b)]
        for p in procs:
            _, err = p.communicate(timeout=120)
            assert p.returncode == 0, err
        assert _complete(out) in ("alpha", "beta")
        assert _leftovers(tmp_path) == []


# ---- 3. interrupts and kills -----------------------------------------------------------

@pytest.mark.parametrize("failure,code", [(KeyboardInterrupt, 130), (OSError(errno.ENOSPC, "No space left"), 4),
                                          (OSError(errno.EIO, "Input/output error"), 4)])
@pytest.mark.slow
def test_a_failure_while_writing_leaves_the_previous_folder_intact(tmp_path, capsys, monkeypatch, failure, code):
    out = tmp_path / "out"
    assert main(["run", str(_scenario(tmp_path)), "--out", str(out)]) == 0
    before = _snapshot(out)
    import afc_mujoco.fileio as fileio
    real, calls = fileio.atomic_write, []

    def flaky(path, data):
        calls.append(path)
        if len(calls) == 3:
            raise failure
        real(path, data)
    monkeypatch.setattr(fileio, "atomic_write", flaky)
    capsys.readouterr()
    assert main(["run", str(_scenario(tmp_path, ONE, "second")), "--out", str(out)]) == code
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    if code == 4:
        assert str(out / calls[2].name) in err[0]
    assert _snapshot(out) == before
    assert _leftovers(tmp_path) == []


def test_a_full_disk_is_one_line_and_no_partial_folder(tmp_path, capsys):
    disk = tmp_path / "disk"
    disk.mkdir()
    sc = _scenario(tmp_path)
    for size in ("40k", "300k"):
        if subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(disk)],
                          capture_output=True).returncode != 0:
            pytest.skip("cannot mount a tmpfs here (needs root)")
        try:
            assert main(["run", str(sc), "--out", str(disk / "out")]) == 4
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1 and "No space left on device" in err[0] and str(disk / "out") in err[0], err
            assert os.listdir(disk) == []
        finally:
            subprocess.run(["umount", str(disk)])


def _launch(sc: Path, out: Path):
    return subprocess.Popen([sys.executable, "-m", "afc_mujoco.cli", "run", str(sc), "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _signal_at(tmp_path, sc, out, before, delay, sig):
    proc = _launch(sc, out)
    time.sleep(delay)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode in (0, 130), (delay, sig, proc.returncode, err)
    assert "Traceback" not in err, err
    assert _leftovers(tmp_path) == [], (delay, sig)
    if proc.returncode == 130:
        assert _snapshot(out) == before, (delay, sig)
    else:
        assert _complete(out) == "second"
    return proc.returncode


def _kill_loop(tmp_path, delays):
    out = tmp_path / "out"
    assert main(["run", str(_scenario(tmp_path)), "--out", str(out)]) == 0
    before = _snapshot(out)
    sc = _scenario(tmp_path, TWO, "second", duration=1.0)
    codes = []
    for i, delay in enumerate(delays):
        codes.append(_signal_at(tmp_path, sc, out, before, delay, (signal.SIGTERM, signal.SIGINT)[i % 2]))
        if codes[-1] == 0:       # finished before the signal: put the previous folder back
            assert main(["run", str(_scenario(tmp_path)), "--out", str(out)]) == 0
            before = _snapshot(out)
    return codes


@pytest.mark.slow
def test_sigterm_and_sigint_during_imports_and_the_run_exit_130(tmp_path):
    assert 130 in _kill_loop(tmp_path, [0.25, 1.5])


@pytest.mark.slow
def test_signals_at_random_moments_never_leave_a_temporary_file(tmp_path):
    """A real kill at random moments from 0.25 s after launch (imports, simulation, writing)."""
    t0 = time.monotonic()
    rng = random.Random(15)
    codes = _kill_loop(tmp_path, sorted(rng.uniform(0.25, 3.5) for _ in range(8)))
    assert 130 in codes
    assert time.monotonic() - t0 < 90


@pytest.mark.slow
def test_sigkill_leaves_at_most_the_staging_folder_which_the_next_run_removes(tmp_path):
    out = tmp_path / "out"
    sc = _scenario(tmp_path, TWO, "second", duration=1.0)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".out{STAGING_MARK}{dead.pid}-abcdefgh"
    stale.mkdir()
    (stale / "metrics.json").write_text("{}")
    alive = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    live = tmp_path / f".out{STAGING_MARK}{alive.pid}-abcdefgh"
    live.mkdir()
    try:
        proc = _launch(sc, out)
        deadline = time.monotonic() + 60
        mine = f".out{STAGING_MARK}{proc.pid}-"
        while time.monotonic() < deadline and not any(n.startswith(mine) for n in _leftovers(tmp_path)):
            time.sleep(0.005)   # wait for the staging folder of the launched run: it is writing now
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        left = [n for n in _leftovers(tmp_path) if n != live.name]
        assert not stale.exists()                      # removed: its process is gone
        assert all(n.startswith(f".out{STAGING_MARK}{proc.pid}-") for n in left), left
        assert not out.exists() or _complete(out)
        assert main(["run", str(_scenario(tmp_path, ONE, "third")), "--out", str(out), "--no-record"]) == 0
        assert _leftovers(tmp_path) == [live.name]     # a live process's staging folder is left alone
        assert _complete(out) == "third"
    finally:
        alive.kill()
        alive.wait()


# ---- 5. a diverged run does not lose the complete ones ----------------------------------

def test_the_complete_runs_are_written_when_one_diverges(tmp_path, capsys):
    sc = tmp_path / "div.toml"
    sc.write_text('name = "div"\nduration = 0.5\n[road]\nkind = "sine"\n[[controllers]]\nkind = "passive"\n'
                  '[[controllers]]\nkind = "pid_afc"\nname = "bad"\n[controllers.afc]\nmonitor = false\n'
                  '[controllers.afc.estimator]\nmass_ratio = 2.5\n')
    out = tmp_path / "out"
    assert main(["run", str(sc), "--out", str(out)]) == 3
    err = capsys.readouterr().err
    assert "diverged" in err and "'bad'" in err
    met = json.loads((out / "metrics.json").read_text())
    assert list(met["runs"]) == ["passive", "bad"]
    assert "metrics" in met["runs"]["passive"] and "diverged" in met["runs"]["bad"]["error"]
    man = json.loads((out / "manifest.json").read_text())
    assert man["failed_runs"] == ["bad"] and "diverged" in man["runs"]["bad"]["error"]
    with open(out / "timeseries.csv") as f:
        assert {line.split(",", 1)[0] for line in list(f)[1:]} == {"passive"}


# ---- property: any output path is refused in one line or written whole inside -----------

SEGMENT = st.one_of(st.sampled_from([".", "..", "", " ", "a", "runs", "x" * 240, "new\nline", "comma,name", "-x"]),
                    st.text(alphabet="ab.-_ /", min_size=1, max_size=8))


@settings(max_examples=80, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(SEGMENT, min_size=1, max_size=4))
def test_any_output_path_is_refused_in_one_line_or_written_whole(tmp_path, monkeypatch, segments):
    box = tmp_path / "box"
    (box / "sub").mkdir(parents=True, exist_ok=True)
    monkeypatch.chdir(box / "sub")
    raw = "/".join(segments)
    target = os.path.normpath(os.path.abspath(raw)) if raw.strip() else None
    assume(target is None or target.startswith(str(box) + os.sep))
    before = {p: p.stat().st_mtime_ns for p in box.rglob("*")}
    try:
        out = check_out_dir(raw)
    except ScenarioError as exc:
        assert len(exc.messages) == 1 and "\n" not in exc.messages[0]
        assert exc.messages[0].startswith("--out ")
        return
    assert str(out).startswith(str(box) + os.sep) and out != box / "sub"
    with StagedFolder(out) as stage:
        stage.write("metrics.json", "{}")
        stage.write("manifest.json", "{}")
    assert sorted(os.listdir(out)) == ["manifest.json", "metrics.json"]
    assert _leftovers(out.parent) == []
    assert all(p.exists() for p in before if not str(p).startswith(str(out)))
    import shutil
    shutil.rmtree(out)


def test_an_interrupt_inside_a_weakref_callback_is_raised_again_not_printed(tmp_path):
    """A signal that lands while Python runs a weakref callback (garbage collection) cannot raise
    there: Python would print "Exception ignored ... Traceback" and go on as if no signal had come.
    The CLI raises it again in the main flow: exit 130, one line, no traceback."""
    script = tmp_path / "probe.py"
    script.write_text(
        "import signal, sys, weakref\n"
        "from afc_mujoco import cli\n"
        "class Box: pass\n"
        "def work(argv):\n"
        "    box = Box()\n"
        "    ref = weakref.ref(box, lambda r: cli._interrupt(signal.SIGTERM, None))\n"
        "    del box\n"
        "    for _ in range(20000000):\n"
        "        pass\n"
        "    print('not interrupted')\n"
        "    return 0\n"
        "cli._main = work\n"
        "sys.exit(cli.main(['run']))\n")
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 130, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr, proc.stderr
    assert "interrupted:" in proc.stderr and "not interrupted" not in proc.stdout
