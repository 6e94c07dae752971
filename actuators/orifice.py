"""Mass flow of air through an orifice (valve port) [kg/s].

The standard compressible-orifice equations used by Richer & Hurmuzlu (2000)
and written in the seed's chapter 7, eqs. (5)-(6):

    m' = C_f A C_1 P_u / sqrt(T)                                  P_d/P_u <= b_cr  (choked)
    m' = C_f A C_2 P_u / sqrt(T) sqrt(r^(2/k) - r^((k+1)/k))       r = P_d/P_u > b_cr

    C_1 = sqrt(k/R (2/(k+1))^((k+1)/(k-1)))     = 0.0404 s K^0.5/m for air
    C_2 = sqrt(2 k / (R (k-1)))                 = 0.1562 s K^0.5/m
    b_cr = (2/(k+1))^(k/(k-1))                  = 0.5283 for k = 1.4

P_u, P_d [Pa] absolute up- and downstream pressures, A [m^2] the orifice area,
C_f [-] its discharge coefficient, T [K] the upstream temperature, k [-] the
ratio of specific heats, R [J/(kg K)] the gas constant.  The seed prints the
rounded values 0.528 and 0.0404; here b_cr, C_1, C_2 are computed from k, which
makes the two branches meet exactly (continuity at b_cr).

Deviation (stated): for r above ``laminar_ratio`` (default 0.999) the flow is
taken linear in (1 - r) through the value at laminar_ratio, the laminar end
that common valve models add (e.g. the "laminar flow pressure ratio", default
0.999, of Simscape's gas orifice blocks).  The subsonic formula has an unbounded
slope dm'/dP_d at r -> 1, which no fixed-step integrator can resolve near
equal pressures; the linear end keeps the flow Lipschitz (zero at r = 1 either
way).  ``laminar_ratio=1`` gives back the plain formula.

Flow from P_d to P_u (P_d > P_u) returns the negative of the reversed flow.
"""

from __future__ import annotations

import math
from functools import lru_cache

__all__ = ["critical_pressure_ratio", "flow_constants", "make_mass_flow", "mass_flow"]

AIR_HEAT_CAPACITY_RATIO = 1.4  #: k of dry air [-] (seed ch. 7, eq. 3)
AIR_GAS_CONSTANT = 287.05  #: specific gas constant of dry air [J/(kg K)]


def critical_pressure_ratio(heat_capacity_ratio: float = AIR_HEAT_CAPACITY_RATIO) -> float:
    """b_cr = (2/(k+1))^(k/(k-1)) [-]: 0.5283 for air."""
    k = heat_capacity_ratio
    return (2.0 / (k + 1.0)) ** (k / (k - 1.0))


def flow_constants(heat_capacity_ratio: float = AIR_HEAT_CAPACITY_RATIO,
                   gas_constant: float = AIR_GAS_CONSTANT) -> tuple[float, float]:
    """(C_1, C_2) [s K^0.5 / m] of the choked and subsonic branches."""
    k, r = heat_capacity_ratio, gas_constant
    c1 = math.sqrt(k / r * (2.0 / (k + 1.0)) ** ((k + 1.0) / (k - 1.0)))
    c2 = math.sqrt(2.0 * k / (r * (k - 1.0)))
    return c1, c2


@lru_cache(maxsize=16)
def make_mass_flow(heat_capacity_ratio: float = AIR_HEAT_CAPACITY_RATIO,
                   gas_constant: float = AIR_GAS_CONSTANT, laminar_ratio: float = 0.999):
    """A fast ``flow(p_up, p_down, gain) -> m' [kg/s]`` for fixed gas constants.

    ``gain`` = C_f * A / sqrt(T) [m^2 / K^0.5]; pressures absolute [Pa].  This is
    the function the pneumatic model calls at every stage; :func:`mass_flow` is
    its keyword front end.
    """
    k = heat_capacity_ratio
    if not k > 1.0:
        raise ValueError(f"heat_capacity_ratio must be > 1, got {k!r}")
    b_cr = critical_pressure_ratio(k)
    if not b_cr < laminar_ratio <= 1.0:
        raise ValueError(f"laminar_ratio must be in ({b_cr:.4f}, 1], got {laminar_ratio!r}")
    c1, c2 = flow_constants(k, gas_constant)
    e1, e2 = 2.0 / k, (k + 1.0) / k
    b_lam = laminar_ratio
    # slope of the linear end: m'(b_lam) / (1 - b_lam), per unit of c2*P_u*gain
    lam_slope = (math.sqrt(b_lam ** e1 - b_lam ** e2) / (1.0 - b_lam)) if b_lam < 1.0 else 0.0

    def flow(p_up: float, p_down: float, gain: float) -> float:
        sign = 1.0
        if p_down > p_up:
            p_up, p_down, sign = p_down, p_up, -1.0
        if p_up <= 0.0:
            return 0.0
        r = p_down / p_up
        if r <= b_cr:
            return sign * gain * c1 * p_up
        if r < b_lam:
            return sign * gain * c2 * p_up * math.sqrt(r ** e1 - r ** e2)
        return sign * gain * c2 * p_up * lam_slope * (1.0 - r)

    return flow


def mass_flow(p_up: float, p_down: float, area: float, *, temperature: float = 293.15,
              discharge_coefficient: float = 1.0,
              heat_capacity_ratio: float = AIR_HEAT_CAPACITY_RATIO,
              gas_constant: float = AIR_GAS_CONSTANT, laminar_ratio: float = 0.999) -> float:
    """Mass flow [kg/s] from p_up [Pa] to p_down [Pa] through an orifice of area [m^2].

    Args:
      p_up, p_down: absolute pressures [Pa]; flow is negative if p_down > p_up.
      area: orifice area A [m^2] (>= 0).
      temperature: upstream temperature T [K].
      discharge_coefficient: C_f [-].
      heat_capacity_ratio: k [-]; gas_constant: R [J/(kg K)].
      laminar_ratio: pressure ratio above which the flow is linear in (1 - r) [-].
    """
    if area < 0.0 or temperature <= 0.0 or discharge_coefficient < 0.0:
        raise ValueError("area and discharge_coefficient must be >= 0 and temperature > 0")
    flow = make_mass_flow(float(heat_capacity_ratio), float(gas_constant), float(laminar_ratio))
    return flow(float(p_up), float(p_down), discharge_coefficient * area / math.sqrt(temperature))
