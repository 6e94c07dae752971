"""``afc-mujoco identify``: seed ch. 4 -- a 3-3-2 network identifies the quarter-car rig,
trained by back-propagation with momentum (eq. 2) and by particle swarm optimisation
(eqs. 3-6), compared at equal numbers of loss evaluations over several seeds.

    afc-mujoco identify scenarios/studies/ch4_identify_utm_rig_150kg.toml [--out DIR] [--set KEY=VALUE]

The model.  The seed's network has inputs "road profile, sprung mass acceleration and
suspension deflection" and outputs "sprung mass acceleration and suspension deflection"
but prints no lags; an output cannot be its own input at the same instant, so we read it
as a one-step-ahead NARX predictor (series-parallel: measured signals in, the prediction
one sample ahead out)::

    x_k = [z_r(k-1), body_acc(k-1), susp_defl(k-1)]     measured, noisy  [m, m/s², m]
    y_k = [body_acc(k), susp_defl(k)]                    measured, noisy  [m/s², m]
    ŷ_k = MLP(x_k)     3-3-2: bipolar-sigmoid hidden layer, linear outputs (intelligent.neural)

20 weights (3·3 + 3 + 3·2 + 2), the seed's "dimensions = 20".  Inputs and outputs are
normalised to [-1, 1] from the training data's range widened by ``network.range_margin``.
The trained model is also run *free* (parallel model: its own predictions fed back in
place of the measured body_acc and susp_defl, the measured road kept) on the held-out part.

The data.  Each ``[[data.roads]]`` entry names a scenario (a passive rig like the
chapter's: utm_rig with m_s 150 kg, m_u 35 kg), which is simulated; its body_acc,
susp_defl and z_r columns are sampled every ``data.sample_time`` (the DAQ rate) and get
independent Gaussian sensor noise of the stated standard deviations (``[noise]``), drawn
from ``default_rng([study.seed, road index])``.  Pairs never straddle two roads.  Per road
the first ``1 - test_fraction`` of the pairs train, the rest is held out; a road with
``test_only = true`` is held out whole.

Training.  Loss E = 1/(2p) Σ (ŷ - y)² in normalised units over the p training pairs
(eq. 1 as a mean).  A *loss evaluation* is one pass of one weight vector over the
training data; it is the unit of the budget ``training.evaluations`` every method gets:

``bp``      full-batch back-propagation with momentum (eq. 2): one evaluation (loss +
            gradient) per epoch; initial weights from ``default_rng([seed, 1])``
``pso``     global-best PSO (intelligent.pso, the seed's 50 particles, c1 = c2 = 1.25,
            w = 0.35) over the 20 weights in [-bound, bound]: n_particles evaluations
            per iteration (the initial swarm included); ``default_rng([seed, 2])``
``pso_bp``  the chapter's pseudo-code read as "BP with PSO": PSO for ``pso_bp_split`` of
            the budget (the same stream as ``pso``), then BP from its best weights

Each curve is the best loss found so far (a trainer keeps its best weights).  The
comparison is made at the budgets ``training.budgets`` (equal evaluations: the fair one),
at equal iterations (BP epochs vs PSO iterations: what "converges faster" may mean in
the chapter, PSO then spends n_particles times the work), and as the evaluations and
wall time to first reach the loss every method reaches at the end.  The verdicts are
strings computed from the medians over ``training.seeds``; whichever way they fall.

Outputs (folder ``--out``, default ``runs/<study name>/``), each written atomically once
everything has run: ``model_<method>.json`` (MLP.save; the first seed), ``metrics.json``,
``report.md``, ``training_curves.csv/.png``, ``dataset.csv``, ``predictions.csv``,
``identification.png`` (seed Figs. 6-9: actual vs identified, one-step-ahead),
``identification_free_run.png``, ``manifest.json``.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import math
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Literal, Optional

import numpy as np
from pydantic import (BaseModel, ConfigDict, Field, PositiveFloat, PrivateAttr, ValidationError, field_validator,
                      model_validator)

from .intelligent import MLP, BackProp, Normaliser, batch_loss, minimise
from . import assets as _assets
from .tomlio import read_toml
from .scenario import Scenario, ScenarioError, apply_overrides, load_scenario, scenario_hash

__all__ = ["IdentifyStudy", "load_identify_study", "RoadData", "record_dataset", "lagged", "Dataset",
           "build_dataset", "Curve", "bp_curve", "pso_curve", "pso_bp_curve", "best_within",
           "verdict", "IdentifyResult", "run_identify", "write_identify_outputs", "add_cli", "cli_main",
           "INPUTS", "OUTPUTS", "METHODS"]

#: Network inputs (at k-1) and outputs (at k): timeseries columns.
INPUTS = ("z_r", "body_acc", "susp_defl")
OUTPUTS = ("body_acc", "susp_defl")
UNITS = {"z_r": "m", "body_acc": "m/s²", "susp_defl": "m"}
METHODS = ("bp", "pso", "pso_bp")


# ---- the study file ------------------------------------------------------------

class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class RoadRecord(_Strict):
    name: str = Field(..., pattern=r"^[A-Za-z0-9_.-]+$", description="label of this record")
    scenario: str = Field(..., description="scenario TOML, relative to the study file")
    overrides: list[str] = Field(default_factory=list, description="key=value overrides of the scenario")
    run: Optional[str] = Field(None, description="the run (controller name) recorded; default: the only one")
    test_only: bool = Field(False, description="hold the whole record out (a separate road)")


class NoiseConfig(_Strict):
    z_r: float = Field(1e-4, ge=0, description="road LVDT noise standard deviation [m]")
    body_acc: float = Field(0.02, ge=0, description="accelerometer noise standard deviation [m/s²]")
    susp_defl: float = Field(1e-4, ge=0, description="suspension LVDT noise standard deviation [m]")

    def std(self) -> np.ndarray:
        return np.array([getattr(self, c) for c in INPUTS])


class DataConfig(_Strict):
    roads: list[RoadRecord] = Field(..., min_length=1)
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


class NetworkConfig(_Strict):
    hidden: int = Field(3, ge=1, description="hidden neurons (the seed: 3)")
    range_margin: float = Field(0.1, ge=0, description="normalisation range: training min/max widened by this fraction of the span")


class BPConfig(_Strict):
    lr: PositiveFloat = Field(0.5, description="learning rate α (seed: 0 < α < 1, set experimentally)")
    momentum: float = Field(0.9, ge=0, lt=1, description="momentum β")


class PSOConfig(_Strict):
    n_particles: int = Field(50, ge=2, description="swarm size (seed: 50)")
    c1: float = Field(1.25, ge=0, description="self-confidence factor (seed: 1.25)")
    c2: float = Field(1.25, ge=0, description="swarm-confidence factor (seed: 1.25)")
    w: float = Field(0.35, ge=0, description="inertia (seed: 0.35)")
    bound: PositiveFloat = Field(3.0, description="every weight searched in [-bound, bound]")
    v_max_frac: float = Field(0.2, gt=0, le=1, description="velocity clamp, fraction of the range")


class TrainingConfig(_Strict):
    methods: list[Literal["bp", "pso", "pso_bp"]] = Field(["bp", "pso", "pso_bp"], min_length=2)
    seeds: list[int] = Field([0, 1, 2, 3, 4], min_length=1, description="training seeds (models saved for the first)")
    evaluations: int = Field(10000, ge=1, description="loss evaluations over the training data per method and seed")
    budgets: list[int] = Field(default_factory=list, description="comparison budgets [evaluations] (default: 1/20, 1/4, 1 of the total)")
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

    def budget_list(self) -> list[int]:
        if self.budgets:
            return sorted(set(self.budgets))
        return sorted({max(1, self.evaluations // 20), max(1, self.evaluations // 4), self.evaluations})


class OutputConfig(_Strict):
    figures: bool = Field(True, description="write the PNG figures")


class IdentifyStudy(_Strict):
    """An identification study (seed ch. 4)."""

    name: str = Field(..., pattern=r"^[A-Za-z0-9_.-]+$", description="also the default output folder runs/<name>/")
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
    def scenarios(self) -> list[Scenario]:
        """The validated scenario of each road (loaded with the study)."""
        return self._scenarios


def _format(exc: ValidationError, source: str) -> list[str]:
    out = []
    for err in exc.errors():
        key = ".".join(str(p) for p in err["loc"]) or "(top level)"
        msg = "unknown key" if err["type"] == "extra_forbidden" else err["msg"].removeprefix("Value error, ")
        out.append(f"{source}: {key}: {msg}")
    return out



def load_identify_study(path: str | Path, overrides: list[str] | None = None) -> IdentifyStudy:
    """Read and validate a study file and the scenario of each road.

    ``overrides``: ``key=value`` strings on the study (``training.evaluations=2000``,
    ``data.roads.sine.overrides=["duration=3"]``).  Raises ScenarioError naming the file
    and the key.
    """
    path = Path(path)
    raw = read_toml(path)
    if overrides:
        raw = apply_overrides(raw, overrides, source=f"{path} (--set)")
    try:
        study = IdentifyStudy.model_validate(raw)
    except ValidationError as exc:
        raise ScenarioError(_format(exc, str(path))) from None
    study._source, study._base_dir = str(path), path.parent.resolve()
    errors, scenarios = [], []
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
        scenarios.append(sc)
    if errors:
        raise ScenarioError(errors)
    study._scenarios = scenarios
    return study


def study_hash(study: IdentifyStudy) -> str:
    blob = json.dumps({"study": study.model_dump(mode="json"),
                       "scenarios": [scenario_hash(s) for s in study.scenarios]}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


# ---- data ------------------------------------------------------------------------

@dataclass
class RoadData:
    """One road's record at the DAQ rate: clean and measured [z_r, body_acc, susp_defl]."""

    name: str
    t: np.ndarray          # (N,) [s]
    clean: np.ndarray      # (N, 3) simulated values [m, m/s², m]
    measured: np.ndarray   # (N, 3) with sensor noise
    n_train: int           # pairs 0..n_train-1 train, the rest is held out
    test_only: bool = False

    @property
    def n_pairs(self) -> int:
        return self.t.size - 1


def record_dataset(study: IdentifyStudy, log: Callable[[str], None] = lambda s: None) -> list[RoadData]:
    """Simulate each road's scenario and sample it with sensor noise."""
    from .simulation import simulate_run
    out = []
    std = study.noise.std()
    for i, (road, sc) in enumerate(zip(study.data.roads, study.scenarios)):
        index = 0 if road.run is None else sc.run_names().index(road.run)
        log(f"recording {road.name}: {sc.name}, run {sc.run_names()[index]}, {sc.duration:g} s")
        ts = simulate_run(sc, index).timeseries
        step = int(round(study.data.sample_time / sc.sim.control_timestep))
        clean = np.column_stack([ts[c][::step] for c in INPUTS])
        rng = np.random.default_rng([study.seed, i])
        measured = clean + rng.standard_normal(clean.shape) * std
        n_pairs = clean.shape[0] - 1
        n_train = 0 if road.test_only else int(math.floor((1.0 - study.data.test_fraction) * n_pairs))
        out.append(RoadData(road.name, ts["t"][::step].copy(), clean, measured, n_train, road.test_only))
    return out


def lagged(inputs: np.ndarray, outputs: np.ndarray, lag: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Regressors at k - lag and targets at k: X[j] = inputs[j], Y[j] = outputs[j + lag].

    inputs (N, n_in), outputs (N, n_out) sampled at the same instants; returns
    (N - lag, n_in), (N - lag, n_out).
    """
    inputs, outputs = np.atleast_2d(inputs), np.atleast_2d(outputs)
    if inputs.shape[0] != outputs.shape[0] or lag < 1 or inputs.shape[0] <= lag:
        raise ValueError(f"lagged: need equal lengths > lag >= 1, got {inputs.shape}, {outputs.shape}, lag {lag}")
    return inputs[:-lag], outputs[lag:]


def _pairs(road: RoadData, clean: bool = False) -> tuple[np.ndarray, np.ndarray]:
    z = road.clean if clean else road.measured
    return lagged(z, z[:, 1:])


@dataclass
class Dataset:
    roads: list[RoadData]
    X: np.ndarray          # training regressors (p, 3)
    Y: np.ndarray          # training targets (p, 2)
    in_norm: Normaliser
    out_norm: Normaliser


def _range(a: np.ndarray, margin: float) -> Normaliser:
    lo, hi = a.min(0), a.max(0)
    span = np.where(hi > lo, hi - lo, 1.0)
    return Normaliser(lo - margin * span, hi + margin * span)


def build_dataset(roads: list[RoadData], margin: float = 0.1) -> Dataset:
    """Training pairs of every road and the normalisation ranges from them."""
    xs, ys = [], []
    for r in roads:
        X, Y = _pairs(r)
        xs.append(X[:r.n_train])
        ys.append(Y[:r.n_train])
    X, Y = np.vstack(xs), np.vstack(ys)
    return Dataset(roads, X, Y, _range(X, margin), _range(Y, margin))


# ---- training --------------------------------------------------------------------

@dataclass
class Curve:
    """Best training loss found so far against the work done."""

    method: str
    seed: int
    iteration: np.ndarray     # weight updates done (BP epochs / PSO iterations) at each point
    evaluations: np.ndarray   # loss evaluations over the training data so far
    wall_time: np.ndarray     # [s] since the trainer started
    loss: np.ndarray          # best loss so far (normalised units, eq. 1 as a mean)
    weights: np.ndarray       # the best weights


def bp_curve(mlp: MLP, X: np.ndarray, Y: np.ndarray, evaluations: int, lr: float, momentum: float,
             seed: int = 0, method: str = "bp", _offset: tuple[int, int, float, float] | None = None) -> Curve:
    """Full-batch BP with momentum for ``evaluations`` epochs from ``mlp``'s weights."""
    opt = BackProp(mlp, lr=lr, momentum=momentum)
    n = int(evaluations)
    loss, wall = np.empty(n), np.empty(n)
    best_w, best = mlp.w.copy(), math.inf
    t0 = time.perf_counter()
    for k in range(n):
        w = mlp.w.copy()
        e = opt.step_batch(X, Y)          # loss of w (the weights before this update)
        if e < best:
            best, best_w = e, w
        loss[k], wall[k] = best, time.perf_counter() - t0
    it, ev = np.arange(n), np.arange(1, n + 1)
    if _offset is not None:
        i0, e0, w0, l0 = _offset
        it, ev, wall, loss = it + i0, ev + e0, wall + w0, np.minimum(loss, l0)
    return Curve(method, seed, it, ev, wall, loss, best_w)


def pso_curve(mlp: MLP, X: np.ndarray, Y: np.ndarray, evaluations: int, cfg: PSOConfig,
              rng: np.random.Generator, seed: int = 0, method: str = "pso") -> Curve:
    """PSO over the weights with at most ``evaluations`` loss evaluations."""
    p = cfg.n_particles
    times = []
    t0 = time.perf_counter()

    def f(W):
        e = batch_loss(mlp, W, X, Y)
        times.append(time.perf_counter() - t0)
        return e

    best_w, _, hist = minimise(f, mlp.n_weights, (-cfg.bound, cfg.bound), int(evaluations) // p - 1, rng,
                               n_particles=p, c1=cfg.c1, c2=cfg.c2, w=cfg.w, v_max_frac=cfg.v_max_frac)
    k = np.arange(hist.size)
    return Curve(method, seed, k, (k + 1) * p, np.asarray(times), hist.astype(float), best_w)


def pso_bp_curve(mlp: MLP, X, Y, evaluations: int, study: IdentifyStudy, rng, seed: int = 0) -> Curve:
    """PSO for ``pso_bp_split`` of the budget, then BP from its best weights."""
    p = study.pso.n_particles
    n_pso = (int(study.training.pso_bp_split * evaluations) // p) * p
    a = pso_curve(mlp, X, Y, n_pso, study.pso, rng, seed, "pso_bp")
    net = mlp.copy()
    net.w = a.weights
    b = bp_curve(net, X, Y, evaluations - int(a.evaluations[-1]), study.bp.lr, study.bp.momentum, seed,
                 "pso_bp", _offset=(int(a.iteration[-1]) + 1, int(a.evaluations[-1]), float(a.wall_time[-1]),
                                    float(a.loss[-1])))
    w = b.weights if b.loss[-1] < a.loss[-1] else a.weights
    return Curve("pso_bp", seed, *(np.concatenate([getattr(a, f), getattr(b, f)])
                                   for f in ("iteration", "evaluations", "wall_time", "loss")), w)


def best_within(curve: Curve, budget: float, by: str = "evaluations") -> float:
    """Best loss after at most ``budget`` evaluations (or iterations); nan before the first point."""
    axis = getattr(curve, by)
    j = int(np.searchsorted(axis, budget, side="right")) - 1
    return float(curve.loss[j]) if j >= 0 else math.nan


def _first_reach(curve: Curve, target: float) -> tuple[float, float]:
    hit = np.nonzero(curve.loss <= target)[0]
    if hit.size == 0:
        return math.inf, math.inf
    return float(curve.evaluations[hit[0]]), float(curve.wall_time[hit[0]])


def train_all(study: IdentifyStudy, data: Dataset, log: Callable[[str], None] = lambda s: None) -> dict:
    """Every method on every seed: {method: [Curve per seed]}."""
    sizes = (len(INPUTS), study.network.hidden, len(OUTPUTS))
    B = study.training.evaluations
    curves = {m: [] for m in study.training.methods}
    for seed in study.training.seeds:
        for m in study.training.methods:
            mlp = MLP(sizes, np.random.default_rng([seed, 1]), in_norm=data.in_norm, out_norm=data.out_norm)
            if m == "bp":
                c = bp_curve(mlp, data.X, data.Y, B, study.bp.lr, study.bp.momentum, seed)
            elif m == "pso":
                c = pso_curve(mlp, data.X, data.Y, B, study.pso, np.random.default_rng([seed, 2]), seed)
            else:
                c = pso_bp_curve(mlp, data.X, data.Y, B, study, np.random.default_rng([seed, 2]), seed)
            log(f"seed {seed} {m:<6}: loss {c.loss[-1]:.4g} after {int(c.evaluations[-1])} evaluations "
                f"({c.wall_time[-1]:.2f} s)")
            curves[m].append(c)
    return curves


# ---- comparison --------------------------------------------------------------------

def verdict(points: list, bp: list[float], pso: list[float], basis: str, wins: list[str] | None = None) -> str:
    """A sentence stating which method has the lower median loss at each comparison point."""
    lower = ["PSO" if q < b else "BP" if b < q else "tie" for b, q in zip(bp, pso)]
    detail = "; ".join(f"{pt}: BP {b:.3g} vs PSO {q:.3g}" + (f" (PSO lower in {w} seeds)" if wins else "")
                       for pt, b, q, w in zip(points, bp, pso, wins or [""] * len(points)))
    if all(x == "PSO" for x in lower):
        head = (f"PSO reaches a lower median training loss than BP at every point at equal {basis}: "
                "the chapter's claim that PSO converges faster than BP holds here")
    elif all(x == "BP" for x in lower):
        head = (f"BP reaches a lower median training loss than PSO at every point at equal {basis}: "
                "the chapter's claim that PSO converges faster than BP is not reproduced")
    else:
        head = f"mixed at equal {basis}: lower median loss by point " + ", ".join(
            f"{pt} {x}" for pt, x in zip(points, lower))
    return f"{head} ({detail})."


def compare(study: IdentifyStudy, curves: dict) -> dict:
    """The measured comparison: medians at equal evaluations, iterations, and to a target."""
    seeds = study.training.seeds
    p = study.pso.n_particles
    budgets = study.training.budget_list()
    med = lambda xs: float(np.median(xs))  # noqa: E731
    at = {m: [[best_within(c, b) for c in cs] for b in budgets] for m, cs in curves.items()}
    wins = [f"{sum(q < b for b, q in zip(at['bp'][i], at['pso'][i]))}/{len(seeds)}" for i in range(len(budgets))]
    eq_eval = {"budgets": budgets, "median_loss": {m: [med(v) for v in at[m]] for m in at},
               "loss_by_seed": {m: at[m] for m in at}, "pso_lower_in_seeds": wins}
    eq_eval["verdict"] = verdict([f"{b} evaluations" for b in budgets], eq_eval["median_loss"]["bp"],
                                 eq_eval["median_loss"]["pso"], "loss evaluations", wins)
    iters = [b // p - 1 for b in budgets]
    at_it = {m: [[best_within(c, i, "iteration") for c in curves[m]] for i in iters] for m in ("bp", "pso")}
    wins_it = [f"{sum(q < b for b, q in zip(at_it['bp'][i], at_it['pso'][i]))}/{len(seeds)}" for i in range(len(iters))]
    eq_it = {"iterations": iters, "median_loss": {m: [med(v) for v in at_it[m]] for m in at_it},
             "pso_lower_in_seeds": wins_it}
    eq_it["verdict"] = verdict([f"{i} iterations" for i in iters], eq_it["median_loss"]["bp"],
                               eq_it["median_loss"]["pso"], "iterations (BP epochs vs PSO iterations, "
                               f"PSO spending {p}x the evaluations)", wins_it)
    final = {m: med([c.loss[-1] for c in cs]) for m, cs in curves.items()}
    target = max(final.values())
    reach = {m: [_first_reach(c, target) for c in cs] for m, cs in curves.items()}
    to_target = {"target_loss": target,
                 "median_evaluations": {m: med([r[0] for r in rs]) for m, rs in reach.items()},
                 "median_wall_time_s": {m: med([r[1] for r in rs]) for m, rs in reach.items()}}
    e_bp, e_pso = to_target["median_evaluations"]["bp"], to_target["median_evaluations"]["pso"]
    faster = "PSO" if e_pso < e_bp else "BP" if e_bp < e_pso else "neither"
    to_target["verdict"] = (f"to the loss every method reaches at the end ({target:.3g}): median "
                            f"{e_bp:g} evaluations for BP, {e_pso:g} for PSO: {faster} gets there first.")
    return {"equal_evaluations": eq_eval, "equal_iterations": eq_it, "to_target": to_target,
            "final_median_loss": final, "verdict": eq_eval["verdict"]}


# ---- held-out errors -----------------------------------------------------------------

def free_run(mlp: MLP, road: RoadData, start: int) -> np.ndarray:
    """Parallel-model predictions of pairs start..end: the measured road, fed-back outputs."""
    z = road.measured
    y = z[start, 1:].tolist()
    out = np.empty((road.n_pairs - start, len(OUTPUTS)))
    for j, k in enumerate(range(start, road.n_pairs)):
        y = mlp.forward_sample([z[k, 0], y[0], y[1]])
        out[j] = y
    return out


def _errors(pred: np.ndarray, meas: np.ndarray, clean: np.ndarray) -> dict:
    out = {}
    for o, name in enumerate(OUTPUTS):
        rm = float(np.sqrt(np.mean((pred[:, o] - meas[:, o]) ** 2)))
        rc = float(np.sqrt(np.mean((pred[:, o] - clean[:, o]) ** 2)))
        sd = float(np.std(clean[:, o]))
        out[name] = {"rmse_vs_measured": rm, "rmse_vs_clean": rc,
                     "nrmse_vs_clean": rc / sd if sd > 0 else math.inf}
    return out


def held_out(study: IdentifyStudy, data: Dataset, curves: dict) -> dict:
    """One-step-ahead and free-run errors on the held-out pairs of every road."""
    sizes = (len(INPUTS), study.network.hidden, len(OUTPUTS))
    res = {"units": {o: UNITS[o] for o in OUTPUTS}, "roads": {}}
    Xt, Yt = [], []
    for r in data.roads:
        X, Y = _pairs(r)
        Xt.append(X[r.n_train:])
        Yt.append(Y[r.n_train:])
    Xt, Yt = np.vstack(Xt), np.vstack(Yt)
    probe = MLP(sizes, in_norm=data.in_norm, out_norm=data.out_norm, weights=curves["bp"][0].weights)
    res["test_loss"] = {m: {"by_seed": batch_loss(probe, np.array([c.weights for c in cs]), Xt, Yt).tolist()}
                        for m, cs in curves.items()}
    for m in res["test_loss"]:
        res["test_loss"][m]["median"] = float(np.median(res["test_loss"][m]["by_seed"]))
    U = data.out_norm.to_unit(Xt[:, 1:]) - data.out_norm.to_unit(Yt)
    res["test_loss"]["persistence"] = {"median": 0.5 * float(np.sum(U * U)) / U.shape[0]}
    for r in data.roads:
        X, Y = _pairs(r)
        _, Yc = _pairs(r, clean=True)
        s = r.n_train
        road = {"test_pairs": r.n_pairs - s, "persistence": _errors(X[s:, 1:], Y[s:], Yc[s:])}
        for m, cs in curves.items():
            net = MLP(sizes, in_norm=data.in_norm, out_norm=data.out_norm, weights=cs[0].weights)
            road[m] = {"seed": cs[0].seed, "one_step": _errors(net(X[s:]), Y[s:], Yc[s:]),
                       "free_run": _errors(free_run(net, r, s), Y[s:], Yc[s:])}
        res["roads"][r.name] = road
    return res


# ---- running a study -------------------------------------------------------------------

@dataclass
class IdentifyResult:
    study: IdentifyStudy
    data: Dataset
    curves: dict
    comparison: dict
    held_out: dict
    wall_time: float
    models: dict = field(default_factory=dict)   # method -> MLP of the first seed


def run_identify(study: IdentifyStudy, log: Callable[[str], None] = lambda s: None) -> IdentifyResult:
    """Record the data, train every method on every seed, compare, evaluate on held-out data."""
    t0 = time.perf_counter()
    roads = record_dataset(study, log)
    data = build_dataset(roads, study.network.range_margin)
    log(f"{data.X.shape[0]} training pairs from {sum(not r.test_only for r in roads)} road(s)")
    curves = train_all(study, data, log)
    sizes = (len(INPUTS), study.network.hidden, len(OUTPUTS))
    models = {m: MLP(sizes, in_norm=data.in_norm, out_norm=data.out_norm, weights=cs[0].weights)
              for m, cs in curves.items()}
    comparison = compare(study, curves)
    U = data.out_norm.to_unit(data.X[:, 1:]) - data.out_norm.to_unit(data.Y)
    comparison["persistence_train_loss"] = 0.5 * float(np.sum(U * U)) / U.shape[0]
    return IdentifyResult(study, data, curves, comparison, held_out(study, data, curves),
                          time.perf_counter() - t0, models)


# ---- outputs ------------------------------------------------------------------------------

def _finite(obj):
    """JSON-safe: non-finite floats become null (e.g. a target loss never reached)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def _metrics_doc(res: IdentifyResult) -> dict:
    st = res.study
    return {
        "study": st.name,
        "model": {"sizes": [len(INPUTS), st.network.hidden, len(OUTPUTS)], "n_weights": res.models["bp"].n_weights,
                  "inputs": [f"{c}(k-1)" for c in INPUTS], "outputs": [f"{c}(k)" for c in OUTPUTS],
                  "hidden_activation": "bipolar_sigmoid", "output_activation": "linear",
                  "sample_time_s": st.data.sample_time, "in_range": res.data.in_norm.to_dict(),
                  "out_range": res.data.out_norm.to_dict()},
        "data": {"noise_std": {c: getattr(st.noise, c) for c in INPUTS}, "noise_seed": st.seed,
                 "train_pairs": int(res.data.X.shape[0]),
                 "roads": {r.name: {"scenario": rr.scenario, "overrides": rr.overrides, "samples": int(r.t.size),
                                    "train_pairs": r.n_train, "test_pairs": r.n_pairs - r.n_train,
                                    "test_only": r.test_only}
                           for r, rr in zip(res.data.roads, st.data.roads)}},
        "training": {"methods": st.training.methods, "seeds": st.training.seeds,
                     "evaluations": st.training.evaluations, "bp": st.bp.model_dump(), "pso": st.pso.model_dump(),
                     "pso_bp_split": st.training.pso_bp_split,
                     "wall_time_s": {m: [float(c.wall_time[-1]) for c in cs] for m, cs in res.curves.items()}},
        "comparison": res.comparison,
        "held_out": res.held_out,
        "wall_time_s": round(res.wall_time, 3),
    }


def _report(res: IdentifyResult) -> str:
    st, cmp = res.study, res.comparison
    ms = list(res.curves)
    ee = cmp["equal_evaluations"]
    lines = [f"# {st.name}: PSO vs BP training of a 3-{st.network.hidden}-2 identification network",
             "", st.description, "",
             f"One-step-ahead NARX predictor, inputs z_r, body_acc, susp_defl at k-1, outputs body_acc, "
             f"susp_defl at k; {res.data.X.shape[0]} training pairs at {st.data.sample_time:g} s from "
             f"{', '.join(r.name for r in st.data.roads)}; noise std z_r {st.noise.z_r:g} m, body_acc "
             f"{st.noise.body_acc:g} m/s², susp_defl {st.noise.susp_defl:g} m; seeds {st.training.seeds}; "
             f"BP lr {st.bp.lr:g}, momentum {st.bp.momentum:g}; PSO {st.pso.n_particles} particles, "
             f"c1 {st.pso.c1:g}, c2 {st.pso.c2:g}, w {st.pso.w:g}, weights in ±{st.pso.bound:g}.", "",
             "## Verdict", "", f"- Equal loss evaluations: {ee['verdict']}",
             f"- Equal iterations: {cmp['equal_iterations']['verdict']}", f"- To target: {cmp['to_target']['verdict']}",
             "", "## Median best training loss at equal loss evaluations", "",
             "| evaluations | " + " | ".join(ms) + " | PSO lower than BP in |",
             "|---:|" + "---:|" * len(ms) + "---:|"]
    for i, b in enumerate(ee["budgets"]):
        lines.append(f"| {b} | " + " | ".join(f"{ee['median_loss'][m][i]:.4g}" for m in ms)
                     + f" | {ee['pso_lower_in_seeds'][i]} seeds |")
    ho = res.held_out
    lines += ["", f"Persistence baseline (ŷ_k = y_(k-1)): training loss {cmp['persistence_train_loss']:.4g}, "
              f"test loss {ho['test_loss']['persistence']['median']:.4g}; "
              "median test loss: " + ", ".join(f"{m} {ho['test_loss'][m]['median']:.4g}" for m in ms) + ".",
              "", f"## Held-out errors (first seed, {', '.join(OUTPUTS)}: NRMSE vs the noise-free signal)", "",
              "| road | model | one-step body_acc | one-step susp_defl | free-run body_acc | free-run susp_defl |",
              "|---|---|---:|---:|---:|---:|"]
    for rn, road in ho["roads"].items():
        p = road["persistence"]
        lines.append(f"| {rn} | persistence | {p['body_acc']['nrmse_vs_clean']:.3g} | "
                     f"{p['susp_defl']['nrmse_vs_clean']:.3g} | | |")
        for m in ms:
            o, f = road[m]["one_step"], road[m]["free_run"]
            lines.append(f"| {rn} | {m} | {o['body_acc']['nrmse_vs_clean']:.3g} | {o['susp_defl']['nrmse_vs_clean']:.3g}"
                         f" | {f['body_acc']['nrmse_vs_clean']:.3g} | {f['susp_defl']['nrmse_vs_clean']:.3g} |")
    lines += ["", "NRMSE = RMSE / standard deviation of the noise-free signal over the held-out part: 1 is no "
              "better than predicting its mean.  Free run: the network's own outputs fed back (parallel model) "
              "from the first held-out sample, the measured road kept.",
              "", "Wall times are measured on a shared machine: read the evaluation counts, not the seconds.", ""]
    return "\n".join(lines)


def _csv(header: list[str], rows) -> str:
    def cell(v):
        if isinstance(v, str):
            return v
        return "" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.12g}"
    return ",".join(header) + "\n" + "".join(",".join(cell(v) for v in row) + "\n" for row in rows)


def _curves_csv(curves: dict) -> str:
    rows = []
    for m, cs in curves.items():
        for c in cs:
            idx = np.unique(np.round(np.geomspace(1, c.loss.size, 300)).astype(int) - 1)
            rows += [(m, float(c.seed), float(c.iteration[j]), float(c.evaluations[j]), float(c.wall_time[j]),
                      float(c.loss[j])) for j in idx]
    return _csv(["method", "seed", "iteration", "evaluations", "wall_time_s", "best_loss"], rows)


def _dataset_csv(data: Dataset) -> str:
    rows = []
    for r in data.roads:
        for k in range(r.t.size):
            split = "train" if 1 <= k <= r.n_train else ("start" if k == 0 else "test")
            rows.append((r.name, r.t[k], split, *r.clean[k], *r.measured[k]))
    return _csv(["road", "t", "split", *INPUTS, *(f"{c}_measured" for c in INPUTS)], rows)


def _predictions(res: IdentifyResult) -> dict:
    out = {}
    for r in res.data.roads:
        X, Y = _pairs(r)
        p = {"t": r.t[1:], "measured": Y, "clean": _pairs(r, clean=True)[1]}
        for m, net in res.models.items():
            p[m] = net(X)
            fr = np.full_like(Y, np.nan)
            fr[r.n_train:] = free_run(net, r, r.n_train)
            p[m + "_free"] = fr
        out[r.name] = p
    return out


def _predictions_csv(res: IdentifyResult, preds: dict) -> str:
    ms = list(res.models)
    head = ["road", "t", "split"] + [f"{o}_measured" for o in OUTPUTS] + [f"{o}_clean" for o in OUTPUTS]
    for m in ms:
        head += [f"{o}_{m}" for o in OUTPUTS] + [f"{o}_{m}_free_run" for o in OUTPUTS]
    rows = []
    for r in res.data.roads:
        p = preds[r.name]
        for j in range(r.n_pairs):
            row = [r.name, p["t"][j], "train" if j < r.n_train else "test", *p["measured"][j], *p["clean"][j]]
            for m in ms:
                row += [*p[m][j], *p[m + "_free"][j]]
            rows.append(row)
    return _csv(head, rows)


def _png(fig) -> bytes:
    import matplotlib.pyplot as plt
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


COLOURS = {"bp": "tab:blue", "pso": "tab:red", "pso_bp": "tab:green"}


def curves_figure(res: IdentifyResult) -> bytes:
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    base = res.comparison["persistence_train_loss"]
    # pso_bp first: its PSO phase is the pso curve itself, which must stay visible on top.
    order = sorted(res.curves, key=lambda m: {"pso_bp": 0, "bp": 1, "pso": 2}[m])
    for ax, by, label in zip(axes, ("iteration", "evaluations", "wall_time"),
                             ("iterations (BP epochs / PSO swarm moves)", "loss evaluations over the training data",
                              "wall time [s]")):
        for m in order:
            cs = res.curves[m]
            style = "--" if m == "pso_bp" else "-"
            for i, c in enumerate(cs):
                x = getattr(c, by) + (1 if by == "iteration" else 0)
                ax.loglog(x, c.loss, color=COLOURS[m], alpha=0.35 if len(cs) > 1 else 1.0, linewidth=0.9,
                          linestyle=style, label=f"{m} ({len(cs)} seeds)" if i == 0 else None)
            if by != "wall_time" and len(cs) > 1:
                grid = np.unique(np.round(np.geomspace(1, cs[0].loss.size, 200)).astype(int) - 1)
                axis = getattr(cs[0], by)[grid]
                med = np.median([[best_within(c, a, by) for a in axis] for c in cs], axis=0)
                ax.loglog(axis + (1 if by == "iteration" else 0), med, color=COLOURS[m], linewidth=2.2,
                          linestyle=style)
        ax.axhline(base, color="k", linestyle=":", linewidth=1, label="persistence ŷ_k = y_(k-1)")
        ax.set_xlabel(label + (" + 1" if by == "iteration" else ""))
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("best training loss E (normalised)")
    axes[1].legend(fontsize=8)
    fig.suptitle(f"{res.study.name}: training curves (thick: median over seeds)", fontsize=10)
    fig.tight_layout()
    return _png(fig)


def identification_figure(res: IdentifyResult, preds: dict, free: bool = False) -> bytes:
    """Seed Figs. 6-9: actual vs identified body acceleration and suspension deflection."""
    plt = _plt()
    roads = res.data.roads
    fig, axes = plt.subplots(len(roads), 2, figsize=(13, 3.6 * len(roads)), squeeze=False)
    for row, r in zip(axes, roads):
        p = preds[r.name]
        t_split = p["t"][r.n_train] if r.n_train < r.n_pairs else None
        for o, ax in enumerate(row):
            ax.plot(p["t"], p["measured"][:, o], color="0.55", linewidth=1.6, label="actual (measured)")
            for m in res.models:
                ax.plot(p["t"], p[m + ("_free" if free else "")][:, o], color=COLOURS[m], linewidth=0.9,
                        linestyle="--" if m == "pso" else "-", label=f"identified, {m}")
            if t_split is not None:
                ax.axvspan(t_split, p["t"][-1], color="0.9", zorder=0, label="held out")
                if free:
                    ax.set_xlim(t_split, p["t"][-1])
            ax.set_ylabel(f"{OUTPUTS[o]} [{UNITS[OUTPUTS[o]]}]")
            ax.set_title(f"{r.name}: {'sprung mass acceleration' if o == 0 else 'suspension deflection'}", fontsize=9)
            ax.grid(True, alpha=0.3)
        row[0].legend(fontsize=7, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    mode = "free run (outputs fed back) on the held-out part" if free else "one-step-ahead prediction"
    fig.suptitle(f"{res.study.name}: actual vs identified, {mode} (seed {res.study.training.seeds[0]})", fontsize=10)
    fig.tight_layout()
    return _png(fig)


def _manifest(res: IdentifyResult, files: list[str]) -> dict:
    from .outputs import versions
    st = res.study
    return {"study": st.name, "study_file": st._source, "study_sha256": study_hash(st), "seed": st.seed,
            "training_seeds": st.training.seeds, "versions": versions(), "platform": platform.platform(),
            "argv": sys.argv, "wall_time_s": round(res.wall_time, 3),
            "scenarios": {r.name: {"file": r.scenario, "sha256": scenario_hash(s)}
                          for r, s in zip(st.data.roads, st.scenarios)},
            "files": files, "validated_study": st.model_dump(mode="json")}


def write_identify_outputs(res: IdentifyResult, out_dir: str | Path) -> list[Path]:
    """Write every output (each to a temporary name, then renamed)."""
    from .outputs import atomic_write
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []

    def put(name, data):
        atomic_write(out / name, data)
        written.append(out / name)

    st = res.study
    for m, net in res.models.items():
        written.append(net.save(out / f"model_{m}.json", meta={
            "study": st.name, "method": m, "seed": st.training.seeds[0], "study_sha256": study_hash(st),
            "inputs": [f"{c}(k-1)" for c in INPUTS], "outputs": [f"{c}(k)" for c in OUTPUTS],
            "sample_time_s": st.data.sample_time, "train_loss": float(res.curves[m][0].loss[-1]),
            "command": " ".join(["afc-mujoco", "identify", st._source])}))
    put("metrics.json", json.dumps(_finite(_metrics_doc(res)), indent=2, allow_nan=False) + "\n")
    put("report.md", _report(res))
    put("training_curves.csv", _curves_csv(res.curves))
    put("dataset.csv", _dataset_csv(res.data))
    preds = _predictions(res)
    put("predictions.csv", _predictions_csv(res, preds))
    if st.output.figures:
        put("training_curves.png", curves_figure(res))
        put("identification.png", identification_figure(res, preds))
        put("identification_free_run.png", identification_figure(res, preds, free=True))
    put("manifest.json", json.dumps(_manifest(res, [p.name for p in written]), indent=2) + "\n")
    return written


# ---- command line (wired into afc_mujoco.cli by add_cli / cli_main) ------------------------

def add_cli(subparsers) -> argparse.ArgumentParser:
    """Add the ``identify`` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser("identify", help="seed ch. 4: identify the rig with a 3-3-2 network, BP vs PSO",
                              description="Record the rig on the study's roads, train the network by BP and PSO "
                                          "over several seeds, compare at equal loss evaluations and write "
                                          "models, curves, plots and the report (scenarios/studies/README.md).")
    p.add_argument("study", type=Path, help="study TOML, e.g. scenarios/studies/ch4_identify_utm_rig_150kg.toml")
    p.add_argument("--out", type=Path, help="output folder [runs/<study name>/]")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a study key, e.g. --set training.evaluations=2000 (repeatable)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=cli_main)
    return p



def cli_main(args) -> int:
    """Run ``afc-mujoco identify``; bad input raises ScenarioError (the CLI prints it, exit 2)."""
    study = load_identify_study(_assets.resolve_named(args.study, "studies"), args.overrides)
    log = (lambda s: None) if getattr(args, "quiet", False) else (lambda s: print(s, file=sys.stderr, flush=True))
    res = run_identify(study, log)
    out = args.out if args.out is not None else Path("runs") / study.name
    files = write_identify_outputs(res, out)
    cmp = res.comparison
    print(f"equal loss evaluations: {cmp['equal_evaluations']['verdict']}")
    print(f"equal iterations: {cmp['equal_iterations']['verdict']}")
    print(cmp["to_target"]["verdict"])
    print(f"held-out test loss (median over seeds): " + ", ".join(
        f"{m} {v['median']:.4g}" for m, v in res.held_out["test_loss"].items()))
    print(f"wrote {len(files)} files to {out}/ ({res.wall_time:.1f} s)")
    return 0
