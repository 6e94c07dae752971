"""The result of a simulation, MuJoCo-free: :class:`RunResult`, :class:`Result`.

Kept apart from :mod:`afc_mujoco.simulation` (which imports MuJoCo and dm_control) so
that :func:`afc_mujoco.results.load_run` reads a run folder without importing MuJoCo.
A run read back from a folder carries its compiled model, and the rig values when the
manifest does not record them, as a *deferred* value (:class:`Deferred`): compiled on
the first access of ``RunResult.model`` / ``RunResult.rig``, then kept.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["RunResult", "Result", "Deferred"]


class Deferred:
    """A value computed on first access of a :class:`RunResult` field (``factory()``)."""

    __slots__ = ("factory",)

    def __init__(self, factory):
        self.factory = factory


class _Lazy:
    """Data descriptor of a dataclass field that may hold a :class:`Deferred` value."""

    def __init__(self, name: str, default=None):
        self.slot, self.default = "_lazy_" + name, default

    def __get__(self, obj, owner=None):
        if obj is None:
            return self.default          # the dataclass's default
        value = obj.__dict__.get(self.slot, self.default)
        if isinstance(value, Deferred):
            value = value.factory()
            obj.__dict__[self.slot] = value
        return value

    def __set__(self, obj, value):
        # field(default=<descriptor>) hands __init__ the descriptor itself as the default
        obj.__dict__[self.slot] = self.default if isinstance(value, _Lazy) else value


@dataclass
class RunResult:
    """One controller's run: timeseries columns (SI) and metrics; ``rig`` the compiled
    rig's values (SI), ``model`` the compiled ``mujoco.MjModel`` (geometry)."""

    name: str
    controller: str
    timeseries: dict[str, np.ndarray]
    metrics: dict[str, float]
    rig: dict[str, float] = field(default=_Lazy("rig"), repr=False)
    wall_time: float = 0.0
    model: object = field(default=_Lazy("model"), repr=False)

    def to_dataframe(self, what: str = "timeseries"):
        """pandas DataFrame of the ``"timeseries"`` or ``"metrics"`` (:func:`afc_mujoco.results.run_dataframe`)."""
        from .results import run_dataframe
        return run_dataframe(self, what)


@dataclass
class Result:
    scenario: object   # afc_mujoco.scenario.Scenario
    runs: dict[str, RunResult]
    wall_time: float
    comparison: tuple[str, str] | None = None  # (markdown, csv)
    reductions: dict = field(default_factory=dict)
    #: Runs that diverged (``simulate(..., keep_going=True)``): name -> {"controller", "error"}.
    failed: dict[str, dict] = field(default_factory=dict)

    def to_dataframe(self, what: str = "metrics"):
        """pandas DataFrame of the ``"metrics"`` (a row per run) or the long-format
        ``"timeseries"`` (:func:`afc_mujoco.results.result_dataframe`)."""
        from .results import result_dataframe
        return result_dataframe(self, what)

