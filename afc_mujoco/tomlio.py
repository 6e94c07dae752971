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
import os
import re
import stat
import tomllib
from pathlib import Path

from .errors import ScenarioError

__all__ = ["read_toml", "read_regular", "nesting_depth", "toml_value", "toml_key", "toml_document",
           "MAX_TOML_BYTES", "MAX_DEPTH"]


#: Largest scenario or study file [bytes] (the shipped ones are a few kB).
MAX_TOML_BYTES = 1 << 20
#: Deepest nesting of tables and arrays in a scenario or study file.
MAX_DEPTH = 32


def read_regular(path: Path, limit: int, what: str = "file") -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes; ``OSError`` or ``ValueError``
    (one line) otherwise.  Opened without blocking, so a FIFO or a device is refused, not waited on."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    with open(fd, "rb") as f:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise ValueError(f"not a regular file (a {what} must be one)")
        data = f.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"larger than {limit} bytes, the limit of a {what}")
    return data


def nesting_depth(value, limit: int = MAX_DEPTH) -> int:
    """Depth of nested tables and arrays (a scalar is 0), counted without recursion and
    up to ``limit + 1`` (deeper is not explored)."""
    depth, level = 0, [value]
    while level and depth <= limit:
        nxt = []
        for v in level:
            if isinstance(v, dict):
                nxt.extend(v.values())
            elif isinstance(v, list):
                nxt.extend(v)
        if not nxt:
            break
        depth += 1
        level = nxt
    return depth


def read_toml(path: Path) -> dict:
    """Parse a TOML file; raises ScenarioError naming the file."""
    path = Path(path)
    if not os.path.lexists(path):      # (a link loop or a dangling link exists: said below as what it is)
        raise ScenarioError([f"{path}: file not found"])
    try:
        data = read_regular(path, MAX_TOML_BYTES, "scenario or study file")
        doc = tomllib.loads(data.decode("utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([f"{path}: not valid TOML: {exc}"]) from None
    except RecursionError:
        raise ScenarioError([f"{path}: nested too deep (at most {MAX_DEPTH} levels of tables and arrays)"]) from None
    except ValueError as exc:       # not a regular file, too large, not UTF-8
        raise ScenarioError([f"{path}: cannot read: {exc}"]) from None
    except OSError as exc:
        raise ScenarioError([f"{path}: cannot read: {exc.strerror or exc}"]) from None
    if nesting_depth(doc) > MAX_DEPTH:
        raise ScenarioError([f"{path}: nested too deep (at most {MAX_DEPTH} levels of tables and arrays)"])
    return doc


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
