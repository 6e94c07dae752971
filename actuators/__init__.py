"""Actuator physics of the active suspension: ideal, hydraulic and pneumatic struts.

Numpy/math only -- no MuJoCo, no control.  Every model follows the
:class:`~actuators.base.ActuatorModel` protocol (states, pure ``derivative``
and ``force``) and is built from a parameter file beside the code
(``actuators/params/<model>_<set>.toml``, SI, each value with unit and source)::

    import actuators
    strut = actuators.load("hydraulic")                        # default set
    strut = actuators.load("hydraulic", "seed_printed")        # alpha as printed
    strut = actuators.load("pneumatic", supply_pressure=8e5)   # an override

A new actuator is one module here (a class following the protocol, with
``from_params``) and one parameter file ``params/<name>_default.toml``, registered
with ``@register_model("<name>")`` and imported below; the rig, the force loop and the scenarios take their kinds
and everything model-specific (force scale, pressure reading, supply pressure,
flow feed-forward) from the registry and the model.

Modules: ``base`` (protocol), ``parameters`` (files in params/ -> validated dataclasses),
``ideal``, ``hydraulic``, ``pneumatic``, ``orifice`` (compressible mass flow),
``stability`` (stiffness, largest stable RK4 step).
"""

from __future__ import annotations

from .base import MODELS, ActuatorModel, register_model
# The models register themselves on import, in this order (the order of the
# scenario's actuator kinds and of the messages listing them).
from .ideal import IdealActuator, IdealParams
from .hydraulic import HydraulicActuator, HydraulicParams
from .orifice import mass_flow
from .parameters import param_sets
from .pneumatic import PneumaticActuator, PneumaticParams
from .stability import max_stable_timestep

__all__ = ["ActuatorModel", "MODELS", "register_model", "DEFAULT_PARAM_SET", "available", "load", "param_sets",
           "IdealActuator", "HydraulicActuator", "PneumaticActuator",
           "IdealParams", "HydraulicParams", "PneumaticParams", "mass_flow",
           "max_stable_timestep"]

#: Parameter set used when ``load`` is given none.
DEFAULT_PARAM_SET = "default"


def available() -> tuple[str, ...]:
    """Names of the registered actuator models."""
    return tuple(MODELS)


def load(name: str, param_set: str | None = None, **overrides) -> ActuatorModel:
    """Build actuator ``name`` from its parameter set (default "default") and overrides.

    Raises ValueError for an unknown model or parameter set, an unknown override
    key or a nonphysical value (the message names the key).
    """
    try:
        cls = MODELS[name]
    except KeyError:
        raise ValueError(f"unknown actuator model {name!r}; known: {', '.join(MODELS)}") from None
    return cls.from_params(DEFAULT_PARAM_SET if param_set is None else param_set, **overrides)
