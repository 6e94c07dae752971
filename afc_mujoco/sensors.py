"""Sensor and data-acquisition models: what the rig's computer really reads.

Each control step the task reads the MJCF sensors (exact) and passes them
through, per channel, in this order:

0. at every physics step, on the continuous signal: the transducer's own
   bandwidth (``bandwidth`` [Hz], first-order, -3 dB there; a corner at or
   above half the physics rate is beyond the grid and left flat), then the
   anti-alias filter ahead of the A/D (``[daq] anti_alias`` [Hz] or
   ``anti_alias_ratio`` x the sample rate, 2nd-order Butterworth; see
   :mod:`afc_mujoco.analog`); the sample at t_k is the filters' output;
1. the sensor:  x + bias + drift·t + noise (white, Gaussian, ``noise_std`` [unit] per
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
``pressure_noise_std`` [Pa] per transducer, ``pressure_offset`` and
``pressure_drift`` [Pa, Pa/s] of each transducer, through their common
``pressure_bandwidth`` [Hz] -- the cylinder's seal friction is then *not* in
the reading, as on a real rig).

Computation latency (``[daq] latency`` [s]): the command computed from the
sample at t_k acts from t_k + latency (a whole number of control periods, a
fraction of one, or both), realised on the physics grid: rounded to the
nearest physics step.  Until then the previous command is held.  Validation
refuses a latency that rounds to no step, or that is not shorter than the run
(no command would act), an anti-alias corner at or above half the physics rate
(the grid carries nothing there: it would be dropped), and a pressure-sourced
strut force on an actuator without chambers (the ideal strut).

A named profile (``[sensors] profile = "lab"``, :mod:`afc_mujoco.sensor_profiles`)
supplies defaults for every key a scenario leaves out.

The command goes out through the D/A converter: rounded to
2·dac_range / 2^bits and clipped to ±dac_range (default: the actuator's
command range -- a valve's current or voltage range; the ideal strut, whose
command is a force, has none, so with ``bits`` it needs ``dac_range`` [N],
the largest force the converter can command: validation refuses it without).  Noise comes from a ``numpy.random.Generator`` seeded by the
scenario's seed, the same stream for every run of a scenario (common random
numbers: controllers are compared on the same noise).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from .analog import Butterworth2, FirstOrder
from .rig.contract import SENSORS
from .sensor_profiles import PROFILES, profile_daq
from .strict import Strict

__all__ = ["ChannelConfig", "ForceChannelConfig", "SensorsConfig", "DAQConfig", "SensorModel", "CHANNELS",
           "quantise"]

#: The observed channels, in the order noise is drawn (the rig's sensors).
CHANNELS = SENSORS


class ChannelConfig(Strict):
    bias: float = Field(0.0, description="constant offset [unit of the channel]")
    drift: float = Field(0.0, description="offset drift rate: offset = bias + drift*t [unit/s]")
    noise_std: float = Field(0.0, ge=0, description="white noise std per sample [unit]")
    noise_density: float = Field(0.0, ge=0, description="white noise density [unit/sqrt(Hz)] (std = density*sqrt(fs/2))")
    resolution: float = Field(0.0, ge=0, description="sensor resolution: reading rounded to this step [unit] (0 = none)")
    adc_range: Optional[float] = Field(None, gt=0, description="A/D full scale +/- [unit] (clipped, quantised with daq.bits)")
    bandwidth: Optional[float] = Field(None, gt=0, description="transducer bandwidth, first-order -3 dB corner [Hz] (none = flat)")

    @property
    def ideal(self) -> bool:
        return not (self.bias or self.drift or self.noise_std or self.noise_density or self.resolution
                    or self.adc_range or self.bandwidth)


class ForceChannelConfig(ChannelConfig):
    source: Literal["load_cell", "pressure"] = Field("load_cell", description="strut force from a load cell or pressure transducers")
    pressure_noise_std: float = Field(0.0, ge=0, description="pressure transducers: noise std per transducer [Pa]")
    pressure_bandwidth: Optional[float] = Field(None, gt=0, description="pressure transducers: first-order -3 dB corner [Hz]")
    pressure_offset: tuple[float, float] = Field((0.0, 0.0), description="pressure transducers a, b: zero offsets [Pa]")
    pressure_drift: tuple[float, float] = Field((0.0, 0.0), description="pressure transducers a, b: offset drift rates [Pa/s]")


class SensorsConfig(Strict):
    """Per-channel sensor models (units: m/s^2, m, N), optionally from a named profile."""

    profile: Literal["ideal", "lab"] = Field("ideal", description="defaults of every key not given: ideal (exact) or lab (the seed's ch. 7 rig)")
    body_acc: ChannelConfig = ChannelConfig()
    wheel_acc: ChannelConfig = ChannelConfig()
    susp_defl: ChannelConfig = ChannelConfig()
    body_disp: ChannelConfig = ChannelConfig()
    road_disp: ChannelConfig = ChannelConfig()
    f_act: ForceChannelConfig = ForceChannelConfig()

    @model_validator(mode="before")
    @classmethod
    def _profile(cls, data):
        # The profile's values go under the keys the scenario gives.
        if not isinstance(data, dict) or data.get("profile", "ideal") not in PROFILES:
            return data
        defaults = PROFILES[data.get("profile", "ideal")]
        if not defaults:
            return data
        out = dict(data)
        for name in CHANNELS:
            given = out.get(name, {})
            if isinstance(given, ChannelConfig):
                given = given.model_dump(exclude_unset=True)
            if isinstance(given, dict):
                out[name] = {**defaults.get(name, {}), **given}
        return out

    @property
    def ideal(self) -> bool:
        return all(getattr(self, c).ideal for c in CHANNELS) and self.f_act.source == "load_cell"


class DAQConfig(Strict):
    bits: int = Field(0, ge=0, le=32, description="A/D and D/A resolution [bits] (0 = ideal; the seed's card: 12)")
    dac_range: Optional[float] = Field(None, gt=0, description="D/A full scale +/- [command unit] (default: the actuator's "
                                       "command range; the ideal strut has none: required [N] with bits)")
    anti_alias: Optional[float] = Field(None, gt=0, description="anti-alias filter ahead of the A/D: 2nd-order Butterworth "
                                        "corner [Hz], below half the physics rate 1/(2 sim.timestep)")
    anti_alias_ratio: Optional[float] = Field(None, gt=0, lt=0.5, description="anti-alias corner as a fraction of the sample rate [-] (when anti_alias is not given)")
    latency: float = Field(0.0, ge=0, description="computation latency: the command from the sample at t_k acts from "
                           "t_k + latency [s], rounded to the physics step; shorter than the run")

    @property
    def ideal(self) -> bool:
        return not (self.bits or self.anti_alias or self.anti_alias_ratio or self.latency)


def quantise(x: float, step: float) -> float:
    """Round to the nearest multiple of ``step`` (mid-tread quantiser)."""
    return step * math.floor(x / step + 0.5) if step > 0 else x


def needs_model(sensors: SensorsConfig, daq: DAQConfig) -> bool:
    """False when readings, converters and timing are all exact (no model at all)."""
    return not (sensors.ideal and daq.ideal)


class SensorModel:
    """Applies :class:`SensorsConfig` and the DAQ to one observation dict.

    sensors, daq: the configurations; dt: control period [s]; seed: the
    scenario's seed; physics_dt: physics step h [s] (the analogue filters and the
    latency grid; default dt); force_scale: the strut's force scale [N], the
    pressure-sensed force's A/D full scale under a profile that leaves it out.
    """

    def __init__(self, sensors: SensorsConfig, daq: DAQConfig, dt: float, seed: int,
                 physics_dt: float | None = None, force_scale: float | None = None):
        daq = profile_daq(sensors.profile, daq)
        self.cfg = sensors
        self.daq = daq
        self.seed = seed
        h = dt if physics_dt is None else physics_dt
        self.h = h
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5E45]))
        fs = 1.0 / dt
        aa = daq.anti_alias if daq.anti_alias is not None else (
            daq.anti_alias_ratio * fs if daq.anti_alias_ratio is not None else None)
        self.chan = []
        #: (channel index, transducer filter or None, anti-alias filter or None)
        self.filters = []
        self.drifts = []
        for i, name in enumerate(CHANNELS):
            c = getattr(sensors, name)
            std = math.hypot(c.noise_std, c.noise_density * math.sqrt(fs / 2.0))
            rng_ = c.adc_range
            if (name == "f_act" and rng_ is None and sensors.profile != "ideal" and c.source == "pressure"
                    and force_scale):
                rng_ = force_scale
            adc_step = 2.0 * rng_ / 2 ** daq.bits if (rng_ and daq.bits) else 0.0
            self.chan.append((name, c.bias, std, c.resolution, rng_, adc_step))
            self.drifts.append(c.drift)
            bw = c.bandwidth
            if name == "f_act" and c.source == "pressure":
                bw = c.pressure_bandwidth  # the transducers', not a load cell's
            # a corner at or above half the physics rate is beyond what the
            # physics grid carries: flat
            lp = FirstOrder(bw, h) if bw and bw < 0.5 / h else None
            af = Butterworth2(aa, h) if aa and aa < 0.5 / h else None
            if lp is not None or af is not None:
                self.filters.append([i, lp, af])
        self.any_drift = any(self.drifts)
        f = sensors.f_act
        self.pressure = f.source == "pressure"
        self.p_noise = f.pressure_noise_std
        self.p_offset, self.p_drift = f.pressure_offset, f.pressure_drift
        self.p_bias = any(self.p_offset) or any(self.p_drift)
        self.active = needs_model(sensors, daq)
        #: Latency in physics steps (realised on the physics grid: the nearest step).
        self.latency_steps = int(round(daq.latency / h))
        self._filtered = [0.0] * len(CHANNELS)
        self._f_index = CHANNELS.index("f_act")
        filtered = {i for i, _, _ in self.filters}
        # the pressure-sensed force is filtered before its offsets and noise
        self._p_filtered = self._f_index in filtered
        self._from_filter = [i in filtered and not (self.pressure and i == self._f_index)
                             for i in range(len(CHANNELS))]

    def reset(self, seed: int | None = None):
        self.rng = np.random.default_rng(np.random.SeedSequence([self.seed if seed is None else seed, 0x5E45]))
        for _, lp, aa in self.filters:
            for flt in (lp, aa):
                if flt is not None:
                    flt.reset()

    # ---- the analogue part, every physics step ------------------------------
    def analog_step(self, raw: dict, pressure_force=None):
        """Advance the transducer and anti-alias filters by one physics step on the
        exact readings ``raw`` (and the pressure reading (F [N], A_a, A_b [m^2]))."""
        out = self._filtered
        for i, lp, aa in self.filters:
            name = CHANNELS[i]
            x = raw[name]
            if name == "f_act" and self.pressure and pressure_force is not None:
                x = pressure_force[0]
            if lp is not None:
                x = lp(x)
            if aa is not None:
                x = aa(x)
            out[i] = x

    # ---- the sample ---------------------------------------------------------
    def __call__(self, obs: dict, pressure_force=None) -> dict:
        if not self.active:
            return obs
        if self.filters:
            self.analog_step(obs, pressure_force)
        noise = self.rng.standard_normal(len(CHANNELS) + 2)
        if self.pressure and pressure_force is not None:
            f, area_a, area_b = pressure_force
            if self._p_filtered:
                f = self._filtered[self._f_index]
            if self.p_bias:
                t = obs["t"]
                (oa, ob), (da, db) = self.p_offset, self.p_drift
                f += area_a * (oa + da * t) - area_b * (ob + db * t)
            obs["f_act"] = f + self.p_noise * (area_a * noise[-2] - area_b * noise[-1])
        filt = self._from_filter
        for i, (name, bias, std, res, rng_, step) in enumerate(self.chan):
            x = self._filtered[i] if filt[i] else obs[name]
            if self.any_drift and self.drifts[i]:
                bias = bias + self.drifts[i] * obs["t"]
            x = x + bias + std * noise[i]
            if res:
                x = quantise(x, res)
            if rng_:
                x = rng_ if x > rng_ else (-rng_ if x < -rng_ else x)
                if step:
                    x = quantise(x, step)
            obs[name] = x
        return obs

    def dac(self, u: float, command_range: float | None) -> float:
        """The command after the D/A converter: clipped to +-r and rounded to 2 r / 2^bits, r =
        ``[daq] dac_range``, else the actuator's ``command_range`` [command unit].

        ``command_range`` infinite: no strut (the passive run), the command drives nothing and
        passes as is.  None or not > 0 (the ideal strut, which has no full scale of its own,
        without a ``dac_range``): ValueError -- a converter without a full scale would clamp
        every command to 0 (validation refuses such a scenario first)."""
        if not self.daq.bits:
            return u
        r = self.daq.dac_range or command_range
        if r == math.inf:
            return u
        if r is None or not r > 0:
            raise ValueError(f"daq.bits = {self.daq.bits}: the D/A converter needs a full scale > 0 and the "
                             f"actuator has none (command range {command_range!r}): give daq.dac_range")
        u = r if u > r else (-r if u < -r else u)
        return quantise(u, 2.0 * r / 2 ** self.daq.bits)
