"""The actuator models and the road drive as numba kernels (nopython, cached).

Each kernel is the same arithmetic, in the same order, as the reference
Python model it mirrors (``actuators.hydraulic``, ``actuators.pneumatic``,
``actuators.orifice`` and the road drive of ``afc_mujoco.task``), so both paths
give the same trajectories; tests/test_native.py holds them together.  The
constants of a model are one float64 row (:func:`model_row`), so a fault that
swaps the model (a supply-pressure drop) only rewrites the row.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["KIND_ROAD", "KIND_HYDRAULIC", "KIND_HYDRAULIC_FRICTION", "KIND_PNEUMATIC", "NF", "NI",
           "model_row", "hydraulic_derivative", "pneumatic_derivative", "strut_force"]

#: Kinds of stage work: the road drive alone (no strut, the ideal strut), or
#: the road drive and a dynamic model's force and derivative.
KIND_ROAD, KIND_HYDRAULIC, KIND_HYDRAULIC_FRICTION, KIND_PNEUMATIC = 0, 1, 2, 3

#: Per-rig int row: drive, dof, strut, states actuator, act address, tendon, lost, n_states.
NI = 8
I_DRIVE, I_DOF, I_STRUT, I_SID, I_ADR, I_TEN, I_LOST, I_NSTATE = range(NI)
#: Per-rig float row: [0] the piston's moving mass [kg], then the model's constants.
NF = 32
F_MASS = 0


def model_row(model, row: np.ndarray) -> int:
    """Write the constants of an ``actuators`` model into ``row[1:]``; its kind.

    Raises KeyError for a model with no kernel (the caller falls back)."""
    if model.name == "hydraulic":
        beta, alpha_a, gamma, ps, inv_tau, kv, i_max, x_max = model._k
        row[1:10] = (beta, alpha_a, gamma, ps, inv_tau, kv, i_max, x_max, model._area)
        if model.friction:
            row[10:13] = model._fr
            return KIND_HYDRAULIC_FRICTION
        return KIND_HYDRAULIC
    if model.name == "pneumatic":
        row[1:18] = model._k
        row[18:21] = model._force_k
        flow = model._flow  # the orifice constants exactly as the reference computed them
        c = dict(zip(flow.__code__.co_freevars, (cell.cell_contents for cell in flow.__closure__)))
        row[21:28] = (c["b_cr"], c["c1"], c["c2"], c["e1"], c["e2"], c["b_lam"], c["lam_slope"])
        return KIND_PNEUMATIC
    raise KeyError(model.name)


@njit(cache=True)
def hydraulic_derivative(k, act, a0, out, command, stroke_velocity, friction):
    """Write [P_L', x_v'(, F_f')] of the hydraulic strut (``HydraulicActuator.derivative``)."""
    beta, alpha_a, gamma, ps, inv_tau = k[1], k[2], k[3], k[4], k[5]
    kv, i_max, x_max = k[6], k[7], k[8]
    p_l = act[a0]
    x_v = act[a0 + 1]
    i_v = -i_max if command < -i_max else i_max if command > i_max else command
    dx_v = (kv * i_v - x_v) * inv_tau
    if (x_v >= x_max and dx_v > 0.0) or (x_v <= -x_max and dx_v < 0.0):
        dx_v = 0.0
    dp = ps - p_l if x_v >= 0.0 else ps + p_l
    flow = gamma * x_v * math.sqrt(dp) if dp > 0.0 else 0.0
    dp_l = flow - beta * p_l - alpha_a * stroke_velocity
    if (p_l >= ps and dp_l > 0.0) or (p_l <= -ps and dp_l < 0.0):
        dp_l = 0.0
    out[a0] = dp_l
    out[a0 + 1] = dx_v
    if friction:
        sigma, f_c, b_v = k[10], k[11], k[12]
        av = abs(stroke_velocity)
        out[a0 + 2] = sigma * (stroke_velocity - av * act[a0 + 2] / (f_c + b_v * av))


@njit(cache=True)
def _flow(k, p_up, p_down, gain):
    """Orifice mass flow [kg/s] (``actuators.orifice.make_mass_flow``)."""
    b_cr, c1, c2, e1, e2, b_lam, lam_slope = k[21], k[22], k[23], k[24], k[25], k[26], k[27]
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


@njit(cache=True)
def pneumatic_derivative(k, act, a0, out, command, stroke, stroke_velocity):
    """Write [P_a', P_b', s', F_f'] of the pneumatic cylinder (``PneumaticActuator.derivative``)."""
    u_max, inv_u, inv_tau, half, a_a, a_b = k[1], k[2], k[3], k[4], k[5], k[6]
    va_mid, vb_mid, ps, patm, g_max, g_leak = k[7], k[8], k[9], k[10], k[11], k[12]
    rt, n, sigma, f_c, b_v = k[13], k[14], k[15], k[16], k[17]
    p_a, p_b, s, f_f = act[a0], act[a0 + 1], act[a0 + 2], act[a0 + 3]
    u = -u_max if command < -u_max else u_max if command > u_max else command
    ds = (u * inv_u - s) * inv_tau
    if stroke > half:
        x, vel = half, 0.0
    elif stroke < -half:
        x, vel = -half, 0.0
    else:
        x, vel = stroke, stroke_velocity
    if s >= 0.0:
        g_open = g_max * (s if s < 1.0 else 1.0) + g_leak
        g_sa, g_ae, g_sb, g_be = g_open, g_leak, g_leak, g_open
    else:
        g_open = g_max * (-s if s > -1.0 else 1.0) + g_leak
        g_sa, g_ae, g_sb, g_be = g_leak, g_open, g_open, g_leak
    m_a = _flow(k, ps, p_a, g_sa) - _flow(k, p_a, patm, g_ae)
    m_b = _flow(k, ps, p_b, g_sb) - _flow(k, p_b, patm, g_be)
    v_a = va_mid + a_a * x
    v_b = vb_mid - a_b * x
    dp_a = n * (rt * m_a - p_a * a_a * vel) / v_a
    dp_b = n * (rt * m_b + p_b * a_b * vel) / v_b
    if sigma > 0.0:
        av = abs(stroke_velocity)
        df = sigma * (stroke_velocity - av * f_f / (f_c + b_v * av))
    else:
        df = 0.0
    out[a0] = dp_a
    out[a0 + 1] = dp_b
    out[a0 + 2] = ds
    out[a0 + 3] = df


@njit(cache=True)
def strut_force(kind, k, act, a0):
    """The strut force [N] of a model's states (its ``force``)."""
    if kind == KIND_HYDRAULIC:
        return k[9] * act[a0]
    if kind == KIND_HYDRAULIC_FRICTION:
        return k[9] * act[a0] - act[a0 + 2]
    # pneumatic: P_a A_a - P_b A_b - P_atm A_rod - F_f
    return act[a0] * k[18] - act[a0 + 1] * k[19] - k[20] - act[a0 + 3]
