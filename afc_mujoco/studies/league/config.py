"""The league suite file: its validated model, and loading it into the cases it runs.

See :mod:`afc_mujoco.studies.league` for the format and what is run.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Optional

import numpy as np
from pydantic import Field, PositiveFloat, field_validator, model_validator

from ...errors import ScenarioError
from ...metrics import METRIC_KEYS
from ...scenario import apply_overrides, make_scenario_road, parse_scenario
from ...strict import Strict
from ...tomlio import toml_value
from ..common import MAX_EVALUATIONS, MAX_POPULATION, MAX_TUNED, check_size, count, read_study, unique_keys

__all__ = ["LIMIT_METRICS", "SCORE_METRICS", "Gain", "Scheme", "RoadCase", "Plant", "Tuning", "Claim",
           "LeagueSuite", "League", "load_league", "is_afc", "NOMINAL", "MODEL_KINDS", "MODEL_SUFFIX", "MAX_SEEDS", "DrivenRoad", "driven_road", "same_road"]

#: What a limit may bound: every metric but lift-off time, and the peak force command
#: |f_cmd| [N] (the controller's demand, before the strut; "command within range").
LIMIT_METRICS = tuple(k for k in METRIC_KEYS if k != "lift_off_time") + ("f_cmd_peak",)
#: What the objective may weigh (ratios to passive: passive must not be zero).
SCORE_METRICS = ("body_disp_rms", "body_disp_peak", "body_acc_rms", "body_acc_peak", "body_acc_wk_rms",
                 "susp_defl_rms", "susp_defl_peak", "tyre_defl_rms", "tyre_defl_peak", "dynamic_tyre_load_ratio")
NAME = r"^[A-Za-z0-9_.-]+$"
#: The name of a ``model_design`` scheme's model-only design: ``<name>_model``.
MODEL_SUFFIX = "_model"
#: The plant as designed (no change); always evaluated, first.
NOMINAL = "nominal"
# Sizes (see afc_mujoco.studies.common for MAX_POPULATION, MAX_EVALUATIONS per tuned scheme
# and MAX_TUNED gains per scheme).  The shipped leagues in brackets.
#: Most training or test roads [3 and 9]: each is validated, and run by every scheme.
MAX_ROADS = 100
#: Most plant changes [4] and schemes [15]: every scheme runs every test road under each plant.
MAX_PLANTS = 100
MAX_SCHEMES = 100
#: Most simulations of one league (tuning, reference, checks and test runs) [~2500]: each
#: one's metrics are kept for league.csv and the report.
MAX_SIMULATIONS = 1_000_000
#: Most optimiser seeds per scheme [3]: each repeats the scheme's whole tuning.
MAX_SEEDS = 100
#: Controller kinds that have a linear design the league can optimise on the linear model
#: (``model_design``; :mod:`afc_mujoco.model_design`).
MODEL_KINDS = ("lqr", "hinf")


def is_afc(kind: str) -> bool:
    """Whether a controller kind carries an AFC loop (every such kind has "afc" in its name)."""
    return "afc" in kind


class Gain(Strict):
    key: str = Field(..., pattern=r"^[A-Za-z0-9_]+(\.[A-Za-z0-9_]+)*$",
                     description="key of the scheme's controller table, e.g. kp or pid.kp")
    low: float = Field(..., description="lower bound [unit of the key]")
    high: float = Field(..., description="upper bound [unit of the key]")
    scale: Literal["linear", "log"] = Field("linear", description="how the optimiser's [0, 1] maps onto the bounds")

    @model_validator(mode="after")
    def _order(self):
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.high > self.low):
            raise ValueError(f"{self.key}: need finite low < high, got low = {self.low}, high = {self.high}")
        if self.scale == "log" and self.low <= 0:
            raise ValueError(f"{self.key}: a log scale needs low > 0, got {self.low}")
        return self

    def value(self, u: float) -> float:
        """The gain at the optimiser's coordinate u in [0, 1] [unit of the key]."""
        u = min(1.0, max(0.0, float(u)))
        if self.scale == "log":
            return float(math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low))))
        return float(self.low + u * (self.high - self.low))


class Scheme(Strict):
    name: str = Field(..., pattern=NAME, description="run name in the league")
    controller: dict = Field(..., description="the [[controllers]] table of the scheme (kind and fixed keys)")
    tune: list[Gain] = Field(default_factory=list, max_length=MAX_TUNED,
                             description="tuned keys; none: run as given (a reference)")
    model_design: bool = Field(False, description="lqr, hinf: first optimise the tuned keys on the linear model "
                                                  "(no rig run); every seed's tuning starts from that design, "
                                                  "and the league also reports it untuned as <name>_model")
    model_margin: float = Field(1.0, gt=0, le=1, description="model_design: the linear model designs for each "
                                                                 "limit times this factor (the linear model has no "
                                                                 "tyre lift-off, valve or bump stop: it is optimistic)")
    note: str = ""

    @model_validator(mode="after")
    def _model(self):
        if "model_margin" in self.model_fields_set and not self.model_design:
            raise ValueError("model_margin: acts only with model_design = true")
        if self.model_design and self.kind not in MODEL_KINDS:
            raise ValueError(f"model_design: only the model-based kinds {', '.join(MODEL_KINDS)} have a linear "
                             f"design to optimise, not {self.kind!r}")
        if self.model_design and not self.tune:
            raise ValueError("model_design: needs tune keys (the keys the model design optimises)")
        return self

    @field_validator("controller")
    @classmethod
    def _kind(cls, v):
        if not isinstance(v.get("kind"), str):
            raise ValueError("needs a kind")
        if "name" in v:
            raise ValueError("name: set the scheme's name, not the controller's")
        return v

    @field_validator("tune")
    @classmethod
    def _unique(cls, v):
        unique_keys(v)
        return v

    @property
    def kind(self) -> str:
        return self.controller["kind"]


class RoadCase(Strict):
    name: str = Field(..., pattern=NAME)
    duration: PositiveFloat = Field(..., description="simulated time [s]")
    seed: int = Field(0, ge=0, description="the case's scenario seed (a random road draws from it)")
    road: dict = Field(..., description="the [road] table")


class Plant(Strict):
    """A plant change the designs did not know: scenario overrides, absolute or relative to nominal."""

    name: str = Field(..., pattern=NAME)
    set: list[str] = Field(default_factory=list, description="key=value overrides")
    scale: dict[str, PositiveFloat] = Field(default_factory=dict, description="key -> factor on its nominal value")
    add: dict[str, float] = Field(default_factory=dict, description="key -> offset to its nominal value [its unit]")

    @model_validator(mode="after")
    def _some(self):
        if not (self.set or self.scale or self.add):
            raise ValueError("a plant change needs set, scale or add")
        return self


class Tuning(Strict):
    method: Literal["ga", "de"] = Field("ga", description="pymoo single-objective GA or DE, constrained")
    population: int = Field(8, ge=2, description="individuals per generation")
    generations: int = Field(4, ge=0, description="generations after the initial one")
    objective: dict[str, PositiveFloat] = Field({"body_acc_rms": 1.0, "body_disp_rms": 1.0},
                                                description="metric -> weight of its ratio to passive")
    penalty: PositiveFloat = Field(100.0, description="objective of a failed evaluation")
    seeds: int = Field(1, ge=1, description="optimiser seeds: every tuned scheme is tuned once per seed "
                                            "(the suite's seed, seed + 1, ...), each with the whole budget")

    @model_validator(mode="after")
    def _bounded(self):
        check_size("population × (generations + 1)", self.budget, MAX_EVALUATIONS, "evaluations per scheme")
        check_size("seeds", self.seeds, MAX_SEEDS, "optimiser seeds")
        check_size("population", self.population, MAX_POPULATION, "individuals per generation")
        return self

    @field_validator("objective")
    @classmethod
    def _metrics(cls, v):
        if not v:
            raise ValueError("needs at least one metric")
        for k in v:
            if k not in SCORE_METRICS:
                raise ValueError(f"unknown metric {k!r}; known: {', '.join(SCORE_METRICS)}")
        return v

    @property
    def budget(self) -> int:
        """Evaluations per tuned scheme (each on every training road)."""
        return self.population * (self.generations + 1)


class Claim(Strict):
    """The claim put beside what was measured (the seed's: > 70 % vs passive, ~50 % vs PID)."""

    vs_passive: float = Field(70.0, description="claimed reduction vs passive [%]")
    vs_baseline: float = Field(50.0, description="claimed reduction vs the best tuned non-AFC baseline [%]")
    metrics: list[str] = Field(["body_acc_rms", "body_disp_rms"], min_length=1)
    source: str = "the seed: body acceleration and displacement reduced > 70 % vs passive and ~50 % vs PID"


class LeagueSuite(Strict):
    name: str = Field(..., pattern=NAME, description="also the default output folder runs/<name>/")
    description: str = ""
    seed: int = Field(0, ge=0, description="first seed of the optimiser (the same for every scheme; "
                                           "tuning.seeds counts up from it)")
    base: dict = Field(default_factory=dict, description="scenario keys shared by every case (sim, rig, actuator...)")
    tuning: Tuning = Tuning()
    limits: dict[str, PositiveFloat] = Field(default_factory=dict, description="metric -> upper bound")
    train: list[RoadCase] = Field(..., min_length=1, max_length=MAX_ROADS)
    test: list[RoadCase] = Field(..., min_length=1, max_length=MAX_ROADS)
    plants: list[Plant] = Field(default_factory=list, max_length=MAX_PLANTS)
    schemes: list[Scheme] = Field(..., min_length=2, max_length=MAX_SCHEMES)
    claim: Claim = Claim()
    figures: bool = True

    @field_validator("limits")
    @classmethod
    def _limits(cls, v):
        for k in v:
            if k not in LIMIT_METRICS:
                raise ValueError(f"unknown metric {k!r}; known: {', '.join(LIMIT_METRICS)}")
        return v

    @field_validator("base")
    @classmethod
    def _base(cls, v):
        bad = sorted(set(v) & {"name", "duration", "seed", "road", "controllers", "faults"})
        if bad:
            raise ValueError(f"{', '.join(bad)}: set per road, scheme or plant, not in base")
        return v

    @model_validator(mode="after")
    def _names(self):
        derived = [f"{s.name}{MODEL_SUFFIX}" for s in self.schemes if s.model_design]
        clash = sorted(set(derived) & {s.name for s in self.schemes})
        if clash:
            raise ValueError(f"schemes: {clash} is the name of a model_design scheme's model-only design; "
                             "pick another name")
        for what, items in (("schemes", self.schemes), ("plants", self.plants),
                            ("train/test roads", self.train + self.test)):
            names = [x.name for x in items]
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise ValueError(f"{what}: names must be unique: {dup} repeated")
        if NOMINAL in [p.name for p in self.plants]:
            raise ValueError(f"plants: {NOMINAL!r} is the unchanged plant, always run; pick another name")
        if not any(s.kind == "passive" for s in self.schemes):
            raise ValueError("schemes: needs a passive scheme (the reference of every ratio)")
        n = self.simulations
        if n > MAX_SIMULATIONS:
            tuned = sum(1 for s in self.schemes if s.tune)
            raise ValueError(f"{tuned} tuned schemes × {self.tuning.seeds} seeds × {self.tuning.budget} "
                             f"evaluations × {len(self.train)} training roads + every design × "
                             f"{len(self.test)} test roads × {len(self.plants) + 1} plants = {count(n)} "
                             f"simulations; at most {count(MAX_SIMULATIONS)}")
        return self

    @model_validator(mode="after")
    def _model_rig(self):
        if self.base.get("rig", {}).get("kind", "quarter_car") != "quarter_car":
            bad = [f"schemes.{i}.model_design" for i, s in enumerate(self.schemes) if s.model_design]
            if bad:
                raise ValueError(f"{bad[0]}: the linear-model design (afc_mujoco.model_design) is the quarter "
                                 "car's; on this rig kind tune the scheme on the rig (drop model_design)")
        return self

    @property
    def simulations(self) -> int:
        """Most simulations of the whole league: tuning (every seed), the passive reference and each
        scheme's check on the training roads, and every scheme on every test road under every plant,
        per seed for a tuned scheme (the league runs a case that repeats once)."""
        tuned = sum(1 for s in self.schemes if s.tune)
        schemes = len(self.schemes) + sum(1 for s in self.schemes if s.model_design)
        designs = schemes - tuned + tuned * self.tuning.seeds
        return (tuned * self.tuning.seeds * self.tuning.budget * len(self.train) + len(self.train)
                + designs * (len(self.train) + len(self.test) * (len(self.plants) + 1)))


@dataclass
class League:
    """A validated suite, its plants resolved to overrides, ready to run."""

    spec: LeagueSuite
    source: str
    base_dir: str
    sha256: str
    plant_overrides: dict[str, list[str]] = field(default_factory=dict)   # nominal first

    @property
    def seeds(self) -> list[int]:
        """The optimiser seeds: the suite's seed, seed + 1, ... (``tuning.seeds`` of them)."""
        return [self.spec.seed + k for k in range(self.spec.tuning.seeds)]

    @property
    def passive(self) -> Scheme:
        return next(s for s in self.spec.schemes if s.kind == "passive")

    def raw(self, scheme: Scheme, road: RoadCase, plant: str = NOMINAL, x=None) -> dict:
        """The scenario of one case: base, road, the scheme with gains ``x`` (optimiser coordinates
        in [0, 1]; None: as given), then the plant change."""
        raw = copy.deepcopy(self.spec.base)
        raw.update(name=f"{self.spec.name}.{scheme.name}.{road.name}.{plant}", duration=road.duration,
                   seed=road.seed, road=copy.deepcopy(road.road),
                   controllers=[dict(copy.deepcopy(scheme.controller), name=scheme.name)])
        sets = gain_overrides(scheme, x) + self.plant_overrides[plant]
        if sets:
            raw = apply_overrides(raw, sets, source=f"{self.source}: {scheme.name} on {road.name} ({plant})")
        return raw


def gain_overrides(scheme: Scheme, x) -> list[str]:
    """``controllers.0.<key>=<value>`` for the gains at coordinates ``x`` (exact TOML floats)."""
    if x is None:
        return []
    return [f"controllers.0.{g.key}={toml_value(g.value(u))}" for g, u in zip(scheme.tune, x)]


def _nominal(base: dict, key: str) -> float:
    """The nominal value of a rig or actuator parameter, as the base scenario has it."""
    parts = key.split(".")
    if parts[0] == "rig" and len(parts) == 2:
        rig = base.get("rig", {})
        if parts[1] in rig:
            return float(rig[parts[1]])
        if rig.get("kind") == "half_car":
            from ...halfcar.model import DEFAULT_SET, load_param_set
            values = load_param_set(rig.get("param_set", DEFAULT_SET))
        else:
            from ...rig import load_param_set
            values = load_param_set(rig.get("param_set", "alleyne_hedrick"))
        if parts[1] in values:
            return float(values[parts[1]])
    elif parts[:2] == ["actuator", "params"] and len(parts) == 3:
        act = base.get("actuator", {})
        if parts[2] in act.get("params", {}):
            return float(act["params"][parts[2]])
        from actuators.parameters import param_file
        path = param_file(act.get("kind", "ideal"), act.get("param_set") or "default")
        if path.is_file():
            with path.open("rb") as f:
                values = tomllib.load(f)
            if parts[2] in values:
                return float(values[parts[2]])
    raise ValueError(f"{key}: no nominal value (rig.<parameter> or actuator.params.<parameter> of the base)")


#: Most samples of the common time grid on which two roads' profiles are compared.
OVERLAP_SAMPLES = 200_001
#: Two profiles closer than this fraction of their peak over the common grid are one road.
OVERLAP_TOLERANCE = 1e-9


@dataclass(frozen=True)
class DrivenRoad:
    """The road one case drives, as generated: the profile object (kind, every parameter with
    its default filled in, the effective seed), how long it is driven [s] and the physics
    timestep it is sampled at [s]."""

    road: object
    duration: float
    timestep: float


def driven_road(sc) -> DrivenRoad:
    """The road a validated scenario drives (:func:`afc_mujoco.scenario.make_scenario_road`)."""
    return DrivenRoad(make_scenario_road(sc), sc.duration, sc.sim.timestep)


def same_road(a: DrivenRoad, b: DrivenRoad) -> str | None:
    """Why two cases drive the same road over the time both run, or None.

    Two checks, because a file can spell one road two ways.  The profile objects equal:
    the same kind and every parameter, defaults and the effective seed included (a road-level
    ``seed`` or the case's), so bit for bit the same profile; the scenario's duration is not
    one of them, so a shorter run drives a prefix of the longer one.  Else the profiles
    (z and dz/dt) sampled on a common grid over the shorter run: equal to round-off there
    and not zero throughout, the shorter run drives what the longer one drove (the rig is
    causal), whatever the parameters say (a ``three_bumps`` of one height is a ``bump``).
    """
    try:
        equal = bool(a.road == b.road)
    except (TypeError, ValueError):   # a plugin road holding arrays: compare the profiles only
        equal = False
    if equal:
        seed = getattr(a.road, "seed", None)
        return f"the same {a.road.kind} road" + (f" (seed {seed})" if seed is not None else "")
    horizon = min(a.duration, b.duration)
    n = min(OVERLAP_SAMPLES, int(horizon / min(a.timestep, b.timestep)) + 1)
    t = np.linspace(0.0, horizon, max(n, 2))
    with np.errstate(all="ignore"):
        za, zda, _ = a.road(t)
        zb, zdb, _ = b.road(t)
    peak = max(float(np.max(np.abs(za))), float(np.max(np.abs(zb))))
    peak_d = max(float(np.max(np.abs(zda))), float(np.max(np.abs(zdb))))
    if peak > 0 and np.max(np.abs(za - zb)) <= OVERLAP_TOLERANCE * peak \
            and np.max(np.abs(zda - zdb)) <= OVERLAP_TOLERANCE * peak_d:
        return f"the same profile over the first {horizon:g} s"
    return None


def load_league(path: str | Path, overrides: list[str] | None = None) -> League:
    """Read and validate a suite: every road, every plant and every scheme at its bounds build a
    valid scenario; train and test roads do not overlap.  Raises ScenarioError naming file and key."""
    path = Path(path)
    spec = read_study(path, overrides, LeagueSuite)
    src = str(path)
    lg = League(spec, src, str(path.parent.resolve()),
                hashlib.sha256(json.dumps(spec.model_dump(mode="json"), sort_keys=True).encode()).hexdigest(),
                {NOMINAL: []})
    errors: list[str] = []
    plants: dict[str, list[str]] = {NOMINAL: []}
    for i, p in enumerate(spec.plants):
        sets = list(p.set)
        try:
            sets += [f"{k}={toml_value(_nominal(spec.base, k) * f)}" for k, f in p.scale.items()]
            sets += [f"{k}={toml_value(_nominal(spec.base, k) + d)}" for k, d in p.add.items()]
        except ValueError as exc:
            errors.append(f"{src}: plants.{i}: {exc}")
            continue
        plants[p.name] = sets
    lg.plant_overrides = plants
    if errors:
        raise ScenarioError(errors)

    def check(raw_fn, where: str):
        try:
            return parse_scenario(raw_fn(), source=f"{src}: {where}", base_dir=Path(lg.base_dir))
        except ScenarioError as exc:
            errors.extend(exc.messages)
        return None

    roads: dict[tuple[str, int], DrivenRoad] = {}
    for group, items in (("train", spec.train), ("test", spec.test)):
        for i, r in enumerate(items):
            sc = check(lambda: lg.raw(lg.passive, r), f"{group}.{i} ({r.name})")
            if sc is not None:
                roads[(group, i)] = driven_road(sc)
    for i, tr in enumerate(spec.train):
        for j, te in enumerate(spec.test):
            a, b = roads.get(("train", i)), roads.get(("test", j))
            why = same_road(a, b) if a is not None and b is not None else None
            if why:
                errors.append(f"{src}: test.{j} ({te.name}): drives the training road train.{i} ({tr.name}): "
                              f"{why}; train and test roads must not overlap")
    strut = next((s for s in spec.schemes if s.kind != "passive"), lg.passive)
    for name in list(plants)[1:]:
        check(lambda: lg.raw(strut, spec.train[0], name), f"plants ({name})")
    for i, s in enumerate(spec.schemes):
        for u in (0.0, 0.5, 1.0):
            before = len(errors)
            check(lambda: lg.raw(s, spec.train[0], x=[u] * len(s.tune)),
                  f"schemes.{i} ({s.name}" + (f", tune at {u:g} of its bounds)" if s.tune else ")"))
            if len(errors) > before or not s.tune:
                break
    if errors:
        raise ScenarioError(list(dict.fromkeys(errors)))
    return lg
