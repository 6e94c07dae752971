"""The rig: MJCF loading with named parameter overrides, and the Physics read-outs.

Every physical value downstream is read from the *compiled* model
(:class:`RigParams.from_model`), never typed again in Python: varying the rig is
editing ``mjcf/*.xml`` or overriding a named parameter in a scenario.

Named parameters (SI): ``sprung_mass`` [kg], ``unsprung_mass`` [kg], ``k_s``
[N/m], ``b_s`` [N s/m], ``k_t`` [N/m], ``travel_limit`` [m] (bump stops at
±travel_limit on the suspension deflection; ``None`` = off).

The spring rest lengths are derived when the model loads so that qpos = 0 is the
loaded static equilibrium: suspension ``L0 = m_s g / k_s`` (the spring carries
the body), tyre ``L0 = (m_s + m_u) g / k_t`` (the tyre carries both).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import mujoco
import numpy as np
from dm_control.mujoco import Physics, wrapper

from . import assets

__all__ = [
    "PARAM_NAMES",
    "RigError",
    "Diverged",
    "RigParams",
    "RigPhysics",
    "param_sets",
    "load_param_set",
    "build_spec",
    "compile_rig",
]

#: Names a scenario may override in ``[rig.params]`` / ``rig.overrides``.
PARAM_NAMES = ("sprung_mass", "unsprung_mass", "k_s", "b_s", "k_t", "travel_limit")

# MJCF element names the package relies on (the contract with mjcf/).
BODY, WHEEL, PISTON = "sprung_mass", "wheel", "road_piston"
BODY_Z, WHEEL_Z, ROAD_Z = "body_z", "wheel_z", "road_z"
SUSPENSION, TYRE = "suspension", "tyre"
STRUT, ROAD_DRIVE = "strut", "road_drive"
SENSORS = ("body_acc", "wheel_acc", "susp_defl", "body_disp", "road_disp", "f_act")


class RigError(ValueError):
    """The MJCF or a rig parameter is unusable; the message names file and key."""


class Diverged(RuntimeError):
    """A control step produced a bad state: it started at ``time`` [s] and
    ended at ``end`` [s]; ``warnings`` names what was wrong."""

    def __init__(self, time: float, end: float, warnings: list[str]):
        self.time, self.end, self.warnings = time, end, warnings
        super().__init__(f"{', '.join(warnings)} in the control step from t = {time:.6f} s to {end:.6f} s")


def param_sets() -> list[str]:
    """Names of the shipped parameter sets (mjcf/params/*.toml)."""
    return sorted(p.stem for p in (assets.mjcf_dir() / "params").glob("*.toml"))


def load_param_set(name: str) -> dict[str, float]:
    """Read a named parameter set; raises :class:`RigError` for an unknown name."""
    path = assets.mjcf_dir() / "params" / f"{name}.toml"
    if not path.is_file():
        raise RigError(f"unknown parameter set {name!r}; known: {', '.join(param_sets())}")
    with path.open("rb") as f:
        values = tomllib.load(f)
    unknown = set(values) - set(PARAM_NAMES)
    if unknown:
        raise RigError(f"{path}: unknown parameter(s) {sorted(unknown)}; allowed: {PARAM_NAMES}")
    return values


def _check_param(key: str, value) -> None:
    if key == "travel_limit":
        if value is not None and not (np.isfinite(value) and value > 0):
            raise RigError(f"travel_limit must be a positive length [m] or none, got {value!r}")
        return
    if not isinstance(value, (int, float)) or not np.isfinite(value):
        raise RigError(f"{key} must be a finite number, got {value!r}")
    if key in ("sprung_mass", "unsprung_mass", "k_t") and value <= 0:
        raise RigError(f"{key} must be > 0, got {value!r}")
    if key in ("k_s", "b_s") and value < 0:
        raise RigError(f"{key} must be >= 0, got {value!r}")


def build_spec(
    mjcf: str | Path | None = None,
    params: Mapping[str, float | None] | None = None,
) -> mujoco.MjSpec:
    """Parse the rig MJCF and apply named parameters (not yet the equilibrium).

    Args:
      mjcf: path of the scene file [default: the shipped mjcf/rig.xml].
      params: named parameters (see :data:`PARAM_NAMES`), SI units.
    """
    path = Path(mjcf) if mjcf is not None else assets.mjcf_dir() / "rig.xml"
    if not path.is_file():
        raise RigError(f"MJCF file not found: {path}")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # mujoco raises ValueError with the parser's text
        raise RigError(f"{path}: cannot parse MJCF: {exc}") from None
    for name, kind in ((BODY, "body"), (WHEEL, "body"), (PISTON, "body"), (SUSPENSION, "tendon"),
                       (TYRE, "tendon"), (STRUT, "actuator"), (ROAD_DRIVE, "actuator")):
        if getattr(spec, kind)(name) is None:
            raise RigError(f"{path}: the rig needs a {kind} named {name!r}")
    for key, value in (params or {}).items():
        if key not in PARAM_NAMES:
            raise RigError(f"unknown rig parameter {key!r}; allowed: {', '.join(PARAM_NAMES)}")
        _check_param(key, value)
        if key == "sprung_mass":
            spec.body(BODY).mass = float(value)
        elif key == "unsprung_mass":
            spec.body(WHEEL).mass = float(value)
        elif key == "k_s":
            spec.tendon(SUSPENSION).stiffness[0] = float(value)
        elif key == "b_s":
            spec.tendon(SUSPENSION).damping[0] = float(value)
        elif key == "k_t":
            spec.tendon(TYRE).stiffness[0] = float(value)
        elif key == "travel_limit":
            t = spec.tendon(SUSPENSION)
            if value is None:
                t.limited = mujoco.mjtLimited.mjLIMITED_FALSE
            else:
                t.limited = mujoco.mjtLimited.mjLIMITED_TRUE
                t.range = [-float(value), float(value)]
    return spec


def set_equilibrium(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Set the spring rest lengths so that qpos = 0 is the loaded static
    equilibrium, and compile.  Masses come from a first compile (subtree masses,
    so an MJCF that adds payload bodies to the body or wheel stays right)."""
    model = spec.compile()
    g = float(-model.opt.gravity[2])
    m_s = float(model.body_subtreemass[model.body(BODY).id])
    m_u = float(model.body_subtreemass[model.body(WHEEL).id])
    k_s = float(model.tendon_stiffness[model.tendon(SUSPENSION).id])
    k_t = float(model.tendon_stiffness[model.tendon(TYRE).id])
    if k_s > 0:
        spec.tendon(SUSPENSION).springlength = [m_s * g / k_s, m_s * g / k_s]
    # k_s = 0 (a rig without a suspension spring) cannot carry the body: the
    # equilibrium is then not at zero and the run shows the body settling.
    spec.tendon(TYRE).springlength = [(m_s + m_u) * g / k_t, 1000.0]
    return spec.compile()


def compile_rig(
    mjcf: str | Path | None = None,
    param_set: str | None = "alleyne_hedrick",
    overrides: Mapping[str, float | None] | None = None,
    timestep: float | None = None,
    integrator: str | None = None,
    spec_hook=None,
) -> mujoco.MjModel:
    """Load the rig with a parameter set and overrides, at static equilibrium.

    Args:
      mjcf: scene file [default mjcf/rig.xml].
      param_set: a name from :func:`param_sets`, or None to keep the MJCF values.
      overrides: named parameters applied after the set.
      timestep: physics timestep [s]; integrator: "RK4", "Euler", "implicit",
        "implicitfast" (default: the MJCF's).
      spec_hook: callable(spec) applied before compiling (the actuator adapter
        uses it to add the states of a dynamic actuator model).
    """
    params: dict = {}
    if param_set is not None:
        params.update(load_param_set(param_set))
    params.update(overrides or {})
    spec = build_spec(mjcf, params)
    if timestep is not None:
        spec.option.timestep = float(timestep)
    if integrator is not None:
        spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    if spec_hook is not None:
        spec_hook(spec)
    # Never let MuJoCo silently reset a diverging state (RigPhysics.step stops
    # the run instead).
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
    try:
        return set_equilibrium(spec)
    except ValueError as exc:
        raise RigError(f"cannot compile the rig: {exc}") from None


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
    def from_model(cls, model: mujoco.MjModel) -> "RigParams":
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


class RigPhysics(Physics):
    """dm_control Physics of the rig with named read-outs (SI units).

    ``step`` runs ``mj_step`` n times, then ``mj_forward`` once, so that every
    field read after a step -- accelerometers, the actuator force, qacc -- is
    the value *at the current state* with the currently held control.  (After a
    bare RK4 ``mj_step``, sensors and qacc belong to the start of the step.)
    """

    @classmethod
    def from_mj_model(cls, model: mujoco.MjModel) -> "RigPhysics":
        """Wrap a compiled ``mujoco.MjModel`` (e.g. from :func:`compile_rig`)."""
        return cls.from_model(wrapper.MjModel(model))

    def _reload_from_data(self, data):
        super()._reload_from_data(data)
        m = self.model.ptr
        self._qadr = {j: int(m.jnt_qposadr[m.joint(j).id]) for j in (BODY_Z, WHEEL_Z, ROAD_Z)}
        self._qs, self._qu, self._qr = (self._qadr[j] for j in (BODY_Z, WHEEL_Z, ROAD_Z))
        self._no_warnings = bytes(self._warnings.nbytes)  # all counters zero (tobytes is 10x cheaper than any())
        self._sens = {n: int(m.sensor_adr[m.sensor(n).id]) for n in SENSORS}
        self._strut = m.actuator(STRUT).id
        self._tyre = m.tendon(TYRE).id
        self.rig = RigParams.from_model(m)

    #: Callables run between the last ``mj_step`` and the ``mj_forward`` of
    #: :meth:`step`: the task re-anchors the road piston on the exact profile
    #: and projects actuator states onto their admissible box, once per
    #: control step.
    before_forward: tuple = ()

    def step(self, nstep: int = 1) -> None:
        """``nstep`` physics steps, then one ``mj_forward``.

        MuJoCo's auto-reset is disabled in every rig model (:func:`compile_rig`),
        so a bad state is never silently replaced by the initial one: it stays
        (NaN or growing) and the check after the step raises :class:`Diverged`
        -- as does any MuJoCo warning (e.g. a NaN command, which MuJoCo would
        otherwise zero and carry on)."""
        m, d = self.model.ptr, self.data.ptr
        t0 = d.time
        sub = self.substep_hook
        if sub is None:
            mujoco.mj_step(m, d, nstep)
        else:  # a consistent read-out after every physics step
            for _ in range(nstep - 1):
                mujoco.mj_step(m, d)
                mujoco.mj_forward(m, d)
                sub()
            mujoco.mj_step(m, d)
        for hook in self.before_forward:
            hook()
        mujoco.mj_forward(m, d)
        q = d.qpos
        lim = self.divergence_limit
        if not (abs(q[self._qs] - q[self._qr]) < lim and abs(q[self._qu] - q[self._qr]) < lim) \
                or self._warnings.tobytes() != self._no_warnings:
            counts = d.warning.number
            names = [mujoco.mjtWarning(j).name for j in range(len(counts)) if counts[j]]
            if not names:
                names = [f"body or wheel more than {lim} m from the road (or not finite)"]
            raise Diverged(t0, d.time, names)

    #: Called after every physics step but the last of :meth:`step` (with the
    #: data forwarded), to record the trace at the physics rate.
    substep_hook = None

    #: A body or wheel this far [m] from the road piston means the run has
    #: diverged, long before MuJoCo's own 1e10 limit (``sim.divergence_limit``).
    divergence_limit = 1.0

    # --- ground-truth read-outs (for the trace and metrics, not for controllers)
    def z(self) -> tuple[float, float, float]:
        """(z_s, z_u, z_r) displacements from equilibrium [m]."""
        q = self.data.ptr.qpos
        return q[self._qadr[BODY_Z]], q[self._qadr[WHEEL_Z]], q[self._qadr[ROAD_Z]]

    def tyre_force(self) -> float:
        """Total tyre force [N], >= 0: k_t * compression, 0 when lifted off."""
        d = self.data.ptr
        return max(0.0, self.rig.k_t * (self.rig.tyre_rest - float(d.ten_length[self._tyre])))

    def sensor(self, name: str) -> float:
        """The vertical (z) component of a named sensor [SI]."""
        adr = self._sens[name]
        if name in ("body_acc", "wheel_acc"):
            adr += 2
        return float(self.data.ptr.sensordata[adr])
