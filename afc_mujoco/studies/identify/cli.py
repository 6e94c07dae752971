"""``afc-mujoco identify``: the subcommand (wired into :mod:`afc_mujoco.cli` by ``add_cli``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ...paths import find_study
from ...commands import STUDY_COMMANDS
from ...staging import check_out_dir
from ..common import add_study_arguments, progress_log
from .config import load_identify_study
from .report import write_identify_outputs
from .run import run_identify

__all__ = ["add_cli", "cli_main"]


def add_cli(subparsers) -> argparse.ArgumentParser:
    """Add the ``identify`` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser("identify", help=STUDY_COMMANDS["identify"].help,
                              description="Record the rig on the study's roads, train the network by BP and PSO "
                                          "over several seeds, compare at equal loss evaluations and write "
                                          "models, curves, plots and the report (scenarios/studies/README.md). It runs in "
                                          "this process, one step after the other (its work is seconds: "
                                          "it takes no --executor).")
    add_study_arguments(p, "scenarios/studies/ch4_identify_utm_rig_150kg.toml", "--set training.evaluations=2000")
    p.set_defaults(func=cli_main)
    return p


def cli_main(args) -> int:
    """Run ``afc-mujoco identify``; bad input raises ScenarioError (the CLI prints it, exit 2)."""
    study = load_identify_study(find_study(args.study, "studies"), args.overrides)
    out = args.out if args.out is not None else Path("runs") / study.name
    check_out_dir(out, "identify")
    res = run_identify(study, progress_log(args))
    files = write_identify_outputs(res, out)
    cmp = res.comparison
    print(f"equal loss evaluations: {cmp['equal_evaluations']['verdict']}")
    print(f"equal iterations: {cmp['equal_iterations']['verdict']}")
    print(cmp["to_target"]["verdict"])
    print("held-out test loss (median over seeds): " + ", ".join(
        f"{m} {v['median']:.4g}" for m, v in res.held_out["test_loss"].items()))
    print(f"wrote {len(files)} files to {out}/ ({res.wall_time:.1f} s)")
    return 0
