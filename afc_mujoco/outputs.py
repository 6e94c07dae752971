"""Writing a run's outputs atomically: every file goes to ``<name>.tmp`` first and
is renamed only when complete, and nothing is written before the simulation has
finished, so a failed or interrupted run leaves no half-written file.

Files in the output folder (default ``runs/<scenario name>/``):

``metrics.json``      per run: controller kind and metrics; reductions against
                      passive / pid when present
``timeseries.csv``    long format: a ``run`` column, then t, z_r, z_s, z_u,
                      body_acc, susp_defl, tyre_defl, tyre_force, f_act, f_cmd
                      and any controller signals (``.parquet`` as an option)
``comparison.md/.csv`` the comparison table (scenarios with several runs)
``responses.png``     the seed's four responses, one line per run
``force_tracking.png`` desired vs actual strut force of every active run
``psd.png``, ``vibration.json`` suspension PSD and band RMS at the modes (input-shaping runs)
``mass_estimate.png`` the estimated mass of runs that learn it
``learning.png``      learning signals and learned parameters of the intelligent runs
``recording.rrd``     the rerun recording with its default blueprint
``manifest.json``     versions, scenario hash, seed, wall time
"""

from __future__ import annotations

import json
import os
import platform
import sys
from importlib import metadata
from pathlib import Path

import numpy as np

from . import metrics as _metrics
from .scenario import scenario_hash
from .task import TRACE_COLUMNS

__all__ = ["write_outputs", "atomic_write", "manifest", "versions"]


def atomic_write(path: Path, data: bytes | str) -> None:
    """Write ``data`` to ``path`` via a temporary file and a rename."""
    tmp = path.with_name(path.name + ".tmp")
    mode = "wb" if isinstance(data, bytes) else "w"
    try:
        with open(tmp, mode, **({} if isinstance(data, bytes) else {"encoding": "utf-8", "newline": ""})) as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:  # interrupted (Ctrl-C, SIGTERM) or failed: leave no half file
        tmp.unlink(missing_ok=True)
        raise


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("afc-mujoco", "mujoco", "dm-control", "rerun-sdk", "numpy", "scipy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def manifest(result) -> dict:
    sc = result.scenario
    return {
        "scenario": sc.name,
        "scenario_file": sc._source,
        "scenario_sha256": scenario_hash(sc),
        "seed": sc.seed,
        "versions": versions(),
        "platform": platform.platform(),
        "argv": sys.argv,
        "wall_time_s": round(result.wall_time, 4),
        "runs": {k: {"controller": r.controller, "wall_time_s": round(r.wall_time, 4)}
                 for k, r in result.runs.items()},
        "validated_scenario": sc.model_dump(mode="json"),
    }


def metrics_document(result) -> dict:
    by_run = {k: r.metrics for k, r in result.runs.items()}
    kinds = {k: r.controller for k, r in result.runs.items()}
    doc = {"scenario": result.scenario.name,
           "runs": {k: {"controller": r.controller, "metrics": r.metrics} for k, r in result.runs.items()},
           "reductions": {}}
    for base in ("passive", "pid"):
        name = _metrics._find_baseline(base, list(by_run), kinds)
        if name is not None and len(by_run) > 1:
            doc["reductions"][f"vs_{base}"] = {"baseline": name, "percent": _metrics.reductions(by_run, name)}
    return doc


def timeseries_table(result) -> tuple[list[str], list[str], np.ndarray]:
    """(columns, run column, values) of the long-format timeseries."""
    extras = []
    for r in result.runs.values():
        extras += [c for c in r.timeseries if c not in TRACE_COLUMNS and c not in extras]
    cols = list(TRACE_COLUMNS) + extras
    blocks, names = [], []
    for name, r in result.runs.items():
        n = len(r.timeseries["t"])
        block = np.full((n, len(cols)), np.nan)
        for j, c in enumerate(cols):
            if c in r.timeseries:
                block[:, j] = r.timeseries[c]
        blocks.append(block)
        names += [name] * n
    return cols, names, np.vstack(blocks)


def _csv(cols, names, values) -> str:
    lines = ["run," + ",".join(cols)]
    fmt = ",".join(["%.12g"] * len(cols))
    for name, row in zip(names, values):
        lines.append(name + "," + (fmt % tuple(row)).replace("nan", ""))
    return "\n".join(lines) + "\n"


def _parquet(path: Path, cols, names, values) -> None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise RuntimeError("timeseries = \"parquet\" needs pyarrow: pip install 'afc-mujoco[parquet]'") from None
    table = pa.table({"run": names, **{c: values[:, j] for j, c in enumerate(cols)}})
    tmp = path.with_name(path.name + ".tmp")
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_outputs(result, out_dir: Path, record: bool = True, models: dict | None = None) -> list[Path]:
    """Write every output of a finished :class:`~afc_mujoco.simulation.Result`."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    sc = result.scenario
    written = []

    def put(name, data):
        atomic_write(out_dir / name, data)
        written.append(out_dir / name)

    put("metrics.json", json.dumps(metrics_document(result), indent=2) + "\n")
    cols, names, values = timeseries_table(result)
    if sc.output.timeseries == "parquet":
        _parquet(out_dir / "timeseries.parquet", cols, names, values)
        written.append(out_dir / "timeseries.parquet")
    else:
        put("timeseries.csv", _csv(cols, names, values))
    if result.comparison is not None:
        md, csv = result.comparison
        put("comparison.md", md)
        put("comparison.csv", csv)
    if sc.output.figures:
        from .report import force_tracking_figure, responses_figure
        put("responses.png", responses_figure(result))
        png = force_tracking_figure(result)
        if png is not None:
            put("force_tracking.png", png)
        from .report_intelligent import signals_figure
        png = signals_figure(result)
        if png is not None:
            put("learning.png", png)
        from .report_shaping import write_shaping_outputs
        written += write_shaping_outputs(result, out_dir)   # psd.png, vibration.json, mass_estimate.png
    if record and sc.output.record:
        from .recording import write_recording
        models = models or {k: r.model for k, r in result.runs.items()}
        written.append(write_recording(out_dir / "recording.rrd", sc.name, result.runs, models,
                                       recording_id=f"{sc.name}-{scenario_hash(sc)[:16]}"))
    put("manifest.json", json.dumps(manifest(result), indent=2) + "\n")
    return written
