"""What every study shares: reading its file, one-line errors, its command-line options, its manifest."""

from __future__ import annotations

import argparse
import platform
import sys
from pathlib import Path
from typing import Callable

from pydantic import BaseModel, ValidationError

from ..errors import ScenarioError
from ..fileio import versions
from ..scenario import apply_overrides
from ..tomlio import read_toml

__all__ = ["validation_messages", "one_line", "read_study", "add_study_arguments", "progress_log",
           "manifest_base", "unique_keys", "MAX_POPULATION", "MAX_EVALUATIONS", "MAX_TUNED", "count",
           "check_size"]

# ---- study sizes ---------------------------------------------------------------
# Every size a study file sets is bounded, so that a typing slip (1e5 for 1e2) is a
# one-line error naming the key and the limit, not an hour of work or a MemoryError.
# The limits are far above what a real study asks (the shipped ones in brackets).

#: Most individuals of one optimiser generation (league, optimise) [8-16]: pymoo's
#: duplicate elimination and NSGA-II's sorting hold population^2 distances
#: (1000: 8 MB; 1e5: 75 GiB).
MAX_POPULATION = 1000
#: Most evaluations of one optimisation, population x (generations + 1) (optimise; the
#: league per tuned scheme) [40-144]: each evaluation is a simulation (the league: one
#: per training road) and its result is kept for the report.
MAX_EVALUATIONS = 100_000
#: Most tuned variables of one optimisation [1-5]: a search over more is not one a
#: population of MAX_POPULATION can explore.
MAX_TUNED = 100


def count(n: float) -> str:
    """A count for a message: ``40``, ``1.5e5``, ``1e10``."""
    if abs(n) < 1e5 and float(n).is_integer():
        return str(int(n))
    return f"{n:.3g}".replace("e+0", "e").replace("e+", "e")


def check_size(what: str, n: float, limit: float, unit: str = "") -> None:
    """Refuse a study size above its limit (in a validator): ``<what> = <n> <unit>; at most <limit>``."""
    if n > limit:
        unit = f" {unit}" if unit else ""
        raise ValueError(f"{what} = {count(n)}{unit}; at most {count(limit)}")


def unique_keys(items) -> None:
    """Refuse a list of tuned variables that names one ``key`` twice (a field validator's check)."""
    keys = [x.key for x in items]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise ValueError(f"keys must be unique: {dup} repeated")


def validation_messages(exc: ValidationError, source: str) -> list[str]:
    """One line per pydantic error: ``<source>: <dotted key>: <message>``."""
    out = []
    for err in exc.errors():
        key = ".".join(str(p) for p in err["loc"]) or "(top level)"
        msg = "unknown key" if err["type"] == "extra_forbidden" else err["msg"].removeprefix("Value error, ")
        out.append(f"{source}: {key}: {msg}")
    return out


def one_line(exc: BaseException) -> str:
    """An error as one line: a ScenarioError's messages joined by "; ", else ``Type: text``."""
    text = "; ".join(exc.messages) if isinstance(exc, ScenarioError) else f"{type(exc).__name__}: {exc}"
    return " ".join(text.split())


def read_study(path: Path, overrides: list[str] | None, model: type[BaseModel]):
    """A study file validated by ``model`` after its ``--set`` overrides; ScenarioError naming file and key."""
    raw = read_toml(path)
    if overrides:
        raw = apply_overrides(raw, overrides, source=f"{path} (--set)")
    try:
        return model.model_validate(raw)
    except ValidationError as exc:
        raise ScenarioError(validation_messages(exc, str(path))) from None


def add_study_arguments(p: argparse.ArgumentParser, example: str, set_example: str) -> None:
    """The options of every study command: the file, ``--out``, ``--set``, ``--quiet``.

    example: a shipped study file; set_example: a ``--set`` of it, for the help.
    """
    p.add_argument("study", type=Path, help=f"study TOML, e.g. {example}")
    p.add_argument("--out", type=Path, help="output folder [runs/<study name>/]")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help=f"override a study key, e.g. {set_example} (repeatable)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def progress_log(args) -> Callable[[str], None]:
    """Where a study's progress lines go: stderr, or nowhere with ``--quiet``."""
    if getattr(args, "quiet", False):
        return lambda s: None
    return lambda s: print(s, file=sys.stderr, flush=True)


def manifest_base(*extra_packages: str) -> dict:
    """The provenance every manifest.json starts from: versions, platform, command line."""
    return {"versions": versions(*extra_packages), "platform": platform.platform(), "argv": sys.argv}
