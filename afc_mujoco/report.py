"""Figures laid out like the seed's: the road and the four responses, one line per run; the strut's
force tracking.  A half car's are in :mod:`afc_mujoco.report_half_car`."""

from __future__ import annotations

import textwrap

import numpy as np

from .fileio import line_points, png_bytes, pyplot
from .palette import mpl_colours
from .report_half_car import is_half_car as _half_car

__all__ = ["responses_figure", "force_tracking_figure", "PANELS", "QUIET", "quiet_runs", "rms"]

#: (timeseries column, axis label) of the seed's four panels (Figs. 7, 11, 12...).
PANELS = (
    ("z_s", "Sprung mass displacement [m]"),
    ("susp_defl", "Suspension deflection [m]"),
    ("body_acc", "Body acceleration [m/s²]"),
    ("tyre_defl", "Tyre deflection [m]"),
)


#: A run whose peak is under this share of a panel's largest is "quiet": it lies flat on zero at the
#: panel's linear scale, so it is drawn again in the panel's zoom below.
QUIET = 0.1


def _peak(values) -> float:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(np.max(np.abs(v))) if v.size else 0.0


def rms(values) -> float:
    """Root mean square of ``values`` (NaN ignored) [their unit]."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(np.sqrt(np.mean(np.square(v)))) if v.size else float("nan")


def quiet_runs(result, col: str) -> list[str]:
    """The runs whose peak |``col``| is under :data:`QUIET` of the largest run's (none when fewer
    than two runs or the largest is zero)."""
    peaks = {n: _peak(r.timeseries[col]) for n, r in result.runs.items()}
    top = max(peaks.values(), default=0.0)
    if len(peaks) < 2 or top <= 0.0:
        return []
    return [n for n, p in peaks.items() if p < QUIET * top]


def responses_figure(result, dpi: int = 110) -> bytes:
    """PNG bytes: the road on top, then a 2x2 grid of the responses of every run, linear axes,
    each run in its :mod:`afc_mujoco.palette` colour and its RMS in the panel's legend.  A panel
    where some runs' peaks are under a tenth of the largest (the AFC runs beside passive) has a
    zoom strip under it with only those runs, on a linear axis of their own: a symlog axis made
    sines square and an inset would cover the loud curves.  A half car's figure is
    :func:`afc_mujoco.report_half_car.responses_figure`."""
    if _half_car(result):
        from . import report_half_car
        return report_half_car.responses_figure(result, dpi)
    plt = pyplot()

    styles = ["-", "--", ":", "-.", (0, (5, 1)), (0, (3, 1, 1, 1))]
    colour = mpl_colours(result.runs)
    fig = plt.figure(figsize=(15, 11))
    # Columns 1 and 3 hold the legends of the panels left of them (each run's RMS).
    grid = fig.add_gridspec(5, 4, height_ratios=[1.0, 2.0, 1.1, 2.0, 1.1], width_ratios=[1.0, 0.4, 1.0, 0.4],
                            hspace=0.4, wspace=0.05)
    road = fig.add_subplot(grid[0, :3])
    axes, zooms = [], []
    for k, (col, _) in enumerate(PANELS):
        r, c = 1 + 2 * (k // 2), 2 * (k % 2)
        quiet = quiet_runs(result, col)
        ax = fig.add_subplot(grid[r, c] if quiet else grid[r:r + 2, c])
        axes.append(ax)
        zooms.append((fig.add_subplot(grid[r + 1, c]), quiet) if quiet else None)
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
    for ax, zoom, (col, label) in zip(axes, zooms, PANELS):
        for i, (name, run) in enumerate(result.runs.items()):
            ts = run.timeseries
            kw = dict(linestyle=styles[i % len(styles)], linewidth=1.2, color=colour[name], gid=name)
            points = line_points(ts["t"], ts[col])
            ax.plot(*points, label=f"{name} {rms(ts[col]):.3g}", **kw)
            if zoom is not None and name in zoom[1]:
                zoom[0].plot(*points, **kw)
        ax.set_ylabel(label, fontsize=9)
        ax.grid(True, alpha=0.3)
        unit = label[label.rfind("["):] if "[" in label else ""
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False,
                  title=f"RMS {unit}", title_fontsize=7, alignment="left", handlelength=2.4, borderaxespad=0.0)
        if zoom is not None:
            z = zoom[0]
            z.sharex(axes[0])
            z.grid(True, alpha=0.3)
            z.tick_params(labelsize=8)
            z.set_ylabel(f"zoom {unit}", fontsize=8)
            z.set_title(f"zoom: the runs whose peak is under {100 * QUIET:g} % of the largest", fontsize=7, loc="left",
                        pad=2)
            ax.tick_params(labelbottom=False)
    bottoms = [z[0] if z is not None else ax for ax, z in zip(axes, zooms)]
    for ax in bottoms[:2]:
        ax.tick_params(labelbottom=False)
    for ax in bottoms[2:]:
        ax.set_xlabel("Time [s]")
    title = textwrap.fill(f"{result.scenario.name}: {result.scenario.description}", width=130,
                          break_long_words=False, break_on_hyphens=False)
    fig.suptitle(title, fontsize=10)
    fig.subplots_adjust(left=0.06, right=0.995, top=0.92, bottom=0.06)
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

    colour = mpl_colours(result.runs)
    fig, axes = plt.subplots(len(runs), 1, figsize=(11, 2.4 * len(runs) + 0.6), sharex=True, squeeze=False)
    for ax, (name, run) in zip(axes[:, 0], runs):
        ts = run.timeseries
        # The force broad in the run's colour (its colour in every figure), the command thin black
        # dashed over it: a dotted force under the command line hid its colour.
        ax.plot(*line_points(ts["t"], ts["f_act"]), "-", color=colour[name], linewidth=2.4, alpha=0.85,
                label="actual f_act (run's colour)")
        ax.plot(*line_points(ts["t"], ts["f_cmd"]), "--", color="0.1", linewidth=0.9, label="desired f_cmd")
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
