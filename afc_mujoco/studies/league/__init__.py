"""``afc-mujoco league``: every scheme tuned with the same optimiser, the same number of
evaluations, the same objective and the same limits on training roads, then evaluated on test
roads the tuning never saw and under plant changes the designs did not know.

    afc-mujoco league scenarios/league/default.toml [--executor process:2] [--out DIR] [--set KEY=VALUE]

A suite file is TOML, validated strictly (unknown keys refused, each error names the file and
the key); the format is in scenarios/README.md ("League suites").  In short: ``base`` (scenario
keys every case shares: sim, rig, actuator, force loop, sensors), ``[tuning]`` (pymoo GA or DE,
``population`` × (``generations`` + 1) evaluations per tuned scheme -- the budget --, the
objective's weights), ``[limits]`` (metric <= value on every training road), ``[[train]]`` and
``[[test]]`` roads (name, duration, seed, road table), ``[[plants]]`` (``set``, ``scale`` or
``add`` on rig or actuator parameters), ``[[schemes]]`` (name, controller table, ``tune`` keys
with bounds, linear or log), ``[claim]``.

One evaluation of a tuned scheme = its controller with the gains at the optimiser's point (each
in [0, 1], mapped onto its bounds) on every training road; its objective is the weighted mean of
metric / passive metric over those roads (1 = passive), its constraints max over the roads of
metric / limit − 1 (pymoo's feasibility-first ranking).  A failed run (invalid design,
divergence) scores ``penalty`` with an infinite violation.  All schemes step through their
generations together: the cases of one generation of every scheme are one executor map
(:mod:`afc_mujoco.studies.executors`: serial, process:N, Dask), results taken in task order, so
every output but manifest.json is byte-identical whatever the executor.  The optimiser's seed is
the suite's, the same for every scheme.  The chosen point is the feasible evaluation of least
objective (else the least violation); an untuned scheme (passive, or one without ``tune``) runs
as given.  A scheme whose chosen gains break a limit on the training roads is infeasible: in
the tables, never ranked, never "the best baseline".  When no scheme but passive is feasible the
command reports the limits and exits 2, writing nothing.

Then every scheme runs on every test road under the nominal plant and each plant change (one
map), and on the training roads again (the feasibility verdict, and a check that the chosen
point reproduces).  Outputs (``--out``, default ``runs/<suite name>/``): ``league.csv`` (one row
per scheme × test road × plant: metrics, score, % changes (negative = better) vs passive of the same road and plant
and vs the best tuned non-AFC baseline there -- the feasible one of least score --), ``league.png``,
``report.md`` (league table, metrics, feasibility, plant-change degradation, the claim beside the
measurement, the tuning), ``tuned/<scheme>.toml`` (runnable), ``manifest.json``.

Modules: :mod:`.config` (the suite), :mod:`.run` (tuning and test), :mod:`.report` (the files),
:mod:`.cli` (the subcommand).
"""

from __future__ import annotations

from .cli import add_cli, cli_main, unmeetable
from .config import LIMIT_METRICS, NOMINAL, League, LeagueSuite, is_afc, load_league
from .report import league_rows, standings, write_league_outputs
from .run import CaseTask, LeagueResult, evaluate_case, run_league

__all__ = ["LeagueSuite", "League", "load_league", "LIMIT_METRICS", "NOMINAL", "is_afc", "CaseTask",
           "evaluate_case", "LeagueResult", "run_league", "league_rows", "standings", "write_league_outputs",
           "add_cli", "cli_main", "unmeetable"]
