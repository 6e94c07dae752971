"""Road base: parameters, validation, the registry and the smooth building blocks.

Every kind is a frozen dataclass subclass of :class:`Road` registered under its
name by :func:`register_road`; :func:`make_road` builds one from a parameter
mapping and :func:`describe` lists them all.  The edge and envelope helpers
(quintic smoothstep, amplitude ramps, modulated sines) are shared by the kinds.
"""

from __future__ import annotations

import math
import os
from dataclasses import MISSING, field, fields
from typing import Any, Callable, ClassVar, Mapping

import numpy as np

__all__ = ["ROAD_KINDS", "Road", "RoadError", "register_road", "make_road", "describe", "smoothstep5", "road_param"]

Array = np.ndarray


class RoadError(ValueError):
    """A bad road kind, parameter or road file; the message names it."""


# --------------------------------------------------------------------------- helpers


def smoothstep5(s: Array) -> tuple[Array, Array, Array]:
    """Quintic smoothstep S(s) clipped to [0, 1] and its first two derivatives in s."""
    s = np.clip(s, 0.0, 1.0)
    s2 = s * s
    S = s2 * s * (10.0 + s * (-15.0 + 6.0 * s))
    dS = 30.0 * s2 * (1.0 - s) ** 2
    ddS = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s)
    return S, dS, ddS


def _edges(t: Array, edges: list[tuple[float, float, float]]) -> tuple[Array, Array, Array]:
    """Sum of smooth edges (t0 [s], rise time [s], height change [m])."""
    z = np.zeros_like(t)
    zd = np.zeros_like(t)
    zdd = np.zeros_like(t)
    for t0, T, h in edges:
        S, dS, ddS = smoothstep5((t - t0) / T)
        z += h * S
        zd += (h / T) * dS
        zdd += (h / (T * T)) * ddS
    return z, zd, zdd


def _envelope(tau: Array, ramp: float, length: float | None = None) -> tuple[Array, Array, Array]:
    """Amplitude ramp 0 → 1 over ``ramp`` [s] from tau = 0 (and back to 0 over the
    last ``ramp`` before ``length`` when given): e, de/dtau, d²e/dtau²."""
    a, da, dda = smoothstep5(tau / ramp)
    da, dda = da / ramp, dda / ramp**2
    if length is None:
        return a, da, dda
    b, db, ddb = smoothstep5((length - tau) / ramp)
    db, ddb = -db / ramp, ddb / ramp**2
    return a * b, da * b + a * db, dda * b + 2.0 * da * db + a * ddb


def _modulated(A: float, env, phase, dphase, ddphase) -> tuple[Array, Array, Array]:
    """z = A e(t) sin φ(t) and its exact time derivatives."""
    e, de, dde = env
    s, c = np.sin(phase), np.cos(phase)
    z = A * e * s
    zd = A * (de * s + e * dphase * c)
    zdd = A * (dde * s + 2.0 * de * dphase * c + e * (ddphase * c - dphase**2 * s))
    return z, zd, zdd


def _zero_before(tau: Array, z: Array, zd: Array, zdd: Array) -> tuple[Array, Array, Array]:
    after = tau >= 0.0
    return np.where(after, z, 0.0), np.where(after, zd, 0.0), np.where(after, zdd, 0.0)



def _param(default: Any, unit: str, doc: str, *, low: float | None = None,
           strict: bool = False, type_: str = "float") -> Any:
    """A road parameter: default, SI unit, doc, lower bound (``strict``: > low)."""
    meta = {"unit": unit, "doc": doc, "low": low, "strict": strict, "type": type_}
    if isinstance(default, (list, tuple)):
        return field(default=tuple(default), metadata=meta)
    return field(default=default, metadata=meta)


#: The public name of the parameter declaration, for road kinds written outside this package.
road_param = _param


def _private() -> Any:
    return field(init=False, repr=False, compare=False, default=None)


def _is_real(x: Any) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_))


class Road:
    """Base of every road kind: validated parameters, ``__call__(t) -> (z, zd, zdd)``."""

    kind: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for f in fields(self):
            if "type" in f.metadata:
                object.__setattr__(self, f.name, self._checked(f, getattr(self, f.name)))
        self._validate()

    def _fail(self, msg: str) -> RoadError:
        return RoadError(f"road {self.kind!r}: {msg}")

    def _checked(self, f, value: Any) -> Any:
        meta = f.metadata
        unit = f" [{meta['unit']}]" if meta["unit"] else ""
        kind = meta["type"]
        if kind == "path" and isinstance(value, os.PathLike):
            value = os.fspath(value)
        if kind in ("str", "path"):
            if not isinstance(value, str):
                raise self._fail(f"{f.name} must be a string, got {value!r}")
            return value
        if kind == "int":
            if not (_is_real(value) and float(value).is_integer()):
                raise self._fail(f"{f.name} must be an integer, got {value!r}")
            return int(value)
        if kind == "float?" and value is None:
            return None
        if kind == "floats":
            if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) == 0:
                raise self._fail(f"{f.name} must be a non-empty list of numbers{unit}, got {value!r}")
            return tuple(self._number(f.name, v, unit, meta) for v in value)
        return self._number(f.name, value, unit, meta)

    def _number(self, name: str, value: Any, unit: str, meta: Mapping) -> float:
        if not _is_real(value) or not math.isfinite(float(value)):
            raise self._fail(f"{name} must be a finite number{unit}, got {value!r}")
        value = float(value)
        low = meta["low"]
        if low is not None and (value <= low if meta["strict"] else value < low):
            op = ">" if meta["strict"] else ">="
            raise self._fail(f"{name} must be {op} {low:g}{unit}, got {value:g}")
        return value

    def _validate(self) -> None:
        """Checks between parameters (override)."""

    def __call__(self, t: Array) -> tuple[Array, Array, Array]:
        t = np.asarray(t, dtype=float)
        return self._eval(t)

    def _eval(self, t: Array) -> tuple[Array, Array, Array]:
        raise NotImplementedError


#: Registry: road kind -> class, in registration (import) order.
ROAD_KINDS: dict[str, type[Road]] = {}


def register_road(kind: str) -> Callable[[type[Road]], type[Road]]:
    """Class decorator: register a :class:`Road` dataclass under ``kind`` (its ``kind`` attribute)."""
    def register(cls: type[Road]) -> type[Road]:
        if kind in ROAD_KINDS:
            raise ValueError(f"road kind {kind!r} is registered twice")
        cls.kind = kind
        ROAD_KINDS[kind] = cls
        return cls
    return register


# --------------------------------------------------------------------------- public entry points


def make_road(kind: str, params: Mapping[str, Any] | None = None, seed: int | None = None) -> Road:
    """Build a road of a registered ``kind`` from ``params`` (missing ones take defaults).

    seed: the scenario's seed, passed to kinds with a ``seed`` parameter (iso8608);
    ignored by deterministic kinds.  Raises :class:`RoadError` (a ValueError)
    naming the unknown kind, the unknown parameter or the bad value.
    """
    if kind not in ROAD_KINDS:
        raise RoadError(f"unknown road kind {kind!r}; known kinds: {', '.join(sorted(ROAD_KINDS))}")
    cls = ROAD_KINDS[kind]
    params = dict(params or {})
    allowed = [f.name for f in fields(cls) if f.init]
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise RoadError(f"road {kind!r}: unknown parameter(s) {', '.join(unknown)}; "
                        f"allowed: {', '.join(allowed)}")
    if seed is not None and "seed" in allowed:
        if "seed" in params and params["seed"] != seed:
            raise RoadError(f"road {kind!r}: params seed {params['seed']!r} differs from the scenario seed {seed!r}")
        params["seed"] = seed
    required = [f.name for f in fields(cls) if f.init and f.default is MISSING and f.name not in params]
    if required:
        raise RoadError(f"road {kind!r}: missing required parameter(s) {', '.join(required)}")
    return cls(**params)


def describe() -> str:
    """Every road kind with its parameters, defaults and units (for ``afc-mujoco list``)."""
    out = []
    for kind in sorted(ROAD_KINDS):
        cls = ROAD_KINDS[kind]
        out.append(f"{kind}: {(cls.__doc__ or '').strip().splitlines()[0]}")
        for f in fields(cls):
            if not f.init:
                continue
            default = "(required)" if f.default is MISSING else repr(f.default)
            unit = f"[{f.metadata['unit']}]" if f.metadata.get("unit") else ""
            out.append(f"    {f.name:<10} = {default:<20} {unit:<11} {f.metadata.get('doc', '')}")
    return "\n".join(out)
