"""The study commands of ``afc-mujoco``: each one's module (its ``add_cli`` and ``cli_main``) and
its line of help.

The command line loads only the module of the command it runs (a study pulls in pydantic,
scipy, MuJoCo, pymoo...): ``afc-mujoco --version``, ``--help``, ``list``, ``schema`` and
``validate`` list the studies by name and help from here, without importing them.
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["Command", "STUDY_COMMANDS"]


class Command(NamedTuple):
    module: str     #: the module whose ``add_cli(subparsers)`` defines the command's arguments
    help: str       #: its line in ``afc-mujoco --help``


STUDY_COMMANDS = {
    "sweep": Command("afc_mujoco.studies.sweep.cli", "robustness sweep: grid / Monte Carlo cases of a scenario"),
    "identify": Command("afc_mujoco.studies.identify.cli",
                        "seed ch. 4: identify the rig with a 3-3-2 network, BP vs PSO"),
    "optimise": Command("afc_mujoco.studies.optimise.cli", "NSGA-II (MOGA) search of a scheme's gains"),
    "league": Command("afc_mujoco.studies.league.cli",
                      "every scheme tuned under one budget, then compared on unseen roads"),
    "train-fnafc": Command("afc_mujoco.train_fnafc", "train FNAFC's mass network off-line on recorded rig data"),
    "response": Command("afc_mujoco.response", "frequency response of every run: measured on the rig, "
                                               "and the linear model where one exists"),
}
