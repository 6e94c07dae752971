"""Parameter sets of the actuator models: TOML files -> frozen, validated dataclasses.

Each model keeps its parameter sets beside the code as
``actuators/params/<model>_<set>.toml``: flat ``key = value`` pairs in SI units,
every line commented with ``# [unit] source``.  A model declares its parameters
as a frozen dataclass whose fields carry ``unit`` and ``check`` metadata
(:func:`spec`); :func:`load_params` reads a file, applies overrides and checks
every value, raising :class:`ValueError` that names the file and the key.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any, TypeVar

__all__ = ["PARAMS_DIR", "spec", "param_file", "param_sets", "load_params", "describe"]

#: Folder of the parameter files (shipped as package data ``actuators.params``).
PARAMS_DIR = Path(__file__).resolve().with_name("params")

T = TypeVar("T")

# check name -> (predicate, what the value must be)
_CHECKS = {
    ">0": (lambda v: v > 0.0, "> 0"),
    ">=0": (lambda v: v >= 0.0, ">= 0"),
    "(0,1]": (lambda v: 0.0 < v <= 1.0, "in (0, 1]"),
    "(0,1)": (lambda v: 0.0 < v < 1.0, "in (0, 1)"),
    ">=1": (lambda v: v >= 1.0, ">= 1"),
}


def spec(unit: str, check: str = ">0", doc: str = "") -> Any:
    """A dataclass field of a parameter: its unit [SI], its check (key of the table above)."""
    if check not in _CHECKS:
        raise KeyError(f"unknown check {check!r}")
    return dataclasses.field(metadata={"unit": unit, "check": check, "doc": doc})


def param_file(model: str, param_set: str) -> Path:
    """Path of the parameter file of ``model`` and ``param_set``."""
    return PARAMS_DIR / f"{model}_{param_set}.toml"


def param_sets(model: str) -> tuple[str, ...]:
    """Names of the parameter sets shipped for ``model``."""
    prefix = f"{model}_"
    return tuple(sorted(p.stem[len(prefix):] for p in PARAMS_DIR.glob(f"{prefix}*.toml")))


def load_params(cls: type[T], model: str, param_set: str, overrides: dict[str, Any]) -> T:
    """Read ``<model>_<param_set>.toml``, apply ``overrides``, validate, return ``cls(...)``.

    Raises ValueError naming the key for: an unknown parameter set, a key missing
    from or unknown to the file, an unknown override, a value that is not a
    finite number, or a value outside its physical range.
    """
    path = param_file(model, param_set)
    if not path.is_file():
        known = ", ".join(param_sets(model)) or "none"
        raise ValueError(f"unknown parameter set {param_set!r} of actuator {model!r} "
                         f"(no {path.name}); known: {known}")
    with path.open("rb") as fh:
        data = tomllib.load(fh)
    names = [f.name for f in dataclasses.fields(cls)]
    for key in data:
        if key not in names:
            raise ValueError(f"{path.name}: unknown parameter {key!r} of actuator {model!r}")
    for key in names:
        if key not in data:
            raise ValueError(f"{path.name}: parameter {key!r} of actuator {model!r} is missing")
    for key in overrides:
        if key not in names:
            raise ValueError(f"unknown parameter {key!r} of actuator {model!r}; "
                             f"known: {', '.join(names)}")
    values = {**data, **overrides}
    source = {k: ("override" if k in overrides else path.name) for k in names}
    checked = {}
    for f in dataclasses.fields(cls):
        v = values[f.name]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{source[f.name]}: parameter {f.name!r} of actuator {model!r} "
                             f"must be a finite number [{f.metadata['unit']}], got {v!r}")
        ok, must = _CHECKS[f.metadata["check"]]
        if not ok(float(v)):
            raise ValueError(f"{source[f.name]}: parameter {f.name!r} of actuator {model!r} "
                             f"must be {must} [{f.metadata['unit']}], got {v!r}")
        checked[f.name] = float(v)
    return cls(**checked)


def describe(params: Any) -> dict[str, tuple[float, str]]:
    """``{name: (value, unit)}`` of a parameter dataclass instance."""
    return {f.name: (getattr(params, f.name), f.metadata["unit"]) for f in dataclasses.fields(params)}
