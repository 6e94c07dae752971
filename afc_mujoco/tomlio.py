"""TOML in and out for scenarios and study files (one place for both).

``read_toml(path)`` turns every way a file can be unreadable into a
:class:`~afc_mujoco.errors.ScenarioError` naming the file; ``toml_value(v)``
writes a value back as exact TOML text (floats by ``repr``, so a value passed
on as ``--set key=<text>`` reaches the scenario bit for bit); ``toml_document(d)``
writes a whole table (a scenario a study made) that reads back as ``d``.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from pathlib import Path

from .errors import ScenarioError

__all__ = ["read_toml", "toml_value", "toml_key", "toml_document"]


def read_toml(path: Path) -> dict:
    """Parse a TOML file; raises ScenarioError naming the file."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError([f"{path}: file not found"])
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([f"{path}: not valid TOML: {exc}"]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError([f"{path}: cannot read: {exc}"]) from None


def toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k, ensure_ascii=False)


def toml_value(v) -> str:
    """Exact TOML text of a value (floats by repr: they round-trip bit for bit)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise ValueError(f"not a TOML value: {v!r}")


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
