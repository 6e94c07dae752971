"""Controllers by name (see :mod:`afc_mujoco.controllers.base` for the protocol).

Every module of this package is imported here, and each registers its
controllers with ``@register``: adding a controller is adding a module.
``afc-mujoco list`` shows the registered kinds.
"""

import importlib
import pkgutil

from .base import CONTROLLERS, ControlContext, Controller, ParamsBase, register

for _m in sorted(m.name for m in pkgutil.iter_modules(__path__)):
    if _m != "base":
        importlib.import_module(f"{__name__}.{_m}")

__all__ = ["CONTROLLERS", "ControlContext", "Controller", "ParamsBase", "register", "make_controller"]


def make_controller(kind: str, params: dict, context: ControlContext) -> Controller:
    """Instantiate a registered controller from validated parameters."""
    cls = CONTROLLERS[kind]
    return cls(cls.Params(**params), context)
