"""Running an optimisation: each evaluation in a worker, NSGA-II over them, the front, the chosen point
and its scenario, re-simulated as a check."""

from __future__ import annotations

import concurrent.futures as cf
import copy
import math
import os
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ...errors import ScenarioError
from ...metrics import METRIC_KEYS
from ...scenario import apply_overrides, parse_scenario
from ...tomlio import toml_document
from ..common import one_line
from ..executors import study_executor
from .config import ChoiceConfig, EvalJob, LoadedStudy, match_run

__all__ = ["evaluate", "evaluate_many", "non_dominated", "choose", "chosen_scenario", "OptimiseResult", "run_optimise", "verify"]


def evaluate(job: EvalJob) -> dict:
    """Simulate one point: {"status": "ok"|"failed", "metrics": {...}|None, "message": str, "wall_time": s}."""
    os.environ.setdefault("MUJOCO_GL", "disable")
    from ...simulation import SimulationError, simulate_run
    t0 = time.perf_counter()
    try:
        m = simulate_run(_parse(job), 0).metrics
    except (SimulationError, ScenarioError, ArithmeticError, ValueError) as exc:
        return _failed(exc, time.perf_counter() - t0)
    return _outcome(m, job, time.perf_counter() - t0)


def evaluate_many(jobs: list[EvalJob]) -> list[dict]:
    """:func:`evaluate` of several points, their runs stepped together by
    :func:`~afc_mujoco.batch.simulate_batch` where they share a model structure
    (each point's metrics those of its single run, bit for bit)."""
    os.environ.setdefault("MUJOCO_GL", "disable")
    if len(jobs) < 2:
        return [evaluate(j) for j in jobs]
    from ...batch import simulate_batch
    from ...simulation import SimulationError
    t0 = time.perf_counter()
    out, parsed = {}, []
    for i, job in enumerate(jobs):
        try:
            parsed.append((i, _parse(job)))
        except (ScenarioError, ArithmeticError, ValueError) as exc:
            out[i] = _failed(exc, 0.0)
    try:
        results = simulate_batch([sc for _, sc in parsed], keep_going=True,
                                 catch=(ScenarioError, ArithmeticError, ValueError))
    except Exception:  # anything else: point by point, as evaluate reports it
        return [evaluate(j) for j in jobs]
    wall = (time.perf_counter() - t0) / len(jobs)
    for (i, sc), res in zip(parsed, results):
        name = sc.run_names()[0]
        out[i] = _outcome(res.runs[name].metrics, jobs[i], wall) if name in res.runs else \
            _failed(res.failed[name].get("exception") or SimulationError(res.failed[name]["error"]), wall)
    return [out[i] for i in range(len(jobs))]


def _parse(job: EvalJob):
    return parse_scenario(apply_overrides(job.raw, job.overrides, source=job.source), source=job.source,
                          base_dir=Path(job.base_dir))


def _failed(exc: BaseException, wall: float) -> dict:
    return {"status": "failed", "metrics": None, "message": one_line(exc)[:500], "wall_time": wall}


def _outcome(m: dict, job: EvalJob, wall: float) -> dict:
    metrics = {k: float(m[k]) for k in METRIC_KEYS}
    bad = [k for k in job.objectives if not math.isfinite(metrics[k])]
    if bad:
        return {"status": "failed", "metrics": metrics, "message": f"non-finite objective(s) {bad}", "wall_time": wall}
    return {"status": "ok", "metrics": metrics, "message": "", "wall_time": wall}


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
        entry = next((copy.deepcopy(c) for c in base_ctrls if match_run(c, name)), None)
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
    workers: int                     # the executor's workers (1: serial)
    wall_time: float                 # [s] of wall-clock time
    executor: str = "serial"         # what the evaluations ran on (its ``describe``)


def run_optimise(st: LoadedStudy, executor: "cf.Executor | str | int | None" = "serial",
                 log: Callable[[str], None] = lambda s: None) -> OptimiseResult:
    """NSGA-II over the study's variables; the front, the chosen point, its scenario, checked.

    executor: where each generation's evaluations run -- an Executor (left to its owner), a spec for
    :func:`~afc_mujoco.studies.executors.make_executor`, or (as before) a number of workers N
    (``process:N``; 1 = serial).  The results are identical whatever it is."""
    if isinstance(executor, int) and not isinstance(executor, bool):
        if executor < 1:
            raise ValueError(f"run_optimise: the number of workers must be >= 1, got {executor}")
        executor = "serial" if executor == 1 else f"process:{executor}"
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize

    spec = st.spec
    t0 = time.perf_counter()
    xl = np.array([v.low for v in spec.variables])
    xu = np.array([v.high for v in spec.variables])
    evals: list[dict] = []
    cache: dict[tuple, dict] = {}
    os.environ.setdefault("MUJOCO_GL", "disable")

    class Gains(Problem):
        def __init__(self):
            super().__init__(n_var=len(xl), n_obj=len(spec.objectives), xl=xl, xu=xu)
            self.generation = 0

        def _evaluate(self, X, out, *args, **kwargs):
            X = np.asarray(X, dtype=float)
            keys = [tuple(float(v) for v in x) for x in X]
            todo = [k for k in dict.fromkeys(keys) if k not in cache]
            # one batch per worker: the generation's points share the tuned run's structure
            n_chunks = max(1, min(workers, len(todo)))
            chunks = [todo[c::n_chunks] for c in range(n_chunks)]
            futures = [ex.submit(evaluate_many, [st.job(k) for k in chunk]) for chunk in chunks if chunk]
            for chunk, f in zip(chunks, futures):
                cache.update(zip(chunk, f.result()))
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

    with study_executor(executor) as ex:
        workers = max(1, int(getattr(ex, "workers", 1)))
        described = str(getattr(ex, "describe", "serial"))
        minimize(Gains(), NSGA2(pop_size=spec.population), ("n_gen", spec.generations + 1),
                 seed=spec.seed, verbose=False)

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
    return OptimiseResult(st, evals, front, chosen, note, text, verification, workers,
                          time.perf_counter() - t0, described)


def verify(text: str, st: LoadedStudy, chosen: dict) -> dict:
    """Simulate the written scenario: the chosen run must give the chosen point's metrics."""
    from ...simulation import simulate
    sc = parse_scenario(tomllib.loads(text), source="chosen_scenario.toml", base_dir=st.scenario_path.parent.resolve())
    res = simulate(sc)
    runs = {n: {k: float(r.metrics[k]) for k in METRIC_KEYS} for n, r in res.runs.items()}
    diff = max(abs(runs[st.run_name][m] - chosen["metrics"][m]) for m in st.spec.objectives)
    return {"runs": runs, "max_abs_objective_difference": diff, "reproduced": diff == 0.0}
