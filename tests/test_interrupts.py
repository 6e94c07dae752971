"""Interrupts of every study end its workers, and interrupts from the program's start exit 130.

Real processes, real signals: a study in a subprocess, its workers found by an environment
marker (every process it starts inherits it), then SIGTERM, SIGINT or SIGKILL to the study's
own process.  Within 2 s no process of the study may be alive -- no worker, no forkserver, no
Dask nanny -- and the caller's pipes are closed."""

from __future__ import annotations

import os
import signal
import statistics
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PROGRAM = Path(sys.executable).with_name("afc-mujoco")

#: How long the workers of an interrupted study may outlive the interrupt [s] (the issue's bound).
GRACE = 2.0

pytestmark = pytest.mark.slow       # real processes and signals


def _marked(mark: str) -> list[int]:
    """Pids of the live processes whose environment holds ``mark``."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/environ", "rb") as f:
                env = f.read()
            with open(f"/proc/{entry}/stat", "rb") as f:
                state = f.read().rsplit(b")", 1)[1].split()[0]
        except OSError:
            continue
        if mark.encode() in env and state != b"Z":
            found.append(int(entry))
    return found


def _start(argv: list[str], cwd: Path):
    mark = f"AFC_TEST_MARK={uuid.uuid4().hex}"
    env = {**os.environ, "MUJOCO_GL": "disable", mark.split("=")[0]: mark.split("=")[1]}
    proc = subprocess.Popen([sys.executable, "-m", "afc_mujoco", *argv], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc, mark


def _wait_for_workers(proc, mark: str, n: int, timeout: float = 120.0) -> None:
    t0 = time.monotonic()
    while len([p for p in _marked(mark) if p != proc.pid]) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, "the workers never started"
        time.sleep(0.1)
    time.sleep(2.0)      # the workers are inside their first cases


STUDIES = {
    "sweep process:2": (["sweep", "payload", "--executor", "process:2"], 3),          # forkserver + 2 workers
    "sweep dask-local:2": (["sweep", "payload", "--executor", "dask-local:2"], 2),
    "league process:2": (["league", "ci", "--executor", "process:2", "--quiet"], 3),
    "optimise --workers 2": (["optimise", "moga_pid_afc_bump_utm_rig", "--workers", "2", "--quiet"], 3),
}


@pytest.mark.parametrize("study,sig", [
    ("sweep process:2", signal.SIGTERM), ("sweep process:2", signal.SIGINT), ("sweep process:2", signal.SIGKILL),
    ("sweep dask-local:2", signal.SIGTERM), ("league process:2", signal.SIGINT),
    ("optimise --workers 2", signal.SIGTERM),
])
def test_an_interrupted_study_leaves_no_process_behind(tmp_path, study, sig):
    argv, n_workers = STUDIES[study]
    out = tmp_path / "out"
    proc, mark = _start(argv + ["--out", str(out)], tmp_path)
    try:
        _wait_for_workers(proc, mark, n_workers)
        proc.send_signal(sig)
        t0 = time.monotonic()
        # The caller's pipes are closed once every process holding them has ended.
        _, err = proc.communicate(timeout=30)
        while _marked(mark) and time.monotonic() - t0 < GRACE:
            time.sleep(0.05)
        left = _marked(mark)
        assert left == [], f"{len(left)} process(es) of the study alive {GRACE} s after {sig.name}"
    finally:
        for pid in _marked(mark):
            os.kill(pid, signal.SIGKILL)
    if sig != signal.SIGKILL:
        assert proc.returncode == 130, err
        assert "Traceback" not in err and "leaked" not in err, err
        assert err.strip().splitlines()[-1].startswith("interrupted:"), err
    assert not out.exists() and not [n for n in os.listdir(tmp_path) if n.startswith(".out")]


# ---- from the program's start ----------------------------------------------------------

def _startup_time() -> float:
    """Seconds a process takes to start Python and run the program's first statements (which take
    Ctrl-C and SIGTERM): before them, Python's own start-up has its default handlers."""
    runs = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import afc_mujoco.__main__"], check=True)
        runs.append(time.perf_counter() - t0)
    return statistics.median(runs)


@pytest.mark.skipif(not PROGRAM.exists(), reason="the afc-mujoco script is not installed beside this Python")
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupt_from_the_programs_start_exits_130_without_a_traceback(tmp_path, sig):
    start = 1.5 * _startup_time() + 0.02
    for delay in [start + 0.015 * k for k in range(12)]:
        proc = subprocess.Popen([str(PROGRAM), "validate", "passive_step"], cwd=tmp_path,
                                env={**os.environ, "MUJOCO_GL": "disable"},
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(delay)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=60)
        if proc.returncode == 0:        # finished first: later delays only finish too
            assert "ok" in out
            break
        assert proc.returncode == 130, (delay, proc.returncode, err)
        assert "Traceback" not in err and err.strip().splitlines() == [
            "interrupted: the output folder is as it was, no temporary file left"], (delay, err)
