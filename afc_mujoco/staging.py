"""Output folders put in place as a whole: checked first, staged privately, swapped in at the end.

A command that writes a folder of results (``afc-mujoco run --out DIR``):

1. :func:`check_out_dir` before any work: ``DIR`` can be made and written
   (its nearest existing ancestor is a writable folder on a writable file
   system), is not a file, is not ``.``/``..``/the current folder, its name
   leaves room for the staging names, and an existing ``DIR`` is empty or a
   previous output *of the same command* (its ``manifest.json`` says which,
   :func:`folder_command`) -- a re-run replaces it whole, so a folder of other
   files, or a sweep's or a league's folder given to ``run``, is refused rather
   than deleted.  Every command (run, sweep, optimise, league, identify,
   response) writes its folder this way (:func:`write_folder`); single-file
   outputs (``tune-force``, ``train-fnafc``) are checked by :func:`check_out_file`
   and written by :func:`afc_mujoco.fileio.atomic_write`.
2. :class:`StagedFolder` writes every file into a private folder beside
   ``DIR`` made by :func:`tempfile.mkdtemp` (mode 0o700, unpredictable name
   ``.<DIR name>.staging-<pid>-<random>``; nothing in it existed before, so no
   planted link is followed), and on success swaps it in for ``DIR`` in one
   ``renameat2(RENAME_EXCHANGE)`` where the system has it (else ``DIR`` is moved
   aside and the staging folder renamed in its place), then removes the old
   folder.  The previous ``DIR`` stays intact until the new one is complete;
   old and new files never mix; two commands into one ``DIR`` each leave one
   complete set.
3. On failure or interruption the staging folder is removed (Ctrl-C and SIGTERM
   are held back while folders are made, swapped and removed).  A SIGKILL leaves
   at most the staging folder; the next command that writes into the same parent
   removes every staging folder there whose process (the pid in the name) is gone.

Any ``OSError`` while writing becomes one :class:`OutputError` naming the path.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import errno
import os
import re
import shutil
import signal
import stat
import tempfile
import threading
from pathlib import Path

from .errors import ScenarioError

__all__ = ["OutputError", "check_out_dir", "check_out_file", "folder_command", "manifest_command", "StagedFolder",
           "write_folder", "write_file",
           "signals_held", "STAGING_MARK", "COMMANDS"]

#: Infix of the staging and set-aside folders' names (``.<name>.staging-<pid>-<random>``).
STAGING_MARK = ".staging-"
#: Characters the staging name adds to the folder's name (mark, pid, mkdtemp's 8 random).
_NAME_ROOM = 1 + len(STAGING_MARK) + 10 + 1 + 8


#: The commands that write an output folder, as their manifests name them (``"command"``).
COMMANDS = ("run", "sweep", "optimise", "league", "identify", "response")

#: A manifest written before manifests named their command: the keys that tell which command
#: wrote it (checked in this order).
_LEGACY_KEYS = (("sweep", "sweep_sha256"), ("league", "suite_sha256"), ("response", "lines_hz"),
                ("identify", "training_seeds"), ("optimise", "study_sha256"), ("run", "scenario_sha256"),
                ("run", "validated_scenario"), ("run", "scenario_as_set"))


def manifest_command(doc) -> str | None:
    """The command that wrote a manifest document: its ``"command"``, else (a manifest from
    before manifests named it) told by its keys; None: not a manifest of afc-mujoco's."""
    if not isinstance(doc, dict):
        return None
    if doc.get("command") in COMMANDS:
        return doc["command"]
    return next((command for command, key in _LEGACY_KEYS if key in doc), None)


def folder_command(folder: str | os.PathLike) -> str | None:
    """The command whose output ``folder`` is, from its ``manifest.json`` (None: no readable
    manifest of afc-mujoco's: not an output folder)."""
    import json
    path = Path(folder) / "manifest.json"
    try:
        if not stat.S_ISREG(os.lstat(path).st_mode) or os.path.getsize(path) > 64 * 2 ** 20:
            return None
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except (OSError, ValueError):
        return None
    return manifest_command(doc)


class OutputError(OSError):
    """Writing an output failed (full disk, I/O error, permissions); the message names the path."""


def _fail(out: Path, msg: str) -> ScenarioError:
    shown = os.fspath(out)
    if not shown.isprintable():     # a new line or a control character: shown escaped, on one line
        shown = repr(shown)
    return ScenarioError([f"--out {shown}: {msg}"])


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def _nearest_existing(path: Path) -> Path:
    """``path`` or its nearest ancestor that exists (as a link or anything else)."""
    while not os.path.lexists(path):
        path = path.parent
    return path


def _unwritable(folder: Path) -> str | None:
    """Why nothing can be made in the existing ``folder``, or None."""
    if os.statvfs(folder).f_flag & os.ST_RDONLY:
        return f"{folder} is on a read-only file system"
    if not os.access(folder, os.W_OK | os.X_OK):
        return f"{folder} is not writable"
    return None


def check_out_dir(out: str | os.PathLike, command: str = "run") -> Path:
    """Refuse (:class:`~afc_mujoco.errors.ScenarioError`, one line) an output folder that
    cannot be made, written or replaced whole by ``command``; returns it as an absolute path."""
    raw = os.fspath(out)
    if raw.strip() == "":
        raise _fail(Path(raw), "empty path; give a folder name")
    if "\0" in raw:
        raise _fail(Path(raw.replace("\0", "\\0")), "the path holds a NUL character")
    out = Path(os.path.abspath(raw))
    if Path(raw).name in ("", ".", "..") or out == Path(os.path.abspath(os.curdir)) or out.parent == out:
        raise _fail(Path(raw), "not a folder of its own (it would be replaced whole); give a new folder name")
    if out in Path(os.path.abspath(os.curdir)).parents:
        raise _fail(Path(raw), "contains the current folder; give a new folder name")
    existing = _nearest_existing(out)
    limit = _name_max(existing if existing.is_dir() else existing.parent)
    for part in out.relative_to(existing).parts if existing != out else ():
        if len(os.fsencode(part)) > limit:
            raise _fail(Path(raw), f"folder name {part[:40]!r}... is {len(os.fsencode(part))} bytes; "
                                   f"at most {limit} on this file system")
    if len(os.fsencode(out.name)) + _NAME_ROOM > limit:
        raise _fail(Path(out.name[:40] + "..."), f"folder name is {len(os.fsencode(out.name))} bytes; at most "
                               f"{limit - _NAME_ROOM} (room for the staging name)")
    try:
        st = os.stat(existing)
    except OSError as exc:
        raise _fail(Path(raw), f"cannot check {existing}: {exc.strerror}") from None
    if not stat.S_ISDIR(st.st_mode):
        where = "is a file" if existing == out else f"{existing} is a file, not a folder"
        raise _fail(Path(raw), where)
    if existing == out:
        try:
            entries = os.listdir(out)
        except OSError as exc:
            raise _fail(Path(raw), f"cannot list it: {exc.strerror}") from None
        if entries:
            owner = folder_command(out)
            what = "a run folder" if command == "run" else f"an output folder of `afc-mujoco {command}`"
            if owner is None:
                raise _fail(Path(raw), f"exists and is not {what} (no manifest.json of afc-mujoco's; "
                                       f"{len(entries)} entries); `afc-mujoco {command}` replaces its folder "
                                       "whole: give a new or empty folder")
            if owner != command:
                raise _fail(Path(raw), f"holds the output of `afc-mujoco {owner}` (its manifest.json says so); "
                                       f"`afc-mujoco {command}` would replace it whole: give a new or empty folder")
        existing = out.parent
    problem = _unwritable(existing)
    if problem:
        raise _fail(Path(raw), problem)
    return out


def check_out_file(out: str | os.PathLike, flag: str = "--out") -> Path:
    """Refuse (one line) an output *file* that cannot be written: an existing folder, a parent
    that is a file or not writable, a name too long; returns it as an absolute path.  The file
    itself is then written by :func:`afc_mujoco.fileio.atomic_write` (never through a link)."""
    raw = os.fspath(out)
    fail = (lambda msg: ScenarioError([f"{flag} {raw if raw.isprintable() else repr(raw)}: {msg}"]))
    if raw.strip() == "" or "\0" in raw:
        raise fail("not a file name")
    path = Path(os.path.abspath(raw))
    if raw.endswith(os.sep) or os.path.isdir(path):
        raise fail("is a folder; give the file to write")
    existing = _nearest_existing(path.parent)
    if not os.path.isdir(existing):
        raise fail(f"{existing} is a file, not a folder")
    limit = _name_max(existing)
    for part in (*path.parent.relative_to(existing).parts, path.name):
        if len(os.fsencode(part)) + (_NAME_ROOM if part == path.name else 0) > limit:
            raise fail(f"name {part[:40]!r}... is too long for this file system")
    problem = _unwritable(existing)
    if problem:
        raise fail(problem)
    return path


# ---- signals -------------------------------------------------------------------

_HELD = {signal.SIGINT, signal.SIGTERM}


@contextlib.contextmanager
def signals_held():
    """Hold Ctrl-C and SIGTERM back for the block (they are delivered when it ends)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


# ---- the swap ------------------------------------------------------------------

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _libc_renameat2():
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    return fn


_renameat2 = _libc_renameat2()


def _exchange(a: Path, b: Path) -> bool:
    """Swap two existing paths atomically; False where the system cannot."""
    if _renameat2 is None:
        return False
    if _renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        return False
    if err == errno.ENOENT:
        raise FileNotFoundError(err, os.strerror(err), str(b))
    raise OSError(err, os.strerror(err), str(b))


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale(parent: Path) -> None:
    """Remove the staging folders in ``parent`` left by processes that are gone (a SIGKILL)."""
    pattern = re.compile(r"\..+" + re.escape(STAGING_MARK) + r"(\d+)-[^/]+")
    try:
        entries = os.listdir(parent)
    except OSError:
        return
    for entry in entries:
        m = pattern.fullmatch(entry)
        if m and int(m.group(1)) != os.getpid() and not _pid_alive(int(m.group(1))) \
                and os.path.isdir(parent / entry) and not os.path.islink(parent / entry):
            shutil.rmtree(parent / entry, ignore_errors=True)


class StagedFolder:
    """``with StagedFolder(out, command) as stage: stage.write(name, data) ...``: files go to a
    private folder that replaces ``out`` as a whole when the block ends without error.
    ``command``: the command writing it (``"run"``, ``"sweep"``, ...; see :func:`check_out_dir`)."""

    def __init__(self, out: str | os.PathLike, command: str = "run"):
        if command not in COMMANDS:
            raise ValueError(f"command must be one of {COMMANDS}, got {command!r}")
        self.out = Path(os.path.abspath(out))
        self.command = command
        self.path: Path | None = None
        self.files: list[str] = []

    def __enter__(self) -> "StagedFolder":
        check_out_dir(self.out, self.command)
        parent = self.out.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
            remove_stale(parent)
            with signals_held():
                self.path = Path(tempfile.mkdtemp(prefix=f".{self.out.name}{STAGING_MARK}{os.getpid()}-",
                                                  dir=parent))
        except OSError as exc:
            raise self._error(exc, parent) from None
        return self

    def _error(self, exc: OSError, path: Path) -> OutputError:
        return OutputError(exc.errno, f"cannot write {path}: {exc.strerror or exc}")

    def target(self, name: str) -> Path:
        """Where ``name`` goes in the staging folder (for writers that need a path)."""
        return self.path / name

    def write(self, name: str, data: bytes | str) -> Path:
        """Write one file (atomically within the staging folder); returns its final path.
        ``name`` may name a sub-folder (``"tuned/pid.toml"``), made inside the staging folder."""
        from .fileio import atomic_write
        rel = Path(name)
        if rel.is_absolute() or ".." in rel.parts or not rel.parts:
            raise ValueError(f"an output file name stays inside its folder, got {name!r}")
        try:
            if len(rel.parts) > 1:
                (self.path / rel.parent).mkdir(parents=True, exist_ok=True)
            atomic_write(self.path / rel, data)
        except OSError as exc:
            raise self._error(exc, self.out / name) from None
        self.files.append(name)
        return self.out / name

    def write_all(self, files: dict[str, bytes | str]) -> list[Path]:
        """:meth:`write` every ``{name: content}`` in order; returns their final paths."""
        return [self.write(name, data) for name, data in files.items()]

    def __exit__(self, kind, exc, tb) -> None:
        if kind is None:
            try:
                self._commit()
            except OSError as err:
                self._discard()
                raise self._error(err, self.out) from None
        else:
            self._discard()

    def _discard(self) -> None:
        with signals_held():
            if self.path is not None:
                shutil.rmtree(self.path, ignore_errors=True)
                self.path = None

    def _commit(self) -> None:
        trash = []               # previous folders, removed once the new one is in place
        with signals_held():
            try:
                for _ in range(100):     # another command may swap in between: try again
                    if not os.path.lexists(self.out):
                        try:
                            os.rename(self.path, self.out)
                        except OSError as exc:
                            if exc.errno in (errno.EEXIST, errno.ENOTEMPTY):
                                continue
                            raise
                        self.path = None
                        return
                    try:
                        if _exchange(self.path, self.out):
                            trash.append(self.path)      # it holds the previous folder now
                            self.path = None
                            return
                    except FileNotFoundError:
                        continue
                    aside = Path(tempfile.mkdtemp(prefix=f".{self.out.name}{STAGING_MARK}{os.getpid()}-",
                                                  dir=self.out.parent))
                    trash.append(aside)
                    try:
                        os.replace(self.out, aside)      # a folder onto an empty folder
                    except FileNotFoundError:
                        continue
                raise OSError(errno.EBUSY, "other commands keep replacing it", str(self.out))
            finally:
                if self.path is not None and trash and not os.path.lexists(self.out):
                    with contextlib.suppress(OSError):   # failed between the two renames: put it back
                        os.rename(trash.pop(), self.out)
                for folder in trash:   # (a --out that was a link was swapped as the link)
                    if os.path.islink(folder):
                        os.unlink(folder)
                    else:
                        shutil.rmtree(folder, ignore_errors=True)


def write_file(out: str | os.PathLike, data: bytes | str) -> Path:
    """Write a command's single output file (checked first by :func:`check_out_file`): its folder
    made, the file put in place whole and never through a link (:func:`afc_mujoco.fileio.atomic_write`);
    a failure is one :class:`OutputError` naming ``out``."""
    from .fileio import atomic_write
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(out, data)
    except OSError as exc:
        raise OutputError(exc.errno, f"cannot write {out}: {exc.strerror or exc}") from None
    return out


def write_folder(out: str | os.PathLike, files: dict[str, bytes | str], command: str) -> list[Path]:
    """Write a command's whole output folder at once: every ``{name: content}`` (names may hold
    a sub-folder) staged privately, then put in place whole (:class:`StagedFolder`)."""
    with StagedFolder(out, command) as stage:
        return stage.write_all(files)
