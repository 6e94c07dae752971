"""Actuator adapters: how an actuator model enters the MuJoCo rig.

The physics of the actuators lives in the top-level ``actuators`` package
(MuJoCo-free).  An adapter connects one model to the ``strut`` actuator of the
rig:

* ``none``    -- no strut force at all (the passive suspension);
* ``ideal``   -- force = command [N]; with ``tau > 0`` through MuJoCo's exact
  first-order filter (``dyntype="filterexact"``, time constant tau [s]), so the
  lag state is integrated by MuJoCo with the mechanics.

The adapter protocol (used by :class:`afc_mujoco.task.RigTask`):

``spec_hook(spec)``           edit the MJCF spec before compiling;
``initialize(physics)``       set actuator states at the episode start;
``apply(action, physics)``    hand the command to the actuator (control rate);
``stage_callback(physics)``   a zero-argument callable run at every RK4 stage
                              inside MuJoCo's control callback, or None;
``install_callbacks(physics)`` install further MuJoCo callbacks; returns a
                              function that restores the previous ones, or None.
"""

from __future__ import annotations

import mujoco

from . import rig as _rig

__all__ = ["NoActuator", "IdealActuator", "make_adapter", "ADAPTERS"]


class NoActuator:
    """The passive suspension: the strut is absent (zero force whatever the command)."""

    kind = "none"
    command_name = "none"

    def spec_hook(self, spec):
        spec.actuator(_rig.STRUT).gainprm[0] = 0.0

    def initialize(self, physics):
        physics.data.ptr.ctrl[:] = 0.0

    def apply(self, action, physics):
        pass

    def stage_callback(self, physics):
        return None

    def install_callbacks(self, physics):
        return None


class IdealActuator:
    """Force = command [N], optionally through a first-order lag tau [s]."""

    kind = "ideal"
    command_name = "f_cmd [N]"

    def __init__(self, tau: float = 0.0):
        if not tau >= 0.0:
            raise ValueError(f"actuator.tau must be >= 0 [s], got {tau!r}")
        self.tau = float(tau)

    def spec_hook(self, spec):
        a = spec.actuator(_rig.STRUT)
        if self.tau > 0.0:
            a.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
            a.dynprm[0] = self.tau
            a.actdim = 1

    def initialize(self, physics):
        d = physics.data.ptr
        d.ctrl[:] = 0.0
        d.act[:] = 0.0
        self._i = physics.model.ptr.actuator(_rig.STRUT).id

    def apply(self, action, physics):
        physics.data.ptr.ctrl[self._i] = action

    def stage_callback(self, physics):
        return None

    def install_callbacks(self, physics):
        return None


ADAPTERS = {"none": NoActuator, "ideal": IdealActuator}


def make_adapter(kind: str, **params):
    """Build the adapter of an actuator kind with its parameters."""
    try:
        cls = ADAPTERS[kind]
    except KeyError:
        raise ValueError(f"unknown actuator kind {kind!r}; known: {', '.join(ADAPTERS)}") from None
    return cls(**params)
