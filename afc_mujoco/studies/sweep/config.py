"""The sweep file: its validated model, its cases (values and seeds), and loading it with its scenario.

See :mod:`afc_mujoco.studies.sweep` for the file format, the cases and the seeds.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

import numpy as np
from pydantic import Discriminator, Field, Tag, ValidationError, field_validator, model_validator

from ... import assets
from ...errors import ScenarioError
from ...halfcar.contract import PITCH_KEYS
from ...metrics import METRIC_KEYS

#: What a half car adds (afc_mujoco.halfcar.metrics): pitch, the worse corner's peak command, each
#: corner's quarter-car metrics under its prefix.
HALF_CAR_METRICS = PITCH_KEYS + ("f_cmd_peak",) + tuple(f"{c}_{k}" for c in ("front", "rear") for k in METRIC_KEYS)
from ...scenario import apply_overrides, parse_scenario
from ...strict import Strict
from ...tomlio import read_toml, toml_value
from ..common import one_line

__all__ = ["Uniform", "LogUniform", "Normal", "Choice", "Range", "MonteCarlo", "PlotConfig", "SweepFile",
           "Case", "Sweep", "case_seed", "sample_monte_carlo", "expand_cases", "case_overrides", "load_sweep",
           "shipped_sweeps"]


# ---- the sweep file ----------------------------------------------------------

#: Most cases of one sweep (grid points x Monte Carlo samples; each case is a
#: scenario run, its metrics kept in memory).
MAX_CASES = 100_000


class Uniform(Strict):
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


class Normal(Strict):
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


class Choice(Strict):
    dist: Literal["choice"]
    values: list[Any] = Field(..., min_length=1)

    def sample(self, rng, n):
        return [self.values[i] for i in rng.integers(0, len(self.values), n)]


Distribution = Annotated[Union[Uniform, LogUniform, Normal, Choice], Field(discriminator="dist")]


class Range(Strict):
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
            if not math.isfinite(n):   # a step so small the count overflows: far above MAX_CASES
                raise ValueError(f"(stop - start) / step = ({self.stop} - {self.start}) / {self.step} values; "
                                 f"at most {MAX_CASES} cases in one sweep")
            if n < 0 or abs(n - round(n)) > 1e-9 * max(1.0, abs(n)):
                raise ValueError(f"stop ({self.stop}) is not start ({self.start}) + a whole number of steps ({self.step})")
        return self

    def count(self) -> int:
        """How many values the range holds (without listing them)."""
        return int(round((self.stop - self.start) / self.step)) + 1 if self.step is not None else self.num

    def values(self) -> list[float]:
        if self.step is not None:
            n = int(round((self.stop - self.start) / self.step)) + 1
            raw = [self.start + i * self.step for i in range(n)]
        else:
            raw = np.linspace(self.start, self.stop, self.num).tolist()
        return [float(f"{v:.12g}") for v in raw]


GridValues = Annotated[Union[Annotated[list[Any], Tag("list")], Annotated[Range, Tag("range")]],
                       Discriminator(lambda v: "range" if isinstance(v, (dict, Range)) else "list")]


class MonteCarlo(Strict):
    n: int = Field(..., ge=1, le=MAX_CASES, description="number of samples")
    dists: dict[str, Distribution] = Field(..., min_length=1)

    @model_validator(mode="before")
    @classmethod
    def _gather(cls, v):
        # The file writes the keys beside `n`; keep them apart from `n` here.
        if isinstance(v, dict) and "dists" not in v:
            v = {"n": v.get("n"), "dists": {k: x for k, x in v.items() if k != "n"}} if "n" in v else \
                {"dists": dict(v)}
        return v


class PlotConfig(Strict):
    x: Optional[str] = Field(None, description="swept key on the x axis (default: the first)")
    metric: str = Field("body_acc_rms", description="metric on the y axis")
    log_y: Union[bool, Literal["auto"]] = "auto"
    x_marks: list[float] = Field(default_factory=list, description="reference x values: dashed vertical lines")
    x_marks_label: str = Field("", description="legend entry of the x_marks")

    @field_validator("metric")
    @classmethod
    def _metric(cls, v):
        if v not in METRIC_KEYS and v not in HALF_CAR_METRICS:
            raise ValueError(f"unknown metric {v!r}; known: {', '.join(METRIC_KEYS)} (a half car also: "
                             f"{', '.join(PITCH_KEYS)}, f_cmd_peak, and front_/rear_<metric>)")
        return v


class SweepFile(Strict):
    """The validated content of a sweep file."""

    name: str = Field(..., pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$", max_length=100)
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
        sizes = [v.count() if isinstance(v, Range) else len(v) for v in self.grid.values()]
        n = math.prod(sizes) * (self.monte_carlo.n if self.monte_carlo else 1)
        if n > MAX_CASES:
            parts = " x ".join([str(k) for k in sizes] + ([f"n = {self.monte_carlo.n}"] if self.monte_carlo else []))
            raise ValueError(f"{parts} = {n:.3g} cases; at most {MAX_CASES} in one sweep")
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
        msg = {"extra_forbidden": "unknown key", "union_tag_not_found": "missing `dist`"}.get(
            err["type"], err["msg"].removeprefix("Value error, "))
        lines.append(f"{source}: {_loc(tuple(err['loc']))}: {msg}")
    return lines


# ---- a loaded sweep and its cases ----------------------------------------------

@dataclass
class Case:
    """One case: its values of the swept keys (typed, as drawn or listed), its seed and
    its scenario (raw dict)."""

    index: int
    seed: int
    values: dict[str, Any]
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
            cases.append(Case(i, seed, values))
    return cases


def case_overrides(values: dict[str, Any]) -> list[str]:
    """The ``key=value`` overrides that set ``values`` in a scenario, as exact TOML
    (floats by ``repr``): every value arrives bit for bit, validated like ``--set``."""
    return [f"{k}={toml_value(v)}" for k, v in values.items()]


def _case_raw(sweep_base: dict, case: Case, runs: list[str] | None, source: str) -> dict:
    raw = apply_overrides(sweep_base, case_overrides(case.values), source=source)
    raw["seed"] = case.seed
    if runs is not None and isinstance(raw.get("controllers"), list):
        raw["controllers"] = [c for c in raw["controllers"]
                              if not isinstance(c, dict) or (c.get("name") or c.get("kind")) in runs]
    return raw


def load_sweep(path: str | Path, overrides: list[str] | None = None, check_cases: bool = False) -> Sweep:
    """Read and validate a sweep file and its base scenario; build every case.

    ``overrides`` (the CLI's ``--set``) follow the file's ``set``.  Raises
    :class:`~afc_mujoco.errors.ScenarioError` for a malformed sweep (unknown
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
    probe = _case_raw(base, Case(0, spec.seed, {}), spec.runs, src)
    sc = parse_scenario(probe, source=f"{scen} (with {src}: set)", base_dir=base_dir)
    names = sc.run_names()
    if spec.plot.metric in HALF_CAR_METRICS and spec.plot.metric not in METRIC_KEYS and not sc.rig.half_car:
        raise ScenarioError([f"{src}: plot.metric: {spec.plot.metric!r} is a half-car metric; {scen.name} is a "
                             f"quarter car"])

    errors = []
    first = cases[0]
    for k in spec.keys():   # a key the scenario has not is the sweep file's error, not a case's
        try:
            parse_scenario(_case_raw(base, Case(0, 0, {k: first.values[k]}), spec.runs, src),
                           source=src, base_dir=base_dir)
        except ScenarioError as exc:
            bad = [m for m in exc.messages if ": unknown key" in m or "no entry" in m or "is not a table" in m]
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
            case.error = one_line(exc)

    blob = json.dumps({"sweep": spec.model_dump(mode="json"), "scenario": base}, sort_keys=True, default=str)
    return Sweep(spec=spec, source=src, scenario_path=scen, base_raw=base, run_names=names,
                 run_kinds={c.name or c.kind: c.kind for c in sc.controllers}, cases=cases,
                 sha256=hashlib.sha256(blob.encode()).hexdigest())


def shipped_sweeps() -> list[Path]:
    """The sweep files shipped in scenarios/sweeps/."""
    return assets.shipped_studies("sweeps")
