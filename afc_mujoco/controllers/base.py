"""The controller plug-in point.

A controller is a policy over *sensor observations only* -- what the rig's
computer sees -- never the simulator's state.  Each control step::

    f_cmd = controller(observation)     # desired strut force [N]

``observation`` is a mapping with the keys of
:data:`afc_mujoco.rig.contract.OBSERVATION_KEYS`: ``t`` [s], ``body_acc`` and
``wheel_acc`` [m/s^2] (accelerometers zeroed at rest), ``susp_defl`` and
``body_disp`` and ``road_disp`` [m] (LVDTs), ``f_act`` [N] (strut load cell).

The output is a real number: a ``float`` (``np.float64`` included), an ``int``, a numpy real
scalar or a 0-d real array.  Anything else -- a bool, a string (``"100"`` is not 100 N), a
complex, None, a list or an array with a shape -- or an exception raised by ``__call__``,
``reset`` or ``signals`` ends the run there as a diverged one (``simulate(..., keep_going=True)``
records it; ``afc-mujoco run`` writes the other runs and exits 3), the message naming the run,
the controller, the time and the error (:class:`afc_mujoco.simulation.ControllerError`).  A NaN
or an infinite force diverges in the physics, as before.

Controllers declare their parameters as a pydantic model ``Params`` (validated
from the scenario, ``extra="forbid"``) and register by name with
:func:`register`.  Signals a controller wants in the timeseries (for instance
``mass_estimate``) are named in ``signal_names`` and returned by ``signals()``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Mapping

from ..strict import Strict

if TYPE_CHECKING:  # controllers never import MuJoCo: the nominal rig is plain data
    from ..rig.contract import RigParams

__all__ = ["Controller", "ControlContext", "ParamsBase", "register", "CONTROLLERS"]

CONTROLLERS: dict[str, type["Controller"]] = {}


class ParamsBase(Strict):
    """Base of every controller's parameter model (unknown keys refused)."""


@dataclass(frozen=True)
class ControlContext:
    """What a controller may know besides its observations.

    dt: control period [s].
    rig: the *nominal* rig (:class:`~afc_mujoco.rig.contract.RigParams`, SI,
      gravity included), compiled once per scenario from its MJCF and parameter
      set *without* the scenario's overrides -- what an engineer would type
      into the controller, not the (possibly perturbed) simulated plant.
    """

    dt: float
    rig: "RigParams"


class Controller:
    """Base class: subclasses set ``kind``, ``Params`` and implement ``__call__``."""

    kind: ClassVar[str] = ""
    Params: ClassVar[type[ParamsBase]] = ParamsBase
    signal_names: ClassVar[tuple[str, ...]] = ()
    #: True when the output never depends on the observation.
    open_loop: ClassVar[bool] = False
    #: False for controllers that drive no actuator (the passive suspension).
    needs_actuator: ClassVar[bool] = True

    def __init__(self, params: ParamsBase, context: ControlContext):
        self.params = params
        self.context = context

    def reset(self) -> None:
        """Clear internal states before a run."""

    def __call__(self, obs: Mapping[str, float]) -> float:
        """The desired strut force [N] for this control step (a real number: see the module text)."""
        raise NotImplementedError

    def signals(self) -> tuple[float, ...]:
        """Current values of ``signal_names`` (after the last call)."""
        return ()


def register(cls: type[Controller]) -> type[Controller]:
    """Class decorator: add a controller to :data:`CONTROLLERS` by its ``kind``."""
    if not cls.kind or cls.kind in CONTROLLERS:
        raise ValueError(f"controller kind {cls.kind!r} missing or registered twice")
    CONTROLLERS[cls.kind] = cls
    return cls
