"""afc-mujoco: Active Force Control of a quarter-car active suspension rig in MuJoCo.

The public entry points for notebooks and studies::

    from afc_mujoco import load_scenario, simulate
    sc = load_scenario("scenarios/seed/ch2_bump_4cm_flafc_hydraulic.toml", overrides=["duration=2"])
    result = simulate(sc)
    result.runs["passive"].metrics["body_acc_rms"]

The command line (``afc-mujoco run|validate|list|schema``) is a thin layer over
these two functions.
"""

__version__ = "0.1.0"

__all__ = ["__version__", "load_scenario", "simulate", "ScenarioError", "SimulationError", "make_env", "load_run"]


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
    if name == "load_run":
        from .results import load_run
        return load_run
    raise AttributeError(name)
