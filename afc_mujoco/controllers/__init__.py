"""Controllers by name (see :mod:`afc_mujoco.controllers.base` for the protocol).

Registered kinds: ``passive``, ``pid``, ``skyhook``, ``afc``, ``pid_afc``,
``skyhook_afc`` and ``schedule`` (controllers switched by time within a run).
"""

from .base import CONTROLLERS, ControlContext, Controller, ParamsBase, register
from . import passive, pid, skyhook, afc, schedule, force_reference  # noqa: F401  (register)

__all__ = ["CONTROLLERS", "ControlContext", "Controller", "ParamsBase", "register", "make_controller"]


def make_controller(kind: str, params: dict, context: ControlContext) -> Controller:
    """Instantiate a registered controller from validated parameters."""
    cls = CONTROLLERS[kind]
    return cls(cls.Params(**params), context)
