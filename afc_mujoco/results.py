"""Results as data: a run, response, sweep or league folder read back, and data frames of a result.

``load_run(folder)`` rebuilds the :class:`~afc_mujoco.simulation.Result` that
:func:`~afc_mujoco.simulate` returned when the folder was written, from the files only (no
MuJoCo import, no compile: a headline folder in about 0.2 s): the
scenario (from the manifest, checked by the schema: the run that wrote the folder validated it),
every run's metrics (``metrics.json``, exact:
JSON floats read back bit for bit), timeseries (``timeseries.parquet`` and
``timeseries.csv`` exact: the CSV holds every float's shortest round-trip form), rig values
(the manifest's ``rig``, or a run's own under ``runs``; a folder written before manifests
recorded them compiles the rig on the first access of ``RunResult.rig``), the compiled model
(``RunResult.model``: compiled on its first access, then kept), the failed runs and the
comparison table (``comparison.md/.csv`` as written).

``load_response(folder)`` reads an ``afc-mujoco response`` folder as python-control
``FrequencyResponseData`` by run and quantity (``control.bode_plot`` takes them);
``load_study(folder)`` a sweep's ``results.csv`` or a league's ``league.csv`` as columns
(:class:`Study`, ``Study.to_dataframe()``).  Wall times are the manifest's (rounded to 0.1 ms).  A folder written with
``[output] trace_every = n`` reads back its every n-th row (the metrics are of every row).  A half
car's folder (``rig_kind = "half_car"``) reads back the same way, with the half
car's columns (``halfcar.contract.TRACE_COLUMNS``), rig values
(``HalfCarParams.as_dict()``) and comparison table.

The scenario: the file named in the manifest when it still validates to the
recorded scenario hash (so it is the same scenario, unset defaults
included); else the manifest's ``scenario_as_set`` (the keys as given) when
present; else its ``validated_scenario`` (every key, defaults written out).

A folder that is not a complete run folder raises :class:`RunFolderError`, one line naming
the file and what is wrong: a folder of another command (its manifest says which: "this is a
sweep folder ..., not a run folder; ... (read it with afc_mujoco.results.load_study)"), an empty folder, a file that is not UTF-8 or not the JSON
object expected, a metrics.json whose runs, scenario or controllers are not the manifest's, a
timeseries with a ragged or truncated line (its line number), a field that is no number, a
missing column or fewer rows than the scenario's duration gives.

``run_dataframe`` / ``result_dataframe`` (also ``RunResult.to_dataframe`` and
``Result.to_dataframe``) need pandas, the optional extra ``pandas``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .rig.contract import TRACE_COLUMNS
from .staging import manifest_command

__all__ = ["load_run", "load_response", "load_study", "Study", "run_dataframe", "result_dataframe",
           "RunFolderError"]


class RunFolderError(ValueError):
    """A folder that is not a complete run folder; the message names the file."""


def _pandas():
    try:
        import pandas
    except ImportError:
        raise ImportError("to_dataframe needs pandas: pip install 'afc-mujoco[pandas]'") from None
    return pandas


def _read_json(path: Path) -> dict:
    if not path.is_file():
        raise RunFolderError(f"{path}: missing (not a run folder written by afc-mujoco run)")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise RunFolderError(f"{path}: not UTF-8 text (byte {exc.start}); not a file afc-mujoco wrote") from None
    except (OSError, ValueError) as exc:
        raise RunFolderError(f"{path}: cannot read: {' '.join(str(exc).split())}") from None
    if not isinstance(doc, dict):
        raise RunFolderError(f"{path}: a JSON {_json_kind(doc)}, not the object afc-mujoco run writes")
    return doc


def _json_kind(doc) -> str:
    return {list: "array", str: "string", bool: "boolean", type(None): "null"}.get(type(doc), "number")


#: The reader of another command's folder, named in load_run's refusal.
_READER = {"response": " (read it with afc_mujoco.results.load_response)",
           "sweep": " (read it with afc_mujoco.results.load_study)",
           "league": " (read it with afc_mujoco.results.load_study)"}


def _check_manifest(manifest: dict, path: Path) -> None:
    command = manifest_command(manifest)
    if command is None:
        raise RunFolderError(f"{path}: not a manifest of afc-mujoco run (no command, scenario or scenario hash)")
    if command != "run":
        article = "an" if command[:1] in "aeiou" else "a"
        raise RunFolderError(f"{path.parent}: this is {article} {command} folder (written by `afc-mujoco {command}`, "
                             "its manifest.json says), not a run folder; load_run reads what `afc-mujoco run` writes"
                             + _READER.get(command, ""))
    for key, kind in (("runs", dict), ("validated_scenario", dict), ("scenario_as_set", dict)):
        if key in manifest and not isinstance(manifest[key], kind):
            raise RunFolderError(f"{path}: {key!r} is a JSON {_json_kind(manifest[key])}, not an object")


def _check_metrics(doc: dict, path: Path, manifest: dict, names: list[str], kinds: list[str]) -> dict:
    """metrics.json's ``runs`` after checking it is this folder's: every run an object with its
    ``controller`` and its ``metrics`` (or its ``error``), the runs those of the manifest."""
    runs = doc.get("runs")
    if not isinstance(runs, dict):
        what = "no 'runs'" if runs is None else f"'runs' is a JSON {_json_kind(runs)}, not an object"
        raise RunFolderError(f"{path}: {what}; not the metrics.json of a run folder")
    if doc.get("scenario", manifest.get("scenario")) != manifest.get("scenario"):
        raise RunFolderError(f"{path}: of scenario {doc.get('scenario')!r}, the manifest's is "
                             f"{manifest.get('scenario')!r}; the files come from different runs")
    for name, entry in runs.items():
        if not isinstance(entry, dict) or not isinstance(entry.get("controller"), str):
            raise RunFolderError(f"{path}: run {name!r} is not an object with its 'controller'")
        if "error" not in entry and not isinstance(entry.get("metrics"), dict):
            raise RunFolderError(f"{path}: run {name!r} has neither 'metrics' (an object) nor an 'error'")
        if name not in names:
            raise RunFolderError(f"{path}: run {name!r} is not in the recorded scenario (runs: {', '.join(names)})")
        if entry["controller"] != kinds[names.index(name)]:
            raise RunFolderError(f"{path}: run {name!r} is of controller {entry['controller']!r}, the recorded "
                                 f"scenario's is {kinds[names.index(name)]!r}; the files come from different runs")
    recorded = manifest.get("runs")
    if isinstance(recorded, dict) and set(recorded) != set(runs):
        only_m, only_j = sorted(set(runs) - set(recorded)), sorted(set(recorded) - set(runs))
        parts = ([f"{', '.join(map(repr, only_m))} only in metrics.json"] if only_m else []) + \
            ([f"{', '.join(map(repr, only_j))} only in manifest.json"] if only_j else [])
        raise RunFolderError(f"{path}: its runs do not match the manifest's ({'; '.join(parts)}); "
                             "the files come from different runs")
    if not runs:
        raise RunFolderError(f"{path}: no runs")
    return runs


def _scenario(manifest: dict, folder: Path):
    from .errors import ScenarioError
    try:
        return _recorded_scenario(manifest, folder)
    except ScenarioError as exc:
        raise RunFolderError(f"{folder / 'manifest.json'}: the recorded scenario does not validate: "
                             f"{' '.join(exc.messages[0].split()) if exc.messages else exc}") from None
    except (KeyError, TypeError, AttributeError) as exc:  # a manifest edited by hand or by another tool
        raise RunFolderError(f"{folder / 'manifest.json'}: the recorded scenario is damaged "
                             f"({type(exc).__name__}: {exc})") from None


def _recorded_scenario(manifest: dict, folder: Path):
    from .scenario import scenario_hash
    from .tomlio import read_toml
    source = manifest.get("scenario_file") or ""
    src = Path(source)
    base = src.parent.resolve() if source and not source.startswith("<") else None
    if base is not None and src.is_file():
        try:
            sc = _schema_scenario(read_toml(src), source, base)
            if sc is not None and scenario_hash(sc) == manifest.get("scenario_sha256"):
                return sc
        except (ValueError, OSError):   # ScenarioError: the file has changed beyond recognition
            pass
    raw = manifest.get("scenario_as_set")
    if raw is None:
        if "validated_scenario" not in manifest:
            raise RunFolderError(f"{folder / 'manifest.json'}: no scenario recorded")
        raw = _given(manifest["validated_scenario"])
    sc = _schema_scenario(raw, source or "<scenario>", base)
    if sc is None:   # the schema refuses it: parse_scenario says why (ScenarioError)
        from .scenario import parse_scenario
        sc = parse_scenario(raw, source=source or "<scenario>", base_dir=base)
    return sc


def _schema_scenario(raw: dict, source: str, base: Path | None):
    """The scenario of a run already written, checked by the schema only (None if it refuses):
    :func:`~afc_mujoco.scenario.parse_scenario` also compiles the rig and designs the controllers
    (MuJoCo, seconds), which the run that wrote the folder did, and which its hash vouches for."""
    from pydantic import ValidationError

    from . import plugins
    from .scenario import Scenario, _renamed_keys
    raw, notes = _renamed_keys(raw, source)
    plugins.prepare(raw, base)
    try:
        sc = Scenario.model_validate(raw)
    except ValidationError:
        return None
    sc._base_dir, sc._notes, sc._source = base, notes, source
    return sc


def _given(doc: dict) -> dict:
    """A validated scenario's dump without the keys at their defaults: some keys
    apply only when given (an ideal strut's force loop, for one), so the full
    dump does not validate again.  The defaults are those of a minimal scenario
    of the same road, actuator and controller kinds."""
    from pydantic import ValidationError

    from .scenario import Scenario
    minimal = {"name": doc["name"], "duration": doc["duration"], "road": {"kind": doc["road"]["kind"]},
               "actuator": {"kind": doc.get("actuator", {}).get("kind", "ideal")},
               "controllers": [{"kind": c["kind"]} for c in doc["controllers"]]}
    try:
        defaults = Scenario.model_validate(minimal).model_dump(mode="json")
    except ValidationError:
        return doc
    return _prune(doc, defaults, keep=("name", "duration", "road", "actuator", "controllers", "kind"))


def _prune(doc, default, keep):
    if isinstance(doc, dict) and isinstance(default, dict):
        out = {}
        for k, v in doc.items():
            if k not in default:
                out[k] = v
            elif k in keep or v != default[k]:
                out[k] = _prune(v, default[k], ("kind",))
        return out
    if isinstance(doc, list) and isinstance(default, list) and len(doc) == len(default):
        return [_prune(v, d, keep) for v, d in zip(doc, default)]
    return doc


def _timeseries(folder: Path, trace=TRACE_COLUMNS) -> dict[str, dict[str, np.ndarray]]:
    """Columns by run; columns a run has no value in (another run's signals) left out
    (``trace``: the physical columns, always kept)."""
    pq, csv = folder / "timeseries.parquet", folder / "timeseries.csv"
    if pq.is_file():
        import pyarrow.parquet as papq
        try:
            table = papq.read_table(pq)
            header = list(table.column_names)
            if "run" not in header:
                raise RunFolderError(f"{pq}: no column 'run'")
            names = np.array(table.column("run").to_pylist(), dtype=object)
            cols = {c: np.asarray(table.column(c).to_numpy(), dtype=float) for c in header if c != "run"}
        except RunFolderError:
            raise
        except Exception as exc:  # pyarrow's errors (ArrowInvalid & co.), a column that is no number
            raise RunFolderError(f"{pq}: cannot read: {type(exc).__name__}: {' '.join(str(exc).split())[:200]}") \
                from None
        path = pq
    elif csv.is_file():
        header, names, cols = _read_csv(csv)
        path = csv
    else:
        raise RunFolderError(f"{folder}: no timeseries.csv or timeseries.parquet")
    missing = [c for c in trace if c not in cols]
    if missing:
        raise RunFolderError(f"{path}: no column {', '.join(map(repr, missing))} (a run's timeseries has "
                             f"{', '.join(trace)})")
    out = {}
    for name in dict.fromkeys(names):
        sel = names == name
        out[name] = {c: np.ascontiguousarray(v[sel], dtype=float) for c, v in cols.items()
                     if c in trace or not np.all(np.isnan(v[sel]))}
    return out


def _read_csv(csv: Path):
    """(header, run names, columns) of a timeseries.csv; RunFolderError naming the line that is not
    one of the table's (a truncated or ragged row, a field that is no number, text that is no UTF-8)."""
    try:
        with open(csv, "rb") as f:
            first = f.readline().decode("utf-8").rstrip("\r\n").split(",")
    except (OSError, UnicodeDecodeError):
        first = None
    if first and first[0] == "run":
        fast = _read_csv_fast(csv, first)
        if fast is not None:
            return first, fast[0], fast[1]
    try:
        with open(csv, encoding="utf-8", newline="") as f:
            text = f.read()
    except UnicodeDecodeError as exc:
        raise RunFolderError(f"{csv}: not UTF-8 text (byte {exc.start}); not a file afc-mujoco wrote") from None
    except OSError as exc:
        raise RunFolderError(f"{csv}: cannot read: {exc.strerror or exc}") from None
    lines = text.split("\n")
    header = lines[0].rstrip("\r").split(",")
    if header[0] != "run":
        raise RunFolderError(f"{csv}: line 1: the first column must be 'run'"
                             + (" (the file is empty)" if not text.strip() else ""))
    width = len(header)
    names, rows = [], []
    for i, line in enumerate(lines[1:], start=2):
        line = line.rstrip("\r")
        if not line.strip():
            continue
        fields = line.split(",")
        if len(fields) != width:
            end = " (the file ends there: truncated?)" if i >= len(lines) - 1 else ""
            raise RunFolderError(f"{csv}: line {i} has {len(fields)} fields, the header {width}{end}")
        try:
            rows.append([float(v) if v else math.nan for v in fields[1:]])
        except ValueError:
            j = next(j for j, v in enumerate(fields[1:], start=1) if v and not _is_number(v))
            raise RunFolderError(f"{csv}: line {i}, column {header[j]!r}: {fields[j][:40]!r} is not a number") \
                from None
        names.append(fields[0])
    if not rows:
        raise RunFolderError(f"{csv}: no rows after the header")
    values = np.array(rows, dtype=float).reshape(len(rows), width - 1)
    return header, np.array(names, dtype=object), {c: values[:, j] for j, c in enumerate(header[1:])}


def _read_csv_fast(csv: Path, header: list[str]):
    """(run names, columns) of a well-formed table read by pyarrow's CSV reader (correctly
    rounded, so bit for bit; Python's float() per field costs about a second for a headline
    run), or None for anything it refuses (a ragged line, a field that is no number): the
    line-by-line reading then says where."""
    try:
        import pyarrow as pa
        import pyarrow.csv as pacsv
        types = {c: (pa.string() if c == "run" else pa.float64()) for c in header}
        table = pacsv.read_csv(csv, convert_options=pacsv.ConvertOptions(column_types=types))
    except Exception:   # ImportError, pyarrow's ArrowInvalid & co.
        return None
    if table.column_names != header or table.num_rows == 0:
        return None
    names = np.array(table.column("run").to_pylist(), dtype=object)
    return names, {c: table.column(c).to_numpy(zero_copy_only=False).astype(float) for c in header[1:]}


def _is_number(v: str) -> bool:
    try:
        float(v)
    except ValueError:
        return False
    return True


def _expected_rows(sc) -> int:
    """Rows of a complete run's timeseries file: one per control step, or per physics step
    (``output.trace``), every ``output.trace_every``-th of them."""
    n = sc.n_control_steps
    if not sc.rig.half_car and sc.output.trace == "physics" and sc.sim.n_sub_steps > 1:
        n = n * sc.sim.n_sub_steps
    return len(range(0, n + 1, sc.output.trace_every))


def load_run(folder) -> "Result":
    """The :class:`~afc_mujoco.simulation.Result` of a run folder (see the module text).

    folder: a folder written by ``afc-mujoco run`` or
    :func:`afc_mujoco.outputs.write_outputs`.  Raises :class:`RunFolderError`.
    """
    from .result_types import Deferred, Result, RunResult

    folder = Path(folder)
    if not folder.is_dir():
        raise RunFolderError(f"{folder}: {'not a folder' if folder.exists() else 'no such folder'}")
    if not (folder / "manifest.json").exists() and not any(folder.iterdir()):
        raise RunFolderError(f"{folder}: an empty folder, not a run folder (no manifest.json)")
    manifest = _read_json(folder / "manifest.json")
    _check_manifest(manifest, folder / "manifest.json")
    doc = _read_json(folder / "metrics.json")
    sc = _scenario(manifest, folder)
    entries = _check_metrics(doc, folder / "metrics.json", manifest, sc.run_names(),
                             [c.kind for c in sc.controllers])
    half = sc.rig.half_car
    if half:
        from .halfcar.contract import TRACE_COLUMNS as HALF_CAR_COLUMNS
        series = _timeseries(folder, HALF_CAR_COLUMNS)
    else:
        series = _timeseries(folder)
    walls = manifest.get("runs", {})
    configs = dict(zip(sc.run_names(), sc.controllers))
    runs, failed = {}, {}
    rows = _expected_rows(sc)
    for name, entry in entries.items():
        if "error" in entry:
            failed[name] = {"controller": entry["controller"], "error": entry["error"]}
            continue
        if name not in series:
            raise RunFolderError(f"{folder}: run {name!r} has metrics but no timeseries")
        if name not in configs:
            raise RunFolderError(f"{folder}: run {name!r} is not in the recorded scenario")
        if len(series[name]["t"]) != rows:
            table = folder / ("timeseries.parquet" if (folder / "timeseries.parquet").is_file() else "timeseries.csv")
            raise RunFolderError(f"{table}: run {name!r} has {len(series[name]['t'])} rows, its scenario "
                                 f"({sc.duration:g} s) gives {rows}: the timeseries is truncated")
        rig = _recorded_rig(manifest, name, half)
        runs[name] = run = RunResult(name=name, controller=entry["controller"], timeseries=series[name],
                                     metrics=entry["metrics"], rig=rig,
                                     wall_time=float(walls.get(name, {}).get("wall_time_s", 0.0)),
                                     model=Deferred(_compiler(sc, configs[name])))
        if rig is None:   # a manifest that does not record the compiled values: read off the run's model
            run.rig = Deferred(_rig_of(run, half))
    result = Result(scenario=sc, runs=runs, wall_time=float(manifest.get("wall_time_s", 0.0)), failed=failed)
    result.comparison = _comparison(folder, sc, runs)
    return result


def _compiler(sc, cfg):
    """The compile of one run's model, deferred: MuJoCo is imported on first access of ``.model``."""
    def compile_model():
        if sc.rig.half_car:
            from .halfcar.simulate import run_model
            return run_model(sc, cfg)[0]
        from .build import run_parts
        return run_parts(sc, cfg)[0]
    return compile_model


def _rig_of(run, half: bool):
    """The rig values of ``run``'s model (compiled on the first access of either, once)."""
    def rig():
        model = run.model
        if half:
            from .halfcar.model import params_from_model
            return params_from_model(model).as_dict()
        from .rig.contract import RigParams
        return RigParams.from_model(model).as_dict()
    return rig


def _recorded_rig(manifest: dict, name: str, half: bool) -> dict | None:
    """The compiled rig values the manifest records for run ``name`` (a run's own ``rig`` under
    ``runs``, else the folder's ``rig``), or None: numbers (or null) by name."""
    run = manifest.get("runs", {}).get(name)
    for doc in ((run or {}).get("rig") if isinstance(run, dict) else None, manifest.get("rig")):
        if isinstance(doc, dict) and doc and all(v is None or isinstance(v, (int, float)) for v in doc.values()):
            if not half and "sprung_mass" not in doc:
                continue
            return {k: (None if v is None else float(v)) for k, v in doc.items()}
    return None


def _comparison(folder: Path, sc, runs: dict):
    """The comparison table as written (comparison.md/.csv), else computed from the metrics."""
    md, csv = folder / "comparison.md", folder / "comparison.csv"
    if len(runs) < 2:
        return None
    if md.is_file() and csv.is_file():
        try:
            return md.read_text(encoding="utf-8"), csv.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            pass
    from .simulation import compare   # imports MuJoCo: only for a folder without its comparison files
    return compare(sc, runs)


def _study_folder(folder, commands: tuple[str, ...], reader: str) -> tuple[Path, dict]:
    """(folder, manifest) of a folder written by one of ``commands``; RunFolderError otherwise."""
    folder = Path(folder)
    if not folder.is_dir():
        raise RunFolderError(f"{folder}: {'not a folder' if folder.exists() else 'no such folder'}")
    path = folder / "manifest.json"
    if not path.is_file():
        raise RunFolderError(f"{path}: missing (not a folder written by afc-mujoco {' or '.join(commands)})")
    manifest = _read_json(path)
    command = manifest_command(manifest)
    if command not in commands:
        what = f"{'an' if (command or '')[:1] in 'aeiou' else 'a'} {command} folder" if command else \
            "not a folder of afc-mujoco's"
        hint = " (read it with afc_mujoco.results.load_run)" if command == "run" else _READER.get(command, "")
        raise RunFolderError(f"{folder}: this is {what} (its manifest.json says), not a "
                             f"{' or '.join(commands)} folder; {reader} reads what `afc-mujoco "
                             f"{' / '.join(commands)}` writes{hint}")
    return folder, manifest


def _csv_rows(path: Path) -> list[dict]:
    import csv
    if not path.is_file():
        raise RunFolderError(f"{path}: missing")
    try:
        with open(path, encoding="utf-8", newline="") as f:
            rows = list(csv.DictReader(f))
    except UnicodeDecodeError as exc:
        raise RunFolderError(f"{path}: not UTF-8 text (byte {exc.start}); not a file afc-mujoco wrote") from None
    except (OSError, csv.Error) as exc:
        raise RunFolderError(f"{path}: cannot read: {exc}") from None
    return rows


def load_response(folder, source: str = "measured") -> dict:
    """The frequency responses of a folder written by ``afc-mujoco response``:
    ``{run: {quantity: control.FrequencyResponseData}}`` (python-control), from road
    displacement [m] to ``body_acc`` [m/s^2], ``susp_defl`` [m] and ``dynamic_tyre_load`` [N]
    (units per metre of road: the manifest's ``units``), at the frequencies of response.csv
    (``omega`` [rad/s]).  ``control.bode_plot(load_response(f)["passive"]["body_acc"])`` plots one.

    source: ``"measured"`` (on the rig) or ``"analytic"`` (the linear model; runs without one
    are left out).  Raises :class:`RunFolderError`; reads files only (no MuJoCo).
    """
    if source not in ("measured", "analytic"):
        raise ValueError(f"load_response: source must be 'measured' or 'analytic', got {source!r}")
    folder, _ = _study_folder(folder, ("response",), "load_response")
    path = folder / "response.csv"
    curves: dict[str, dict[str, list]] = {}
    for i, row in enumerate(_csv_rows(path), start=2):
        if row.get("source") != source:
            continue
        try:
            f, mag, ph = float(row["frequency_hz"]), float(row["magnitude"]), float(row["phase_deg"])
        except (KeyError, TypeError, ValueError):
            raise RunFolderError(f"{path}: line {i}: frequency_hz, magnitude and phase_deg must be numbers") from None
        curves.setdefault(row["run"], {}).setdefault(row["quantity"], []).append(
            (f, mag * np.exp(1j * np.radians(ph))))
    if not curves and source == "measured":
        raise RunFolderError(f"{path}: no measured rows")
    import control
    out: dict[str, dict] = {}
    for run, quantities in curves.items():
        out[run] = {}
        for q, points in quantities.items():
            points.sort(key=lambda p: p[0])
            f = np.array([p[0] for p in points])
            h = np.array([p[1] for p in points])
            out[run][q] = control.frd(h, 2 * np.pi * f, name=f"{run}: {q} ({source})", inputs="road_disp",
                                      outputs=q)
    return out


@dataclass
class Study:
    """A sweep's or a league's results read back: ``command`` (``"sweep"`` or ``"league"``),
    ``manifest`` (manifest.json), ``columns`` (the table -- results.csv of a sweep, league.csv
    of a league -- by column: float arrays where every value is a number or empty (NaN),
    else object arrays of strings)."""

    command: str
    manifest: dict
    columns: dict[str, np.ndarray]

    def to_dataframe(self):
        """The table as a ``pandas.DataFrame`` (the optional extra ``pandas``)."""
        return _pandas().DataFrame(dict(self.columns))


#: The table of each study's folder.
_STUDY_TABLES = {"sweep": "results.csv", "league": "league.csv"}


def load_study(folder) -> Study:
    """The results table of a folder written by ``afc-mujoco sweep`` or ``afc-mujoco league``
    (:class:`Study`).  Raises :class:`RunFolderError`; reads files only (no MuJoCo)."""
    folder, manifest = _study_folder(folder, tuple(_STUDY_TABLES), "load_study")
    command = manifest_command(manifest)
    rows = _csv_rows(folder / _STUDY_TABLES[command])
    names = list(rows[0]) if rows else []
    columns = {}
    for c in names:
        values = [r.get(c) or "" for r in rows]
        try:
            columns[c] = np.array([float(v) if v else math.nan for v in values])
        except ValueError:
            columns[c] = np.array(values, dtype=object)
    return Study(command=command, manifest=manifest, columns=columns)


def run_dataframe(run, what: str = "timeseries"):
    """A ``pandas.DataFrame`` of one :class:`~afc_mujoco.simulation.RunResult`.

    what: ``"timeseries"`` (one row per sample, a column per signal, SI) or
    ``"metrics"`` (one row: the metrics, index the run name).
    """
    pd = _pandas()
    if what == "timeseries":
        return pd.DataFrame(dict(run.timeseries))
    if what == "metrics":
        return pd.DataFrame([{"controller": run.controller, **run.metrics}], index=pd.Index([run.name], name="run"))
    raise ValueError(f"what must be 'timeseries' or 'metrics', got {what!r}")


def result_dataframe(result, what: str = "metrics"):
    """A ``pandas.DataFrame`` of a :class:`~afc_mujoco.simulation.Result`.

    what: ``"metrics"`` (a row per run, index ``run``, a ``controller``
    column and a column per metric; units in :func:`afc_mujoco.metrics.metric_unit`)
    or ``"timeseries"`` (long format: a ``run`` column, then the signals).
    """
    pd = _pandas()
    if what == "metrics":
        frames = [run_dataframe(r, "metrics") for r in result.runs.values()]
        return pd.concat(frames) if frames else pd.DataFrame(index=pd.Index([], name="run"))
    if what == "timeseries":
        frames = [run_dataframe(r, "timeseries").assign(run=name) for name, r in result.runs.items()]
        if not frames:
            trace = TRACE_COLUMNS
            if getattr(getattr(result, "scenario", None), "rig", None) is not None and result.scenario.rig.half_car:
                from .halfcar.contract import TRACE_COLUMNS as trace
            return pd.DataFrame(columns=["run", *trace])
        df = pd.concat(frames, ignore_index=True)
        return df[["run"] + [c for c in df.columns if c != "run"]]
    raise ValueError(f"what must be 'metrics' or 'timeseries', got {what!r}")
