r"""Mamdani fuzzy controllers of the seed's chapter 2: ``fl`` and ``flafc``.

Compositions of :mod:`afc_mujoco.intelligent.fuzzy` (Mamdani FL) and the AFC element of
:mod:`.afc`.  Observations only; no velocity sensor, so the suspension velocity is a
complementary filter (:class:`~.velocity.RateEstimator`) of the suspension LVDT and the
two accelerometers.  The adaptive fuzzy schemes of chapter 5 are :mod:`.af`.

``fl`` (ch. 2): F = FL(susp_defl, susp_vel), the 7x7 Mamdani controller with its input
gains ``defl_gain`` [1/m], ``vel_gain`` [s/m] and output gain ``force_gain`` [N]; the
suspension velocity is the LVDT difference blended with the integrated relative
acceleration (body_acc - wheel_acc) at ``tau_v``.  The table's small-signal slope is ~1,
so the defaults (0.15 /m, 1.2 s/m, 800 N: the ch. 2 scenario's) are a damper of ~960 N s/m
saturating near 750 N with a trace of stiffness (~120 N/m); stiff gains (say 25 /m x
2000 N = 50 kN/m) limit-cycle at ~40 Hz against the hydraulic force loop's lag.

``flafc`` (ch. 2): the same FL plus the AFC loop, F = FL + H (F_a' - M' a').  M' by the
chapter's "crude approximation" (``afc.estimator.method = "constant"``) or by its
"fuzzy logic iterative learning AFC" (``method = "ilc"``, :class:`.afc.IterativeMass`):
the learning signal is ``ilc_error_rms``, the RMS over each learning iteration of the
measured error (set value 0 - body LVDT) [m]; M' rises by Phi x that norm per
iteration and stops at its clip.

The honest limit of both "X-AFC beats X" claims: with M' = m_s the AFC loop removes the
passive spring and damper from the body at low frequency, so the outer controller alone
(FL, AF) *is* the X-AFC scheme plus the passive suspension in parallel -- the stiffer
follower of the road, with the smaller suspension deflection.  X-AFC wins body
acceleration, body displacement and tyre deflection, not suspension deflection
(tests/test_fuzzy_control.py, strict xfails with the measured numbers).

Signals (timeseries columns): see each class's ``signal_names``.  Deterministic: no
randomness.
"""

from __future__ import annotations

from typing import Optional

from pydantic import Field, field_validator

from ..intelligent.fuzzy import DEFAULT_WIDTH, MamdaniFuzzy, RULE_TABLE
from .afc import AFCElement, AFCParams, _saturate
from .base import Controller, ParamsBase, register
from .velocity import RateEstimator

__all__ = ["FLParams", "make_fl", "FuzzyLogic", "FLAFC"]


class FLParams(ParamsBase):
    defl_gain: float = Field(0.15, description="input gain of susp_defl [1/m] (sign flips mirror the table)")
    vel_gain: float = Field(1.2, description="input gain of the suspension velocity [s/m]")
    force_gain: float = Field(800.0, gt=0, description="output gain of the universe [-1, 1] [N]")
    input_width: float = Field(DEFAULT_WIDTH, gt=0, description="Gaussian sigma of the input sets [normalised]")
    output_width: float = Field(DEFAULT_WIDTH, gt=0, description="Gaussian sigma of the output sets [normalised]")
    n_grid: int = Field(101, ge=11, description="COG grid points (odd)")
    rules: Optional[list[list[str]]] = Field(None, description="7x7 label table (rows deflection, columns velocity)")
    tau_v: float = Field(0.02, gt=0, description="crossover of the suspension-velocity filter [s]")
    force_limit: Optional[float] = Field(None, gt=0, description="saturation of the command [N]")

    @field_validator("defl_gain", "vel_gain")
    @classmethod
    def _nonzero(cls, v):
        if v == 0.0:
            raise ValueError("must be non-zero")
        return v

    @field_validator("n_grid")
    @classmethod
    def _odd(cls, v):
        if v % 2 == 0:
            raise ValueError("n_grid must be odd (MamdaniFuzzy's grid is symmetric about 0)")
        return v


def make_fl(p: FLParams) -> MamdaniFuzzy:
    """The Mamdani system of an ``fl`` parameter table."""
    return MamdaniFuzzy(p.defl_gain, p.vel_gain, p.force_gain, input_width=p.input_width,
                        output_width=p.output_width, n_grid=p.n_grid,
                        rules=p.rules if p.rules is not None else RULE_TABLE)


@register
class FuzzyLogic(Controller):
    """Mamdani FL on suspension deflection and velocity (seed ch. 2)."""

    kind = "fl"
    Params = FLParams
    signal_names = ("susp_vel", "fl_force")

    def __init__(self, params, context):
        super().__init__(params, context)
        self.fl = make_fl(params)
        self.vel = RateEstimator(context.dt, params.tau_v)
        self.f = 0.0

    def reset(self):
        self.vel.reset()
        self.f = 0.0

    def fl_force(self, obs) -> float:
        v = self.vel(obs["susp_defl"], obs["body_acc"] - obs["wheel_acc"])
        self.f = self.fl(obs["susp_defl"], v)
        return self.f

    def __call__(self, obs) -> float:
        return _saturate(self.fl_force(obs), self.params.force_limit)

    def signals(self):
        return (self.vel.v, self.f)


class _FLAFCParams(ParamsBase):
    fl: FLParams = FLParams()
    afc: AFCParams = AFCParams()


@register
class FLAFC(FuzzyLogic):
    """FL outer loop plus AFC; M' constant (crude approximation) or by iterative learning."""

    kind = "flafc"
    Params = _FLAFCParams
    signal_names = ("susp_vel", "fl_force", "mass_estimate", "afc_force", "afc_gain", "ilc_error_rms")

    def __init__(self, params, context):
        Controller.__init__(self, params, context)
        self.fl = make_fl(params.fl)
        self.vel = RateEstimator(context.dt, params.fl.tau_v)
        self.afc = AFCElement(params.afc, context.rig, context.dt)
        self.f = 0.0
        self.f_afc = 0.0

    def reset(self):
        super().reset()
        self.afc.reset()
        self.f_afc = 0.0

    def __call__(self, obs) -> float:
        f = self.fl_force(obs)
        self.f_afc = self.afc(obs["f_act"], obs["body_acc"], -obs["body_disp"], obs["t"])
        return _saturate(_saturate(f + self.f_afc, self.params.fl.force_limit), self.params.afc.force_limit)

    def signals(self):
        hist = getattr(self.afc.estimator, "history", None)
        return (self.vel.v, self.f, self.afc.mass, self.f_afc, self.afc.gain, hist[-1][1] if hist else 0.0)
