"""A run's outputs: every file is built once the simulation has finished, written
into a private staging folder, and the folder is put in place as a whole
(:class:`afc_mujoco.staging.StagedFolder`): a failed or interrupted command
leaves the previous folder as it was, a re-run replaces it, old and new files
never mix.  A run that diverged is listed with its error in ``metrics.json``
and ``manifest.json``; the complete runs are written as usual.

Files in the output folder (default ``runs/<scenario name>/``):

``metrics.json``      per run: controller kind and metrics; the unit of every
                      metric (``units``); reductions against passive / pid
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
import platform
import sys
from pathlib import Path

import numpy as np

from . import metrics as _metrics
from .fileio import versions
from .rig.contract import TRACE_COLUMNS
from .scenario import scenario_hash
from .staging import StagedFolder

__all__ = ["write_outputs", "manifest", "metrics_document", "timeseries_table"]


def manifest(result) -> dict:
    """manifest.json: versions, scenario hash, seed, wall times and the validated scenario."""
    sc = result.scenario
    failed = getattr(result, "failed", {})
    doc = {
        "scenario": sc.name,
        "scenario_file": sc.source,
        "scenario_sha256": scenario_hash(sc),
        "seed": sc.seed,
        "versions": versions(),
        "platform": platform.platform(),
        "argv": sys.argv,
        "wall_time_s": round(result.wall_time, 4),
        "runs": {k: {"controller": r.controller, "wall_time_s": round(r.wall_time, 4)}
                 for k, r in result.runs.items()},
        "validated_scenario": sc.model_dump(mode="json"),
        # What the file and --set gave, without the defaults: reproduces the run
        # under a later version whose defaults moved.
        "scenario_as_set": sc.model_dump(mode="json", exclude_unset=True),
    }
    if failed:
        doc["runs"] = _in_scenario_order(sc, {**doc["runs"], **failed})
        doc["failed_runs"] = list(failed)
    return doc


def _in_scenario_order(sc, runs: dict) -> dict:
    return {k: runs[k] for k in sc.run_names() if k in runs}


def metrics_document(result) -> dict:
    by_run = {k: r.metrics for k, r in result.runs.items()}
    kinds = {k: r.controller for k, r in result.runs.items()}
    doc = {"scenario": result.scenario.name,
           "runs": {k: {"controller": r.controller, "metrics": r.metrics} for k, r in result.runs.items()},
           "reductions": {}}
    doc["units"] = {k: _metrics.metric_unit(k) for r in result.runs.values() for k in r.metrics}
    failed = getattr(result, "failed", {})
    if failed:   # a diverged run: its kind and error where its metrics would be
        doc["runs"] = _in_scenario_order(result.scenario, {**doc["runs"], **failed})
    for base in ("passive", "pid"):
        name = _metrics.find_baseline(base, list(by_run), kinds)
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


def _parquet(cols, names, values) -> bytes:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise RuntimeError("timeseries = \"parquet\" needs pyarrow: pip install 'afc-mujoco[parquet]'") from None
    buf = pa.BufferOutputStream()
    pq.write_table(pa.table({"run": names, **{c: values[:, j] for j, c in enumerate(cols)}}), buf)
    return buf.getvalue().to_pybytes()


def write_outputs(result, out_dir: Path, record: bool = True, models: dict | None = None) -> list[Path]:
    """Write every output of a finished :class:`~afc_mujoco.simulation.Result` into ``out_dir``,
    which is replaced as a whole once every file is complete.  Raises
    :class:`~afc_mujoco.staging.OutputError` (one line naming the path) when a file
    cannot be written; ``out_dir`` is then as it was."""
    sc = result.scenario
    with StagedFolder(out_dir) as stage:
        written = []

        def put(name, data):
            written.append(stage.write(name, data))

        put("metrics.json", json.dumps(metrics_document(result), indent=2) + "\n")
        cols, names, values = timeseries_table(result)
        if sc.output.timeseries == "parquet":
            put("timeseries.parquet", _parquet(cols, names, values))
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
            from .report_shaping import shaping_files
            for name, data in shaping_files(result).items():   # vibration.json, psd.png, mass_estimate.png
                put(name, data)
        if record and sc.output.record:
            from .recording import write_recording
            from .staging import OutputError
            models = models or {k: r.model for k, r in result.runs.items()}
            try:
                write_recording(stage.target("recording.rrd"), sc.name, result.runs, models,
                                recording_id=f"{sc.name}-{scenario_hash(sc)[:16]}")
            except OSError as exc:
                raise OutputError(exc.errno, f"cannot write {stage.out / 'recording.rrd'}: "
                                             f"{exc.strerror or exc}") from None
            written.append(stage.out / "recording.rrd")
        put("manifest.json", json.dumps(manifest(result), indent=2) + "\n")
    return [Path(out_dir) / p.name for p in written]
