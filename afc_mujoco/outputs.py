"""A run's outputs: every file is built once the simulation has finished, written
into a private staging folder, and the folder is put in place as a whole
(:class:`afc_mujoco.staging.StagedFolder`): a failed or interrupted command
leaves the previous folder as it was, a re-run replaces it, old and new files
never mix.  A run that diverged is listed with its error in ``metrics.json``
and ``manifest.json``; the complete runs are written as usual.

Files in the output folder (default ``runs/<scenario name>/``):

``metrics.json``      per run: controller kind and metrics; the unit of every
                      metric (``units``); changes against passive / pid
                      (``changes``: %, negative = better)
``timeseries.csv``    long format: a ``run`` column, then t, z_r, z_s, z_u,
                      body_acc, susp_defl, tyre_defl, tyre_force, f_act, f_cmd
                      and any controller signals (``.parquet`` as an option);
                      a half car's columns are ``halfcar.contract.TRACE_COLUMNS``
``comparison.md/.csv`` the comparison table (scenarios with several runs)
``responses.png``     the seed's four responses, one line per run
``force_tracking.png`` desired vs actual strut force of every active run
``psd.png``, ``vibration.json`` suspension PSD and band RMS at the modes (input-shaping runs)
``mass_estimate.png`` the estimated mass of runs that learn it
``learning.png``      learning signals and learned parameters of the intelligent runs
``recording.rrd``     the rerun recording with its default blueprint
``manifest.json``     versions, scenario hash, seed, wall time; ``rig_kind``, the
                      compiled rig's values (``rig``, SI, units ``rig_units``); a
                      half car's road timing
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

__all__ = ["write_outputs", "manifest", "metrics_document", "timeseries_table", "timeseries_csv", "trace_columns",
           "half_car_manifest"]


def manifest(result) -> dict:
    """manifest.json: versions, scenario hash, seed, wall times and the validated scenario."""
    sc = result.scenario
    failed = getattr(result, "failed", {})
    doc = {
        "command": "run",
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
    if sc.rig.half_car and result.runs:
        doc.update(half_car_manifest(result))
    else:
        record, own = _rig_values(result)
        doc.update(record)
        for k, values in own.items():
            doc["runs"][k]["rig"] = values
    if failed:
        doc["runs"] = _in_scenario_order(sc, {**doc["runs"], **failed})
        doc["failed_runs"] = list(failed)
    return doc


def _rig_values(result) -> tuple[dict, dict]:
    """(``rig_kind``, ``rig`` -- the compiled rig's values, :func:`afc_mujoco.build.rig_params`: SI,
    by name -- and ``rig_units``: once for the folder, the first complete run's; {run: its values}
    of the runs whose compiled rig differs from it (none today: every run compiles the scenario's
    rig), recorded under ``runs``).  A payload fault adds its mass during the run (``[[faults]]``)."""
    from .build import rig_params, rig_record
    sc = result.scenario
    rigs = {k: dict(r.rig) for k, r in result.runs.items() if isinstance(getattr(r, "rig", None), dict)}
    values = next(iter(rigs.values())) if rigs else rig_params(sc)
    return rig_record(values, sc.rig.kind), {k: v for k, v in rigs.items() if v != values}


def half_car_manifest(result) -> dict:
    """A half car's ``rig_kind``, its simulated parameters under the names of
    ``HalfCarParams.as_dict()`` (SI: kg, kg m^2, m, N/m, N s/m, m/s^2; every run
    simulates the same rig, the first complete run's values), their units, and the
    road timing: forward speed [m/s], wheelbase a + b [m] and the rear road's delay
    (a + b) / speed [s]."""
    from .halfcar.contract import HalfCarParams
    from .halfcar.simulate import wheelbase_delay
    from .build import rig_record
    sc = result.scenario
    rig = next(iter(result.runs.values())).rig
    params = HalfCarParams(**rig)
    return {**rig_record(rig, "half_car"),
            "road_timing": {"forward_speed_m_s": sc.rig.forward_speed(sc.road), "wheelbase_m": params.wheelbase,
                            "wheelbase_delay_s": wheelbase_delay(sc, params)}}


def trace_columns(result) -> tuple[str, ...]:
    """The physical columns of the result's timeseries: the quarter car's or the half car's."""
    if result.scenario.rig.half_car:
        from .halfcar.contract import TRACE_COLUMNS as HALF_CAR_COLUMNS
        return HALF_CAR_COLUMNS
    return TRACE_COLUMNS


def _in_scenario_order(sc, runs: dict) -> dict:
    return {k: runs[k] for k in sc.run_names() if k in runs}


def metrics_document(result) -> dict:
    by_run = {k: r.metrics for k, r in result.runs.items()}
    kinds = {k: r.controller for k, r in result.runs.items()}
    doc = {"scenario": result.scenario.name,
           "runs": {k: {"controller": r.controller, "metrics": r.metrics} for k, r in result.runs.items()},
           "changes": {}}
    if result.scenario.rig.half_car:
        doc["rig_kind"] = "half_car"
    doc["units"] = {k: _metrics.metric_unit(k) for r in result.runs.values() for k in r.metrics}
    failed = getattr(result, "failed", {})
    if failed:   # a diverged run: its kind and error where its metrics would be
        doc["runs"] = _in_scenario_order(result.scenario, {**doc["runs"], **failed})
    for base in ("passive", "pid"):
        name = _metrics.find_baseline(base, list(by_run), kinds)
        if name is not None and len(by_run) > 1:
            doc["changes"][f"vs_{base}"] = {"baseline": name, "convention": _metrics.CHANGE_CONVENTION,
                                            "change_pct": _metrics.changes(by_run, name)}
    return doc


def timeseries_table(result, every: int = 1) -> tuple[list[str], list[str], np.ndarray]:
    """(columns, run column, values) of the long-format timeseries; ``every``: each run's every
    n-th row only (rows 0, n, 2n, ...: ``[output] trace_every``)."""
    trace = trace_columns(result)
    extras = []
    for r in result.runs.values():
        extras += [c for c in r.timeseries if c not in trace and c not in extras]
    cols = list(trace) + extras
    blocks, names = [], []
    for name, r in result.runs.items():
        n = len(range(0, len(r.timeseries["t"]), every))
        block = np.full((n, len(cols)), np.nan)
        for j, c in enumerate(cols):
            if c in r.timeseries:
                block[:, j] = r.timeseries[c][::every]
        blocks.append(block)
        names += [name] * n
    return cols, names, np.vstack(blocks)


def _arrow_table(cols, names, values):
    """The long-format table as Arrow columns (NaN -- a run without that column -- as null)."""
    import pyarrow as pa
    by_column = np.ascontiguousarray(values.T)
    return pa.table([pa.array(names, type=pa.string())]
                    + [pa.array(by_column[j], from_pandas=True) for j in range(len(cols))], names=["run", *cols])


def timeseries_csv(cols, names, values) -> bytes:
    """timeseries.csv: a header line, then a row per run and sample, written by Arrow's columnar CSV
    writer (~10x Python's formatting).  Every float is its shortest round-trip form (``0.1``,
    ``1e-05`` written ``0.00001``, ``2.5e-07`` written ``2.5e-7``), so the file reads back bit for
    bit; a cell a run has no value in (another run's signal) is empty; ``\n`` line ends, no quotes
    (run names are ``[A-Za-z0-9_.-]``)."""
    import io
    import pyarrow.csv as pacsv
    buf = io.BytesIO()
    buf.write(("run," + ",".join(cols) + "\n").encode())
    pacsv.write_csv(_arrow_table(cols, names, values), buf,
                    pacsv.WriteOptions(include_header=False, quoting_style="none"))
    return buf.getvalue()


def _parquet(cols, names, values) -> bytes:
    import pyarrow as pa
    import pyarrow.parquet as pq
    buf = pa.BufferOutputStream()
    pq.write_table(pa.table({"run": names, **{c: values[:, j] for j, c in enumerate(cols)}}), buf)
    return buf.getvalue().to_pybytes()


def _figures(result) -> dict[str, bytes]:
    """Every figure file of a run folder, in order: responses.png, force_tracking.png, learning.png,
    then the input-shaping files (vibration.json, psd.png, mass_estimate.png) where they apply."""
    from .report import force_tracking_figure, responses_figure
    from .report_intelligent import signals_figure
    from .report_shaping import shaping_files
    files = {"responses.png": responses_figure(result)}
    for name, png in (("force_tracking.png", force_tracking_figure(result)), ("learning.png", signals_figure(result))):
        if png is not None:
            files[name] = png
    files.update(shaping_files(result))
    return files


def write_outputs(result, out_dir: Path, record: bool = True, models: dict | None = None) -> list[Path]:
    """Write every output of a finished :class:`~afc_mujoco.simulation.Result` into ``out_dir``,
    which is replaced as a whole once every file is complete.  Raises
    :class:`~afc_mujoco.staging.OutputError` (one line naming the path) when a file
    cannot be written; ``out_dir`` is then as it was."""
    sc = result.scenario
    cols, names, values = timeseries_table(result, sc.output.trace_every)
    # The timeseries is formatted on another thread while the figures are drawn on this one (Arrow's
    # writers release the GIL; matplotlib stays on one thread): the same bytes, the files in order.
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(1, thread_name_prefix="afc-mujoco-timeseries") as pool:
        table = pool.submit(_parquet if sc.output.timeseries == "parquet" else timeseries_csv, cols, names, values)
        figures = _figures(result) if sc.output.figures else {}
        table_bytes = table.result()
    with StagedFolder(out_dir) as stage:
        written = []

        def put(name, data):
            written.append(stage.write(name, data))

        put("metrics.json", json.dumps(metrics_document(result), indent=2) + "\n")
        put(f"timeseries.{sc.output.timeseries}", table_bytes)
        if result.comparison is not None:
            md, csv = result.comparison
            put("comparison.md", md)
            put("comparison.csv", csv)
        for name, data in figures.items():
            put(name, data)
        if record and sc.output.record:
            from .recording import write_recording
            from .staging import OutputError
            models = models or {k: r.model for k, r in result.runs.items()}
            speed = sc.rig.forward_speed(sc.road) if sc.rig.half_car else None
            try:
                write_recording(stage.target("recording.rrd"), sc.name, result.runs, models,
                                recording_id=f"{sc.name}-{scenario_hash(sc)[:16]}", speed=speed)
            except OSError as exc:
                raise OutputError(exc.errno, f"cannot write {stage.out / 'recording.rrd'}: "
                                             f"{exc.strerror or exc}") from None
            written.append(stage.out / "recording.rrd")
        put("manifest.json", json.dumps(manifest(result), indent=2) + "\n")
    return [Path(out_dir) / p.name for p in written]
