"""Named measurement chains: ``[sensors] profile = "..."``.

A profile is a set of defaults under the scenario's own ``[sensors.<channel>]``
and ``[daq]`` keys: every key a scenario gives explicitly wins, every other key
takes the profile's value.  Units: m/s^2, m, N, Pa, Hz, s.

``ideal`` (the default): exact readings, as the seed's simulation figures.

``lab``: the seed's chapter 7 rig -- a PC with a Keithley Metrabyte DAS-1602
card (12-bit A/D and D/A, +-10 V), sampled by the controller at whatever rate
the scenario's ``sim.control_timestep`` sets (the seed's experiment: 100 Hz),
accelerometers on body and wheel, LVDTs across the suspension and on the road
and body, the strut force from the chamber pressure transducers.  The seed
names the card, the rate and the kinds of transducer but no models; the values
are typical data-sheet figures for each kind, each with its reason below.
"""

from __future__ import annotations

__all__ = ["PROFILES", "LAB", "profile_daq"]

_ACC = {
    # +-5 g DC-response (capacitive / piezoresistive) accelerometer, the kind a
    # car body's 1 Hz motion needs (a piezo-electric one has no DC response).
    "noise_density": 0.002,   # [m/s^2/sqrt(Hz)] ~200 ug/sqrt(Hz), typical of the class
    "adc_range": 49.05,       # [m/s^2] +-5 g full scale on a +-10 V channel
    "bandwidth": 300.0,       # [Hz] -3 dB, typical 0-300 Hz of a +-5 g DC accelerometer
    "bias": 0.01,             # [m/s^2] 1 mg residual zero-g offset after zeroing at rest
}

_LVDT = {
    # LVDT with a carrier demodulator (e.g. 5 kHz excitation): the demodulator's
    # output filter sets the bandwidth.
    "resolution": 1e-5,       # [m] 10 um: resolution of a +-50/100 mm LVDT's conditioning
    "noise_std": 2e-5,        # [m] 20 um per sample
    "bandwidth": 250.0,       # [Hz] -3 dB, typical demodulator output filter at 5 kHz carrier
}

#: The lab rig: per-channel defaults and ``daq`` defaults.
LAB = {
    "body_acc": dict(_ACC),
    "wheel_acc": dict(_ACC),
    "susp_defl": {**_LVDT, "adc_range": 0.05},   # [m] +-50 mm LVDT across the strut
    "body_disp": {**_LVDT, "adc_range": 0.1},    # [m] +-100 mm LVDT
    "road_disp": {**_LVDT, "adc_range": 0.1},    # [m] +-100 mm LVDT
    "f_act": {
        "source": "pressure",           # the seed's cylinder has chamber transducers, no load cell
        "pressure_noise_std": 500.0,    # [Pa] 0.05 % of a 10 bar strain-gauge transducer per sample
        "pressure_bandwidth": 1000.0,   # [Hz] -3 dB, 1 kHz typical of strain-gauge pressure transducers
        "pressure_offset": (300.0, -300.0),  # [Pa] 0.03 % FS residual zero offset after zeroing
        # full scale: the strut's force scale (A P_s, A (P_s - P_atm)) when not given
    },
    "daq": {
        "bits": 12,                     # DAS-1602: 12-bit A/D and D/A
        # No anti-alias filter: the DAS-1602 is a bare multiplexed A/D; the
        # transducers' conditioning is the only band limit.
        # Latency 0: six 100 kHz conversions and a Real-Time Workshop step take
        # well under one 0.5 ms physics step; the one-sample hold of the loop is
        # modelled already (read at t_k, act from t_k to t_k+1).
    },
}

#: Profile name -> defaults ({} = exact sensors).
PROFILES = {"ideal": {}, "lab": LAB}


def profile_daq(profile: str, daq):
    """The ``DAQConfig`` with the profile's defaults under the keys ``daq`` set explicitly."""
    defaults = PROFILES[profile].get("daq", {})
    if not defaults:
        return daq
    return type(daq)(**{**defaults, **daq.model_dump(exclude_unset=True)})
