"""The contract between ``mjcf/`` and the package, MuJoCo-free.

Every name the code relies on in the MJCF is here, once: the bodies, joints,
tendons and actuators of the quarter-car corner, the sensors and the
observation a controller sees.  :class:`RigParams` is the physical data of a
compiled rig (SI), read from the model and handed to controllers as the
*nominal* rig, so no controller needs MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "PARAM_NAMES", "BODY", "WHEEL", "PISTON", "BODY_Z", "WHEEL_Z", "ROAD_Z", "JOINTS",
    "SUSPENSION", "TYRE", "STRUT", "ROAD_DRIVE", "SENSORS", "ACCELEROMETERS",
    "OBSERVATION_KEYS", "TRACE_COLUMNS", "REQUIRED_ELEMENTS", "RigParams",
]

#: Names a scenario may set in ``[rig]`` (SI): masses [kg], stiffnesses [N/m],
#: damping [N s/m], bump-stop travel [m].
PARAM_NAMES = ("sprung_mass", "unsprung_mass", "k_s", "b_s", "k_t", "travel_limit")

# Bodies, joints, tendons and actuators of mjcf/quarter_car.xml and mjcf/rig.xml.
BODY, WHEEL, PISTON = "sprung_mass", "wheel", "road_piston"
BODY_Z, WHEEL_Z, ROAD_Z = "body_z", "wheel_z", "road_z"
JOINTS = (BODY_Z, WHEEL_Z, ROAD_Z)
SUSPENSION, TYRE = "suspension", "tyre"
STRUT, ROAD_DRIVE = "strut", "road_drive"

#: The rig's MJCF sensors (accelerometers read 3 axes; the others one value).
SENSORS = ("body_acc", "wheel_acc", "susp_defl", "body_disp", "road_disp", "f_act")
#: The sensors that read acceleration (their z axis is used, zeroed at rest).
ACCELEROMETERS = ("body_acc", "wheel_acc")

#: What a controller sees each control step (sensor readings, SI):
#: ``t`` [s], ``body_acc`` / ``wheel_acc`` [m/s^2] (zeroed at rest),
#: ``susp_defl`` / ``body_disp`` / ``road_disp`` [m] (LVDTs), ``f_act`` [N].
OBSERVATION_KEYS = ("t",) + SENSORS

#: Ground-truth columns of the trace, in order (SI).
TRACE_COLUMNS = ("t", "z_r", "z_s", "z_u", "body_acc", "susp_defl", "tyre_defl",
                 "tyre_force", "f_act", "f_cmd")

#: (element kind, name) pairs a rig MJCF must define.
REQUIRED_ELEMENTS = (("body", BODY), ("body", WHEEL), ("body", PISTON),
                     ("joint", BODY_Z), ("joint", WHEEL_Z), ("joint", ROAD_Z),
                     ("tendon", SUSPENSION), ("tendon", TYRE),
                     ("actuator", STRUT), ("actuator", ROAD_DRIVE)) + tuple(("sensor", s) for s in SENSORS)


@dataclass(frozen=True)
class RigParams:
    """Physical values of a compiled rig, read from the model (SI)."""

    sprung_mass: float      # m_s [kg]
    unsprung_mass: float    # m_u [kg]
    k_s: float              # [N/m]
    b_s: float              # [N s/m]
    k_t: float              # [N/m]
    gravity: float          # |g| [m/s^2]
    tyre_rest: float        # static tyre compression L0 [m]
    travel_limit: float | None  # [m]

    @property
    def static_tyre_load(self) -> float:
        """(m_s + m_u) g [N]: the tyre force at equilibrium."""
        return (self.sprung_mass + self.unsprung_mass) * self.gravity

    @classmethod
    def from_model(cls, model) -> "RigParams":
        """Read the values of a compiled ``mujoco.MjModel`` (subtree masses, so
        payload bodies added in the MJCF count)."""
        s, t = model.tendon(SUSPENSION).id, model.tendon(TYRE).id
        limited = bool(model.tendon_limited[s])
        return cls(
            sprung_mass=float(model.body_subtreemass[model.body(BODY).id]),
            unsprung_mass=float(model.body_subtreemass[model.body(WHEEL).id]),
            k_s=float(model.tendon_stiffness[s]),
            b_s=float(model.tendon_damping[s]),
            k_t=float(model.tendon_stiffness[t]),
            gravity=float(-model.opt.gravity[2]),
            tyre_rest=float(model.tendon_lengthspring[t, 0]),
            travel_limit=float(model.tendon_range[s, 1]) if limited else None,
        )

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}
