"""``afc-mujoco optimise``: the subcommand (wired into :mod:`afc_mujoco.cli` by ``add_cli``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ...paths import find_study
from ...commands import STUDY_COMMANDS
from ...staging import check_out_dir
from ..common import add_study_arguments, progress_log
from .config import load_optimise_study
from .report import write_optimise_outputs
from ..executors import add_executor_argument, announce, executor_spec, study_executor
from .run import run_optimise

__all__ = ["add_cli", "cli_main"]


def add_cli(subparsers) -> argparse.ArgumentParser:
    """Add the ``optimise`` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser("optimise", help=STUDY_COMMANDS["optimise"].help,
                              description="Multi-objective search of one run's gains (scenarios/studies/README.md): "
                                          "writes the Pareto front, every evaluation, the chosen gains as a "
                                          "ready-to-run scenario, plots and manifest.json.")
    add_study_arguments(p, "scenarios/studies/moga_pid_afc_bump_utm_rig.toml",
                        "--set population=8 --set duration=1")
    add_executor_argument(p, "evaluations of each generation", workers_alias=True)
    p.set_defaults(func=cli_main)
    return p


def cli_main(args) -> int:
    """Run ``afc-mujoco optimise``; bad input raises ScenarioError (the CLI prints it, exit 2)."""
    spec = executor_spec(args)     # before the study is read: a bad flag is refused first
    st = load_optimise_study(find_study(args.study, "studies"), args.overrides)
    out = args.out if args.out is not None else Path("runs") / st.spec.name
    check_out_dir(out, "optimise")
    log = progress_log(args)
    with study_executor(spec) as ex:
        announce(ex, log)
        res = run_optimise(st, ex, log)
    files = write_optimise_outputs(res, out)
    ch = res.evaluations[res.chosen]
    print(f"{len(res.evaluations)} evaluations ({sum(e['status'] != 'ok' for e in res.evaluations)} failed), "
          f"front of {len(res.front)} points; chosen (rule {res.choice_note['rule']}"
          + ("" if res.choice_note.get("limits_met", True) else ", limits NOT met") + "): "
          + ", ".join(f"{k} = {v:.6g}" for k, v in zip(st.keys, ch["x"])))
    objs = st.spec.objectives
    w = max(12, *(len(n) for n in res.verification["runs"]))
    print(f"{'run':<{w}} " + " ".join(f"{o:>24}" for o in objs))
    for n, m in res.verification["runs"].items():
        print(f"{n:<{w}} " + " ".join(f"{m[o]:>24.6g}" for o in objs))
    print(f"the written scenario reproduces the chosen point: {res.verification['reproduced']}")
    print(f"wrote {len(files)} files to {out}/ ({len(res.evaluations)} evaluations, {res.wall_time:.1f} s of wall-clock time, "
          f"{res.executor}); run the chosen gains: afc-mujoco run {out / 'chosen_scenario.toml'}")
    return 0
