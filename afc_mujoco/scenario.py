"""Scenario files: TOML validated into a typed, frozen :class:`Scenario`.

Everything a run depends on is in the scenario (timestep, integrator, seed,
duration, rig parameters, road, actuator, controllers), so the same file and
seed give bit-identical results.  ``--set key=value`` overrides any key before
validation, with the same checks as the file (``controllers.<name or index>.
<key>`` addresses one controller).  See scenarios/README.md for the format and
``afc-mujoco schema`` for the JSON schema.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import typing
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

from pydantic import (BaseModel, ConfigDict, Field, PositiveFloat, PrivateAttr, ValidationError,
                      create_model, field_validator, model_validator)

import actuators

from . import assets, roads
from .errors import ScenarioError
from .messages import blame_overrides, did_you_mean, known_names, literals, model_keys, short_repr
from .overrides import apply_overrides
from .rig.config import RigConfig
from .strict import Strict, WrongKind
from .controllers import CONTROLLERS
from .controllers.force_loop import ForceLoopParams, flow_refusal
from .faults import FaultConfig, payload_errors
from .sensors import DAQConfig, SensorsConfig

__all__ = ["Scenario", "ScenarioError", "load_scenario", "parse_scenario", "apply_overrides",
           "scenario_schema", "scenario_hash"]


#: Longest run [control steps]: the trace of one run is held in memory
#: (~80 bytes a step plus the controller's signals).
MAX_CONTROL_STEPS = 20_000_000

#: Scenario and run names: file, CSV-cell and recording-entity safe (letters,
#: digits, ``_ . -``, not starting with ``.`` or ``-``, so never ``.`` or ``..``).
NAME_PATTERN = r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$"
MAX_NAME = 100

#: Largest road displacement [m] a scenario may ask of the rig's piston.
MAX_ROAD_DISPLACEMENT = 0.5



class SimConfig(Strict):
    """Integration and control timing."""

    timestep: PositiveFloat = Field(1e-3, le=0.1, description="physics timestep h [s]")
    control_timestep: PositiveFloat = Field(1e-3, le=1.0, description="control period [s]; a whole multiple of timestep")
    integrator: Literal["RK4", "Euler", "implicit", "implicitfast"] = Field(
        "RK4", description="MuJoCo integrator (RK4: ~1e-7 m error at 1 ms; the others are first order)")
    divergence_limit: PositiveFloat = Field(1.0, description="stop as diverged when body or wheel is this far from the road [m]")

    @model_validator(mode="after")
    def _divides(self):
        ratio = self.control_timestep / self.timestep
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ValueError(
                f"control_timestep ({self.control_timestep} s) must be a whole multiple of "
                f"timestep ({self.timestep} s)")
        return self

    @property
    def n_sub_steps(self) -> int:
        return int(round(self.control_timestep / self.timestep))


class ActuatorConfig(Strict):
    """The strut of every non-passive run.

    ``ideal``: force = command (optionally lagged by tau).  The models of the
    ``actuators`` package (``hydraulic``, ``pneumatic``, ...): a parameter file
    (``param_set``) and overrides by name (``params``), driven through the
    force loop of ``[force_loop]``.  A key that does not apply to the kind is
    refused, even at its default value."""

    #: The kinds: "ideal" (force = command through MuJoCo's own first-order
    #: filter, no model states) and every dynamic model of the ``actuators``
    #: registry, driven through the force loop.
    IDEAL: typing.ClassVar[str] = "ideal"
    DYNAMIC: typing.ClassVar[tuple[str, ...]] = tuple(filter(IDEAL.__ne__, actuators.MODELS))
    KINDS: typing.ClassVar[tuple[str, ...]] = (IDEAL,) + DYNAMIC

    kind: Literal[KINDS] = IDEAL
    tau: float = Field(0.0, ge=0, description="ideal: first-order lag time constant [s] (0 = none)")
    param_set: Optional[str] = Field(None, description="dynamic models: file actuators/params/<kind>_<set>.toml (default: default)")
    params: dict[str, float] = Field(default_factory=dict, description="dynamic models: parameter overrides by name (SI)")

    @property
    def dynamic(self) -> bool:
        """True for a model of the ``actuators`` registry (states, force loop)."""
        return self.kind != self.IDEAL

    @model_validator(mode="after")
    def _by_kind(self):
        keys = ("param_set", "params") if not self.dynamic else ("tau",)
        wrong = [k for k in keys if k in self.model_fields_set]
        if wrong:
            applies = ("the ideal actuator" if self.dynamic else
                       f"the dynamic actuator models ({', '.join(self.DYNAMIC)})")
            verb = "apply" if len(wrong) > 1 else "applies"
            raise ValueError(f"{'/'.join(wrong)} {verb} to {applies} only, not kind = {self.kind!r}")
        return self

    def adapter_args(self) -> dict:
        """Keywords of ``actuation.make_adapter`` for this kind."""
        if not self.dynamic:
            return {"tau": self.tau}
        return {"param_set": self.param_set, "params": dict(self.params)}


class OutputConfig(Strict):
    record: bool = Field(True, description="write recording.rrd (rerun)")
    timeseries: Literal["csv", "parquet"] = Field("csv", description="timeseries file format")
    figures: bool = Field(True, description="write PNG figures of the four responses")
    trace: Literal["control", "physics"] = Field(
        "control", description="timeseries rows at every control step, or every physics step "
                               "(for slow control loops: metrics from the 1 kHz physics, not the 100 Hz samples)")
    trace_every: int = Field(1, ge=1, le=1_000_000,
                             description="the timeseries file keeps every n-th row (rows 0, n, 2n, ...) for long "
                                         "runs; metrics, figures and the recording use every row")


# ---- roads and controllers: one pydantic model per registered kind -----------

def _road_model(kind: str, cls) -> type[BaseModel]:
    hints = typing.get_type_hints(cls)
    fields: dict[str, Any] = {"kind": (Literal[kind], ...)}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else ...)
        desc = (f.metadata or {}).get("doc") if f.metadata else None
        fields[f.name] = (hints.get(f.name, Any), Field(default, description=desc))
    model = create_model(f"Road_{kind}", __base__=Strict, __doc__=(cls.__doc__ or "").strip(), **fields)
    return model


_ROAD_MODELS = {k: _road_model(k, c) for k, c in roads.ROAD_KINDS.items()}
RoadConfig = Annotated[Union[tuple(_ROAD_MODELS.values())], Field(discriminator="kind")]


from . import plugins  # noqa: E402  (needs NAME_PATTERN above)
_CONTROLLER_MODELS = plugins.CONTROLLER_MODELS   # grows with the registry (plugins.sync)
_CONTROLLER_MODELS.update({k: plugins._controller_model(k, c) for k, c in CONTROLLERS.items()})
# The generated models are module attributes, so a Scenario pickles (to a worker).
globals().update({m.__name__: m for m in (*_ROAD_MODELS.values(), *_CONTROLLER_MODELS.values())})
ControllerConfig = plugins.controller_union()


class Scenario(Strict):
    """A complete, validated scenario."""

    name: str = Field(..., pattern=NAME_PATTERN, max_length=MAX_NAME, description="also the default output folder runs/<name>/")
    description: str = ""
    seed: int = Field(0, ge=0, description="root seed of every random generator of the run")
    duration: PositiveFloat = Field(..., description="simulated time [s]")
    sim: SimConfig = SimConfig()
    rig: RigConfig = RigConfig()
    road: RoadConfig
    actuator: ActuatorConfig = ActuatorConfig()
    force_loop: ForceLoopParams = Field(ForceLoopParams(), description="desired force -> valve command (hydraulic/pneumatic)")
    controllers: list[ControllerConfig] = Field(..., min_length=1)
    sensors: SensorsConfig = Field(SensorsConfig(), description="sensor models per channel (default: exact)")
    daq: DAQConfig = Field(DAQConfig(), description="A/D and D/A converters (default: ideal)")
    faults: list[FaultConfig] = Field(default_factory=list, description="faults scheduled by time")
    output: OutputConfig = OutputConfig()
    plugins: list[str] = Field(default_factory=list, description="modules of user controllers, imported before "
                               "validation: a module name, or a .py file relative to the scenario")

    _base_dir: Optional[Path] = PrivateAttr(None)
    _source: str = PrivateAttr("<scenario>")
    #: Compiled models and the nominal rig (afc_mujoco.build), per scenario.
    _compiled: dict = PrivateAttr(default_factory=dict)
    #: Notes for the user (e.g. a key given by its old name).
    _notes: list = PrivateAttr(default_factory=list)

    def __getstate__(self):
        # Compiled models stay in their process: a worker compiles its own.
        state = super().__getstate__()
        private = dict(state.get("__pydantic_private__") or {})
        private["_compiled"] = {}
        return {**state, "__pydantic_private__": private}

    @property
    def base_dir(self) -> Path | None:
        """Folder that relative paths of the scenario (MJCF, road tables) start from."""
        return self._base_dir

    @property
    def source(self) -> str:
        """Where the scenario came from (its file, or ``<scenario>``)."""
        return self._source

    @property
    def compiled(self) -> dict:
        """This scenario's compiled models (kept by :mod:`afc_mujoco.build`)."""
        return self._compiled

    @property
    def notes(self) -> list[str]:
        """Notes from validation (e.g. a key given by its old name), one line each."""
        return list(self._notes)

    @model_validator(mode="after")
    def _not_too_long(self):
        n = self.duration / self.sim.control_timestep
        if n > MAX_CONTROL_STEPS:
            raise ValueError(f"duration / sim.control_timestep = {n:.3g} control steps; at most "
                             f"{MAX_CONTROL_STEPS:.0e} per run (the timeseries are kept in memory)")
        if self.n_control_steps < 2:
            raise ValueError(f"duration ({self.duration:g} s) must be at least two control steps "
                             f"(2 x sim.control_timestep = {2 * self.sim.control_timestep:g} s)")
        return self

    @field_validator("controllers")
    @classmethod
    def _unique_names(cls, v):
        names = [c.name or c.kind for c in v]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"run names must be unique (set `name`): {sorted(dup)} repeated")
        return v

    @property
    def n_control_steps(self) -> int:
        return int(math.floor(self.duration / self.sim.control_timestep + 1e-9))

    def run_names(self) -> list[str]:
        return [c.name or c.kind for c in self.controllers]

    def road_params(self) -> dict:
        """The road's parameters.  A ``seed`` only where the file sets one (else
        the road draws from the scenario's root seed); a road ``duration`` not
        set in the file is, for a chirp, the rest of the run after its ``start``."""
        params = self.road.model_dump(exclude={"kind"})
        if "seed" in params and "seed" not in self.road.model_fields_set:
            del params["seed"]
        # A half car's road at its speed: a road's own speed, and a pothole given by length alone
        # (its width is length / speed).
        if self.rig.speed is not None and (params.get("speed") is not None or (
                "speed" in params and params.get("length") is not None)):
            params["speed"] = self.rig.speed
        # A chirp sweeps over the whole run unless told otherwise.
        if self.road.kind == "chirp" and "duration" not in self.road.model_fields_set:
            params["duration"] = self.duration - params.get("start", 0.0)
        return params

    def road_seed(self) -> int | None:
        return None if "seed" in self.road.model_fields_set else self.seed


def scenario_schema() -> dict:
    """The JSON schema of a scenario file (the user controllers imported so far included)."""
    plugins.sync()
    return Scenario.model_json_schema()


def scenario_hash(sc: Scenario) -> str:
    """sha256 of the validated scenario (canonical JSON)."""
    blob = json.dumps(sc.model_dump(mode="json", exclude={"plugins"} if not sc.plugins else None),
                      sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()


# ---- loading -----------------------------------------------------------------

def _format_errors(exc: ValidationError, source: str) -> list[str]:
    lines = []
    for err in exc.errors():
        loc = list(err["loc"])
        # Drop the discriminator tag pydantic inserts after a union field.
        cleaned = []
        for i, part in enumerate(loc):
            if i > 0 and isinstance(part, str) and (
                    (loc[i - 1] == "road" and part in _ROAD_MODELS)
                    or (isinstance(loc[i - 1], int) and part in _CONTROLLER_MODELS)):
                continue
            cleaned.append(str(part))
        key = ".".join(cleaned) or "(top level)"
        msg = err["msg"]
        if isinstance(err.get("input"), WrongKind):
            msg = err["input"].message
        elif err["type"] == "extra_forbidden":
            msg = "unknown key" + did_you_mean(cleaned[-1] if cleaned else "",
                                                  model_keys(Scenario, loc, {**_ROAD_MODELS, **_CONTROLLER_MODELS}))
        elif err["type"] == "union_tag_invalid":
            known = roads.ROAD_KINDS if cleaned and cleaned[0] == "road" else CONTROLLERS
            msg = f"unknown kind {short_repr(err['ctx'].get('tag', err['input']))}; {known_names(err['ctx'].get('tag'), known)}"
        elif err["type"] == "literal_error" and isinstance(err.get("input"), str):
            msg = f"{err['msg']}, got {short_repr(err['input'])}{did_you_mean(err['input'], literals(err))}"
        elif err["type"] == "string_pattern_mismatch" and cleaned[-1:] == ["name"]:
            msg = (f"{short_repr(err['input'])} is not a safe name: letters, digits, '_', '.' and '-', "
                   "not starting with '.' or '-'")
        elif err["type"] == "value_error":
            msg = msg.removeprefix("Value error, ")
        elif err["type"] == "union_tag_not_found":
            msg = "missing `kind`"
        lines.append(f"{source}: {key}: {msg}")
    return lines


#: Keys renamed since earlier versions: (table, old, new); the old name is
#: accepted with a note.
RENAMED = (("rig", "params", "param_set"),)


def _renamed_keys(raw: dict, source: str) -> tuple[dict, list[str]]:
    notes = []
    for table, old, new in RENAMED:
        t = raw.get(table) if isinstance(raw, dict) else None
        if isinstance(t, dict) and old in t:
            if new in t:
                raise ScenarioError([f"{source}: {table}.{old}: give {table}.{new} only ({old} is its old name)"])
            t = dict(t)
            t[new] = t.pop(old)
            raw = {**raw, table: t}
            notes.append(f"{source}: note: {table}.{old} is now called {table}.{new}")
    return raw, notes


def parse_scenario(raw: dict, source: str = "<scenario>", base_dir: Path | None = None) -> Scenario:
    """Validate a raw dict (as read from TOML) into a :class:`Scenario`.

    Beyond the schema it checks what needs the file system or the physics
    libraries: the MJCF exists, the parameter set exists, the road builds (CSV
    tables are read).  Raises :class:`ScenarioError`.
    """
    raw, notes = _renamed_keys(raw, source)
    try:  # user controllers first: validation must know their kinds
        plugins.prepare(raw, base_dir)
    except ValueError as exc:
        raise ScenarioError([f"{source}: plugins: {exc}"]) from None
    try:
        sc = Scenario.model_validate(raw)
    except ValidationError as exc:
        raise ScenarioError(_format_errors(exc, source)) from None
    errors = []
    from . import build, rig as _rig
    from .halfcar.config import half_car_errors
    sc._base_dir = base_dir
    sc._notes = notes
    mjcf = assets.resolve_mjcf(sc.rig.mjcf, base_dir)
    problem = assets.file_refusal(mjcf, "MJCF")
    if problem is not None:
        errors.append(f"{source}: rig.mjcf: {problem}")
    if sc.rig.half_car:
        errors += [f"{source}: {e}" for e in half_car_errors(sc, mjcf)]
    elif sc.rig.param_set != "mjcf" and sc.rig.param_set not in _rig.param_sets():
        errors.append(f"{source}: rig.param_set: unknown parameter set {sc.rig.param_set!r}; "
                      f"known: {', '.join(_rig.param_sets())}, or \"mjcf\"")
    elif mjcf.is_file():
        try:  # the passive run reuses this compiled model
            build.validate_rig(sc)
            errors += [f"{source}: {e}" for e in payload_errors(sc.faults, build.nominal_rig(sc).sprung_mass)]
        except _rig.RigError as exc:   # a parameter's problem names the parameter (rig.mjcf: the file's)
            errors.append(f"{source}: {rig_blame(exc, sc.rig.overrides(), sc.rig.set_name())}: {exc}")
    try:
        road = roads.make_road(sc.road.kind, _road_params(sc, base_dir), seed=sc.road_seed())
    except (ValueError, OSError) as exc:
        errors.append(f"{source}: road: {exc}")
    else:
        import numpy as np
        t = np.linspace(0.0, sc.duration, 20001)
        with np.errstate(all="ignore"):
            z, zd, zdd = road(t)
        if not (np.all(np.isfinite(z)) and np.all(np.isfinite(zd)) and np.all(np.isfinite(zdd))):
            errors.append(f"{source}: road: the profile is not finite over the run")
        elif np.max(np.abs(z)) > MAX_ROAD_DISPLACEMENT:
            errors.append(f"{source}: road: the profile reaches {np.max(np.abs(z)):.3g} m; the rig's piston "
                          f"moves at most {MAX_ROAD_DISPLACEMENT} m")
    model = None
    if sc.actuator.dynamic:
        try:
            model = actuators.load(sc.actuator.kind, sc.actuator.param_set, **sc.actuator.params)
        except (ValueError, TypeError) as exc:
            errors.append(f"{source}: actuator: {exc}")
        else:
            if sc.sim.timestep > model.recommended_timestep:
                errors.append(
                    f"{source}: sim.timestep: the {model.name} actuator needs a physics timestep <= "
                    f"{model.recommended_timestep:.3g} s for RK4 to stay stable (got {sc.sim.timestep:g} s)")
            if sc.force_loop.compensation == "flow" and not model.supports_flow_feedforward:
                errors.append(f"{source}: {flow_refusal(model)}")
    elif "force_loop" in sc.model_fields_set:
        errors.append(f"{source}: force_loop: applies to the dynamic actuator models "
                      f"({', '.join(ActuatorConfig.DYNAMIC)}) only; the {sc.actuator.kind} actuator has no force loop")
    if not sc.rig.half_car:  # (the half car refuses every sensor and converter model)
        errors += [f"{source}: {e}" for e in measurement_errors(sc, raw, model)]
    supply = getattr(actuators.MODELS.get(sc.actuator.kind), "supply_pressure_param", None)
    for i, f in enumerate(sc.faults):
        if f.kind == "supply_pressure" and supply is None:
            errors.append(f"{source}: faults.{i}.kind: a supply_pressure fault needs an actuator with a supply "
                          f"pressure ({', '.join(ActuatorConfig.DYNAMIC)}); the {sc.actuator.kind} actuator has none")
    if not errors and not sc.rig.half_car:  # designs need a valid rig; they run once here and once per run
        errors += [f"{source}: {e}" for e in build.check_controllers(sc)]
    if errors:
        raise ScenarioError(errors)
    sc._source = source
    return sc


def rig_blame(exc, overrides: dict, set_name: str | None, load_set=None) -> str:
    """The scenario key a rig error names: ``rig.<parameter>`` for a parameter's (or a derived
    quantity's, the overridden parameter furthest from the set's value), else ``rig.mjcf``.
    load_set: the parameter set loader (default the quarter car's)."""
    from .rig.model import blamed_key, load_param_set
    try:
        nominal = (load_set or load_param_set)(set_name) if set_name else {}
    except ValueError:
        nominal = {}
    return blamed_key(exc, overrides, nominal)


def _chambered() -> list[str]:
    """The actuator kinds whose default model has chamber pressures (``pressure_force`` not None)."""
    out = []
    for kind in ActuatorConfig.DYNAMIC:
        try:
            m = actuators.load(kind)
            if m.pressure_force(m.initial_state(0.0)) is not None:
                out.append(kind)
        except Exception:  # noqa: BLE001  (a message helper: a model that cannot load is not listed)
            pass
    return out


def measurement_errors(sc: Scenario, raw: dict, model=None) -> list[str]:
    """Sensor and converter options that cannot act on this scenario, one line each naming the key
    (``sensors.profile`` when the value is the profile's default, not the file's):

    * a D/A converter (``daq.bits``) on the ideal strut without ``daq.dac_range``: the ideal strut's
      command is a force with no full scale of its own, so the converter's range must be stated
      [N]; a run without a strut (passive) has nothing to convert, so only a scenario with a run
      that drives the strut needs it;
    * ``daq.latency`` not shorter than the run (the first command would act after the run ends), or
      above 0 but rounding to no physics step (the latency is realised on the physics grid);
    * ``daq.anti_alias`` at or above half the physics rate 1 / (2 sim.timestep): the analogue filters
      run on the physics grid, which carries nothing above that, so the filter would be dropped (a
      corner between the sample rate's and the physics rate's Nyquist limits acts and is kept);
    * ``sensors.f_act.source = "pressure"`` on an actuator without chamber pressures (the ideal
      strut, or a model whose ``pressure_force`` is None): there is no pressure to read.

    model: the dynamic actuator model (None for the ideal strut or when it did not load)."""
    from .sensor_profiles import profile_daq
    errors = []
    profile = sc.sensors.profile
    daq = profile_daq(profile, sc.daq)
    given = sc.daq.model_fields_set

    def key(name: str) -> str:
        return f"daq.{name}" if name in given else "sensors.profile"

    drives = any(CONTROLLERS[c.kind].needs_actuator for c in sc.controllers)
    if daq.bits and daq.dac_range is None and not sc.actuator.dynamic and drives:
        what = (f"daq.bits: {daq.bits} bits put" if "bits" in given
                else f'sensors.profile: "{profile}" sets daq.bits = {daq.bits}, which puts')
        errors.append(f"{what} a D/A converter on the strut command, and the ideal strut has no full scale of its "
                      "own (its command is a force): give daq.dac_range [N], the largest force the converter "
                      "can command")
    h = sc.sim.timestep
    if daq.latency > 0:
        steps = int(round(daq.latency / h))
        n_phys = sc.n_control_steps * sc.sim.n_sub_steps
        realised = "" if steps * h == daq.latency else f" (realised as {steps * h:g} s on the physics grid)"
        if steps >= n_phys:
            errors.append(f"{key('latency')}: a latency of {daq.latency:g} s{realised} is not shorter than the run "
                          f"(duration = {sc.duration:g} s): no command would reach the strut before the run ends")
        elif steps == 0:
            errors.append(f"{key('latency')}: a latency of {daq.latency:g} s rounds to no delay: it is realised in "
                          f"whole physics steps (sim.timestep = {h:g} s); give 0 or more than {h / 2:g} s")
    nyquist = 0.5 / h
    if daq.anti_alias is not None and daq.anti_alias >= nyquist:
        errors.append(f"{key('anti_alias')}: a corner of {daq.anti_alias:g} Hz is not below half the physics rate "
                      f"(1 / (2 sim.timestep) = {nyquist:g} Hz): the filter runs on the physics grid, which "
                      f"carries nothing above that, so it would not act (the samples' Nyquist limit is "
                      f"{0.5 / sc.sim.control_timestep:g} Hz)")
    if sc.sensors.f_act.source == "pressure":
        chambers = model is not None and model.pressure_force(model.initial_state(0.0)) is not None
        if not chambers and (sc.actuator.dynamic is False or model is not None):
            f_act = ((raw.get("sensors") or {}).get("f_act") if isinstance(raw.get("sensors"), dict) else None)
            explicit = isinstance(f_act, dict) and "source" in f_act
            if explicit:
                what, fix = 'sensors.f_act.source: "pressure"', 'use source = "load_cell" or'
            else:
                what = f'sensors.profile: "{profile}" sets sensors.f_act.source = "pressure", which'
                fix = 'set sensors.f_act.source = "load_cell" or use'
            errors.append(f"{what} reads the strut force from chamber pressures, and the {sc.actuator.kind} "
                          f"actuator has none: {fix} an actuator with chambers ({', '.join(_chambered())})")
    return errors


def _road_params(sc: Scenario, base_dir: Path | None) -> dict:
    params = sc.road_params()
    if sc.road.kind == "csv" and base_dir is not None:
        p = Path(params["path"])
        if not p.is_absolute():
            params["path"] = str(base_dir / p)
    return params


def make_scenario_road(sc: Scenario):
    """The road profile object of a validated scenario."""
    return roads.make_road(sc.road.kind, _road_params(sc, sc.base_dir), seed=sc.road_seed())


def load_scenario(path: str | Path, overrides: list[str] | None = None) -> Scenario:
    """Read, override and validate a scenario file (a path, or a shipped name: see
    :mod:`afc_mujoco.paths`).  Raises :class:`ScenarioError`."""
    from .tomlio import read_toml
    from .paths import find_scenario
    path = find_scenario(path)   # as given, else shipped (afc_mujoco.paths)
    raw = read_toml(path)
    resolved: dict[str, str] = {}
    if overrides:
        raw = apply_overrides(raw, overrides, source=f"--set (over {path})", resolved=resolved)
    try:
        return parse_scenario(raw, source=str(path), base_dir=path.parent.resolve())
    except ScenarioError as exc:   # a key set by --set is the override's problem, not the file's
        raise ScenarioError(blame_overrides(exc.messages, str(path), resolved)) from None
