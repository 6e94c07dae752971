"""The one rule by which every command and :func:`afc_mujoco.load_scenario` find a scenario.

1. The path as given: absolute, or relative to the working directory.
2. Else a shipped scenario: ``scenarios/<name>`` or ``scenarios/<name>.toml``
   (``seed/ch2_bump_4cm_flafc_hydraulic``, ``examples/passive_step.toml``), a
   path that starts with ``scenarios/`` taken inside the shipped folder (so
   ``scenarios/examples/passive_step.toml`` works from any folder), or the bare
   name of one shipped file (``passive_step``).
3. Else the path unchanged (the caller reports it as not found).

Paths *inside* a scenario (MJCF, road tables, plugins) are relative to the
scenario's own file.
"""

from __future__ import annotations

from pathlib import Path

from . import assets

__all__ = ["find_scenario"]


def find_scenario(name: str | Path) -> Path:
    """The scenario file ``name`` refers to (see the module's rule)."""
    p = Path(name)
    if p.is_file() or p.is_absolute():
        return p
    root = assets.scenarios_dir()
    parts = p.parts
    rel = Path(*parts[1:]) if len(parts) > 1 and parts[0] == "scenarios" else p
    for cand in (root / rel, root / f"{rel}.toml"):
        if cand.is_file():
            return cand
    if len(rel.parts) == 1:
        stem = rel.name.removesuffix(".toml")
        hits = [s for s in assets.shipped_scenarios() if s.stem == stem]
        if len(hits) == 1:
            return hits[0]
    return p
