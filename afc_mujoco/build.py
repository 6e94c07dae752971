"""From a validated scenario to the parts of one run, compiling each rig once.

A scenario's runs share their compiled models: validation compiles the rig
(the passive run's model), the nominal rig the controllers are designed for
is compiled once per scenario, and the runs with a strut share one model per
actuator configuration.  Each run gets its own *copy* of the model (a fault
such as a payload changes the model it runs on), so sharing never couples runs.

The cache lives on the scenario object (a private attribute, dropped when a
scenario is pickled to a worker) and is keyed by everything the compile
depends on: MJCF path, parameter set, overrides, timestep, integrator and the
actuator's structure.
"""

from __future__ import annotations

import copy

from . import actuation, assets
from .controllers import CONTROLLERS, ControlContext, make_controller
from .controllers.force_loop import ForceLoop
from .rig import RigParams, compile_rig

__all__ = ["nominal_rig", "plant_model", "plant_spec", "run_structure", "validate_rig", "controller_context", "make_run_controller",
           "check_controllers", "run_parts", "PASSIVE"]

#: Structure key of the passive run (no strut force).
PASSIVE = ("none",)


def _cache(sc) -> dict:
    return sc.compiled


def _mjcf(sc):
    return assets.resolve_mjcf(sc.rig.mjcf, sc.base_dir)


def nominal_rig(sc) -> RigParams:
    """The rig the controllers are designed for: the scenario's MJCF and
    parameter set *without* its overrides (compiled once per scenario)."""
    key = ("nominal", str(_mjcf(sc)), sc.rig.set_name())
    cache = _cache(sc)
    if key not in cache:
        cache[key] = RigParams.from_model(compile_rig(_mjcf(sc), sc.rig.set_name(), None))
    return cache[key]


def _structure(sc, needs_actuator: bool) -> tuple:
    return (("strut", sc.actuator.model_dump_json()) if needs_actuator else PASSIVE)


def _plant(sc, adapter, structure: tuple, shared: dict | None):
    """(model, spec) of the simulated rig, compiled once per scenario and ``structure``; ``shared``: a
    dict that scenarios of one batch share, so equal rigs of several scenarios compile once."""
    key = ("plant", str(_mjcf(sc)), sc.rig.set_name(), tuple(sorted(sc.rig.overrides().items())),
           sc.sim.timestep, sc.sim.integrator, structure)
    cache = _cache(sc)
    if key not in cache:
        if shared is not None and key in shared:
            cache[key] = shared[key]
        else:
            cache[key] = compile_rig(_mjcf(sc), sc.rig.set_name(), sc.rig.overrides(), sc.sim.timestep,
                                     sc.sim.integrator, spec_hook=adapter.spec_hook, return_spec=True)
            if shared is not None:
                shared[key] = cache[key]
    return key, cache[key]


def plant_model(sc, adapter, structure: tuple, shared: dict | None = None):
    """A private copy of the simulated rig (overrides applied) compiled with
    ``adapter``'s spec hook; compiled once per scenario and ``structure`` (see :func:`_plant`)."""
    return copy.copy(_plant(sc, adapter, structure, shared)[1][0])


def plant_spec(sc, adapter, structure: tuple, shared: dict | None = None):
    """(the key of the compile, the spec :func:`plant_model` compiled, at its equilibrium): shared by
    every run of that key, so copy it (``spec.copy()``) before changing or attaching it."""
    key, (_, spec) = _plant(sc, adapter, structure, shared)
    return key, spec


def validate_rig(sc) -> None:
    """Compile the passive rig (raises ``RigError``); the passive run reuses it."""
    plant_model(sc, actuation.NoStrut(), PASSIVE)


def controller_context(sc) -> ControlContext:
    """What every controller of the scenario knows besides its observations."""
    return ControlContext(dt=sc.sim.control_timestep, rig=nominal_rig(sc))


def make_run_controller(sc, ctrl_cfg):
    """The controller of one run, designed for the nominal rig."""
    return make_controller(ctrl_cfg.kind, ctrl_cfg.model_dump(exclude={"kind", "name"}), controller_context(sc))


def _designed_key(sc, ctrl_cfg) -> tuple:
    return ("designed", str(_mjcf(sc)), sc.rig.set_name(), sc.sim.control_timestep, ctrl_cfg.model_dump_json())


def check_controllers(sc) -> list[str]:
    """Build every controller once (their designs run here: LQR, H-infinity,
    shapers, weight files); one line per controller that cannot be built,
    naming ``controllers.<i>``.  Each built controller, never stepped, is kept
    for the scenario's first run of it, so a design is not made twice."""
    errors = []
    for i, cfg in enumerate(sc.controllers):
        try:
            _cache(sc)[_designed_key(sc, cfg)] = make_run_controller(sc, cfg)
        except (ValueError, OSError, ArithmeticError) as exc:
            errors.append(f"controllers.{i} ({cfg.name or cfg.kind}): {exc}")
        except (Exception, SystemExit) as exc:  # a user controller's own __init__: its error in one line
            if CONTROLLERS[cfg.kind].__module__.startswith("afc_mujoco."):
                raise
            detail = " ".join(str(exc).split()) if not isinstance(exc, SystemExit) else f"sys.exit({exc.code!r})"
            errors.append(f"controllers.{i} ({cfg.name or cfg.kind}): building it raised {type(exc).__name__}"
                          + (f": {detail}" if detail else ""))
    return errors


def run_structure(sc, ctrl_cfg) -> tuple:
    """The actuator structure key of one run's rig (:func:`plant_model`)."""
    return _structure(sc, CONTROLLERS[ctrl_cfg.kind].needs_actuator)


def run_parts(sc, ctrl_cfg, force_loop=None, make_adapter=actuation.make_adapter, shared: dict | None = None):
    """(model, adapter, controller, force loop or None) of one run.

    force_loop: optional factory ``model -> loop`` replacing the scenario's; make_adapter: the adapter's;
    shared: see :func:`plant_model`."""
    cls = CONTROLLERS[ctrl_cfg.kind]
    if cls.needs_actuator:
        adapter = make_adapter(sc.actuator.kind, **sc.actuator.adapter_args())
    else:
        adapter = actuation.NoStrut()
    model = plant_model(sc, adapter, _structure(sc, cls.needs_actuator), shared)
    # The controller validation built (once), else a new one: a run never gets a stepped one.
    controller = _cache(sc).pop(_designed_key(sc, ctrl_cfg), None)
    if controller is None:
        controller = make_run_controller(sc, ctrl_cfg)
    loop = None
    if isinstance(adapter, actuation.ModelStrut):
        loop = force_loop(adapter.model) if force_loop is not None else \
            ForceLoop(sc.force_loop, adapter.model, sc.sim.control_timestep, design=adapter.design)
    return model, adapter, controller, loop
