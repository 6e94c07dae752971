r"""``afcis``: AFC + input shaping (seed ch. 6, "hybrid control scheme", eqs. 5-8).

    f_pre = F_PID(r - z_s) + H (F_a' - M' a')           PID-AFC, as ``pid_afc``
    f_cmd = S * f_pre = sum_i A_i f_pre(t - t_i)         ZV / ZVD / ZVDD shaper S

**What is shaped, and why.**  Chapter 6 convolves "any desired system input" with the
impulse sequence and puts the shaper into the AFC structure ("Incorporating the input
shaping into AFC structure", its Fig. 3); on the rig the system input is the force demand
the controller hands to the strut's force loop.  The road is a disturbance and cannot be
shaped, and with the seed's light outer PID (35 N/m) there is no set-value move to shape
either.  So the shaper acts on the *whole force command* (outer loop + AFC term), the
signal that excites the rig's modes.

Why that helps: AFC cancels the suspension's forces on the body, and with them -- on the
other side of the strut -- the suspension's damping of the wheel: under plain AFC the
wheel-hop mode is left almost undamped (tyre spring and wheel alone) and rings after
every road edge; with a hydraulic strut the AFC loop even sustains it.  The shaper
designed at the wheel-hop mode puts a zero of the command at that mode: the AFC does not
drive the strut at the wheel-hop frequency, the passive damper keeps damping the wheel
there, while below it (the ride frequencies) the command passes (|S| ~ 1) and the AFC
keeps isolating the body.  With M' = m_s the shaped loop is an FIR filter of the
disturbance (f = S (F_outer - Q)); for other M' it is stable for 0 < M'/m_s < 2 as the
unshaped loop, because |S| <= 1 for positive amplitudes.  Shaping at the *body* mode
instead (``mode = "body"``) delays the disturbance compensation by the body's damped
half-period (0.43 s on alleyne_hedrick) and gives most of the body isolation away;
``"both"`` convolves the two sequences (seed: "the impulse sequences can be convoluted
together") and inherits that delay -- both are offered and measured, ``"wheel_hop"`` is
the default.

**Design from the model.**  The mode (natural frequency and damping ratio) comes from
:func:`afc_mujoco.linear.modes` of the *nominal* rig the controller's context carries
(masses, stiffnesses and damping of the scenario's MJCF and parameter set, without its
overrides), never typed in: a perturbed plant (``[rig]`` overrides, a payload fault) is
a design error, as on a real rig.  Under AFC the real
wheel mode is the wheel on its tyre alone (~4 % lower, almost undamped): a frequency and
damping error of the design, which is what the robust ZVD/ZVDD shapers are for.

Measured (ch6_fig5_bang_bang_8cm_hydraulic.toml, suspension deflection, band RMS +-20 %
around each mode, :mod:`afc_mujoco.report_shaping`): at the body mode passive 19.7 mm,
AFC 9.9 mm (-50 %), AFC + ZV / ZVD / ZVDD 8.9 / 8.2 / 7.7 mm (-55 / -58 / -61 %); at the
wheel-hop mode passive 1.10 mm, AFC 1.57 mm (+43 %: the undamped wheel), AFC + ZV / ZVD /
ZVDD 0.65 / 0.68 / 0.48 mm.  The gain at the body mode is not a cancellation of that mode:
the shaper delays the compensation by its mean delay tau = sum A_i t_i (21 / 42 / 62 ms for
ZV / ZVD / ZVDD), so a fraction ~ s tau of the suspension force is not cancelled -- an
effective damper k_s tau (350 / 700 / 1050 N s/m) between body and wheel at low frequency.  The body then follows the road level slowly
instead of floating with the light outer PID, which keeps the suspension off the bump
stops (plain AFC ends the profile on them).

Impulses are rounded to the control period (:class:`~afc_mujoco.intelligent.shaping.Shaper`;
the residual that rounding leaves is ~2 % for a 9 Hz mode at 1 ms).

Signals: ``mass_estimate`` [kg], ``afc_force`` [N] (unshaped AFC term), ``unshaped_cmd``
[N] (f_pre), ``afc_gain`` [-] (the AFC health monitor, :mod:`.afc`), ``shaper_delay`` [s].
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Literal

from pydantic import Field

from ..intelligent.shaping import Shaper, convolve, shaper
from .afc import AFCElement, AFCParams, _saturate
from .base import Controller, ParamsBase, register
from .pid import PIDParams, pid_core, setpoint_at

if TYPE_CHECKING:
    from ..rig.contract import RigParams

__all__ = ["AFCIS", "design_modes", "design_shaper"]


def design_modes(which: str, rig: "RigParams"):
    """The linear model's modes the shaper is designed for: a list of
    :class:`afc_mujoco.linear.Mode` (frequency [Hz], damping ratio [-]).

    which: ``"body"``, ``"wheel_hop"`` or ``"both"``; rig: the nominal rig (masses [kg],
    stiffnesses [N/m], damping [N s/m])."""
    from ..linear import modes
    body, wheel = modes(rig.as_dict())
    return {"body": [body], "wheel_hop": [wheel], "both": [body, wheel]}[which]


def design_shaper(kind: str, which: str, rig: "RigParams"):
    """(times [s], amplitudes [-]) of the shaper for the chosen mode(s), convolved for several."""
    seq = None
    for m in design_modes(which, rig):
        s = shaper(kind, 2.0 * math.pi * m.frequency, m.damping_ratio)
        seq = s if seq is None else convolve(seq, s)
    return seq


@register
class AFCIS(Controller):
    """AFC + input shaping: the PID-AFC force command through a ZV/ZVD/ZVDD shaper (seed ch. 6)."""

    kind = "afcis"
    signal_names = ("mass_estimate", "afc_force", "unshaped_cmd", "afc_gain", "shaper_delay")

    class Params(ParamsBase):
        pid: PIDParams = PIDParams()
        afc: AFCParams = AFCParams()
        shaper: Literal["zv", "zvd", "zvdd"] = Field("zvd", description="impulse sequence (seed eqs. 6, 7, 8)")
        mode: Literal["body", "wheel_hop", "both"] = Field(
            "wheel_hop", description="mode(s) the shaper cancels, from afc_mujoco.linear.modes of the nominal rig")

    def __init__(self, params, context):
        super().__init__(params, context)
        p = params
        self.pid = pid_core(p.pid, context.dt)
        self.afc = AFCElement(p.afc, context.rig, context.dt)
        self.modes = design_modes(p.mode, context.rig)
        times, amps = design_shaper(p.shaper, p.mode, context.rig)
        self.shaper = Shaper(times, amps, context.dt)
        self.reset()

    def reset(self):
        self.pid.reset()
        self.afc.reset()
        self.shaper.reset()
        self.f_pre = 0.0
        self.f_afc = 0.0

    def __call__(self, obs) -> float:
        r = setpoint_at(self.params.pid, obs["t"])
        self.f_afc = self.afc(obs["f_act"], obs["body_acc"], r - obs["body_disp"], obs["t"])
        self.f_pre = self.pid(obs["body_disp"], r) + self.f_afc
        return _saturate(self.shaper(self.f_pre), self.params.afc.force_limit)

    def signals(self):
        return (self.afc.mass, self.f_afc, self.f_pre, self.afc.gain, self.shaper.delay)
