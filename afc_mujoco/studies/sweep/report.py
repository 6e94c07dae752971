"""A finished sweep's outputs: results.csv/.parquet, summary.md, the plots and manifest.json.

Every file but ``manifest.json`` depends only on the cases' results, sorted by
case index, so it is byte-identical whatever the executor.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from ...fileio import csv_cell, csv_text, png_bytes, pyplot
from ...staging import write_folder
from ...metrics import CHANGE_CONVENTION, METRIC_KEYS, TABLE_METRICS, change_column, change_pct, find_baseline, metric_unit
from ..common import manifest_base
from .run import RunRecord, SweepResult

__all__ = ["HEADLINE_METRICS", "results_table", "results_csv", "results_parquet", "summary_markdown",
           "manifest", "write_sweep_outputs"]

#: Metrics whose % change vs passive and vs pid gets a column (negative = better: metrics.CHANGE_CONVENTION).
HEADLINE_METRICS = ("body_disp_rms", "body_acc_rms", "body_acc_wk_rms", "susp_defl_rms",
                    "tyre_defl_rms", "dynamic_tyre_load_ratio")
BASELINES = ("passive", "pid")
_UNITS = {**TABLE_METRICS, "body_acc_wk_rms": "m/s²", "f_act_rms": "N", "f_act_peak": "N", "lift_off_time": "s"}


def axis_label(key: str, unit: str | None) -> str:
    """``key [unit]``; ``[-]`` for a unit-less quantity, no brackets when the unit is unknown."""
    return f"{key} [{unit}]" if unit else key


def key_unit(sweep, key: str) -> str | None:
    """Unit of a swept scenario key (``rig.sprung_mass``: kg), read from the
    ``[...]`` of its field's description in the validated base scenario
    (controllers addressed by run name -- name, else kind -- or index); None where none is given."""
    from ...scenario import parse_scenario
    try:
        node = parse_scenario(sweep.base_raw, base_dir=sweep.scenario_path.parent)
        parts = key.split(".")
        for part in parts[:-1]:
            if isinstance(node, (list, tuple)):
                node = node[int(part)] if part.isdigit() else \
                    next(c for c in node if (getattr(c, "name", None) or getattr(c, "kind", None)) == part)
            else:
                node = getattr(node, part)
        field = type(node).model_fields[parts[-1]]
    except Exception:    # a key the schema cannot resolve statically: no unit, still a label
        return None
    found = re.findall(r"\[([^\]]+)\]", field.description or "")
    return found[-1] if found else None

def results_table(result: SweepResult) -> tuple[list[str], list[list]]:
    """(columns, rows) of results.csv: one row per case x run, in case order."""
    sw = result.sweep
    baselines = [b for b in BASELINES if find_baseline(b, sw.run_names, sw.run_kinds)]
    # METRIC_KEYS, then any others a run reports (e.g. force tracking of a strut), first seen first
    metric_keys = list(METRIC_KEYS)
    for cr in result.cases:
        for r in cr.runs:
            metric_keys += [k for k in (r.metrics or {}) if k not in metric_keys]
    cols = (["case", "seed"] + sw.keys + ["run", "controller"] + metric_keys
            + [change_column(k, b) for b in baselines for k in HEADLINE_METRICS] + ["error"])
    cases = {c.index: c for c in sw.cases}
    rows = []
    for cr in result.cases:
        values = [cases[cr.index].values[k] for k in sw.keys]
        recs = cr.runs or [RunRecord(n, sw.run_kinds.get(n, ""), None, None) for n in sw.run_names]
        names = [r.name for r in recs]
        kinds = {r.name: r.controller for r in recs}
        by_name = {r.name: r for r in recs}
        for r in recs:
            row = [cr.index, cr.seed, *values, r.name, r.controller]
            row += [(r.metrics or {}).get(k) for k in metric_keys]
            for b in baselines:
                bn = find_baseline(b, names, kinds)
                bm = by_name[bn].metrics if bn else None
                for k in HEADLINE_METRICS:
                    row.append(change_pct((r.metrics or {}).get(k), (bm or {}).get(k)))
            row.append(cr.error or r.error)
            rows.append(row)
    return cols, rows


def results_csv(cols, rows) -> str:
    """results.csv: floats by ``repr`` (bit for bit), failed values empty."""
    return csv_text(cols, rows)


def results_parquet(cols, rows) -> bytes:
    """Parquet bytes of the table."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    arrays = {}
    for j, c in enumerate(cols):
        col = [row[j] for row in rows]
        vals = [v for v in col if v is not None]
        if c in ("run", "controller", "error"):
            typ = pa.string()
        elif all(isinstance(v, bool) for v in vals) and vals:
            typ = pa.bool_()
        elif all(isinstance(v, int) and not isinstance(v, bool) for v in vals) and vals:
            typ = pa.int64()
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            typ, col = pa.float64(), [None if v is None else float(v) for v in col]
        else:
            typ, col = pa.string(), [None if v is None else csv_cell(v) for v in col]
        arrays[c] = pa.array(col, type=typ)
    buf = pa.BufferOutputStream()
    pq.write_table(pa.table(arrays), buf)
    return buf.getvalue().to_pybytes()


def _stat(xs: list[float], fmt: str) -> str:
    xs = [x for x in xs if x is not None and math.isfinite(x)]
    if not xs:
        return "n/a"
    if len(xs) == 1:
        return format(xs[0], fmt)
    return f"{format(sum(xs) / len(xs), fmt)} [{format(min(xs), fmt)}, {format(max(xs), fmt)}]"


def summary_markdown(result: SweepResult, cols, rows) -> str:
    """summary.md: per grid point and run, mean [min, max] over the Monte Carlo samples."""
    sw, spec = result.sweep, result.sweep.spec
    ix = {c: j for j, c in enumerate(cols)}
    n_failed = sum(1 for r in rows if r[ix["error"]])
    lines = [f"# Sweep `{spec.name}`", ""]
    if spec.description:
        lines += [spec.description, ""]
    lines += [f"- scenario: `{sw.scenario_path.name}`; root seed {spec.seed} (seeds by {spec.seed_by})",
              f"- {len(sw.cases)} cases x {len(sw.run_names)} runs; {n_failed} failed run(s)",
              f"- grid: {', '.join(f'`{k}`' for k in spec.grid) or 'none'}; Monte Carlo: "
              + (f"{spec.monte_carlo.n} samples of {', '.join(f'`{k}`' for k in spec.monte_carlo.dists)}"
                 if spec.monte_carlo else "none"),
              f"- changes: {CHANGE_CONVENTION}", ""]
    shown = ["body_acc_rms", "body_disp_rms", "susp_defl_rms", "tyre_defl_rms", "dynamic_tyre_load_ratio"]
    reds = [c for c in (change_column("body_acc_rms", b) for b in BASELINES) if c in ix]
    head = list(spec.grid) + ["run", "n ok", "failed"] + [f"{k} [{_UNITS.get(k, '-')}]" for k in shown] + \
        [c.replace("body_acc_rms_change_vs_", "body acc change vs ").replace("_pct", " [%]") for c in reds]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    groups: dict[tuple, list] = {}
    for r in rows:
        groups.setdefault((tuple(csv_cell(r[ix[k]]) for k in spec.grid), r[ix["run"]]), []).append(r)
    order = {n: i for i, n in enumerate(sw.run_names)}
    for (gv, run), rs in sorted(groups.items(), key=lambda kv: (min(r[0] for r in kv[1]), order.get(kv[0][1], 99))):
        ok = [r for r in rs if not r[ix["error"]]]
        cells = list(gv) + [run, str(len(ok)), str(len(rs) - len(ok))]
        cells += [_stat([r[ix[k]] for r in ok], ".4g") for k in shown]
        cells += [_stat([r[ix[c]] for r in ok], "+.1f") for c in reds]
        lines.append("| " + " | ".join(cells) + " |")
    failed = [r for r in rows if r[ix["error"]]]
    if failed:
        lines += ["", f"## Failed runs ({len(failed)})", "", "| case | " + " | ".join(sw.keys) + " | run | error |",
                  "|" + "---|" * (len(sw.keys) + 3)]
        for r in failed[:50]:
            err = r[ix["error"]]
            err = err if len(err) <= 160 else err[:157] + "..."
            lines.append(f"| {r[0]} | " + " | ".join(csv_cell(r[ix[k]]) for k in sw.keys)
                         + f" | {r[ix['run']]} | {err.replace('|', '/')} |")
        if len(failed) > 50:
            lines.append(f"| ... | {len(failed) - 50} more in results.csv |")
    return "\n".join(lines) + "\n"


def _plot(result: SweepResult, cols, rows, ycol: str, ylabel: str, runs: list[str], log_y) -> bytes:
    """PNG bytes: ``ycol`` against the plot key, one colour per run (the same in
    every plot), failed runs as crosses of that colour along the bottom."""
    plt = pyplot()
    from matplotlib.transforms import blended_transform_factory

    sw = result.sweep
    xkey = sw.plot_x
    ix = {c: j for j, c in enumerate(cols)}
    xs_all = [r[ix[xkey]] for r in rows]
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in xs_all)
    cats = sorted({csv_cell(v) for v in xs_all}) if not numeric else []
    xpos = (lambda v: float(v)) if numeric else (lambda v: float(cats.index(csv_cell(v))))
    fig, ax = plt.subplots(figsize=(8, 5))
    ys_pos = []
    scatter = xkey not in sw.spec.grid     # a Monte Carlo key: a cloud, no line
    from ...palette import mpl_colours
    colour = mpl_colours(sw.run_names)   # each run's colour in its run's figures and recording
    for i, run in enumerate(runs):
        rs = [r for r in rows if r[ix["run"]] == run]
        pts = sorted((xpos(r[ix[xkey]]), r[ix[ycol]]) for r in rs if not r[ix["error"]] and r[ix[ycol]] is not None)
        if pts:
            x, y = map(np.asarray, zip(*pts))
            ys_pos += [v for v in y if v > 0]
            ux = np.unique(x)
            if scatter:
                ax.plot(x, y, "o", ms=4, alpha=0.7, color=colour[run], label=run)
            elif len(ux) < len(x):  # repeated x (Monte Carlo or another key): points + the mean per x
                ax.plot(ux, [y[x == u].mean() for u in ux], "-o", ms=3.5, lw=1.4, color=colour[run],
                        label=f"{run} (mean)")   # the marker: a mean at one x alone is still seen
                ax.plot(x, y, ".", ms=4, alpha=0.4, color=colour[run])
            else:
                ax.plot(x, y, "-o", ms=3.5, lw=1.4, color=colour[run], label=run)
        bad = [xpos(r[ix[xkey]]) for r in rs if r[ix["error"]]]
        if bad:
            tr = blended_transform_factory(ax.transData, ax.transAxes)
            ax.plot(bad, [0.02 + 0.03 * i] * len(bad), "x", color=colour[run], ms=7, mew=1.8,
                    transform=tr, label=f"{run}: failed")
    if log_y is True or (log_y == "auto" and ys_pos and max(ys_pos) > 30 * min(ys_pos)):
        ax.set_yscale("log")
    for j, xm in enumerate(sw.spec.plot.x_marks if numeric else []):
        ax.axvline(xm, color="0.4", ls="--", lw=1.0, label=(sw.spec.plot.x_marks_label or None) if j == 0 else None)
    if not numeric:
        ax.set_xticks(range(len(cats)), cats)
    ax.set_xlabel(axis_label(xkey, key_unit(sw, xkey)))
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3, which="both")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc="best")
    ax.set_title(f"{sw.spec.name}: {ylabel}", fontsize=10)
    fig.tight_layout()
    return png_bytes(fig)


def manifest(result: SweepResult, files: list[str]) -> dict:
    """manifest.json: versions, sweep hash, root seed, executor, wall times of every case, and each
    case's compiled rig values (``rig``, SI, :func:`afc_mujoco.build.rig_params`; units ``rig_units``)."""
    from ...build import rig_params_of_raw, rig_units
    sw = result.sweep
    base = sw.scenario_path.parent.resolve()
    rigs = {c.index: rig_params_of_raw(c.raw, base) for c in sw.cases}
    return {"command": "sweep", "sweep": sw.spec.name, "sweep_file": sw.source, "sweep_sha256": sw.sha256,
            "scenario_file": str(sw.scenario_path), "root_seed": sw.spec.seed, "seed_by": sw.spec.seed_by,
            "executor": result.executor, "wall_time_s": round(result.wall_time, 4),
            "n_cases": len(sw.cases), **manifest_base("pydantic", "pyarrow", "dask", "distributed"),
            "files": files, "validated_sweep": sw.spec.model_dump(mode="json"),
            "rig_units": rig_units({k: 0 for v in rigs.values() if v for k in v}),
            "cases": [{"case": c.index, "seed": c.seed, "wall_time_s": round(c.wall_time, 4),
                       "cpu_time_s": round(c.cpu_time, 4), "worker": c.worker, "rig": rigs.get(c.index)}
                      for c in result.cases]}


def write_sweep_outputs(result: SweepResult, out_dir: str | Path) -> list[Path]:
    """Write every output of a finished sweep: all contents are built first, then the folder
    is put in place whole (:func:`afc_mujoco.staging.write_folder`)."""
    sw, plot = result.sweep, result.sweep.spec.plot
    cols, rows = results_table(result)
    files: dict[str, bytes | str] = {"results.csv": results_csv(cols, rows)}
    files["results.parquet"] = results_parquet(cols, rows)
    files["summary.md"] = summary_markdown(result, cols, rows)
    m = plot.metric
    files[f"{m}.png"] = _plot(result, cols, rows, m, axis_label(m, metric_unit(m) or _UNITS.get(m, "-")),
                              sw.run_names, plot.log_y)
    red = change_column(m, "passive")
    if red in cols and m in HEADLINE_METRICS:
        others = [n for n in sw.run_names if n != find_baseline("passive", sw.run_names, sw.run_kinds)]
        files[red.removesuffix("_pct") + ".png"] = _plot(result, cols, rows, red, f"{m} change vs passive [%] (negative = better)",
                                                        others, False)
    files["manifest.json"] = json.dumps(manifest(result, sorted(files)), indent=2) + "\n"
    return write_folder(out_dir, files, "sweep")
