"""Benchmark: per-call cost of the fuzzy components at the 1 kHz control step.

Measures in one run, on this machine (best of ``--repeat`` means over ``--calls`` calls,
inputs cycled from a fixed list so no call sees a cached value):
  * Mamdani FL (``MamdaniFuzzy.__call__``, 101-point COG) against
      - brute force: each of the 49 rules clips its own output set, max over rules;
      - naive numpy: the same vectorised algorithm allocating its arrays every call;
  * adaptive fuzzy evaluate + update (the loop's pattern: ``y = af(x_k)`` then
    ``af.update(x_k, g)``), both kernels, for M = 4 ... 49 rules, against a naive
    numpy transcription of eq. 5 and the gradients (allocating every call);
and prints the ratios and whether the 20 us per call target is met.

    python benchmarks/bench_fuzzy.py [--repeat 15] [--calls 1000]

The machine is shared: the minimum over repeats is the figure least disturbed by
other processes; rerun if a row looks out of line with its neighbours.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from afc_mujoco.intelligent.adaptive_fuzzy import PYTHON_MAX_RULES, AdaptiveFuzzy
from afc_mujoco.intelligent.fuzzy import DEFAULT_WIDTH, LABELS, RULE_TABLE, MamdaniFuzzy

TARGET_US = 20.0
CENTRES = np.linspace(-1.0, 1.0, 7)


def per_call_us(fn, inputs, repeat):
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for args in inputs:
            fn(*args)
        best = min(best, time.perf_counter() - t0)
    return 1e6 * best / len(inputs)


# -- FL baselines ---------------------------------------------------------------------

def make_fl_brute(n_grid=101, width=DEFAULT_WIDTH, gain=1.0):
    y = np.linspace(-1.0, 1.0, n_grid)
    out_sets = np.exp(-0.5 * ((y[None, :] - CENTRES[:, None]) / width) ** 2)
    idx = [[LABELS.index(lab) for lab in row] for row in RULE_TABLE]

    def fl(u1, u2):
        m1 = [math.exp(-0.5 * ((u1 - c) / width) ** 2) for c in CENTRES]
        m2 = [math.exp(-0.5 * ((u2 - c) / width) ** 2) for c in CENTRES]
        mu = np.zeros(n_grid)
        for i in range(7):
            for j in range(7):
                mu = np.maximum(mu, np.minimum(min(m1[i], m2[j]), out_sets[idx[i][j]]))
        return gain * np.trapezoid(y * mu, y) / np.trapezoid(mu, y)
    return fl


def make_fl_naive_numpy(n_grid=101, width=DEFAULT_WIDTH, gain=1.0):
    y = np.linspace(-1.0, 1.0, n_grid)
    out_sets = np.exp(-0.5 * ((y[None, :] - CENTRES[:, None]) / width) ** 2)
    idx = np.array([[LABELS.index(lab) for lab in row] for row in RULE_TABLE]).ravel()

    def fl(u1, u2):
        m = np.exp(-0.5 * ((np.array([[u1], [u2]]) - CENTRES) / width) ** 2)
        fire = np.minimum.outer(m[0], m[1]).ravel()
        strength = np.array([fire[idx == k].max() for k in range(7)])
        mu = np.minimum(out_sets, strength[:, None]).max(axis=0)
        return gain * np.trapezoid(y * mu, y) / np.trapezoid(mu, y)
    return fl


# -- AF baseline ----------------------------------------------------------------------

def make_af_naive_numpy(n_mf, rate=0.1):
    axis = np.linspace(-1.0, 1.0, n_mf)
    xbar = np.array([[a, b] for a in axis for b in axis])
    sigma = np.full_like(xbar, 2.0 / (n_mf - 1) / (2.0 * math.sqrt(math.log(2.0))))
    ybar = np.zeros(len(xbar))

    def step(u1, u2, g):
        nonlocal ybar, xbar, sigma
        u = np.array([u1, u2])
        z = np.prod(np.exp(-(((u - xbar) / sigma) ** 2)), axis=1)
        b = z.sum()
        f = ybar @ z / b
        c = (2.0 * g * (ybar - f) * z / b)[:, None]
        gx = c * (u - xbar) / sigma ** 2
        gs = c * (u - xbar) ** 2 / sigma ** 3
        ybar = np.clip(ybar - rate * g * z / b, -1.0, 1.0)
        xbar = xbar - rate * gx
        sigma = np.maximum(sigma - rate * gs, 0.05)
        return f
    return step


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--calls", type=int, default=1000)
    args = ap.parse_args()

    rng = np.random.default_rng(0)
    pts = rng.uniform(-1.1, 1.1, (args.calls, 2)).tolist()

    print(f"Mamdani FL, 7x7 rules, 101-point COG  (target {TARGET_US:.0f} us/call)")
    fl = MamdaniFuzzy(1.0, 1.0, 1.0)
    brute, naive = make_fl_brute(), make_fl_naive_numpy()
    check = max(abs(fl(*p) - brute(*np.clip(p, -1.0, 1.0))) for p in pts[:50])
    t_fl = per_call_us(fl, pts, args.repeat)
    t_brute = per_call_us(brute, pts[: max(200, args.calls // 10)], args.repeat)
    t_naive = per_call_us(naive, pts, args.repeat)
    print(f"  {'implementation':<28}{'us/call':>10}{'x project':>11}")
    print(f"  {'project (MamdaniFuzzy)':<28}{t_fl:>10.2f}{1.0:>11.2f}")
    print(f"  {'brute force (49 clips)':<28}{t_brute:>10.2f}{t_brute / t_fl:>11.2f}")
    print(f"  {'naive numpy (allocating)':<28}{t_naive:>10.2f}{t_naive / t_fl:>11.2f}")
    print(f"  max |project - brute| = {check:.1e} (normalised); target met: {t_fl <= TARGET_US}")

    print(f"\nAdaptive fuzzy, evaluate + update per step  (auto: python <= {PYTHON_MAX_RULES} rules)")
    print(f"  {'rules':<8}{'python':>9}{'numpy':>9}{'naive np':>10}{'auto':>8}"
          f"{'naive/auto':>12}{'target':>8}")
    grads = rng.uniform(-0.1, 0.1, args.calls).tolist()
    steps = [(p[0], p[1], g) for p, g in zip(pts, grads)]
    for n_mf in ((2, 2), (3, 3), (3, 4), (4, 4), (5, 5), (7, 7)):
        costs = {}
        for backend in ("python", "numpy"):
            af = AdaptiveFuzzy([1.0, 1.0], (-2000.0, 2000.0), n_mf=n_mf, backend=backend)

            def loop_step(u1, u2, g, af=af):
                x = (u1, u2)
                af.evaluate(x)
                af.update(x, g)
            costs[backend] = per_call_us(loop_step, steps, args.repeat)
        m = n_mf[0] * n_mf[1]
        auto = costs["python" if m <= PYTHON_MAX_RULES else "numpy"]
        t_naive_af = (per_call_us(make_af_naive_numpy(n_mf[0]), steps, args.repeat)
                      if n_mf[0] == n_mf[1] else math.nan)
        print(f"  {m:<8}{costs['python']:>9.2f}{costs['numpy']:>9.2f}{t_naive_af:>10.2f}"
              f"{auto:>8.2f}{t_naive_af / auto:>12.2f}{'met' if auto <= TARGET_US else 'MISSED':>8}")


if __name__ == "__main__":
    main()
