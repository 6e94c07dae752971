"""``simulate(scenario) -> Result``: every controller of a scenario on the same road.

This is the library entry point; the CLI, the sweeps and the studies call it
and never reach into the loop.  Each run builds a fresh rig (the passive run has
no strut), a :class:`~afc_mujoco.task.RigTask`, and a dm_control
``control.Environment``; the loop is::

    obs = env.reset().observation
    for k in range(n):                  # control rate
        f_cmd = controller(obs)         # sensors only
        obs = env.step(command).observation

Timing convention (a sampled loop): the observation at t_k is read at the state
of t_k with the command of the previous period still held, and the new command
acts from t_k to t_{k+1} (zero-order hold).  Row k of the timeseries is the
state at t_k and the command applied from t_k.  With a computation latency
(``[daq] latency``) the command computed at t_k acts from t_k + latency
(the task holds the previous one until then; row k keeps the computed one).

A controller that raises (from ``__call__``, ``reset`` or ``signals``) or returns something other
than a real number ends its run as a diverged run does: a :class:`ControllerError` (a
:class:`SimulationError`) naming the run, the controller, the time and the error, recorded in
``Result.failed`` with ``keep_going``.  The loop pays one ``isinstance`` per step for it.
"""

from __future__ import annotations

import reprlib
import time

import numpy as np
from dm_control.rl import control

from . import metrics as _metrics
from .build import run_parts
from .controllers import CONTROLLERS
from .faults import FaultSchedule
from .messages import one_line
from .rig import Diverged, RigPhysics
from .rig.contract import TRACE_COLUMNS
from .scenario import Scenario, make_scenario_road
from .sensors import SensorModel, needs_model
from .task import RigTask

__all__ = ["simulate", "simulate_run", "compare", "Result", "RunResult", "SimulationError", "ControllerError",
           "controller_force", "controller_failure"]


class SimulationError(RuntimeError):
    """A run diverged or MuJoCo raised a warning; names scenario, run and time."""


class ControllerError(SimulationError):
    """A run's controller raised, or returned something other than a real number: the run ends there,
    as a diverged one does (``simulate(..., keep_going=True)`` records it in ``Result.failed``).  The
    message names the scenario, the run, the controller, the time and what went wrong; the
    controller's own exception is the ``__cause__``."""


class ControllerOutputError(TypeError):
    """What :func:`controller_force` raises (the message says what the controller returned)."""


#: What a controller's code may raise and still only end its run (never KeyboardInterrupt).
USER_ERRORS = (Exception, SystemExit)


def controller_force(f) -> float:
    """A controller's output that is not a ``float`` (nor a ``np.float64``) as the force [N]: a Python
    or numpy integer, a numpy real scalar or a 0-d real array as before; :class:`ControllerOutputError`
    for anything else -- a bool, a string (``"100"`` is not 100 N), a complex, None, a list or an
    array with a shape.  (The loop calls this only when the output is not a float already.)"""
    if not isinstance(f, (bool, np.bool_)):
        if isinstance(f, (int, np.integer, np.floating)):
            return float(f)
        if isinstance(f, np.ndarray) and f.shape == () and f.dtype.kind in "iuf":
            return float(f)
    if f is None:
        what = "None"
    elif isinstance(f, np.ndarray):
        what = f"an array of shape {f.shape} and dtype {f.dtype}"
    else:
        what = f"a {type(f).__name__} ({reprlib.repr(f)})"
    raise ControllerOutputError(f"returned {what}, not a real number (the desired strut force [N])")


def controller_failure(sc, run: str, kind: str, step: int, dt: float, exc: BaseException) -> ControllerError:
    """The :class:`ControllerError` of run ``run`` (controller ``kind``) whose code raised ``exc`` in
    control step ``step`` (period ``dt`` [s]): which call it was is read off the traceback (nothing is
    recorded per step)."""
    if isinstance(exc, ControllerOutputError):
        what = str(exc)
    else:
        tb = exc.__traceback__
        callee = tb.tb_next.tb_frame.f_code.co_name if tb is not None and tb.tb_next is not None else None
        method = f"{callee}() " if callee in ("signals", "reset") else ""
        msg = one_line(exc)
        if callee is None:  # raised by the loop's own statement: the signals' assignment
            what = f"signals() returned a value that does not fit its signal_names ({msg[:200]})"
        elif isinstance(exc, SystemExit):
            what = f"{method}called sys.exit({exc.code!r})"
        else:
            what = f"{method}raised {type(exc).__name__}" + (f": {msg[:300]}" if msg else "")
    return ControllerError(f"scenario {sc.name!r}, run {run!r}: at t = {step * dt:.4f} s (step {step}) the "
                           f"controller {kind!r} {what}; the run ends there")


# MuJoCo-free, so that results.load_run reads a folder without importing MuJoCo.
from .result_types import Result, RunResult  # noqa: E402,F401


def simulate_run(sc: Scenario, index: int = 0, force_loop=None) -> RunResult:
    """Run the scenario's controller number ``index``.

    force_loop: optional factory ``model -> loop`` replacing the scenario's
    force loop (``loop(f_cmd, obs) -> valve command``; used by the relay
    auto-tuner and by tests).  A half-car scenario runs in
    :func:`afc_mujoco.halfcar.simulate.simulate_half_car_run`."""
    if sc.rig.half_car:
        if force_loop is not None:
            raise ValueError("simulate_run: a replacement force loop is for the quarter car")
        from .halfcar.simulate import simulate_half_car_run
        return simulate_half_car_run(sc, index)
    ctrl_cfg = sc.controllers[index]
    name = ctrl_cfg.name or ctrl_cfg.kind
    t0 = time.perf_counter()
    model, adapter, controller, loop = run_parts(sc, ctrl_cfg, force_loop)
    physics = RigPhysics.from_mj_model(model)
    physics.divergence_limit = sc.sim.divergence_limit
    n = sc.n_control_steps
    n_sub = sc.sim.n_sub_steps
    sensors = None
    if needs_model(sc.sensors, sc.daq):
        sensors = SensorModel(sc.sensors, sc.daq, sc.sim.control_timestep, sc.seed, physics_dt=sc.sim.timestep,
                              force_scale=getattr(getattr(adapter, "model", None), "force_scale", None))
    faults = FaultSchedule(sc.faults, adapter) if sc.faults else None
    task = RigTask(make_scenario_road(sc), n, sc.sim.timestep, n_sub, adapter, sensors=sensors, faults=faults,
                   trace_physics_rate=sc.output.trace == "physics")
    env = control.Environment(physics, task, time_limit=float("inf"), n_sub_steps=n_sub)
    f_cmd = np.zeros(n + 1)
    sig_names = tuple(controller.signal_names)
    if loop is not None:
        sig_names += ("valve_cmd",)
        loop.reset()
    sig = np.zeros((n + 1, len(sig_names)))
    try:
        controller.reset()
    except USER_ERRORS as exc:
        raise controller_failure(sc, name, ctrl_cfg.kind, 0, sc.sim.control_timestep, exc) from exc
    # The lean loop (exact readings, no faults): the Task's and Physics' hooks
    # in control.Environment's order without its TimeStep, an observation view
    # instead of a dict, and the closing mj_forward reused by the next step.
    lean = sensors is None and faults is None
    physics.lean = faults is None
    if not lean:
        env_step = env.step

        def step(u):
            return env_step(u).observation
    with task.callbacks(physics):
        obs = env.reset().observation
        task.start_trace(physics)
        if lean:
            obs, step = task.lean_stepper(physics, n_sub, observe=loop is not None or not controller.open_loop)
        k = 0
        try:
            # The controller's calls in a try of their own (free in CPython >= 3.11 until it raises) and
            # its output type-tested (a float, np.float64 included, passes on one isinstance): user code
            # that raises or returns something else ends the run as diverged, naming itself.
            if loop is None:
                for k in range(n):
                    try:
                        f = controller(obs)
                        if not isinstance(f, float):
                            f = controller_force(f)
                        f_cmd[k] = f
                        if sig_names:
                            sig[k] = controller.signals()
                    except USER_ERRORS as exc:
                        raise controller_failure(sc, name, ctrl_cfg.kind, k, sc.sim.control_timestep, exc) from exc
                    obs = step(f)
            else:
                for k in range(n):
                    try:
                        f = controller(obs)
                        if not isinstance(f, float):
                            f = controller_force(f)
                        f_cmd[k] = f
                        s = controller.signals()
                    except USER_ERRORS as exc:
                        raise controller_failure(sc, name, ctrl_cfg.kind, k, sc.sim.control_timestep, exc) from exc
                    u = loop(f, obs)
                    try:
                        sig[k] = s + (u,)
                    except USER_ERRORS as exc:  # signals() gave no tuple of len(signal_names) numbers
                        raise controller_failure(sc, name, ctrl_cfg.kind, k, sc.sim.control_timestep, exc) from exc
                    obs = step(u)
        except Diverged as exc:
            row = task.last_row()
            state = (f"z_s = {row['z_s']:.6g} m, z_u = {row['z_u']:.6g} m, z_r = {row['z_r']:.6g} m, "
                     f"body acceleration = {row['body_acc']:.6g} m/s^2, strut force = {row['f_act']:.6g} N "
                     f"at t = {row['t']:.4f} s")
            if physics.data.act.size:
                state += f"; actuator states now {[float(a) for a in physics.data.act]}"
            if not np.isfinite(f_cmd[k]):  # the usual cause: say so (MuJoCo's warning names only the control)
                state += f"; the controller {ctrl_cfg.kind!r} returned {float(f_cmd[k])!r} at step {k}"
            raise SimulationError(
                f"scenario {sc.name!r}, run {name!r}: the simulation diverged in the control step from "
                f"t = {exc.time:.4f} s to {exc.end:.4f} s (step {k}; {', '.join(exc.warnings)}); "
                f"last good state: {state}") from None
    physics.substep_hook = None
    physics.lean = False
    f_cmd[n] = f_cmd[n - 1] if n else 0.0
    if sig_names and n:
        sig[n] = sig[n - 1]
    dt_trace = sc.sim.control_timestep
    if task.every_physics:  # commands and signals are held between control steps
        f_cmd = np.concatenate([np.repeat(f_cmd[:-1], n_sub), f_cmd[-1:]])
        sig = np.concatenate([np.repeat(sig[:-1], n_sub, axis=0), sig[-1:]])
        dt_trace = sc.sim.timestep
    ts = task.columns(physics, f_cmd)
    for j, s in enumerate(sig_names):
        ts[s] = sig[:, j].copy()
    bad = [c for c in TRACE_COLUMNS if not np.all(np.isfinite(ts[c]))]
    if bad:
        t_bad = ts["t"][np.argmax(~np.isfinite(ts[bad[0]]))]
        raise SimulationError(f"scenario {sc.name!r}, run {name!r}: non-finite {bad} from t = {t_bad:.4f} s")
    rigp = physics.rig
    m = _metrics.compute_metrics(ts, static_tyre_load=rigp.static_tyre_load, dt=dt_trace)
    if CONTROLLERS[ctrl_cfg.kind].needs_actuator:
        m.update(_metrics.force_tracking_metrics(ts, dt_trace))
    return RunResult(name=name, controller=ctrl_cfg.kind, timeseries=ts, metrics=m,
                     rig=rigp.as_dict(), wall_time=time.perf_counter() - t0, model=model)


def simulate(sc: Scenario, progress: bool = False, keep_going: bool = False) -> Result:
    """Run every controller of the scenario on the same road; compare them.

    A run that diverges raises :class:`SimulationError`; with ``keep_going`` it is
    recorded in ``Result.failed`` instead and the other runs go on (the
    comparison is of the complete runs)."""
    t0 = time.perf_counter()
    runs, failed = {}, {}
    names = sc.run_names()
    iterator = range(len(sc.controllers))
    if progress and len(names) > 1:
        from tqdm import tqdm
        iterator = tqdm(iterator, desc=sc.name, unit="run", leave=False)
    for i in iterator:
        try:
            r = simulate_run(sc, i)
        except SimulationError as exc:
            if not keep_going:
                raise
            failed[names[i]] = {"controller": sc.controllers[i].kind, "error": str(exc)}
            continue
        runs[r.name] = r
    result = Result(scenario=sc, runs=runs, wall_time=time.perf_counter() - t0, failed=failed)
    result.comparison = compare(sc, runs)
    return result


def compare(sc: Scenario, runs: dict) -> tuple[str, str] | None:
    """The (markdown, csv) comparison of a scenario's complete runs (None for fewer than two):
    the quarter car's table, or a half car's (:data:`~afc_mujoco.halfcar.metrics.COMPARISON_TABLE`)."""
    if len(runs) < 2:
        return None
    layout = {}
    if sc.rig.half_car:
        from .halfcar.metrics import COMPARISON_NOTE, COMPARISON_TABLE
        layout = {"table": COMPARISON_TABLE, "note": COMPARISON_NOTE}
    return _metrics.comparison_table({k: r.metrics for k, r in runs.items()},
                                     {k: r.controller for k, r in runs.items()}, **layout)
