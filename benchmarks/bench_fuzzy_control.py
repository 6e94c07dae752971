"""Benchmark: per-control-step cost of the ``fl`` and ``af`` controllers, learning included.

Each controller object is called as the simulation loop calls it -- ``f = ctrl(obs)``
with the rig's observation dict -- over a recorded-like stream of observations (a
1.5 Hz / 9 Hz body-and-wheel motion, so the fuzzy inputs sweep their universes and
AF1 keeps learning).  Against, in the same run, naive transcriptions of the same
laws that allocate their numpy arrays every call (velocity filter, memberships, the
49 Mamdani rules, centre of gravity; Wang's eq. 5 forward pass and eqs. 8-10
gradient step), and the classic ``pid`` controller as the floor of a control step.
Prints us/step, the ratio naive/project, and whether the 20 us target is met.

    python benchmarks/bench_fuzzy_control.py [--repeat 15] [--steps 2000]

The machine is shared: the minimum over repeats is the figure least disturbed by
other processes; rerun if a row looks out of line.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from afc_mujoco.controllers import ControlContext, make_controller
from afc_mujoco.intelligent.fuzzy import DEFAULT_WIDTH, LABELS, RULE_TABLE
from afc_mujoco.rig import RigParams, compile_rig

TARGET_US = 20.0
DT = 1e-3
CTX = ControlContext(dt=DT, rig=RigParams.from_model(compile_rig(param_set="alleyne_hedrick")))
CENTRES = np.linspace(-1.0, 1.0, 7)


def observations(n: int) -> list[dict]:
    """A plausible stream: body 1.5 Hz, wheel + 9 Hz hop, road a slow sine, strut force."""
    out = []
    for k in range(n):
        t = k * DT
        zs = 0.03 * math.sin(2 * math.pi * 1.5 * t)
        zu = 0.02 * math.sin(2 * math.pi * 1.5 * t - 0.4) + 0.004 * math.sin(2 * math.pi * 9 * t)
        acc_s = -(2 * math.pi * 1.5) ** 2 * zs
        acc_u = -(2 * math.pi * 1.5) ** 2 * (zu - 0.004 * math.sin(2 * math.pi * 9 * t)) \
            - (2 * math.pi * 9) ** 2 * 0.004 * math.sin(2 * math.pi * 9 * t)
        out.append({"t": t, "body_acc": acc_s, "wheel_acc": acc_u, "susp_defl": zs - zu,
                    "body_disp": zs, "road_disp": 0.025 * math.sin(2 * math.pi * 1.5 * t - 0.6),
                    "f_act": 300.0 * math.sin(2 * math.pi * 1.5 * t + 1.0)})
    return out


def per_step_us(make, obs, repeat):
    best = math.inf
    for _ in range(repeat):
        ctrl = make()
        t0 = time.perf_counter()
        for o in obs:
            ctrl(o)
        best = min(best, time.perf_counter() - t0)
    return 1e6 * best / len(obs)


# -- naive baselines (same laws, allocating numpy every call) --------------------------

class NaiveFL:
    def __init__(self, defl_gain=0.15, vel_gain=1.2, force_gain=800.0, tau=0.02, n_grid=101):
        self.kd, self.kv, self.kf = defl_gain, vel_gain, force_gain
        self.alpha = math.exp(-DT / tau)
        self.y = np.linspace(-1.0, 1.0, n_grid)
        self.idx = np.array([[LABELS.index(lab) for lab in row] for row in RULE_TABLE]).ravel()
        self.x_prev, self.v = None, 0.0

    def __call__(self, obs):
        x = obs["susp_defl"]
        if self.x_prev is not None:
            self.v = self.alpha * (self.v + DT * (obs["body_acc"] - obs["wheel_acc"])) \
                + (1 - self.alpha) * (x - self.x_prev) / DT
        self.x_prev = x
        u = np.clip(np.array([[self.kd * x], [self.kv * self.v]]), -1.0, 1.0)
        m = np.exp(-0.5 * ((u - CENTRES) / DEFAULT_WIDTH) ** 2)
        fire = np.minimum.outer(m[0], m[1]).ravel()
        strength = np.array([fire[self.idx == k].max() for k in range(7)])
        sets = np.exp(-0.5 * ((self.y[None, :] - CENTRES[:, None]) / DEFAULT_WIDTH) ** 2)
        mu = np.minimum(sets, strength[:, None]).max(axis=0)
        return self.kf * np.trapezoid(self.y * mu, self.y) / np.trapezoid(mu, self.y)


class NaiveAF:
    """AF1 as ``af`` computes it (road reference model, body-velocity filter, learning
    on eps at the previous inputs), in allocating numpy."""

    def __init__(self, k_e=2.5, k_de=4.4, fmax=2000.0, w=14.0, tau=0.02, rate=0.001):
        axis = np.linspace(-1.0, 1.0, 3)
        self.xbar = np.array([[a, b] for a in axis for b in axis])
        self.sigma = np.full_like(self.xbar, 1.0 / (2.0 * math.sqrt(math.log(2.0))))
        self.ybar = np.clip(self.xbar.sum(axis=1), -1.0, 1.0)
        self.k = np.array([k_e, k_de])
        self.fmax, self.w, self.rate = fmax, w, rate
        self.alpha = math.exp(-DT / tau)
        self.r = self.rd = self.v = 0.0
        self.z_prev = self.u_prev = None

    def forward(self, u):
        z = np.prod(np.exp(-(((u - self.xbar) / self.sigma) ** 2)), axis=1)
        b = z.sum()
        return self.ybar @ z / b, z, b

    def __call__(self, obs):
        self.rd += DT * (self.w ** 2 * (obs["road_disp"] - self.r) - 2 * self.w * self.rd)
        self.r += DT * self.rd
        zs = obs["body_disp"]
        if self.z_prev is not None:
            self.v = self.alpha * (self.v + DT * obs["body_acc"]) + (1 - self.alpha) * (zs - self.z_prev) / DT
        self.z_prev = zs
        e = np.array([self.r - zs, self.rd - self.v])
        eps = float(self.k @ e)
        if self.u_prev is not None:
            u = self.u_prev
            f, z, b = self.forward(u)
            g = -eps
            c = (2.0 * g * (self.ybar - f) * z / b)[:, None]
            gx = c * (u - self.xbar) / self.sigma ** 2
            gs = gx * (u - self.xbar) / self.sigma
            self.ybar = np.clip(self.ybar - self.rate * g * z / b, -1.0, 1.0)
            self.xbar = self.xbar - 0.0 * gx
            self.sigma = np.maximum(self.sigma - 0.0 * gs, 0.05)
        u = np.clip(self.k * e, -1.0, 1.0)
        self.u_prev = u
        return self.fmax * self.forward(u)[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--steps", type=int, default=2000)
    args = ap.parse_args()
    obs = observations(args.steps)

    # The naive transcriptions compute the same numbers (checked here on the stream).
    fl, nfl = make_controller("fl", {}, CTX), NaiveFL()
    af, naf = make_controller("af", {}, CTX), NaiveAF()
    d_fl = max(abs(fl(o) - nfl(o)) for o in obs[:300])
    d_af = max(abs(af(o) - naf(o)) for o in obs[:300])

    rows = [
        ("pid (floor of a control step)", lambda: make_controller("pid", {}, CTX), None),
        ("fl  project", lambda: make_controller("fl", {}, CTX), "fl"),
        ("fl  naive numpy", NaiveFL, None),
        ("af  project (learning on)", lambda: make_controller("af", {}, CTX), "af"),
        ("af  naive numpy (learning on)", NaiveAF, None),
        ("af  project (learn = false)", lambda: make_controller("af", {"learn": False}, CTX), None),
        ("flafc project (constant M')", lambda: make_controller("flafc", {}, CTX), None),
        ("af_afc project (AF1 + AF2 + RLS)", lambda: make_controller("af_afc", {}, CTX), None),
    ]
    cost = {}
    print(f"Per control step, controller(obs) incl. learning, {args.steps} steps, best of {args.repeat}"
          f"  (target {TARGET_US:.0f} us)")
    print(f"  {'controller':<36}{'us/step':>9}")
    for name, make, key in rows:
        cost[name] = per_step_us(make, obs, args.repeat)
        print(f"  {name:<36}{cost[name]:>9.2f}")
    r_fl = cost["fl  naive numpy"] / cost["fl  project"]
    r_af = cost["af  naive numpy (learning on)"] / cost["af  project (learning on)"]
    print(f"\n  fl: naive/project = {r_fl:.2f}x, target met: {cost['fl  project'] <= TARGET_US}"
          f"   (max |project - naive| = {d_fl:.1e} N)")
    print(f"  af: naive/project = {r_af:.2f}x, target met: {cost['af  project (learning on)'] <= TARGET_US}"
          f"   (max |project - naive| = {d_af:.1e} N)")


if __name__ == "__main__":
    main()
