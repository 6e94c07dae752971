"""Sensor and data-acquisition models: what the rig's computer really reads.

Each control step the task reads the MJCF sensors (exact) and passes them
through, per channel, in this order:

1. the sensor:  x + bias + noise (white, Gaussian, ``noise_std`` [unit] per
   sample, or ``noise_density`` [unit/√Hz] converted at the control rate as
   std = density·sqrt(f_s/2)), then the sensor's own resolution (an LVDT's
   ``resolution`` [unit]: rounding to that step);
2. the A/D converter of the DAQ card: clipping to ±``adc_range`` [unit] and
   rounding to 2·adc_range / 2^bits (``[daq] bits``, the seed's Keithley
   DAS-1602 is 12 bits), when the channel has an ``adc_range``;
3. faults (:mod:`afc_mujoco.faults`: dropout, bias steps).

The strut force can come from a load cell (``f_act.source = "load_cell"``,
the default: the MJCF actuator-force sensor) or from pressure transducers
(``"pressure"``: A·(P_a − P_b) from the actuator's pressure states, plus
``pressure_noise_std`` [Pa] per transducer -- the cylinder's seal friction is
then *not* in the reading, as on a real rig).

The command goes out through the D/A converter: rounded to
2·dac_range / 2^bits and clipped to ±dac_range (default: the actuator's
command range).  Noise comes from a ``numpy.random.Generator`` seeded by the
scenario's seed, the same stream for every run of a scenario (common random
numbers: controllers are compared on the same noise).
"""

from __future__ import annotations

import math
from typing import Literal, Optional

import numpy as np
from pydantic import Field

from .rig.contract import SENSORS
from .strict import Strict

__all__ = ["ChannelConfig", "ForceChannelConfig", "SensorsConfig", "DAQConfig", "SensorModel", "CHANNELS",
           "quantise"]

#: The observed channels, in the order noise is drawn (the rig's sensors).
CHANNELS = SENSORS

_Strict = Strict


class ChannelConfig(_Strict):
    bias: float = Field(0.0, description="constant offset [unit of the channel]")
    noise_std: float = Field(0.0, ge=0, description="white noise std per sample [unit]")
    noise_density: float = Field(0.0, ge=0, description="white noise density [unit/sqrt(Hz)] (std = density*sqrt(fs/2))")
    resolution: float = Field(0.0, ge=0, description="sensor resolution: reading rounded to this step [unit] (0 = none)")
    adc_range: Optional[float] = Field(None, gt=0, description="A/D full scale +/- [unit] (clipped, quantised with daq.bits)")

    @property
    def ideal(self) -> bool:
        return not (self.bias or self.noise_std or self.noise_density or self.resolution or self.adc_range)


class ForceChannelConfig(ChannelConfig):
    source: Literal["load_cell", "pressure"] = Field("load_cell", description="strut force from a load cell or pressure transducers")
    pressure_noise_std: float = Field(0.0, ge=0, description="pressure transducers: noise std per transducer [Pa]")


class SensorsConfig(_Strict):
    """Per-channel sensor models (units: m/s^2, m, N)."""

    body_acc: ChannelConfig = ChannelConfig()
    wheel_acc: ChannelConfig = ChannelConfig()
    susp_defl: ChannelConfig = ChannelConfig()
    body_disp: ChannelConfig = ChannelConfig()
    road_disp: ChannelConfig = ChannelConfig()
    f_act: ForceChannelConfig = ForceChannelConfig()

    @property
    def ideal(self) -> bool:
        return all(getattr(self, c).ideal for c in CHANNELS) and self.f_act.source == "load_cell"


class DAQConfig(_Strict):
    bits: int = Field(0, ge=0, le=32, description="A/D and D/A resolution [bits] (0 = ideal; the seed's card: 12)")
    dac_range: Optional[float] = Field(None, gt=0, description="D/A full scale +/- [command unit] (default: the actuator's command range)")


def quantise(x: float, step: float) -> float:
    """Round to the nearest multiple of ``step`` (mid-tread quantiser)."""
    return step * math.floor(x / step + 0.5) if step > 0 else x


class SensorModel:
    """Applies :class:`SensorsConfig` and the DAQ to one observation dict."""

    def __init__(self, sensors: SensorsConfig, daq: DAQConfig, dt: float, seed: int):
        self.cfg = sensors
        self.daq = daq
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5E45]))
        fs = 1.0 / dt
        self.chan = []
        for name in CHANNELS:
            c = getattr(sensors, name)
            std = math.hypot(c.noise_std, c.noise_density * math.sqrt(fs / 2.0))
            adc_step = 2.0 * c.adc_range / 2 ** daq.bits if (c.adc_range and daq.bits) else 0.0
            self.chan.append((name, c.bias, std, c.resolution, c.adc_range, adc_step))
        self.pressure = sensors.f_act.source == "pressure"
        self.p_noise = sensors.f_act.pressure_noise_std
        self.active = not (sensors.ideal and not daq.bits)

    def reset(self, seed: int):
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5E45]))

    def __call__(self, obs: dict, pressure_force=None) -> dict:
        if not self.active:
            return obs
        noise = self.rng.standard_normal(len(CHANNELS) + 2)
        if self.pressure and pressure_force is not None:
            f, area_a, area_b = pressure_force
            obs["f_act"] = f + self.p_noise * (area_a * noise[-2] - area_b * noise[-1])
        for i, (name, bias, std, res, rng_, step) in enumerate(self.chan):
            x = obs[name] + bias + std * noise[i]
            if res:
                x = quantise(x, res)
            if rng_:
                x = rng_ if x > rng_ else (-rng_ if x < -rng_ else x)
                if step:
                    x = quantise(x, step)
            obs[name] = x
        return obs

    def dac(self, u: float, command_range: float) -> float:
        """The command after the D/A converter."""
        if not self.daq.bits:
            return u
        r = self.daq.dac_range or command_range
        u = r if u > r else (-r if u < -r else u)
        return quantise(u, 2.0 * r / 2 ** self.daq.bits)
