"""``--set key=value``: overrides applied to a raw scenario or study table before validation.

Keys are dotted paths into the TOML document; ``controllers.<i|name>.key``
addresses one entry of an array of tables by index or by its ``name`` (or
``kind``).  Values are TOML values (``0.002``, ``true``, ``"text"``, ``[1, 2]``);
a bare word is a string.  The result is validated exactly like the file.
"""

from __future__ import annotations

import json
import tomllib

from .errors import ScenarioError
from .tomlio import MAX_DEPTH, nesting_depth

__all__ = ["apply_overrides"]


def _parse_value(text: str):
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(raw: dict, overrides: list[str], source: str = "--set",
                    resolved: dict[str, str] | None = None) -> dict:
    """Apply ``key=value`` strings to a raw scenario dict (returns a new dict).

    Keys are dotted paths; ``controllers.<i|name>.key`` addresses one entry.
    Values are TOML values (``0.002``, ``true``, ``"text"``, ``[1, 2]``); a bare
    word is a string.  ``resolved``, when given, receives each key as a path of
    indexes (``controllers.1.pid.kp``) -> the override that set it, so that
    validation can blame ``--set`` rather than the file.
    """
    out = json.loads(json.dumps(raw))
    errors = []
    for item in overrides:
        if "=" not in item:
            errors.append(f"{source}: {item!r}: expected key=value")
            continue
        key, text = item.split("=", 1)
        key = key.strip()
        parts = key.split(".")
        if not key or any(not p for p in parts):
            errors.append(f"{source}: {key!r}: empty key")
            continue
        try:
            value = _parse_value(text)
        except RecursionError:
            value = None
        if value is None or len(parts) + nesting_depth(value) > MAX_DEPTH:
            errors.append(f"{source}: {key[:60]}: nested too deep (at most {MAX_DEPTH} levels of keys, tables "
                          "and arrays)")
            continue
        node = out
        ok = True
        path = []
        for i, part in enumerate(parts[:-1]):
            if isinstance(node, list):
                idx = _list_index(node, part)
                if idx is None:
                    errors.append(f"{source}: {key}: no entry {part!r} in {'.'.join(parts[:i]) or 'scenario'}")
                    ok = False
                    break
                node = node[idx]
                path.append(str(idx))
                continue
            path.append(part)
            if isinstance(node, dict):
                node = node.setdefault(part, {})
                if not isinstance(node, (dict, list)):
                    errors.append(f"{source}: {key}: {'.'.join(parts[:i + 1])} is not a table")
                    ok = False
                    break
        if not ok:
            continue
        last = parts[-1]
        if isinstance(node, list):
            idx = _list_index(node, last)
            if idx is None:
                errors.append(f"{source}: {key}: no entry {last!r}")
                continue
            node[idx] = value
            last = str(idx)
        else:
            node[last] = value
        if resolved is not None:
            resolved[".".join(path + [last])] = item
    if errors:
        raise ScenarioError(errors)
    return out


def _list_index(node: list, part: str):
    if part.isdigit():
        i = int(part)
        return i if i < len(node) else None
    for i, entry in enumerate(node):
        if isinstance(entry, dict) and (entry.get("name") or entry.get("kind")) == part:
            return i
    return None
