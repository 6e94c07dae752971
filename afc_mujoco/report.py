"""Figures laid out like the seed's: the four responses, one line per run."""

from __future__ import annotations

import io

__all__ = ["responses_figure", "PANELS"]

#: (timeseries column, axis label) of the seed's four panels (Figs. 7, 11, 12...).
PANELS = (
    ("z_s", "Sprung mass displacement [m]"),
    ("susp_defl", "Suspension deflection [m]"),
    ("body_acc", "Body acceleration [m/s²]"),
    ("tyre_defl", "Tyre deflection [m]"),
)


def responses_figure(result, dpi: int = 110) -> bytes:
    """PNG bytes: a 2x2 grid of the responses of every run."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()
