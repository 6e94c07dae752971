import os

# Headless: dm_control must never try to open a window in tests or CI.
os.environ.setdefault("MUJOCO_GL", "disable")

import pytest  # noqa: E402

from afc_mujoco.scenario import parse_scenario  # noqa: E402


@pytest.fixture
def make_scenario():
    """Build a validated scenario from a small dict (defaults filled in)."""

    def _make(road=None, controllers=None, **top):
        raw = {"name": top.pop("name", "test"), "duration": top.pop("duration", 2.0),
               "road": road or {"kind": "step"},
               "controllers": controllers or [{"kind": "passive"}]}
        raw.update(top)
        return parse_scenario(raw)

    return _make
