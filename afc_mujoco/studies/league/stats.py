"""The league's statistics: the score a breach carries, intervals over roads and seeds, convergence
of the tuning and gains at their bounds.

The rules, as report.md states them:

- **A test-road breach carries into the score**: a row that breaks a limit on a test road scores
  ``score × (1 + Σ_k max(0, m_k / limit_k − 1))`` (:func:`charged`): 20 % over the force rating
  makes that road's score 1.2 times what it measured.  The score of record of a design is the
  mean of the charged scores over the test roads.
- **The statistic of a scheme** over its seeds is the median (of each seed's mean over the test
  roads); its spread is the worst seed.
- **Intervals** (:func:`bootstrap`): a percentile bootstrap, :data:`BOOTSTRAP` resamples, over
  the test roads (the same resampled roads for both schemes of a difference: they drove the same
  roads) and, independently per scheme, over its seeds (their tunings are independent); a 95 %
  interval.  Two schemes whose difference's interval holds 0 are tied.  With three seeds the
  seed resampling makes the interval conservative (on synthetic leagues it covers the true
  difference more often than 95 %, tests/test_league_verdict.py): it errs towards calling a
  tie, so a small real difference may show as one.  The resampling draws
  from the suite's seed: the same suite gives the same intervals.
- **Converged** (:func:`convergence`): in every seed, the best training score after the first
  three quarters of the evaluations is within :data:`CONVERGED` (1 %) of the final best, and
  some point was feasible by then.
- **At a bound** (:func:`at_bounds`): a chosen gain within :data:`BOUND_MARGIN` (2 %) of its
  search interval of a bound, in the optimiser's coordinate (of log(high/low) on a log scale).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["BOOTSTRAP", "LEVEL", "CONVERGED", "BOUND_MARGIN", "charged", "limit_excess", "statistic",
           "bootstrap", "convergence", "at_bounds"]

#: Bootstrap resamples of every interval.
BOOTSTRAP = 2000
#: Two-sided coverage of the intervals.
LEVEL = 0.95
#: Largest relative improvement of the best training score over the last quarter of the budget
#: of a converged tuning.
CONVERGED = 0.01
#: A chosen gain this close to a bound (fraction of its search interval) is reported.
BOUND_MARGIN = 0.02


def limit_excess(metrics: dict, limits: dict[str, float]) -> float:
    """Σ over the limits of the relative excess max(0, metric / limit − 1) [-] (0: every limit met)."""
    return float(sum(max(0.0, metrics[k] / lim - 1.0) for k, lim in limits.items()))


def charged(score: float, excess: float) -> float:
    """The score of a road with the breach carried: score × (1 + excess)."""
    return score * (1.0 + excess)


def statistic(values: np.ndarray) -> float:
    """values[road, seed] -> the median over the seeds of the mean over the roads."""
    return float(np.median(np.mean(values, axis=0)))


def bootstrap(a: np.ndarray, b: np.ndarray | None, rng: np.random.Generator,
              n: int = BOOTSTRAP) -> tuple[float, float, float]:
    """(statistic(a) − statistic(b), low, high): the difference of two schemes (b None: of a alone)
    with its percentile interval; a, b are [road, seed] arrays over the same roads."""
    a = np.asarray(a, dtype=float)
    roads, sa = a.shape
    sb = 0 if b is None else np.asarray(b).shape[1]
    r = rng.integers(0, roads, size=(n, roads))
    ia = rng.integers(0, sa, size=(n, sa))
    # mean over resampled roads for every seed, then the median over resampled seeds
    ma = np.median(np.take_along_axis(a[r].mean(axis=1), ia, axis=1), axis=1)
    point = statistic(a)
    if b is not None:
        b = np.asarray(b, dtype=float)
        ib = rng.integers(0, sb, size=(n, sb))
        ma = ma - np.median(np.take_along_axis(b[r].mean(axis=1), ib, axis=1), axis=1)
        point -= statistic(b)
    lo, hi = np.quantile(ma, [(1 - LEVEL) / 2, (1 + LEVEL) / 2])
    return point, float(lo), float(hi)


def convergence(curves: list[list[float]]) -> dict:
    """From each seed's best-so-far training score (after each evaluation): whether the tuning
    converged (module rule), the worst seed's improvement over the last quarter [-], the final
    scores and their spread (max − min over the median) [-] (None unless every seed found a feasible
    point and there are two or more)."""
    finals, late = [], []
    for c in curves:
        if not c:
            continue
        i = max(0, math.ceil(0.75 * len(c)) - 1)
        final, before = c[-1], c[i]
        finals.append(final)
        late.append(math.inf if not (math.isfinite(before) and math.isfinite(final))
                    else (before - final) / abs(final) if final else 0.0)
    finite = [f for f in finals if math.isfinite(f)]
    spread = (max(finite) - min(finite)) / abs(float(np.median(finite))) if len(finite) == len(finals) > 1 \
        and np.median(finite) else None
    worst = max(late) if late else math.inf
    return {"converged": bool(late) and worst <= CONVERGED, "late_improvement": worst, "finals": finals,
            "spread": spread}


def at_bounds(scheme, x) -> list[str]:
    """The tuned keys whose chosen coordinate (in [0, 1]) is within BOUND_MARGIN of a bound, each as
    ``key = value (low|high bound value)``."""
    out = []
    for g, u in zip(scheme.tune, x or []):
        if u <= BOUND_MARGIN:
            out.append(f"{g.key} = {g.value(u):.4g} (low bound {g.low:g})")
        elif u >= 1.0 - BOUND_MARGIN:
            out.append(f"{g.key} = {g.value(u):.4g} (high bound {g.high:g})")
    return out
