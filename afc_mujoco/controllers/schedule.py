"""``schedule``: controllers switched by time within one run (the seed's
experiments run PID for 0-10 s, then the AFC scheme for 10-20 s).

    [[controllers]]
    kind = "schedule"
    name = "pid_then_pid_afc"
    segments = [
      { until = 10.0, controller = { kind = "pid" } },
      { controller = { kind = "pid_afc" } },          # to the end
    ]

Switching is bumpless: at a switch the new controller starts from its reset
state and the jump between the last command of the old one and the first of
the new one is taken up by an offset that decays exponentially with time
constant ``bumpless_tau`` [s] (0 = hard switch).  Every segment's controller is
reset at t = 0 and stepped only while it is active.  Signals: ``segment``
(index of the active segment) plus the union of the segments' signals (NaN
where a segment does not provide one).
"""

from __future__ import annotations

import math
from typing import Any, Optional

from pydantic import Field, field_validator

from .base import CONTROLLERS, Controller, ParamsBase, register

__all__ = ["Schedule"]


class Segment(ParamsBase):
    until: Optional[float] = Field(None, gt=0, description="end time of the segment [s] (the last one has none: it runs to the end)")
    controller: dict[str, Any] = Field(..., description="a controller table (kind and its parameters)")

    @field_validator("controller")
    @classmethod
    def _known(cls, v):
        kind = v.get("kind")
        if kind not in CONTROLLERS or kind == "schedule":
            raise ValueError(f"segment controller kind {kind!r} unknown or nested schedule; "
                             f"known: {', '.join(k for k in CONTROLLERS if k != 'schedule')}")
        params = {k: x for k, x in v.items() if k != "kind"}
        CONTROLLERS[kind].Params(**params)  # validate now (raises ValidationError)
        return v


@register
class Schedule(Controller):
    """Controllers switched by time within one run, bumplessly."""

    kind = "schedule"

    class Params(ParamsBase):
        segments: list[Segment] = Field(..., min_length=1)
        bumpless_tau: float = Field(0.05, ge=0, description="decay time of the switch offset [s]")

        @field_validator("segments")
        @classmethod
        def _ordered(cls, v):
            ends = [s.until for s in v]
            if any(e is None for e in ends[:-1]):
                raise ValueError("only the last segment may omit `until`")
            if ends[-1] is not None:
                raise ValueError("the last segment runs to the end of the run: omit its `until`")
            finite = [e for e in ends if e is not None]
            if finite != sorted(finite) or len(set(finite)) != len(finite):
                raise ValueError("segment `until` times must increase")
            return v

    def __init__(self, params, context):
        super().__init__(params, context)
        self.ctrls = []
        for seg in params.segments:
            kind = seg.controller["kind"]
            cls = CONTROLLERS[kind]
            self.ctrls.append(cls(cls.Params(**{k: x for k, x in seg.controller.items() if k != "kind"}), context))
        self.ends = [s.until if s.until is not None else math.inf for s in params.segments]
        names = []
        for c in self.ctrls:
            names += [n for n in type(c).signal_names if n not in names]
        self._sig_names = tuple(["segment"] + names)
        self.decay = math.exp(-context.dt / params.bumpless_tau) if params.bumpless_tau > 0 else 0.0
        self.reset()

    @property
    def signal_names(self):  # per instance: depends on the segments
        return self._sig_names

    def reset(self):
        for c in self.ctrls:
            c.reset()
        self.i = 0
        self.offset = 0.0
        self.last = 0.0

    def __call__(self, obs) -> float:
        t = obs["t"]
        switched = False
        while t >= self.ends[self.i] - 1e-12 and self.i < len(self.ctrls) - 1:
            self.i += 1
            switched = True
        f = self.ctrls[self.i](obs)
        if switched:
            self.offset = self.last - f
        else:
            self.offset *= self.decay
        self.last = f + self.offset
        return self.last

    def signals(self):
        c = self.ctrls[self.i]
        own = dict(zip(type(c).signal_names, c.signals()))
        return (float(self.i),) + tuple(own.get(n, math.nan) for n in self._sig_names[1:])
