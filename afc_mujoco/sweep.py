"""Robustness sweeps: one scenario, many cases (a grid, Monte Carlo, or both), any executor.

    afc-mujoco sweep scenarios/sweeps/payload.toml [--executor process:2] [--out DIR] [--set KEY=VALUE]

A sweep file is TOML, validated like a scenario (unknown keys refused; every
error names the file and the key)::

    name = "payload"                 # [A-Za-z0-9_.-]; output folder runs/<name>/
    description = "free text"
    scenario = "../seed/ch7_fig11_sine_1p5hz_3p5cm_alleyne_hedrick.toml"   # relative to this file
    seed = 0                         # root seed of the sweep
    seed_by = "case"                 # "case" | "sample" (see Seeds)
    set = ["duration=5"]             # overrides applied to every case (then the CLI's --set)
    runs = ["passive", "pid_afc"]    # optional: only these runs (names) of the scenario

    [grid]                           # cartesian product, first key slowest
    "rig.sprung_mass" = [174, 232, 290, 348, 406]
    "controllers.pid_afc.afc.estimator.mass_ratio" = { start = 0.0, stop = 2.0, step = 0.1 }

    [monte_carlo]                    # n samples, each key drawn independently
    n = 50
    "rig.k_s" = { dist = "uniform", low = 11768.4, high = 21855.6 }
    "rig.b_s" = { dist = "normal", mean = 1000, std = 100, low = 0 }     # low/high truncate
    "controllers.pid.pid.kp" = { dist = "loguniform", low = 10, high = 100 }
    "road.frequency" = { dist = "choice", values = [0.8, 1.5] }

    [plot]
    x = "rig.sprung_mass"            # x axis of the plots (default: the first swept key)
    metric = "body_acc_rms"          # y of the plots (a key of afc_mujoco.metrics.METRIC_KEYS)
    log_y = "auto"                   # true | false | "auto" (log when positive values span > 30x)
    x_marks = [0.0, 2.0]             # optional reference x values (dashed lines), x_marks_label their legend

Cases.  Grid values are TOML values (numbers, strings, booleans, lists) or a
range ``{start, stop, step}`` / ``{start, stop, num}`` (stop included, values
rounded to 12 significant digits so 0.1 steps read 0.3, not 0.30000000000000004).
With a grid and Monte Carlo together, every grid point is crossed with the
same n samples (common random numbers: grid points differ only by the grid):
case ``g * n + s`` is grid point g with sample s.  Case i is the base scenario,
then ``set``, then its own ``key=value`` overrides (formatted as exact TOML, so
a float arrives bit for bit), then ``seed = <case seed>``, then the ``runs``
filter -- validated exactly like ``--set``.  A case whose scenario is invalid
(``rig.sprung_mass=-1``) or whose run diverges is recorded with its error; the
sweep goes on.  A swept key the scenario does not have is an error of the
sweep file.

Seeds.  Everything is derived from the root seed with ``numpy.random.SeedSequence``,
in the parent, before anything runs -- never from the executor or the order of
completion:

* case seed i = ``SeedSequence(root, spawn_key=(0, i)).generate_state(1, uint32)[0]``
  (= ``SeedSequence(root).spawn(2)[0].spawn(i + 1)[i]``), i the case index; with
  ``seed_by = "sample"`` i is the case's Monte Carlo sample index instead (0 for a
  pure grid), so every grid point sees the same random road;
* Monte Carlo key k draws its n values in order from
  ``default_rng(SeedSequence(root, spawn_key=(1, crc32(k))))``: adding a key
  leaves the others' samples unchanged and raising n only appends samples.
  Truncated normals use the inverse CDF (one uniform per sample).

Results (folder ``--out``, default ``runs/<sweep name>/``), sorted by case
index so every file but ``manifest.json`` is byte-identical whatever the
executor:

``results.csv``, ``.parquet``  one row per case x run: case, seed, every swept key,
                               run, controller, every metric, % reduction of the
                               headline metrics vs passive and vs pid of the same
                               case, error (empty when the run succeeded)
``summary.md``                 a table per grid point and run (mean [min, max] over
                               samples), then the failures
``<metric>.png``               the plot metric against ``plot.x``, one line per run
``<metric>_reduction_vs_passive.png``  its % reduction vs passive, per controller
``manifest.json``              versions, sweep hash, root seed, executor, wall times

Each case runs in a worker (:func:`run_case`) and sends back only its metrics,
seed, error and wall time, never timeseries.
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import math
import os
import platform
import sys
import threading
import time
import zlib
from concurrent import futures as cf
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

import numpy as np
from pydantic import (BaseModel, ConfigDict, Discriminator, Field, Tag, ValidationError,
                      field_validator, model_validator)

from . import assets
from .metrics import METRIC_KEYS, TABLE_METRICS
from . import assets as _assets
from .tomlio import read_toml, toml_value
from .scenario import ScenarioError, apply_overrides, parse_scenario

__all__ = ["SweepFile", "Sweep", "Case", "CaseResult", "SweepResult", "load_sweep", "run_case", "run_cases",
           "run_sweep", "results_table", "write_sweep_outputs", "shipped_sweeps", "add_cli",
           "cli_main", "HEADLINE_METRICS"]

#: Metrics whose % reduction vs passive and vs pid gets a column.
HEADLINE_METRICS = ("body_disp_rms", "body_acc_rms", "body_acc_wk_rms", "susp_defl_rms",
                    "tyre_defl_rms", "dynamic_tyre_load_ratio")
BASELINES = ("passive", "pid")
_UNITS = {**TABLE_METRICS, "body_acc_wk_rms": "m/s²", "f_act_rms": "N", "f_act_peak": "N", "lift_off_time": "s"}


# ---- the sweep file ----------------------------------------------------------

class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Uniform(_Strict):
    dist: Literal["uniform"]
    low: float
    high: float

    @model_validator(mode="after")
    def _order(self):
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.high > self.low):
            raise ValueError(f"need finite low < high, got low = {self.low}, high = {self.high}")
        return self

    def sample(self, rng, n):
        return rng.uniform(self.low, self.high, n).tolist()


class LogUniform(Uniform):
    dist: Literal["loguniform"]

    @model_validator(mode="after")
    def _positive(self):
        if self.low <= 0:
            raise ValueError(f"loguniform needs low > 0, got {self.low}")
        return self

    def sample(self, rng, n):
        return np.exp(rng.uniform(math.log(self.low), math.log(self.high), n)).tolist()


class Normal(_Strict):
    dist: Literal["normal"]
    mean: float
    std: float = Field(..., ge=0)
    low: Optional[float] = Field(None, description="truncation: no sample below")
    high: Optional[float] = Field(None, description="truncation: no sample above")

    @model_validator(mode="after")
    def _bounds(self):
        if self.low is not None and self.high is not None and not self.high > self.low:
            raise ValueError(f"need low < high, got low = {self.low}, high = {self.high}")
        if self.std == 0 and (self.low is not None or self.high is not None):
            raise ValueError("truncation needs std > 0")
        return self

    def sample(self, rng, n):
        if self.low is None and self.high is None:
            return rng.normal(self.mean, self.std, n).tolist()
        from scipy.special import ndtr, ndtri
        a = 0.0 if self.low is None else ndtr((self.low - self.mean) / self.std)
        b = 1.0 if self.high is None else ndtr((self.high - self.mean) / self.std)
        if not b - a > 1e-12:
            raise ValueError(f"[{self.low}, {self.high}] holds no probability of N({self.mean}, {self.std}²)")
        x = self.mean + self.std * ndtri(a + (b - a) * rng.uniform(0.0, 1.0, n))
        return np.clip(x, self.low if self.low is not None else -np.inf,
                       self.high if self.high is not None else np.inf).tolist()


class Choice(_Strict):
    dist: Literal["choice"]
    values: list[Any] = Field(..., min_length=1)

    def sample(self, rng, n):
        return [self.values[i] for i in rng.integers(0, len(self.values), n)]


Distribution = Annotated[Union[Uniform, LogUniform, Normal, Choice], Field(discriminator="dist")]


class Range(_Strict):
    start: float
    stop: float
    step: Optional[float] = None
    num: Optional[int] = Field(None, ge=1)

    @model_validator(mode="after")
    def _one(self):
        if (self.step is None) == (self.num is None):
            raise ValueError("give exactly one of `step` and `num`")
        if self.step is not None:
            n = (self.stop - self.start) / self.step if self.step else -1
            if n < 0 or abs(n - round(n)) > 1e-9 * max(1.0, abs(n)):
                raise ValueError(f"stop ({self.stop}) is not start ({self.start}) + a whole number of steps ({self.step})")
        return self

    def values(self) -> list[float]:
        if self.step is not None:
            n = int(round((self.stop - self.start) / self.step)) + 1
            raw = [self.start + i * self.step for i in range(n)]
        else:
            raw = np.linspace(self.start, self.stop, self.num).tolist()
        return [float(f"{v:.12g}") for v in raw]


GridValues = Annotated[Union[Annotated[list[Any], Tag("list")], Annotated[Range, Tag("range")]],
                       Discriminator(lambda v: "range" if isinstance(v, (dict, Range)) else "list")]


class MonteCarlo(_Strict):
    n: int = Field(..., ge=1, description="number of samples")
    dists: dict[str, Distribution] = Field(..., min_length=1)

    @model_validator(mode="before")
    @classmethod
    def _gather(cls, v):
        # The file writes the keys beside `n`; keep them apart from `n` here.
        if isinstance(v, dict) and "dists" not in v:
            v = {"n": v.get("n"), "dists": {k: x for k, x in v.items() if k != "n"}} if "n" in v else \
                {"dists": dict(v)}
        return v


class PlotConfig(_Strict):
    x: Optional[str] = Field(None, description="swept key on the x axis (default: the first)")
    metric: str = Field("body_acc_rms", description="metric on the y axis")
    log_y: Union[bool, Literal["auto"]] = "auto"
    x_marks: list[float] = Field(default_factory=list, description="reference x values: dashed vertical lines")
    x_marks_label: str = Field("", description="legend entry of the x_marks")

    @field_validator("metric")
    @classmethod
    def _metric(cls, v):
        if v not in METRIC_KEYS:
            raise ValueError(f"unknown metric {v!r}; known: {', '.join(METRIC_KEYS)}")
        return v


class SweepFile(_Strict):
    """The validated content of a sweep file."""

    name: str = Field(..., pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    scenario: str = Field(..., description="base scenario: relative to the sweep file, else shipped scenarios/")
    seed: int = Field(0, ge=0, description="root seed")
    seed_by: Literal["case", "sample"] = "case"
    set: list[str] = Field(default_factory=list, description="key=value overrides of every case")
    runs: Optional[list[str]] = Field(None, min_length=1, description="run names to keep (default: all)")
    grid: dict[str, GridValues] = Field(default_factory=dict)
    monte_carlo: Optional[MonteCarlo] = None
    plot: PlotConfig = PlotConfig()

    @model_validator(mode="after")
    def _keys(self):
        mc = list(self.monte_carlo.dists) if self.monte_carlo else []
        keys = list(self.grid) + mc
        if not keys:
            raise ValueError("nothing to sweep: give a [grid] or a [monte_carlo] table")
        both = sorted(set(self.grid) & set(mc))
        if both:
            raise ValueError(f"key(s) both in [grid] and [monte_carlo]: {both}")
        empty = [k for k, v in self.grid.items() if isinstance(v, list) and not v]
        if empty:
            raise ValueError(f"grid key(s) with no values: {empty}")
        for k in keys:
            if not k or any(not p for p in k.split(".")):
                raise ValueError(f"malformed key {k!r}")
            if k == "seed":
                raise ValueError("`seed` cannot be swept: case seeds derive from the root `seed` (see `seed_by`)")
        if self.plot.x is not None and self.plot.x not in keys:
            raise ValueError(f"plot.x = {self.plot.x!r} is not a swept key ({', '.join(keys)})")
        return self

    def keys(self) -> list[str]:
        return list(self.grid) + (list(self.monte_carlo.dists) if self.monte_carlo else [])


def _loc(parts) -> str:
    out = []
    for i, p in enumerate(parts):
        prev = parts[i - 1] if i else None
        if p == "dists" and prev == "monte_carlo" or p in ("list", "range") and i == 2 and parts[0] == "grid":
            continue
        if i == 3 and parts[:2] == ("monte_carlo", "dists") and p in ("uniform", "loguniform", "normal", "choice"):
            continue
        p = str(p)
        out.append(f'"{p}"' if "." in p else p)
    return ".".join(out) or "(top level)"


def _format(exc: ValidationError, source: str) -> list[str]:
    lines = []
    for err in exc.errors():
        msg = {"extra_forbidden": "unknown key", "union_tag_not_found": "missing `dist`"}.get(err["type"], err["msg"])
        lines.append(f"{source}: {_loc(tuple(err['loc']))}: {msg}")
    return lines


# ---- a loaded sweep and its cases ----------------------------------------------

@dataclass
class Case:
    """One case: its values of the swept keys, its seed and its scenario (raw dict)."""

    index: int
    seed: int
    values: dict[str, Any]
    overrides: list[str]
    raw: dict | None = None
    error: str | None = None  # the case's scenario is invalid (found before running)


@dataclass
class Sweep:
    spec: SweepFile
    source: str                       # the sweep file as named
    scenario_path: Path
    base_raw: dict                    # the scenario with `set` applied
    run_names: list[str]              # the runs every case is expected to have
    run_kinds: dict[str, str]
    cases: list[Case]
    sha256: str

    @property
    def keys(self) -> list[str]:
        return self.spec.keys()

    @property
    def plot_x(self) -> str:
        return self.spec.plot.x or self.keys[0]



def case_seed(root: int, index: int) -> int:
    """The seed of case (or sample) ``index`` under root seed ``root``."""
    return int(np.random.SeedSequence(root, spawn_key=(0, index)).generate_state(1, np.uint32)[0])


def sample_monte_carlo(spec: SweepFile) -> dict[str, list]:
    """The n samples of every Monte Carlo key, drawn from the root seed."""
    out = {}
    if spec.monte_carlo is None:
        return out
    for key, dist in spec.monte_carlo.dists.items():
        rng = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(1, zlib.crc32(key.encode()))))
        out[key] = dist.sample(rng, spec.monte_carlo.n)
    return out


def expand_cases(spec: SweepFile) -> list[Case]:
    """Every case of the sweep, in index order (no scenario yet)."""
    grid_points = list(itertools.product(*[v.values() if isinstance(v, Range) else list(v)
                                            for v in spec.grid.values()]))
    samples = sample_monte_carlo(spec)
    n_mc = spec.monte_carlo.n if spec.monte_carlo else 1
    cases = []
    for g, point in enumerate(grid_points):
        for s in range(n_mc):
            i = g * n_mc + s
            values = dict(zip(spec.grid, point))
            values.update({k: samples[k][s] for k in samples})
            seed = case_seed(spec.seed, s if spec.seed_by == "sample" else i)
            cases.append(Case(i, seed, values, [f"{k}={toml_value(v)}" for k, v in values.items()]))
    return cases


def _case_raw(sweep_base: dict, case: Case, runs: list[str] | None, source: str) -> dict:
    raw = apply_overrides(sweep_base, case.overrides, source=source)
    raw["seed"] = case.seed
    if runs is not None and isinstance(raw.get("controllers"), list):
        raw["controllers"] = [c for c in raw["controllers"]
                              if not isinstance(c, dict) or (c.get("name") or c.get("kind")) in runs]
    return raw


def _one_line(exc: BaseException) -> str:
    text = "; ".join(exc.messages) if isinstance(exc, ScenarioError) else f"{type(exc).__name__}: {exc}"
    return " ".join(text.split())



def load_sweep(path: str | Path, overrides: list[str] | None = None, check_cases: bool = False) -> Sweep:
    """Read and validate a sweep file and its base scenario; build every case.

    ``overrides`` (the CLI's ``--set``) follow the file's ``set``.  Raises
    :class:`~afc_mujoco.scenario.ScenarioError` for a malformed sweep (unknown
    key, bad distribution, missing scenario, a swept key the scenario has not).
    A case with an invalid value is the case's failure, not the sweep's: the
    worker that runs it records the error; ``check_cases`` validates every
    case here too and sets its ``error`` (such cases are then not dispatched).
    """
    path = Path(path)
    src = str(path)
    raw = read_toml(path)
    try:
        spec = SweepFile.model_validate(raw)
    except ValidationError as exc:
        raise ScenarioError(_format(exc, src)) from None
    try:
        cases = expand_cases(spec)
    except ValueError as exc:
        raise ScenarioError([f"{src}: monte_carlo: {exc}"]) from None
    sets = list(spec.set) + list(overrides or [])
    if overrides:
        spec = spec.model_copy(update={"set": sets})

    scen = path.parent / spec.scenario
    if not scen.is_file() and (assets.scenarios_dir() / spec.scenario).is_file():
        scen = assets.scenarios_dir() / spec.scenario
    if not scen.is_file():
        raise ScenarioError([f"{src}: scenario: file not found: {scen}"])
    base_dir = scen.parent.resolve()
    base = apply_overrides(read_toml(scen), sets, source=f"{src}: set")
    if spec.runs is not None:
        all_names = [c.get("name") or c.get("kind") for c in base.get("controllers", []) if isinstance(c, dict)]
        missing = [r for r in spec.runs if r not in all_names]
        if missing:
            raise ScenarioError([f"{src}: runs: no run {m!r} in {scen}; runs: {', '.join(all_names)}" for m in missing])
    probe = _case_raw(base, Case(0, spec.seed, {}, []), spec.runs, src)
    sc = parse_scenario(probe, source=f"{scen} (with {src}: set)", base_dir=base_dir)
    names = sc.run_names()

    errors = []
    first = cases[0]
    for k in spec.keys():   # a key the scenario has not is the sweep file's error, not a case's
        try:
            parse_scenario(_case_raw(base, Case(0, 0, {}, [f"{k}={toml_value(first.values[k])}"]), spec.runs, src),
                           source=src, base_dir=base_dir)
        except ScenarioError as exc:
            bad = [m for m in exc.messages if m.endswith(": unknown key") or "no entry" in m or "is not a table" in m]
            errors += [f"{src}: {_loc(('grid' if k in spec.grid else 'monte_carlo', k))}: "
                       f"not a key of {scen.name}: {m.split(': ', 1)[1]}" for m in bad]
    if errors:
        raise ScenarioError(errors)

    for case in cases:
        case_src = f"{src} case {case.index}"
        try:
            case.raw = _case_raw(base, case, spec.runs, case_src)
            if check_cases:
                parse_scenario(case.raw, source=case_src, base_dir=base_dir)
        except ScenarioError as exc:
            case.error = _one_line(exc)

    blob = json.dumps({"sweep": spec.model_dump(mode="json"), "scenario": base}, sort_keys=True, default=str)
    return Sweep(spec=spec, source=src, scenario_path=scen, base_raw=base, run_names=names,
                 run_kinds={c.name or c.kind: c.kind for c in sc.controllers}, cases=cases,
                 sha256=hashlib.sha256(blob.encode()).hexdigest())


def shipped_sweeps() -> list[Path]:
    """The sweep files shipped in scenarios/sweeps/."""
    return assets.shipped_studies("sweeps")


# ---- running -----------------------------------------------------------------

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
    from .simulation import simulate_run
    worker = f"{platform.node()}:{os.getpid()}"
    with _SIM_LOCK:
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            sc = parse_scenario(task.raw, source=task.source, base_dir=Path(task.base_dir))
        except ScenarioError as exc:
            return CaseResult(task.index, task.seed, [], _one_line(exc), time.perf_counter() - t0, worker,
                              time.process_time() - c0)
        runs = []
        for i, cfg in enumerate(sc.controllers):
            name = cfg.name or cfg.kind
            try:
                m = simulate_run(sc, i).metrics
                runs.append(RunRecord(name, cfg.kind, {k: None if v is None else float(v) for k, v in m.items()}))
            except Exception as exc:  # a diverging run, or anything else: record, go on
                runs.append(RunRecord(name, cfg.kind, None, _one_line(exc)))
        return CaseResult(task.index, sc.seed, runs, None, time.perf_counter() - t0, worker, time.process_time() - c0)


def run_cases(tasks: list[CaseTask]) -> list[CaseResult]:
    """Worker: several cases in one task (fewer round trips through a scheduler)."""
    return [run_case(t) for t in tasks]


def _chunks(cases: list[Case], ex) -> list[list[Case]]:
    """Consecutive cases grouped per task: up to the executor's ``max_chunk``
    (Dask: its per-task cost is ms of CPU in the scheduler), yet >= 8 tasks per
    worker so the load stays balanced."""
    workers = max(1, int(getattr(ex, "workers", 1)))
    size = max(1, min(int(getattr(ex, "max_chunk", 1)), len(cases) // (8 * workers)))
    return [cases[i:i + size] for i in range(0, len(cases), size)]


@dataclass
class SweepResult:
    sweep: Sweep
    cases: list[CaseResult]           # sorted by case index
    executor: str
    wall_time: float


def run_sweep(sweep: Sweep, executor: cf.Executor | str | None = None, progress: bool = False) -> SweepResult:
    """Run every case of ``sweep`` on ``executor`` (an Executor, or a spec for
    :func:`~afc_mujoco.executors.make_executor`; the default is the process pool).
    A spec's executor is shut down at the end; a given one is left to the caller."""
    from .executors import make_executor
    own = not isinstance(executor, cf.Executor)
    ex = make_executor(executor) if own else executor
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
                results = [CaseResult(c.index, c.seed, [], f"worker failed: {_one_line(exc)}") for c in chunk]
            for r in results:
                record(r)

    try:
        for chunk in _chunks(todo, ex):
            while len(pending) >= window:
                collect()
            tasks = [CaseTask(c.index, c.seed, c.raw, f"{sweep.source} case {c.index}", base_dir) for c in chunk]
            try:
                pending[ex.submit(run_cases, tasks)] = chunk
            except Exception as exc:  # e.g. a broken pool
                for c in chunk:
                    record(CaseResult(c.index, c.seed, [], f"worker failed: {_one_line(exc)}"))
        while pending:
            collect()
    except BaseException:
        if own:
            ex.shutdown(wait=False, cancel_futures=True)
        raise
    finally:
        bar.close()
    if own:
        ex.shutdown(wait=True)
    return SweepResult(sweep, [done[i] for i in sorted(done)], getattr(ex, "describe", type(ex).__name__),
                       time.perf_counter() - t0)


# ---- results -----------------------------------------------------------------

def _find_baseline(base: str, runs: list[str], kinds: dict[str, str]) -> str | None:
    return base if base in runs else next((r for r in runs if kinds.get(r) == base), None)


def results_table(result: SweepResult) -> tuple[list[str], list[list]]:
    """(columns, rows) of results.csv: one row per case x run, in case order."""
    sw = result.sweep
    baselines = [b for b in BASELINES if _find_baseline(b, sw.run_names, sw.run_kinds)]
    # METRIC_KEYS, then any others a run reports (e.g. force tracking of a strut), first seen first
    metric_keys = list(METRIC_KEYS)
    for cr in result.cases:
        for r in cr.runs:
            metric_keys += [k for k in (r.metrics or {}) if k not in metric_keys]
    cols = (["case", "seed"] + sw.keys + ["run", "controller"] + metric_keys
            + [f"{k}_reduction_vs_{b}_pct" for b in baselines for k in HEADLINE_METRICS] + ["error"])
    cases = {c.index: c for c in sw.cases}
    rows = []
    for cr in result.cases:
        values = [cases[cr.index].values[k] for k in sw.keys]
        recs = cr.runs or [RunRecord(n, sw.run_kinds.get(n, ""), None, None) for n in sw.run_names]
        names = [r.name for r in recs]
        kinds = {r.name: r.controller for r in recs}
        by_name = {r.name: r for r in recs}
        for r in recs:
            row = [cr.index, cr.seed, *values, r.name, r.controller]
            row += [(r.metrics or {}).get(k) for k in metric_keys]
            for b in baselines:
                bn = _find_baseline(b, names, kinds)
                bm = by_name[bn].metrics if bn else None
                for k in HEADLINE_METRICS:
                    x, xb = (r.metrics or {}).get(k), (bm or {}).get(k)
                    ok = x is not None and xb is not None and math.isfinite(x) and math.isfinite(xb) and xb != 0
                    row.append(100.0 * (1.0 - x / xb) if ok else None)
            row.append(cr.error or r.error)
            rows.append(row)
    return cols, rows


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    if isinstance(v, (bool, list, dict)):
        return toml_value(v)
    return str(v)


def results_csv(cols, rows) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for row in rows:
        w.writerow([_cell(v) for v in row])
    return buf.getvalue()


def results_parquet(cols, rows) -> bytes | None:
    """Parquet bytes of the table, or None without pyarrow."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    arrays = {}
    for j, c in enumerate(cols):
        col = [row[j] for row in rows]
        vals = [v for v in col if v is not None]
        if c in ("run", "controller", "error"):
            typ = pa.string()
        elif all(isinstance(v, bool) for v in vals) and vals:
            typ = pa.bool_()
        elif all(isinstance(v, int) and not isinstance(v, bool) for v in vals) and vals:
            typ = pa.int64()
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            typ, col = pa.float64(), [None if v is None else float(v) for v in col]
        else:
            typ, col = pa.string(), [None if v is None else _cell(v) for v in col]
        arrays[c] = pa.array(col, type=typ)
    buf = pa.BufferOutputStream()
    pq.write_table(pa.table(arrays), buf)
    return buf.getvalue().to_pybytes()


def _stat(xs: list[float], fmt: str) -> str:
    xs = [x for x in xs if x is not None and math.isfinite(x)]
    if not xs:
        return "n/a"
    if len(xs) == 1:
        return format(xs[0], fmt)
    return f"{format(sum(xs) / len(xs), fmt)} [{format(min(xs), fmt)}, {format(max(xs), fmt)}]"


def summary_markdown(result: SweepResult, cols, rows) -> str:
    """summary.md: per grid point and run, mean [min, max] over the Monte Carlo samples."""
    sw, spec = result.sweep, result.sweep.spec
    ix = {c: j for j, c in enumerate(cols)}
    n_failed = sum(1 for r in rows if r[ix["error"]])
    lines = [f"# Sweep `{spec.name}`", ""]
    if spec.description:
        lines += [spec.description, ""]
    lines += [f"- scenario: `{sw.scenario_path.name}`; root seed {spec.seed} (seeds by {spec.seed_by})",
              f"- {len(sw.cases)} cases x {len(sw.run_names)} runs; {n_failed} failed run(s)",
              f"- grid: {', '.join(f'`{k}`' for k in spec.grid) or 'none'}; Monte Carlo: "
              + (f"{spec.monte_carlo.n} samples of {', '.join(f'`{k}`' for k in spec.monte_carlo.dists)}"
                 if spec.monte_carlo else "none"), ""]
    shown = ["body_acc_rms", "body_disp_rms", "susp_defl_rms", "tyre_defl_rms", "dynamic_tyre_load_ratio"]
    reds = [c for c in ("body_acc_rms_reduction_vs_passive_pct", "body_acc_rms_reduction_vs_pid_pct") if c in ix]
    head = list(spec.grid) + ["run", "n ok", "failed"] + [f"{k} [{_UNITS.get(k, '-')}]" for k in shown] + \
        [c.replace("body_acc_rms_reduction_vs_", "body acc vs ").replace("_pct", " [%]") for c in reds]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    groups: dict[tuple, list] = {}
    for r in rows:
        groups.setdefault((tuple(_cell(r[ix[k]]) for k in spec.grid), r[ix["run"]]), []).append(r)
    order = {n: i for i, n in enumerate(sw.run_names)}
    for (gv, run), rs in sorted(groups.items(), key=lambda kv: (min(r[0] for r in kv[1]), order.get(kv[0][1], 99))):
        ok = [r for r in rs if not r[ix["error"]]]
        cells = list(gv) + [run, str(len(ok)), str(len(rs) - len(ok))]
        cells += [_stat([r[ix[k]] for r in ok], ".4g") for k in shown]
        cells += [_stat([r[ix[c]] for r in ok], ".1f") for c in reds]
        lines.append("| " + " | ".join(cells) + " |")
    failed = [r for r in rows if r[ix["error"]]]
    if failed:
        lines += ["", f"## Failed runs ({len(failed)})", "", "| case | " + " | ".join(sw.keys) + " | run | error |",
                  "|" + "---|" * (len(sw.keys) + 3)]
        for r in failed[:50]:
            err = r[ix["error"]]
            err = err if len(err) <= 160 else err[:157] + "..."
            lines.append(f"| {r[0]} | " + " | ".join(_cell(r[ix[k]]) for k in sw.keys)
                         + f" | {r[ix['run']]} | {err.replace('|', '/')} |")
        if len(failed) > 50:
            lines.append(f"| ... | {len(failed) - 50} more in results.csv |")
    return "\n".join(lines) + "\n"


def _plot(result: SweepResult, cols, rows, ycol: str, ylabel: str, runs: list[str], log_y) -> bytes:
    """PNG bytes: ``ycol`` against the plot key, one colour per run (the same in
    every plot), failed runs as crosses of that colour along the bottom."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.transforms import blended_transform_factory

    sw = result.sweep
    xkey = sw.plot_x
    ix = {c: j for j, c in enumerate(cols)}
    xs_all = [r[ix[xkey]] for r in rows]
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in xs_all)
    cats = sorted({_cell(v) for v in xs_all}) if not numeric else []
    xpos = (lambda v: float(v)) if numeric else (lambda v: float(cats.index(_cell(v))))
    fig, ax = plt.subplots(figsize=(8, 5))
    ys_pos = []
    scatter = xkey not in sw.spec.grid     # a Monte Carlo key: a cloud, no line
    colour = {n: f"C{i % 10}" for i, n in enumerate(sw.run_names)}
    for i, run in enumerate(runs):
        rs = [r for r in rows if r[ix["run"]] == run]
        pts = sorted((xpos(r[ix[xkey]]), r[ix[ycol]]) for r in rs if not r[ix["error"]] and r[ix[ycol]] is not None)
        if pts:
            x, y = map(np.asarray, zip(*pts))
            ys_pos += [v for v in y if v > 0]
            ux = np.unique(x)
            if scatter:
                ax.plot(x, y, "o", ms=4, alpha=0.7, color=colour[run], label=run)
            elif len(ux) < len(x):  # repeated x (Monte Carlo or another key): points + the mean per x
                ax.plot(ux, [y[x == u].mean() for u in ux], "-", lw=1.4, color=colour[run], label=f"{run} (mean)")
                ax.plot(x, y, ".", ms=4, alpha=0.4, color=colour[run])
            else:
                ax.plot(x, y, "-o", ms=3.5, lw=1.4, color=colour[run], label=run)
        bad = [xpos(r[ix[xkey]]) for r in rs if r[ix["error"]]]
        if bad:
            tr = blended_transform_factory(ax.transData, ax.transAxes)
            ax.plot(bad, [0.02 + 0.03 * i] * len(bad), "x", color=colour[run], ms=7, mew=1.8,
                    transform=tr, label=f"{run}: failed")
    if log_y is True or (log_y == "auto" and ys_pos and max(ys_pos) > 30 * min(ys_pos)):
        ax.set_yscale("log")
    for j, xm in enumerate(sw.spec.plot.x_marks if numeric else []):
        ax.axvline(xm, color="0.4", ls="--", lw=1.0, label=(sw.spec.plot.x_marks_label or None) if j == 0 else None)
    if not numeric:
        ax.set_xticks(range(len(cats)), cats)
    ax.set_xlabel(xkey)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3, which="both")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc="best")
    ax.set_title(f"{sw.spec.name}: {ylabel}", fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def manifest(result: SweepResult, files: list[str]) -> dict:
    from .outputs import versions
    from importlib import metadata
    v = versions()
    for pkg in ("pydantic", "pyarrow", "dask", "distributed"):
        try:
            v[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            v[pkg] = "not installed"
    sw = result.sweep
    return {"sweep": sw.spec.name, "sweep_file": sw.source, "sweep_sha256": sw.sha256,
            "scenario_file": str(sw.scenario_path), "root_seed": sw.spec.seed, "seed_by": sw.spec.seed_by,
            "executor": result.executor, "wall_time_s": round(result.wall_time, 4),
            "n_cases": len(sw.cases), "versions": v, "platform": platform.platform(), "argv": sys.argv,
            "files": files, "validated_sweep": sw.spec.model_dump(mode="json"),
            "cases": [{"case": c.index, "seed": c.seed, "wall_time_s": round(c.wall_time, 4),
                       "cpu_time_s": round(c.cpu_time, 4), "worker": c.worker} for c in result.cases]}


def write_sweep_outputs(result: SweepResult, out_dir: str | Path) -> list[Path]:
    """Write every output of a finished sweep: all contents are built first, then
    each file goes to ``<name>.tmp`` and is renamed (see outputs.atomic_write)."""
    from .outputs import atomic_write
    sw, plot = result.sweep, result.sweep.spec.plot
    cols, rows = results_table(result)
    files: dict[str, bytes | str] = {"results.csv": results_csv(cols, rows)}
    pq_bytes = results_parquet(cols, rows)
    if pq_bytes is not None:
        files["results.parquet"] = pq_bytes
    else:
        print("note: results.parquet skipped (pip install 'afc-mujoco[parquet]')", file=sys.stderr)
    files["summary.md"] = summary_markdown(result, cols, rows)
    m = plot.metric
    files[f"{m}.png"] = _plot(result, cols, rows, m, f"{m} [{_UNITS.get(m, '-')}]", sw.run_names, plot.log_y)
    red = f"{m}_reduction_vs_passive_pct"
    if red in cols and m in HEADLINE_METRICS:
        others = [n for n in sw.run_names if n != _find_baseline("passive", sw.run_names, sw.run_kinds)]
        files[f"{m}_reduction_vs_passive.png"] = _plot(result, cols, rows, red, f"{m} reduction vs passive [%]",
                                                        others, False)
    files["manifest.json"] = json.dumps(manifest(result, sorted(files)), indent=2) + "\n"
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        atomic_write(out / name, data)
    return [out / n for n in files]


# ---- command line (wired into afc_mujoco.cli by `add_cli` / `cli_main`) -------

def add_cli(subparsers) -> None:
    """Add the ``sweep`` subcommand to an argparse subparsers object."""
    import argparse
    from .executors import EXECUTOR_HELP
    p = subparsers.add_parser("sweep", help="robustness sweep: grid / Monte Carlo cases of a scenario",
                              description="Run every case of a sweep file (scenarios/sweeps/README.md) and "
                                          "write results.csv/.parquet, summary.md, plots and manifest.json.")
    p.add_argument("sweep", help="sweep TOML file, e.g. scenarios/sweeps/payload.toml")
    p.add_argument("--executor", default="process", metavar="SPEC", help=EXECUTOR_HELP)
    p.add_argument("--out", type=Path, help="output folder [runs/<sweep name>/]")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key in every case, after the file's `set` (repeatable)")
    p.add_argument("--dry-run", action="store_true",
                   help="validate and list the cases (index, seed, overrides) and exit; nothing runs")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bar on stderr [when stderr is a terminal]")
    p.set_defaults(func=cli_main)



def cli_main(args) -> int:
    """Run ``afc-mujoco sweep``; bad input raises ScenarioError (the CLI prints it, exit 2)."""
    from .executors import ExecutorError, make_executor
    sweep = load_sweep(_assets.resolve_named(args.sweep, "", "sweeps"), args.overrides, check_cases=args.dry_run)
    if args.dry_run:
        for c in sweep.cases:
            print(f"case {c.index:>5}  seed {c.seed:>10}  {' '.join(c.overrides)}"
                  + (f"  INVALID: {c.error}" if c.error else ""))
        print(f"{len(sweep.cases)} cases x {len(sweep.run_names)} runs ({', '.join(sweep.run_names)})")
        return 0
    try:
        ex = make_executor(args.executor)
    except ExecutorError as exc:
        raise ScenarioError([str(exc)]) from None
    try:
        progress = sys.stderr.isatty() if args.progress is None else args.progress
        result = run_sweep(sweep, ex, progress=progress)
    except BaseException:
        ex.shutdown(wait=False, cancel_futures=True)
        raise
    ex.shutdown(wait=True)
    out = args.out if args.out is not None else Path("runs") / sweep.spec.name
    files = write_sweep_outputs(result, out)
    cols, rows = results_table(result)
    print(summary_markdown(result, cols, rows))
    n_failed = sum(1 for r in rows if r[-1])
    print(f"wrote {len(files)} files to {out}/ ({len(sweep.cases)} cases, {n_failed} failed run(s), "
          f"{result.wall_time:.1f} s on {result.executor})")
    return 0
