"""One run of a half-car scenario: ``simulate_half_car_run(scenario, index) -> RunResult``.

``afc_mujoco.simulation.simulate_run`` hands a scenario with ``[rig] kind =
"half_car"`` here; everything downstream (run folders, comparisons, studies)
takes the RunResult as it takes a quarter car's.

Controllers: each corner runs its own instance of the scenario's controller,
designed for that corner's quarter car (:meth:`HalfCarParams.corner`: the
corner's static share of the body as its sprung mass, so an AFC scheme's
estimated mass M' is a fraction of the corner's static load), on that
corner's six sensors -- except ``lqr``, which is one design over the whole body
(:class:`afc_mujoco.halfcar.lqr.HalfCarLQR`, both corners' sensors).  Each
corner has its own strut (the scenario's actuator) and force loop.

Timing is the quarter car's: the readings of t_k, the commands held from t_k
to t_(k+1), row k the state at t_k with the commands applied from t_k.
"""

from __future__ import annotations

import copy
import time

import numpy as np
from dm_control.rl import control

from .. import actuation, assets
from ..controllers import CONTROLLERS, ControlContext, make_controller
from ..controllers.force_loop import ForceLoop
from ..rig.physics import Diverged
from .contract import CORNERS, HalfCarParams, corner_name
from .metrics import half_car_metrics, half_car_timeseries
from .model import compile_half_car, params_from_model
from .physics import HalfCarPhysics
from .task import HalfCarTask

__all__ = ["simulate_half_car_run", "nominal_half_car", "half_car_model", "run_model", "corner_adapters",
           "make_corner_controllers", "design_controllers",
           "wheelbase_delay", "WHOLE_BODY"]

#: Controller kinds designed over the whole body rather than per corner.
WHOLE_BODY = ("lqr",)


def _mjcf(sc):
    return assets.resolve_mjcf(sc.rig.mjcf, sc.base_dir)


def nominal_half_car(sc) -> HalfCarParams:
    """The half car the controllers are designed for: the scenario's MJCF and set without its overrides."""
    key = ("half_car_nominal", str(_mjcf(sc)), sc.rig.set_name())
    if key not in sc.compiled:
        sc.compiled[key] = params_from_model(compile_half_car(_mjcf(sc), sc.rig.set_name()))
    return sc.compiled[key]


def half_car_model(sc, adapters, structure: tuple):
    """A private copy of the simulated half car (overrides applied) with both corners' adapters'
    spec hooks; compiled once per scenario and ``structure``."""
    key = ("half_car_plant", str(_mjcf(sc)), sc.rig.set_name(), tuple(sorted(sc.rig.overrides().items())),
           sc.sim.timestep, sc.sim.integrator, structure)
    if key not in sc.compiled:
        sc.compiled[key] = compile_half_car(_mjcf(sc), sc.rig.set_name(), sc.rig.overrides(), sc.sim.timestep,
                                            sc.sim.integrator, spec_hooks=[a.spec_hook for a in adapters])
    return copy.copy(sc.compiled[key])


def wheelbase_delay(sc, rig: HalfCarParams) -> float:
    """(a + b) / speed [s] of the simulated half car at the scenario's forward speed."""
    return rig.wheelbase / sc.rig.forward_speed(sc.road)


class _Pair:
    """Two corner controllers as one: ``(obs_front, obs_rear) -> (f_front, f_rear)``."""

    def __init__(self, front, rear):
        self.corners = (front, rear)
        self.open_loop = front.open_loop
        self.signal_names = tuple(corner_name(c, s) for c in CORNERS for s in front.signal_names)

    def reset(self):
        for c in self.corners:
            c.reset()

    def __call__(self, obs_f, obs_r):
        return self.corners[0](obs_f), self.corners[1](obs_r)

    def signals(self):
        return tuple(self.corners[0].signals()) + tuple(self.corners[1].signals())


def make_corner_controllers(sc, ctrl_cfg):
    """The run's controller: a whole-body design, or one instance per corner."""
    params = ctrl_cfg.model_dump(exclude={"kind", "name"})
    rig = nominal_half_car(sc)
    dt = sc.sim.control_timestep
    if ctrl_cfg.kind in WHOLE_BODY:
        from .lqr import HalfCarLQR, HalfCarLQRParams
        if params.get("pitch_acc_scale") is None:
            params.pop("pitch_acc_scale", None)
        return HalfCarLQR(HalfCarLQRParams(**params), dt, rig)
    return _Pair(*(make_controller(ctrl_cfg.kind, params, ControlContext(dt=dt, rig=rig.corner(c)))
                   for c in CORNERS))


def _designed_key(sc, ctrl_cfg) -> tuple:
    return ("half_car_designed", str(_mjcf(sc)), sc.rig.set_name(), sc.sim.control_timestep,
            ctrl_cfg.model_dump_json())


def design_controllers(sc) -> list[str]:
    """Build every controller of the scenario once (validation: one line per controller that cannot
    be built); each built one, never stepped, serves the scenario's first run of it."""
    errors = []
    for i, cfg in enumerate(sc.controllers):
        try:
            sc.compiled[_designed_key(sc, cfg)] = make_corner_controllers(sc, cfg)
        except (ValueError, OSError, ArithmeticError, ImportError) as exc:
            errors.append(f"controllers.{i} ({cfg.name or cfg.kind}): {exc}")
    return errors


def corner_adapters(sc, needs_actuator: bool) -> list:
    """(front, rear) actuator adapters of a run: the scenario's actuator at each corner, or none."""
    out = []
    for c in CORNERS:
        a = (actuation.make_adapter(sc.actuator.kind, **sc.actuator.adapter_args()) if needs_actuator
             else actuation.NoStrut())
        a.names = actuation.CornerNames.of_corner(c)
        out.append(a)
    return out


def run_model(sc, ctrl_cfg):
    """(model, adapters) of one run: the compiled half car (a private copy) with both corners'
    struts when the run's controller drives them, none for a passive run."""
    strut = CONTROLLERS[ctrl_cfg.kind].needs_actuator
    adapters = corner_adapters(sc, strut)
    structure = ("strut", sc.actuator.model_dump_json()) if strut else ("none",)
    return half_car_model(sc, adapters, structure), adapters


def simulate_half_car_run(sc, index: int = 0):
    """Run the half-car scenario's controller number ``index`` (a RunResult)."""
    from ..simulation import RunResult, SimulationError
    ctrl_cfg = sc.controllers[index]
    name = ctrl_cfg.name or ctrl_cfg.kind
    t0 = time.perf_counter()
    model, adapters = run_model(sc, ctrl_cfg)
    strut = not isinstance(adapters[0], actuation.NoStrut)
    physics = HalfCarPhysics.from_mj_model(model)
    physics.divergence_limit = sc.sim.divergence_limit
    physics.lean = True
    controller = sc.compiled.pop(_designed_key(sc, ctrl_cfg), None)  # the one validation designed
    if controller is None:
        controller = make_corner_controllers(sc, ctrl_cfg)
    loops = None
    if isinstance(adapters[0], actuation.ModelStrut):
        loops = [ForceLoop(sc.force_loop, a.model, sc.sim.control_timestep, design=a.design) for a in adapters]
        for loop in loops:
            loop.reset()
    from ..scenario import make_scenario_road
    n, n_sub = sc.n_control_steps, sc.sim.n_sub_steps
    task = HalfCarTask(make_scenario_road(sc), wheelbase_delay(sc, physics.rig), n, sc.sim.timestep, n_sub,
                       adapters)
    env = control.Environment(physics, task, time_limit=float("inf"), n_sub_steps=n_sub)
    f_front, f_rear = np.zeros(n + 1), np.zeros(n + 1)
    sig_names = tuple(controller.signal_names)
    if loops is not None:
        sig_names += tuple(corner_name(c, "valve_cmd") for c in CORNERS)
    sig = np.zeros((n + 1, len(sig_names)))
    # A controller (a user's) that raises or returns no real number ends its run as diverged, as in
    # simulate_run: its calls in a try of their own (free until it raises), its outputs type-tested.
    from ..simulation import USER_ERRORS, ControllerOutputError, controller_failure, controller_force
    try:
        controller.reset()
    except USER_ERRORS as exc:
        raise controller_failure(sc, name, ctrl_cfg.kind, 0, sc.sim.control_timestep, exc) from exc
    k = 0
    with task.callbacks(physics):
        env.reset()
        task.start_trace(physics)
        (obs_f, obs_r), step = task.lean_stepper(physics, n_sub, observe=loops is not None or not controller.open_loop)
        try:
            for k in range(n):
                try:
                    out = controller(obs_f, obs_r)
                    try:
                        u_f, u_r = out
                    except (TypeError, ValueError):
                        raise ControllerOutputError(f"returned {type(out).__name__} {out!r:.60}, not the two strut "
                                                    "forces (front, rear) [N]") from None
                    if not isinstance(u_f, float):
                        u_f = controller_force(u_f)
                    if not isinstance(u_r, float):
                        u_r = controller_force(u_r)
                except USER_ERRORS as exc:
                    raise controller_failure(sc, name, ctrl_cfg.kind, k, sc.sim.control_timestep, exc) from exc
                f_front[k] = u_f
                f_rear[k] = u_r
                if sig_names:
                    try:
                        s = tuple(controller.signals())
                    except USER_ERRORS as exc:
                        raise controller_failure(sc, name, ctrl_cfg.kind, k, sc.sim.control_timestep, exc) from exc
                    if loops is not None:
                        u_f, u_r = loops[0](u_f, obs_f), loops[1](u_r, obs_r)
                        s += (u_f, u_r)
                    try:
                        sig[k] = s
                    except USER_ERRORS as exc:   # signals() gave no tuple of len(signal_names) numbers
                        raise controller_failure(sc, name, ctrl_cfg.kind, k, sc.sim.control_timestep, exc) from exc
                obs_f, obs_r = step(u_f, u_r)
        except Diverged as exc:
            row = task.last_row()
            state = ", ".join(f"{key} = {row[key]:.6g}" for key in ("heave", "pitch", "front_z_u", "rear_z_u"))
            raise SimulationError(
                f"scenario {sc.name!r}, run {name!r}: the simulation diverged in the control step from "
                f"t = {exc.time:.4f} s to {exc.end:.4f} s (step {k}; {', '.join(exc.warnings)}); last good "
                f"state at t = {row['t']:.4f} s: {state}") from None
    f_front[n], f_rear[n] = f_front[n - 1], f_rear[n - 1]
    f_cmd = np.stack([f_front, f_rear], axis=1)
    if sig_names:
        sig[n] = sig[n - 1]
    ts = half_car_timeseries(task.rows(), f_cmd, physics)
    for j, s in enumerate(sig_names):
        ts[s] = sig[:, j].copy()
    bad = [c for c, v in ts.items() if not np.all(np.isfinite(v))]
    if bad:
        t_bad = ts["t"][np.argmax(~np.isfinite(ts[bad[0]]))]
        raise SimulationError(f"scenario {sc.name!r}, run {name!r}: non-finite {bad} from t = {t_bad:.4f} s")
    m = half_car_metrics(ts, physics.rig, dt=sc.sim.control_timestep, force_tracking=strut)
    return RunResult(name=name, controller=ctrl_cfg.kind, timeseries=ts, metrics=m, rig=physics.rig.as_dict(),
                     wall_time=time.perf_counter() - t0, model=model)
