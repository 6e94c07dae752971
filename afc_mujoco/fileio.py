"""Writing output files, once for every command: a run's outputs and every study's.

``atomic_write`` puts a file in place only when it is complete (a new file of an
unpredictable name beside the target, opened with ``O_EXCL`` so that nothing
already there -- a planted link -- is written through, then a rename), so an
interrupted or failed command never leaves a half-written file.  Whole output
folders go through :func:`afc_mujoco.staging.write_folder`, which stages every
file this way in a private folder and puts the folder in place whole.  The figures
are PNG bytes from matplotlib's Agg back end without the version stamp, so the
same data give the same bytes; CSV cells write floats by ``repr`` (or a given
format) and leave missing and NaN values empty; ``versions`` is what every
manifest records of the software that made it.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import platform
import secrets
from importlib import metadata
from pathlib import Path

from .tomlio import toml_value

__all__ = ["atomic_write", "pyplot", "line_points", "LINE_POINTS", "png_bytes", "csv_cell", "csv_text", "json_text",
           "json_safe", "versions"]

#: Resolution of every figure [dots per inch].
DPI = 110


def atomic_write(path: str | os.PathLike, data: bytes | str) -> None:
    """Write ``data`` (bytes, or text as UTF-8) to ``path`` via a temporary file and a rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    text = not isinstance(data, bytes)
    try:
        # O_EXCL: never write through a file or link that is already there; 0o666
        # and the umask give the permissions a plain open() would.
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        with open(fd, "w" if text else "wb", **({"encoding": "utf-8", "newline": ""} if text else {})) as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:  # interrupted (Ctrl-C, SIGTERM) or failed: leave no half file
        tmp.unlink(missing_ok=True)
        raise


def pyplot():
    """``matplotlib.pyplot`` on the headless Agg back end."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


#: Most points a figure's line is drawn from: a longer series is drawn from its per-bin minima and
#: maxima (:func:`line_points`).  2000 bins: more than the ~1200 pixel columns of the widest
#: panel at :data:`DPI`, so the line is the full series' to the pixel.
LINE_POINTS = 4000


def line_points(t, y, max_points: int = LINE_POINTS):
    """(t, y) of a line plot: the series itself when it has at most ``max_points`` samples, else
    its minimum and maximum in each of ``max_points // 2`` equal runs of samples, in time order --
    what a pixel column of the plot shows, so the line looks the same at a glance and keeps every
    extreme, and a figure costs the same for a 10 s and a 300 s run.  NaN samples are skipped
    within a run (a run of NaN alone is drawn as a gap)."""
    import numpy as np
    t = np.asarray(t)
    y = np.asarray(y)
    n = y.size
    if n <= max_points:
        return t, y
    bins = max_points // 2
    edges = np.linspace(0, n, bins + 1).astype(np.intp)
    lo_val = np.where(np.isnan(y), np.inf, y)
    hi_val = np.where(np.isnan(y), -np.inf, y)
    i_lo = np.array([a + np.argmin(lo_val[a:b]) for a, b in zip(edges[:-1], edges[1:])])
    i_hi = np.array([a + np.argmax(hi_val[a:b]) for a, b in zip(edges[:-1], edges[1:])])
    idx = np.sort(np.stack([i_lo, i_hi], axis=1), axis=1).ravel()
    return t[idx], y[idx]


def png_bytes(fig, dpi: int = DPI) -> bytes:
    """PNG bytes of a figure, which is closed; no software stamp, so equal figures give equal bytes.

    dpi: resolution [dots per inch].
    """
    import matplotlib.pyplot as plt
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def csv_cell(v, float_format: str | None = None) -> str:
    """Text of one CSV cell: empty for None and NaN, floats by ``repr`` (they read back bit
    for bit) or by ``float_format`` (e.g. ``".12g"``), booleans, lists and tables as TOML."""
    if v is None:
        return ""
    if isinstance(v, float):
        if math.isnan(v):
            return ""
        return repr(float(v)) if float_format is None else format(v, float_format)
    if isinstance(v, (bool, list, dict)):
        return toml_value(v)
    return str(v)


def csv_text(header: list[str], rows, float_format: str | None = None) -> str:
    """A CSV document (``\\n`` line ends, quoted only where a cell needs it) of ``rows``
    under ``header``, each cell by :func:`csv_cell`."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow([csv_cell(v, float_format) for v in row])
    return buf.getvalue()


def json_safe(obj):
    """``obj`` with every non-finite float made None (JSON has no NaN or infinity)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def json_text(doc, allow_nan: bool = True) -> str:
    """``doc`` as indented JSON text ending in a newline."""
    return json.dumps(doc, indent=2, allow_nan=allow_nan) + "\n"


def versions(*extra: str) -> dict[str, str]:
    """Python's version and those of the packages a result depends on (and of ``extra`` ones)."""
    out = {"python": platform.python_version()}
    for pkg in ("afc-mujoco", "mujoco", "dm-control", "rerun-sdk", "numpy", "scipy", *extra):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out
