"""The identification study file: its validated model and loading it with each road's scenario.

See :mod:`afc_mujoco.studies.identify` for the model, the data and the training.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Literal, Optional

import numpy as np
from pydantic import Field, PositiveFloat, PrivateAttr, field_validator, model_validator

from ...errors import ScenarioError
from ...scenario import Scenario, load_scenario, scenario_hash
from ...strict import Strict
from ..common import check_size, count, read_study

__all__ = ["INPUTS", "OUTPUTS", "UNITS", "METHODS", "RoadRecord", "NoiseConfig", "DataConfig", "NetworkConfig",
           "BPConfig", "PSOConfig", "TrainingConfig", "OutputConfig", "IdentifyStudy", "load_identify_study",
           "study_hash"]

#: Network inputs (at k-1) and outputs (at k): timeseries columns.
INPUTS = ("z_r", "body_acc", "susp_defl")
OUTPUTS = ("body_acc", "susp_defl")
UNITS = {"z_r": "m", "body_acc": "m/s²", "susp_defl": "m"}
METHODS = ("bp", "pso", "pso_bp")

# Sizes (the shipped study, scenarios/studies/ch4_identify_utm_rig_150kg.toml, in brackets):
# generous for a real study, and a one-line error for a slip that would take hours or
# more memory than the machine has.
#: Most hidden neurons [3, the seed's]: a network of 1e8 asked for 1 TiB (the swarm of weight vectors).
MAX_HIDDEN = 1000
#: Largest swarm [50, the seed's].
MAX_PARTICLES = 10_000
#: Most loss evaluations per method and seed [10 000]: BP keeps one curve point per evaluation.
MAX_TRAINING_EVALUATIONS = 1_000_000
#: Most training seeds [5], and most comparison budgets [3].
MAX_SEEDS = 100
MAX_BUDGETS = 100
#: Most loss evaluations of every seed, per method [50 000]: the curves kept for the report.
MAX_CURVE_POINTS = 10_000_000
#: Largest hidden-layer activation array, particles x training pairs x hidden neurons
#: [50 x 1 400 x 3]: PSO evaluates the whole swarm over the data at once (200 MB in float64).
MAX_ACTIVATIONS = 25_000_000
#: Most road records [2].
MAX_ROADS = 100


class RoadRecord(Strict):
    name: str = Field(..., pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$", max_length=100, description="label of this record")
    scenario: str = Field(..., description="scenario TOML, relative to the study file")
    overrides: list[str] = Field(default_factory=list, description="key=value overrides of the scenario")
    run: Optional[str] = Field(None, description="the run (controller name) recorded; default: the only one")
    test_only: bool = Field(False, description="hold the whole record out (a separate road)")


class NoiseConfig(Strict):
    z_r: float = Field(1e-4, ge=0, description="road LVDT noise standard deviation [m]")
    body_acc: float = Field(0.02, ge=0, description="accelerometer noise standard deviation [m/s²]")
    susp_defl: float = Field(1e-4, ge=0, description="suspension LVDT noise standard deviation [m]")

    def std(self) -> np.ndarray:
        return np.array([getattr(self, c) for c in INPUTS])


class DataConfig(Strict):
    roads: list[RoadRecord] = Field(..., min_length=1, max_length=MAX_ROADS)
    sample_time: PositiveFloat = Field(0.01, description="DAQ sampling period [s]: a multiple of the control period")
    test_fraction: float = Field(0.3, ge=0, lt=1, description="held-out last fraction of each training road")

    @model_validator(mode="after")
    def _check(self):
        names = [r.name for r in self.roads]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"road names must be unique: {dup} repeated")
        if all(r.test_only for r in self.roads):
            raise ValueError("every road is test_only: nothing to train on")
        if self.test_fraction == 0 and not any(r.test_only for r in self.roads):
            raise ValueError("no held-out data: set test_fraction > 0 or a test_only road")
        return self


class NetworkConfig(Strict):
    hidden: int = Field(3, ge=1, le=MAX_HIDDEN, description="hidden neurons (the seed: 3)")
    range_margin: float = Field(0.1, ge=0, description="normalisation range: training min/max widened by this fraction of the span")


class BPConfig(Strict):
    lr: PositiveFloat = Field(0.5, description="learning rate α (seed: 0 < α < 1, set experimentally)")
    momentum: float = Field(0.9, ge=0, lt=1, description="momentum β")


class PSOConfig(Strict):
    n_particles: int = Field(50, ge=2, le=MAX_PARTICLES, description="swarm size (seed: 50)")
    c1: float = Field(1.25, ge=0, description="self-confidence factor (seed: 1.25)")
    c2: float = Field(1.25, ge=0, description="swarm-confidence factor (seed: 1.25)")
    w: float = Field(0.35, ge=0, description="inertia (seed: 0.35)")
    bound: PositiveFloat = Field(3.0, description="every weight searched in [-bound, bound]")
    v_max_frac: float = Field(0.2, gt=0, le=1, description="velocity clamp, fraction of the range")


class TrainingConfig(Strict):
    methods: list[Literal["bp", "pso", "pso_bp"]] = Field(["bp", "pso", "pso_bp"], min_length=2)
    seeds: list[int] = Field([0, 1, 2, 3, 4], min_length=1, max_length=MAX_SEEDS,
                             description="training seeds (models saved for the first)")
    evaluations: int = Field(10000, ge=1, le=MAX_TRAINING_EVALUATIONS,
                             description="loss evaluations over the training data per method and seed")
    budgets: list[int] = Field(default_factory=list, max_length=MAX_BUDGETS,
                               description="comparison budgets [evaluations] (default: 1/20, 1/4, 1 of the total)")
    pso_bp_split: float = Field(0.2, gt=0, lt=1, description="pso_bp: fraction of the budget spent by PSO")

    @field_validator("methods")
    @classmethod
    def _methods(cls, v):
        if "bp" not in v or "pso" not in v:
            raise ValueError("must include both 'bp' and 'pso' (they are compared)")
        if len(set(v)) != len(v):
            raise ValueError("must not repeat")
        return v

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v):
        if len(set(v)) != len(v) or any(s < 0 for s in v):
            raise ValueError("must be distinct and >= 0")
        return v

    @model_validator(mode="after")
    def _bounded(self):
        check_size("evaluations × len(seeds)", self.evaluations * len(self.seeds),
                   MAX_CURVE_POINTS, "loss evaluations per method")
        return self

    def budget_list(self) -> list[int]:
        if self.budgets:
            return sorted(set(self.budgets))
        return sorted({max(1, self.evaluations // 20), max(1, self.evaluations // 4), self.evaluations})


class OutputConfig(Strict):
    figures: bool = Field(True, description="write the PNG figures")


class IdentifyStudy(Strict):
    """An identification study (seed ch. 4)."""

    name: str = Field(..., pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$", max_length=100, description="also the default output folder runs/<name>/")
    description: str = ""
    seed: int = Field(0, ge=0, description="seed of the sensor noise")
    data: DataConfig
    noise: NoiseConfig = NoiseConfig()
    network: NetworkConfig = NetworkConfig()
    bp: BPConfig = BPConfig()
    pso: PSOConfig = PSOConfig()
    training: TrainingConfig = TrainingConfig()
    output: OutputConfig = OutputConfig()

    _source: str = PrivateAttr("<study>")
    _base_dir: Path = PrivateAttr(Path("."))
    _scenarios: list = PrivateAttr(default_factory=list)

    @model_validator(mode="after")
    def _budgets(self):
        p, tr = self.pso.n_particles, self.training
        if tr.evaluations < 2 * p:
            raise ValueError(f"training.evaluations ({tr.evaluations}) must allow at least one PSO "
                             f"iteration: >= 2 × pso.n_particles = {2 * p}")
        bad = [b for b in tr.budgets if not p <= b <= tr.evaluations]
        if bad:
            raise ValueError(f"training.budgets {bad} must lie in [pso.n_particles, training.evaluations] "
                             f"= [{p}, {tr.evaluations}]")
        if "pso_bp" in tr.methods and int(tr.pso_bp_split * tr.evaluations) // p < 1:
            raise ValueError("training.pso_bp_split × evaluations is below one swarm")
        return self

    @property
    def source(self) -> str:
        """The study file it was read from."""
        return self._source

    @property
    def scenarios(self) -> list[Scenario]:
        """The validated scenario of each road (loaded with the study)."""
        return self._scenarios


def load_identify_study(path: str | Path, overrides: list[str] | None = None) -> IdentifyStudy:
    """Read and validate a study file and the scenario of each road.

    ``overrides``: ``key=value`` strings on the study (``training.evaluations=2000``,
    ``data.roads.sine.overrides=["duration=3"]``).  Raises ScenarioError naming the file
    and the key.
    """
    path = Path(path)
    study = read_study(path, overrides, IdentifyStudy)
    study._source, study._base_dir = str(path), path.parent.resolve()
    errors, scenarios = [], []
    train_pairs = 0
    for i, road in enumerate(study.data.roads):
        where = f"{path}: data.roads.{i} ({road.name})"
        try:
            sc = load_scenario(study._base_dir / road.scenario, road.overrides)
        except ScenarioError as exc:
            errors += [f"{where}: {m}" for m in exc.messages]
            continue
        names = sc.run_names()
        if road.run is None and len(names) != 1:
            errors.append(f"{where}: run: the scenario has runs {names}: name the one to record")
        elif road.run is not None and road.run not in names:
            errors.append(f"{where}: run: no run {road.run!r} in the scenario (runs: {names})")
        ratio = study.data.sample_time / sc.sim.control_timestep
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            errors.append(f"{path}: data.sample_time: {study.data.sample_time} s is not a whole multiple of "
                          f"road {road.name!r}'s control period {sc.sim.control_timestep} s")
        elif sc.n_control_steps // round(ratio) < 10:
            errors.append(f"{where}: fewer than 10 samples at data.sample_time {study.data.sample_time} s")
        else:
            pairs = sc.n_control_steps // round(ratio)
            train_pairs += 0 if road.test_only else int(pairs * (1.0 - study.data.test_fraction))
        scenarios.append(sc)
    size = study.pso.n_particles * train_pairs * study.network.hidden
    if not errors and size > MAX_ACTIVATIONS:
        errors.append(f"{path}: pso.n_particles × network.hidden × training pairs (data.roads at data.sample_time) = "
                      f"{study.pso.n_particles} × {study.network.hidden} × {count(train_pairs)} = {count(size)} "
                      f"activations; at most {count(MAX_ACTIVATIONS)} (PSO evaluates the swarm over the data at once)")
    if errors:
        raise ScenarioError(errors)
    study._scenarios = scenarios
    return study


def study_hash(study: IdentifyStudy) -> str:
    blob = json.dumps({"study": study.model_dump(mode="json"),
                       "scenarios": [scenario_hash(s) for s in study.scenarios]}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()
