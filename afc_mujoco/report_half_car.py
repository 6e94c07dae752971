"""Figures of a half-car result, and its corners seen as quarter cars.

``responses.png``: the front and rear road on top, then heave and pitch of the
body, each corner's suspension deflection (each run's RMS in the panel) and
each corner's tyre force (its static load dotted: lift-off where the force
reaches zero), one line per run, linear axes.
``force_tracking.png``: desired vs actual strut force of every active run, the
front corner left, the rear right.

:func:`corner_result` views one corner of every run as a quarter-car run
(the corner's columns under the quarter car's names, the corner's quarter car
of :meth:`~afc_mujoco.halfcar.contract.HalfCarParams.corner` as its rig), so the
frequency-domain and controller-signal figures read a half car per corner.
"""

from __future__ import annotations

import dataclasses
import textwrap

import numpy as np

from .fileio import line_points, png_bytes, pyplot
from .halfcar.contract import CORNERS, HalfCarParams, corner_name
from .palette import mpl_colours

__all__ = ["is_half_car", "corner_result", "corners_result", "responses_figure", "force_tracking_figure",
           "PANELS"]

#: (timeseries column, axis label) of the half car's six response panels, two per row.
PANELS = (
    ("heave", "Heave z [m]"),
    ("pitch", "Pitch θ [rad] (nose up +)"),
    ("front_susp_defl", "Front suspension deflection [m]"),
    ("rear_susp_defl", "Rear suspension deflection [m]"),
    ("front_tyre_force", "Front tyre force [N]"),
    ("rear_tyre_force", "Rear tyre force [N]"),
)

_STYLES = ["-", "--", ":", "-.", (0, (5, 1)), (0, (3, 1, 1, 1))]


def is_half_car(result) -> bool:
    """Whether a Result is of a half-car scenario (``[rig] kind = "half_car"``)."""
    return bool(getattr(getattr(getattr(result, "scenario", None), "rig", None), "half_car", False))


def corner_result(result, corner: str, suffix: bool = False):
    """The result with every run replaced by its ``corner`` seen as a quarter-car run: the corner's
    columns unprefixed (``front_susp_defl`` -> ``susp_defl``, controller signals too), its
    prefixed metrics unprefixed, and the corner's quarter car as its ``rig``.  ``suffix``: run names
    ``"<run> <corner>"``."""
    p = f"{corner}_"
    runs = {}
    for name, run in result.runs.items():
        ts = {k[len(p):]: v for k, v in run.timeseries.items() if k.startswith(p)} | {"t": run.timeseries["t"]}
        metrics = {k[len(p):]: v for k, v in run.metrics.items() if k.startswith(p)}
        rig = HalfCarParams(**run.rig).corner(corner).as_dict()
        key = f"{name} {corner}" if suffix else name
        runs[key] = dataclasses.replace(run, name=key, timeseries=ts, metrics=metrics, rig=rig)
    return dataclasses.replace(result, runs=runs)


def corners_result(result):
    """Both corners of every run as quarter-car runs named ``"<run> front"``, ``"<run> rear"``."""
    runs = {}
    for name in result.runs:
        for c in CORNERS:
            runs[f"{name} {c}"] = corner_result(result, c, suffix=True).runs[f"{name} {c}"]
    return dataclasses.replace(result, runs=runs)


def _rms_note(ax, result, col: str) -> None:
    """Each run's RMS of ``col`` in the panel's corner: a quiet run lying on zero at linear scale
    is still read (a symlog axis turned oscillations about zero into square waves)."""
    text = "RMS  " + "   ".join(f"{name} {float(np.sqrt(np.mean(np.square(run.timeseries[col])))):.3g}"
                               for name, run in result.runs.items())
    ax.text(0.01, 0.98, text, transform=ax.transAxes, va="top", ha="left", fontsize=7,
            bbox={"facecolor": "white", "alpha": 0.75, "edgecolor": "none", "pad": 1.5})


def responses_figure(result, dpi: int = 110) -> bytes:
    """PNG bytes: front and rear road on top, then 3 x 2 panels (:data:`PANELS`), one line per run."""
    plt = pyplot()
    fig = plt.figure(figsize=(11, 11))
    grid = fig.add_gridspec(4, 2, height_ratios=[1.1, 2.0, 2.0, 2.0])
    road = fig.add_subplot(grid[0, :])
    axes = [fig.add_subplot(grid[1 + k // 2, k % 2]) for k in range(len(PANELS))]
    for ax in axes[1:]:
        ax.sharex(axes[0])
    first = next(iter(result.runs.values()))
    drawn = []
    for corner, colour in zip(CORNERS, ("0.15", "0.55")):   # greys: no run's colour
        for run in result.runs.values():
            z_r = run.timeseries[corner_name(corner, "z_r")]
            if any(np.array_equal(z_r, d) for d in drawn):   # runs on one road share one line
                continue
            road.plot(*line_points(run.timeseries["t"], z_r), color=colour, linewidth=1.1,
                      linestyle="-" if corner == "front" else "--", label=f"{corner} road")
            drawn.append(z_r)
    speed = result.scenario.rig.forward_speed(result.scenario.road)
    delay = HalfCarParams(**first.rig).wheelbase / speed
    road.set_ylabel("Road z_r [m]", fontsize=9)
    road.set_title(f"rear road = front road {delay:.3f} s later (wheelbase / {speed:g} m/s)", fontsize=8)
    road.legend(loc="best", fontsize=8, frameon=False)
    road.grid(True, alpha=0.3)
    road.set_xlabel("Time [s]", fontsize=9)
    run_colour = mpl_colours(result.runs)
    for ax, (col, label) in zip(axes, PANELS):
        for i, (name, run) in enumerate(result.runs.items()):
            ax.plot(*line_points(run.timeseries["t"], run.timeseries[col]), linestyle=_STYLES[i % len(_STYLES)],
                    linewidth=1.2, label=name, color=run_colour[name], gid=name)
        if col.endswith("tyre_force"):
            corner = col.split("_")[0]
            p = HalfCarParams(**first.rig)
            static = (p.static_share(corner) + getattr(p, f"{corner}_unsprung_mass")) * p.gravity
            ax.axhline(static, color="0.5", linewidth=0.8, linestyle=":")
            ax.axhline(0.0, color="0.3", linewidth=0.8)
            label += f", static {static:.0f} N"
        else:
            _rms_note(ax, result, col)
        ax.set_ylabel(label, fontsize=9)
        ax.grid(True, alpha=0.3)
    for ax in axes[:-2]:
        ax.tick_params(labelbottom=False)
    for ax in axes[-2:]:
        ax.set_xlabel("Time [s]")
    handles, labels = axes[0].get_legend_handles_labels()
    sc = result.scenario
    title = textwrap.fill(f"{sc.name} (half car)" + (f": {sc.description}" if sc.description else ""), width=110, break_long_words=False,
                          break_on_hyphens=False)
    fig.suptitle(title, fontsize=10)
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 6), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    return png_bytes(fig, dpi)


def force_tracking_figure(result, dpi: int = 110) -> bytes | None:
    """PNG bytes: desired vs actual strut force, a row per run that drives the struts, front
    corner left and rear right; None if no run does."""
    runs = [(n, r) for n, r in result.runs.items() if r.controller != "passive"]
    if not runs:
        return None
    plt = pyplot()
    colour = mpl_colours(result.runs)
    fig, axes = plt.subplots(len(runs), 2, figsize=(12, 2.4 * len(runs) + 0.6), sharex=True, squeeze=False)
    for row, (name, run) in zip(axes, runs):
        ts = run.timeseries
        for ax, corner in zip(row, CORNERS):
            ax.plot(*line_points(ts["t"], ts[corner_name(corner, "f_act")]), "-", color=colour[name],
                    linewidth=2.4, alpha=0.85, label="actual f_act (run's colour)")
            ax.plot(*line_points(ts["t"], ts[corner_name(corner, "f_cmd")]), "--", color="0.1", linewidth=0.9,
                    label="desired f_cmd")
            rel = run.metrics.get(corner_name(corner, "force_track_rms_rel"))
            ax.set_title(f"{name}, {corner}" + (f"  (RMS error {100 * rel:.1f} % of RMS command)"
                                                  if rel is not None else ""), fontsize=9)
            ax.set_ylabel("Force [N]")
            ax.grid(True, alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=8, frameon=False)
    for ax in axes[-1]:
        ax.set_xlabel("Time [s]")
    fig.tight_layout(rect=(0, 0.5 / (2.4 * len(runs) + 0.6), 1, 1))
    return png_bytes(fig, dpi)
