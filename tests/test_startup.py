"""The command line loads only what the command it runs needs: ``--version`` and ``--help``
nothing of the numerical stack, ``list``, ``schema`` and ``validate`` no numba, dm_control,
matplotlib or rerun, and no study module (a subprocess reads its own ``sys.modules``)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from afc_mujoco.commands import STUDY_COMMANDS

PROBE = """
import contextlib, io, json, sys
from afc_mujoco.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    try:
        code = main({argv!r})
    except SystemExit as exc:
        code = exc.code
print(json.dumps({{"code": code, "modules": sorted(sys.modules)}}))
"""

#: What a run needs and these commands do not: loaded only when a run (or a study) starts.
RUN_ONLY = ("numba", "dm_control", "matplotlib", "rerun", "afc_mujoco.native", "afc_mujoco.simulation",
            *(c.module for c in STUDY_COMMANDS.values()))
#: What --version and --help need even less: the numerical stack.
NUMERICAL = ("numpy", "scipy", "pydantic", "mujoco")


def _loaded(argv: list[str]) -> tuple[int, set[str]]:
    p = subprocess.run([sys.executable, "-c", PROBE.format(argv=argv)], capture_output=True, text=True,
                       env={**os.environ, "MUJOCO_GL": "disable"}, timeout=120)
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout.strip().splitlines()[-1])
    return doc["code"], set(doc["modules"])


def _top(modules: set[str], names) -> list[str]:
    return sorted(m for m in modules if any(m == n or m.startswith(n + ".") for n in names))


@pytest.mark.parametrize("argv", [["--version"], ["--help"]])
def test_version_and_help_load_nothing_numerical(argv):
    code, modules = _loaded(argv)
    assert code == 0
    assert _top(modules, RUN_ONLY + NUMERICAL) == []


@pytest.mark.parametrize("argv", [["list"], ["schema"], ["validate", "passive_step"]])
def test_list_schema_and_validate_load_no_run_machinery(argv):
    code, modules = _loaded(argv)
    assert code == 0
    assert _top(modules, RUN_ONLY) == []


def test_a_study_command_loads_its_own_module_only():
    code, modules = _loaded(["sweep", "--help"])
    assert code == 0
    others = [c.module for n, c in STUDY_COMMANDS.items() if n != "sweep"]
    assert STUDY_COMMANDS["sweep"].module in modules and _top(modules, others) == []
