"""``make_env(scenario, run)``: one run of a scenario as a dm_control environment.

The rig of a run -- its compiled plant, actuator, sensors, D/A converter,
faults and road -- without the run's controller: the caller's code is the
controller::

    env = make_env("lqr_hinf_iso8608", run="lqr")
    ts = env.reset()
    while not ts.last():
        ts = env.step([-1500.0 * ts.observation["susp_defl"]])
    env.close()

Action (``action_spec``, bounded, shape (1,)): with ``action="force"`` (the
default) the desired strut force [N]; a hydraulic or pneumatic strut turns it
into a valve command through the scenario's force loop, as in a scenario run.
With ``action="command"`` the actuator's own command (valve command within
the actuator's command range; [N] for the ideal strut).  Force bounds: the
``[daq] dac_range`` of an ideal strut, else ``force_bound``, else
:data:`DEFAULT_FORCE_BOUND_LOADS` times the static tyre load
(m_s + m_u) g.  Actions are clipped to the bounds.  A passive run has no strut
and ignores the action (bounds 0).  An action is one real number or an array of
shape (1,); another shape, a string, a bool or a complex is a ValueError (a NaN is
passed on: MuJoCo flags it and the step diverges).  As dm_env has it, a ``step``
after the last one starts a new episode.  :meth:`RigEnvironment.set_road` drives the next
episodes over another road (the Gymnasium env's ``random_road``: a new realisation per reset).

Observation (``observation_spec``): a dict of scalars, the rig computer's
sensor readings :data:`~afc_mujoco.rig.contract.OBSERVATION_KEYS` -- ``t`` [s],
``body_acc`` and ``wheel_acc`` [m/s^2] (zeroed at rest), ``susp_defl``,
``body_disp``, ``road_disp`` [m], ``f_act`` [N] -- through the scenario's
sensor models.  The timing is the simulation's: the observation of t_k is read
with the previous command still held, the action acts from t_k to t_{k+1}.

Reward: minus a weighted sum of squared, normalised ground-truth quantities
(:class:`RewardWeights`).  An episode lasts the scenario's duration (the last
step has discount 1); a diverged step or, with ``terminate_on_bump_stop``, a
bump-stop contact ends it with discount 0 (:attr:`RigEnvironment.ended_by`).

MuJoCo's stage callbacks are process-global: the environment installs its own
for the duration of each ``reset`` and ``step`` and restores the previous
ones after it, so several environments, compiles and ``simulate`` calls can
share a process.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import dm_env
import numpy as np
from dm_control.rl import control
from dm_env import specs

from . import actuation
from .build import run_parts
from .controllers import CONTROLLERS
from .faults import FaultSchedule
from .rig import Diverged, RigPhysics
from .rig.contract import OBSERVATION_KEYS
from .rig.physics import TRACE_ROW
from .scenario import Scenario, make_scenario_road
from .sensors import SensorModel, needs_model
from .task import RigTask

__all__ = ["make_env", "RigEnvironment", "RewardWeights", "OBSERVATION_UNITS", "DEFAULT_FORCE_BOUND_LOADS",
           "resolve_scenario", "resolve_run", "action_value"]

#: Unit of every observation key.
OBSERVATION_UNITS = {"t": "s", "body_acc": "m/s^2", "wheel_acc": "m/s^2", "susp_defl": "m",
                     "body_disp": "m", "road_disp": "m", "f_act": "N"}

#: Default force bound of an ideal strut, in static tyre loads (m_s + m_u) g [-]:
#: three loads cover the seed's harshest road (a 4 cm bump needs about 3 g on the body).
DEFAULT_FORCE_BOUND_LOADS = 3.0

_ROW = {name: i for i, name in enumerate(TRACE_ROW)}


@dataclass(frozen=True)
class RewardWeights:
    """Weights [-] of the reward ``-(comfort (a/g)^2 + travel (d/d_ref)^2 +
    road_holding (ΔF/F_0)^2)`` per control step: a the true body acceleration
    [m/s^2], g gravity, d the suspension deflection [m], d_ref the bump-stop
    travel (0.1 m without bump stops), ΔF the dynamic tyre load [N], F_0 the
    static tyre load [N]."""

    comfort: float = 1.0
    travel: float = 0.1
    road_holding: float = 0.1

    def __post_init__(self):
        for k in ("comfort", "travel", "road_holding"):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"RewardWeights.{k} must be a finite number >= 0, got {v!r}")


def resolve_scenario(scenario, overrides: list[str] | None = None) -> Scenario:
    """A validated scenario from a :class:`Scenario`, a file path or a shipped
    name (``passive_step``, ``examples/passive_step``, ``seed/...``)."""
    if isinstance(scenario, Scenario):
        if overrides:
            raise ValueError("overrides apply to a scenario file or name, not to a Scenario object")
        return scenario
    from . import assets
    from .scenario import load_scenario
    path = assets.resolve_named(Path(scenario), "", "examples", "seed")
    return load_scenario(path, overrides)


def resolve_run(sc: Scenario, run: int | str | None) -> int:
    """Index of a run by index or name; None = the first run with a strut (else 0)."""
    names = sc.run_names()
    if run is None:
        return next((i for i, c in enumerate(sc.controllers) if CONTROLLERS[c.kind].needs_actuator), 0)
    if isinstance(run, str):
        if run not in names:
            raise ValueError(f"scenario {sc.name!r} has no run {run!r}; runs: {', '.join(names)}")
        return names.index(run)
    if not 0 <= run < len(names):
        raise ValueError(f"scenario {sc.name!r} has runs 0..{len(names) - 1}, got {run}")
    return int(run)


def action_value(action, where: str, shapes: tuple, expected, finite: bool = False) -> float:
    """The number of one action: a real scalar or array whose shape is one of ``shapes``; a
    ValueError naming ``where``, the argument and ``expected`` (a string, or a function making it
    when needed) for anything else -- a string
    (``"100"`` is not 100 N), a bool, a complex, an object, an array of another shape and, with
    ``finite``, a NaN or an infinity."""
    if isinstance(action, (str, bytes)):
        got = f"a {type(action).__name__} ({action!r:.40})"
    else:
        try:
            arr = np.asarray(action)
        except (ValueError, TypeError):   # a ragged sequence
            arr = None
        if arr is None:
            got = f"a {type(action).__name__} that is no array"
        elif arr.dtype.kind not in "iuf":
            got = f"dtype {arr.dtype}" if arr.dtype.kind != "O" else f"a {type(action).__name__} of non-numbers"
        elif arr.shape not in shapes:
            got = f"shape {arr.shape}"
        else:
            a = float(arr.reshape(-1)[0])
            if not finite or math.isfinite(a):
                return a
            got = f"{a!r}"
    raise ValueError(f"{where}: action must be {expected() if callable(expected) else expected}, got {got}")


class RigEnvironment(control.Environment):
    """dm_control ``Environment`` of one run of a scenario (see the module text).

    Attributes: ``scenario``, ``run_name``, ``controller`` (the run's own
    controller, built but not used: a reference to compare with), ``adapter``,
    ``force_loop`` (None without one), ``n_steps`` (control steps of an
    episode), ``ended_by`` (None, ``"time"``, ``"diverged"`` or ``"bump_stop"``).
    """

    def __init__(self, sc: Scenario, index: int, *, action: str = "force", force_bound: float | None = None,
                 reward: RewardWeights = RewardWeights(), terminate_on_bump_stop: bool = False, road=None):
        if action not in ("force", "command"):
            raise ValueError(f"action must be 'force' or 'command', got {action!r}")
        ctrl_cfg = sc.controllers[index]
        model, adapter, controller, loop = run_parts(sc, ctrl_cfg)
        physics = RigPhysics.from_mj_model(model)
        physics.divergence_limit = sc.sim.divergence_limit
        n, n_sub = sc.n_control_steps, sc.sim.n_sub_steps
        self.scenario, self.adapter = sc, adapter
        task = self._make_task(road if road is not None else make_scenario_road(sc), sc.seed)
        super().__init__(physics, task, time_limit=float("inf"), n_sub_steps=n_sub)
        # The episode is exactly the scenario's control steps (the road is sampled
        # for them); an integer limit avoids a float time_limit / dt rounding.
        self._step_limit = n
        self.scenario, self.run_name = sc, ctrl_cfg.name or ctrl_cfg.kind
        self.controller, self.adapter, self.n_steps = controller, adapter, n
        self.force_loop = loop
        self._through_loop = action == "force" and loop is not None
        rig = physics.rig
        self._g, self._static = rig.gravity, rig.static_tyre_load
        self._travel = rig.travel_limit
        self._d_ref = rig.travel_limit or 0.1
        self._weights = reward
        self._stop_at_bump = terminate_on_bump_stop
        self._bound = self._action_bound(sc, adapter, action, force_bound, loop)
        self._row = np.zeros(len(TRACE_ROW))
        self._obs = None
        self.ended_by: str | None = None

    def _make_task(self, road, seed: int) -> RigTask:
        """The task of an episode on ``road``, its sensor models' noise seeded by ``seed``."""
        sc, adapter = self.scenario, self.adapter
        sensors = None
        if needs_model(sc.sensors, sc.daq):
            sensors = SensorModel(sc.sensors, sc.daq, sc.sim.control_timestep, seed, physics_dt=sc.sim.timestep,
                                  force_scale=getattr(getattr(adapter, "model", None), "force_scale", None))
        faults = FaultSchedule(sc.faults, adapter) if sc.faults else None
        return RigTask(road, sc.n_control_steps, sc.sim.timestep, sc.sim.n_sub_steps, adapter,
                       sensors=sensors, faults=faults)

    def set_road(self, road, seed: int | None = None) -> None:
        """Drive the next episodes over ``road`` (``road(t) -> (z, zd, zdd)``, exact over the
        scenario's duration), the sensor noise seeded by ``seed`` (None: the scenario's seed);
        takes effect at the next :meth:`reset`."""
        self._task = self._make_task(road, self.scenario.seed if seed is None else seed)
        self._reset_next_step = True

    @staticmethod
    def _action_bound(sc, adapter, action, force_bound, loop) -> float:
        if isinstance(adapter, actuation.NoStrut):
            return 0.0
        if action == "command" and loop is not None:
            return float(adapter.command_range)
        if force_bound is not None:
            if not (force_bound > 0 and math.isfinite(force_bound)):
                raise ValueError(f"force_bound must be a finite force > 0 [N], got {force_bound!r}")
            return float(force_bound)
        if loop is None and sc.daq.dac_range:
            return float(sc.daq.dac_range)
        from .build import nominal_rig
        return DEFAULT_FORCE_BOUND_LOADS * nominal_rig(sc).static_tyre_load

    def close(self):
        """Nothing to release (the callbacks are installed only while stepping)."""
        self._physics.substep_hook = None

    # ---- dm_env ----------------------------------------------------------------
    def reset(self):
        if self._through_loop:
            self.force_loop.reset()
        with self._task.callbacks(self._physics):
            ts = super().reset()
        self._task.start_trace(self._physics)
        self._obs, self.ended_by = ts.observation, None
        return ts

    def step(self, action):
        if self._reset_next_step:
            return self.reset()
        a = action if type(action) is float else action_value(action, "RigEnvironment.step", shapes=((), (1,)),
                                                                expected=self._expected_action)
        b = self._bound
        a = b if a > b else (-b if a < -b else a)   # NaN passes: MuJoCo flags it, the step diverges
        if self._through_loop:
            a = self.force_loop(a, self._obs)
        try:
            with self._task.callbacks(self._physics):
                ts = super().step(a)
        except Diverged:
            self._reset_next_step = True
            self.ended_by = "diverged"
            return dm_env.TimeStep(dm_env.StepType.LAST, -math.inf, 0.0, self._obs)
        self._obs = ts.observation
        r, contact = self._reward()
        if self._stop_at_bump and contact and not ts.last():
            self._reset_next_step = True
            self.ended_by = "bump_stop"
            return dm_env.TimeStep(dm_env.StepType.LAST, r, 0.0, ts.observation)
        if ts.last():
            self.ended_by = "time"
        return ts._replace(reward=r)

    def _expected_action(self) -> str:
        return (f"one real number or an array of shape (1,) (the {self.action_spec().name}, "
                f"clipped to ±{self._bound:g})")

    def _reward(self) -> tuple[float, bool]:
        row = self._row
        self._physics.trace_row(row)
        defl = row[_ROW["z_s"]] - row[_ROW["z_u"]]
        tyre = float(self._physics.tyre_forces(row[_ROW["tyre_length"]]))
        w = self._weights
        r = -(w.comfort * (row[_ROW["body_acc"]] / self._g) ** 2 + w.travel * (defl / self._d_ref) ** 2
              + w.road_holding * ((tyre - self._static) / self._static) ** 2)
        contact = self._travel is not None and abs(defl) >= self._travel
        return float(r), bool(contact)

    def action_spec(self):
        name = "desired strut force [N]" if (self._through_loop or self.force_loop is None) else \
            f"actuator command ({self.adapter.command_name})"
        return specs.BoundedArray(shape=(1,), dtype=np.float64, minimum=-self._bound, maximum=self._bound,
                                  name=name)

    def observation_spec(self):
        return OrderedDict((k, specs.Array(shape=(), dtype=np.float64, name=f"{k} [{OBSERVATION_UNITS[k]}]"))
                           for k in OBSERVATION_KEYS)

    def ground_truth(self) -> dict[str, float]:
        """The true state now (fields of :data:`afc_mujoco.rig.physics.TRACE_ROW`, SI)."""
        self._physics.trace_row(self._row)
        return dict(zip(TRACE_ROW, (float(v) for v in self._row)))


def make_env(scenario, run: int | str | None = None, *, overrides: list[str] | None = None,
             action: str = "force", force_bound: float | None = None, reward: RewardWeights | None = None,
             terminate_on_bump_stop: bool = False, road=None) -> RigEnvironment:
    """One run of a scenario as a dm_control environment (see the module text).

    scenario: a :class:`Scenario`, a scenario file or a shipped name.
    run: index or name of the run whose rig (actuator) is used; None = the
      first run with a strut.
    overrides: ``key=value`` settings applied to a scenario file or name.
    action: ``"force"`` (desired strut force [N]) or ``"command"`` (the
      actuator's own command).
    force_bound: bound of a force action [N] (default: see the module text).
    reward: weights of the reward (default :class:`RewardWeights`).
    terminate_on_bump_stop: end the episode (discount 0) on bump-stop contact.
    road: a road profile ``road(t) -> (z, zd, zdd)`` [m, m/s, m/s^2] replacing
      the scenario's (it must be exact for the run's whole duration).
    """
    sc = resolve_scenario(scenario, overrides)
    if sc.rig.half_car:
        from .errors import ScenarioError
        raise ScenarioError([f"{sc.source}: rig.kind: the environment is the quarter car's (one strut, one "
                             f"observation); run a half car with `afc-mujoco run` or simulate()"])
    return RigEnvironment(sc, resolve_run(sc, run), action=action, force_bound=force_bound,
                          reward=reward or RewardWeights(), terminate_on_bump_stop=terminate_on_bump_stop,
                          road=road)
