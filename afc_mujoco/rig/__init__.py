"""The rig: the contract with ``mjcf/``, model compilation, and the Physics.

* :mod:`.contract` -- element names, sensors, observation keys and
  :class:`RigParams` (MuJoCo-free: controllers, sensors and faults rely on it);
* :mod:`.model` -- parameter sets, overrides, the loaded equilibrium,
  :func:`compile_rig`;
* :mod:`.physics` -- :class:`RigPhysics` and its named read-outs.

The MuJoCo parts load on first use, so ``from afc_mujoco.rig.contract import
...`` (or any name of the contract from here) never imports MuJoCo.
"""

from importlib import import_module

from .contract import *  # noqa: F401,F403
from .contract import __all__ as _contract_all

_LAZY = {"RigError": "model", "build_spec": "model", "compile_rig": "model", "load_param_set": "model",
         "param_sets": "model", "set_equilibrium": "model", "resolve_param_set": "model",
         "Diverged": "physics", "RigPhysics": "physics", "TRACE_ROW": "physics"}

__all__ = list(_contract_all) + list(_LAZY)


def __getattr__(name):
    if name in _LAZY:
        return getattr(import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
