"""Running a league: every scheme tuned on the training roads in lock step (one executor map per
generation), then every tuned scheme on every test road under every plant (one map)."""

from __future__ import annotations

import json
import math
import os
import threading
import time
from concurrent import futures as cf
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ...errors import ScenarioError
from ...metrics import METRIC_KEYS

#: A half car's pitch metrics, carried beside the quarter car's keys (afc_mujoco.halfcar.metrics).
PITCH_METRICS = ("pitch_rms", "pitch_acc_rms", "pitch_acc_we_rms")
from ..common import one_line
from ..executors import study_executor
from .config import MODEL_SUFFIX, NOMINAL, League, RoadCase, Scheme

__all__ = ["single_thread_blas", "CaseTask", "evaluate_case", "evaluate_cases", "score", "violations", "SchemeTuning", "LeagueResult", "run_league"]

# MuJoCo callbacks are process-global: one simulation per process, even on a threaded Dask worker.
_SIM_LOCK = threading.Lock()


@dataclass(frozen=True)
class CaseTask:
    """One simulation, what a worker receives: a scenario (one run) and where it came from."""

    raw: dict
    source: str
    base_dir: str
    road: str
    phase: str          # "reference" (passive on the training roads), "tuning" or "test"


def evaluate_case(task: CaseTask) -> dict:
    """Worker: {"status": "ok"|"failed", "metrics": {...}|None, "message": str, "wall_time": s}.

    The metrics are those of :mod:`afc_mujoco.metrics` plus ``f_cmd_peak``, the peak force
    command [N].  A case that fails (invalid, diverged, non-finite) is recorded, never raised."""
    os.environ.setdefault("MUJOCO_GL", "disable")
    from ...scenario import parse_scenario
    from ...simulation import SimulationError, simulate_run
    with _SIM_LOCK:
        t0 = time.perf_counter()
        try:
            run = simulate_run(parse_scenario(task.raw, source=task.source, base_dir=Path(task.base_dir)), 0)
        except (SimulationError, *_CAUGHT) as exc:
            return _failed(one_line(exc), time.perf_counter() - t0)
        return _outcome(run, time.perf_counter() - t0)


#: What a case may raise besides a SimulationError and still be a (failed) result.
_CAUGHT = (ScenarioError, ArithmeticError, ValueError)


def _failed(message: str, wall: float) -> dict:
    return {"status": "failed", "metrics": None, "message": message[:500], "wall_time": wall}


def _outcome(run, wall: float) -> dict:
    m = {k: (math.nan if run.metrics[k] is None else float(run.metrics[k])) for k in METRIC_KEYS}
    m["f_cmd_peak"] = float(run.metrics["f_cmd_peak"]) if "f_cmd_peak" in run.metrics else \
        float(np.max(np.abs(run.timeseries["f_cmd"])))  # a half car's is its worse corner's
    m.update({k: float(run.metrics[k]) for k in PITCH_METRICS if k in run.metrics})  # a half car's pitch
    bad = sorted(k for k, v in m.items() if not math.isfinite(v) and k != "lift_off_time")
    status, msg = ("failed", f"non-finite metric(s) {bad}") if bad else ("ok", "")
    return {"status": status, "metrics": m, "message": msg, "wall_time": wall}


def evaluate_cases(tasks: list[CaseTask]) -> list[dict]:
    """Worker: :func:`evaluate_case` of several tasks, their runs stepped together by
    :func:`~afc_mujoco.batch.simulate_batch` where they share a model structure (the same
    metrics as one by one, to the bit); ``wall_time`` is the tasks' mean.  Anything the batch
    raises that is not a run's failure sends the tasks one by one through evaluate_case."""
    if len(tasks) < 2:
        return [evaluate_case(t) for t in tasks]
    os.environ.setdefault("MUJOCO_GL", "disable")
    from ...batch import simulate_batch
    from ...scenario import parse_scenario
    from ...simulation import SimulationError
    with _SIM_LOCK:
        t0 = time.perf_counter()
        out, parsed = {}, []
        for i, t in enumerate(tasks):
            try:
                parsed.append((i, parse_scenario(t.raw, source=t.source, base_dir=Path(t.base_dir))))
            except _CAUGHT as exc:
                out[i] = _failed(one_line(exc), 0.0)
        try:
            results = simulate_batch([sc for _, sc in parsed], keep_going=True, catch=_CAUGHT)
        except Exception:  # anything else: case by case
            results = None
    if results is None:
        return [evaluate_case(t) for t in tasks]
    wall = (time.perf_counter() - t0) / len(tasks)
    for (i, sc), res in zip(parsed, results):
        name = sc.run_names()[0]
        out[i] = _outcome(res.runs[name], wall) if name in res.runs else \
            _failed(one_line(res.failed[name].get("exception") or SimulationError(res.failed[name]["error"])), wall)
    return [out[i] for i in range(len(tasks))]


#: Thread counts of the BLAS/OpenMP libraries: one per worker process.  The H-infinity and LQR
#: designs call LAPACK; with a thread pool per worker on shared cores, the threads fight
#: (measured on 2 busy cores: a 0.45 s design took up to 9 s).
BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def single_thread_blas() -> None:
    """One BLAS thread in the worker processes started after this (unless already set)."""
    for k in BLAS_THREADS:
        os.environ.setdefault(k, "1")


def score(metrics: dict, passive: dict, weights: dict[str, float]) -> float:
    """The objective of one road: the weighted mean of metric / passive metric [-] (1 = passive)."""
    total = sum(weights.values())
    return sum(w * metrics[k] / passive[k] for k, w in weights.items()) / total


def violations(per_road: list[dict], limits: dict[str, float]) -> dict[str, float]:
    """Per limit, the worst relative excess over the roads (max metric / limit − 1; <= 0 is met)."""
    return {k: max(m[k] for m in per_road) / lim - 1.0 for k, lim in limits.items()}


@dataclass
class SchemeTuning:
    """One scheme's tuning with one optimiser seed: every evaluation, and the point chosen."""

    scheme: Scheme
    seed: int = 0
    evaluations: list[dict] = field(default_factory=list)   # {"x", "gains", "objective", "violation", "ok", ...}
    best: int | None = None                                   # index into evaluations (None: not tuned)
    start: list[float] | None = None                          # a point put into the first generation (model design)

    @property
    def tuned(self) -> bool:
        return bool(self.scheme.tune)

    @property
    def x(self):
        return None if self.best is None else self.evaluations[self.best]["x"]

    @property
    def gains(self) -> dict[str, float]:
        return {} if self.best is None else self.evaluations[self.best]["gains"]

    def best_so_far(self) -> list[float]:
        """After each evaluation, the training objective of the point :func:`_choose` would pick
        from the evaluations so far (nan while none is feasible)."""
        out, best = [], math.nan
        for e in self.evaluations:
            if e["ok"] and e["violation"] <= 0.0 and not (e["objective"] >= best):
                best = e["objective"]
            out.append(best)
        return out


@dataclass
class LeagueResult:
    league: League
    reference: dict[str, dict]                       # passive metrics per training road
    tuning: dict[str, list[SchemeTuning]]            # per scheme (suite order, model designs after theirs), per seed
    test: dict[tuple[str, str, str, int], dict]      # (scheme, road, plant, seed) -> evaluate_case result
    train_check: dict[tuple[str, int], dict]         # (scheme, seed): chosen gains on the training roads
    tuning_roads: list[dict]                         # every distinct road table the tuning simulated
    executor: str
    wall_time: float
    times: dict[str, float] = field(default_factory=dict)
    schemes: list[Scheme] = field(default_factory=list)          # what was run: the suite's and the model designs
    model_designs: dict[str, object] = field(default_factory=dict)   # scheme -> afc_mujoco.model_design.ModelDesign

    @property
    def seeds(self) -> list[int]:
        return self.league.seeds

    def feasible(self, scheme: str, seed: int | None = None) -> bool:
        """Whether the scheme's design of ``seed`` meets every limit on the training roads; without a
        seed, whether the designs of more than half of the seeds do (the rule a ranked scheme meets)."""
        if seed is None:
            return 2 * sum(self.feasible(scheme, k) for k in self.seeds) > len(self.seeds)
        c = self.train_check[(scheme, seed)]
        return c["ok"] and c["violation"] <= 0.0

    def feasible_seeds(self, scheme: str) -> int:
        return sum(self.feasible(scheme, k) for k in self.seeds)


#: Most tasks one worker call carries (its runs stepped as one batch).
BATCH_CHUNK = 64


def _map(ex, tasks: list[CaseTask]) -> list[dict]:
    """All tasks on the executor at once, results in task order (never completion order).

    A scenario that repeats (an untuned scheme under every seed, two seeds that chose one point)
    runs once: a run is a function of its scenario, so its copies are its result.  The tasks go
    out in chunks of up to :data:`BATCH_CHUNK` (yet >= 4 per worker), each chunk's tasks on the
    same roads side by side so that their runs share a batched model."""
    keys = [json.dumps(t.raw, sort_keys=True) for t in tasks]
    first: dict[str, int] = {}
    for i, k in enumerate(keys):
        first.setdefault(k, i)
    if len(first) < len(tasks):
        unique = list(first.values())
        done = _map(ex, [tasks[i] for i in unique])
        by_key = {keys[i]: r for i, r in zip(unique, done)}
        return [by_key[k] for k in keys]
    workers = max(1, int(getattr(ex, "workers", 1)))
    size = max(1, min(BATCH_CHUNK, len(tasks) // (4 * workers)))
    order = sorted(range(len(tasks)), key=lambda i: tasks[i].road)
    chunks = [order[i:i + size] for i in range(0, len(order), size)]
    futures = [ex.submit(evaluate_cases, [tasks[i] for i in c]) for c in chunks]
    # A worker that dies (or cannot import the package) raises here: a league with missing cases
    # would rank schemes on penalties, so it stops instead (a failed *case* is a result, not this).
    out: list = [None] * len(tasks)
    for c, f in zip(chunks, futures):
        for i, r in zip(c, f.result()):
            out[i] = r
    return out


def _task(lg: League, scheme: Scheme, road: RoadCase, phase: str, plant: str = NOMINAL, x=None) -> CaseTask:
    return CaseTask(lg.raw(scheme, road, plant, x), f"{lg.source}: {scheme.name} on {road.name} ({plant})",
                    lg.base_dir, road.name, phase)


def _assess(lg: League, results: list[dict], reference: dict[str, dict]) -> dict:
    """Objective and constraint violations of one point from its training-road results."""
    spec = lg.spec
    failed = [r for r in results if r["status"] != "ok"]
    if failed:
        return {"objective": spec.tuning.penalty, "violation": math.inf, "ok": False,
                "constraints": {k: math.inf for k in spec.limits}, "message": failed[0]["message"],
                "per_road": [r["metrics"] for r in results]}
    ms = [r["metrics"] for r in results]
    obj = float(np.mean([score(m, reference[r.name], spec.tuning.objective) for m, r in zip(ms, spec.train)]))
    cons = violations(ms, spec.limits)
    return {"objective": obj, "violation": float(sum(max(0.0, v) for v in cons.values())), "ok": True,
            "constraints": cons, "message": "", "per_road": ms}


def _algorithm(spec, n_var: int, seed: int):
    from pymoo.algorithms.soo.nonconvex.de import DE
    from pymoo.algorithms.soo.nonconvex.ga import GA
    from pymoo.core.problem import Problem
    t = spec.tuning

    class Unit(Problem):
        def __init__(self):
            super().__init__(n_var=n_var, n_obj=1, n_ieq_constr=max(1, len(spec.limits)), xl=0.0, xu=1.0)

    alg = GA(pop_size=t.population, eliminate_duplicates=True) if t.method == "ga" else DE(pop_size=t.population)
    problem = Unit()
    alg.setup(problem, termination=("n_gen", t.generations + 1), seed=seed)
    return alg, problem


def _choose(evals: list[dict]) -> int:
    """The best evaluation: least objective among the feasible, else least violation (then
    objective); ties to the first evaluated."""
    feas = [i for i, e in enumerate(evals) if e["ok"] and e["violation"] <= 0.0]
    if feas:
        return min(feas, key=lambda i: (evals[i]["objective"], i))
    return min(range(len(evals)), key=lambda i: (evals[i]["violation"], evals[i]["objective"], i))


def _tune(lg: League, ex, schemes: list[Scheme], starts: dict[str, list[float]], reference,
          log) -> tuple[dict[str, list[SchemeTuning]], list[dict]]:
    """Every tuned scheme under every seed, all of them in lock step: one executor map per
    generation.  ``starts``: per scheme, a point that replaces the first individual of every seed's
    first generation (the model design)."""
    from pymoo.core.evaluator import Evaluator
    from pymoo.problems.static import StaticProblem
    spec = lg.spec
    tunings = {s.name: [SchemeTuning(s, k, start=starts.get(s.name)) for k in lg.seeds] for s in schemes}
    algs = {(s.name, j): _algorithm(spec, len(s.tune), k) for s in schemes if s.tune
            for j, k in enumerate(lg.seeds)}
    seen: list[dict] = []
    gen = 0
    while any(alg.has_next() for alg, _ in algs.values()):
        asked, tasks = {}, []
        for (name, j), (alg, _) in algs.items():
            if alg.has_next():
                pop = alg.ask()
                tu = tunings[name][j]
                if gen == 0 and tu.start is not None:
                    X = pop.get("X")
                    X[0] = tu.start
                    pop.set("X", X)
                asked[(name, j)] = (pop, len(tasks))
                for x in pop.get("X"):
                    tasks += [_task(lg, tu.scheme, r, "tuning", x=[float(u) for u in x]) for r in spec.train]
        for t in tasks:
            if t.raw["road"] not in seen:
                seen.append(t.raw["road"])
        results = _map(ex, tasks)
        n = len(spec.train)
        for (name, j), (pop, start) in asked.items():
            alg, problem = algs[(name, j)]
            tu = tunings[name][j]
            F, G = [], []
            for i, x in enumerate(pop.get("X")):
                a = _assess(lg, results[start + i * n:start + (i + 1) * n], reference)
                xs = [float(u) for u in x]
                tu.evaluations.append({"id": len(tu.evaluations), "generation": gen, "x": xs,
                                       "gains": {g.key: g.value(u) for g, u in zip(tu.scheme.tune, xs)}, **a})
                F.append([a["objective"]])
                G.append([min(1e6, v) for v in a["constraints"].values()] or [-1.0])
            Evaluator().eval(StaticProblem(problem, F=np.array(F), G=np.array(G)), pop)
            alg.tell(infills=pop)
        fails = [r["message"] for r in results if r["status"] != "ok"]
        log(f"tuning generation {gen}/{spec.tuning.generations}: {len(tasks)} simulations ({len(fails)} failed"
            + (f"; first: {fails[0][:160]}" if fails else "") + ")")
        gen += 1
    for name, j in algs:
        tunings[name][j].best = _choose(tunings[name][j].evaluations)
    return tunings, seen


def _model_designs(lg: League, log) -> tuple[list[Scheme], dict[str, list[float]], dict[str, object]]:
    """The schemes to run (the suite's, each ``model_design`` scheme followed by its model-only
    design ``<name>_model``, untuned), the start point of each such scheme's tuning, and the designs."""
    spec = lg.spec
    schemes, starts, designs = [], {}, {}
    for s in spec.schemes:
        schemes.append(s)
        if not s.model_design:
            continue
        from ...model_design import design_on_model, with_values
        from ...scenario import parse_scenario
        mid = [0.5] * len(s.tune)
        cases = [parse_scenario(lg.raw(s, r, x=mid), source=f"{lg.source}: {s.name} on {r.name}",
                                base_dir=Path(lg.base_dir)) for r in spec.train]
        limits = {k: v * s.model_margin for k, v in spec.limits.items()}
        d = design_on_model(s.controller, list(s.tune), cases, dict(spec.tuning.objective), limits, seed=spec.seed)
        starts[s.name], designs[s.name] = [float(u) for u in d.u], d
        schemes.append(Scheme(name=f"{s.name}{MODEL_SUFFIX}", controller=with_values(s.controller, d.gains),
                              note=f"{s.name} designed on the linear model only (no rig run; limits x "
                                   f"{s.model_margin:g}): the start of {s.name}'s tuning"))
        log(f"{s.name}: designed on the linear model in {d.evaluations} evaluations "
            f"(model objective {d.model_objective:.4g})")
    return schemes, starts, designs


def run_league(lg: League, executor: cf.Executor | str | None = "serial",
               log: Callable[[str], None] = lambda s: None) -> LeagueResult:
    """Tune every scheme on the training roads, then run the tuned schemes on every test road
    under every plant.  Raises ScenarioError when the passive reference itself fails."""
    if not isinstance(executor, cf.Executor):
        single_thread_blas()
    spec = lg.spec
    t0 = time.perf_counter()
    times = {}
    with study_executor(executor) as ex:
        ref_results = _map(ex, [_task(lg, lg.passive, r, "reference") for r in spec.train])
        bad = [(r.name, x["message"]) for r, x in zip(spec.train, ref_results) if x["status"] != "ok"]
        if bad:
            raise ScenarioError([f"{lg.source}: train: the passive run on {n!r} failed: {m}" for n, m in bad])
        reference = {r.name: x["metrics"] for r, x in zip(spec.train, ref_results)}
        zero = [f"{r}: {k}" for r, m in reference.items() for k in spec.tuning.objective if not m[k] > 0]
        if zero:
            raise ScenarioError([f"{lg.source}: tuning.objective: passive is zero on {', '.join(zero)}: "
                                 "no ratio to passive"])
        log(f"passive reference on {len(spec.train)} training roads")
        schemes, starts, designs = _model_designs(lg, log)
        tunings, seen = _tune(lg, ex, schemes, starts, reference, log)
        times["tuning_s"] = time.perf_counter() - t0
        plants = list(lg.plant_overrides)
        seeds = list(enumerate(lg.seeds))
        cases = [(s, r, p, j) for s in schemes for j, _ in seeds for p in plants for r in spec.test]
        tasks = [_task(lg, s, r, "test", p, tunings[s.name][j].x) for s, r, p, j in cases]
        # Every design on the training roads with its chosen gains: the limits verdict (feasible
        # or not) of tuned and untuned schemes alike, and a check that the choice reproduces.
        checks = [(s, j) for s in schemes for j, _ in seeds]
        tasks += [_task(lg, s, r, "check", x=tunings[s.name][j].x) for s, j in checks for r in spec.train]
        log(f"test: {len(cases)} simulations ({len(schemes)} schemes x {len(lg.seeds)} seeds x "
            f"{len(spec.test)} roads x {len(plants)} plants; a repeated case runs once)")
        results = _map(ex, tasks)
        times["test_s"] = time.perf_counter() - t0 - times["tuning_s"]
    test = {(s.name, r.name, p, lg.seeds[j]): res for (s, r, p, j), res in zip(cases, results)}
    n = len(spec.train)
    check_res = results[len(cases):]
    train_check = {(s.name, lg.seeds[j]): _assess(lg, check_res[i * n:(i + 1) * n], reference)
                   for i, (s, j) in enumerate(checks)}
    return LeagueResult(lg, reference, tunings, test, train_check, seen,
                        getattr(ex, "describe", type(ex).__name__), time.perf_counter() - t0, times,
                        schemes, designs)
