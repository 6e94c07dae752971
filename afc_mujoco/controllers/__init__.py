"""Controllers by name (see :mod:`afc_mujoco.controllers.base` for the protocol)."""

from .base import CONTROLLERS, ControlContext, Controller, ParamsBase, register
from . import passive  # noqa: F401  (registers)

__all__ = ["CONTROLLERS", "ControlContext", "Controller", "ParamsBase", "register", "make_controller"]


def make_controller(kind: str, params: dict, context: ControlContext) -> Controller:
    """Instantiate a registered controller from validated parameters."""
    cls = CONTROLLERS[kind]
    return cls(cls.Params(**params), context)
