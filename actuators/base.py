"""The actuator model protocol: what the rig adapter may rely on.

Sign convention (all models): ``stroke`` = z_s - z_u [m], the suspension
deflection from the loaded static equilibrium (positive = extension);
``stroke_velocity`` = z_s' - z_u' [m/s]; ``force`` > 0 pushes the sprung and
unsprung masses apart (+f on the body, -f on the wheel), i.e. f_a of the
seed's eq. (1):  m_s z_s'' = -k_s (z_s - z_u) - b_s (z_s' - z_u') + f_a.

``derivative`` and ``force`` are pure functions of their arguments (MuJoCo's
RK4 evaluates them at four trial states per step) and work on plain Python
floats: index the state sequence once, return a list.
"""

from __future__ import annotations

from typing import Protocol, Sequence, runtime_checkable

__all__ = ["ActuatorModel", "MODELS", "register_model"]


@runtime_checkable
class ActuatorModel(Protocol):
    """An actuator between sprung and unsprung mass, with its own states.

    Attributes:
      name: registry name (``actuators.MODELS``), e.g. "hydraulic".
      n_states: number of states (>= 1); the last is not necessarily the force.
      state_names: one name with unit per state, e.g. ("P_L [Pa]", "x_v [m]").
      command_name: the command with unit, e.g. "i_v [A]".
      command_range: (low, high) of the command; derivative clips to it.
      state_bounds: ((low, high), ...) per state: the admissible set that the
        derivative never pushes a state out of (+-inf where unbounded).  An
        integrator that projects onto it after each step (MuJoCo ``actlimited``)
        removes the overshoot a fixed step can make at a hard bound.
      recommended_timestep: the largest fixed RK4 step [s] this model alone (under
        prescribed stroke motion) is stable at over its typical operating points,
        halved as margin; see ``actuators.stability``.
      params: the frozen parameter dataclass the model was built from.
      force_scale: F_ref [N], the force the fully open valve can hold; the
        force loop normalises its error by it.
      supply_pressure_param: name of the parameter that a supply-pressure
        fault scales (e.g. "supply_pressure"), or None if the model has no
        supply.
      supports_flow_feedforward: True if the model also offers, for the force
        loop's ``compensation = "flow"``, ``feedforward_lead`` (the valve lag [s]
        the feed-forward leads by) and ``flow_feedforward(stroke_velocity [m/s],
        force [N], gain [-]) -> command``: the command whose valve opening
        supplies ``gain`` x the flow the stroke draws.
    """

    name: str
    n_states: int
    state_names: tuple[str, ...]
    command_name: str
    command_range: tuple[float, float]
    state_bounds: tuple[tuple[float, float], ...]
    recommended_timestep: float
    force_scale: float
    supply_pressure_param: str | None
    supports_flow_feedforward: bool

    def initial_state(self, stroke: float = 0.0) -> list[float]:
        """States at rest at zero command and the given stroke [m] (zero force)."""
        ...

    def derivative(self, states: Sequence[float], command: float, stroke: float,
                   stroke_velocity: float) -> list[float]:
        """Time derivative of the states [unit/s] for a command, stroke [m], stroke velocity [m/s]."""
        ...

    def force(self, states: Sequence[float]) -> float:
        """Actuator force [N] along the suspension, > 0 pushes body and wheel apart."""
        ...

    def pressure_force(self, states: Sequence[float]) -> tuple[float, float, float] | None:
        """(A_a P_a - A_b P_b [N], A_a [m^2], A_b [m^2]) from the pressure states: what
        pressure transducers give (no seal friction); None for a model without chambers."""
        ...


#: Registry: model name -> class (each has ``from_params(param_set, **overrides)``),
#: filled by :func:`register_model` in the import order of ``actuators/__init__.py``.
MODELS: dict[str, type] = {}


def register_model(name: str):
    """Class decorator: register an actuator model class under ``name`` (its ``name``)."""
    def register(cls):
        if name in MODELS:
            raise ValueError(f"actuator model {name!r} is registered twice")
        if getattr(cls, "name", name) != name:
            raise ValueError(f"actuator model {cls.__name__}.name is {cls.name!r}, registered as {name!r}")
        MODELS[name] = cls
        return cls
    return register
