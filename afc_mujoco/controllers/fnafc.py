r"""``fnafc``: Fuzzy-Neuro AFC (seed ch. 3): FL outer loop + AFC with a 2-3-1 network mass.

    F_FL = FL(susp_defl, susp_vel)                         Mamdani FL (the ``fl`` of ch. 2)
    e    = r - susp_defl                                   the FL loop's control error, r = 0
    M'   = clip(NN(body_disp, e), mass_min, mass_max)      2-3-1 network, off-line trained
    f    = F_FL + H (F_a' - M' a')                         AFC (seed eqs. 4, 10)

The FL outer loop is the ``fl`` controller's (:mod:`.fl`): its parameter model
``FLParams``, the same :class:`~afc_mujoco.intelligent.fuzzy.MamdaniFuzzy` (7x7 Gaussian
sets, Mamdani min, COG) and the ``RateEstimator`` for the suspension velocity (LVDT and
the two accelerometers, complementary filter; there is no velocity sensor).

The network (seed Fig. 4): inputs the sprung-mass displacement (body LVDT) [m] and the
control error e [m] (the seed's "error system": the outer loop regulates the suspension
deflection, so e = set value - suspension LVDT), three bipolar-sigmoid hidden neurons, one
linear output, the estimated mass [kg].  It is trained *off-line* by back-propagation (seed
eq. 5, sign corrected, :func:`afc_mujoco.intelligent.neural.train_bp`) on data recorded on
the rig, and only *run* on-line: the weights are a data file written by
``afc-mujoco train-fnafc`` (:mod:`afc_mujoco.train_fnafc`, which documents the training
target), never numbers in code.  ``network.weights`` is a path: absolute, or relative to
the shipped ``scenarios/`` folder (default ``seed/data/fnafc_weights.json``).

Safety: M' is clipped to [mass_min, mass_max] (default [0.05, 1.9] x nominal m_s: the
sampled AFC loop is unstable for M' > 2 m_s, see :mod:`.afc`); the AFC element's health
monitor applies as in every AFC controller.

Signals: ``susp_vel`` [m/s], ``fl_force`` [N], ``mass_estimate`` [kg] (the seed's Fig. 8),
``afc_force`` [N], ``afc_gain`` [-] (1 healthy, fading to 0 after a monitor trip).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Optional

from pydantic import Field, field_validator

from .. import assets
from ..intelligent.neural import MLP
from .afc import AFCElement, AFCLoopParams, _saturate
from .base import Controller, ParamsBase, register
from .fl import FLParams, make_fl
from .velocity import RateEstimator

__all__ = ["FNAFC", "NetworkParams", "DEFAULT_WEIGHTS", "resolve_weights", "load_network"]

#: Default weight file, relative to the shipped scenarios/ folder.
DEFAULT_WEIGHTS = "seed/data/fnafc_weights.json"


def resolve_weights(path: str | Path) -> Path:
    """A weight file: absolute, else relative to the shipped scenarios/ folder, else to the
    working directory (the first that exists; the scenarios/ one if none does)."""
    p = Path(path)
    if p.is_absolute():
        return p
    shipped = assets.scenarios_dir() / p
    if shipped.is_file() or not p.is_file():
        return shipped
    return p.resolve()


@lru_cache(maxsize=16)
def _load(path: str, mtime_ns: int) -> MLP:
    return MLP.load(path)


def load_network(path: str | Path) -> MLP:
    """The 2-3-1 mass network of a weight file (a fresh copy; ValueError naming the file)."""
    p = resolve_weights(path)
    if not p.is_file():
        raise ValueError(f"weight file not found: {p} (produce it with `afc-mujoco train-fnafc`)")
    net = _load(str(p), p.stat().st_mtime_ns)
    if net.sizes != (2, 3, 1):
        raise ValueError(f"{p}: expected a 2-3-1 network, got sizes {net.sizes}")
    return net.copy()


class NetworkParams(ParamsBase):
    weights: str = Field(DEFAULT_WEIGHTS, description="2-3-1 weight file (absolute, or relative to scenarios/)")
    mass_min: Optional[float] = Field(None, ge=0, description="lower clip of M' [kg] (default 0.05 x nominal m_s)")
    mass_max: Optional[float] = Field(None, gt=0, description="upper clip of M' [kg] (default 1.9 x nominal m_s)")
    setpoint: float = Field(0.0, description="set value r of the suspension deflection [m] (e = r - susp_defl)")

    @field_validator("weights")
    @classmethod
    def _loads(cls, v):
        load_network(v)          # refuse a missing or malformed file at validation time
        return v


@register
class FNAFC(Controller):
    """FNAFC: FL outer loop + AFC with M' from an off-line trained 2-3-1 network (seed ch. 3)."""

    kind = "fnafc"
    signal_names = ("susp_vel", "fl_force", "mass_estimate", "afc_force", "afc_gain")

    class Params(ParamsBase):
        fl: FLParams = FLParams()
        network: NetworkParams = NetworkParams()
        afc: AFCLoopParams = AFCLoopParams()   # no estimator: M' is the network's

    def __init__(self, params, context):
        super().__init__(params, context)
        p, m0 = params, context.rig.sprung_mass
        self.fl = make_fl(p.fl)
        self.vel = RateEstimator(context.dt, p.fl.tau_v)
        self.net = load_network(p.network.weights)
        self.lo = p.network.mass_min if p.network.mass_min is not None else 0.05 * m0
        self.hi = p.network.mass_max if p.network.mass_max is not None else 1.9 * m0
        if not self.lo < self.hi:
            raise ValueError(f"fnafc: network.mass_min {self.lo} kg must be below mass_max {self.hi} kg")
        self.afc = AFCElement(p.afc, context.rig, context.dt)
        self.reset()

    def reset(self):
        self.vel.reset()
        self.afc.reset()
        self.f_fl = 0.0
        self.f_afc = 0.0
        self.mass = self._mass(0.0, 0.0)

    def _mass(self, body_disp: float, error: float) -> float:
        m = self.net.forward_sample((body_disp, error))[0]
        return self.lo if m < self.lo else (self.hi if m > self.hi else m)

    def __call__(self, obs) -> float:
        x = obs["susp_defl"]
        v = self.vel(x, obs["body_acc"] - obs["wheel_acc"])
        self.f_fl = self.fl(x, v)
        e = self.params.network.setpoint - x
        self.mass = self._mass(obs["body_disp"], e)
        self.f_afc = self.afc(obs["f_act"], obs["body_acc"], -obs["body_disp"], obs["t"], mass=self.mass)
        f = _saturate(self.f_fl, self.params.fl.force_limit) + self.f_afc
        return _saturate(f, self.params.afc.force_limit)

    def signals(self):
        return (self.vel.v, self.f_fl, self.mass, self.f_afc, self.afc.gain)
