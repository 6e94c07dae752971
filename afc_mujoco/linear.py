"""The linear quarter car of the seed's eq. (1): the independent reference for the rig.

    m_s z̈_s = −k_s (z_s − z_u) − b_s (ż_s − ż_u) + f_a
    m_u z̈_u =  k_s (z_s − z_u) + b_s (ż_s − ż_u) − k_t (z_u − z_r) − f_a

with the tyre always in contact and displacements measured from the static
equilibrium (seed ch. 2, eq. (1)).  No MuJoCo here: closed-form transfer
functions, the state-space model, the two modes, and the RMS response to an
ISO 8608 random road by integrating |H(f)|² G_z(f) over the road's band.

ISO 8608 convention: Gd(n) = Gd(n0) (n/n0)^-w is a one-sided displacement PSD
[m³ = m²/(cycles/m)] over spatial frequency n [cycles/m], n0 = 0.1 cycles/m.  At
speed v [m/s] the temporal frequency is f = n v [Hz] and the one-sided temporal
PSD G_z(f) = Gd(f/v)/v [m²/Hz], so σ_y² = ∫ |H_y(f)|² G_z(f) df over
f ∈ [n_min v, n_max v].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Mapping, NamedTuple

import numpy as np

__all__ = [
    "QuarterCar",
    "Mode",
    "STATES",
    "INPUTS",
    "OUTPUTS",
    "G",
    "state_space",
    "frequency_response",
    "modes",
    "road_psd_temporal",
    "iso8608_response_rms",
    "REL_STATES",
    "REL_INPUTS",
    "REL_OUTPUTS",
    "relative_state_space",
    "as_statespace",
    "road_velocity_psd",
    "road_statespace",
    "LOOP_CHANNELS",
    "sampled_loop_response",
]

G = 9.81  # gravitational acceleration [m/s²] used for the static tyre load

STATES = ("z_s", "z_u", "zd_s", "zd_u")  # [m, m, m/s, m/s]
INPUTS = ("z_r", "f_act")  # road displacement [m], actuator force [N]
OUTPUTS = ("body_disp", "body_acc", "susp_defl", "tyre_defl")  # [m, m/s², m, m]


@dataclass(frozen=True)
class QuarterCar:
    """Parameters of eq. (1); names as in mjcf/params/*.toml."""

    sprung_mass: float  # m_s [kg]
    unsprung_mass: float  # m_u [kg]
    k_s: float  # suspension stiffness [N/m]
    b_s: float  # suspension damping [N s/m]
    k_t: float  # tyre stiffness [N/m]

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            low_ok = v >= 0 if f.name == "b_s" else v > 0
            if not (isinstance(v, (int, float)) and math.isfinite(v) and low_ok):
                raise ValueError(f"QuarterCar: {f.name} must be {'>=' if f.name == 'b_s' else '>'} 0, got {v!r}")

    @classmethod
    def from_mapping(cls, params: Mapping[str, float]) -> "QuarterCar":
        """From a parameter set (e.g. a parsed mjcf/params/*.toml); other keys are ignored."""
        names = [f.name for f in fields(cls)]
        missing = [n for n in names if n not in params]
        if missing:
            raise ValueError(f"QuarterCar: missing parameter(s) {', '.join(missing)}")
        return cls(**{n: float(params[n]) for n in names})


def _qc(params: QuarterCar | Mapping[str, float]) -> QuarterCar:
    return params if isinstance(params, QuarterCar) else QuarterCar.from_mapping(params)


def state_space(params: QuarterCar | Mapping[str, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) of eq. (1): x = STATES, u = INPUTS, y = OUTPUTS (SI units)."""
    q = _qc(params)
    ms, mu, ks, bs, kt = q.sprung_mass, q.unsprung_mass, q.k_s, q.b_s, q.k_t
    A = np.array([
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [-ks / ms, ks / ms, -bs / ms, bs / ms],
        [ks / mu, -(ks + kt) / mu, bs / mu, -bs / mu],
    ])
    B = np.array([
        [0.0, 0.0],
        [0.0, 0.0],
        [0.0, 1.0 / ms],
        [kt / mu, -1.0 / mu],
    ])
    C = np.array([
        [1.0, 0.0, 0.0, 0.0],
        A[2],
        [1.0, -1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
    ])
    D = np.array([
        [0.0, 0.0],
        [0.0, 1.0 / ms],
        [0.0, 0.0],
        [-1.0, 0.0],
    ])
    return A, B, C, D


def frequency_response(params: QuarterCar | Mapping[str, float], f: np.ndarray) -> dict[str, np.ndarray]:
    """Complex response from road displacement z_r to each of OUTPUTS at ``f`` [Hz].

    Closed form of eq. (1) with s = 2πif and
    Δ = (m_s s² + b_s s + k_s)(m_u s² + b_s s + k_s + k_t) − (b_s s + k_s)²:
    z_s/z_r = k_t (b_s s + k_s)/Δ, body_acc = s² z_s,
    (z_s − z_u)/z_r = −k_t m_s s²/Δ,
    (z_u − z_r)/z_r = −s² (m_s m_u s² + (m_s + m_u)(b_s s + k_s))/Δ.
    Units: body_disp, susp_defl, tyre_defl [m/m]; body_acc [(m/s²)/m].
    """
    q = _qc(params)
    ms, mu, ks, bs, kt = q.sprung_mass, q.unsprung_mass, q.k_s, q.b_s, q.k_t
    s = 2j * math.pi * np.asarray(f, dtype=float)
    s2 = s * s
    p = bs * s + ks
    delta = (ms * s2 + p) * (mu * s2 + p + kt) - p * p
    body = kt * p / delta
    return {
        "body_disp": body,
        "body_acc": s2 * body,
        "susp_defl": -kt * ms * s2 / delta,
        "tyre_defl": -s2 * (ms * mu * s2 + (ms + mu) * p) / delta,
    }


class Mode(NamedTuple):
    """A mode of the quarter car: undamped natural frequency [Hz], damping ratio [-]."""

    name: str
    frequency: float
    damping_ratio: float


def modes(params: QuarterCar | Mapping[str, float]) -> tuple[Mode, Mode]:
    """The body (lower) and wheel-hop (higher) modes from the eigenvalues of A.

    A pair λ, λ* gives ω_n = |λ| and ζ = −Re λ/|λ|; an overdamped mode (two real
    eigenvalues λ1, λ2, paired by magnitude) gives ω_n = √(λ1 λ2), ζ = −(λ1 + λ2)/(2 ω_n).
    """
    lam = np.linalg.eigvals(state_space(params)[0])
    pairs = [(l, np.conj(l)) for l in lam if l.imag > 0]
    real = sorted(lam[np.abs(lam.imag) < 1e-12 * np.abs(lam)].real, key=abs)
    pairs += [(real[i], real[i + 1]) for i in range(0, len(real) - 1, 2)]
    out = []
    for l1, l2 in pairs:
        wn = math.sqrt((l1 * l2).real)
        out.append((wn / (2.0 * math.pi), float(-(l1 + l2).real / (2.0 * wn))))
    out.sort()
    (f1, z1), (f2, z2) = out
    return Mode("body", f1, z1), Mode("wheel_hop", f2, z2)


def road_psd_temporal(f: np.ndarray, gd_n0: float, speed: float, w: float = 2.0, n0: float = 0.1) -> np.ndarray:
    """One-sided temporal PSD G_z(f) = Gd(f/v)/v [m²/Hz] of an ISO 8608 road at speed v [m/s]."""
    n = np.asarray(f, dtype=float) / speed
    return gd_n0 * (n / n0) ** (-w) / speed


def iso8608_response_rms(params: QuarterCar | Mapping[str, float], road_class_gd_n0: float, speed: float,
                         band: tuple[float, float] = (0.011, 2.83), w: float = 2.0, *, n0: float = 0.1,
                         g: float = G, n_points: int = 4001) -> dict[str, float]:
    """RMS response of the linear quarter car to an ISO 8608 road (tyre always in contact).

    road_class_gd_n0: Gd(n0) [m³] (class C: 256e-6); speed [m/s]; band: spatial
    [cycles/m]; w: waviness; n0 [cycles/m]; g [m/s²] for the static tyre load
    (m_s + m_u) g; n_points: trapezoid points on a log grid of f (4001 is converged
    to < 1e-6 relative for the shipped parameter sets; see tests/test_linear.py).

    Returns body_disp_rms [m], body_acc_rms [m/s²], susp_defl_rms [m],
    tyre_defl_rms [m] and dynamic_tyre_load_ratio = k_t tyre_defl_rms /
    ((m_s + m_u) g) [-], keys as in :func:`afc_mujoco.metrics.compute_metrics`.
    """
    q = _qc(params)
    lo, hi = band
    if not (0 < lo < hi and speed > 0 and road_class_gd_n0 > 0 and g > 0 and n_points >= 3):
        raise ValueError(f"iso8608_response_rms: need 0 < band[0] < band[1], speed > 0, Gd(n0) > 0, g > 0, "
                         f"n_points >= 3; got band={band}, speed={speed}, gd_n0={road_class_gd_n0}, g={g}, "
                         f"n_points={n_points}")
    # ∫ F df = ∫ F f d(ln f): uniform in ln f resolves the resonances at any frequency.
    u = np.linspace(math.log(lo * speed), math.log(hi * speed), n_points)
    f = np.exp(u)
    weight = road_psd_temporal(f, road_class_gd_n0, speed, w, n0) * f
    out = {}
    for key, h in frequency_response(q, f).items():
        out[f"{key}_rms"] = float(math.sqrt(np.trapezoid(np.abs(h) ** 2 * weight, u)))
    out["dynamic_tyre_load_ratio"] = q.k_t * out["tyre_defl_rms"] / ((q.sprung_mass + q.unsprung_mass) * g)
    return out


# The same quarter car in relative coordinates, for control design: the road
# enters as a velocity (an ISO 8608 road of waviness 2 has a white velocity
# spectrum, the noise model a Kalman filter or an H∞ design wants), and every
# state is something a rig's sensors see (deflections) or rates of them.
REL_STATES = ("susp_defl", "zd_s", "tyre_defl", "zd_u")  # z_s − z_u [m], ż_s [m/s], z_u − z_r [m], ż_u [m/s]
REL_INPUTS = ("zd_r", "f_act")  # road velocity [m/s], actuator force [N]
REL_OUTPUTS = ("body_acc", "wheel_acc", "susp_defl", "tyre_defl")  # [m/s², m/s², m, m]


def relative_state_space(params: QuarterCar | Mapping[str, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                          np.ndarray]:
    """(A, B, C, D) of eq. (1) with x = REL_STATES, u = REL_INPUTS, y = REL_OUTPUTS (SI).

    A has the eigenvalues of :func:`state_space`'s A (a change of coordinates
    with z_r = 0); A is nonsingular, so a constant road velocity gives a
    constant tyre and suspension deflection, not a drift.
    """
    q = _qc(params)
    ms, mu, ks, bs, kt = q.sprung_mass, q.unsprung_mass, q.k_s, q.b_s, q.k_t
    A = np.array([
        [0.0, 1.0, 0.0, -1.0],
        [-ks / ms, -bs / ms, 0.0, bs / ms],
        [0.0, 0.0, 0.0, 1.0],
        [ks / mu, bs / mu, -kt / mu, -bs / mu],
    ])
    B = np.array([
        [0.0, 0.0],
        [0.0, 1.0 / ms],
        [-1.0, 0.0],
        [0.0, -1.0 / mu],
    ])
    C = np.array([A[1], A[3], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    D = np.array([[0.0, 1.0 / ms], [0.0, -1.0 / mu], [0.0, 0.0], [0.0, 0.0]])
    return A, B, C, D


def as_statespace(params: QuarterCar | Mapping[str, float]):
    """:func:`relative_state_space` as a python-control ``StateSpace`` with
    named states, inputs and outputs (continuous time)."""
    import control  # imported here: only the model-based designs need it

    return control.ss(*relative_state_space(params), states=list(REL_STATES), inputs=list(REL_INPUTS),
                      outputs=list(REL_OUTPUTS), name="quarter_car")


def road_velocity_psd(gd_n0: float, speed: float, n0: float = 0.1) -> float:
    """One-sided PSD of ż_r [(m/s)²/Hz] of an ISO 8608 road of waviness 2.

    G_ż(f) = (2πf)² G_z(f) = (2π n0)² Gd(n0) v, flat in f.  gd_n0: Gd(n0) [m³];
    speed: v [m/s]; n0 [cycles/m].
    """
    if not (gd_n0 > 0 and speed > 0 and n0 > 0):
        raise ValueError(f"road_velocity_psd: need Gd(n0) > 0, speed > 0, n0 > 0; got {gd_n0}, {speed}, {n0}")
    return (2.0 * math.pi * n0) ** 2 * gd_n0 * speed


def road_statespace(params: QuarterCar | Mapping[str, float]):
    """:func:`state_space` (road displacement and strut force in) as a
    python-control ``StateSpace`` with named states, inputs and outputs
    (continuous time, SI)."""
    import control

    return control.ss(*state_space(params), states=list(STATES), inputs=list(INPUTS), outputs=list(OUTPUTS),
                      name="quarter_car_road")


#: Sensor channels of :func:`sampled_loop_response`'s controller, as the rig reads them.
LOOP_CHANNELS = ("body_acc", "wheel_acc", "susp_defl", "body_disp", "road_disp", "f_act")


def _channel_rows(q: QuarterCar) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(C, d_r, d_f): each LOOP_CHANNELS reading = C x + d_r z_r + d_f f_held (x = STATES)."""
    A, B, _, _ = state_space(q)
    C = np.array([A[2], A[3], [1.0, -1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], np.zeros(4), np.zeros(4)])
    d_r = np.array([0.0, B[3, 0], 0.0, 0.0, 1.0, 0.0])
    d_f = np.array([B[2, 1], B[3, 1], 0.0, 0.0, 0.0, 1.0])
    return C, d_r, d_f


def sampled_loop_response(params: QuarterCar | Mapping[str, float], dt: float, f: np.ndarray,
                          gain=None) -> dict[str, np.ndarray]:
    """Steady-state response, at the sampling instants, of the quarter car
    under a sampled linear controller with an ideal strut, to a road
    z_r = e^{2πi f t} (complex, per unit road displacement).

    The rig's timing: at t_k the controller reads :data:`LOOP_CHANNELS` with
    the previous command f_{k−1} still acting and its command f_k acts from
    t_k to t_{k+1} (zero-order hold); the road acts continuously.  The
    period map of a sinusoidal road is exact:
    x_{k+1} = Φ x_k + Γ_f f_k + (iωI − A)⁻¹(e^{iωT} I − Φ) B_r e^{iω t_k}.

    params: the plant; dt: control period T [s]; f: frequencies [Hz];
    gain: None (passive) or the controller's transfer from the channels to
    f_k, ``gain(z) -> array (len(f), 6)`` at z = e^{iωT} [N per channel unit].
    Returns ``body_acc`` [(m/s²)/m] and ``susp_defl``, ``tyre_defl`` [m/m]
    (row k of the trace: the acceleration with f_{k−1} acting) and the command
    ``f_cmd`` [N/m].
    """
    from scipy.linalg import expm

    q = _qc(params)
    A, B, _, _ = state_space(q)
    Br, Bf = B[:, 0], B[:, 1]
    M = np.zeros((5, 5))
    M[:4, :4], M[:4, 4] = A, Bf
    E = expm(M * dt)
    Phi, Gf = E[:4, :4], E[:4, 4]
    C, d_r, d_f = _channel_rows(q)
    w = 2.0 * math.pi * np.asarray(f, dtype=float)
    z = np.exp(1j * w * dt)
    K = np.zeros((len(w), len(LOOP_CHANNELS)), dtype=complex) if gain is None else np.asarray(gain(z), complex)
    eye = np.eye(4)
    out = {k: np.zeros(len(w), dtype=complex) for k in ("body_acc", "susp_defl", "tyre_defl", "f_cmd")}
    for i, (wi, zi, Ki) in enumerate(zip(w, z, K)):
        Gr = np.linalg.solve(1j * wi * eye - A, (zi * eye - Phi) @ Br)
        alpha = 1.0 - (Ki @ d_f) / zi
        row = (Ki @ C) / alpha                   # F = row x + f0
        f0 = (Ki @ d_r) / alpha
        X = np.linalg.solve(zi * eye - Phi - np.outer(Gf, row), Gr + Gf * f0)
        F = row @ X + f0
        out["body_acc"][i] = A[2] @ X + Bf[2] * F / zi
        out["susp_defl"][i] = X[0] - X[1]
        out["tyre_defl"][i] = X[1] - 1.0
        out["f_cmd"][i] = F
    return out
