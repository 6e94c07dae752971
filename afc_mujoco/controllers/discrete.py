"""Discrete linear controllers over the rig's sensors (shared by ``lqr`` and ``hinf``).

A model-based design ends as a discrete LTI system at the control period dt::

    ξ_{k+1} = A_c ξ_k + B_c y_k,     f_k = C_c ξ_k + D_c y_k

over measurement channels y_k picked from :data:`CHANNELS`.  :class:`LTIPolicy`
runs it each control step (one small matrix-vector product); the sampling
helpers turn continuous weights and noise intensities into their exact
discrete counterparts under a zero-order hold (Van Loan's block exponentials);
:func:`closed_loop` closes a policy around the sampled linear quarter car of
:func:`afc_mujoco.linear.relative_state_space` (with the road height, which
the frame-referenced LVDTs see) with the rig's timing.

Timing (as in :mod:`afc_mujoco.simulation`): the observation at t_k is read at
the state x_k with the previous command f_{k-1} still acting, so the
accelerometers carry D f_{k-1}; f_k then acts from t_k to t_{k+1}.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from .. import linear

__all__ = ["CHANNELS", "ROAD_STATES", "designed", "LTIPolicy", "road_plant", "measurement_model", "sampled_plant",
           "sampled_cost", "sampled_noise", "closed_loop", "loop_eigenvalues"]

#: Measurement channels a policy may use: the rig's sensors (SI), the
#: accelerometers [m/s^2], the LVDTs [m] and the load cell [N].
CHANNELS = ("body_acc", "wheel_acc", "susp_defl", "body_disp", "road_disp", "f_act")

#: The state of the plant with the road: linear.REL_STATES and the road height
#: z_r [m], which the frame-referenced LVDTs body_disp and road_disp see.
ROAD_STATES = linear.REL_STATES + ("z_r",)


def designed(kind: str, design, *args):
    """``design(*args)``, a Riccati or H-infinity design, with python-control's refusal of an
    inaccurate solution (it raises slycot's result *warning* as an exception: poor scaling, or
    eigenvalues on the unit circle) turned into a ValueError naming the controller kind, so that
    a design the weights make unsolvable is a refused scenario (exit 2) or a failed league case."""
    try:
        return design(*args)
    except Warning as exc:
        text = " ".join(str(exc).split())
        raise ValueError(f"{kind}: the design has no accurate solution for these weights ({text})") from exc


def road_plant(q: linear.QuarterCar) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) with x = ROAD_STATES and u = linear.REL_INPUTS (ż_r [m/s], f [N])."""
    A, B, _, _ = linear.relative_state_space(q)
    Ae = np.zeros((5, 5))
    Ae[:4, :4] = A
    Be = np.vstack([B, [1.0, 0.0]])
    return Ae, Be


def measurement_model(q: linear.QuarterCar, channels: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(C_y, D_y) with y = C_y x + D_y f_act for ``channels`` (x = ROAD_STATES)."""
    bad = [c for c in channels if c not in CHANNELS]
    if bad:
        raise ValueError(f"unknown measurement channel(s) {bad}; known: {CHANNELS}")
    _, _, C, D = linear.relative_state_space(q)
    rows = {name: (np.append(C[i], 0.0), D[i, 1]) for i, name in enumerate(linear.REL_OUTPUTS)}
    rows["body_disp"] = (np.array([1.0, 0.0, 1.0, 0.0, 1.0]), 0.0)   # z_s = (z_s - z_u) + (z_u - z_r) + z_r
    rows["road_disp"] = (np.array([0.0, 0.0, 0.0, 0.0, 1.0]), 0.0)
    rows["f_act"] = (np.zeros(5), 1.0)
    Cy = np.array([rows[c][0] for c in channels])
    Dy = np.array([[rows[c][1]] for c in channels])
    return Cy, Dy


class LTIPolicy:
    """f_k = C_c ξ_k + D_c y_k, ξ_{k+1} = A_c ξ_k + B_c y_k on ``channels``.

    Stored as one matrix M = [[C_c, D_c], [A_c, B_c]] acting on v = [ξ; y], so a
    step is one product of a few tens of entries (a few µs).
    """

    def __init__(self, Ac, Bc, Cc, Dc, channels: tuple[str, ...]):
        self.Ac, self.Bc = np.atleast_2d(Ac).astype(float), np.atleast_2d(Bc).astype(float)
        self.Cc, self.Dc = np.atleast_2d(Cc).astype(float), np.atleast_2d(Dc).astype(float)
        self.channels = tuple(channels)
        n, m = self.Ac.shape[0], len(self.channels)
        bad = [c for c in self.channels if c not in CHANNELS]
        if bad:
            raise ValueError(f"LTIPolicy: unknown channel(s) {bad}; known: {CHANNELS}")
        if self.Bc.shape != (n, m) or self.Cc.shape != (1, n) or self.Dc.shape != (1, m):
            raise ValueError(f"LTIPolicy: inconsistent shapes A {self.Ac.shape}, B {self.Bc.shape}, "
                             f"C {self.Cc.shape}, D {self.Dc.shape} for {m} channel(s)")
        self._M = np.block([[self.Cc, self.Dc], [self.Ac, self.Bc]])
        self._n = n
        self._v = np.zeros(n + m)

    def reset(self) -> None:
        self._v[:] = 0.0

    def __call__(self, obs) -> float:
        v, n = self._v, self._n
        for i, c in enumerate(self.channels):
            v[n + i] = obs[c]
        out = self._M @ v
        v[:n] = out[1:]
        return float(out[0])


def sampled_plant(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(A_d, B_d) of ẋ = A x + B u with u held over each period dt [s] (zero-order hold)."""
    import control

    d = control.c2d(control.ss(A, B, np.zeros((1, A.shape[0])), np.zeros((1, B.shape[1]))), dt, "zoh")
    return np.asarray(d.A), np.asarray(d.B)


def sampled_cost(A: np.ndarray, B: np.ndarray, W: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray,
                                                                                   np.ndarray]:
    """(Q_d, R_d, N_d) of the continuous cost ∫ [x; u]ᵀ W [x; u] dt over one
    period dt [s] with u held: the exact discrete weights of a sampled LQR
    (Van Loan 1978), so the discrete design minimises the continuous cost."""
    n, m = B.shape
    F = np.zeros((n + m, n + m))
    F[:n, :n], F[:n, n:] = A, B
    E = expm(np.block([[-F.T, W], [np.zeros_like(F), F]]) * dt)
    Wd = E[n + m:, n + m:].T @ E[:n + m, n + m:]
    Wd = 0.5 * (Wd + Wd.T)
    return Wd[:n, :n], Wd[n:, n:], Wd[:n, n:]


def sampled_noise(A: np.ndarray, G: np.ndarray, W: np.ndarray, dt: float) -> np.ndarray:
    """Covariance over one period dt [s] of ∫ e^{Aτ} G w dτ for white w of
    intensity W (E w(t) w(s)ᵀ = W δ(t − s)): the discrete process noise."""
    n = A.shape[0]
    E = expm(np.block([[-A, G @ W @ G.T], [np.zeros_like(A), A.T]]) * dt)
    Qd = E[n:, n:].T @ E[:n, n:]
    return 0.5 * (Qd + Qd.T)


def closed_loop(q: linear.QuarterCar, dt: float, policy: LTIPolicy):
    """The sampled quarter car under ``policy`` with an ideal actuator, as a
    discrete python-control ``StateSpace`` (period dt [s]).

    State [x (ROAD_STATES), f_{k-1}, ξ]; input the road velocity ż_r [m/s],
    held over each period (exact for a road linear between samples:
    ż_r,k = (z_r,k+1 − z_r,k)/dt); outputs body_acc [m/s^2] as the rig reads
    it at t_k, susp_defl [m], tyre_defl [m] and the command f_k [N].  The road
    height z_r is an integrator of the input that nothing feeds back into: one
    eigenvalue is exactly 1 whatever the policy (see :func:`loop_eigenvalues`).
    """
    import control

    Ae, Be = road_plant(q)
    Ad, Bd = sampled_plant(Ae, Be, dt)
    Bw, Bf = Bd[:, :1], Bd[:, 1:]
    Cy, Dy = measurement_model(q, policy.channels)
    Co, Do = measurement_model(q, ("body_acc", "susp_defl"))
    Ac, Bc, Cc, Dc = policy.Ac, policy.Bc, policy.Cc, policy.Dc
    nc = Ac.shape[0]
    # f_k = Cc ξ + Dc (Cy x + Dy f_{k-1}): the command as a row over the state.
    U = np.hstack([Dc @ Cy, Dc @ Dy, Cc])
    Acl = np.vstack([
        np.hstack([Ad, np.zeros((5, 1 + nc))]) + Bf @ U,
        U,
        np.hstack([Bc @ Cy, Bc @ Dy, Ac]),
    ])
    Bcl = np.vstack([Bw, np.zeros((1 + nc, 1))])
    tyre = np.zeros((1, 6 + nc))
    tyre[0, 2] = 1.0
    Ccl = np.vstack([np.hstack([Co, Do, np.zeros((2, nc))]), tyre, U])
    return control.ss(Acl, Bcl, Ccl, np.zeros((4, 1)), dt, inputs=["zd_r"],
                      outputs=["body_acc", "susp_defl", "tyre_defl", "f_cmd"])


def loop_eigenvalues(loop) -> np.ndarray:
    """Eigenvalues of a :func:`closed_loop` but the road height's: z_r is driven
    by the road alone, so the loop matrix is block triangular with a 1 for z_r."""
    A = np.delete(np.delete(np.asarray(loop.A), 4, axis=0), 4, axis=1)
    return np.linalg.eigvals(A)
