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
           "manifest_base", "unique_keys"]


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
