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
import functools

from . import actuation, assets
from .controllers import CONTROLLERS, ControlContext, make_controller
from .messages import one_line
from .controllers.force_loop import ForceLoop
from .rig import RigParams, compile_rig

__all__ = ["nominal_rig", "plant_model", "plant_spec", "run_structure", "validate_rig", "controller_context", "make_run_controller",
           "check_controllers", "run_parts", "PASSIVE",
           "rig_params", "rig_params_of", "rig_params_of_raw", "rig_units", "rig_record", "rig_manifest",
           "describe_param_set", "RIG_UNITS"]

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
            detail = one_line(exc) if not isinstance(exc, SystemExit) else f"sys.exit({exc.code!r})"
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


#: Unit of every compiled rig value :func:`rig_params` returns (both rig kinds; a half car's corner
#: values ``front_<name>`` / ``rear_<name>`` take the unit of ``<name>``).  ``tyre_rest``: the static
#: tyre compression L0 [m]; ``travel_limit``: the bump stops' +/- suspension travel [m] (None: off).
RIG_UNITS = {"sprung_mass": "kg", "unsprung_mass": "kg", "k_s": "N/m", "b_s": "N s/m", "k_t": "N/m",
             "gravity": "m/s^2", "tyre_rest": "m", "travel_limit": "m", "pitch_inertia": "kg m^2", "a": "m",
             "b": "m"}


def rig_units(values) -> dict[str, str]:
    """``{name: unit}`` of the names in ``values`` (:data:`RIG_UNITS`)."""
    return {k: RIG_UNITS[k.removeprefix("front_").removeprefix("rear_")] for k in values}


@functools.lru_cache(maxsize=256)
def _compiled_values(kind: str, mjcf: str, stamp: tuple, set_name: str | None, overrides: tuple) -> tuple:
    # Cached by everything the values depend on (a sweep's or league's cases mostly share a rig; the
    # MJCF's size and mtime ``stamp``: an edited file compiles again); a tuple of pairs, so no caller
    # can change the cached values.
    if kind == "half_car":
        from .halfcar.model import compile_half_car, params_from_model
        values = params_from_model(compile_half_car(mjcf, set_name, dict(overrides))).as_dict()
    else:
        values = RigParams.from_model(compile_rig(mjcf, set_name, dict(overrides))).as_dict()
    return tuple(values.items())


def rig_params_of(rig_cfg, base_dir=None) -> dict:
    """The compiled values of the rig of a ``[rig]`` table (a :class:`~afc_mujoco.rig.config.RigConfig`,
    MJCF paths relative to ``base_dir``): see :func:`rig_params`.  Raises ``RigError``."""
    mjcf = assets.resolve_mjcf(rig_cfg.mjcf, base_dir)
    try:
        st = mjcf.stat()
        stamp = (st.st_size, st.st_mtime_ns)
    except OSError:
        stamp = ()   # the compile names the file
    return dict(_compiled_values(rig_cfg.kind, str(mjcf), stamp, rig_cfg.set_name(),
                                 tuple(sorted(rig_cfg.overrides().items()))))


def rig_params(scenario) -> dict:
    """The compiled values of the rig a scenario simulates -- its MJCF, parameter set and overrides,
    read back from the compiled MuJoCo model -- as ``{name: value}`` (SI, units :data:`RIG_UNITS`).

    A quarter car: ``sprung_mass``, ``unsprung_mass`` [kg] (subtree masses: payload bodies of the
    MJCF count), ``k_s`` [N/m], ``b_s`` [N s/m], ``k_t`` [N/m], ``gravity`` [m/s^2], ``tyre_rest``
    [m], ``travel_limit`` [m] or None.  A half car: the names of
    :data:`afc_mujoco.halfcar.contract.PARAM_NAMES` and ``gravity``.  A payload fault adds its mass
    during the run on top of these (``[[faults]]``).  ``scenario``: a validated
    :class:`~afc_mujoco.scenario.Scenario`, or a scenario file (as ``afc-mujoco run`` takes it)."""
    if not hasattr(scenario, "rig"):
        from .scenario import load_scenario
        scenario = load_scenario(scenario)
    return rig_params_of(scenario.rig, scenario.base_dir)


def rig_record(values: dict | None, kind: str | None = None) -> dict:
    """What a manifest records of one rig: ``rig_kind``, ``rig`` (the values of :func:`rig_params`)
    and ``rig_units`` (the unit of each)."""
    if values is None:
        return {"rig_kind": kind, "rig": None, "rig_units": {}}
    kind = kind or ("half_car" if "pitch_inertia" in values else "quarter_car")
    return {"rig_kind": kind, "rig": dict(values), "rig_units": rig_units(values)}


def rig_manifest(scenario) -> dict:
    """:func:`rig_record` of the scenario's rig (what a study's manifest.json records)."""
    return rig_record(rig_params(scenario), scenario.rig.kind)


def rig_params_of_raw(raw: dict | None, base_dir=None) -> dict | None:
    """:func:`rig_params` of a scenario not yet validated -- a raw dict as a sweep's or league's
    case builds it (its ``[rig]`` table only, MJCF relative to ``base_dir``) -- or None when that
    table does not give a rig (the case's own validation reports why)."""
    from .rig.model import RigError
    from .rig.config import RigConfig
    if not isinstance(raw, dict):
        return None
    table = dict(raw.get("rig") or {})
    if "params" in table and "param_set" not in table:   # the old name (scenario.RENAMED)
        table["param_set"] = table.pop("params")
    try:
        return rig_params_of(RigConfig.model_validate(table), base_dir)
    except (ValueError, TypeError, RigError):
        return None


_NOTES = {"tyre_rest": "  (static tyre compression (m_s + m_u) g / k_t)"}


def describe_param_set(name: str) -> str:
    """``afc-mujoco list --rig NAME``: the compiled values (SI, with units) of the parameter set
    ``NAME`` as ``[rig] param_set`` names it, on the kind's shipped scene (mjcf/rig.xml, a half car's
    mjcf/half_car.xml); ``mjcf``: both scenes' own values.  Raises ``RigError`` (one line) for an
    unknown name."""
    from .halfcar import model as half_car
    from .rig.config import RigConfig
    from .rig.model import RigError, param_sets
    kinds = [k for k, sets in (("quarter_car", param_sets()), ("half_car", half_car.param_sets()))
             if name == "mjcf" or name in sets]
    if not kinds:
        raise RigError(f"list --rig: unknown parameter set {name!r}; known: {', '.join(param_sets())} (quarter "
                       f"car), {', '.join(half_car.param_sets())} (half car), or \"mjcf\" (the scene's own values)")
    lines = []
    for kind in kinds:
        cfg = RigConfig(kind=kind, param_set=name)
        values = rig_params_of(cfg)
        label = kind.replace("_", " ")
        lines.append(f"{name} ({label}, compiled on mjcf/{cfg.mjcf}; SI):")
        pad = max(len(k) for k in values)
        for k, unit in rig_units(values).items():
            v = values[k]
            shown = "none (no bump stops)" if v is None else f"{v:.12g} {unit}" + _NOTES.get(k, "")
            lines.append(f"  {k:<{pad}}  {shown}")
    return "\n".join(lines)
