"""Ride and handling metrics of one run, ISO 2631-1 Wk comfort weighting, comparisons.

Displacements (z_s, z_u, z_r) are measured from the loaded static equilibrium, so
RMS and peak values are taken about zero, not about the record's mean.  Peak is
max |x|.  Units: displacements and deflections [m], accelerations [m/s²], forces
[N], times [s]; ``dynamic_tyre_load_ratio`` is dimensionless.

The Wk weighting (ISO 2631-1:1997 Annex A, vertical, seated) is the product of
four analog second-order sections — band limits (high-pass 0.4 Hz, low-pass
100 Hz, Butterworth Q = 1/√2), a–v transition (f3 = f4 = 12.5 Hz, Q4 = 0.63) and
the upward step (f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91) — discretised by
the bilinear transform with every corner frequency pre-warped.  At fs = 1000 Hz
the digital filter is within 0.8 % of the analog one up to 63 Hz (3.3 % at 100 Hz);
the analog one is within 0.1 % of the standard's table.  A signal sampled at fs
holds nothing above fs/2: when the 100 Hz band limit is at or above Nyquist
(fs <= 200 Hz, e.g. the seed's 100 Hz rig) that section is omitted (a
:class:`WkBandLimitWarning` says so); near Nyquist the bilinear transform
compresses the response, so at fs = 100 Hz the digital Wk is within 0.5 % of
the standard up to 10 Hz, 2.8 % low at 16 Hz and 32 % low at 31.5 Hz.  Sample at
1 kHz (the physics rate) for the weighted RMS whenever the run allows.
The rotational weighting We (pitch of the half car) is built the same way.

Comparisons have one sign convention (:data:`CHANGE_CONVENTION`), stated here and used
by every file and table that compares runs -- the terminal summary, comparison.md/.csv,
metrics.json (``change_pct``), a sweep's results (``<metric>_change_vs_<baseline>_pct``)
and a league's tables: the **change vs the baseline [%] = 100 (x / x_base - 1), negative =
better** (every metric compared here is better smaller).  A run with half the passive
run's body acceleration is at -50 %.
"""

from __future__ import annotations

import functools
import math
import warnings
from typing import Mapping

import numpy as np
from scipy import signal

__all__ = [
    "METRIC_KEYS",
    "METRIC_UNITS",
    "metric_unit",
    "TABLE_METRICS",
    "WkBandLimitWarning",
    "wk_analog",
    "wk_magnitude",
    "wk_filter",
    "wk_weight",
    "wk_weighted_rms",
    "WeBandLimitWarning",
    "we_analog",
    "we_filter",
    "we_weight",
    "we_weighted_rms",
    "compute_metrics",
    "force_tracking_metrics",
    "CHANGE_CONVENTION",
    "change_pct",
    "changes",
    "change_column",
    "reductions",
    "undefined_reason",
    "comparison_table",
]

METRIC_KEYS = (
    "body_disp_rms", "body_disp_peak", "body_acc_rms", "body_acc_peak",
    "susp_defl_rms", "susp_defl_peak", "tyre_defl_rms", "tyre_defl_peak",
    "dynamic_tyre_load_ratio", "f_act_rms", "f_act_peak", "lift_off_time", "body_acc_wk_rms",
)

#: Unit of every metric of :func:`compute_metrics` and :func:`force_tracking_metrics`
#: ("-" = dimensionless); :func:`metric_unit` also names the per-frequency phase lags.
METRIC_UNITS = {
    "body_disp_rms": "m", "body_disp_peak": "m", "body_acc_rms": "m/s^2", "body_acc_peak": "m/s^2",
    "susp_defl_rms": "m", "susp_defl_peak": "m", "tyre_defl_rms": "m", "tyre_defl_peak": "m",
    "dynamic_tyre_load_ratio": "-", "f_act_rms": "N", "f_act_peak": "N", "lift_off_time": "s",
    "body_acc_wk_rms": "m/s^2", "force_track_rms_rel": "-",
}


#: Units of the half car's own metric keys (afc_mujoco.halfcar.metrics).
HALF_CAR_UNITS = {"pitch_rms": "rad", "pitch_peak": "rad", "pitch_acc_rms": "rad/s^2", "pitch_acc_peak": "rad/s^2",
                  "pitch_acc_we_rms": "rad/s^2", "f_cmd_peak": "N"}


def metric_unit(key: str) -> str | None:
    """Unit of a metric key (``force_phase_lag_<f>hz``: deg; a half car's pitch keys, and a corner's
    ``front_``/``rear_`` keys as the quarter car's); None if unknown."""
    if key.startswith("force_phase_lag_") and key.endswith("hz"):
        return "deg"
    if key in METRIC_UNITS or key in HALF_CAR_UNITS:
        return METRIC_UNITS.get(key) or HALF_CAR_UNITS[key]
    corner = next((c for c in ("front_", "rear_") if key.startswith(c)), None)
    return metric_unit(key[len(corner):]) if corner else None


# Metrics of the comparison table, with units: the Wk comfort value first, as on the terminal.
TABLE_METRICS = {
    "body_acc_wk_rms": "m/s²",
    "body_disp_rms": "m", "body_disp_peak": "m", "body_acc_rms": "m/s²", "body_acc_peak": "m/s²",
    "susp_defl_rms": "m", "susp_defl_peak": "m", "tyre_defl_rms": "m", "tyre_defl_peak": "m",
    "dynamic_tyre_load_ratio": "-",
}

# ISO 2631-1:1997 Annex A, Wk: corner frequencies [Hz] and quality factors.
_F1, _F2, _Q1 = 0.4, 100.0, 1.0 / math.sqrt(2.0)
_F3, _F4, _Q4 = 12.5, 12.5, 0.63
_F5, _Q5, _F6, _Q6 = 2.37, 0.91, 3.35, 0.91


class WkBandLimitWarning(UserWarning):
    """The 100 Hz band limit of Wk is at or above Nyquist and was left out."""


def _wk_sections(w: Mapping[str, float], upper_band_limit: bool = True) -> list[tuple[list, list]]:
    """Analog sections (b, a), coefficients of s in descending powers; ``w``: ω [rad/s] by corner."""
    w1, w2, w3, w4, w5, w6 = (w[k] for k in ("f1", "f2", "f3", "f4", "f5", "f6"))
    sections = [
        ([1.0, 0.0, 0.0], [1.0, w1 / _Q1, w1 * w1]),                   # high-pass 0.4 Hz
        ([w4 * w4 / w3, w4 * w4], [1.0, w4 / _Q4, w4 * w4]),           # a-v transition
        ([1.0, w5 / _Q5, w5 * w5], [1.0, w6 / _Q6, w6 * w6]),           # upward step
    ]
    if upper_band_limit:
        sections.append(([w2 * w2], [1.0, w2 / _Q1, w2 * w2]))          # low-pass 100 Hz
    return sections


def _omegas(prewarp_fs: float | None = None) -> dict[str, float]:
    freqs = {"f1": _F1, "f2": _F2, "f3": _F3, "f4": _F4, "f5": _F5, "f6": _F6}
    if prewarp_fs is None:
        return {k: 2.0 * math.pi * f for k, f in freqs.items()}
    # ω' = 2 fs tan(π f / fs): the bilinear transform maps ω' exactly onto 2π f.
    return {k: 2.0 * prewarp_fs * math.tan(math.pi * f / prewarp_fs) if f < prewarp_fs / 2 else math.inf
            for k, f in freqs.items()}


def wk_analog() -> tuple[np.ndarray, np.ndarray]:
    """Analog Wk as a transfer function (b, a) in s [rad/s], descending powers."""
    b, a = np.array([1.0]), np.array([1.0])
    for bs, as_ in _wk_sections(_omegas()):
        b, a = np.polymul(b, bs), np.polymul(a, as_)
    return b, a


def wk_magnitude(f: np.ndarray) -> np.ndarray:
    """|Wk| of the analog weighting at frequencies ``f`` [Hz] (dimensionless)."""
    s = 2j * math.pi * np.asarray(f, dtype=float)
    h = np.ones_like(s)
    for bs, as_ in _wk_sections(_omegas()):
        h = h * np.polyval(bs, s) / np.polyval(as_, s)
    return np.abs(h)


def _rate(fs, f3: float, name: str, warning) -> tuple[float, bool]:
    """(fs [Hz], whether the 100 Hz band limit fits below Nyquist) for a weighting whose a-v
    transition is at ``f3`` [Hz]; ValueError when fs cannot represent it, ``warning`` when the band
    limit is left out."""
    fs = float(fs)
    if not math.isfinite(fs) or fs <= 2.0 * f3:
        raise ValueError(f"{name.lower()}_filter: fs must be > {2 * f3:g} Hz to represent the {name} weighting, "
                         f"got {fs!r}")
    upper = _F2 < fs / 2.0
    if not upper:
        warnings.warn(f"{name} at fs = {fs:g} Hz: the {_F2:g} Hz band limit is at or above Nyquist "
                      f"({fs / 2:g} Hz) and is omitted", warning, stacklevel=3)
    return fs, upper


def _digital(sections, fs: float) -> np.ndarray:
    """Analog sections (b, a) [rad/s], corners pre-warped, as read-only second-order sections at fs."""
    sos = []
    for bs, as_ in sections:
        bz, az = signal.bilinear(bs, as_, fs)
        bz, az = np.pad(bz, (3 - len(bz), 0)), np.pad(az, (3 - len(az), 0))
        sos.append(np.concatenate([bz, az]) / az[0])
    out = np.array(sos)
    out.flags.writeable = False
    return out


def wk_filter(fs: float) -> np.ndarray:
    """Digital Wk for sampling rate ``fs`` [Hz] as second-order sections (``scipy.signal.sosfilt``).

    Bilinear transform with each corner frequency pre-warped.  The 100 Hz
    band-limiting low-pass is omitted with a :class:`WkBandLimitWarning` when
    fs <= 200 Hz.  Raises ValueError when fs <= 25 Hz (the 12.5 Hz a–v transition
    is not representable).
    """
    return _wk_sos(*_rate(fs, _F3, "Wk", WkBandLimitWarning)).copy()


@functools.lru_cache(maxsize=32)
def _wk_sos(fs: float, upper: bool) -> np.ndarray:
    """The design of :func:`wk_filter`, made once per rate (~30 ms of scipy each time otherwise)."""
    return _digital(_wk_sections(_omegas(fs), upper_band_limit=upper), fs)


def wk_weight(acc: np.ndarray, fs: float) -> np.ndarray:
    """Wk-weighted acceleration [m/s²]; causal filter from rest (the rig starts at equilibrium)."""
    return signal.sosfilt(wk_filter(fs), np.asarray(acc, dtype=float))


def wk_weighted_rms(acc: np.ndarray, fs: float) -> float:
    """RMS [m/s²] of the Wk-weighted acceleration ``acc`` [m/s²] sampled at ``fs`` [Hz]."""
    aw = wk_weight(acc, fs)
    return float(np.sqrt(np.mean(aw * aw)))


# ISO 2631-1:1997 Annex A, Table A.2, We (rotational, seated: r_x, r_y, r_z): band limits as Wk,
# a-v transition f3 = f4 = 1 Hz, Q4 = 0.63, no upward step (f5 = f6 = infinity).
_WE_F3, _WE_F4, _WE_Q4 = 1.0, 1.0, 0.63


class WeBandLimitWarning(UserWarning):
    """The 100 Hz band limit of We is at or above Nyquist and was left out."""


def _we_sections(w1: float, w2: float, w3: float, w4: float, upper_band_limit: bool = True):
    """Analog sections (b, a) of We in s [rad/s], descending powers; w*: corners [rad/s]."""
    sections = [([1.0, 0.0, 0.0], [1.0, w1 / _Q1, w1 * w1]),                # high-pass 0.4 Hz
                ([w4 * w4 / w3, w4 * w4], [1.0, w4 / _WE_Q4, w4 * w4])]     # a-v transition 1 Hz
    if upper_band_limit:
        sections.append(([w2 * w2], [1.0, w2 / _Q1, w2 * w2]))              # low-pass 100 Hz
    return sections


def we_analog() -> tuple[np.ndarray, np.ndarray]:
    """Analog We of ISO 2631-1:1997 Annex A as a transfer function (b, a) in s [rad/s].

    We weights rotational acceleration [rad/s²] for comfort, seated: roll r_x,
    pitch r_y, yaw r_z at the supporting seat surface.  The standard's
    multiplying factors (8.2, Table 1 of ISO 2631-1: k = 0.63 for r_x, 0.4 for
    r_y, 0.2 for r_z) turn a weighted rotation into its share of the overall
    comfort value; they are *not* applied here (multiply the RMS by k, e.g. 0.4
    for pitch).  |We| at 7.943 Hz is 0.1263, ISO 8041-1:2017 Table B.4.
    """
    b, a = np.array([1.0]), np.array([1.0])
    w1, w2, w3, w4 = (2.0 * math.pi * f for f in (_F1, _F2, _WE_F3, _WE_F4))
    for bs, as_ in _we_sections(w1, w2, w3, w4):
        b, a = np.polymul(b, bs), np.polymul(a, as_)
    return b, a


def we_filter(fs: float) -> np.ndarray:
    """Digital We for sampling rate ``fs`` [Hz] as second-order sections, built as :func:`wk_filter`
    (bilinear transform, corners pre-warped; the 100 Hz band limit omitted with a
    :class:`WeBandLimitWarning` when fs <= 200 Hz).  ValueError when fs <= 2 Hz (the 1 Hz a–v
    transition is not representable)."""
    return _we_sos(*_rate(fs, _WE_F3, "We", WeBandLimitWarning)).copy()


@functools.lru_cache(maxsize=32)
def _we_sos(fs: float, upper: bool) -> np.ndarray:
    """The design of :func:`we_filter`, made once per rate."""
    warp = [2.0 * fs * math.tan(math.pi * f / fs) if f < fs / 2 else math.inf for f in (_F1, _F2, _WE_F3, _WE_F4)]
    return _digital(_we_sections(*warp, upper_band_limit=upper), fs)


def we_weight(acc: np.ndarray, fs: float) -> np.ndarray:
    """We-weighted rotational acceleration [rad/s²] of ``acc`` [rad/s²] sampled at ``fs`` [Hz];
    causal filter from rest; no multiplying factor k (see :func:`we_analog`)."""
    return signal.sosfilt(we_filter(fs), np.asarray(acc, dtype=float))


def we_weighted_rms(acc: np.ndarray, fs: float) -> float:
    """RMS [rad/s²] of the We-weighted rotational acceleration ``acc`` [rad/s²] sampled at ``fs`` [Hz]."""
    aw = we_weight(acc, fs)
    return float(np.sqrt(np.mean(aw * aw)))


# --------------------------------------------------------------------------- one run

_REQUIRED = ("t", "z_s", "body_acc", "susp_defl", "tyre_defl", "tyre_force", "f_act")


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x)))


def _peak(x: np.ndarray) -> float:
    return float(np.max(np.abs(x)))


def compute_metrics(ts: Mapping[str, np.ndarray], *, static_tyre_load: float, dt: float,
                    t_start: float = 0.0) -> dict[str, float]:
    """Metrics of one run from its time series.

    ts: columns ``t`` [s], ``z_s`` body displacement [m], ``body_acc`` [m/s²],
        ``susp_defl`` = z_s − z_u [m], ``tyre_defl`` = z_u − z_r [m], ``tyre_force``
        total tyre force [N] (>= 0, 0 when the tyre has lifted off), ``f_act``
        actuator force [N]; ``z_r``, ``z_u``, ``f_cmd`` may be present and are not
        used.  Displacements from the loaded static equilibrium.
    static_tyre_load: static tyre force (m_s + m_u) g [N], > 0.
    dt: sampling interval of the columns [s] (uniform).
    t_start: samples with t >= t_start [s] enter the statistics; the Wk filter
        runs over the whole record so it has settled by then.

    Returns the keys of :data:`METRIC_KEYS`: RMS and peak of body displacement,
    body acceleration, suspension and tyre deflection and actuator force,
    ``dynamic_tyre_load_ratio`` = RMS(tyre_force − static_tyre_load) /
    static_tyre_load, ``lift_off_time`` = time with tyre_force <= 0 [s], and
    ``body_acc_wk_rms`` the ISO 2631-1 Wk-weighted RMS body acceleration [m/s²].
    """
    missing = [c for c in _REQUIRED if c not in ts]
    if missing:
        raise ValueError(f"compute_metrics: missing column(s) {', '.join(missing)}; got {', '.join(ts)}")
    cols = {c: np.asarray(ts[c], dtype=float) for c in _REQUIRED}
    n = cols["t"].shape
    for c, x in cols.items():
        if x.ndim != 1 or x.shape != n:
            raise ValueError(f"compute_metrics: column {c!r} has shape {x.shape}, 't' has {n}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"compute_metrics: column {c!r} has non-finite values "
                             f"(first at t = {cols['t'][~np.isfinite(x)][0]:g} s)")
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"compute_metrics: dt must be > 0 [s], got {dt!r}")
    if not (static_tyre_load > 0 and math.isfinite(static_tyre_load)):
        raise ValueError(f"compute_metrics: static_tyre_load must be > 0 [N], got {static_tyre_load!r}")
    t = cols["t"]
    if t.size < 2:
        raise ValueError(f"compute_metrics: need at least 2 samples, got {t.size}")
    if not np.allclose(np.diff(t), dt, rtol=1e-6, atol=1e-9 * dt):
        raise ValueError(f"compute_metrics: t is not sampled uniformly at dt = {dt:g} s")
    sel = t >= t_start
    if not np.any(sel):
        raise ValueError(f"compute_metrics: no samples at t >= t_start = {t_start:g} s (t ends at {t[-1]:g} s)")

    wk = wk_weight(cols["body_acc"], 1.0 / dt)[sel]
    x = {c: v[sel] for c, v in cols.items()}
    dyn = x["tyre_force"] - static_tyre_load
    out = {}
    for key, col in (("body_disp", "z_s"), ("body_acc", "body_acc"), ("susp_defl", "susp_defl"),
                     ("tyre_defl", "tyre_defl")):
        out[f"{key}_rms"] = _rms(x[col])
        out[f"{key}_peak"] = _peak(x[col])
    out["dynamic_tyre_load_ratio"] = _rms(dyn) / static_tyre_load
    out["f_act_rms"] = _rms(x["f_act"])
    out["f_act_peak"] = _peak(x["f_act"])
    out["lift_off_time"] = float(np.count_nonzero(x["tyre_force"] <= 0.0) * dt)
    out["body_acc_wk_rms"] = _rms(wk)
    return {k: out[k] for k in METRIC_KEYS}


def force_tracking_metrics(ts: Mapping[str, np.ndarray], dt: float,
                           frequencies: tuple[float, ...] = (1.0, 5.0)) -> dict[str, float | None]:
    """How well the strut follows its command: ``force_track_rms_rel`` =
    RMS(f_act − f_cmd) / RMS(f_cmd) [-], and ``force_phase_lag_<f>hz`` [deg], the
    phase of f_act behind f_cmd at each frequency from Welch cross-spectra
    (4 s segments): None where the command has no power there (coherence < 0.8),
    e.g. a 1.5 Hz sine says nothing at 5 Hz — use the chirp scenario.
    """
    f_cmd = np.asarray(ts["f_cmd"], dtype=float)
    f_act = np.asarray(ts["f_act"], dtype=float)
    ref = _rms(f_cmd)
    out: dict[str, float | None] = {"force_track_rms_rel": _rms(f_act - f_cmd) / ref if ref > 0 else None}
    fs = 1.0 / dt
    nper = min(len(f_cmd), int(round(4.0 * fs)))
    for f0 in frequencies:
        key = f"force_phase_lag_{f0:g}hz"
        out[key] = None
        if ref == 0 or nper < 16:
            continue
        with np.errstate(invalid="ignore", divide="ignore"):  # bins without power: coherence NaN
            f, pxy = signal.csd(f_cmd, f_act, fs=fs, nperseg=nper)
            _, pxx = signal.welch(f_cmd, fs=fs, nperseg=nper)
            _, coh = signal.coherence(f_cmd, f_act, fs=fs, nperseg=nper)
        i = int(np.argmin(np.abs(f - f0)))
        if abs(f[i] - f0) <= 0.5 * (f[1] - f[0]) and coh[i] >= 0.8 and pxx[i] > 0:
            out[key] = float(-np.degrees(np.angle(pxy[i] / pxx[i])))
    return out


# --------------------------------------------------------------------------- comparisons


#: The sign convention of every comparison (see the module docstring), as the tables state it.
CHANGE_CONVENTION = "change vs the baseline [%] = 100 (x / x_base - 1), negative = better"


def undefined_reason(x: float | None, x_base: float | None) -> str | None:
    """Why the % change of ``x`` against ``x_base`` is undefined, or None if it is defined."""
    if x_base is None:
        return "missing in the baseline"
    if x is None:
        return "missing in the run"
    if not (math.isfinite(x) and math.isfinite(x_base)):
        return "not finite"
    if x_base == 0.0:
        return "baseline is 0"
    return None


def change_pct(x: float | None, x_base: float | None) -> float | None:
    """Change of ``x`` against ``x_base`` [%]: 100·(x/x_base − 1), negative = better
    (:data:`CHANGE_CONVENTION`); None where undefined (:func:`undefined_reason`)."""
    return None if undefined_reason(x, x_base) else 100.0 * (x / x_base - 1.0)


def change_column(metric: str, baseline: str) -> str:
    """The name of a table column (a sweep's results, a plot's file) holding :func:`change_pct`
    of ``metric`` against ``baseline``: ``<metric>_change_vs_<baseline>_pct``."""
    return f"{metric}_change_vs_{baseline}_pct"


def changes(metrics_by_run: Mapping[str, Mapping[str, float]], baseline: str) -> dict[str, dict[str, float | None]]:
    """% change of every metric of every run against run ``baseline`` (:func:`change_pct`:
    100·(x/x_base − 1), negative = smaller than the baseline = better for every metric here).
    None where undefined; :func:`undefined_reason` says why (baseline 0, missing, not finite).
    The baseline's own row is all 0 (or None).
    """
    if baseline not in metrics_by_run:
        raise ValueError(f"changes: baseline run {baseline!r} not among {', '.join(metrics_by_run)}")
    base = metrics_by_run[baseline]
    out = {}
    for run, m in metrics_by_run.items():
        out[run] = {key: change_pct(m.get(key), base.get(key)) for key in list(base) + [k for k in m if k not in base]}
    return out


def reductions(metrics_by_run: Mapping[str, Mapping[str, float]], baseline: str) -> dict[str, dict[str, float | None]]:
    """Deprecated (the opposite sign of every table): the % reduction 100·(1 − x/x_base) =
    −:func:`changes`.  Kept for callers of the library; no file or table uses it."""
    try:
        ch = changes(metrics_by_run, baseline)
    except ValueError as exc:
        raise ValueError(str(exc).replace("changes:", "reductions:", 1)) from None
    return {run: {k: (None if v is None else (0.0 if v == 0 else -v)) for k, v in row.items()} for run, row in ch.items()}


def find_baseline(name: str, runs: list[str], controllers: Mapping[str, str]) -> str | None:
    if name in runs:
        return name
    return next((r for r in runs if controllers.get(r) == name), None)


def comparison_table(metrics_by_run: Mapping[str, Mapping[str, float]],
                     controllers: Mapping[str, str] | None = None, table: Mapping[str, str] | None = None,
                     note: str = "") -> tuple[str, str]:
    """Markdown and CSV table: one row per run, the metrics of ``table`` (key → unit; default
    :data:`TABLE_METRICS`: the Wk comfort value, then RMS and peak of body displacement, body
    acceleration, suspension and tyre deflection and the dynamic tyre load ratio), then their %
    change against the ``passive`` and the ``pid`` run when present (:data:`CHANGE_CONVENTION`:
    negative = better; CSV columns ``<metric>_change_vs_<baseline>_pct``).  A baseline is the run
    of that name, else the first run whose controller kind (``controllers``: run → kind) is that
    name.  Undefined changes are 'n/a' in markdown and empty in CSV; the markdown states the
    convention under the table, then ``note``, if any.
    """
    columns = table or TABLE_METRICS
    controllers = dict(controllers or {})
    runs = list(metrics_by_run)
    baselines = [(b, r) for b in ("passive", "pid") if (r := find_baseline(b, runs, controllers))]
    chg = {b: changes(metrics_by_run, r) for b, r in baselines}

    md_head = ["run"] + [f"{k} [{u}]" for k, u in columns.items()]
    csv_head = ["run"] + list(columns)
    for b, r in baselines:
        md_head += [f"{k} vs {r} [%]" for k in columns]
        csv_head += [change_column(k, b) for k in columns]

    md_rows, csv_rows = [], []
    for run in runs:
        vals = [metrics_by_run[run].get(k) for k in columns]
        md = [run] + ["n/a" if v is None else f"{v:.4g}" for v in vals]
        cs = [run] + ["" if v is None else repr(float(v)) for v in vals]
        for b, _ in baselines:
            pct = [chg[b][run].get(k) for k in columns]
            md += ["n/a" if p is None else f"{p:+.1f}" for p in pct]
            cs += ["" if p is None else f"{p:.6g}" for p in pct]
        md_rows.append(md)
        csv_rows.append(cs)

    legend = f"\n{CHANGE_CONVENTION[0].upper()}{CHANGE_CONVENTION[1:]}.\n" if baselines else ""
    markdown = "\n".join(["| " + " | ".join(md_head) + " |", "|" + "---|" * len(md_head)]
                         + ["| " + " | ".join(r) + " |" for r in md_rows]) + "\n" + legend + note
    csv_text = "\n".join(",".join(_csv_field(c) for c in row) for row in [csv_head] + csv_rows) + "\n"
    return markdown, csv_text


def _csv_field(s: str) -> str:
    return '"' + s.replace('"', '""') + '"' if any(c in s for c in ',"\n') else s
