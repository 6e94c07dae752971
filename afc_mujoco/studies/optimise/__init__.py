"""``afc-mujoco optimise``: multi-objective search of a scheme's gains by NSGA-II (pymoo) --
the MOGA study of the seed's publication list ("Estimation Parameters of Hybrid Control
Schemes For Suspension System: A MOGA Approach", Zain et al., CIM07).

    afc-mujoco optimise scenarios/studies/moga_pid_afc_bump_utm_rig.toml [--executor SPEC] [--out DIR] [--set KEY=VALUE]

A study names a base scenario, the run to tune, the keys of that run with bounds
(``pid.kp``, ``afc.estimator.mass_ratio``...), the objectives (metrics of
:mod:`afc_mujoco.metrics`, all minimised: e.g. body_acc_rms, susp_defl_peak -- the
suspension travel -- and dynamic_tyre_load_ratio), the population, generations and seed.

One evaluation = the base scenario (with the study's ``duration`` and ``overrides``),
its controllers filtered to the tuned run only, plus ``controllers.<run>.<key>=<value>``
for each variable (values as exact TOML, so a float arrives bit for bit), validated like
``--set`` and simulated by :func:`~afc_mujoco.simulation.simulate_run`.  An evaluation that
fails (the run diverges, an invalid value, a non-finite metric) gets ``penalty`` on every
objective, is recorded with its message, and never enters the front.

NSGA-II: pymoo's defaults (SBX crossover, polynomial mutation, duplicate elimination),
``population`` individuals, ``generations`` offspring generations after the initial one:
population × (generations + 1) evaluations; ``seed`` seeds pymoo.  ``--executor SPEC`` (the
sweep's and the league's: ``serial``, the default, ``process:N``, ``dask-local:N``, ``dask://host:port``;
:mod:`afc_mujoco.studies.executors`; workers headless) is where each generation's evaluations run;
``--workers N`` is its deprecated alias (``process:N``).  The evaluations are deterministic and
independent, so every file but manifest.json is byte-identical whatever the executor.

The Pareto front is the non-dominated set of *all* successful evaluations (an archive:
NSGA-II's last population may have lost some).  The chosen point, by ``[choice]``:

``min``               least ``metric`` among the front's points meeting every ``limits``
                      (metric <= value); if none meets them, the point of least total
                      relative violation (``limits_met = false`` in the outputs)
``closest_to_ideal``  the front's point nearest the ideal point, objectives scaled to
                      [0, 1] over the front (a compromise or "knee" rule)

Outputs (``--out``, default ``runs/<study name>/``), written atomically at the end:
``evaluations.csv``, ``pareto_front.csv``, ``pareto.png`` (pairwise objective plots),
``chosen_scenario.toml`` (the base scenario with the chosen gains filled in, beside the
``compare`` runs, e.g. passive and pid, at the evaluation's duration: ``afc-mujoco run``
reproduces the chosen point), ``metrics.json`` (front, chosen point, and the written
scenario re-simulated as a check), ``report.md``, ``manifest.json``.

Modules: :mod:`.config` (the study file), :mod:`.run` (evaluations, NSGA-II, the front
and the choice), :mod:`.report` (the files above), :mod:`.cli` (the subcommand).
"""

from __future__ import annotations

from ...tomlio import toml_document
from .cli import add_cli, cli_main
from .config import (OBJECTIVE_METRICS, ChoiceConfig, EvalJob, LoadedStudy, OptimiseStudy, Variable,
                     load_optimise_study)
from .report import write_optimise_outputs
from .run import OptimiseResult, choose, chosen_scenario, evaluate, non_dominated, run_optimise, verify

__all__ = ["OptimiseStudy", "Variable", "ChoiceConfig", "load_optimise_study", "LoadedStudy", "EvalJob",
           "evaluate", "non_dominated", "choose", "chosen_scenario", "verify", "toml_document", "OptimiseResult",
           "run_optimise", "write_optimise_outputs", "add_cli", "cli_main", "OBJECTIVE_METRICS"]
