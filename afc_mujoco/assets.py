"""Where the shipped data lives: the one place that resolves mjcf/ and scenarios/.

In a source checkout (or an editable install) they are the top-level folders of
the repository; in an installed wheel they are package data
``afc_mujoco.mjcf`` and ``afc_mujoco.scenarios`` (see pyproject.toml).
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

__all__ = ["mjcf_dir", "scenarios_dir", "data_dir", "resolve_mjcf", "resolve_named", "shipped_scenarios",
           "shipped_studies", "file_problem", "file_refusal"]

_REPO = Path(__file__).resolve().parent.parent


def _package_dir(name: str, repo_folder: str) -> Path:
    local = _REPO / repo_folder                  # source checkout / editable install
    if local.is_dir():
        return local
    return Path(__file__).resolve().parent / name.rsplit(".", 1)[1]   # wheel: afc_mujoco/<folder>


def mjcf_dir() -> Path:
    """Folder holding rig.xml, quarter_car.xml and params/."""
    return _package_dir("afc_mujoco.mjcf", "mjcf")


def scenarios_dir() -> Path:
    """Folder holding the shipped scenarios (seed/, examples/)."""
    return _package_dir("afc_mujoco.scenarios", "scenarios")


def data_dir() -> Path:
    """Folder of the standards' tables (ISO 2631-1 Wk, ISO 8608 classes)."""
    return Path(__file__).resolve().parent / "data"


def resolve_mjcf(name: str | Path, relative_to: Path | None = None) -> Path:
    """Find an MJCF file: absolute, relative to ``relative_to`` (the scenario's
    folder), then in the shipped mjcf/ folder.  Returns the path even if it does
    not exist (the caller reports that with the scenario key)."""
    p = Path(name)
    if p.is_absolute():
        return p
    # anything of that name next to the scenario is the one meant (a link loop or a folder there
    # is reported as what it is, not replaced by a shipped file)
    if relative_to is not None and os.path.lexists(relative_to / p):
        return relative_to / p
    return mjcf_dir() / p


_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"))


def file_problem(path: str | Path) -> str | None:
    """None when ``path`` is a regular file (through links), else what it is, one line ending in the
    path: ``file not found: P``, ``a dangling link (to T): P``, ``a link loop: P``, ``not a regular
    file (a directory): P``, ``unreadable (Permission denied): P``."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        if os.path.islink(path):
            return f"a dangling link (to {os.readlink(path)}): {path}"
        return f"file not found: {path}"
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return f"a link loop (too many levels of symbolic links): {path}"
        if exc.errno == errno.ENOTDIR:
            return f"file not found (a part of the path is not a folder): {path}"
        return f"unreadable ({exc.strerror or exc}): {path}"
    except ValueError as exc:   # e.g. an embedded NUL
        return f"not a usable path ({exc}): {path!r}"
    if stat.S_ISREG(st.st_mode):
        return None
    kind = next((name for test, name in _KINDS if test(st.st_mode)), "not a file")
    return f"not a regular file ({kind}): {path}"


#: Folders of scenarios/ that hold study files (sweeps, identification,
#: optimisation) rather than scenarios.
STUDY_FOLDERS = ("sweeps", "studies", "league")


def resolve_named(name: str | Path, *folders: str) -> Path:
    """The file ``name`` refers to, by the one rule of every file argument (:mod:`afc_mujoco.paths`):

    1. the path as given: absolute, or relative to the working directory;
    2. else a shipped file, from any working directory: ``name`` with its leading ``scenarios/``
       (if any) taken inside the shipped scenarios folder, with or without ``.toml`` --
       ``scenarios/league/ci.toml``, ``league/ci``, ``studies/moga_pid_afc_bump_utm_rig`` --
       then the same inside each of ``folders`` ("" = scenarios/ itself), so the short name
       ``ci`` finds ``scenarios/league/ci.toml`` for the league;
    3. else ``name`` unchanged (the caller reports it as not found).
    """
    p = Path(name)
    if p.is_file() or p.is_absolute():
        return p
    root = scenarios_dir()
    parts = p.parts
    rel = Path(*parts[1:]) if len(parts) > 1 and parts[0] == "scenarios" else p
    for folder in ("", *(f for f in folders if f)):
        base = root / folder if folder else root
        for cand in (base / rel, base / f"{rel}.toml"):
            if cand.is_file():
                return cand
    return p


def shipped_scenarios() -> list[Path]:
    """Every shipped scenario file, sorted (not the study files)."""
    root = scenarios_dir()
    return sorted(p for p in root.rglob("*.toml")
                  if p.relative_to(root).parts[0] not in STUDY_FOLDERS or "data" in p.relative_to(root).parts)


def shipped_studies(folder: str) -> list[Path]:
    """Shipped study files of one kind ("sweeps" or "studies"), sorted (the
    scenarios they use, in their ``data/`` subfolder, are not studies)."""
    return sorted((scenarios_dir() / folder).glob("*.toml"))


def file_refusal(path: str | Path, what: str) -> str | None:
    """None for a regular file, else one line on what ``path`` is, for a file the scenario names as
    ``what`` ("MJCF"): ``MJCF file not found: P``, ``the MJCF is a link loop (...): P``, ``the MJCF is
    not a regular file (a character device): /dev/zero``."""
    problem = file_problem(path)
    if problem is None:
        return None
    return f"{what} {problem}" if problem.startswith("file not found") else f"the {what} is {problem}"
