"""Error messages a user reads: one line each, naming what they wrote and what is known.

``known_names`` lists the known names of a kind of thing, with a "did you mean"
where one is close (``difflib``); ``blame_overrides`` moves a message about a
key set by ``--set`` from the file to the override.  The command line prints
every message on one line (see :func:`one_line`).
"""

from __future__ import annotations

import difflib
import typing
from typing import Iterable

__all__ = ["known_names", "did_you_mean", "blame_overrides", "one_line", "short_repr", "model_keys", "literals"]


def one_line(text) -> str:
    """``text`` with every run of white space (new lines included) made one space."""
    return " ".join(str(text).split())


def short_repr(value, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters (a long or deep value is not echoed whole)."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def did_you_mean(word, known: Iterable[str]) -> str:
    """``' (did you mean 'x'?)'`` where a known name is close to ``word``, else ``''``."""
    if not isinstance(word, str):
        return ""
    close = difflib.get_close_matches(word, list(known), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def known_names(word, known: Iterable[str]) -> str:
    """``'known: a, b, c'`` with a "did you mean" first where one is close."""
    known = list(known)
    return f"known: {', '.join(known)}{did_you_mean(word, known)}"


def blame_overrides(lines: list[str], source: str, resolved: dict[str, str]) -> list[str]:
    """Messages ``"<source>: <key>: ..."`` about a key set by ``--set`` (``resolved``: key
    path with indexes -> the override) rewritten as ``"--set <override> (over <source>): <key>: ..."``."""
    out = []
    prefix = f"{source}: "
    for line in lines:
        if resolved and line.startswith(prefix):
            key = line[len(prefix):].split(": ", 1)[0]
            hits = [item for path, item in resolved.items()
                    if key == path or key.startswith(path + ".") or path.startswith(key + ".")]
            if hits:
                shown = " --set ".join(one_line(h if len(h) <= 80 else h[:77] + "...") for h in hits)
                line = f"--set {shown} (over {source}): {line[len(prefix):]}"
        out.append(line)
    return out


def _first_model(annotation):
    """The first pydantic model class in a type annotation (``Optional[X]``, ``list[X]``...)."""
    from pydantic import BaseModel
    todo = [annotation]
    while todo:
        a = todo.pop(0)
        if isinstance(a, type) and issubclass(a, BaseModel):
            return a
        todo.extend(typing.get_args(a))
    return None


def model_keys(model, loc, tagged: dict) -> list[str]:
    """The keys a pydantic ``model`` allows at the table where a validation error's ``loc``
    points (its last part is the key); ``tagged``: union tags -> their model."""
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        if part in tagged:
            model = tagged[part]
            continue
        fields = getattr(model, "model_fields", {})
        if part not in fields:
            return []
        model = _first_model(fields[part].annotation)
    return list(getattr(model, "model_fields", {}))


def literals(err: dict) -> list[str]:
    """The allowed values of a pydantic ``literal_error``."""
    expected = (err.get("ctx") or {}).get("expected", "")
    return [w.strip(" '") for w in expected.replace(" or ", ",").split(",") if w.strip(" '")]
