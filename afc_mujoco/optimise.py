"""``afc-mujoco optimise``: multi-objective search of a scheme's gains by NSGA-II (pymoo) --
the MOGA study of the seed's publication list ("Estimation Parameters of Hybrid Control
Schemes For Suspension System: A MOGA Approach", Zain et al., CIM07).

    afc-mujoco optimise scenarios/studies/moga_pid_afc_bump_utm_rig.toml [--workers N] [--out DIR] [--set KEY=VALUE]

A study names a base scenario, the run to tune, the keys of that run with bounds
(``pid.kp``, ``afc.estimator.mass_ratio``...), the objectives (metrics of
:mod:`afc_mujoco.metrics`, all minimised: e.g. body_acc_rms, susp_defl_peak -- the
suspension travel -- and dynamic_tyre_load_ratio), the population, generations and seed.

One evaluation = the base scenario (with the study's ``duration`` and ``overrides``),
its controllers filtered to the tuned run only, plus ``controllers.<run>.<key>=<value>``
for each variable (values as exact TOML, so a float arrives bit for bit), validated like
``--set`` and simulated by :func:`~afc_mujoco.simulation.simulate_run`.  An evaluation that
fails (the run diverges, an invalid value, a non-finite metric) gets ``penalty`` on every
objective, is recorded with its message, and never enters the front.

NSGA-II: pymoo's defaults (SBX crossover, polynomial mutation, duplicate elimination),
``population`` individuals, ``generations`` offspring generations after the initial one:
population × (generations + 1) evaluations; ``seed`` seeds pymoo.  ``--workers N`` (N > 1)
evaluates each generation on a spawned process pool (:mod:`afc_mujoco.executors`; workers
headless); the evaluations are deterministic and independent, so every file but
manifest.json is byte-identical whatever N.

The Pareto front is the non-dominated set of *all* successful evaluations (an archive:
NSGA-II's last population may have lost some).  The chosen point, by ``[choice]``:

``min``               least ``metric`` among the front's points meeting every ``limits``
                      (metric <= value); if none meets them, the point of least total
                      relative violation (``limits_met = false`` in the outputs)
``closest_to_ideal``  the front's point nearest the ideal point, objectives scaled to
                      [0, 1] over the front (a compromise or "knee" rule)

Outputs (``--out``, default ``runs/<study name>/``), written atomically at the end:
``evaluations.csv``, ``pareto_front.csv``, ``pareto.png`` (pairwise objective plots),
``chosen_scenario.toml`` (the base scenario with the chosen gains filled in, beside the
``compare`` runs, e.g. passive and pid, at the evaluation's duration: ``afc-mujoco run``
reproduces the chosen point), ``metrics.json`` (front, chosen point, and the written
scenario re-simulated as a check), ``report.md``, ``manifest.json``.
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import io
import json
import math
import os
import platform
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Literal, Optional

import numpy as np
from pydantic import (BaseModel, ConfigDict, Field, PositiveFloat, ValidationError,
                      field_validator, model_validator)

from .metrics import METRIC_KEYS
from . import assets as _assets
from .tomlio import read_toml, toml_key, toml_value
from .scenario import ScenarioError, apply_overrides, parse_scenario

__all__ = ["OptimiseStudy", "Variable", "ChoiceConfig", "load_optimise_study", "LoadedStudy", "EvalJob",
           "evaluate", "non_dominated", "choose", "toml_document", "OptimiseResult", "run_optimise",
           "write_optimise_outputs", "add_cli", "cli_main", "OBJECTIVE_METRICS"]

#: Metrics that can be minimised (lift_off_time is "larger is better" and often undefined).
OBJECTIVE_METRICS = tuple(k for k in METRIC_KEYS if k != "lift_off_time")


# ---- the study file ------------------------------------------------------------

class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _metric(name: str) -> str:
    if name not in OBJECTIVE_METRICS:
        raise ValueError(f"unknown metric {name!r}; known: {', '.join(OBJECTIVE_METRICS)}")
    return name


class Variable(_Strict):
    key: str = Field(..., pattern=r"^[A-Za-z0-9_]+(\.[A-Za-z0-9_]+)*$",
                     description="key of the tuned run, e.g. pid.kp or afc.estimator.mass_ratio")
    low: float = Field(..., description="lower bound [unit of the key]")
    high: float = Field(..., description="upper bound [unit of the key]")

    @model_validator(mode="after")
    def _order(self):
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.high > self.low):
            raise ValueError(f"need finite low < high, got low = {self.low}, high = {self.high}")
        return self


class ChoiceConfig(_Strict):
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


class OptimiseStudy(_Strict):
    """A NSGA-II search over the gains of one run of a scenario."""

    name: str = Field(..., pattern=r"^[A-Za-z0-9_.-]+$", description="also the default output folder runs/<name>/")
    description: str = ""
    scenario: str = Field(..., description="base scenario TOML, relative to the study file")
    run: str = Field(..., description="name (or kind) of the run of the base scenario to tune")
    duration: Optional[PositiveFloat] = Field(None, description="simulated time of an evaluation [s] (default: the scenario's)")
    overrides: list[str] = Field(default_factory=list, description="key=value overrides of the base scenario")
    seed: int = Field(0, ge=0, description="seed of NSGA-II")
    population: int = Field(16, ge=4, description="NSGA-II population size")
    generations: int = Field(8, ge=1, description="offspring generations after the initial population")
    variables: list[Variable] = Field(..., min_length=1)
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

    @field_validator("variables")
    @classmethod
    def _unique(cls, v):
        keys = [x.key for x in v]
        dup = sorted({k for k in keys if keys.count(k) > 1})
        if dup:
            raise ValueError(f"keys must be unique: {dup} repeated")
        return v


def _format(exc: ValidationError, source: str) -> list[str]:
    out = []
    for err in exc.errors():
        key = ".".join(str(p) for p in err["loc"]) or "(top level)"
        msg = "unknown key" if err["type"] == "extra_forbidden" else err["msg"].removeprefix("Value error, ")
        out.append(f"{source}: {key}: {msg}")
    return out





def toml_document(doc: dict, header: str = "") -> str:
    """A TOML document of ``doc``: scalars first, then tables, then arrays of tables (whose
    entries' nested tables are inline).  ``tomllib.loads`` gives ``doc`` back exactly."""
    lines = [("# " + h if h else "#") for h in header.splitlines()] if header else []
    scal = {k: v for k, v in doc.items() if not isinstance(v, dict) and not _is_table_array(v)}
    lines += [f"{toml_key(k)} = {toml_value(v)}" for k, v in scal.items()]

    def table(prefix: str, d: dict):
        inner = {k: v for k, v in d.items() if not isinstance(v, dict)}
        lines.extend(["", f"[{prefix}]"] + [f"{toml_key(k)} = {toml_value(v)}" for k, v in inner.items()])
        for k, v in d.items():
            if isinstance(v, dict):
                table(f"{prefix}.{toml_key(k)}", v)

    for k, v in doc.items():
        if isinstance(v, dict):
            table(toml_key(k), v)
    for k, v in doc.items():
        if _is_table_array(v):
            for entry in v:
                lines += ["", f"[[{toml_key(k)}]]"] + [f"{toml_key(a)} = {toml_value(b)}" for a, b in entry.items()]
    return "\n".join(lines) + "\n"


def _is_table_array(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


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


def _match(entry, run: str) -> bool:
    return isinstance(entry, dict) and (entry.get("name") or entry.get("kind")) == run


def load_optimise_study(path: str | Path, overrides: list[str] | None = None) -> LoadedStudy:
    """Read and validate a study file, its base scenario, and the variables at their bounds.

    ``overrides`` (``--set``) apply to the study (``population=6``, ``duration=0.5``).
    Raises ScenarioError naming the file and the key.
    """
    path = Path(path)
    raw = read_toml(path)
    if overrides:
        raw = apply_overrides(raw, overrides, source=f"{path} (--set)")
    try:
        spec = OptimiseStudy.model_validate(raw)
    except ValidationError as exc:
        raise ScenarioError(_format(exc, str(path))) from None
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
    hits = [c for c in ctrls if _match(c, spec.run)]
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
        if not any(_match(c, name) for c in ctrls) and name not in kinds:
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
    from .controllers import CONTROLLERS
    return set(CONTROLLERS)


# ---- one evaluation (runs in a worker) -------------------------------------------------

@dataclass(frozen=True)
class EvalJob:
    raw: dict
    overrides: list[str]
    source: str
    base_dir: str
    objectives: tuple[str, ...]


def evaluate(job: EvalJob) -> dict:
    """Simulate one point: {"status": "ok"|"failed", "metrics": {...}|None, "message": str, "wall_time": s}."""
    os.environ.setdefault("MUJOCO_GL", "disable")
    from .simulation import SimulationError, simulate_run
    t0 = time.perf_counter()
    try:
        sc = parse_scenario(apply_overrides(job.raw, job.overrides, source=job.source), source=job.source,
                            base_dir=Path(job.base_dir))
        m = simulate_run(sc, 0).metrics
    except (SimulationError, ScenarioError, ArithmeticError, ValueError) as exc:
        text = "; ".join(exc.messages) if isinstance(exc, ScenarioError) else f"{type(exc).__name__}: {exc}"
        return {"status": "failed", "metrics": None, "message": " ".join(text.split())[:500],
                "wall_time": time.perf_counter() - t0}
    metrics = {k: float(m[k]) for k in METRIC_KEYS}
    bad = [k for k in job.objectives if not math.isfinite(metrics[k])]
    if bad:
        return {"status": "failed", "metrics": metrics, "message": f"non-finite objective(s) {bad}",
                "wall_time": time.perf_counter() - t0}
    return {"status": "ok", "metrics": metrics, "message": "", "wall_time": time.perf_counter() - t0}


# ---- front and choice ----------------------------------------------------------------------

def non_dominated(F: np.ndarray) -> np.ndarray:
    """Mask of the rows of F (n, m) that no other row dominates (all <=, one <), minimising."""
    F = np.asarray(F, dtype=float)
    le = np.all(F[:, None, :] <= F[None, :, :], axis=2)
    lt = np.any(F[:, None, :] < F[None, :, :], axis=2)
    dominated_by = le & lt                      # [j, i]: row j dominates row i
    return ~dominated_by.any(axis=0)


def choose(F: np.ndarray, metrics: list[dict], choice: ChoiceConfig, objectives: list[str]) -> tuple[int, dict]:
    """Index of the chosen front point and a note on how it was chosen."""
    F = np.asarray(F, dtype=float)
    if choice.rule == "closest_to_ideal":
        lo, hi = F.min(axis=0), F.max(axis=0)
        span = np.where(hi > lo, hi - lo, 1.0)
        d = np.linalg.norm((F - lo) / span, axis=1)
        return int(np.argmin(d)), {"rule": "closest_to_ideal", "distance": float(d.min())}
    vals = np.array([m[choice.metric] for m in metrics])
    viol = np.zeros(len(metrics))
    for k, lim in choice.limits.items():
        x = np.array([m[k] for m in metrics])
        viol += np.maximum(0.0, x - lim) / max(abs(lim), 1e-12)
    ok = viol == 0
    if ok.any():
        i = int(np.flatnonzero(ok)[np.argmin(vals[ok])])
        return i, {"rule": "min", "metric": choice.metric, "limits": dict(choice.limits), "limits_met": True}
    i = int(np.lexsort((vals, viol))[0])
    return i, {"rule": "min", "metric": choice.metric, "limits": dict(choice.limits), "limits_met": False,
               "note": "no front point meets the limits: the least total relative violation was taken"}


# ---- the chosen scenario --------------------------------------------------------------------

def _absolute_paths(raw: dict, base_dir: Path) -> dict:
    """Relative file references of a scenario made absolute (the file is written elsewhere)."""
    raw = copy.deepcopy(raw)
    rig = raw.get("rig")
    if isinstance(rig, dict) and isinstance(rig.get("mjcf"), str) and not Path(rig["mjcf"]).is_absolute():
        if (base_dir / rig["mjcf"]).is_file():
            rig["mjcf"] = str((base_dir / rig["mjcf"]).resolve())
    road = raw.get("road")
    if isinstance(road, dict) and road.get("kind") == "csv" and isinstance(road.get("path"), str):
        if not Path(road["path"]).is_absolute():
            road["path"] = str((base_dir / road["path"]).resolve())
    return raw


def chosen_scenario(st: LoadedStudy, x) -> dict:
    """The base scenario with the chosen gains, beside the ``compare`` runs."""
    tuned = apply_overrides(st.run_raw, st.overrides(x), source="chosen")["controllers"][0]
    ctrls, names = [], set()
    base_ctrls = st.base_raw.get("controllers", [])
    for name in st.spec.compare:
        entry = next((copy.deepcopy(c) for c in base_ctrls if _match(c, name)), None)
        entry = entry if entry is not None else {"kind": name}
        if (entry.get("name") or entry["kind"]) == st.run_name:
            entry["name"] = f"{st.run_name}_baseline"
        ctrls.append(entry)
        names.add(entry.get("name") or entry["kind"])
    ctrls.append(tuned)
    raw = dict(_absolute_paths(st.base_raw, st.scenario_path.parent.resolve()), controllers=ctrls)
    raw["name"] = f"{st.spec.name}_chosen"
    gains = ", ".join(f"{k} = {float(v):.6g}" for k, v in zip(st.keys, x))
    raw["description"] = f"{st.spec.name}: run {st.run_name!r} with the NSGA-II chosen gains ({gains})"
    return raw


# ---- running -------------------------------------------------------------------------------

@dataclass
class OptimiseResult:
    study: LoadedStudy
    evaluations: list[dict]          # every requested evaluation, in order
    front: list[int]                 # indices into evaluations, sorted by the first objective
    chosen: int                      # index into evaluations
    choice_note: dict
    scenario_text: str               # chosen_scenario.toml
    verification: dict
    workers: int
    wall_time: float


def _executor(workers: int):
    from .executors import ProcessExecutor, SerialExecutor
    if workers <= 1:
        return SerialExecutor()
    return ProcessExecutor(workers, start_method="spawn")


def run_optimise(st: LoadedStudy, workers: int = 1, log: Callable[[str], None] = lambda s: None) -> OptimiseResult:
    """NSGA-II over the study's variables; the front, the chosen point, its scenario, checked."""
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize

    spec = st.spec
    t0 = time.perf_counter()
    xl = np.array([v.low for v in spec.variables])
    xu = np.array([v.high for v in spec.variables])
    evals: list[dict] = []
    cache: dict[tuple, dict] = {}
    ex = _executor(workers)
    os.environ.setdefault("MUJOCO_GL", "disable")

    class Gains(Problem):
        def __init__(self):
            super().__init__(n_var=len(xl), n_obj=len(spec.objectives), xl=xl, xu=xu)
            self.generation = 0

        def _evaluate(self, X, out, *args, **kwargs):
            X = np.asarray(X, dtype=float)
            keys = [tuple(float(v) for v in x) for x in X]
            todo = [k for k in dict.fromkeys(keys) if k not in cache]
            futures = [ex.submit(evaluate, st.job(k)) for k in todo]
            for k, f in zip(todo, futures):
                cache[k] = f.result()
            F = np.empty((len(keys), len(spec.objectives)))
            for j, k in enumerate(keys):
                r = cache[k]
                ok = r["status"] == "ok"
                F[j] = [r["metrics"][m] if ok else spec.penalty for m in spec.objectives]
                evals.append({"id": len(evals), "generation": self.generation, "x": list(k),
                              "status": r["status"], "message": r["message"], "metrics": r["metrics"],
                              "F": F[j].tolist(), "wall_time": r["wall_time"]})
            out["F"] = F
            n_fail = sum(1 for e in evals[-len(keys):] if e["status"] != "ok")
            log(f"generation {self.generation}/{spec.generations}: {len(keys)} evaluations "
                f"({len(todo)} simulated, {n_fail} failed), {len(evals)} so far")
            self.generation += 1

    try:
        minimize(Gains(), NSGA2(pop_size=spec.population), ("n_gen", spec.generations + 1),
                 seed=spec.seed, verbose=False)
    finally:
        ex.shutdown(wait=True)

    # The archive: unique successful points, in order of first evaluation.
    seen, ok = set(), []
    for e in evals:
        k = tuple(e["x"])
        if e["status"] == "ok" and k not in seen:
            seen.add(k)
            ok.append(e["id"])
    if not ok:
        raise ScenarioError([f"{st.source}: every evaluation failed (first: {evals[0]['message']}); "
                             "narrow the variables' bounds"])
    F = np.array([evals[i]["F"] for i in ok])
    mask = non_dominated(F)
    front = [i for i, m in zip(ok, mask) if m]
    front.sort(key=lambda i: (evals[i]["F"], i))
    Ff = np.array([evals[i]["F"] for i in front])
    j, note = choose(Ff, [evals[i]["metrics"] for i in front], spec.choice, spec.objectives)
    chosen = front[j]
    raw = chosen_scenario(st, evals[chosen]["x"])
    header = (f"Written by `afc-mujoco optimise {st.source}` (NSGA-II, seed {spec.seed}, population "
              f"{spec.population}, {spec.generations} generations): the chosen point by rule {note['rule']!r}.\n"
              + "".join(f"{k} = {float(v)!r}\n" for k, v in zip(st.keys, evals[chosen]["x"]))
              + "Objectives at the chosen point: "
              + ", ".join(f"{m} = {evals[chosen]['metrics'][m]:.6g}" for m in spec.objectives))
    text = toml_document(raw, header)
    verification = verify(text, st, evals[chosen])
    log(f"front: {len(front)} points; chosen evaluation {chosen}: "
        + ", ".join(f"{k} = {v:.4g}" for k, v in zip(st.keys, evals[chosen]["x"])))
    return OptimiseResult(st, evals, front, chosen, note, text, verification, workers, time.perf_counter() - t0)


def verify(text: str, st: LoadedStudy, chosen: dict) -> dict:
    """Simulate the written scenario: the chosen run must give the chosen point's metrics."""
    from .simulation import simulate
    sc = parse_scenario(tomllib.loads(text), source="chosen_scenario.toml", base_dir=st.scenario_path.parent.resolve())
    res = simulate(sc)
    runs = {n: {k: float(r.metrics[k]) for k in METRIC_KEYS} for n, r in res.runs.items()}
    diff = max(abs(runs[st.run_name][m] - chosen["metrics"][m]) for m in st.spec.objectives)
    return {"runs": runs, "max_abs_objective_difference": diff, "reproduced": diff == 0.0}


# ---- outputs -----------------------------------------------------------------------------

def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, str):
        return '"' + v.replace('"', '""') + '"' if ("," in v or '"' in v) else v
    if isinstance(v, bool):
        return str(int(v))
    if isinstance(v, int):
        return str(v)
    return "" if isinstance(v, float) and math.isnan(v) else repr(float(v))


def _csv(header, rows) -> str:
    return ",".join(header) + "\n" + "".join(",".join(_cell(v) for v in r) + "\n" for r in rows)


def evaluations_csv(res: OptimiseResult) -> str:
    st = res.study
    obj = [f"f_{m}" for m in st.spec.objectives]
    head = ["id", "generation", "status", *st.keys, *obj, *METRIC_KEYS, "message"]
    rows = [[e["id"], e["generation"], e["status"], *e["x"], *e["F"],
             *[(e["metrics"] or {}).get(k) for k in METRIC_KEYS], e["message"]] for e in res.evaluations]
    return _csv(head, rows)


def front_csv(res: OptimiseResult) -> str:
    st = res.study
    head = ["id", "generation", "chosen", *st.keys, *METRIC_KEYS]
    rows = [[e["id"], e["generation"], int(e["id"] == res.chosen), *e["x"], *[e["metrics"][k] for k in METRIC_KEYS]]
            for e in (res.evaluations[i] for i in res.front)]
    return _csv(head, rows)


def pareto_figure(res: OptimiseResult) -> bytes:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    st, objs = res.study, res.study.spec.objectives
    pairs = [(a, b) for i, a in enumerate(objs) for b in objs[i + 1:]]
    fig, axes = plt.subplots(1, len(pairs), figsize=(5.2 * len(pairs), 4.6), squeeze=False)
    ok = [e for e in res.evaluations if e["status"] == "ok"]
    fr = [res.evaluations[i] for i in res.front]
    ch = res.evaluations[res.chosen]
    base = {n: m for n, m in res.verification["runs"].items() if n != st.run_name}
    for ax, (a, b) in zip(axes[0], pairs):
        ax.scatter([e["metrics"][a] for e in ok], [e["metrics"][b] for e in ok], s=12, c="0.75",
                   label=f"evaluated ({len(ok)})")
        ax.scatter([e["metrics"][a] for e in fr], [e["metrics"][b] for e in fr], s=26, c="tab:blue",
                   label=f"Pareto front ({len(fr)})")
        ax.scatter([ch["metrics"][a]], [ch["metrics"][b]], s=180, marker="*", c="tab:red", zorder=5,
                   label=f"chosen ({res.choice_note['rule']})")
        for (n, m), mk in zip(base.items(), "sD^v<>"):
            ax.scatter([m[a]], [m[b]], s=60, marker=mk, facecolors="none", edgecolors="k", label=n)
        for k, lim in st.spec.choice.limits.items():
            if k == a:
                ax.axvline(lim, color="tab:red", linestyle=":", linewidth=1)
            if k == b:
                ax.axhline(lim, color="tab:red", linestyle=":", linewidth=1)
        # Zoom on the front, the baselines and the limits (diverging-but-finite runs can sit
        # orders of magnitude away); the count left out is in the title.
        for setlim, key in ((ax.set_xlim, a), (ax.set_ylim, b)):
            vals = [e["metrics"][key] for e in fr] + [m[key] for m in base.values()] + \
                   [lim for k, lim in st.spec.choice.limits.items() if k == key]
            lo, hi = min(vals), max(vals)
            pad = 0.08 * (hi - lo if hi > lo else abs(hi) or 1.0)
            setlim(lo - pad, hi + pad)
        xl, yl = ax.get_xlim(), ax.get_ylim()
        n_out = sum(1 for e in ok if not (xl[0] <= e["metrics"][a] <= xl[1] and yl[0] <= e["metrics"][b] <= yl[1]))
        ax.set_title(f"{n_out} evaluated point(s) outside the axes" if n_out else "", fontsize=8)
        ax.set_xlabel(a)
        ax.set_ylabel(b)
        ax.grid(True, alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"{st.spec.name}: NSGA-II over {', '.join(st.keys)} of run {st.run_name!r} "
                 f"(front of all evaluations; dotted: limits)", fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def _point(res: OptimiseResult, i: int) -> dict:
    e = res.evaluations[i]
    return {"id": e["id"], "generation": e["generation"], "gains": dict(zip(res.study.keys, e["x"])),
            "objectives": {m: e["metrics"][m] for m in res.study.spec.objectives}}


def metrics_document(res: OptimiseResult) -> dict:
    st = res.study
    n_fail = sum(1 for e in res.evaluations if e["status"] != "ok")
    chosen = _point(res, res.chosen)
    chosen["metrics"] = res.evaluations[res.chosen]["metrics"]
    return {"study": st.spec.name, "scenario": str(st.scenario_path), "run": st.run_name, "controller": st.run_kind,
            "variables": [v.model_dump() for v in st.spec.variables], "objectives": st.spec.objectives,
            "nsga2": {"population": st.spec.population, "generations": st.spec.generations, "seed": st.spec.seed},
            "evaluations": len(res.evaluations), "failed": n_fail, "penalty": st.spec.penalty,
            "failures": [{"id": e["id"], "gains": dict(zip(st.keys, e["x"])), "message": e["message"]}
                         for e in res.evaluations if e["status"] != "ok"],
            "front": [_point(res, i) for i in res.front], "chosen": chosen, "choice": res.choice_note,
            "verification": res.verification}


def report_markdown(res: OptimiseResult) -> str:
    st, objs = res.study, res.study.spec.objectives
    doc = metrics_document(res)
    lines = [f"# {st.spec.name}: NSGA-II over the gains of {st.run_name!r}", "", st.spec.description, "",
             f"{doc['evaluations']} evaluations ({doc['failed']} failed, penalised), population "
             f"{st.spec.population}, {st.spec.generations} generations, seed {st.spec.seed}; "
             f"front of {len(res.front)} points.", "",
             "## Pareto front", "", "| id | " + " | ".join(st.keys) + " | " + " | ".join(objs) + " |",
             "|---:|" + "---:|" * (len(st.keys) + len(objs))]
    for p in doc["front"]:
        star = " ★" if p["id"] == res.chosen else ""
        lines.append(f"| {p['id']}{star} | " + " | ".join(f"{v:.4g}" for v in p["gains"].values()) + " | "
                     + " | ".join(f"{v:.4g}" for v in p["objectives"].values()) + " |")
    note = res.choice_note
    rule = (f"least {note['metric']} with " + (", ".join(f"{k} <= {v:g}" for k, v in note["limits"].items()) or "no limits")
            + ("" if note.get("limits_met", True) else f" ({note['note']})")) if note["rule"] == "min" \
        else "nearest the ideal point (objectives scaled over the front)"
    lines += ["", f"Chosen (★): {rule}.", "", "## The written scenario, re-simulated", "",
              "| run | " + " | ".join(objs) + " |", "|---|" + "---:|" * len(objs)]
    for n, m in res.verification["runs"].items():
        lines.append(f"| {n} | " + " | ".join(f"{m[o]:.4g}" for o in objs) + " |")
    lines += ["", f"Reproduces the chosen point: {res.verification['reproduced']} (max objective difference "
              f"{res.verification['max_abs_objective_difference']:.3g}).", ""]
    return "\n".join(lines)


def _manifest(res: OptimiseResult, files: list[str]) -> dict:
    from importlib import metadata
    from .outputs import versions
    v = versions()
    try:
        v["pymoo"] = metadata.version("pymoo")
    except metadata.PackageNotFoundError:
        v["pymoo"] = "not installed"
    st = res.study
    return {"study": st.spec.name, "study_file": st.source, "study_sha256": st.sha256, "seed": st.spec.seed,
            "workers": res.workers, "versions": v, "platform": platform.platform(), "argv": sys.argv,
            "wall_time_s": round(res.wall_time, 3),
            "evaluation_wall_time_s": round(sum(e["wall_time"] for e in res.evaluations), 3),
            "files": files, "validated_study": st.spec.model_dump(mode="json")}


def write_optimise_outputs(res: OptimiseResult, out_dir: str | Path) -> list[Path]:
    """Write every output (each to a temporary name, then renamed)."""
    from .outputs import atomic_write
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []

    def put(name, data):
        atomic_write(out / name, data)
        written.append(out / name)

    put("evaluations.csv", evaluations_csv(res))
    put("pareto_front.csv", front_csv(res))
    put("chosen_scenario.toml", res.scenario_text)
    put("metrics.json", json.dumps(metrics_document(res), indent=2, allow_nan=False) + "\n")
    put("report.md", report_markdown(res))
    if res.study.spec.figures:
        put("pareto.png", pareto_figure(res))
    put("manifest.json", json.dumps(_manifest(res, [p.name for p in written]), indent=2) + "\n")
    return written


# ---- command line (wired into afc_mujoco.cli by add_cli / cli_main) ------------------------

def add_cli(subparsers) -> argparse.ArgumentParser:
    """Add the ``optimise`` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser("optimise", help="NSGA-II (MOGA) search of a scheme's gains",
                              description="Multi-objective search of one run's gains (scenarios/studies/README.md): "
                                          "writes the Pareto front, every evaluation, the chosen gains as a "
                                          "ready-to-run scenario, plots and manifest.json.")
    p.add_argument("study", type=Path, help="study TOML, e.g. scenarios/studies/moga_pid_afc_bump_utm_rig.toml")
    p.add_argument("--out", type=Path, help="output folder [runs/<study name>/]")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="evaluate each generation on N spawned processes [1: serial]; results are identical")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a study key, e.g. --set population=8 --set duration=1 (repeatable)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=cli_main)
    return p



def cli_main(args) -> int:
    """Run ``afc-mujoco optimise``; bad input raises ScenarioError (the CLI prints it, exit 2)."""
    if args.workers < 1:
        raise ScenarioError([f"--workers: must be >= 1, got {args.workers}"])
    st = load_optimise_study(_assets.resolve_named(args.study, "studies"), args.overrides)
    log = (lambda s: None) if getattr(args, "quiet", False) else (lambda s: print(s, file=sys.stderr, flush=True))
    res = run_optimise(st, args.workers, log)
    out = args.out if args.out is not None else Path("runs") / st.spec.name
    files = write_optimise_outputs(res, out)
    ch = res.evaluations[res.chosen]
    print(f"{len(res.evaluations)} evaluations ({sum(e['status'] != 'ok' for e in res.evaluations)} failed), "
          f"front of {len(res.front)} points; chosen (rule {res.choice_note['rule']}"
          + ("" if res.choice_note.get("limits_met", True) else ", limits NOT met") + "): "
          + ", ".join(f"{k} = {v:.6g}" for k, v in zip(st.keys, ch["x"])))
    objs = st.spec.objectives
    w = max(12, *(len(n) for n in res.verification["runs"]))
    print(f"{'run':<{w}} " + " ".join(f"{o:>24}" for o in objs))
    for n, m in res.verification["runs"].items():
        print(f"{n:<{w}} " + " ".join(f"{m[o]:>24.6g}" for o in objs))
    print(f"the written scenario reproduces the chosen point: {res.verification['reproduced']}")
    print(f"wrote {len(files)} files to {out}/ ({len(res.evaluations)} evaluations, {res.wall_time:.1f} s, "
          f"{args.workers} worker(s)); run the chosen gains: afc-mujoco run {out / 'chosen_scenario.toml'}")
    return 0
