"""``afc-mujoco sweep``: the subcommand (wired into :mod:`afc_mujoco.cli` by ``add_cli``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ...paths import find_study
from ...commands import STUDY_COMMANDS
from ...staging import check_out_dir
from ..executors import add_executor_argument, announce, executor_spec, study_executor
from .config import case_overrides, load_sweep
from .report import results_table, summary_markdown, write_sweep_outputs
from .run import run_sweep

__all__ = ["add_cli", "cli_main"]

def add_cli(subparsers) -> None:
    """Add the ``sweep`` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser("sweep", help=STUDY_COMMANDS["sweep"].help,
                              description="Run every case of a sweep file (scenarios/sweeps/README.md) and "
                                          "write results.csv/.parquet, summary.md, plots and manifest.json.")
    p.add_argument("sweep", help="sweep TOML file, e.g. scenarios/sweeps/payload.toml")
    add_executor_argument(p)
    p.add_argument("--out", type=Path, help="output folder [runs/<sweep name>/]")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key in every case, after the file's `set` (repeatable)")
    p.add_argument("--dry-run", action="store_true",
                   help="validate and list the cases (index, seed, overrides) and exit; nothing runs")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bar on stderr [when stderr is a terminal]")
    p.set_defaults(func=cli_main)


def cli_main(args) -> int:
    """Run ``afc-mujoco sweep``; bad input raises ScenarioError (the CLI prints it, exit 2)."""
    sweep = load_sweep(find_study(args.sweep, "sweeps"), args.overrides, check_cases=args.dry_run)
    if args.dry_run:
        for c in sweep.cases:
            print(f"case {c.index:>5}  seed {c.seed:>10}  {' '.join(case_overrides(c.values))}"
                  + (f"  INVALID: {c.error}" if c.error else ""))
        print(f"{len(sweep.cases)} cases x {len(sweep.run_names)} runs ({', '.join(sweep.run_names)})")
        return 0
    out = args.out if args.out is not None else Path("runs") / sweep.spec.name
    check_out_dir(out, "sweep")
    with study_executor(executor_spec(args)) as ex:
        announce(ex)
        progress = sys.stderr.isatty() if args.progress is None else args.progress
        result = run_sweep(sweep, ex, progress=progress)
    files = write_sweep_outputs(result, out)
    cols, rows = results_table(result)
    print(summary_markdown(result, cols, rows))
    n_failed = sum(1 for r in rows if r[-1])
    print(f"wrote {len(files)} files to {out}/ ({len(sweep.cases)} cases, {n_failed} failed run(s), "
          f"{result.wall_time:.1f} s on {result.executor})")
    return 0
