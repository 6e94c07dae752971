"""``afc-mujoco league``: the subcommand (wired into :mod:`afc_mujoco.cli` by ``add_cli``)."""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from ...paths import find_study
from ...commands import STUDY_COMMANDS
from ...errors import ScenarioError
from ..common import add_study_arguments, progress_log
from ...staging import check_out_dir
from ..executors import add_executor_argument, announce, executor_spec, study_executor
from .config import load_league
from .report import write_league_outputs
from .run import LeagueResult, run_league, single_thread_blas

__all__ = ["add_cli", "cli_main", "unmeetable"]


def add_cli(subparsers) -> argparse.ArgumentParser:
    """Add the ``league`` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser("league", help=STUDY_COMMANDS["league"].help,
                              description="Tune every scheme of a suite with the same optimiser, budget, objective "
                                          "and limits on its training roads, then evaluate the tuned gains on its "
                                          "test roads and plant changes (scenarios/README.md, League suites).")
    add_study_arguments(p, "scenarios/league/default.toml", "--set tuning.generations=1")
    add_executor_argument(p, "evaluations")
    p.set_defaults(func=cli_main)
    return p


def unmeetable(res: LeagueResult) -> str | None:
    """A line naming the limits when no scheme but passive meets them on the training roads, else None."""
    spec = res.league.spec
    active = [s.name for s in res.schemes if s.kind != "passive"]
    if not active or any(res.feasible(n) for n in active):
        return None
    parts = []
    for k, lim in spec.limits.items():
        excess = {n: min(res.train_check[(n, seed)]["constraints"].get(k, float("inf")) for seed in res.seeds)
                  for n in active}
        best = min(excess, key=excess.get)
        if excess[best] > 0:
            parts.append(f"{k} <= {lim:g} (closest: {best}, {100 * excess[best]:.3g} % over)")
    failed = [n for n in active if not any(res.train_check[(n, seed)]["ok"] for seed in res.seeds)]
    why = ", ".join(parts) if parts else f"every run failed ({', '.join(failed)})"
    return f"{res.league.source}: limits: no scheme meets them on the training roads: {why}"


def cli_main(args) -> int:
    """Run ``afc-mujoco league``; bad input raises ScenarioError (the CLI prints it, exit 2)."""
    lg = load_league(find_study(args.study, "league"), args.overrides)
    out = args.out if args.out is not None else Path("runs") / lg.spec.name
    check_out_dir(out, "league")
    single_thread_blas()
    log = progress_log(args)
    with study_executor(executor_spec(args)) as ex:
        announce(ex, log)
        log(f"{lg.spec.name}: {len(lg.spec.schemes)} schemes, {lg.spec.tuning.budget} evaluations each "
            f"× {lg.spec.tuning.seeds} seed(s) on "
            f"{len(lg.spec.train)} training roads")
        res = run_league(lg, ex, log)
    line = unmeetable(res)
    if line:
        raise ScenarioError([line])
    command = "afc-mujoco league " + " ".join([shlex.quote(str(args.study))]
                                               + [f"--set {shlex.quote(o)}" for o in args.overrides])
    files = write_league_outputs(res, out, command)
    ranked = [n for n in (s.name for s in res.schemes) if res.feasible(n)]
    print(f"{len(res.schemes)} schemes ({len(res.schemes) - len(ranked)} infeasible), {len(res.seeds)} seed(s), "
          f"{sum(len(t.evaluations) for ts in res.tuning.values() for t in ts)} tuning evaluations, "
          f"{len(res.test)} test runs in {res.wall_time:.1f} s ({res.executor})")
    print(f"wrote {len(files)} files to {out}/ (league table: {out / 'report.md'})")
    return 0
