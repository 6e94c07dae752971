"""Native (numba-compiled) stage callbacks: the road drive and the actuator ODEs.

The Python callbacks of ``afc_mujoco.task`` and ``afc_mujoco.actuation`` are the
reference; these kernels do the same arithmetic at native speed (a Python
callback costs ~6 us per RK4 stage, a compiled one ~0.1 us).  They are used
when they compile, unless switched off:

    AFC_MUJOCO_NATIVE=0      the Python callbacks (the reference)
    afc_mujoco.native.set_enabled(False)     the same, from Python

A missing numba, a compile failure or an unsupported MuJoCo layout falls back
to the Python path with one warning line; nothing runs half-native.  A damaged
cache (a truncated or overwritten cache file, which numba cannot load for the
stage callbacks) is removed and compiled anew, with one warning line.

Cold start: the first import in a fresh cache compiles the kernels (a few
seconds, :data:`COMPILE_TIME`); the cache (``__pycache__`` beside the
sources, or ``NUMBA_CACHE_DIR``) is reused by every later process, sweep
workers included.  When the package directory is read-only (an installed
wheel), the cache goes to ``$XDG_CACHE_HOME/afc-mujoco/numba``.
"""

from __future__ import annotations

import importlib
import os
import pickle
import sys
import tempfile
import time
import warnings
from pathlib import Path

__all__ = ["enabled", "set_enabled", "load", "batch_stepping", "cache_files", "COMPILE_TIME"]

def _switch() -> bool:
    from ..envvars import native_switch
    try:
        return native_switch()
    except ValueError as exc:     # the command line refuses it before this; the library warns
        warnings.warn(f"{exc}; the native callbacks stay on", stacklevel=2)
        return True


_STATE = {"enabled": _switch(),
          "module": None, "failed": False, "stepping": None, "stepping_failed": False}

#: Seconds the first :func:`load` of this process took (import + compile or cache load), or None.
COMPILE_TIME: list = [None]


def _cache_dir():
    """Give numba a writable cache when the package directory is not."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    here = Path(__file__).parent
    if os.access(here, os.W_OK):
        return
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    target = Path(base) / "afc-mujoco" / "numba"
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError:
        target = Path(tempfile.gettempdir()) / f"afc-mujoco-numba-{os.getuid()}"
        target.mkdir(parents=True, exist_ok=True)
    os.environ["NUMBA_CACHE_DIR"] = str(target)


# Before numba is first imported (it reads NUMBA_CACHE_DIR then): every kernel of the package, the
# batch's too, caches in the same place.
_cache_dir()


def enabled() -> bool:
    """True when the native callbacks are switched on *and* compiled."""
    return _STATE["enabled"] and load() is not None


def set_enabled(on: bool) -> None:
    """Switch the native callbacks on (when they compile) or off (the Python reference)."""
    _STATE["enabled"] = bool(on)


#: What numba raises when it loads a damaged cache file of a compiled callback.
_DAMAGED = (pickle.UnpicklingError, EOFError)


def cache_files() -> list[Path]:
    """numba's cache files of this package's kernels: beside the sources, or under
    ``NUMBA_CACHE_DIR`` in the folder numba names after each source folder (``<name>_<sha1 of its
    absolute path>``, numba.core.caching's ``get_suitable_cache_subpath``: no other package's)."""
    import hashlib
    sources = [Path(os.path.abspath(Path(__file__).parent.parent / name)) for name in ("native", "vectorised")]
    folders = [src / "__pycache__" for src in sources]
    root = os.environ.get("NUMBA_CACHE_DIR")
    if root:
        folders += [Path(root) / f"{src.name}_{hashlib.sha1(str(src).encode()).hexdigest()}" for src in sources]
    return sorted(f for d in folders if d.is_dir() for f in d.iterdir() if f.suffix in (".nbi", ".nbc"))


def _import_kernels():
    """``callbacks``, compiled or loaded from the cache; a damaged cache is removed and compiled anew."""
    try:
        module = importlib.import_module(f"{__name__}.callbacks")
    except _DAMAGED as exc:
        for f in cache_files():
            f.unlink(missing_ok=True)
        for name in [m for m in sys.modules if m.startswith(f"{__name__}.")]:
            del sys.modules[name]      # half-imported from the damaged cache
        warnings.warn(f"afc_mujoco.native: the compiled-code cache was damaged ({type(exc).__name__}: {exc}); "
                      "removed, compiling anew", RuntimeWarning, stacklevel=3)
        module = importlib.import_module(f"{__name__}.callbacks")
    return module


def load():
    """The compiled ``callbacks`` module, or None (after one warning) when it cannot be built."""
    if _STATE["module"] is not None or _STATE["failed"]:
        return _STATE["module"]
    t0 = time.perf_counter()
    try:
        _cache_dir()
        callbacks = _import_kernels()
        callbacks.control.ctypes  # noqa: B018 -- compiled (or loaded from the cache) here
        callbacks.act_dyn.ctypes  # noqa: B018
    except Exception as exc:  # numba missing or broken, LLVM failure, an unknown MuJoCo layout
        _STATE["failed"] = True
        warnings.warn(f"afc_mujoco.native: native stage callbacks unavailable ({type(exc).__name__}: "
                      f"{str(exc).splitlines()[0] if str(exc) else ''}); using the Python callbacks",
                      RuntimeWarning, stacklevel=2)
        return None
    COMPILE_TIME[0] = time.perf_counter() - t0
    _STATE["module"] = callbacks
    return callbacks


def batch_stepping():
    """The batch's native physics step (:mod:`.stepping`: MuJoCo's C functions called from compiled
    code), or None (after one warning) when MuJoCo's shared library cannot be bound; a batch then runs
    every case on the single path."""
    if not enabled():
        return None
    if _STATE["stepping"] is None and not _STATE["stepping_failed"]:
        try:
            from . import stepping as module
            _STATE["stepping"] = module
        except Exception as exc:  # no MuJoCo shared library beside the bindings, an unknown symbol
            _STATE["stepping_failed"] = True
            warnings.warn(f"afc_mujoco.native: the batched physics step is unavailable ({type(exc).__name__}: "
                          f"{str(exc).splitlines()[0] if str(exc) else ''}); batches run on the single path",
                          RuntimeWarning, stacklevel=2)
    return _STATE["stepping"]
