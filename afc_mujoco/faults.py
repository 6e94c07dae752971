"""Faults scheduled by time within a run (``[[faults]]`` tables of a scenario).

| kind | effect | keys |
|---|---|---|
| ``sensor_dropout`` | a channel reads its last value (``mode = "stuck"``) or 0 (``"zero"``) | sensor, start, end, mode |
| ``sensor_bias`` | a channel gains a constant offset | sensor, start, end, bias [unit] |
| ``actuator_loss`` | the strut produces no force (a burst hose, a failed driver) | start, end |
| ``supply_pressure`` | the supply pressure of a hydraulic/pneumatic strut drops to ``factor`` × nominal | start, end, factor |
| ``payload`` | ``mass`` [kg] is added to the sprung mass (a load dropped in; the spring does not re-level) | start, end, mass |

``start`` [s] is required; ``end`` [s] is optional (to the end of the run).
Faults take effect at the first control step at or after ``start``; sensor
faults act on the observation after the sensor and DAQ models.
"""

from __future__ import annotations

from typing import Literal, Optional

from pydantic import Field, model_validator

from .sensors import CHANNELS
from .strict import Strict

__all__ = ["FaultConfig", "FaultSchedule", "payload_errors"]


class FaultConfig(Strict):

    kind: Literal["sensor_dropout", "sensor_bias", "actuator_loss", "supply_pressure", "payload"]
    start: float = Field(..., ge=0, description="[s]")
    end: Optional[float] = Field(None, gt=0, description="[s] (none: to the end of the run)")
    sensor: Optional[Literal[CHANNELS]] = Field(None, description="sensor faults: the channel")
    mode: Literal["stuck", "zero"] = Field("stuck", description="sensor_dropout: hold the last value or read 0")
    bias: float = Field(0.0, description="sensor_bias: offset [unit of the channel]")
    factor: float = Field(0.5, gt=0, le=1, description="supply_pressure: fraction of the nominal supply pressure")
    mass: float = Field(50.0, description="payload: added sprung mass [kg]")

    @model_validator(mode="after")
    def _check(self):
        if self.kind.startswith("sensor") and self.sensor is None:
            raise ValueError(f"{self.kind} needs `sensor` (one of {', '.join(CHANNELS)})")
        if not self.kind.startswith("sensor") and self.sensor is not None:
            raise ValueError(f"`sensor` applies to sensor faults only, not {self.kind}")
        if self.end is not None and self.end <= self.start:
            raise ValueError(f"end ({self.end}) must be after start ({self.start})")
        return self


def payload_errors(faults: list[FaultConfig], sprung_mass: float) -> list[str]:
    """Messages (``faults.<i>.mass: ...``) for payload faults that would leave the body with
    no mass: at every payload's start, the sprung mass [kg] plus the payloads then on must be > 0."""
    pay = [(i, f) for i, f in enumerate(faults) if f.kind == "payload"]
    out = []
    for i, f in pay:
        on = [g for _, g in pay if g.start <= f.start and (g.end is None or g.end > f.start)]
        total = sprung_mass + sum(g.mass for g in on)
        if not total > 0:
            out.append(f"faults.{i}.mass: the body would weigh {total:g} kg from t = {f.start:g} s "
                       f"(sprung mass {sprung_mass:g} kg + payloads {sum(g.mass for g in on):g} kg); "
                       f"a payload must keep it above 0 (mass > {-sprung_mass:g} kg)")
    return out


class FaultSchedule:
    """Switches faults on and off by time; the task calls it every control step."""

    def __init__(self, faults: list[FaultConfig], adapter):
        self.faults = list(faults)
        self.adapter = adapter
        self.state = [False] * len(self.faults)
        self.held = {}

    def reset(self):
        self.state = [False] * len(self.faults)
        self.held = {}

    def _active(self, f: FaultConfig, t: float) -> bool:
        return t >= f.start - 1e-12 and (f.end is None or t < f.end - 1e-12)

    def before_step(self, t: float, physics):
        """Physical faults (actuator, supply, payload) switch here."""
        for i, f in enumerate(self.faults):
            on = self._active(f, t)
            if on == self.state[i]:
                continue
            self.state[i] = on
            if f.kind == "actuator_loss":
                self.adapter.set_lost(on)
            elif f.kind == "supply_pressure":
                self.adapter.set_supply_factor(f.factor if on else 1.0)
            elif f.kind == "payload":
                physics.add_body_mass(f.mass if on else -f.mass)

    def observe(self, obs: dict) -> dict:
        """Sensor faults on an observation (after sensor and DAQ models)."""
        t = obs["t"]
        for i, f in enumerate(self.faults):
            if not f.kind.startswith("sensor"):
                continue
            if self._active(f, t):
                if f.kind == "sensor_bias":
                    obs[f.sensor] = obs[f.sensor] + f.bias
                elif f.mode == "zero":
                    obs[f.sensor] = 0.0
                else:
                    obs[f.sensor] = self.held.setdefault(i, obs[f.sensor])
            else:
                self.held.pop(i, None)
        return obs
