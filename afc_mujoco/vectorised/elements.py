"""The building blocks of the controllers, vectorised over N rigs.

Each class is built from the N scalar instances the single path would run
(their ``__init__`` did the design: gains in SI, filter poles, limits), copies
their constants into arrays of shape (N,), and repeats their arithmetic
operation for operation, so that every element equals its scalar twin bit for
bit (numpy's +, -, *, / and sqrt round as Python's floats do; branches become
``np.where`` over the same comparisons, and a clamp ``np.clip``, which like the
scalar's comparisons passes a value inside the bounds, a NaN and a signed zero
through untouched).  numpy only: no MuJoCo.
"""

from __future__ import annotations

import numpy as np

__all__ = ["VecPID", "VecLeaky", "VecAFCElement", "VecForceLoop", "setpoints"]


def _arr(values, dtype=float) -> np.ndarray:
    return np.array(list(values), dtype=dtype)


def setpoints(params):
    """(constant set values (N,) [m], step times (N, S) [s], step values (N, S) [m]) of PID parameters;
    the times already carry the scalar's 1e-12 s tolerance (``t >= t_i - 1e-12``), padded with +inf."""
    s = max((len(p.setpoint_steps) for p in params), default=0)
    times, values = np.full((len(params), s), np.inf), np.zeros((len(params), s))
    for i, p in enumerate(params):
        for j, (t_i, r_i) in enumerate(p.setpoint_steps):
            times[i, j], values[i, j] = t_i - 1e-12, r_i
    return _arr(p.setpoint for p in params), times, values


class SetValue:
    """r(t) [m] of N PID parameter sets, as :func:`afc_mujoco.controllers.pid.setpoint_at`."""

    def __init__(self, params):
        self.r0, self.times, self.values = setpoints(params)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        r = self.r0
        for j in range(self.times.shape[1]):  # the later step wins, as in the scalar loop
            r = np.where(t >= self.times[:, j], self.values[:, j], r)
        return r


class VecPID:
    """N :class:`~afc_mujoco.controllers.pid.PIDCore` (``__call__(y, r) -> F`` [N])."""

    def __init__(self, cores):
        self.kp, self.ki, self.kd = _arr(c.kp for c in cores), _arr(c.ki for c in cores), _arr(c.kd for c in cores)
        self.dt, self.alpha = _arr(c.dt for c in cores), _arr(c.alpha for c in cores)
        self.one_alpha = 1.0 - self.alpha
        self.limit = _arr(c.limit for c in cores)
        self.cap = _arr(c.limit / abs(c.ki) if c.ki != 0.0 else np.inf for c in cores)
        self.neg_cap, self.neg_limit = -self.cap, -self.limit
        self.reset()

    def reset(self):
        self.integral = np.zeros_like(self.kp)
        self.y_prev = None
        self.dy = np.zeros_like(self.kp)

    def __call__(self, y, r):
        e = r - y
        if self.y_prev is not None:
            raw = (y - self.y_prev) / self.dt
            self.dy = self.alpha * self.dy + self.one_alpha * raw
        self.y_prev = y
        i = self.integral + e * self.dt
        self.integral = np.clip(i, self.neg_cap, self.cap)
        f = self.kp * e + self.ki * self.integral - self.kd * self.dy
        return np.clip(f, self.neg_limit, self.limit)


class VecLeaky:
    """N :class:`~afc_mujoco.controllers.skyhook.LeakyIntegrator` (velocity [m/s] from acceleration)."""

    def __init__(self, integrators):
        self.lam, self.dt = _arr(v.lam for v in integrators), _arr(v.dt for v in integrators)
        self.reset()

    def reset(self):
        self.v = np.zeros_like(self.lam)

    def __call__(self, a):
        self.v = self.lam * self.v + self.dt * a
        return self.v


def element_supported(e) -> bool:
    """True for an AFC element this module reproduces: its own mass estimator
    (constant or iterative), every filter, monitor and survival option."""
    return type(e.estimator).__name__ in ("ConstantMass", "IterativeMass")


class VecAFCElement:
    """N :class:`~afc_mujoco.controllers.afc.AFCElement` with their own estimators:
    ``__call__(f_act [N], body_acc [m/s^2], error [m]) -> H·Q'`` [N]."""

    def __init__(self, elems):
        a = lambda name, dtype=float: _arr((getattr(e, name) for e in elems), dtype)  # noqa: E731
        self.h, self.lp, self.monitor = a("h"), a("lp"), a("monitor", bool)
        self.one_lp = 1.0 - self.lp
        self.q_limit, self.error_limit, self.mass_scale = a("q_limit"), a("error_limit"), a("mass_scale")
        self.moved_acc, self.stuck_n, self.fade = a("moved_acc"), a("stuck_n", np.int64), a("fade")
        self.any_monitor = bool(self.monitor.any())
        # the survival kit, per rig (a zero coefficient is that part switched off)
        self.wash, self.k_pos, self.pos_lp = a("wash"), a("k_pos"), a("pos_lp")
        self.bias_a, self.still_acc, self.survival = a("bias_a"), a("still_acc"), a("survival", bool)
        self.any_survival = bool(self.survival.any())
        # the estimators: constant M' or P-type learning (n_iter -1 never completes an iteration)
        ilc = [type(e.estimator).__name__ == "IterativeMass" for e in elems]
        est = [e.estimator for e in elems]
        self.ilc = any(ilc)
        self.mass0 = _arr(s.mass0 if i else s.mass for s, i in zip(est, ilc))
        self.n_iter = _arr((s.n_iter if i else -1 for s, i in zip(est, ilc)), np.int64)
        self.rate = _arr(s.rate if i else 0.0 for s, i in zip(est, ilc))
        self.lo = _arr(s.lo if i else 0.0 for s, i in zip(est, ilc))
        self.hi = _arr(s.hi if i else 0.0 for s, i in zip(est, ilc))
        self.reset()

    def reset(self):
        z = np.zeros_like(self.h)
        self.mass, self.q, self.gain = self.mass0.copy(), z.copy(), np.ones_like(self.h)
        self.tripped = np.zeros(z.shape, dtype=bool)
        self.last = None              # (f_act, body_acc) of the last checked sample
        self.frozen, self.moved = np.zeros(z.shape, dtype=np.int64), z.copy()
        self.q_raw, self.q_low, self.bias, self.e_low = z.copy(), z.copy(), z.copy(), z.copy()
        self.k, self.sq = np.zeros(z.shape, dtype=np.int64), z.copy()

    def _learn(self, error):
        self.sq = self.sq + error * error
        self.k = self.k + 1
        done = self.k == self.n_iter
        if done.any():
            with np.errstate(invalid="ignore"):  # the rigs still inside an iteration
                norm = np.sqrt(self.sq / self.n_iter)
            x = self.mass + self.rate * norm
            x = np.where(x > self.lo, x, self.lo)     # max(lo, x) as Python picks it
            x = np.where(x < self.hi, x, self.hi)     # min(hi, x)
            self.mass = np.where(done, x, self.mass)
            self.sq = np.where(done, 0.0, self.sq)
            self.k = np.where(done, 0, self.k)

    def _survive(self, q, error, body_acc):
        b = self.bias_a != 0.0
        still = b & (np.abs(body_acc) < self.still_acc)
        self.bias = np.where(still, self.bias + self.bias_a * (q - self.bias), self.bias)
        q = np.where(b, q - self.bias, q)
        w = self.wash != 0.0
        self.q_low = np.where(w, self.q_low + self.wash * (q - self.q_low), self.q_low)
        q = np.where(w, q - self.q_low, q)
        kp = self.k_pos != 0.0
        self.e_low = np.where(kp, self.e_low + self.pos_lp * (error - self.e_low), self.e_low)
        return np.where(kp, q + self.k_pos * self.e_low, q)

    def __call__(self, f_act, body_acc, error):
        q = f_act - self.mass * body_acc      # Q' with the mass used so far
        if self.ilc:
            self._learn(error)                # then learn for the next sample
        plain = self.lp * self.q + self.one_lp * q
        if self.any_survival:
            with np.errstate(all="ignore"):   # the branch not taken by a rig may overflow
                q_raw = self.lp * self.q_raw + self.one_lp * q
                self.q_raw = np.where(self.survival, q_raw, self.q_raw)
                self.q = np.where(self.survival, self._survive(q_raw, error, body_acc), plain)
        else:
            self.q = plain
        if self.any_monitor:
            act = self.monitor & ~self.tripped
            trip = act & ((np.abs(self.q) > self.q_limit) | (np.abs(error) > self.error_limit))
            if self.last is not None:
                fa0, a0 = self.last
                same = body_acc == a0
                frozen = np.where(same, self.frozen + 1, 0)
                moved = np.where(same, self.moved + np.abs(f_act - fa0) / self.mass_scale, 0.0)
                self.frozen = np.where(act, frozen, self.frozen)
                self.moved = np.where(act, moved, self.moved)
                trip |= act & (self.frozen >= self.stuck_n) & (self.moved > self.moved_acc)
                self.last = (np.where(act, f_act, fa0), np.where(act, body_acc, a0))
            else:
                self.last = (f_act, body_acc)
            self.tripped = self.tripped | trip
            self.gain = np.where(self.monitor & self.tripped, self.gain * self.fade, self.gain)
        return self.gain * self.h * self.q


def loop_supported(loop) -> bool:
    """True for a :class:`~afc_mujoco.controllers.force_loop.ForceLoop` this module reproduces:
    no compensation, or the flow feed-forward of the hydraulic strut."""
    if type(loop).__name__ != "ForceLoop" or not type(loop).__module__.startswith("afc_mujoco.controllers"):
        return False
    if loop.p.compensation == "none":
        return True
    ff = loop._flow_ff
    return getattr(ff, "__qualname__", "") == "HydraulicActuator.flow_feedforward" and \
        len(getattr(ff.__self__, "_ff_k", ())) == 6


class VecForceLoop:
    """N force loops of one compensation: ``__call__(f_cmd [N], obs columns) -> valve command``."""

    def __init__(self, loops):
        a = lambda name: _arr(getattr(lp, name) for lp in loops)  # noqa: E731
        self.dt, self.f_ref, self.u_max, self.alpha_v = a("dt"), a("f_ref"), a("u_max"), a("alpha_v")
        self.one_alpha_v = 1.0 - self.alpha_v
        self.kp, self.ki = _arr(lp.p.kp for lp in loops), _arr(lp.p.ki for lp in loops)
        self.flow = loops[0].p.compensation == "flow"
        if self.flow:
            self.gain = _arr(lp.p.flow_gain for lp in loops)
            self.lead_dt = _arr(lp._lead + lp.dt for lp in loops)
            k = np.array([lp._flow_ff.__self__._ff_k for lp in loops], dtype=float)
            self.area, self.ps, self.alpha_a, self.gamma, self.floor, self.kv = k.T.copy()
        self.reset()

    def reset(self):
        self.integral = np.zeros_like(self.dt)
        self.x_prev = None
        self.v = np.zeros_like(self.dt)

    def _flow_ff(self, v, force):
        # HydraulicActuator.flow_feedforward, element by element
        p_l = force / self.area
        head = np.where(v != 0.0, self.ps - np.copysign(p_l, v), self.ps)
        head = np.where(self.floor > head, self.floor, head)   # max(head, floor) as Python picks it
        x_ff = self.alpha_a * v / (self.gamma * np.sqrt(head))
        return self.gain * x_ff / self.kv

    def __call__(self, f_cmd, f_act, x, body_acc, wheel_acc):
        e = (f_cmd - f_act) / self.f_ref
        a_rel = body_acc - wheel_acc
        if self.x_prev is not None:
            self.v = self.alpha_v * (self.v + self.dt * a_rel) + self.one_alpha_v * (x - self.x_prev) / self.dt
        self.x_prev = x
        ff = self._flow_ff(self.v + self.lead_dt * a_rel, f_act) / self.u_max if self.flow else 0.0
        un = self.kp * e + self.ki * self.integral + ff
        hold = ((un >= 1.0) & (e > 0)) | ((un <= -1.0) & (e < 0))
        self.integral = np.where(hold, self.integral, self.integral + e * self.dt)
        un = self.kp * e + self.ki * self.integral + ff
        un = np.clip(un, -1.0, 1.0)
        return un * self.u_max
