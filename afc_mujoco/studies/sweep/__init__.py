"""Robustness sweeps: one scenario, many cases (a grid, Monte Carlo, or both), any executor.

    afc-mujoco sweep scenarios/sweeps/payload.toml [--executor process:2] [--out DIR] [--set KEY=VALUE]

A sweep file is TOML, validated like a scenario (unknown keys refused; every
error names the file and the key)::

    name = "payload"                 # [A-Za-z0-9_.-]; output folder runs/<name>/
    description = "free text"
    scenario = "../seed/ch7_fig11_sine_1p5hz_3p5cm_alleyne_hedrick.toml"   # relative to this file
    seed = 0                         # root seed of the sweep
    seed_by = "case"                 # "case" | "sample" (see Seeds)
    set = ["duration=5"]             # overrides applied to every case (then the CLI's --set)
    runs = ["passive", "pid_afc"]    # optional: only these runs (names) of the scenario

    [grid]                           # cartesian product, first key slowest
    "rig.sprung_mass" = [174, 232, 290, 348, 406]
    "controllers.pid_afc.afc.estimator.mass_ratio" = { start = 0.0, stop = 2.0, step = 0.1 }

    [monte_carlo]                    # n samples, each key drawn independently
    n = 50
    "rig.k_s" = { dist = "uniform", low = 11768.4, high = 21855.6 }
    "rig.b_s" = { dist = "normal", mean = 1000, std = 100, low = 0 }     # low/high truncate
    "controllers.pid.pid.kp" = { dist = "loguniform", low = 10, high = 100 }
    "road.frequency" = { dist = "choice", values = [0.8, 1.5] }

    [plot]
    x = "rig.sprung_mass"            # x axis of the plots (default: the first swept key)
    metric = "body_acc_rms"          # y of the plots (a key of afc_mujoco.metrics.METRIC_KEYS)
    log_y = "auto"                   # true | false | "auto" (log when positive values span > 30x)
    x_marks = [0.0, 2.0]             # optional reference x values (dashed lines), x_marks_label their legend

Cases.  Grid values are TOML values (numbers, strings, booleans, lists) or a
range ``{start, stop, step}`` / ``{start, stop, num}`` (stop included, values
rounded to 12 significant digits so 0.1 steps read 0.3, not 0.30000000000000004).
With a grid and Monte Carlo together, every grid point is crossed with the
same n samples (common random numbers: grid points differ only by the grid):
case ``g * n + s`` is grid point g with sample s.  Case i is the base scenario,
then ``set``, then its own ``key=value`` overrides (formatted as exact TOML, so
a float arrives bit for bit), then ``seed = <case seed>``, then the ``runs``
filter -- validated exactly like ``--set``.  A case whose scenario is invalid
(``rig.sprung_mass=-1``) or whose run diverges is recorded with its error; the
sweep goes on.  A swept key the scenario does not have is an error of the
sweep file.

Seeds.  Everything is derived from the root seed with ``numpy.random.SeedSequence``,
in the parent, before anything runs -- never from the executor or the order of
completion:

* case seed i = ``SeedSequence(root, spawn_key=(0, i)).generate_state(1, uint32)[0]``
  (= ``SeedSequence(root).spawn(2)[0].spawn(i + 1)[i]``), i the case index; with
  ``seed_by = "sample"`` i is the case's Monte Carlo sample index instead (0 for a
  pure grid), so every grid point sees the same random road;
* Monte Carlo key k draws its n values in order from
  ``default_rng(SeedSequence(root, spawn_key=(1, crc32(k))))``: adding a key
  leaves the others' samples unchanged and raising n only appends samples.
  Truncated normals use the inverse CDF (one uniform per sample).

Results (folder ``--out``, default ``runs/<sweep name>/``), sorted by case
index so every file but ``manifest.json`` is byte-identical whatever the
executor:

``results.csv``, ``.parquet``  one row per case x run: case, seed, every swept key,
                               run, controller, every metric, % change of the
                               headline metrics vs passive and vs pid of the same
                               case (negative = better), error (empty when the run succeeded)
``summary.md``                 a table per grid point and run (mean [min, max] over
                               samples), then the failures
``<metric>.png``               the plot metric against ``plot.x``, one line per run
``<metric>_change_vs_passive.png``  its % change vs passive (negative = better), per controller
``manifest.json``              versions, sweep hash, root seed, executor, wall times

Each case runs in a worker (:func:`run_case`) and sends back only its metrics,
seed, error and wall time, never timeseries.

Modules: :mod:`.config` (the file, its cases and seeds), :mod:`.run` (the
cases on an executor of :mod:`afc_mujoco.studies.executors`), :mod:`.report`
(the files above), :mod:`.cli` (the subcommand).
"""

from __future__ import annotations


from .cli import add_cli, cli_main
from .config import (Case, Sweep, SweepFile, case_overrides, case_seed, expand_cases, load_sweep,
                     sample_monte_carlo, shipped_sweeps)
from .report import (HEADLINE_METRICS, manifest, results_csv, results_parquet, results_table, summary_markdown,
                     write_sweep_outputs)
from .run import CaseResult, CaseTask, RunRecord, SweepResult, run_case, run_cases, run_sweep

__all__ = ["SweepFile", "Sweep", "Case", "CaseResult", "CaseTask", "RunRecord", "SweepResult", "load_sweep",
           "case_seed", "case_overrides", "expand_cases", "sample_monte_carlo", "run_case", "run_cases",
           "run_sweep", "results_table", "results_csv", "results_parquet", "summary_markdown", "manifest",
           "write_sweep_outputs", "shipped_sweeps", "add_cli", "cli_main", "HEADLINE_METRICS"]
