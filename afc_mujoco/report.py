"""Figures laid out like the seed's: the four responses, one line per run; the strut's force tracking."""

from __future__ import annotations

from .fileio import png_bytes, pyplot

__all__ = ["responses_figure", "force_tracking_figure", "PANELS"]

#: (timeseries column, axis label) of the seed's four panels (Figs. 7, 11, 12...).
PANELS = (
    ("z_s", "Sprung mass displacement [m]"),
    ("susp_defl", "Suspension deflection [m]"),
    ("body_acc", "Body acceleration [m/s²]"),
    ("tyre_defl", "Tyre deflection [m]"),
)


def responses_figure(result, dpi: int = 110) -> bytes:
    """PNG bytes: a 2x2 grid of the responses of every run."""
    plt = pyplot()

    styles = ["-", "--", ":", "-.", (0, (5, 1)), (0, (3, 1, 1, 1))]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for ax, (col, label) in zip(axes.flat, PANELS):
        for i, (name, run) in enumerate(result.runs.items()):
            ts = run.timeseries
            ax.plot(ts["t"], ts[col], linestyle=styles[i % len(styles)], linewidth=1.2, label=name)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("Time [s]")
    axes[0, 0].legend(loc="best", fontsize=8)
    fig.suptitle(f"{result.scenario.name}: {result.scenario.description}"[:110], fontsize=10)
    fig.tight_layout()
    return png_bytes(fig, dpi)


def force_tracking_figure(result, dpi: int = 110) -> bytes | None:
    """PNG bytes: desired vs actual strut force, one panel per run that drives
    the strut (like the seed's ch. 5 Fig. 9 / ch. 7 Fig. 10); None if none does."""
    runs = [(n, r) for n, r in result.runs.items() if r.controller != "passive"]
    if not runs:
        return None
    plt = pyplot()

    fig, axes = plt.subplots(len(runs), 1, figsize=(11, 2.4 * len(runs) + 0.6), sharex=True, squeeze=False)
    for ax, (name, run) in zip(axes[:, 0], runs):
        ts = run.timeseries
        ax.plot(ts["t"], ts["f_cmd"], "-", linewidth=1.2, label="desired f_cmd")
        ax.plot(ts["t"], ts["f_act"], ":", linewidth=1.4, label="actual f_act")
        rel = run.metrics.get("force_track_rms_rel")
        title = name + (f"  (RMS error {100 * rel:.1f} % of RMS command)" if rel is not None else "")
        ax.set_title(title, fontsize=9)
        ax.set_ylabel("Force [N]")
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("Time [s]")
    fig.tight_layout()
    return png_bytes(fig, dpi)
