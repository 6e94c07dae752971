"""The optimisation study file: its validated model, and loading it with its base scenario.

See :mod:`afc_mujoco.studies.optimise` for the evaluations, the front and the choice.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Optional

from pydantic import Field, PositiveFloat, field_validator, model_validator

from ...errors import ScenarioError
from ...metrics import METRIC_KEYS
from ...scenario import apply_overrides, parse_scenario
from ...strict import Strict
from ...tomlio import read_toml, toml_value
from ..common import MAX_EVALUATIONS, MAX_POPULATION, MAX_TUNED, check_size, read_study, unique_keys

__all__ = ["OBJECTIVE_METRICS", "Variable", "ChoiceConfig", "OptimiseStudy", "EvalJob", "LoadedStudy",
           "load_optimise_study", "match_run"]

# MAX_EVALUATIONS (population x (generations + 1); the shipped study uses 144), MAX_POPULATION
# and MAX_TUNED: see afc_mujoco.studies.common.

#: Metrics that can be minimised (lift_off_time is "larger is better" and often undefined).
OBJECTIVE_METRICS = tuple(k for k in METRIC_KEYS if k != "lift_off_time")


def _metric(name: str) -> str:
    if name not in OBJECTIVE_METRICS:
        raise ValueError(f"unknown metric {name!r}; known: {', '.join(OBJECTIVE_METRICS)}")
    return name


class Variable(Strict):
    key: str = Field(..., pattern=r"^[A-Za-z0-9_]+(\.[A-Za-z0-9_]+)*$",
                     description="key of the tuned run, e.g. pid.kp or afc.estimator.mass_ratio")
    low: float = Field(..., description="lower bound [unit of the key]")
    high: float = Field(..., description="upper bound [unit of the key]")

    @model_validator(mode="after")
    def _order(self):
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.high > self.low):
            raise ValueError(f"need finite low < high, got low = {self.low}, high = {self.high}")
        return self


class ChoiceConfig(Strict):
    rule: Literal["min", "closest_to_ideal"] = Field("min", description="how the chosen point is picked from the front")
    metric: str = Field("body_acc_rms", description="min: the metric minimised")
    limits: dict[str, float] = Field(default_factory=dict, description="min: metric <= value constraints")

    @field_validator("metric")
    @classmethod
    def _m(cls, v):
        return _metric(v)

    @field_validator("limits")
    @classmethod
    def _l(cls, v):
        for k, x in v.items():
            _metric(k)
            if not math.isfinite(x):
                raise ValueError(f"{k}: limit must be finite")
        return v


class OptimiseStudy(Strict):
    """A NSGA-II search over the gains of one run of a scenario."""

    name: str = Field(..., pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$", max_length=100, description="also the default output folder runs/<name>/")
    description: str = ""
    scenario: str = Field(..., description="base scenario TOML, relative to the study file")
    run: str = Field(..., description="name (or kind) of the run of the base scenario to tune")
    duration: Optional[PositiveFloat] = Field(None, description="simulated time of an evaluation [s] (default: the scenario's)")
    overrides: list[str] = Field(default_factory=list, description="key=value overrides of the base scenario")
    seed: int = Field(0, ge=0, description="seed of NSGA-II")
    population: int = Field(16, ge=4, description="NSGA-II population size")
    generations: int = Field(8, ge=1, description="offspring generations after the initial population")
    variables: list[Variable] = Field(..., min_length=1, max_length=MAX_TUNED)
    objectives: list[str] = Field(["body_acc_rms", "susp_defl_peak", "dynamic_tyre_load_ratio"], min_length=2)
    penalty: PositiveFloat = Field(1.0e6, description="every objective of a failed evaluation")
    compare: list[str] = Field(["passive", "pid"], description="runs written beside the chosen one (base runs or kinds)")
    choice: ChoiceConfig = ChoiceConfig()
    figures: bool = Field(True, description="write pareto.png")

    @field_validator("objectives")
    @classmethod
    def _objectives(cls, v):
        for m in v:
            _metric(m)
        if len(set(v)) != len(v):
            raise ValueError("must not repeat")
        return v

    @model_validator(mode="after")
    def _bounded(self):
        check_size("population × (generations + 1)", self.population * (self.generations + 1), MAX_EVALUATIONS,
                   "evaluations")
        check_size("population", self.population, MAX_POPULATION, "individuals per generation")
        return self

    @field_validator("variables")
    @classmethod
    def _unique(cls, v):
        unique_keys(v)
        return v


@dataclass(frozen=True)
class EvalJob:
    """One point to simulate (what a worker receives): the scenario, its gains as overrides."""

    raw: dict
    overrides: list[str]
    source: str
    base_dir: str
    objectives: tuple[str, ...]


@dataclass
class LoadedStudy:
    """A validated study and its base scenario, ready to evaluate."""

    spec: OptimiseStudy
    source: str                 # the study file as named
    scenario_path: Path
    base_raw: dict              # the base scenario with duration/overrides applied (all runs)
    run_raw: dict               # base_raw with controllers filtered to the tuned run
    run_name: str
    run_kind: str
    sha256: str

    @property
    def keys(self) -> list[str]:
        return [v.key for v in self.spec.variables]

    def overrides(self, x) -> list[str]:
        return [f"controllers.{self.run_name}.{v.key}={toml_value(float(xi))}"
                for v, xi in zip(self.spec.variables, x)]

    def job(self, x) -> "EvalJob":
        return EvalJob(self.run_raw, self.overrides(x), f"{self.scenario_path} (optimise)",
                       str(self.scenario_path.parent.resolve()), tuple(self.spec.objectives))


def match_run(entry, run: str) -> bool:
    """Whether a ``[[controllers]]`` entry is the run named (or of the kind) ``run``."""
    return isinstance(entry, dict) and (entry.get("name") or entry.get("kind")) == run


def load_optimise_study(path: str | Path, overrides: list[str] | None = None) -> LoadedStudy:
    """Read and validate a study file, its base scenario, and the variables at their bounds.

    ``overrides`` (``--set``) apply to the study (``population=6``, ``duration=0.5``).
    Raises ScenarioError naming the file and the key.
    """
    path = Path(path)
    spec = read_study(path, overrides, OptimiseStudy)
    sc_path = path.parent / spec.scenario
    if not sc_path.is_file():
        raise ScenarioError([f"{path}: scenario: file not found: {sc_path}"])
    base = read_toml(sc_path)
    extra = list(spec.overrides) + ([f"duration={toml_value(float(spec.duration))}"] if spec.duration else [])
    if extra:
        try:
            base = apply_overrides(base, extra, source=f"{path}: overrides")
        except ScenarioError as exc:
            raise ScenarioError(exc.messages) from None
    ctrls = base.get("controllers") if isinstance(base.get("controllers"), list) else []
    hits = [c for c in ctrls if match_run(c, spec.run)]
    names = [c.get("name") or c.get("kind") for c in ctrls if isinstance(c, dict)]
    if len(hits) != 1:
        raise ScenarioError([f"{path}: run: no run {spec.run!r} in {sc_path} (runs: {names})"])
    run_raw = dict(base, controllers=[copy.deepcopy(hits[0])])
    base_dir = sc_path.parent.resolve()
    errors = []
    try:
        sc = parse_scenario(run_raw, source=f"{sc_path}", base_dir=base_dir)
    except ScenarioError as exc:
        raise ScenarioError([f"{path}: scenario: {m}" for m in exc.messages]) from None
    ctrl = sc.controllers[0]
    run_name = ctrl.name or ctrl.kind
    for i, v in enumerate(spec.variables):
        for value in (v.low, 0.5 * (v.low + v.high), v.high):
            try:
                parse_scenario(apply_overrides(run_raw, [f"controllers.{run_name}.{v.key}={toml_value(value)}"],
                                               source=f"{path}: variables.{i}"),
                               source=f"{path}: variables.{i} ({v.key} = {value:g})", base_dir=base_dir)
            except ScenarioError as exc:
                errors += exc.messages
                break
    kinds = _controller_kinds()
    for i, name in enumerate(spec.compare):
        if name == run_name:
            continue
        if not any(match_run(c, name) for c in ctrls) and name not in kinds:
            errors.append(f"{path}: compare.{i}: {name!r} is neither a run of {sc_path} ({names}) "
                          f"nor a controller kind")
    if spec.choice.limits and spec.choice.rule != "min":
        errors.append(f"{path}: choice.limits: apply to rule = \"min\" only")
    if errors:
        raise ScenarioError(errors)
    blob = json.dumps({"study": spec.model_dump(mode="json"), "scenario": base}, sort_keys=True, default=str)
    return LoadedStudy(spec, str(path), sc_path, base, run_raw, run_name, ctrl.kind,
                       hashlib.sha256(blob.encode()).hexdigest())


def _controller_kinds() -> set[str]:
    from ...controllers import CONTROLLERS
    return set(CONTROLLERS)
