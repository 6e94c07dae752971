"""Actuator adapters: how an actuator model enters the MuJoCo rig.

The physics of the actuators lives in the top-level ``actuators`` package
(MuJoCo-free).  An adapter connects one model to the ``strut`` actuator of the
rig:

* ``none``    -- no strut force at all (the passive suspension);
* ``ideal``   -- force = command [N]; with ``tau > 0`` through MuJoCo's exact
  first-order filter (``dyntype="filterexact"``, time constant tau [s]), so the
  lag state is integrated by MuJoCo with the mechanics;
* every other model of the ``actuators`` registry (``actuators.MODELS``:
  ``hydraulic``, ``pneumatic``, ...) -- :class:`ModelStrut`: the model's states
  are MuJoCo activations, so the scenario's integrator advances them together
  with the mechanics.  The registry's own ``ideal`` model (the same lag as an
  ODE) is not used on the rig: MuJoCo's filter integrates it exactly.

Nothing here depends on which model it is: force scale, pressure reading and
supply pressure come from the model (:class:`actuators.ActuatorModel`).

How a dynamic model is wired (measured on mujoco 4.0.1): the spec gets a second
actuator ``strut_states`` on the suspension tendon with ``dyntype="user"``,
``actdim`` = the model's state count and zero gain (it applies no force; its
``ctrl`` holds the valve command).  MuJoCo's ``mjcb_act_dyn`` callback writes
``act_dot`` from ``model.derivative(states, command, stroke, stroke_velocity)``
(stroke = suspension tendon length z_s - z_u, its velocity), and the task's
per-stage callback writes the ``strut`` motor's force ``model.force(states)``
-- both at every RK4 stage, at the stage's trial state, with no side effects.
After each control step the states are projected onto the model's
``state_bounds`` (a fixed step can overshoot a hard bound that the continuous
model never crosses).

The adapter protocol (used by :class:`afc_mujoco.task.RigTask`):

``spec_hook(spec)``           edit the MJCF spec before compiling;
``initialize(physics)``       set actuator states at the episode start;
``apply(action, physics)``    hand the command to the actuator (control rate);
``stage_callback(physics)``   a zero-argument callable run at every RK4 stage
                              inside MuJoCo's control callback, or None;
``install_callbacks(physics)`` install further MuJoCo callbacks; returns a
                              function that restores the previous ones, or None;
``step_hooks(physics)``       callables run once per control step after the
                              physics steps (state projection);
``native_row(physics)``       (kind, int row, float row) of the native stage
                              callbacks (``afc_mujoco.native``), or None when
                              the model has no kernel (the Python callbacks run);
``bind_native(ints, flts)``   the rows the native callbacks read, so that a
                              fault (loss, supply pressure) rewrites them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

import actuators

from .rig.contract import STRUT, SUSPENSION

__all__ = ["NoStrut", "IdealForce", "ModelStrut", "make_adapter", "ADAPTERS", "NATIVE",
           "STATES_ACTUATOR", "CornerNames"]

#: Name of the zero-gain actuator that carries a dynamic model's states.
STATES_ACTUATOR = "strut_states"


@dataclass(frozen=True)
class CornerNames:
    """The MJCF names an adapter acts on: its strut, the suspension tendon it pushes along, and the
    states actuator it adds (the quarter car's by default; a half-car corner's are prefixed)."""

    strut: str = STRUT
    suspension: str = SUSPENSION
    states: str = STATES_ACTUATOR

    @classmethod
    def of_corner(cls, corner: str) -> "CornerNames":
        """``front_strut``, ``front_suspension``, ``front_strut_states`` (and so on for ``rear``)."""
        return cls(f"{corner}_{STRUT}", f"{corner}_{SUSPENSION}", f"{corner}_{STATES_ACTUATOR}")


def _no_box():
    """No actuator state to project (the native physics step's empty box)."""
    return np.zeros(0, dtype=np.intp), np.zeros(0), np.zeros(0)


class NoStrut:
    """The passive suspension: the strut is absent (zero force whatever the command)."""

    kind = "none"
    command_name = "none"
    names = CornerNames()

    def spec_hook(self, spec):
        spec.actuator(self.names.strut).gainprm[0] = 0.0

    def initialize(self, physics):
        physics.data.ptr.ctrl[:] = 0.0

    def apply(self, action, physics):
        pass

    def stage_callback(self, physics):
        return None

    def install_callbacks(self, physics):
        return None

    def step_hooks(self, physics):
        return ()

    def native_box(self, physics):
        return _no_box()

    def native_row(self, physics):
        return _road_only()

    def bind_native(self, ints, flts):
        pass

    # faults and pressure sensing (nothing to do without a strut)
    def set_lost(self, lost: bool):
        pass

    def set_supply_factor(self, factor: float):
        pass

    def pressure_force(self, physics):
        return None

    #: No strut: the command drives nothing, so a D/A converter has nothing to
    #: clip or round (``SensorModel.dac`` passes it through).  Never 0: a zero
    #: full scale would clamp every command to nothing.
    command_range = math.inf


class IdealForce:
    """Force = command [N], optionally through a first-order lag tau [s]."""

    kind = "ideal"
    command_name = "f_cmd [N]"
    names = CornerNames()

    def __init__(self, tau: float = 0.0):
        if not tau >= 0.0:
            raise ValueError(f"actuator.tau must be >= 0 [s], got {tau!r}")
        self.tau = float(tau)
        self.lost = False
        #: The D/A full scale [N] of a force command: the ideal strut has none
        #: of its own, so a scenario with a D/A converter (``[daq] bits``) must
        #: give ``[daq] dac_range`` (validation refuses it otherwise) and
        #: ``SensorModel.dac`` refuses a converter without one.
        self.command_range = None

    def spec_hook(self, spec):
        a = spec.actuator(self.names.strut)
        if self.tau > 0.0:
            a.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
            a.dynprm[0] = self.tau
            a.actdim = 1

    def initialize(self, physics):
        d = physics.data.ptr
        d.ctrl[:] = 0.0
        d.act[:] = 0.0
        self._i = physics.model.ptr.actuator(self.names.strut).id

    def apply(self, action, physics):
        physics.data.ptr.ctrl[self._i] = 0.0 if self.lost else action

    def stage_callback(self, physics):
        return None

    def install_callbacks(self, physics):
        return None

    def step_hooks(self, physics):
        return ()

    def native_box(self, physics):
        return _no_box()

    def native_row(self, physics):
        return _road_only()  # the lag is MuJoCo's own filter

    def bind_native(self, ints, flts):
        pass

    def set_lost(self, lost: bool):
        self.lost = lost

    def set_supply_factor(self, factor: float):
        pass

    def pressure_force(self, physics):
        return None


class ModelStrut:
    """A dynamic actuator model (``actuators`` package) integrated by MuJoCo."""

    names = CornerNames()

    def __init__(self, model, param_set=None, params=None):
        """model: an ``actuators`` model; param_set, params: what it was loaded
        from (its file and overrides), to rebuild it at another supply pressure."""
        self.model = model
        self.nominal = model
        self.kind = model.name
        self.command_name = model.command_name
        self.command_range = max(abs(model.command_range[0]), abs(model.command_range[1]))
        self._param_set, self._params = param_set, dict(params or {})
        #: The model of the parameter file alone (no overrides): what a
        #: controller's design may know of the strut -- an override is the
        #: plant deviating from its data sheet.
        self.design = actuators.load(model.name, param_set) if params else model
        self.lost = False
        # The callbacks look the model's functions up here, so a fault can swap
        # the model (a supply-pressure drop) without reinstalling them.
        self._fns = [model.derivative, model.force]
        self._native = None  # (ints, flts) rows of the native callbacks while they serve this strut

    def spec_hook(self, spec):
        a = spec.add_actuator()
        a.name = self.names.states
        a.trntype = mujoco.mjtTrn.mjTRN_TENDON
        a.target = self.names.suspension
        a.dyntype = mujoco.mjtDyn.mjDYN_USER
        a.actdim = self.model.n_states
        a.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        a.gainprm[0] = 0.0
        a.biastype = mujoco.mjtBias.mjBIAS_NONE
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE

    def _bind(self, physics):
        m = physics.model.ptr
        self._sid = m.actuator(self.names.states).id
        self._adr = int(m.actuator_actadr[self._sid])
        self._strut = m.actuator(self.names.strut).id
        self._ten = m.tendon(self.names.suspension).id

    def initialize(self, physics):
        self._bind(physics)
        d = physics.data.ptr
        d.ctrl[:] = 0.0
        n = self.model.n_states
        d.act[self._adr:self._adr + n] = self.model.initial_state(0.0)
        d.ctrl[self._strut] = self.model.force(d.act[self._adr:self._adr + n].tolist())

    def apply(self, action, physics):
        physics.data.ptr.ctrl[self._sid] = action

    def stage_callback(self, physics):
        self._bind(physics)
        d = physics.data.ptr
        act, ctrl = d.act, d.ctrl
        lo, hi = self._adr, self._adr + self.model.n_states
        strut = self._strut
        fns = self._fns

        def write_force():
            ctrl[strut] = fns[1](act[lo:hi].tolist())

        return write_force

    def derivative(self, physics):
        """(states actuator id, ``write()``): ``write`` sets this strut's state derivatives in
        ``act_dot`` from the current data (what ``mjcb_act_dyn`` does for that actuator)."""
        self._bind(physics)
        d_own = physics.data.ptr
        act, act_dot, ctrl = d_own.act, d_own.act_dot, d_own.ctrl
        ten_len, ten_vel = d_own.ten_length, d_own.ten_velocity
        sid, ten = self._sid, self._ten
        lo, hi = self._adr, self._adr + self.model.n_states
        fns = self._fns

        def write():
            act_dot[lo:hi] = fns[0](act[lo:hi].tolist(), ctrl[sid], ten_len[ten], ten_vel[ten])

        return sid, write

    def install_callbacks(self, physics):
        d_own = physics.data.ptr
        sid, write = self.derivative(physics)

        def act_dyn(m_, d_, i):
            if d_ is d_own and i == sid:
                write()
            return 0.0

        previous = mujoco.get_mjcb_act_dyn()
        mujoco.set_mjcb_act_dyn(act_dyn)
        return lambda: mujoco.set_mjcb_act_dyn(previous)

    def _box(self, physics) -> list:
        """(act address, lower, upper) of each state with a finite bound."""
        self._bind(physics)
        return [(self._adr + j, lo, hi) for j, (lo, hi) in enumerate(self.model.state_bounds)
                if math.isfinite(lo) or math.isfinite(hi)]

    def step_hooks(self, physics):
        box = self._box(physics)
        act = physics.data.ptr.act

        def project():
            for j, lo, hi in box:
                v = act[j]
                if v < lo:
                    act[j] = lo
                elif v > hi:
                    act[j] = hi

        return (project,) if box else ()

    def native_box(self, physics):
        """:meth:`step_hooks`' projection as arrays (act addresses, lower and upper bounds) for the
        native physics step."""
        box = self._box(physics)
        return (np.array([b[0] for b in box], dtype=np.intp), np.array([b[1] for b in box], dtype=float),
                np.array([b[2] for b in box], dtype=float))

    def native_row(self, physics):
        from .native import kernels
        self._bind(physics)
        ints, flts = np.zeros(kernels.NI, dtype=np.int64), np.zeros(kernels.NF)
        try:
            kind = kernels.model_row(self.model, flts)
        except KeyError:  # a model without a kernel: the Python callbacks
            return None
        ints[kernels.I_STRUT], ints[kernels.I_SID], ints[kernels.I_ADR] = self._strut, self._sid, self._adr
        ints[kernels.I_TEN], ints[kernels.I_LOST] = self._ten, int(self.lost)
        ints[kernels.I_NSTATE] = self.model.n_states
        return kind, ints, flts

    def bind_native(self, ints, flts):
        self._native = None if ints is None else (ints, flts)

    def _renative(self):
        if self._native is not None:
            from .native import kernels
            ints, flts = self._native
            ints[kernels.I_LOST] = int(self.lost)
            kernels.model_row(self.model, flts)

    # ---- faults and pressure sensing ---------------------------------------
    def set_lost(self, lost: bool):
        """Actuator loss: the strut force is zero (the states go on)."""
        self.lost = lost
        self._fns[1] = (lambda x: 0.0) if lost else self.model.force
        self._renative()

    def set_supply_factor(self, factor: float):
        """Supply pressure at ``factor`` [-] x nominal (1 restores it)."""
        key = self.nominal.supply_pressure_param
        if key is None:
            raise ValueError(f"the {self.kind} actuator has no supply pressure to change")
        p = dict(self._params)
        p[key] = getattr(self.nominal.params, key) * factor
        self.model = self.nominal if factor == 1.0 else actuators.load(self.kind, self._param_set, **p)
        self._fns[0] = self.model.derivative
        if not self.lost:
            self._fns[1] = self.model.force
        self._renative()

    def pressure_force(self, physics):
        """(A_a P_a - A_b P_b [N], A_a, A_b [m^2]) from the pressure states (the
        model's ``pressure_force``; zero force while the strut is lost), or None."""
        reading = self.model.pressure_force(physics.data.ptr.act[self._adr:self._adr + self.model.n_states])
        if reading is None or not self.lost:
            return reading
        return 0.0, reading[1], reading[2]


def _road_only():
    from .native import kernels
    return kernels.KIND_ROAD, np.zeros(kernels.NI, dtype=np.int64), np.zeros(kernels.NF)


#: Kinds the rig realises with MuJoCo's own strut actuator (no model states).
NATIVE = {"none": NoStrut, "ideal": IdealForce}

#: Every actuator kind -> its adapter class: the native ones and the dynamic
#: models of the ``actuators`` registry.
ADAPTERS = {**NATIVE, **{k: ModelStrut for k in actuators.MODELS if k not in NATIVE}}


def make_adapter(kind: str, **params):
    """Build the adapter of an actuator kind with its parameters.

    Native kinds take their own keywords (``ideal``: ``tau`` [s]); a model of
    the registry takes ``param_set`` (a file of ``actuators/params/``) and
    ``params`` (overrides by name, SI).
    """
    if kind in NATIVE:
        return NATIVE[kind](**params)
    if kind in ADAPTERS:
        param_set, overrides = params.get("param_set"), params.get("params", {})
        return ModelStrut(actuators.load(kind, param_set, **overrides), param_set, overrides)
    raise ValueError(f"unknown actuator kind {kind!r}; known: {', '.join(ADAPTERS)}")
