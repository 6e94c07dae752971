"""Running a sweep's cases: one worker task per case (or a few), any executor, results in case order.

Each case runs in a worker (:func:`run_case`) and sends back only its metrics,
seed, error and wall time, never timeseries.
"""

from __future__ import annotations

import os
import platform
import sys
import threading
import time
from concurrent import futures as cf
from dataclasses import dataclass
from pathlib import Path

from ...errors import ScenarioError
from ...scenario import parse_scenario
from ..common import one_line
from ..executors import study_executor
from .config import Case, Sweep

__all__ = ["RunRecord", "CaseResult", "CaseTask", "SweepResult", "run_case", "run_cases", "run_sweep"]

@dataclass
class RunRecord:
    name: str
    controller: str
    metrics: dict[str, float] | None
    error: str | None = None


@dataclass
class CaseResult:
    """What a worker sends back: small, never timeseries."""

    index: int
    seed: int
    runs: list[RunRecord]
    error: str | None = None
    wall_time: float = 0.0            # [s] in the worker
    worker: str = ""                  # host:pid
    cpu_time: float = 0.0             # [s] CPU of the worker process (all its threads) during the case


@dataclass(frozen=True)
class CaseTask:
    index: int
    seed: int
    raw: dict
    source: str
    base_dir: str


# MuJoCo callbacks are process-global: one simulation per process, even on a
# multi-threaded (Dask) worker.
_SIM_LOCK = threading.Lock()


def run_case(task: CaseTask) -> CaseResult:
    """Worker: validate the case's scenario and run each of its runs (each run's
    failure is recorded and the next run goes on)."""
    os.environ.setdefault("MUJOCO_GL", "disable")
    from ...simulation import simulate_run
    worker = f"{platform.node()}:{os.getpid()}"
    with _SIM_LOCK:
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            sc = parse_scenario(task.raw, source=task.source, base_dir=Path(task.base_dir))
        except ScenarioError as exc:
            return CaseResult(task.index, task.seed, [], one_line(exc), time.perf_counter() - t0, worker,
                              time.process_time() - c0)
        runs = []
        for i, cfg in enumerate(sc.controllers):
            name = cfg.name or cfg.kind
            try:
                m = simulate_run(sc, i).metrics
                runs.append(RunRecord(name, cfg.kind, {k: None if v is None else float(v) for k, v in m.items()}))
            except Exception as exc:  # a diverging run, or anything else: record, go on
                runs.append(RunRecord(name, cfg.kind, None, one_line(exc)))
        return CaseResult(task.index, sc.seed, runs, None, time.perf_counter() - t0, worker, time.process_time() - c0)


def run_cases(tasks: list[CaseTask]) -> list[CaseResult]:
    """Worker: several cases in one task (fewer round trips through a scheduler),
    their runs stepped together by :func:`~afc_mujoco.batch.simulate_batch`
    where they share a model structure (the same metrics as one by one)."""
    os.environ.setdefault("MUJOCO_GL", "disable")
    if len(tasks) < 2:
        return [run_case(t) for t in tasks]
    from ...batch import simulate_batch
    from ...simulation import SimulationError
    worker = f"{platform.node()}:{os.getpid()}"
    with _SIM_LOCK:
        t0, c0 = time.perf_counter(), time.process_time()
        done, parsed = {}, []
        for t in tasks:
            try:
                parsed.append((t, parse_scenario(t.raw, source=t.source, base_dir=Path(t.base_dir))))
            except ScenarioError as exc:
                done[t.index] = CaseResult(t.index, t.seed, [], one_line(exc), 0.0, worker)
        try:
            results = simulate_batch([sc for _, sc in parsed], keep_going=True, catch=(Exception,))
        except Exception:  # anything but a diverged run: case by case, each failure recorded
            results = None
    if results is None:
        return [run_case(t) for t in tasks]
    wall, cpu = (time.perf_counter() - t0) / len(tasks), (time.process_time() - c0) / len(tasks)
    for (t, sc), res in zip(parsed, results):
        runs = []
        for cfg, name in zip(sc.controllers, sc.run_names()):
            if name in res.runs:
                m = res.runs[name].metrics
                runs.append(RunRecord(name, cfg.kind, {k: None if v is None else float(v) for k, v in m.items()}))
            else:
                f = res.failed[name]
                runs.append(RunRecord(name, cfg.kind, None, one_line(f.get("exception") or SimulationError(f["error"]))))
        done[t.index] = CaseResult(t.index, sc.seed, runs, None, wall, worker, cpu)
    for r in done.values():
        if r.error is not None:
            r.wall_time, r.cpu_time = wall, cpu
    return [done[t.index] for t in tasks]


def _chunks(cases: list[Case], ex) -> list[list[Case]]:
    """Consecutive cases grouped per task: up to the executor's ``max_chunk``
    (Dask: its per-task cost is ms of CPU in the scheduler), yet >= 8 tasks per
    worker so the load stays balanced."""
    workers = max(1, int(getattr(ex, "workers", 1)))
    size = max(1, min(int(getattr(ex, "max_chunk", 1)), len(cases) // (8 * workers)))
    return [cases[i:i + size] for i in range(0, len(cases), size)]


#: Cases one task may carry when its runs are stepped as one batch (``simulate_batch``).
BATCH_CHUNK = 64


def _batched(chunks: list[list[Case]], ex) -> list[list[Case]]:
    """With the native callbacks, consecutive chunks merged into tasks of up to
    :data:`BATCH_CHUNK` cases (a task's runs are stepped together), yet >= 4
    tasks per worker; without them, the chunks as they are."""
    from ... import native
    if not native.enabled():
        return chunks
    workers = max(1, int(getattr(ex, "workers", 1)))
    target = min(BATCH_CHUNK, sum(map(len, chunks)) // (4 * workers))
    out: list[list[Case]] = []
    for chunk in chunks:
        if out and len(out[-1]) + len(chunk) <= target:
            out[-1] = out[-1] + chunk
        else:
            out.append(list(chunk))
    return out


@dataclass
class SweepResult:
    sweep: Sweep
    cases: list[CaseResult]           # sorted by case index
    executor: str
    wall_time: float


def run_sweep(sweep: Sweep, executor: cf.Executor | str | None = None, progress: bool = False) -> SweepResult:
    """Run every case of ``sweep`` on ``executor`` (an Executor, or a spec for
    :func:`~afc_mujoco.studies.executors.make_executor`; the default is serial).
    A spec's executor is shut down at the end; a given one is left to the caller."""
    with study_executor(executor) as ex:
        return _run_sweep(sweep, ex, progress)


def _run_sweep(sweep: Sweep, ex: cf.Executor, progress: bool) -> SweepResult:
    t0 = time.perf_counter()
    base_dir = str(sweep.scenario_path.parent.resolve())
    done: dict[int, CaseResult] = {}
    for c in sweep.cases:
        if c.error is not None:
            done[c.index] = CaseResult(c.index, c.seed, [], c.error)
    todo = [c for c in sweep.cases if c.error is None]
    from tqdm import tqdm
    bar = tqdm(total=len(sweep.cases), initial=len(done), desc=sweep.spec.name, unit="case",
               file=sys.stderr, disable=not progress, dynamic_ncols=True)
    window = max(1, int(getattr(ex, "max_pending", 2 * (os.cpu_count() or 1))))
    pending: dict[cf.Future, list[Case]] = {}
    failed = [len(done)]   # cases with a failed run (the invalid ones so far)

    def record(r: CaseResult):
        done[r.index] = r
        failed[0] += bool(r.error or any(x.error for x in r.runs))
        bar.update(1)
        bar.set_postfix(failed=failed[0], refresh=False)

    def collect():
        finished, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
        for f in finished:
            chunk = pending.pop(f)
            try:
                results = f.result()
            except Exception as exc:  # the worker itself failed (died, could not unpickle...)
                results = [CaseResult(c.index, c.seed, [], f"worker failed: {one_line(exc)}") for c in chunk]
            for r in results:
                record(r)

    try:
        for chunk in _batched(_chunks(todo, ex), ex):
            while len(pending) >= window:
                collect()
            tasks = [CaseTask(c.index, c.seed, c.raw, f"{sweep.source} case {c.index}", base_dir) for c in chunk]
            try:
                pending[ex.submit(run_cases, tasks)] = chunk
            except Exception as exc:  # e.g. a broken pool
                for c in chunk:
                    record(CaseResult(c.index, c.seed, [], f"worker failed: {one_line(exc)}"))
        while pending:
            collect()
    finally:
        bar.close()
    return SweepResult(sweep, [done[i] for i in sorted(done)], getattr(ex, "describe", type(ex).__name__),
                       time.perf_counter() - t0)
