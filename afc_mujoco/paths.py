"""The one rule by which every file argument of every command (scenarios and study files
alike) and :func:`afc_mujoco.load_scenario` find their file.

1. The path as given: absolute, or relative to the working directory.
2. Else a shipped file, from any working directory: the path with its leading
   ``scenarios/`` (if any) taken inside the shipped scenarios folder, with or
   without ``.toml`` (``scenarios/league/ci.toml``, ``league/ci``,
   ``studies/moga_pid_afc_bump_utm_rig``, ``seed/ch2_bump_4cm_flafc_hydraulic``,
   ``examples/passive_step.toml``); then the short name inside the folder of the
   command's kind (``ci`` for ``league``: ``scenarios/league/ci.toml``; see
   :func:`afc_mujoco.assets.resolve_named`); for a scenario, also the bare name of
   one shipped scenario file (``passive_step``).
3. Else the path unchanged (the caller reports it as not found).

Paths *inside* a scenario or study file (MJCF, road tables, plugins, data) are
relative to that file.
"""

from __future__ import annotations

from pathlib import Path

from . import assets

__all__ = ["find_scenario", "find_study"]


def find_scenario(name: str | Path) -> Path:
    """The scenario file ``name`` refers to (see the module's rule)."""
    p = Path(name)
    found = assets.resolve_named(p)
    if found.is_file() or found.is_absolute():
        return found
    parts = p.parts
    rel = Path(*parts[1:]) if len(parts) > 1 and parts[0] == "scenarios" else p
    if len(rel.parts) == 1:
        stem = rel.name.removesuffix(".toml")
        hits = [s for s in assets.shipped_scenarios() if s.stem == stem]
        if len(hits) == 1:
            return hits[0]
    return p


def find_study(name: str | Path, folder: str) -> Path:
    """The study file ``name`` refers to, for a study of the shipped ``folder`` ("league",
    "studies", "sweeps"; see the module's rule)."""
    return assets.resolve_named(name, folder)
