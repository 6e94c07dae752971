"""afc-mujoco: Active Force Control of a quarter-car active suspension rig in MuJoCo.

The public entry points for notebooks and studies::

    from afc_mujoco import load_scenario, simulate
    sc = load_scenario("scenarios/seed/ch2_bump_4cm_flafc_hydraulic.toml", overrides=["duration=2"])
    result = simulate(sc)
    result.runs["passive"].metrics["body_acc_rms"]

The command line (``afc-mujoco run|validate|list|schema``) is a thin layer over
these two functions.
"""

import os as _os

__version__ = "0.1.0"

# Without a display dm_control's default (GLFW) prints an X11 error at import;
# the simulation renders nothing, so a headless shell gets no GL at all.
if not (_os.environ.get("DISPLAY") or _os.environ.get("WAYLAND_DISPLAY")):
    _os.environ.setdefault("MUJOCO_GL", "disable")

# The Gymnasium ids (afc_mujoco/QuarterCar-v0, afc_mujoco/HalfCar-v0): registered without
# importing gymnasium or MuJoCo here (afc_mujoco.gym_ids).
from . import gym_ids as _gym_ids  # noqa: E402
_gym_ids.register_on_import()

__all__ = ["__version__", "load_scenario", "simulate", "ScenarioError", "SimulationError", "make_env", "load_run",
           "load_response", "load_study", "rig_params"]


def __getattr__(name):
    # Lazy: importing the package must not pull in MuJoCo/dm_control for the
    # pure modules (roads, metrics, linear).
    if name in ("load_scenario", "ScenarioError"):
        from . import scenario
        return getattr(scenario, name)
    if name in ("simulate", "SimulationError"):
        from . import simulation as _sim
        return getattr(_sim, name)
    if name == "make_env":
        from .env import make_env
        return make_env
    if name in ("load_run", "load_response", "load_study"):
        from . import results
        return getattr(results, name)
    if name == "rig_params":   # the compiled rig's values of a scenario (SI): afc_mujoco.build
        from .build import rig_params
        return rig_params
    raise AttributeError(name)
