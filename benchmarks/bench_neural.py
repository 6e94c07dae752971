"""Benchmark: per-call cost of the intelligent components inside a 1 ms control step.

Measures in one run, on this machine, each against a naive numpy baseline:
  * forward  -- 1-3-1 network, one sample: ``MLP.forward_sample`` (plain floats)
                vs ``MLP.forward`` (numpy);
  * LM step  -- one on-line Levenberg–Marquardt update of the 1-3-1 network (10
                weights): ``OnlineLM.step`` (Sherman–Morrison, plain floats) vs
                numpy forward + analytic ``MLP.jacobian`` + dense ``(JᵀJ + μI)⁻¹Jᵀe``
                solve + weight update;
  * shaper   -- ``Shaper.__call__`` (ring buffer) of a ZVD shaper for a 1.2 Hz mode at
                dt = 1 ms (838 samples of history) vs a numpy history array with
                ``np.roll`` + dot.
and prints the ratios and whether the targets hold: two LM updates per control step
(SANAFC's NN1 and NN2) <= 50 µs, one shaper call <= 5 µs.

    python benchmarks/bench_neural.py [--repeat 7] [--number 20000]
"""

from __future__ import annotations

import argparse
import math
import timeit

import numpy as np

from afc_mujoco.intelligent import MLP, Normaliser, OnlineLM, Shaper, dense_lm_step, shaper

LM_TARGET_US = 50.0       # two LM updates per 1 ms control step
SHAPER_TARGET_US = 5.0


def per_call_us(fn, number: int, repeat: int) -> float:
    """Best-of-``repeat`` mean time of one call [µs]."""
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def make_net(seed: int = 0) -> MLP:
    # NN1 of the seed's ch. 7: body acceleration [m/s²] → estimated mass [kg]
    return MLP((1, 3, 1), np.random.default_rng(seed), in_norm=Normaliser(-20.0, 20.0),
               out_norm=Normaliser(0.0, 400.0))


class NaiveLM:
    """The textbook numpy LM update (dense n×n solve), same maths as OnlineLM with fixed μ."""

    def __init__(self, mlp: MLP, mu: float = 1.0):
        self.mlp, self.mu = mlp, mu

    def step(self, x: float, y_target: float) -> float:
        xv = np.array([x])
        y = self.mlp.forward(xv)[0]
        J = self.mlp.jacobian(xv, unit=True)
        e = (y_target - y) / self.mlp.out_norm.half[0]
        self.mlp.w = self.mlp.w + dense_lm_step(J, [e], self.mu)
        return float(y)


class NaiveShaper:
    def __init__(self, times, amps, dt):
        n = np.rint(np.asarray(times) / dt).astype(int)
        self.h = np.zeros(n[-1] + 1)
        np.add.at(self.h, n, amps)
        self.hist = np.zeros_like(self.h)

    def __call__(self, u: float) -> float:
        self.hist = np.roll(self.hist, 1)
        self.hist[0] = u
        return float(self.h @ self.hist)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--number", type=int, default=20000)
    args = ap.parse_args()
    n, r = args.number, args.repeat
    rng = np.random.default_rng(0)
    xs = rng.uniform(-20.0, 20.0, 1024).tolist()
    ys = [150.0 + 2.0 * x for x in xs]

    net = make_net()
    state = {"k": 0}

    def nxt():
        k = state["k"] = (state["k"] + 1) & 1023
        return k

    fwd_fast = per_call_us(lambda: net.forward_sample((xs[nxt()],)), n, r)
    xv = np.array([0.3])
    fwd_np = per_call_us(lambda: net.forward(xv), n, r)

    lm = OnlineLM(make_net(1))

    def lm_step():
        k = nxt()
        lm.step(xs[k], ys[k])

    lm_fast = per_call_us(lm_step, n, r)
    naive = NaiveLM(make_net(1))

    def naive_step():
        k = nxt()
        naive.step(xs[k], ys[k])

    lm_naive = per_call_us(naive_step, max(n // 4, 1), r)

    t, a = shaper("zvd", 2 * math.pi * 1.2, 0.1)
    shp, shp_naive = Shaper(t, a, 1e-3), NaiveShaper(t, a, 1e-3)
    sh_fast = per_call_us(lambda: shp(xs[nxt()]), n, r)
    sh_naive = per_call_us(lambda: shp_naive(xs[nxt()]), n, r)

    rows = [
        ("forward 1-3-1", "forward_sample", fwd_fast, "MLP.forward (numpy)", fwd_np),
        ("LM step 1-3-1", "OnlineLM.step", lm_fast, "numpy jacobian + dense solve", lm_naive),
        ("LM ×2 / control step", "OnlineLM.step ×2", 2 * lm_fast, "naive ×2", 2 * lm_naive),
        ("shaper ZVD 1.2 Hz", "Shaper()", sh_fast, "np.roll + dot", sh_naive),
    ]
    print(f"{'component':24s} {'project':>20s} {'µs':>8s}   {'baseline':>30s} {'µs':>8s} {'speed-up':>9s}")
    for name, pn, pt, bn, bt in rows:
        print(f"{name:24s} {pn:>20s} {pt:8.2f}   {bn:>30s} {bt:8.2f} {bt / pt:8.1f}×")
    print()
    ok_lm = 2 * lm_fast <= LM_TARGET_US
    ok_sh = sh_fast <= SHAPER_TARGET_US
    print(f"two LM updates per control step: {2 * lm_fast:.2f} µs "
          f"(target {LM_TARGET_US:.0f} µs) -> {'MET' if ok_lm else 'NOT MET'}")
    print(f"one shaper call: {sh_fast:.2f} µs (target {SHAPER_TARGET_US:.0f} µs) "
          f"-> {'MET' if ok_sh else 'NOT MET'}")


if __name__ == "__main__":
    main()
