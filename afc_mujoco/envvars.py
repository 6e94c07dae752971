"""The environment variables afc-mujoco reads, each checked in one place.

===========================  ==============================================================
``MUJOCO_GL``                MuJoCo's OpenGL back end for dm_control: ``egl`` (headless GPU
                             or Mesa), ``osmesa``, ``glfw`` (a window system), ``disable``
                             (no rendering; the command line's default: it renders nothing).
                             Case does not matter (``EGL`` is ``egl``).
``AFC_MUJOCO_NATIVE``        ``1``/``true``/``yes``/``on`` (default) or ``0``/``false``/``no``/
                             ``off``: the native (numba) stage callbacks, or the Python ones
``AFC_MUJOCO_BATCH_THREADS`` ``1`` or ``2``: the threads a batch steps on (default: 2 when a
                             core is idle)
===========================  ==============================================================

The command line refuses a value it does not know (one line naming the variable, exit 2)
before anything runs; the library warns and takes the default.
"""

from __future__ import annotations

import os

__all__ = ["GL_BACKENDS", "mujoco_gl", "native_switch", "batch_threads", "problems"]

#: Every value dm_control takes for MUJOCO_GL (dm_control/_render/constants.py), lower case.
GL_BACKENDS = ("egl", "osmesa", "glfw", "on", "enable", "enabled", "true", "1", "",
               "off", "disable", "disabled", "false", "0")
_ON, _OFF = ("1", "true", "yes", "on"), ("0", "false", "no", "off")


def mujoco_gl() -> str | None:
    """``MUJOCO_GL`` in the lower case dm_control reads (written back so), or None when unset;
    ValueError naming the variable for a back end dm_control does not know."""
    raw = os.environ.get("MUJOCO_GL")
    if raw is None:
        return None
    value = raw.strip().lower()
    if value not in GL_BACKENDS:
        raise ValueError(f"MUJOCO_GL={raw!r}: not a MuJoCo rendering back end; give egl, osmesa, glfw or disable")
    if value != raw:
        os.environ["MUJOCO_GL"] = value
    return value


def native_switch() -> bool:
    """``AFC_MUJOCO_NATIVE``: True (default) or False; ValueError for another value."""
    raw = os.environ.get("AFC_MUJOCO_NATIVE", "1")
    value = raw.strip().lower()
    if value in _ON:
        return True
    if value in _OFF:
        return False
    raise ValueError(f"AFC_MUJOCO_NATIVE={raw!r}: give 1 (the native callbacks, the default) or 0 (the Python ones)")


def batch_threads() -> int | None:
    """``AFC_MUJOCO_BATCH_THREADS``: 1 or 2, or None when unset; ValueError for another value."""
    raw = os.environ.get("AFC_MUJOCO_BATCH_THREADS", "").strip()
    if raw == "":
        return None
    if raw in ("1", "2"):
        return int(raw)
    raise ValueError(f"AFC_MUJOCO_BATCH_THREADS={raw!r}: give 1 or 2 (the threads a batch steps on)")


def problems() -> list[str]:
    """One line per environment variable whose value is refused (empty: all usable)."""
    out = []
    for check in (mujoco_gl, native_switch, batch_threads):
        try:
            check()
        except ValueError as exc:
            out.append(str(exc))
    return out
