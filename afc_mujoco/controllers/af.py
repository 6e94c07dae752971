r"""Adaptive fuzzy controllers of the seed's chapter 5: ``af`` and ``af_afc``.

Compositions of :mod:`afc_mujoco.intelligent.adaptive_fuzzy` (Wang's adaptive
Takagi-Sugeno system) and the AFC element of :mod:`.afc`.  Observations only; no
velocity sensor, so every velocity is a complementary filter
(:class:`~.velocity.RateEstimator`) of an LVDT and accelerometers.  The Mamdani schemes
of chapter 2 are :mod:`.fl`.

``af`` (ch. 5, AF1): an adaptive TS fuzzy controller on the error e = r - z_s (body
LVDT) and its rate de = r' - z_s', scaled to [-1, 1] by ``k_e`` [1/m] and ``k_de`` [s/m];
3 x 3 rules (N, Z, P), output within +-``force_max`` (2000 N).  Consequents start as a
PD table F = force_max sat(c_e + c_de) (small-signal gains ~0.62 force_max k_e N/m and
~0.62 force_max k_de N s/m: the Gaussian interpolation flattens the table's unit slope).
*What it learns on*: L1 = 1/2 eps^2 with the measured normalised tracking error
eps = k_e e + k_de de (``af1_error``): the body LVDT against the set value.  Its gradient
through the plant needs only the plant's sign (more force lifts the body, eps falls):
dL1/df = -eps, applied at the inputs of the force that produced it (one step back).
The set value r (``reference``): ``"setpoint"`` holds the body at a constant level; on a
road *step* (a permanent change of level) that keeps the suspension compressed by the
step for ever, so ``"road"`` makes r a critically damped second-order model of the road
LVDT at ``ref_omega`` [rad/s]: the body is asked to follow the new level without
overshoot.  eps -> 0 once the body has settled, so the consequents stop moving.  The
consequent step is integral action on eps: on a pure mass (AF-AFC's plant) a large rate
makes the loop oscillate, so the default is small (0.001) and the last 1 % of the
learning is slow (ch5 scenario: |eps| ~1e-3 -> 1e-4 over 4 s).

``af_afc`` (ch. 5): AF1 as above plus the AFC loop, F = AF1 + H LP(F_a' - M' a'), whose
mass M' comes from AF2, a second adaptive TS system on (body_acc, susp_defl) scaled by
``k_sa`` [s^2/m], ``k_sd`` [1/m], 3 x 3 rules, output in ``mass_range`` [kg], starting at
its top (``mass_init``).  *What it learns on*: Newton's law of the body.  With the right
mass the measured forces balance, f_act = M a + k d + b v, the disturbance Q = -(k d + b v)
being the suspension's spring and damper (unknown to the controller: k', b' are learned
along, from 0).  The learning signal is the a-priori force residual
rho = f_act - M' a - k' d - b' v [N] (``af2_residual``): load cell, body accelerometer,
suspension LVDT and its rate (the accelerometers' difference blended with the LVDT
difference) -- all measured on the rig.  An RLS identifier (:class:`RLS3`, no
forgetting by default) minimises sum rho^2 over (M', k', b'); AF2 is trained on-line by
Wang's supervised step (seed eqs. 6-8, e = 1/2 (f - d)^2) towards the identified mass
d = M'_RLS (``af2_target``), clipped to the range.  Gradient descent alone (NLMS) on rho
stalls: consecutive samples are nearly parallel and the step transient is short (a
0.5 s excitation left the mass at ~410 kg); the RLS settles within 2 % in 0.3 s
(ch5 scenario: 450 -> 293 kg, k' 16.8 kN/m, b' 1.02 kN s/m against the rig's 290 kg,
16 812 N/m, 1000 N s/m).  The estimate is exact when the suspension is linear; bump
stops or friction bias it.  The AFC term is low-passed (``afc.q_filter_tau``, default
60 ms): cancelling Q also at the 9 Hz wheel hop removes the damper's force on the wheel,
which then rings on the tyre alone.

Mass range: the seed prints 0-100 kg for AF2 but its own m_s is 290 kg.  The AFC loop
makes the body respond to the outer force as a mass M' (its sampled recursion is
u_k = (1 - M'/m_s) u_{k-1} + ...): M' below m_s scales the outer gains by m_s/M' and
slows the cancellation, M' = m_s cancels dead-beat and M' > 2 m_s is unstable.  The
identifier converges to the physical m_s, so the range must contain it: the default
[50, 450] kg holds the nominal 290 kg with room for a +-50 % payload and stays below
the 580 kg stability bound.

The honest limit of both "X-AFC beats X" claims: with M' = m_s the AFC loop removes the
passive spring and damper from the body at low frequency, so the outer controller alone
(FL, AF) *is* the X-AFC scheme plus the passive suspension in parallel -- the stiffer
follower of the road, with the smaller suspension deflection.  X-AFC wins body
acceleration, body displacement and tyre deflection, not suspension deflection
(tests/test_fuzzy_control.py, strict xfails with the measured numbers).

Signals (timeseries columns): see each class's ``signal_names``; parameters of the
adaptive systems are the physical consequents ``af1_y0..8`` [N] and ``af2_y0..8`` [kg]
(rule order: e / body_acc N, Z, P outer, de / susp_defl inner); their centres and widths
learn too when their rates are non-zero (``af1_xs_drift``: RMS change of the normalised
centres and widths).  Deterministic: no randomness.
"""

from __future__ import annotations

from typing import Literal, Optional

import numpy as np
from pydantic import Field, field_validator

from ..intelligent.adaptive_fuzzy import AdaptiveFuzzy
from .afc import AFCElement, AFCLoopParams, _saturate
from .base import Controller, ParamsBase, register
from .velocity import RateEstimator

__all__ = ["RoadReference", "AFParams", "MassFuzzyParams", "AF1", "RLS3", "AF2",
           "AdaptiveFuzzyControl", "AdaptiveFuzzyAFC"]


class RoadReference:
    """Set value r, r' [m, m/s]: constant, or a critically damped second-order model of
    the road LVDT at omega [rad/s] (semi-implicit Euler at dt; omega dt << 1)."""

    def __init__(self, kind: str, setpoint: float, omega: float, dt: float):
        self.kind, self.setpoint, self.w, self.dt = kind, setpoint, omega, dt
        self.reset()

    def reset(self):
        self.r, self.rd = self.setpoint, 0.0

    def __call__(self, road: float) -> tuple[float, float]:
        if self.kind == "road":
            w = self.w
            self.rd += self.dt * (w * w * (self.setpoint + road - self.r) - 2.0 * w * self.rd)
            self.r += self.dt * self.rd
        return self.r, self.rd


_Rates = tuple[float, float, float]


class AFParams(ParamsBase):
    k_e: float = Field(2.5, gt=0, description="K_e: input gain of e = r - z_s [1/m]")
    k_de: float = Field(4.4, gt=0, description="K_de: input gain of de = r' - z_s' [s/m]")
    force_max: float = Field(2000.0, gt=0, description="output range +-force_max [N] (K_01; seed: 2000 N)")
    n_mf: int = Field(3, ge=2, description="membership functions per input (3: N, Z, P)")
    learning_rate: _Rates = Field((0.001, 0.0, 0.0), description="(alpha_ybar, alpha_xbar, alpha_sigma) [-]")
    sigma_min: float = Field(0.05, gt=0, description="floor on the widths [normalised]")
    learn: bool = Field(True, description="on-line learning on (False: a fixed TS table)")
    reference: Literal["setpoint", "road"] = Field(
        "road", description="set value: constant, or a critically damped model of the road LVDT")
    setpoint: float = Field(0.0, description="set value (offset over the road for reference = road) [m]")
    ref_omega: float = Field(14.0, gt=0, description="reference model natural frequency (critically damped) [rad/s]")
    tau_v: float = Field(0.02, gt=0, description="crossover of the body-velocity filter [s]")
    force_limit: Optional[float] = Field(None, gt=0, description="saturation of the total command [N]")


class MassFuzzyParams(ParamsBase):
    k_sa: float = Field(0.2, gt=0, description="K_sa: input gain of body_acc [s^2/m]")
    k_sd: float = Field(25.0, gt=0, description="K_sd: input gain of susp_defl [1/m]")
    mass_range: tuple[float, float] = Field((50.0, 450.0), description="output range of M' [kg] (see module doc)")
    mass_init: Optional[float] = Field(None, gt=0, description="initial M' [kg] (default: top of the range)")
    n_mf: int = Field(3, ge=2, description="membership functions per input")
    learning_rate: _Rates = Field((0.1, 0.0, 0.0), description="AF2 (alpha_ybar, alpha_xbar, alpha_sigma) [-]")
    k_scale: float = Field(20000.0, gt=0, description="prior std of the suspension stiffness k' (starts at 0) [N/m]")
    b_scale: float = Field(2000.0, gt=0, description="prior std of the suspension damping b' (starts at 0) [N s/m]")
    forgetting: float = Field(1.0, gt=0.9, le=1.0, description="RLS forgetting factor per control step [-]")
    tau_v: float = Field(0.02, gt=0, description="crossover of the suspension-velocity filter [s]")
    sigma_min: float = Field(0.05, gt=0, description="floor on the widths [normalised]")
    learn: bool = Field(True, description="on-line learning on")

    @field_validator("mass_range")
    @classmethod
    def _range(cls, v):
        if not (0.0 <= v[0] < v[1]):
            raise ValueError("mass_range must be (lo, hi) with 0 <= lo < hi [kg]")
        return v


def _pd_table(c: np.ndarray) -> np.ndarray:
    return np.clip(c[:, 0] + c[:, 1], -1.0, 1.0)


class AF1:
    """The outer AF controller with its learning (component; see the module doc)."""

    def __init__(self, p: AFParams, dt: float):
        self.p = p
        self.af = AdaptiveFuzzy((p.k_e, p.k_de), (-p.force_max, p.force_max), n_mf=p.n_mf,
                                learning_rate=p.learning_rate, sigma_min=p.sigma_min,
                                y_init=lambda c: p.force_max * _pd_table(c))
        self.ref = RoadReference(p.reference, p.setpoint, p.ref_omega, dt)
        self.vel = RateEstimator(dt, p.tau_v)
        p0 = self.af.parameters()
        self._xs0 = np.concatenate([p0["xbar"].ravel(), p0["sigma"].ravel()])
        self.reset()

    def reset(self):
        self.af.reset()
        self.ref.reset()
        self.vel.reset()
        self.x_prev = None
        self.e = self.eps = 0.0
        self.f = 0.0

    def __call__(self, obs) -> float:
        r, rd = self.ref(obs["road_disp"])
        zs = obs["body_disp"]
        self.e = e = r - zs
        de = rd - self.vel(zs, obs["body_acc"])
        self.eps = self.p.k_e * e + self.p.k_de * de
        if self.p.learn and self.x_prev is not None:
            self.af.update(self.x_prev, -self.eps)   # the force of step k-1 produced eps_k
        x = (e, de)
        self.x_prev = x
        self.f = self.af.evaluate(x)
        return self.f

    def consequents(self) -> tuple[float, ...]:
        af = self.af
        return tuple((af.output_mid + af.output_gain * af.parameters()["ybar"]).tolist())

    def xs_drift(self) -> float:
        p = self.af.parameters()
        xs = np.concatenate([p["xbar"].ravel(), p["sigma"].ravel()])
        return float(np.sqrt(np.mean((xs - self._xs0) ** 2)))


class RLS3:
    """Recursive least squares for y = phi . theta with three parameters (plain floats).

    theta0: initial estimate; p0: prior standard deviations (diagonal covariance);
    lam: forgetting factor per sample (1 = none).
    """

    def __init__(self, theta0, p0, lam: float = 1.0):
        self.theta0 = tuple(float(v) for v in theta0)
        self.p0 = tuple(float(v) for v in p0)
        self.lam = lam
        self.reset()

    def reset(self):
        self.theta = list(self.theta0)
        s = self.p0
        self.P = [[s[0] ** 2, 0.0, 0.0], [0.0, s[1] ** 2, 0.0], [0.0, 0.0, s[2] ** 2]]

    def update(self, phi, y) -> float:
        """One step; returns the a-priori residual y - phi . theta."""
        P, th = self.P, self.theta
        rho = y - (phi[0] * th[0] + phi[1] * th[1] + phi[2] * th[2])
        pp = [P[i][0] * phi[0] + P[i][1] * phi[1] + P[i][2] * phi[2] for i in range(3)]
        den = self.lam + phi[0] * pp[0] + phi[1] * pp[1] + phi[2] * pp[2]
        k = [v / den for v in pp]
        for i in range(3):
            th[i] += k[i] * rho
        inv = 1.0 / self.lam
        for i in range(3):
            Pi = P[i]
            for j in range(i, 3):
                v = (Pi[j] - k[i] * pp[j]) * inv
                Pi[j] = v
                P[j][i] = v
        return rho


class AF2:
    """The AFC mass estimator: AF2 trained towards the mass identified from Newton's law.

    Identifier: RLS on  f_act = M a + k d + b v  (load cell, accelerometer, LVDT and its
    rate), theta = (M, k, b) from (mass_init, 0, 0); the a-priori residual is the learning
    signal.  AF2 (inputs body_acc, susp_defl) learns by Wang's supervised step (seed eqs.
    6-8) towards the identified M, clipped to the output range.
    """

    def __init__(self, p: MassFuzzyParams, dt: float):
        self.p = p
        lo, hi = p.mass_range
        init = p.mass_init if p.mass_init is not None else hi
        if not lo <= init <= hi:
            raise ValueError(f"af_afc: mass_init {init} kg outside mass_range {p.mass_range}")
        self.lo, self.hi = lo, hi
        self.af = AdaptiveFuzzy((p.k_sa, p.k_sd), (lo, hi), n_mf=p.n_mf, learning_rate=p.learning_rate,
                                sigma_min=p.sigma_min, y_init=init)
        self.rls = RLS3((init, 0.0, 0.0), (self.af.output_gain, p.k_scale, p.b_scale), p.forgetting)
        self.vel = RateEstimator(dt, p.tau_v)
        self.reset()

    def reset(self):
        self.af.reset()
        self.rls.reset()
        self.vel.reset()
        self.mass = self.af.evaluate((0.0, 0.0))
        self.residual = 0.0
        self.target = self.rls.theta[0]

    def __call__(self, obs) -> float:
        a, d = obs["body_acc"], obs["susp_defl"]
        v = self.vel(d, a - obs["wheel_acc"])
        x = (a, d)
        if self.p.learn:
            self.residual = self.rls.update((a, d, v), obs["f_act"])
            m = self.rls.theta[0]
            self.target = self.lo if m < self.lo else self.hi if m > self.hi else m
            self.af.learn(x, self.target)
        self.mass = self.af.evaluate(x)
        return self.mass

    def consequents(self) -> tuple[float, ...]:
        af = self.af
        return tuple((af.output_mid + af.output_gain * af.parameters()["ybar"]).tolist())


def _af_signal_names(prefix: str, n: int) -> tuple[str, ...]:
    return tuple(f"{prefix}_y{i}" for i in range(n))


@register
class AdaptiveFuzzyControl(Controller):
    """AF: Wang's adaptive TS fuzzy controller on e, de of the body LVDT (seed ch. 5)."""

    kind = "af"
    Params = AFParams
    signal_names = ("af1_force", "af1_error", "af1_xs_drift", "set_value") + _af_signal_names("af1", 9)

    def __init__(self, params, context):
        super().__init__(params, context)
        self.af1 = AF1(params, context.dt)
        if self.af1.af.n_rules != 9:
            self.signal_names = self.signal_names[:4] + _af_signal_names("af1", self.af1.af.n_rules)

    def reset(self):
        self.af1.reset()

    def __call__(self, obs) -> float:
        return _saturate(self.af1(obs), self.params.force_limit)

    def signals(self):
        a = self.af1
        return (a.f, a.eps, a.xs_drift() if any(self.params.learning_rate[1:]) else 0.0, a.ref.r) \
            + a.consequents()


class AFAFCLoopParams(AFCLoopParams):
    """af_afc's AFC loop: M' is AF2's (no estimator); Q' low-passed below the wheel hop."""

    q_filter_tau: float = Field(0.06, ge=0, description="first-order low-pass on Q' [s] (0 = none; see the module doc)")


class _AFAFCParams(ParamsBase):
    af: AFParams = AFParams()
    mass: MassFuzzyParams = MassFuzzyParams()
    afc: AFAFCLoopParams = AFAFCLoopParams()


@register
class AdaptiveFuzzyAFC(Controller):
    """AF-AFC: AF1 outer loop + AFC with M' from AF2 (seed ch. 5 Fig. 5)."""

    kind = "af_afc"
    Params = _AFAFCParams
    signal_names = (("af1_force", "af1_error", "af1_xs_drift", "set_value", "mass_estimate", "afc_force",
                     "afc_gain", "af2_residual", "af2_target", "af2_k", "af2_b")
                    + _af_signal_names("af1", 9) + _af_signal_names("af2", 9))

    def __init__(self, params, context):
        super().__init__(params, context)
        self.af1 = AF1(params.af, context.dt)
        self.af2 = AF2(params.mass, context.dt)
        self.afc = AFCElement(params.afc, context.rig, context.dt)   # M' from AF2 every step
        n1, n2 = self.af1.af.n_rules, self.af2.af.n_rules
        if (n1, n2) != (9, 9):
            self.signal_names = self.signal_names[:11] + _af_signal_names("af1", n1) + _af_signal_names("af2", n2)
        self.f_afc = 0.0

    def reset(self):
        self.af1.reset()
        self.af2.reset()
        self.afc.reset()
        self.f_afc = 0.0

    def __call__(self, obs) -> float:
        f = self.af1(obs)
        m = self.af2(obs)
        self.f_afc = self.afc(obs["f_act"], obs["body_acc"], self.af1.e, obs["t"], mass=m)
        return _saturate(_saturate(f + self.f_afc, self.params.af.force_limit), self.params.afc.force_limit)

    def signals(self):
        a = self.af1
        return (a.f, a.eps, a.xs_drift() if any(self.params.af.learning_rate[1:]) else 0.0, a.ref.r,
                self.af2.mass, self.f_afc, self.afc.gain, self.af2.residual, self.af2.target,
                self.af2.rls.theta[1], self.af2.rls.theta[2]) + a.consequents() + self.af2.consequents()
