r"""``sanafc``: Skyhook Adaptive Neuro AFC (seed ch. 7, eq. 12 with its two networks).

    F_d = F_PID + F_sky + F_AFC                                        (seed eq. 12)
    F_PID = PID(r - z_s)                   outer loop, K_p 35, K_i 1.9, K_d 360 (SI, see pid.py)
    F_sky = -B_sky z_s'                    B_sky 3000 N s/m, z_s' from the accelerometer
    F_AFC = g NN2(Q'),  Q' = F_a' - NN1(a') a'      NN1: mass, NN2: H = G_a^-1

Both networks are 1-3-1 (bipolar-sigmoid hidden layer, linear output, inputs and output
normalised to [-1, 1]) trained *on-line*, one adaptive Levenberg-Marquardt step per control
step each (:class:`afc_mujoco.intelligent.lm.OnlineLM`, the Sherman-Morrison form of seed
eq. 17).  What each one learns on -- every signal is measured on the rig:

* **NN1, the estimated mass** (input: body acceleration a' [m/s^2]; output M' [kg]).
  Target: the sprung mass identified on-line from Newton's law for the body,
  ``F_a' = m a' + k x + b x' + c`` (load cell, accelerometer, suspension LVDT x and its
  rate x' from the LVDT and the two accelerometers), by recursive least squares with
  forgetting (:class:`BodyEquationRLS`).  Spring, damper and offset are unknowns of the
  same regression, so nothing of the passive suspension is typed in; the target is the
  physical mass (169.9 kg after 5 s on the 1.5 Hz road, m_s = 170 kg; NN1 follows it to
  within 1 %).  The regression is
  updated only while the body is excited (|a'| > ``nn1.min_acc``); its output is clipped
  to the network's output range.
* **NN2, the inverse actuator dynamics H = G_a^-1** (input: actuator output, the load cell
  F_a' [N]; output: a force demand [N]).  Target: the desired force F_d that produced that
  output, i.e. the controller's own demand of the previous control step (the command held
  since t_{k-1} produced the load-cell reading at t_k).  The AFC term then asks the force
  loop for NN2(Q'): the demand that made the actuator deliver Q'.  ``g`` is the AFC
  health monitor's gain (1 healthy, fading to 0 after a trip; see :mod:`.afc`).

Until ``nn2.warmup`` seconds have passed NN2 only learns and H = 1 (the networks start
from random weights drawn from ``numpy.random.default_rng(seed)``; an untrained inverse
would put an arbitrary gain into the AFC loop).  NN2's LM damping is held in [20, 60]
(normalised units) and its input range is +-300 N (the typical strut force, not the
cylinder's 754 N capacity): with the default adaptive range [0.01, 1000] the damping
random-walks between its bounds on a sinusoidal stream, the per-sample fit distorts the
map and the demand saturates the cylinder (measured: small-signal H ~ -0.1 and body
acceleration only 44 % below passive); with these settings H reaches 1.00 +- 0.02 within
~4 s on the 1.5 Hz road (the force loop tracks, so G_a ~ 1).  M' is clipped to the NN1 output range
[``mass_min``, ``mass_max``] (default [0.2, 1.8] x nominal m_s, inside the sampled AFC
loop's stability bound 2 m_s) and NN2's output to +-``force_range``.

Signals: ``mass_estimate`` [kg] (NN1), ``mass_target`` [kg] (the RLS body-equation mass),
``afc_force`` [N], ``h_gain`` [-] (NN2's small-signal slope dNN2/dQ' at Q' = 0),
``pid_force`` [N], ``sky_force`` [N], ``nn1_mu``, ``nn2_mu`` [-] (LM damping), ``afc_gain`` [-].
"""

from __future__ import annotations

from typing import Optional

import numpy as np
from pydantic import Field, model_validator

from ..intelligent.lm import OnlineLM
from ..intelligent.neural import MLP, Normaliser
from .afc import AFCElement, AFCMonitoredParams, _saturate
from .base import Controller, ParamsBase, register
from .velocity import RateEstimator
from .pid import PIDParams, pid_core, setpoint_at
from .skyhook import LeakyIntegrator, SkyhookParams

__all__ = ["SANAFC", "NN1Params", "NN2Params", "BodyEquationRLS"]


class BodyEquationRLS:
    """Recursive least squares on ``F_a = m a + k x + b x' + c`` with exponential forgetting.

    Regressors are scaled (a / 1 m/s^2, x / 1 cm, x' / 0.1 m/s, 1) so the four parameters
    are all in newtons and one initial covariance ``p0`` [N^2] suits them.  ``update``
    returns the mass m [kg].  Plain Python floats (4 x 4, ~10 µs a step).

    m0: initial mass [kg]; forgetting: λ in (0, 1] (memory ~ dt/(1-λ)); p0: initial
    variance of every parameter [N^2].
    """

    _SCALE = (1.0, 0.01, 0.1, 1.0)

    def __init__(self, m0: float, forgetting: float, p0: float = 1e6):
        if not 0.0 < forgetting <= 1.0:
            raise ValueError(f"BodyEquationRLS: forgetting must be in (0, 1], got {forgetting}")
        self.m0, self.lam, self.p0 = float(m0), float(forgetting), float(p0)
        self.reset()

    def reset(self):
        self.theta = [self.m0, 0.0, 0.0, 0.0]
        self.P = [[self.p0 if i == j else 0.0 for j in range(4)] for i in range(4)]

    @property
    def mass(self) -> float:
        return self.theta[0]

    def update(self, f_act: float, a: float, x: float, xd: float) -> float:
        s = self._SCALE
        phi = (a / s[0], x / s[1], xd / s[2], 1.0)
        P, th = self.P, self.theta
        Pphi = [P[i][0] * phi[0] + P[i][1] * phi[1] + P[i][2] * phi[2] + P[i][3] * phi[3] for i in range(4)]
        denom = self.lam + phi[0] * Pphi[0] + phi[1] * Pphi[1] + phi[2] * Pphi[2] + phi[3] * Pphi[3]
        err = f_act - (th[0] * phi[0] + th[1] * phi[1] + th[2] * phi[2] + th[3] * phi[3])
        inv_lam = 1.0 / self.lam
        for i in range(4):
            ki = Pphi[i] / denom
            th[i] += ki * err
            row = P[i]
            for j in range(4):
                row[j] = (row[j] - ki * Pphi[j]) * inv_lam
        return th[0]


class NN1Params(ParamsBase):
    acc_range: float = Field(20.0, gt=0, description="input range of NN1, +-body acceleration [m/s^2]")
    mass_min: Optional[float] = Field(None, gt=0, description="NN1 output range low end, clip of M' [kg] (default 0.2 x nominal m_s)")
    mass_max: Optional[float] = Field(None, gt=0, description="NN1 output range high end, clip of M' [kg] (default 1.8 x nominal m_s)")
    mu0: float = Field(1.0, gt=0, description="initial LM damping (normalised units)")
    mu_min: float = Field(0.01, gt=0, description="floor of the adaptive LM damping [-]")
    mu_max: float = Field(1e3, gt=0, description="ceiling of the adaptive LM damping [-]")
    forgetting: float = Field(0.9995, gt=0, le=1, description="RLS forgetting factor λ of the mass target [-]")
    min_acc: float = Field(0.02, ge=0, description="update the mass target only while |a'| exceeds this [m/s^2]")
    tau_v: float = Field(0.02, gt=0, description="crossover of the suspension-velocity filter [s]")
    seed: int = Field(1, ge=0, description="seed of NN1's initial weights")

    @model_validator(mode="after")
    def _range(self):
        if self.mass_min is not None and self.mass_max is not None and not self.mass_min < self.mass_max:
            raise ValueError("nn1.mass_min must be below nn1.mass_max")
        if not self.mu_min <= self.mu0 <= self.mu_max:
            raise ValueError("need nn1.mu_min <= nn1.mu0 <= nn1.mu_max")
        return self


class NN2Params(ParamsBase):
    input_range: float = Field(300.0, gt=0, description="input range of NN2, +- actuator force [N]")
    force_range: float = Field(1000.0, gt=0, description="output range of NN2 and clip of its demand, +- force [N]")
    mu0: float = Field(20.0, gt=0, description="initial LM damping (normalised units)")
    mu_min: float = Field(20.0, gt=0, description="floor of the adaptive LM damping [-]")
    mu_max: float = Field(60.0, gt=0, description="ceiling of the adaptive LM damping [-]")
    warmup: float = Field(2.0, ge=0, description="time NN2 only learns while H = 1 [s]")
    seed: int = Field(2, ge=0, description="seed of NN2's initial weights")

    @model_validator(mode="after")
    def _mu(self):
        if not self.mu_min <= self.mu0 <= self.mu_max:
            raise ValueError("need nn2.mu_min <= nn2.mu0 <= nn2.mu_max")
        return self


@register
class SANAFC(Controller):
    """SANAFC: PID + skyhook + AFC with on-line LM networks for M' and H = G_a^-1 (seed ch. 7)."""

    kind = "sanafc"
    signal_names = ("mass_estimate", "mass_target", "afc_force", "h_gain", "pid_force", "sky_force",
                    "nn1_mu", "nn2_mu", "afc_gain")

    class Params(ParamsBase):
        pid: PIDParams = PIDParams()
        skyhook: SkyhookParams = SkyhookParams()
        afc: AFCMonitoredParams = AFCMonitoredParams()   # no h_gain (H is NN2) and no estimator (M' is NN1)
        nn1: NN1Params = NN1Params()
        nn2: NN2Params = NN2Params()

    def __init__(self, params, context):
        super().__init__(params, context)
        p, m0, dt = params, context.rig.sprung_mass, context.dt
        self.lo = p.nn1.mass_min if p.nn1.mass_min is not None else 0.2 * m0
        self.hi = p.nn1.mass_max if p.nn1.mass_max is not None else 1.8 * m0
        if not self.lo < self.hi:
            raise ValueError(f"sanafc: nn1.mass_min {self.lo} kg must be below nn1.mass_max {self.hi} kg")
        self.pid = pid_core(p.pid, dt)
        self.sky = LeakyIntegrator(dt, p.skyhook.tau_leak)
        self.rate = RateEstimator(dt, p.nn1.tau_v)
        self.afc = AFCElement(p.afc, context.rig, dt)
        self.rls = BodyEquationRLS(m0, p.nn1.forgetting)
        fr = p.nn2.force_range
        self.nn1 = MLP((1, 3, 1), np.random.default_rng(p.nn1.seed),
                       in_norm=Normaliser(-p.nn1.acc_range, p.nn1.acc_range), out_norm=Normaliser(self.lo, self.hi))
        self.nn2 = MLP((1, 3, 1), np.random.default_rng(p.nn2.seed),
                       in_norm=Normaliser(-p.nn2.input_range, p.nn2.input_range), out_norm=Normaliser(-fr, fr))
        self.w1_0, self.w2_0 = self.nn1.w.copy(), self.nn2.w.copy()
        self.lm1 = OnlineLM(self.nn1, p.nn1.mu0, mu_min=p.nn1.mu_min, mu_max=p.nn1.mu_max)
        self.lm2 = OnlineLM(self.nn2, p.nn2.mu0, mu_min=p.nn2.mu_min, mu_max=p.nn2.mu_max)
        self.n_warm = int(round(p.nn2.warmup / dt))
        self.reset()

    def reset(self):
        self.nn1.w, self.nn2.w = self.w1_0, self.w2_0
        self.lm1.reset()
        self.lm2.reset()
        for c in (self.pid, self.sky, self.rate, self.afc, self.rls):
            c.reset()
        self.k = 0
        self.f_d = 0.0
        self.mass = self.nn1.forward_sample((0.0,))[0]
        self.f_pid = self.f_sky = self.f_afc = 0.0

    def __call__(self, obs) -> float:
        p = self.params
        a, fa, x = obs["body_acc"], obs["f_act"], obs["susp_defl"]
        # NN2 learns the inverse: load-cell reading now <- the demand that produced it
        self.lm2.step(fa, self.f_d)
        # NN1 learns towards the body-equation mass (only while the body is excited)
        xd = self.rate(x, a - obs["wheel_acc"])
        if abs(a) > p.nn1.min_acc:
            self.rls.update(fa, a, x, xd)
        target = min(max(self.rls.mass, self.lo), self.hi)
        m = self.lm1.step(a, target)
        self.mass = m = min(max(m, self.lo), self.hi)
        r = setpoint_at(p.pid, obs["t"])
        e = r - obs["body_disp"]
        self.afc(fa, a, e, obs["t"], mass=m)            # Q' (filtered) and the monitor's gain
        q = self.afc.q
        if self.k >= self.n_warm:
            fr = p.nn2.force_range
            h = self.nn2.forward_sample((q,))[0]
            q = fr if h > fr else (-fr if h < -fr else h)
        self.f_afc = self.afc.gain * q
        self.f_pid = self.pid(obs["body_disp"], r)
        self.f_sky = -p.skyhook.b_sky * self.sky(a)
        self.f_d = _saturate(self.f_pid + self.f_sky + self.f_afc, p.afc.force_limit)
        self.k += 1
        return self.f_d

    def h_slope(self) -> float:
        """dNN2/dQ' at Q' = 0 [-] (the small-signal gain H)."""
        d = 1e-3 * self.params.nn2.force_range
        return (self.nn2.forward_sample((d,))[0] - self.nn2.forward_sample((-d,))[0]) / (2 * d)

    def signals(self):
        return (self.mass, self.rls.mass, self.f_afc, self.h_slope(), self.f_pid, self.f_sky,
                self.lm1.mu, self.lm2.mu, self.afc.gain)
