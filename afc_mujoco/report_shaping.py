r"""Frequency-domain report of the input-shaping scenarios (seed ch. 6) and controller-signal
figures (the FNAFC / SANAFC mass estimates, seed ch. 3 Fig. 8).

**Vibration at a mode** (the metric of the ch. 6 comparison).  The one-sided power
spectral density of a response y (default the suspension deflection, the seed's
"response at suspension") by Welch's method -- Hann window, ``nperseg`` samples (default
4096 at 1 kHz: 0.24 Hz resolution), 50 % overlap, mean removed per segment -- integrated
over the band ``[(1 - rel_band) f_n, (1 + rel_band) f_n]`` around a mode f_n of the rig
(default +-20 %, trapezoid rule), reported as the band RMS::

    vib_<mode> = sqrt( int_band G_yy(f) df )         [unit of y, e.g. m]

with its reduction against the passive run, ``100 (1 - vib/vib_passive)`` [%], and the
attenuation ``20 log10(vib/vib_passive)`` [dB].  The modes f_n are
:func:`afc_mujoco.linear.modes` of the *simulated* rig (the passive run's compiled
parameters): ``body`` and ``wheel_hop``.

Everything here reads a finished :class:`~afc_mujoco.simulation.Result` and returns
numbers or PNG bytes; :func:`shaping_files` gathers the files it makes (``vibration.json``,
``psd.png``, ``mass_estimate.png``), which :mod:`afc_mujoco.outputs` writes beside the others.
"""

from __future__ import annotations

import json

import numpy as np
from scipy.signal import welch

from .fileio import line_points, png_bytes, pyplot
from .palette import mpl_colours
from .report_half_car import is_half_car as _half_car

__all__ = ["psd", "rig_modes", "band_rms", "vibration_metrics", "psd_figure", "signal_figure",
           "shaping_files", "DEFAULTS"]

DEFAULTS = {"column": "susp_defl", "rel_band": 0.2, "nperseg": 4096}


def psd(y: np.ndarray, dt: float, nperseg: int = DEFAULTS["nperseg"]) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch PSD of y sampled at dt [s]: (f [Hz], G_yy [unit²/Hz])."""
    y = np.asarray(y, dtype=float)
    return welch(y, fs=1.0 / dt, window="hann", nperseg=min(int(nperseg), y.size), detrend="constant")


def rig_modes(run) -> dict:
    """{"body": (f [Hz], zeta), "wheel_hop": (f, zeta)} of a run's simulated rig (linear model)."""
    from .linear import QuarterCar, modes
    body, wheel = modes(QuarterCar.from_mapping(run.rig))
    return {"body": (body.frequency, body.damping_ratio), "wheel_hop": (wheel.frequency, wheel.damping_ratio)}


def band_rms(f: np.ndarray, G: np.ndarray, f_n: float, rel_band: float = DEFAULTS["rel_band"]) -> float:
    """sqrt of the PSD integrated over [(1-rel_band) f_n, (1+rel_band) f_n] [unit of y]."""
    if not 0.0 < rel_band < 1.0:
        raise ValueError(f"band_rms: rel_band must be in (0, 1), got {rel_band}")
    m = (f >= (1.0 - rel_band) * f_n) & (f <= (1.0 + rel_band) * f_n)
    if m.sum() < 2:
        raise ValueError(f"band_rms: fewer than 2 PSD bins in the band around {f_n:.3g} Hz; lengthen nperseg")
    return float(np.sqrt(np.trapezoid(G[m], f[m])))


def _dt(run) -> float:
    t = run.timeseries["t"]
    return float(t[1] - t[0])


def vibration_metrics(result, column: str = DEFAULTS["column"], rel_band: float = DEFAULTS["rel_band"],
                      nperseg: int = DEFAULTS["nperseg"]) -> dict:
    """Per run: ``vib_body``, ``vib_wheel_hop`` [unit of column] and, when a passive run exists,
    their reductions [%] and attenuations [dB] against it.  Also the modes used."""
    runs = result.runs
    ref = next((r for r in runs.values() if r.controller == "passive"), next(iter(runs.values())))
    modes = rig_modes(ref)
    out = {"column": column, "rel_band": rel_band, "nperseg": nperseg,
           "modes": {k: {"frequency_hz": f, "damping_ratio": z} for k, (f, z) in modes.items()}, "runs": {}}
    for name, run in runs.items():
        f, G = psd(run.timeseries[column], _dt(run), nperseg)
        out["runs"][name] = {f"vib_{k}": band_rms(f, G, fn, rel_band) for k, (fn, _) in modes.items()}
    base = next((n for n, r in runs.items() if r.controller == "passive"), None)
    if base is not None:
        for name, row in out["runs"].items():
            for k in modes:
                v, v0 = row[f"vib_{k}"], out["runs"][base][f"vib_{k}"]
                row[f"vib_{k}_reduction_pct"] = 100.0 * (1.0 - v / v0) if v0 > 0 else None
                row[f"vib_{k}_db"] = 20.0 * np.log10(v / v0) if v0 > 0 and v > 0 else None
    return out


_UNITS = {"susp_defl": "m", "z_s": "m", "tyre_defl": "m", "body_acc": "m/s²", "f_act": "N"}

_STYLES = ["-", "--", ":", "-.", (0, (5, 1)), (0, (3, 1, 1, 1))]


def psd_figure(result, column: str = DEFAULTS["column"], rel_band: float = DEFAULTS["rel_band"],
               nperseg: int = DEFAULTS["nperseg"], f_max: float = 30.0) -> bytes:
    """PNG: the Welch PSD of ``column`` of every run (log scale), the rig's modes and their bands;
    a half car's: a panel per corner (the corner's ``column``, its quarter car's modes)."""
    plt = pyplot()

    parts = _parts(result)
    fig, axes = plt.subplots(len(parts), 1, figsize=(10, 5.0 if len(parts) == 1 else 9.0), squeeze=False)
    for ax, (corner, view) in zip(axes[:, 0], parts):
        _psd_axes(ax, view, column, rel_band, nperseg, f_max, corner)
    fig.tight_layout()
    return png_bytes(fig)


def _parts(result) -> list[tuple[str | None, object]]:
    """[(None, result)] for a quarter car; [(corner, that corner's quarter-car view)] for a half car."""
    if not _half_car(result):
        return [(None, result)]
    from .report_half_car import CORNERS, corner_result
    return [(c, corner_result(result, c)) for c in CORNERS]


def _psd_axes(ax, result, column, rel_band, nperseg, f_max, corner) -> None:
    vib = vibration_metrics(result, column, rel_band, nperseg)
    colour = mpl_colours(result.runs)
    for i, (name, run) in enumerate(result.runs.items()):
        f, G = psd(run.timeseries[column], _dt(run), nperseg)
        m = (f > 0) & (f <= f_max)
        row = vib["runs"][name]
        label = f"{name}  (" + ", ".join(f"{k} {row[f'vib_{k}']:.3g}" for k in vib["modes"]) + ")"
        ax.semilogy(f[m], G[m], linestyle=_STYLES[i % len(_STYLES)], linewidth=1.2, label=label, color=colour[name],
                    gid=name)
    for key, mode in vib["modes"].items():
        fn = mode["frequency_hz"]
        ax.axvspan((1 - rel_band) * fn, (1 + rel_band) * fn, color="0.85", zorder=0)
        ax.axvline(fn, color="0.4", linewidth=0.8)
        ax.text(fn, 1.0, f" {key} {fn:.2f} Hz", transform=ax.get_xaxis_transform(), va="top", fontsize=8)
    ax.set_xlabel("Frequency [Hz]")
    unit = _UNITS.get(column, "unit")
    shown = column if corner is None else f"{corner}_{column}"
    ax.set_ylabel(f"PSD of {shown} [{unit}²/Hz]")
    ax.set_xlim(0, f_max)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, title=f"band RMS [{unit}] within +-{100 * rel_band:.0f} % of each mode",
              title_fontsize=8)
    where = "" if corner is None else f" (modes of the {corner} corner's quarter car)"
    ax.set_title(f"{result.scenario.name}: Welch PSD of {shown}{where}", fontsize=9)


def signal_figure(result, column: str = "mass_estimate", label: str = "Estimated mass [kg]") -> bytes | None:
    """PNG: one controller signal (e.g. the mass estimate) of every run where it varies; None if none."""
    runs = [(n, r) for n, r in result.runs.items()
            if column in r.timeseries and np.ptp(r.timeseries[column]) > 0]
    if not runs:
        return None
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(10, 3.6))
    colour = mpl_colours(result.runs)   # a half car's "<run> front" / "<run> rear" take the run's colour
    for i, (name, run) in enumerate(runs):
        ax.plot(*line_points(run.timeseries["t"], run.timeseries[column]), linestyle=_STYLES[i % len(_STYLES)],
                label=name, color=colour[name], gid=name)
    ax.set_xlabel("Time [s]")
    ax.set_ylabel(label)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{result.scenario.name}: {column}", fontsize=9)
    fig.tight_layout()
    return png_bytes(fig)


def shaping_files(result) -> dict[str, bytes | str]:
    """``vibration.json`` and ``psd.png`` (every scenario with a passive run and an ``afcis``
    run) and ``mass_estimate.png`` (any run whose mass estimate varies): {name: content}.
    A half car's per corner: ``vibration.json`` holds ``{"rig_kind": "half_car", "corners":
    {"front": ..., "rear": ...}}`` (each corner's suspension deflection at the modes of the
    corner's quarter car, the one its controller is designed for), ``psd.png`` a panel per
    corner, ``mass_estimate.png`` a line per run and corner."""
    files: dict[str, bytes | str] = {}
    kinds = {r.controller for r in result.runs.values()}
    half = _half_car(result)
    if "afcis" in kinds and "passive" in kinds:
        if half:
            doc = {"rig_kind": "half_car", "corners": {}}
            for c, view in _parts(result):
                doc["corners"][c] = {**vibration_metrics(view), "column": f"{c}_{DEFAULTS['column']}"}
        else:
            doc = vibration_metrics(result)
        files["vibration.json"] = json.dumps(doc, indent=2) + "\n"
        files["psd.png"] = psd_figure(result)
    if half:
        from .report_half_car import corners_result
        png = signal_figure(corners_result(result))
    else:
        png = signal_figure(result)
    if png is not None:
        files["mass_estimate.png"] = png
    return files
