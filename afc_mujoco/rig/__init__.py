"""The rig: the contract with ``mjcf/``, model compilation, and the Physics.

* :mod:`.contract` -- element names, sensors, observation keys and
  :class:`RigParams` (MuJoCo-free: controllers may rely on it);
* :mod:`.model` -- parameter sets, overrides, the loaded equilibrium,
  :func:`compile_rig`;
* :mod:`.physics` -- :class:`RigPhysics` and its named read-outs.
"""

from .contract import *  # noqa: F401,F403
from .contract import __all__ as _contract_all
from .model import RigError, build_spec, compile_rig, load_param_set, param_sets, set_equilibrium
from .physics import TRACE_ROW, Diverged, RigPhysics

__all__ = list(_contract_all) + ["RigError", "build_spec", "compile_rig", "load_param_set", "param_sets",
                                 "set_equilibrium", "Diverged", "RigPhysics", "TRACE_ROW"]
