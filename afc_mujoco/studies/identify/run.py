"""Training the network by BP, PSO and PSO-then-BP over seeds, comparing them, and the held-out errors."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ...intelligent import MLP, BackProp, batch_loss, minimise
from .config import INPUTS, OUTPUTS, UNITS, IdentifyStudy, PSOConfig
from .data import Dataset, RoadData, build_dataset, record_dataset, road_pairs

__all__ = ["Curve", "bp_curve", "pso_curve", "pso_bp_curve", "best_within", "train_all", "verdict", "compare",
           "free_run", "held_out", "IdentifyResult", "run_identify"]

@dataclass
class Curve:
    """Best training loss found so far against the work done."""

    method: str
    seed: int
    iteration: np.ndarray     # weight updates done (BP epochs / PSO iterations) at each point
    evaluations: np.ndarray   # loss evaluations over the training data so far
    wall_time: np.ndarray     # [s] since the trainer started
    loss: np.ndarray          # best loss so far (normalised units, eq. 1 as a mean)
    weights: np.ndarray       # the best weights


def bp_curve(mlp: MLP, X: np.ndarray, Y: np.ndarray, evaluations: int, lr: float, momentum: float,
             seed: int = 0, method: str = "bp", _offset: tuple[int, int, float, float] | None = None) -> Curve:
    """Full-batch BP with momentum for ``evaluations`` epochs from ``mlp``'s weights."""
    opt = BackProp(mlp, lr=lr, momentum=momentum)
    n = int(evaluations)
    loss, wall = np.empty(n), np.empty(n)
    best_w, best = mlp.w.copy(), math.inf
    t0 = time.perf_counter()
    for k in range(n):
        w = mlp.w.copy()
        e = opt.step_batch(X, Y)          # loss of w (the weights before this update)
        if e < best:
            best, best_w = e, w
        loss[k], wall[k] = best, time.perf_counter() - t0
    it, ev = np.arange(n), np.arange(1, n + 1)
    if _offset is not None:
        i0, e0, w0, l0 = _offset
        it, ev, wall, loss = it + i0, ev + e0, wall + w0, np.minimum(loss, l0)
    return Curve(method, seed, it, ev, wall, loss, best_w)


def pso_curve(mlp: MLP, X: np.ndarray, Y: np.ndarray, evaluations: int, cfg: PSOConfig,
              rng: np.random.Generator, seed: int = 0, method: str = "pso") -> Curve:
    """PSO over the weights with at most ``evaluations`` loss evaluations."""
    p = cfg.n_particles
    times = []
    t0 = time.perf_counter()

    def f(W):
        e = batch_loss(mlp, W, X, Y)
        times.append(time.perf_counter() - t0)
        return e

    best_w, _, hist = minimise(f, mlp.n_weights, (-cfg.bound, cfg.bound), int(evaluations) // p - 1, rng,
                               n_particles=p, c1=cfg.c1, c2=cfg.c2, w=cfg.w, v_max_frac=cfg.v_max_frac)
    k = np.arange(hist.size)
    return Curve(method, seed, k, (k + 1) * p, np.asarray(times), hist.astype(float), best_w)


def pso_bp_curve(mlp: MLP, X, Y, evaluations: int, study: IdentifyStudy, rng, seed: int = 0) -> Curve:
    """PSO for ``pso_bp_split`` of the budget, then BP from its best weights."""
    p = study.pso.n_particles
    n_pso = (int(study.training.pso_bp_split * evaluations) // p) * p
    a = pso_curve(mlp, X, Y, n_pso, study.pso, rng, seed, "pso_bp")
    net = mlp.copy()
    net.w = a.weights
    b = bp_curve(net, X, Y, evaluations - int(a.evaluations[-1]), study.bp.lr, study.bp.momentum, seed,
                 "pso_bp", _offset=(int(a.iteration[-1]) + 1, int(a.evaluations[-1]), float(a.wall_time[-1]),
                                    float(a.loss[-1])))
    w = b.weights if b.loss[-1] < a.loss[-1] else a.weights
    return Curve("pso_bp", seed, *(np.concatenate([getattr(a, f), getattr(b, f)])
                                   for f in ("iteration", "evaluations", "wall_time", "loss")), w)


def best_within(curve: Curve, budget: float, by: str = "evaluations") -> float:
    """Best loss after at most ``budget`` evaluations (or iterations); nan before the first point."""
    axis = getattr(curve, by)
    j = int(np.searchsorted(axis, budget, side="right")) - 1
    return float(curve.loss[j]) if j >= 0 else math.nan


def _first_reach(curve: Curve, target: float) -> tuple[float, float]:
    hit = np.nonzero(curve.loss <= target)[0]
    if hit.size == 0:
        return math.inf, math.inf
    return float(curve.evaluations[hit[0]]), float(curve.wall_time[hit[0]])


def train_all(study: IdentifyStudy, data: Dataset, log: Callable[[str], None] = lambda s: None) -> dict:
    """Every method on every seed: {method: [Curve per seed]}."""
    sizes = (len(INPUTS), study.network.hidden, len(OUTPUTS))
    B = study.training.evaluations
    curves = {m: [] for m in study.training.methods}
    for seed in study.training.seeds:
        for m in study.training.methods:
            mlp = MLP(sizes, np.random.default_rng([seed, 1]), in_norm=data.in_norm, out_norm=data.out_norm)
            if m == "bp":
                c = bp_curve(mlp, data.X, data.Y, B, study.bp.lr, study.bp.momentum, seed)
            elif m == "pso":
                c = pso_curve(mlp, data.X, data.Y, B, study.pso, np.random.default_rng([seed, 2]), seed)
            else:
                c = pso_bp_curve(mlp, data.X, data.Y, B, study, np.random.default_rng([seed, 2]), seed)
            log(f"seed {seed} {m:<6}: loss {c.loss[-1]:.4g} after {int(c.evaluations[-1])} evaluations "
                f"({c.wall_time[-1]:.2f} s)")
            curves[m].append(c)
    return curves


# ---- comparison --------------------------------------------------------------------

def verdict(points: list, bp: list[float], pso: list[float], basis: str, wins: list[str] | None = None) -> str:
    """A sentence stating which method has the lower median loss at each comparison point."""
    lower = ["PSO" if q < b else "BP" if b < q else "tie" for b, q in zip(bp, pso)]
    detail = "; ".join(f"{pt}: BP {b:.3g} vs PSO {q:.3g}" + (f" (PSO lower in {w} seeds)" if wins else "")
                       for pt, b, q, w in zip(points, bp, pso, wins or [""] * len(points)))
    if all(x == "PSO" for x in lower):
        head = (f"PSO reaches a lower median training loss than BP at every point at equal {basis}: "
                "the chapter's claim that PSO converges faster than BP holds here")
    elif all(x == "BP" for x in lower):
        head = (f"BP reaches a lower median training loss than PSO at every point at equal {basis}: "
                "the chapter's claim that PSO converges faster than BP is not reproduced")
    else:
        head = f"mixed at equal {basis}: lower median loss by point " + ", ".join(
            f"{pt} {x}" for pt, x in zip(points, lower))
    return f"{head} ({detail})."


def compare(study: IdentifyStudy, curves: dict) -> dict:
    """The measured comparison: medians at equal evaluations, iterations, and to a target."""
    seeds = study.training.seeds
    p = study.pso.n_particles
    budgets = study.training.budget_list()
    med = lambda xs: float(np.median(xs))  # noqa: E731
    at = {m: [[best_within(c, b) for c in cs] for b in budgets] for m, cs in curves.items()}
    wins = [f"{sum(q < b for b, q in zip(at['bp'][i], at['pso'][i]))}/{len(seeds)}" for i in range(len(budgets))]
    eq_eval = {"budgets": budgets, "median_loss": {m: [med(v) for v in at[m]] for m in at},
               "loss_by_seed": {m: at[m] for m in at}, "pso_lower_in_seeds": wins}
    eq_eval["verdict"] = verdict([f"{b} evaluations" for b in budgets], eq_eval["median_loss"]["bp"],
                                 eq_eval["median_loss"]["pso"], "loss evaluations", wins)
    iters = [b // p - 1 for b in budgets]
    at_it = {m: [[best_within(c, i, "iteration") for c in curves[m]] for i in iters] for m in ("bp", "pso")}
    wins_it = [f"{sum(q < b for b, q in zip(at_it['bp'][i], at_it['pso'][i]))}/{len(seeds)}" for i in range(len(iters))]
    eq_it = {"iterations": iters, "median_loss": {m: [med(v) for v in at_it[m]] for m in at_it},
             "pso_lower_in_seeds": wins_it}
    eq_it["verdict"] = verdict([f"{i} iterations" for i in iters], eq_it["median_loss"]["bp"],
                               eq_it["median_loss"]["pso"], "iterations (BP epochs vs PSO iterations, "
                               f"PSO spending {p}x the evaluations)", wins_it)
    final = {m: med([c.loss[-1] for c in cs]) for m, cs in curves.items()}
    target = max(final.values())
    reach = {m: [_first_reach(c, target) for c in cs] for m, cs in curves.items()}
    to_target = {"target_loss": target,
                 "median_evaluations": {m: med([r[0] for r in rs]) for m, rs in reach.items()},
                 "median_wall_time_s": {m: med([r[1] for r in rs]) for m, rs in reach.items()}}
    e_bp, e_pso = to_target["median_evaluations"]["bp"], to_target["median_evaluations"]["pso"]
    faster = "PSO" if e_pso < e_bp else "BP" if e_bp < e_pso else "neither"
    to_target["verdict"] = (f"to the loss every method reaches at the end ({target:.3g}): median "
                            f"{e_bp:g} evaluations for BP, {e_pso:g} for PSO: {faster} gets there first.")
    return {"equal_evaluations": eq_eval, "equal_iterations": eq_it, "to_target": to_target,
            "final_median_loss": final, "verdict": eq_eval["verdict"]}


# ---- held-out errors -----------------------------------------------------------------

def free_run(mlp: MLP, road: RoadData, start: int) -> np.ndarray:
    """Parallel-model predictions of pairs start..end: the measured road, fed-back outputs."""
    z = road.measured
    y = z[start, 1:].tolist()
    out = np.empty((road.n_pairs - start, len(OUTPUTS)))
    for j, k in enumerate(range(start, road.n_pairs)):
        y = mlp.forward_sample([z[k, 0], y[0], y[1]])
        out[j] = y
    return out


def _errors(pred: np.ndarray, meas: np.ndarray, clean: np.ndarray) -> dict:
    out = {}
    for o, name in enumerate(OUTPUTS):
        rm = float(np.sqrt(np.mean((pred[:, o] - meas[:, o]) ** 2)))
        rc = float(np.sqrt(np.mean((pred[:, o] - clean[:, o]) ** 2)))
        sd = float(np.std(clean[:, o]))
        out[name] = {"rmse_vs_measured": rm, "rmse_vs_clean": rc,
                     "nrmse_vs_clean": rc / sd if sd > 0 else math.inf}
    return out


def held_out(study: IdentifyStudy, data: Dataset, curves: dict) -> dict:
    """One-step-ahead and free-run errors on the held-out pairs of every road."""
    sizes = (len(INPUTS), study.network.hidden, len(OUTPUTS))
    res = {"units": {o: UNITS[o] for o in OUTPUTS}, "roads": {}}
    Xt, Yt = [], []
    for r in data.roads:
        X, Y = road_pairs(r)
        Xt.append(X[r.n_train:])
        Yt.append(Y[r.n_train:])
    Xt, Yt = np.vstack(Xt), np.vstack(Yt)
    probe = MLP(sizes, in_norm=data.in_norm, out_norm=data.out_norm, weights=curves["bp"][0].weights)
    res["test_loss"] = {m: {"by_seed": batch_loss(probe, np.array([c.weights for c in cs]), Xt, Yt).tolist()}
                        for m, cs in curves.items()}
    for m in res["test_loss"]:
        res["test_loss"][m]["median"] = float(np.median(res["test_loss"][m]["by_seed"]))
    U = data.out_norm.to_unit(Xt[:, 1:]) - data.out_norm.to_unit(Yt)
    res["test_loss"]["persistence"] = {"median": 0.5 * float(np.sum(U * U)) / U.shape[0]}
    for r in data.roads:
        X, Y = road_pairs(r)
        _, Yc = road_pairs(r, clean=True)
        s = r.n_train
        road = {"test_pairs": r.n_pairs - s, "persistence": _errors(X[s:, 1:], Y[s:], Yc[s:])}
        for m, cs in curves.items():
            net = MLP(sizes, in_norm=data.in_norm, out_norm=data.out_norm, weights=cs[0].weights)
            road[m] = {"seed": cs[0].seed, "one_step": _errors(net(X[s:]), Y[s:], Yc[s:]),
                       "free_run": _errors(free_run(net, r, s), Y[s:], Yc[s:])}
        res["roads"][r.name] = road
    return res


# ---- running a study -------------------------------------------------------------------

@dataclass
class IdentifyResult:
    study: IdentifyStudy
    data: Dataset
    curves: dict
    comparison: dict
    held_out: dict
    wall_time: float
    models: dict = field(default_factory=dict)   # method -> MLP of the first seed


def run_identify(study: IdentifyStudy, log: Callable[[str], None] = lambda s: None) -> IdentifyResult:
    """Record the data, train every method on every seed, compare, evaluate on held-out data."""
    t0 = time.perf_counter()
    roads = record_dataset(study, log)
    data = build_dataset(roads, study.network.range_margin)
    log(f"{data.X.shape[0]} training pairs from {sum(not r.test_only for r in roads)} road(s)")
    curves = train_all(study, data, log)
    sizes = (len(INPUTS), study.network.hidden, len(OUTPUTS))
    models = {m: MLP(sizes, in_norm=data.in_norm, out_norm=data.out_norm, weights=cs[0].weights)
              for m, cs in curves.items()}
    comparison = compare(study, curves)
    U = data.out_norm.to_unit(data.X[:, 1:]) - data.out_norm.to_unit(data.Y)
    comparison["persistence_train_loss"] = 0.5 * float(np.sum(U * U)) / U.shape[0]
    return IdentifyResult(study, data, curves, comparison, held_out(study, data, curves),
                          time.perf_counter() - t0, models)
