"""Figures laid out like the seed's: the road and the four responses, one line per run; the strut's
force tracking.  A half car's are in :mod:`afc_mujoco.report_half_car`."""

from __future__ import annotations

import textwrap

import numpy as np

from .fileio import line_points, png_bytes, pyplot
from .report_half_car import is_half_car as _half_car

__all__ = ["responses_figure", "force_tracking_figure", "PANELS"]

#: (timeseries column, axis label) of the seed's four panels (Figs. 7, 11, 12...).
PANELS = (
    ("z_s", "Sprung mass displacement [m]"),
    ("susp_defl", "Suspension deflection [m]"),
    ("body_acc", "Body acceleration [m/s²]"),
    ("tyre_defl", "Tyre deflection [m]"),
)


def _symlog_threshold(result, col: str) -> float | None:
    """Linear range [unit of ``col``] of a symlog axis when the quietest run's peak
    is under a tenth of the loudest's (its line would lie flat on zero at linear
    scale): that quietest peak rounded down to a decade (clean ticks), so it fills
    the linear part; None otherwise."""
    peaks = [float(np.max(np.abs(r.timeseries[col]))) for r in result.runs.values()]
    peaks = [p for p in peaks if p > 0.0 and np.isfinite(p)]
    if len(peaks) < 2 or min(peaks) > 0.1 * max(peaks):
        return None
    return float(10.0 ** np.floor(np.log10(min(peaks))))


def responses_figure(result, dpi: int = 110) -> bytes:
    """PNG bytes: the road on top, then a 2x2 grid of the responses of every run.
    A panel whose quietest run would lie flat on zero is drawn on a symlog axis.  A half car's
    figure is :func:`afc_mujoco.report_half_car.responses_figure`."""
    if _half_car(result):
        from . import report_half_car
        return report_half_car.responses_figure(result, dpi)
    plt = pyplot()

    styles = ["-", "--", ":", "-.", (0, (5, 1)), (0, (3, 1, 1, 1))]
    fig = plt.figure(figsize=(11, 9))
    grid = fig.add_gridspec(3, 2, height_ratios=[1.0, 2.0, 2.0])
    road = fig.add_subplot(grid[0, :])
    axes = [fig.add_subplot(grid[1 + k // 2, k % 2]) for k in range(4)]
    for ax in axes[1:]:
        ax.sharex(axes[0])
    drawn = []
    for i, (name, run) in enumerate(result.runs.items()):
        z_r = run.timeseries["z_r"]
        if not any(np.array_equal(z_r, d) for d in drawn):   # runs on one road share one line
            road.plot(*line_points(run.timeseries["t"], z_r), color="0.35", linewidth=1.0,
                      linestyle=styles[len(drawn) % len(styles)])
            drawn.append(z_r)
    road.set_ylabel("Road z_r [m]")
    road.grid(True, alpha=0.3)
    road.set_xlabel("Time [s]", fontsize=9)
    for ax, (col, label) in zip(axes, PANELS):
        for i, (name, run) in enumerate(result.runs.items()):
            ts = run.timeseries
            ax.plot(*line_points(ts["t"], ts[col]), linestyle=styles[i % len(styles)], linewidth=1.2, label=name)
        linthresh = _symlog_threshold(result, col)
        if linthresh is not None:
            ax.set_yscale("symlog", linthresh=linthresh, linscale=1.5)
            label += " (symlog)"
        ax.set_ylabel(label, fontsize=9)
        ax.grid(True, alpha=0.3)
    for ax in axes[:2]:
        ax.tick_params(labelbottom=False)
    for ax in axes[2:]:
        ax.set_xlabel("Time [s]")
    handles, labels = axes[0].get_legend_handles_labels()
    title = textwrap.fill(f"{result.scenario.name}: {result.scenario.description}", width=110,
                          break_long_words=False, break_on_hyphens=False)
    fig.suptitle(title, fontsize=10)
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 6), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return png_bytes(fig, dpi)


def force_tracking_figure(result, dpi: int = 110) -> bytes | None:
    """PNG bytes: desired vs actual strut force, one panel per run that drives
    the strut (like the seed's ch. 5 Fig. 9 / ch. 7 Fig. 10); None if none does.  A half car's:
    :func:`afc_mujoco.report_half_car.force_tracking_figure` (per corner)."""
    if _half_car(result):
        from . import report_half_car
        return report_half_car.force_tracking_figure(result, dpi)
    runs = [(n, r) for n, r in result.runs.items() if r.controller != "passive"]
    if not runs:
        return None
    plt = pyplot()

    fig, axes = plt.subplots(len(runs), 1, figsize=(11, 2.4 * len(runs) + 0.6), sharex=True, squeeze=False)
    for ax, (name, run) in zip(axes[:, 0], runs):
        ts = run.timeseries
        ax.plot(*line_points(ts["t"], ts["f_cmd"]), "-", linewidth=1.2, label="desired f_cmd")
        ax.plot(*line_points(ts["t"], ts["f_act"]), ":", linewidth=1.4, label="actual f_act")
        rel = run.metrics.get("force_track_rms_rel")
        title = name + (f"  (RMS error {100 * rel:.1f} % of RMS command)" if rel is not None else "")
        ax.set_title(title, fontsize=9)
        ax.set_ylabel("Force [N]")
        ax.grid(True, alpha=0.3)
    # Above the top panel, right of its title: inside, it covered the peaks.
    axes[0, 0].legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=2, fontsize=8, frameon=False)
    axes[-1, 0].set_xlabel("Time [s]")
    fig.tight_layout()
    return png_bytes(fig, dpi)
