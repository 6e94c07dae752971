"""Figure of the intelligent controllers' own signals: estimated mass, learning
signals and learned parameters, one column per run that has any of them.

Like the seed's ch. 5 Fig. 10 (the estimated mass, high at first and then settling)
plus the evidence that each on-line learning converges: its learning signal (what it
minimises, a measured quantity; drawn as |x| on a log axis so the decay over decades
shows) and its parameters (which stop moving once the signal has died away).

Reads only ``Result.runs[*].timeseries`` -- the controller signals the simulation
stores next to the physical columns (``signal_names`` of each controller).
"""

from __future__ import annotations

import re

import numpy as np

from .fileio import line_points, png_bytes, pyplot
from .palette import mpl_colours
from .report_half_car import is_half_car as _half_car

__all__ = ["SIGNAL_GROUPS", "signal_groups", "signals_figure"]

#: (axis label, log scale of |x|, column matcher): exact names or a regex.  A label
#: starting with "Change of" plots each column minus its first value.
SIGNAL_GROUPS: tuple[tuple[str, bool, tuple[str, ...] | str], ...] = (
    ("Estimated mass M' [kg]", False, ("mass_estimate", "af2_target", "mass_target")),
    ("AF1 learning signal |eps| [-]", True, ("af1_error",)),
    ("AF2 learning signal |force residual| [N]", True, ("af2_residual",)),
    ("ILC learning signal: RMS error per iteration [m]", False, ("ilc_error_rms",)),
    ("LM damping mu [-]", True, r"^nn\d_mu$"),
    ("Change of the AF1 consequents [N]", False, r"^af1_y\d+$"),
    ("AF2 consequents [kg]", False, r"^af2_y\d+$"),
    ("Suspension stiffness k' [N/m]", False, ("af2_k",)),
    ("Suspension damping b' [N s/m]", False, ("af2_b",)),
    ("AF1 centres/widths RMS drift [-]", False, ("af1_xs_drift",)),
    ("AFC loop gain (health monitor) [-]", False, ("afc_gain",)),
)


def _match(matcher, columns) -> list[str]:
    if isinstance(matcher, str):
        rx = re.compile(matcher)
        return sorted((c for c in columns if rx.match(c)), key=lambda c: (len(c), c))
    return [c for c in matcher if c in columns]


def signal_groups(run) -> list[tuple[str, bool, list[str]]]:
    """The groups of :data:`SIGNAL_GROUPS` present in one run: (label, log, columns).

    Columns that stay constant over the run (a drift whose learning rate is 0, a
    health monitor that never tripped) are left out.  A constant mass estimate (a
    fixed M') is kept only beside something that does learn: alone it is no
    learning to show, and then the run has no group at all.
    """
    ts = run.timeseries
    out = []
    for label, log, matcher in SIGNAL_GROUPS:
        cols = [c for c in _match(matcher, ts)
                if c == "mass_estimate" or np.ptp(ts[c]) > 0.0 or (log and np.any(ts[c] != 0.0))]
        if cols:
            out.append((label, log, cols))
    fixed_mass = "mass_estimate" in ts and not np.ptp(ts["mass_estimate"]) > 0.0
    if fixed_mass and all(cols == ["mass_estimate"] for _, _, cols in out):
        return []
    return out


def signals_figure(result, dpi: int = 110) -> bytes | None:
    """PNG bytes: rows = signal groups, columns = runs with intelligent signals (a half car's: a
    column per run and corner, each corner's controller its own); None when no run has any (then
    no file should be written)."""
    if _half_car(result):
        from .report_half_car import corners_result
        result = corners_result(result)
    runs = [(n, r, signal_groups(r)) for n, r in result.runs.items()]
    runs = [(n, r, g) for n, r, g in runs if g]
    if not runs:
        return None
    labels = []
    for _, _, groups in runs:
        labels += [lab for lab, _, _ in groups if lab not in labels]
    order = [lab for lab, _, _ in SIGNAL_GROUPS if lab in labels]

    plt = pyplot()

    colour = mpl_colours(result.runs)
    nrow, ncol = len(order), len(runs)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.0 * ncol + 0.8, 1.9 * nrow + 0.8),
                             sharex=True, squeeze=False)
    for j, (name, run, groups) in enumerate(runs):
        t = run.timeseries["t"]
        present = {lab: (log, cols) for lab, log, cols in groups}
        for i, lab in enumerate(order):
            ax = axes[i, j]
            if lab not in present:
                ax.set_axis_off()
                continue
            log, cols = present[lab]
            many = len(cols) > 3
            top = 0.0
            for c in cols:
                y = run.timeseries[c]
                if lab.startswith("Change of"):
                    y = y - y[0]
                if log:
                    y = np.abs(y)
                    top = max(top, float(np.max(y)))
                    y = np.where(y > 0.0, y, np.nan)
                ax.plot(*line_points(t, y), linewidth=0.9 if many else 1.2, label=None if many else c)
            if log and top > 0.0:
                ax.set_yscale("log")
                ax.set_ylim(top * 1e-7, top * 3.0)   # seven decades: the decay, not round-off
            if not many and len(cols) > 1:
                ax.legend(loc="best", fontsize=7)
            ax.set_ylabel(lab, fontsize=7)
            ax.tick_params(labelsize=7)
            ax.grid(True, alpha=0.3)
        # The lines are signals, not runs: the run's colour (:mod:`afc_mujoco.palette`) is its title's and
        # its panels' frames'.
        axes[0, j].set_title(f"{name} ({run.controller})", fontsize=9, color=colour[name], fontweight="bold")
        for i in range(nrow):
            for sp in axes[i, j].spines.values():
                sp.set_edgecolor(colour[name])
        last = max(i for i, lab in enumerate(order) if lab in present)
        axes[last, j].tick_params(labelbottom=True)
        axes[last, j].set_xlabel("Time [s]")
    fig.suptitle(f"{result.scenario.name}: estimated mass, learning signals, parameters", fontsize=10)
    fig.tight_layout()
    return png_bytes(fig, dpi)
