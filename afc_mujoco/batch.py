"""``simulate_batch(scenarios) -> list[Result]``: many runs stepped at once.

The runs of a batch that share a structure -- MJCF, timestep, integrator,
control period, duration and actuator kind (parameters may differ) -- become
N rigs of one MjModel, or of two stepped on two threads
(:mod:`afc_mujoco.vectorised.rigs`).  Equal rigs compile once; each rig's spec,
compiled at its own equilibrium, is attached under a prefix ``r<i>/`` without
what only a viewer uses (:func:`afc_mujoco.rig.model.discard_visuals`).  One
native call a control step advances a model's rigs
(:func:`afc_mujoco.native.stepping.block_step`: MuJoCo's calls as the single
run makes them, the road anchoring, the state projection); the native stage
callbacks (``afc_mujoco.native``) drive every road piston and integrate every
strut; the trace and observations are one compiled read-out; the controllers
and force loops that :mod:`afc_mujoco.vectorised` reproduces step as compiled
kernels over their rigs (the rigs of one kind by one vectorised controller),
while any other controller runs as its scalar self on its own observation
view.  The rigs share no degree of freedom, constraint or contact, so each
one's numbers are those of its single run (tests/test_batch.py holds them to
1e-9 relative; they agree to the bit).

Runs that cannot be batched take the single path (:func:`simulate_run`): a
sensor model, faults, a physics-rate trace, a model without a native kernel,
a rig that can make contacts (``rig.model.contact_free``: the rigs of one model
stand in one place, and an arena overflow could not be raised from the native
step), the native callbacks switched off or the batched physics step
unavailable (:func:`afc_mujoco.native.batch_stepping`), or a group of one.  A
batch in which any rig diverges or MuJoCo warns is re-run on the single path, so a failure is
reported exactly as a single run reports it; so is a batch whose compiled
kernels fail to build (one warning line).
"""

from __future__ import annotations

import copy
import os
import time
import warnings
from collections import defaultdict

import mujoco
import numpy as np

from . import actuation, assets, native, vectorised
from .build import plant_spec, run_parts, run_structure
from .controllers import CONTROLLERS
from .rig import RigParams
from .rig import model as _rig_model
from .rig.contract import ACCELEROMETERS, OBSERVATION_KEYS, SENSORS, TRACE_COLUMNS
from .scenario import make_scenario_road
from .sensors import needs_model
from .simulation import USER_ERRORS, Result, RunResult, SimulationError, compare, controller_force, simulate_run
from .task import Observation, RigTask
from .vectorised.rigs import RigBlock, Worker

__all__ = ["simulate_batch", "batch_key", "BatchError"]


class BatchError(ValueError):
    """Runs of different structure were forced into one model."""


def batch_key(sc, index: int = 0):
    """The structure of run ``index`` of ``sc``: runs with equal keys share one
    batched model; None when the run takes the single path."""
    cfg = sc.controllers[index]
    if sc.rig.half_car:  # the half car's own loop (afc_mujoco.halfcar.simulate)
        return None
    if needs_model(sc.sensors, sc.daq) or sc.faults or sc.output.trace == "physics" or \
            native.batch_stepping() is None:
        return None
    strut = CONTROLLERS[cfg.kind].needs_actuator
    kind = sc.actuator.kind if strut else "none"
    if kind not in actuation.NATIVE:
        kind = _model_structure(kind, sc.actuator)
        if kind is None:
            return None
    elif kind == "ideal":
        kind = ("ideal", sc.actuator.adapter_args().get("tau", 0.0) > 0.0)
    return (str(assets.resolve_mjcf(sc.rig.mjcf, sc.base_dir)), sc.sim.timestep, sc.sim.integrator,
            sc.sim.n_sub_steps, sc.n_control_steps, kind)


_ADAPTERS: dict = {}


def _fresh_adapter(kind: str, **args):
    """``actuation.make_adapter``, each configuration built once: building a dynamic model runs its
    stability analysis (~15 ms); a run gets a shallow copy of the unused adapter (the model, whose
    constants never change after its construction, is shared)."""
    key = (kind, repr(sorted(args.items())))
    if key not in _ADAPTERS:
        if len(_ADAPTERS) > 256:
            _ADAPTERS.clear()
        _ADAPTERS[key] = actuation.make_adapter(kind, **args)
    return copy.copy(_ADAPTERS[key])


def _model_structure(kind: str, actuator):
    """(kind, number of states) of a dynamic actuator with a native kernel, None without one."""
    model = _fresh_adapter(kind, **actuator.adapter_args()).model
    return (kind, model.n_states) if model.name in ("hydraulic", "pneumatic") else None


def simulate_batch(scenarios, max_batch: int = 256, keep_going: bool = False, catch: tuple = ()) -> list[Result]:
    """Every run of every scenario, the batchable ones N at a time; one Result per scenario.

    max_batch: most rigs in one model.  keep_going: as :func:`simulate`'s (a
    diverged run is listed in ``Result.failed`` instead of raising).  catch:
    further exception types a run may raise (e.g. a controller whose design
    fails: ValueError) that keep_going records as a failure too, the exception
    itself under ``"exception"`` in its ``Result.failed`` entry; such a run
    takes the single path and the others of its batch stay batched."""
    t0 = time.perf_counter()
    jobs = [(i, j) for i, sc in enumerate(scenarios) for j in range(len(sc.controllers))]
    groups, single = defaultdict(list), []
    for i, j in jobs:
        key = batch_key(scenarios[i], j)
        (single.append((i, j)) if key is None else groups[key].append((i, j)))
    out: dict = {}  # (scenario, run) -> RunResult or SimulationError
    for key, members in groups.items():
        for start in range(0, len(members), max_batch):
            chunk = members[start:start + max_batch]
            if len(chunk) == 1:
                single.extend(chunk)
                continue
            for part, res in _run_chunk([(scenarios[i], j) for i, j in chunk], chunk, catch):
                if res is None:
                    single.extend(part)
                else:
                    out.update(zip(part, res))
    for i, j in single:
        try:
            out[(i, j)] = simulate_run(scenarios[i], j)
        except (SimulationError, *catch) as exc:
            out[(i, j)] = exc
    results = []
    for i, sc in enumerate(scenarios):
        runs, failed = {}, {}
        for j in range(len(sc.controllers)):
            r = out[(i, j)]
            if isinstance(r, Exception):
                if not keep_going:
                    raise r
                failed[sc.run_names()[j]] = {"controller": sc.controllers[j].kind, "error": str(r)}
                if catch:
                    failed[sc.run_names()[j]]["exception"] = r
            else:
                runs[r.name] = r
        res = Result(scenario=sc, runs=runs, wall_time=time.perf_counter() - t0, failed=failed)
        res.comparison = compare(sc, runs)
        results.append(res)
    return results


def _run_chunk(members, keys, catch=()):
    """[(keys of a part, its RunResults or None when it must go the single path)]: one _Batch, or two
    stepped on two threads (:func:`threads`) when each holds at least MIN_BLOCK rigs.  A run whose parts
    raise one of ``catch`` (its controller's design failed) goes the single path alone."""
    parts, bad, shared = [], [], {}
    for k, (sc, j) in enumerate(members):
        try:
            parts.append(run_parts(sc, sc.controllers[j], make_adapter=_fresh_adapter, shared=shared))
        except catch:
            bad.append(k)
    if bad:
        good = [k for k in range(len(members)) if k not in bad]
        out = [([keys[k] for k in bad], None)]
        if len(good) > 1:
            out += _run_chunk([members[k] for k in good], [keys[k] for k in good])
        elif good:
            out.append(([keys[good[0]]], None))
        return out
    if not all(_rig_model.contact_free(p[0]) for p in parts):  # the native physics step needs it
        return [(keys, None)]
    cut = [0, len(members)]
    if threads() >= 2 and len(members) >= 2 * MIN_BLOCK:
        cut = [0, len(members) // 2, len(members)]
    batches = [_Batch(members[lo:hi], parts=parts[lo:hi], shared=shared) for lo, hi in zip(cut[:-1], cut[1:])]
    worker = Worker() if len(batches) > 1 else None
    results = []
    try:
        if worker is not None:
            worker.submit(_run_or_none, batches[1])
        results.append(_run_or_none(batches[0]))
        if worker is not None:
            results.append(worker.wait())
    finally:
        if worker is not None:
            worker.close()
    return [(keys[lo:hi], res) for lo, hi, res in zip(cut[:-1], cut[1:], results)]


def _run_or_none(batch):
    try:
        return batch.run()
    except _Fallback:
        return None
    except Exception as exc:
        if not type(exc).__module__.startswith("numba"):
            raise
        # A kernel that does not compile (numba's errors come at the first call, before any result):
        # the single path, after one warning for the process.
        if not _WARNED:
            _WARNED.append(True)
            warnings.warn(f"afc_mujoco.batch: a batch kernel did not compile ({type(exc).__name__}: "
                          f"{str(exc).splitlines()[0] if str(exc) else ''}); these runs take the single path",
                          RuntimeWarning, stacklevel=2)
        return None


_WARNED: list = []


class _Fallback(Exception):
    """The batch diverged or MuJoCo warned: its runs go the single path."""


def _child_spec(sc, j, adapter, shared, bare):
    """The spec of one rig as :func:`afc_mujoco.build.plant_model` compiled it (at its equilibrium),
    without what only a viewer uses (:func:`afc_mujoco.rig.model.discard_visuals`); ``bare``: those
    specs by compile key, so equal rigs are stripped once."""
    key, spec = plant_spec(sc, adapter, run_structure(sc, sc.controllers[j]), shared)
    if key not in bare:
        bare[key] = spec.copy()
        _rig_model.discard_visuals(bare[key])
    return bare[key].copy()


_OPTIONS = ("timestep", "integrator", "gravity", "disableflags", "enableflags", "jacobian", "cone", "solver",
            "iterations", "tolerance", "ls_iterations", "ls_tolerance", "noslip_iterations", "impratio",
            "wind", "density", "viscosity", "magnetic")


#: Fewest rigs a block when a batch is split over two threads (below that one block steps them all).
MIN_BLOCK = 8


def threads() -> int:
    """Blocks (threads) a batch steps on: ``AFC_MUJOCO_BATCH_THREADS`` (1 or 2), else 2 when this process
    may use two cores or more and one of them is idle (the 1-minute load average below cores - 0.5).  On a
    core that other work keeps busy, the second thread only takes turns with the first: measured 4.0-4.6 s
    on one thread against 5.0 s on two for bench_batch's 64 cases with one of two cores taken."""
    from .envvars import batch_threads
    try:
        env = batch_threads()
    except ValueError as exc:      # the command line refuses it before this; the library warns, takes the default
        warnings.warn(f"{exc}; the default is used", RuntimeWarning, stacklevel=2)
        env = None
    if env is not None:
        return env
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    try:
        idle = os.getloadavg()[0] < cores - 0.5
    except OSError:
        idle = True
    return 2 if cores >= 2 and idle else 1


class _Batch:
    """N runs of one structure in one MjModel (a block of rigs, :class:`~afc_mujoco.vectorised.rigs.RigBlock`)."""

    def __init__(self, members, vectorise: bool = True, parts=None, shared=None):
        """members: (scenario, run index) pairs of one structure; vectorise: the controllers and force
        loops of :mod:`afc_mujoco.vectorised` where they exist (False: every rig its scalar controller);
        parts: the members' ``run_parts`` when already built; shared: the compiled rigs the members'
        scenarios share (:func:`afc_mujoco.build.plant_model`)."""
        self.vectorise = vectorise
        keys = {batch_key(sc, j) for sc, j in members}
        if len(keys) != 1 or None in keys:
            raise BatchError(f"runs of different structure (MJCF, timestep, integrator, control period, duration, "
                             f"actuator kind) cannot share one model: {sorted(map(str, keys))}")
        self.members = members
        shared = {} if shared is None else shared
        if parts is None:
            parts = [run_parts(sc, sc.controllers[j], make_adapter=_fresh_adapter, shared=shared)
                     for sc, j in members]
        self.parts = parts
        parent, bare = mujoco.MjSpec(), {}
        for i, ((sc, j), (_, adapter, _, _)) in enumerate(zip(members, parts)):
            child = _child_spec(sc, j, adapter, shared, bare)
            if i == 0:
                for name in _OPTIONS:
                    if hasattr(child.option, name):
                        setattr(parent.option, name, getattr(child.option, name))
            parent.attach(child, prefix=f"r{i}/", frame=parent.worldbody.add_frame())
        self.model = parent.compile()

    def run(self) -> list[RunResult]:
        t_start = time.perf_counter()
        members, parts = self.members, self.parts
        nr = len(members)
        sc0 = members[0][0]
        n, n_sub = sc0.n_control_steps, sc0.sim.n_sub_steps
        rigs = [RigParams.from_model(model) for model, _, _, _ in parts]
        g = np.array([[r.gravity if s in ACCELEROMETERS else 0.0 for s in SENSORS] for r in rigs])
        tasks = [RigTask(make_scenario_road(sc), n, sc.sim.timestep, n_sub, parts[k][1])
                 for k, (sc, _) in enumerate(members)]
        zq = np.stack([t.road_tables[0] for t in tasks])
        zdq = np.stack([t.road_tables[1] for t in tasks])
        zdd = np.stack([t.road_tables[2] for t in tasks])
        inv_half = tasks[0].inv_half
        lim = np.array([sc.sim.divergence_limit for sc, _ in members])
        block = RigBlock(self.model, 0, parts, zq, zdq, zdd, inv_half, lim, g, n_sub)
        trace = np.zeros((nr, n + 1, 7))
        obs_all = np.zeros((nr, len(OBSERVATION_KEYS)))
        views = []
        for k in range(nr):
            v = Observation()
            v.values = obs_all[k]
            views.append(v)
        ctrls = [p[2] for p in parts]
        loops = [p[3] for p in parts]
        groups, scalar = vectorised.plan(ctrls, loops, self.vectorise)
        sig_names = [tuple(c.signal_names) + (("valve_cmd",) if lp is not None else ()) for c, lp in zip(ctrls, loops)]
        sigs = [np.zeros((n + 1, len(s))) for s in sig_names]
        gsigs = [np.zeros((n + 1,) + grp.signals.shape) for grp in groups]
        f_cmd = np.zeros((nr, n + 1))
        cmd = np.zeros(nr)
        for grp in groups:
            grp.reset()
        for r in scalar:
            try:
                ctrls[r].reset()
            except USER_ERRORS:
                raise _Fallback from None
            if loops[r] is not None:
                loops[r].reset()
        block.binding.install()
        try:
            block.start(trace, obs_all)
            for k in range(n):
                for grp, gs in zip(groups, gsigs):
                    f, u = grp.step(obs_all)
                    f_cmd[grp.rows, k] = f
                    cmd[grp.rows] = u
                    gs[k] = grp.signals
                for r in scalar:
                    ob, c, lp = views[r], ctrls[r], loops[r]
                    try:  # a controller that raises or returns no real number: the single path reports it
                        f = c(ob)
                        if not isinstance(f, float):
                            f = controller_force(f)
                        f_cmd[r, k] = f
                        s = c.signals() if lp is not None or sig_names[r] else ()
                    except USER_ERRORS:
                        raise _Fallback from None
                    if lp is None:
                        if sig_names[r]:
                            try:
                                sigs[r][k] = s
                            except USER_ERRORS:
                                raise _Fallback from None
                        cmd[r] = f
                    else:
                        u = lp(f, ob)
                        try:
                            sigs[r][k] = s + (u,)
                        except USER_ERRORS:
                            raise _Fallback from None
                        cmd[r] = u
                if not block.step(k, cmd):
                    raise _Fallback
            if not block.healthy(n):
                raise _Fallback
        finally:
            block.binding.restore()
        for grp, gs in zip(groups, gsigs):
            for pos, r in enumerate(grp.idx):
                sigs[r] = gs[:, pos]
        wall = (time.perf_counter() - t_start) / nr
        out, cols = [], []
        for r in range(nr):
            try:
                cols.append(self._columns(r, trace[r], f_cmd[r], sigs[r], sig_names[r], rigs[r]))
            except SimulationError as exc:
                cols.append(exc)
        ok = [r for r in range(nr) if not isinstance(cols[r], SimulationError)]
        met = {}
        for tracking in (False, True):
            rows = [r for r in ok if CONTROLLERS[members[r][0].controllers[members[r][1]].kind].needs_actuator
                    == tracking]
            if rows:
                stack = {c: np.stack([cols[r][c] for r in rows]) for c in _METRIC_COLUMNS}
                stack["t"] = cols[rows[0]]["t"]
                loads = np.array([rigs[r].static_tyre_load for r in rows])
                met.update(zip(rows, vectorised.run_metrics(stack, loads, sc0.sim.control_timestep, tracking)))
        for r in range(nr):
            if r not in met:
                out.append(cols[r])
                continue
            sc, j = members[r]
            cfg = sc.controllers[j]
            out.append(RunResult(name=cfg.name or cfg.kind, controller=cfg.kind, timeseries=cols[r], metrics=met[r],
                                 rig=rigs[r].as_dict(), wall_time=wall, model=parts[r][0]))
        return out

    def _columns(self, r, tr, f_cmd, sig, sig_names, rigp) -> dict:
        """The run's columns, as :func:`simulate_run` makes them (SimulationError where one is not finite)."""
        sc, j = self.members[r]
        cfg = sc.controllers[j]
        n = sc.n_control_steps
        f_cmd[n] = f_cmd[n - 1] if n else 0.0
        if sig_names and n:
            sig[n] = sig[n - 1]
        z_s, z_u, z_r = tr[:, 1], tr[:, 2], tr[:, 3]
        ts = {"t": tr[:, 0].copy(), "z_r": z_r.copy(), "z_s": z_s.copy(), "z_u": z_u.copy(),
              "body_acc": tr[:, 4].copy(), "susp_defl": z_s - z_u, "tyre_defl": z_u - z_r,
              "tyre_force": np.maximum(0.0, rigp.k_t * (rigp.tyre_rest - tr[:, 6])),
              "f_act": tr[:, 5].copy(), "f_cmd": np.asarray(f_cmd, dtype=float)}
        for i, s in enumerate(sig_names):
            ts[s] = sig[:, i].copy()
        name = cfg.name or cfg.kind
        bad = [c for c in TRACE_COLUMNS if not np.all(np.isfinite(ts[c]))]
        if bad:
            t_bad = ts["t"][np.argmax(~np.isfinite(ts[bad[0]]))]
            raise SimulationError(f"scenario {sc.name!r}, run {name!r}: non-finite {bad} from t = {t_bad:.4f} s")
        return ts


_METRIC_COLUMNS = ("z_s", "body_acc", "susp_defl", "tyre_defl", "tyre_force", "f_act", "f_cmd")
