"""Designed on the model: a model-based scheme's tuned keys optimised on the *linear* quarter car.

:func:`design_on_model` does for a model-based controller (one whose design ends as a discrete
:class:`~afc_mujoco.controllers.discrete.LTIPolicy`, ``.policy``: ``lqr``, ``hinf``) what a league's
tuning does on the MuJoCo rig, without any MuJoCo run: the same tuned keys within the same
bounds, the same objective and the same limits, each evaluated on the sampled linear quarter car
of :func:`afc_mujoco.controllers.discrete.closed_loop` on the same training roads.

One evaluation, for optimiser coordinates u in [0, 1]^n:

1. the gains ``g.value(u_i)`` set into the scheme's controller table (dotted keys nest) and the
   controller built through the registry (:func:`afc_mujoco.controllers.make_controller`) with
   the context a run gives it (:func:`afc_mujoco.build.controller_context`: the nominal rig and
   the control period ``sim.control_timestep``);
2. its policy closed around the sampled linear quarter car of the rig the case simulates
   (:func:`afc_mujoco.build.rig_params`, overrides included) with the rig's timing (the reading
   at t_k sees f_{k−1}; f_k acts over [t_k, t_k+1)) and an ideal strut: the linear model has no
   actuator dynamics, no bump stops, no tyre lift-off, no sensor noise or DAQ;
3. each road stepped on the control grid t_k = k dt, k = 0..n (n = ``sc.n_control_steps``), the
   road velocity held over each period as (z_r(t_k+1) − z_r(t_k))/dt (exact for a road linear
   between samples), from rest at the static equilibrium;
4. the metrics of :mod:`afc_mujoco.metrics` the linear model gives (:data:`LINEAR_METRICS`) over
   the n + 1 rows as :func:`~afc_mujoco.metrics.compute_metrics` takes them: body_disp is the
   absolute z_s, ``dynamic_tyre_load_ratio`` = k_t RMS(z_u − z_r) / ((m_s + m_u) g) (the linear
   tyre force's dynamic part), ``f_cmd_peak`` the peak command, ``f_act`` the force acting at t_k
   (f_{k−1}: an ideal strut, so ``f_act_peak`` is the peak command too), ``body_acc_wk_rms``
   through :func:`~afc_mujoco.metrics.wk_weight`;
5. the objective the league's :func:`~afc_mujoco.studies.league.run.score` way (per road the
   weighted mean of metric / passive metric, then the mean over the roads), the passive
   reference being the same linear model with no force; the constraints the league's
   :func:`~afc_mujoco.studies.league.run.violations` (per limit, max over roads of metric /
   limit − 1; <= 0 met).

Objective or limit keys the linear model cannot give (``lift_off_time``, a half car's pitch
metrics, anything else) are left out and named in :attr:`ModelDesign.notes`.

Optimiser: ``scipy.optimize.differential_evolution`` over [0, 1]^n with ``seed`` (deterministic:
the same inputs and seed give the same design to the bit; OpenBLAS held to one thread while it
runs), population 10 n from a Latin hypercube, ``polish`` off, ``budget`` evaluations at most:
budget // (10 n) − 1 generations after the initial population (the default 300 with 4 keys: 280);
a budget below one population draws that many seeded Latin-hypercube points instead.  Measured
(2 shared cores): 280 LQR evaluations take 1.8 s on the CI suite's one 1.5 s road and 5.5 s on
default.toml's three roads (9000 control steps); an ``hinf`` design costs ~0.3 s itself.

Limits by the feasibility-first rule (Deb), as one scalar: a feasible point scores its objective; an infeasible one :data:`INFEASIBLE` + its total relative excess (sum of the
positive constraints), so every feasible point beats every infeasible one and among the
infeasible the smaller excess wins; a point whose design is refused (the controller raises
ValueError or ArithmeticError) or whose sampled loop is unstable scores :data:`FAILED`.

What the model does not see: the optimum tends to sit on a limit, and on a tyre-load limit the
linear tyre (always in contact) is optimistic.  Measured on scenarios/league/ci.toml (lqr, four
scales): designed against the suite's dynamic_tyre_load_ratio 0.5 the model's RMS ratio was
0.496 and the rig's tyre lifted off (61 ms on the training road; the league score on the test
roads 0.87, the tuned pid's 0.33); the same design against 0.4 scored 0.37, against 0.3 0.23.
"""

from __future__ import annotations

import contextlib
import copy
import ctypes
import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

__all__ = ["ModelDesign", "design_on_model", "with_values", "LINEAR_METRICS", "linear_case_metrics", "INFEASIBLE", "FAILED",
           "DEFAULT_BUDGET"]

#: The metrics the linear model gives (keys of afc_mujoco.metrics plus the league's f_cmd_peak).
LINEAR_METRICS = ("body_disp_rms", "body_disp_peak", "body_acc_rms", "body_acc_peak", "susp_defl_rms",
                  "susp_defl_peak", "tyre_defl_rms", "tyre_defl_peak", "dynamic_tyre_load_ratio", "f_act_rms",
                  "f_act_peak", "f_cmd_peak", "body_acc_wk_rms")

#: Score offset of an infeasible point (feasibility first): its total relative excess is added.
INFEASIBLE = 1.0e6
#: Score of a point whose design is refused or whose sampled linear loop is unstable.
FAILED = 1.0e12
#: Default number of evaluations (each: one design and one linear run per road).
DEFAULT_BUDGET = 300


@dataclass
class ModelDesign:
    """The result of :func:`design_on_model`.

    u: optimiser coordinates in [0, 1] of the chosen point, in the order of ``gains`` given;
    gains: key -> value [unit of the key]; model_objective: the league objective on the linear
    model [-] (1 = passive); model_constraints: limit -> max relative excess over the roads (<= 0
    met); feasible: every limit met on the model; evaluations: designs evaluated;
    per_road / passive: the linear model's metrics of the chosen point and of the passive model,
    one dict per case; notes: what the model left out (one line each)."""

    u: list[float]
    gains: dict[str, float]
    model_objective: float
    model_constraints: dict[str, float]
    feasible: bool
    evaluations: int
    per_road: list[dict] = field(default_factory=list)
    passive: list[dict] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


@dataclass
class _Case:
    """One training road on the control grid: the plant, its timing and the road velocity."""

    q: object            # linear.QuarterCar of the simulated rig
    dt: float            # control period [s]
    zd: np.ndarray       # held road velocity per period, n values [m/s]
    z0: float            # road height at t_0 [m]
    static_load: float   # (m_s + m_u) g [N]
    context: object      # ControlContext of the case's controllers
    key: tuple           # what the controller's design depends on


def _prepare(sc) -> _Case:
    from . import build, linear
    from .scenario import make_scenario_road
    if getattr(sc.rig, "kind", "quarter_car") != "quarter_car":
        raise ValueError(f"design_on_model: rig kind {sc.rig.kind!r}: the linear model is the quarter car's")
    rig = build.rig_params(sc)
    q = linear.QuarterCar.from_mapping(rig)
    dt = sc.sim.control_timestep
    n = sc.n_control_steps
    t = np.arange(n + 1) * dt
    z = np.asarray(make_scenario_road(sc)(t)[0], dtype=float)
    ctx = build.controller_context(sc)
    key = (dt, tuple(sorted(ctx.rig.as_dict().items())))
    return _Case(q, dt, np.diff(z) / dt, float(z[0]), (q.sprung_mass + q.unsprung_mass) * rig["gravity"], ctx,
                 key)


def _loop_matrices(q, dt: float, policy):
    """(A, B, C) of the sampled closed loop with outputs body_acc, susp_defl, tyre_defl, f_cmd and
    body_disp = (z_s − z_u) + (z_u − z_r) + z_r (see discrete.closed_loop for the state)."""
    from .controllers.discrete import closed_loop
    loop = closed_loop(q, dt, policy)
    A, B, C = np.asarray(loop.A), np.asarray(loop.B)[:, 0], np.asarray(loop.C)
    disp = np.zeros(A.shape[0])
    disp[[0, 2, 4]] = 1.0
    return A, B, np.vstack([C, disp])


#: Block length of the Markov parameters (:func:`_response`).
_BLOCK = 64


def _response(A: np.ndarray, B: np.ndarray, C: np.ndarray, w: np.ndarray, s0: np.ndarray) -> np.ndarray:
    """Rows y_k = C s_k, k = 0..n, of s_{k+1} = A s_k + B w_k from s_0 (n = len(w)).

    y_k = C A^k s_0 + Σ_{i<k} h_{k−1−i} w_i with the Markov parameters h_m = C A^m B: the powers
    A^m [B, s_0] by blocks of _BLOCK (one product by A^{_BLOCK} per block), the sum by FFT
    convolution -- the same numbers as the step-by-step recursion to round-off
    (tests/test_objective_matched.py holds it to 1e-9 of an independent stepping), in a few ms
    for thousands of steps where a Python loop takes tens."""
    from scipy.signal import fftconvolve
    n, ns = w.size, A.shape[0]
    V = np.empty((ns, n + 1, 2))   # V[:, m] = A^m [B, s_0]
    V[:, 0, 0], V[:, 0, 1] = B, s0
    for m in range(1, min(_BLOCK, n + 1)):
        V[:, m] = A @ V[:, m - 1]
    AL = np.linalg.matrix_power(A, _BLOCK)
    for start in range(_BLOCK, n + 1, _BLOCK):
        stop = min(start + _BLOCK, n + 1)
        V[:, start:stop] = (AL @ V[:, start - _BLOCK:stop - _BLOCK].reshape(ns, -1)).reshape(ns, -1, 2)
    H = (C @ V[:, :, 0]).T         # h_m, (n + 1, outputs)
    Y = (C @ V[:, :, 1]).T         # the free response from s_0
    if n:
        Y[1:] += fftconvolve(H[:n], w[:, None], axes=0)[:n]
    return Y


def _passive_policy():
    from .controllers.discrete import LTIPolicy
    return LTIPolicy(np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), ("susp_defl",))


def linear_case_metrics(case: _Case, policy) -> dict[str, float] | None:
    """:data:`LINEAR_METRICS` of ``policy`` (None: passive) on one prepared case, or None when the
    sampled loop is unstable (spectral radius >= 1 but the road height's eigenvalue)."""
    from .metrics import wk_weight
    A, B, C = _loop_matrices(case.q, case.dt, _passive_policy() if policy is None else policy)
    if policy is not None:   # the road height (state 4) is an integrator of the input alone
        if not np.max(np.abs(np.linalg.eigvals(np.delete(np.delete(A, 4, axis=0), 4, axis=1)))) < 1.0:
            return None
    s0 = np.zeros(A.shape[0])
    s0[2], s0[4] = -case.z0, case.z0   # at rest: z_s = z_u = 0, the road at z_r(t_0)
    acc, susp, tyre, f, disp = _response(A, B, C, case.zd, s0).T
    f = f.copy()
    n = case.zd.size
    f[n] = f[n - 1]                           # the trace holds the last command
    f_act = np.concatenate([[0.0], f[:-1]])   # acting at t_k: f_{k-1}
    rms = lambda x: float(np.sqrt(np.mean(x * x)))
    peak = lambda x: float(np.max(np.abs(x)))
    return {
        "body_disp_rms": rms(disp), "body_disp_peak": peak(disp),
        "body_acc_rms": rms(acc), "body_acc_peak": peak(acc),
        "susp_defl_rms": rms(susp), "susp_defl_peak": peak(susp),
        "tyre_defl_rms": rms(tyre), "tyre_defl_peak": peak(tyre),
        "dynamic_tyre_load_ratio": case.q.k_t * rms(tyre) / case.static_load,
        "f_act_rms": rms(f_act), "f_act_peak": peak(f_act), "f_cmd_peak": peak(f),
        "body_acc_wk_rms": rms(wk_weight(acc, 1.0 / case.dt)),
    }


# (get, set) names of OpenBLAS's thread count in the builds numpy, scipy and slycot ship.
_BLAS_THREAD_API = (("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
                    ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
                    ("openblas_get_num_threads", "openblas_set_num_threads"))


@contextlib.contextmanager
def _one_blas_thread():
    """One OpenBLAS thread in every OpenBLAS this process has loaded, restored after.

    The designs solve many small (5..12) matrix problems; with a thread pool on shared cores the
    threads fight: measured here, 2 cores, 280 LQR evaluations took 38.6 s with the default pool
    and 4 s with one thread.  The worker processes of a league get this from their environment
    (studies.league.run.single_thread_blas); this sets it at run time, where the loaded libraries
    can be found (Linux: /proc/self/maps; elsewhere nothing changes)."""
    restore = []
    try:
        with open("/proc/self/maps") as fh:
            paths = sorted({ln.split()[-1] for ln in fh if "openblas" in ln.lower() and ln.split()[-1].startswith("/")})
    except OSError:
        paths = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for get, put in _BLAS_THREAD_API:
            if hasattr(lib, get) and hasattr(lib, put):
                getf, setf = getattr(lib, get), getattr(lib, put)
                getf.restype, setf.argtypes = ctypes.c_int, [ctypes.c_int]
                restore.append((setf, int(getf())))
                setf(1)
                break
    try:
        yield
    finally:
        for setf, n in restore:
            setf(n)


def with_values(table: dict, values: Mapping[str, float]) -> dict:
    """A copy of a controller table with each (dotted) key set to its value (``pid.kp`` nests)."""
    out = copy.deepcopy(table)
    for key, value in values.items():
        *path, last = key.split(".")
        node = out
        for part in path:
            node = node.setdefault(part, {})
        node[last] = value
    return out


class _NoLinearPolicy(Exception):
    pass


def _policy_of(controller: dict, values: Mapping[str, float], context):
    """The built controller's LTIPolicy (raises _NoLinearPolicy if it has none)."""
    from .controllers import make_controller
    from .controllers.discrete import LTIPolicy
    params = with_values({k: v for k, v in controller.items() if k not in ("kind", "name")}, values)
    policy = getattr(make_controller(controller["kind"], params, context), "policy", None)
    if not isinstance(policy, LTIPolicy):
        raise _NoLinearPolicy()
    return policy


def design_on_model(controller: dict, gains: Sequence, cases: Sequence, objective: Mapping[str, float],
                    limits: Mapping[str, float], seed: int = 0, budget: int = DEFAULT_BUDGET) -> ModelDesign:
    """Optimise a model-based scheme's tuned keys on the linear quarter car (no MuJoCo run).

    controller: the scheme's controller table (``kind`` and fixed keys, e.g. ``{"kind": "lqr"}``);
    gains: the tuned keys, objects with ``.key``, ``.low``, ``.high``, ``.scale`` and
    ``.value(u)`` (:class:`afc_mujoco.studies.league.config.Gain`); cases: the validated training
    scenarios (:func:`afc_mujoco.scenario.parse_scenario`; each gives the rig, the control period,
    the road and the duration; its own controllers are not used); objective: metric -> weight;
    limits: metric -> limit [unit of the metric]; seed: the optimiser's seed; budget: the most
    evaluations (>= 1).  Returns a :class:`ModelDesign`.

    Raises ValueError naming the kind when the controller has no linear policy (``.policy``, an
    LTIPolicy), when no objective key is one the model gives, when a case is not a quarter car,
    or when a passive objective metric is zero on a road."""
    with _one_blas_thread():
        return _design(controller, gains, cases, objective, limits, seed, budget)


def _design(controller, gains, cases, objective, limits, seed, budget) -> ModelDesign:
    from scipy.optimize import differential_evolution
    from .controllers import CONTROLLERS

    kind = controller.get("kind") if isinstance(controller, Mapping) else None
    if kind not in CONTROLLERS:
        raise ValueError(f"design_on_model: unknown controller kind {kind!r}")
    if not cases:
        raise ValueError("design_on_model: no training cases")
    if not gains:
        raise ValueError(f"design_on_model: {kind}: no tuned keys")
    if not (isinstance(budget, int) and budget >= 1):
        raise ValueError(f"design_on_model: budget must be an integer >= 1, got {budget!r}")
    notes = []
    obj = {k: float(w) for k, w in objective.items() if k in LINEAR_METRICS}
    lim = {k: float(v) for k, v in limits.items() if k in LINEAR_METRICS}
    left = [k for k in objective if k not in obj] + [k for k in limits if k not in lim]
    if left:
        notes.append(f"left out (the linear model does not give them): {', '.join(left)}")
    if not obj or not sum(obj.values()) > 0:
        raise ValueError(f"design_on_model: {kind}: no objective metric the linear model gives "
                         f"(objective {sorted(objective)}; it gives {', '.join(LINEAR_METRICS)})")
    notes.append("linear quarter car: ideal strut (f_act = command, no actuator dynamics), no bump stops, "
                 "tyre always in contact, exact sensors")
    prepared = [_prepare(sc) for sc in cases]
    refusal = (f"design_on_model: controller kind {kind!r} has no linear policy (an LTIPolicy as its "
               f".policy; the model-based kinds: lqr, hinf)")
    # The kind's test: its design at the middle of the bounds, else with its fixed keys alone
    # (a refused design tells nothing: the evaluations will meet it).
    for probe in ({g.key: g.value(0.5) for g in gains}, {}):
        try:
            _policy_of(controller, probe, prepared[0].context)
            break
        except _NoLinearPolicy:
            raise ValueError(refusal) from None
        except (ValueError, ArithmeticError, np.linalg.LinAlgError):
            continue
    passive = [linear_case_metrics(c, None) for c in prepared]
    zero = [f"case {i}: {k}" for i, p in enumerate(passive) for k in obj if not p[k] > 0]
    if zero:
        raise ValueError(f"design_on_model: the passive linear model is zero on {', '.join(zero)}")
    total = sum(obj.values())

    def evaluate(u):
        values = {g.key: g.value(x) for g, x in zip(gains, u)}
        policies = {}
        try:
            for c in prepared:
                if c.key not in policies:
                    policies[c.key] = _policy_of(controller, values, c.context)
        except _NoLinearPolicy:
            raise ValueError(refusal) from None
        except (ValueError, ArithmeticError, np.linalg.LinAlgError):
            return None
        ms = [linear_case_metrics(c, policies[c.key]) for c in prepared]
        if any(m is None for m in ms) or any(not math.isfinite(v) for m in ms for v in m.values()):
            return None
        o = float(np.mean([sum(w * m[k] / p[k] for k, w in obj.items()) / total for m, p in zip(ms, passive)]))
        cons = {k: max(m[k] for m in ms) / v - 1.0 for k, v in lim.items()}
        return o, cons, ms

    count = [0]

    def scalar(u):
        count[0] += 1
        r = evaluate(u)
        if r is None:
            return FAILED
        o, cons, _ = r
        excess = sum(max(0.0, v) for v in cons.values())
        return o if excess <= 0.0 else INFEASIBLE + excess

    n = len(gains)
    popsize = 10
    pop = popsize * n
    maxiter = max(0, budget // pop - 1)
    if budget < pop:   # fewer evaluations than one population: a seeded Latin hypercube of that many
        rng = np.random.default_rng(seed)
        pts = (rng.permuted(np.tile(np.arange(budget), (n, 1)), axis=1).T + rng.random((budget, n))) / budget
        vals = [scalar(p) for p in pts]
        best = pts[int(np.argmin(vals))]
    else:
        res = differential_evolution(scalar, [(0.0, 1.0)] * n, seed=seed, popsize=popsize, maxiter=maxiter,
                                     polish=False, tol=0.0, init="latinhypercube", updating="immediate")
        best = res.x
    u = [float(min(1.0, max(0.0, x))) for x in best]
    r = evaluate(u)
    if r is None:
        raise ValueError(f"design_on_model: {kind}: no point within the bounds gives a stable linear design "
                         f"({count[0]} evaluations)")
    o, cons, ms = r
    return ModelDesign(u=u, gains={g.key: g.value(x) for g, x in zip(gains, u)}, model_objective=o,
                       model_constraints=cons, feasible=all(v <= 0.0 for v in cons.values()),
                       evaluations=count[0], per_road=ms, passive=passive, notes=notes)
