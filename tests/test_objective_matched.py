"""An LQR matched to the league's objective: the body-displacement term of ``lqr`` (and ``hinf``),
and :func:`afc_mujoco.model_design.design_on_model` (the tuned keys optimised on the linear model).

The independent reference of the linear closed loop (:func:`_reference_run`) shares no code
with ``model_design``/``discrete.closed_loop``: the plant in absolute coordinates
(z_s, z_u, ż_s, ż_u) from the equations of motion written out here, one block exponential over a
period with the road velocity and the force held (exact for a road linear between samples), the
readings written from the physics, and the policy stepped per sample through its own
``__call__`` on observation dicts, as the rig steps it.
"""

from __future__ import annotations

import math
from pathlib import Path

import control
import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import minimize

from afc_mujoco import linear
from afc_mujoco.controllers import ControlContext, make_controller
from afc_mujoco.controllers.discrete import closed_loop, loop_eigenvalues, sampled_cost, sampled_plant
from afc_mujoco.controllers.hinf import HInfParams, design_hinf
from afc_mujoco.controllers.lqr import LQRParams, cost_weights, design_lqg
from afc_mujoco.model_design import _one_blas_thread, _prepare, design_on_model, linear_case_metrics
from afc_mujoco.scenario import parse_scenario
from afc_mujoco.studies.league import load_league
from afc_mujoco.studies.league.config import Gain, Scheme
from afc_mujoco.studies.league.run import score, violations

ROOT = Path(__file__).parents[1]
CI = ROOT / "scenarios" / "league" / "ci.toml"
ALLEYNE_HEDRICK = linear.QuarterCar(290.0, 59.0, 16812.0, 1000.0, 190000.0)
DT = 1e-3

#: The tuned keys of the proof (force_scale fixed at its default 2000 N: the gain depends only on
#: the ratios of the scales to it).  Log bounds spanning 2.5 to 3 decades around the defaults
#: (1 m/s^2, 0.03 m, 0.008 m) and a body-displacement scale from 2 mm to 1 m.
PROOF_GAINS = [Gain(key="acc_scale", low=0.05, high=20.0, scale="log"),
               Gain(key="disp_scale", low=0.002, high=1.0, scale="log"),
               Gain(key="travel_scale", low=0.003, high=1.0, scale="log"),
               Gain(key="tyre_scale", low=0.0005, high=0.2, scale="log")]


def _lqr_scheme(values: dict | None = None) -> Scheme:
    return Scheme(name="lqr", controller=dict(kind="lqr", **(values or {})))


def _cases(lg, roads, scheme):
    return [parse_scenario(lg.raw(scheme, r), source=f"{lg.source}: {r.name}", base_dir=Path(lg.base_dir))
            for r in roads]


# ---- the independent linear reference ---------------------------------------------------------
def _reference_run(sc, policy) -> dict[str, float]:
    """The linear quarter car of ``sc``'s rig under ``policy`` (None: passive) on its road, stepped
    at the control period: the metrics the league uses (see the module text)."""
    from afc_mujoco import build
    from afc_mujoco.scenario import make_scenario_road
    rig = build.rig_params(sc)
    ms, mu, ks, bs, kt = (rig[k] for k in ("sprung_mass", "unsprung_mass", "k_s", "b_s", "k_t"))
    dt, n = sc.sim.control_timestep, sc.n_control_steps
    z = np.asarray(make_scenario_road(sc)(np.arange(n + 1) * dt)[0], float)
    # v = [z_s, z_u, ż_s, ż_u, z_r, ż_r, f]: ż_r and f constant over the period.
    F = np.zeros((7, 7))
    F[0, 2] = F[1, 3] = F[4, 5] = 1.0
    F[2, :] = [-ks / ms, ks / ms, -bs / ms, bs / ms, 0, 0, 1 / ms]
    F[3, :] = [ks / mu, -(ks + kt) / mu, bs / mu, -bs / mu, kt / mu, 0, -1 / mu]
    Phi = expm(F * dt)
    if policy is not None:
        policy.reset()
    v = np.zeros(7)
    v[4] = z[0]
    f_prev = 0.0
    rows = []
    for k in range(n + 1):
        zs, zu, vs, vu, zr = v[:5]
        acc = (-ks * (zs - zu) - bs * (vs - vu) + f_prev) / ms
        wacc = (ks * (zs - zu) + bs * (vs - vu) - kt * (zu - zr) - f_prev) / mu
        obs = {"t": k * dt, "body_acc": acc, "wheel_acc": wacc, "susp_defl": zs - zu, "body_disp": zs,
               "road_disp": zr, "f_act": f_prev}
        f = (policy(obs) if policy is not None else 0.0) if k < n else f_prev
        rows.append((zs, acc, zs - zu, zu - zr, f, f_prev))
        if k < n:
            v[5], v[6] = (z[k + 1] - z[k]) / dt, f
            v = Phi @ v
            f_prev = f
    disp, acc, susp, tyre, fc, fa = np.array(rows).T
    rms = lambda x: float(np.sqrt(np.mean(x * x)))
    peak = lambda x: float(np.max(np.abs(x)))
    return {"body_disp_rms": rms(disp), "body_acc_rms": rms(acc), "susp_defl_peak": peak(susp),
            "dynamic_tyre_load_ratio": kt * rms(tyre) / ((ms + mu) * rig["gravity"]),
            "f_cmd_peak": peak(fc), "f_act_peak": peak(fa)}


def _policy(sc, values: dict):
    from afc_mujoco import build
    return make_controller("lqr", values, build.controller_context(sc)).policy


# ---- the body-displacement term -----------------------------------------------------------------
def test_no_disp_scale_is_the_four_term_design_to_the_bit():
    """K of LQRParams() equals a dlqr assembled by hand from the four-term cost (no disp row)."""
    p = LQRParams()
    A, B, C, D = linear.relative_state_space(ALLEYNE_HEDRICK)
    rows = np.vstack([np.hstack([C[0], D[0, 1]]) / p.acc_scale, np.hstack([C[2], 0.0]) / p.travel_scale,
                      np.hstack([C[3], 0.0]) / p.tyre_scale, np.array([0.0, 0.0, 0.0, 0.0, 1.0]) / p.force_scale])
    Ad, Bd = sampled_plant(A, B, DT)
    K, _, _ = control.dlqr(Ad, Bd[:, 1:], *sampled_cost(A, B[:, 1:], rows.T @ rows, DT))
    d = design_lqg(ALLEYNE_HEDRICK, p, DT)
    assert np.array_equal(d.K, np.hstack([np.asarray(K), [[0.0]]]))
    assert d.policy.Ac.shape == (5, 5)
    assert cost_weights(ALLEYNE_HEDRICK, p).shape == (5, 5)


def test_disp_scale_changes_the_gain_and_lowers_the_body_displacement():
    lg = load_league(CI)
    sc, = _cases(lg, lg.spec.train, _lqr_scheme())
    case = _prepare(sc)
    ctx = case.context
    base = make_controller("lqr", {}, ctx)
    disp = make_controller("lqr", {"disp_scale": 0.01}, ctx)
    assert disp.design.K.shape == (1, 6) and disp.design.K[0, 4] == 0.0 and disp.design.K[0, 5] != 0.0
    assert not np.allclose(disp.design.K[0, :4], base.design.K[0, :4], rtol=1e-3)
    m0, m1 = linear_case_metrics(case, base.policy), linear_case_metrics(case, disp.policy)
    assert m1["body_disp_rms"] < 0.5 * m0["body_disp_rms"], (m0, m1)
    # The same on the independent reference.
    r0, r1 = _reference_run(sc, base.policy), _reference_run(sc, disp.policy)
    assert r1["body_disp_rms"] < 0.5 * r0["body_disp_rms"], (r0, r1)


def test_disp_policy_is_the_designed_regulator_on_the_filter():
    """Separation: the sampled loop's eigenvalues hold the regulator's eig(A_d − B_f K) of the
    design model (with the high-pass mode a = e^{−ω_r dt}), which the high-pass state in the policy
    must reproduce (a wrong e update moves them)."""
    from afc_mujoco.controllers.lqr import disp_plant
    p = LQRParams(disp_scale=0.02, disp_corner=0.2)
    d = design_lqg(ALLEYNE_HEDRICK, p, DT)
    Ad, Bd = sampled_plant(*disp_plant(ALLEYNE_HEDRICK, p), DT)
    K5 = np.hstack([d.K[:, :4], d.K[:, 5:]])
    reg = np.linalg.eigvals(Ad - Bd[:, 1:] @ K5)
    assert np.any(np.isclose(reg, math.exp(-2 * math.pi * 0.2 * DT), rtol=0, atol=1e-12))
    loop = loop_eigenvalues(closed_loop(ALLEYNE_HEDRICK, DT, d.policy))
    for lam in reg:
        assert np.min(np.abs(loop - lam)) < 1e-6 * max(1.0, abs(lam)), lam
    assert np.max(np.abs(loop)) < 1.0


def test_disp_policy_on_a_climb_settles_where_the_design_model_does():
    """A road climbing at 10 mm/s: the design model's steady state (x, e) = (I − A_d + B_f K)⁻¹ B_w v
    gives the force and the suspension travel; the LQG loop with the policy's own high-pass of the
    road estimate must settle there (1e-4 relative; 20 s is 25 time constants of the 0.2 Hz
    corner).  The eigenvalue test above cannot see the high-pass's input gain; this one can."""
    from afc_mujoco.controllers.lqr import disp_plant
    p = LQRParams(disp_scale=0.02, disp_corner=0.2)
    d = design_lqg(ALLEYNE_HEDRICK, p, DT)
    Ad, Bd = sampled_plant(*disp_plant(ALLEYNE_HEDRICK, p), DT)
    K5 = np.hstack([d.K[:, :4], d.K[:, 5:]])
    v = 0.01
    xs = np.linalg.solve(np.eye(5) - Ad + Bd[:, 1:] @ K5, Bd[:, :1] * v)
    loop = closed_loop(ALLEYNE_HEDRICK, DT, d.policy)
    A, B, C = np.asarray(loop.A), np.asarray(loop.B)[:, 0], np.asarray(loop.C)
    s = np.zeros(A.shape[0])
    for _ in range(20000):
        s = A @ s + B * v
    assert C[3] @ s == pytest.approx((-K5 @ xs).item(), rel=1e-4)
    assert C[1] @ s == pytest.approx(xs[0, 0], rel=1e-4)
    assert abs(xs[0, 0]) > 1e-3   # the body lags the climb: the reference is the low-passed road


def test_the_gain_depends_only_on_the_ratios_to_force_scale():
    p = LQRParams(acc_scale=0.7, disp_scale=0.02, travel_scale=0.05, tyre_scale=0.01, force_scale=1500.0)
    s = 3.0
    q = LQRParams(acc_scale=0.7 * s, disp_scale=0.02 * s, travel_scale=0.05 * s, tyre_scale=0.01 * s,
                  force_scale=1500.0 * s)
    np.testing.assert_allclose(design_lqg(ALLEYNE_HEDRICK, q, DT).K, design_lqg(ALLEYNE_HEDRICK, p, DT).K,
                               rtol=1e-7)


def test_disp_corner_without_disp_scale_is_refused():
    with pytest.raises(ValueError, match="disp_corner"):
        LQRParams(disp_corner=0.1)
    with pytest.raises(ValueError, match="disp_corner"):
        HInfParams(disp_corner=0.1)


def test_hinf_disp_weight_zero_is_todays_design_and_nonzero_lowers_body_displacement():
    with _one_blas_thread():   # hinfsyn's small problems: a BLAS pool on shared cores costs ~10x
        _hinf_disp_case()


def _hinf_disp_case():
    base = design_hinf(ALLEYNE_HEDRICK, HInfParams(), DT)
    zero = design_hinf(ALLEYNE_HEDRICK, HInfParams(disp_weight=0.0), DT)
    assert np.array_equal(base.policy.Ac, zero.policy.Ac) and np.array_equal(base.policy.Dc, zero.policy.Dc)
    lg = load_league(CI)
    sc, = _cases(lg, lg.spec.train, _lqr_scheme())
    case = _prepare(sc)
    d = make_controller("hinf", {"disp_weight": 100.0}, case.context)
    m0, m1 = linear_case_metrics(case, base.policy), linear_case_metrics(case, d.policy)
    assert m1["body_disp_rms"] < 0.8 * m0["body_disp_rms"], (m0, m1)


# ---- the linear closed loop of model_design -----------------------------------------------------
@pytest.mark.parametrize("values", [None, {}, {"disp_scale": 0.01, "acc_scale": 0.3}])
def test_model_design_loop_matches_an_independent_stepping(values):
    """linear_case_metrics against :func:`_reference_run` on the CI training road and both test
    roads: 1e-9 relative (both exact for a road linear between samples; round-off only)."""
    lg = load_league(CI)
    for sc in _cases(lg, list(lg.spec.train) + list(lg.spec.test), _lqr_scheme()):
        case = _prepare(sc)
        pol = None if values is None else _policy(sc, values)
        mine = linear_case_metrics(case, pol)
        ref = _reference_run(sc, pol)
        for k, v in ref.items():
            assert mine[k] == pytest.approx(v, rel=1e-9, abs=1e-12), (sc.name, k)


# ---- bad input -----------------------------------------------------------------------------------
@pytest.mark.parametrize("kind,gain", [("pid", Gain(key="kp", low=10.0, high=1e5, scale="log")),
                                       ("passive", Gain(key="kp", low=10.0, high=1e5, scale="log"))])
def test_a_kind_without_a_linear_policy_is_refused_by_name(kind, gain):
    lg = load_league(CI)
    cases = _cases(lg, lg.spec.train, _lqr_scheme())
    with pytest.raises(ValueError, match=f"'{kind}' has no linear policy"):
        design_on_model({"kind": kind}, [gain], cases, {"body_acc_rms": 1.0}, {}, budget=4)


def test_unknown_kind_and_metrics_the_model_lacks():
    lg = load_league(CI)
    cases = _cases(lg, lg.spec.train, _lqr_scheme())
    with pytest.raises(ValueError, match="'nope'"):
        design_on_model({"kind": "nope"}, PROOF_GAINS[:1], cases, {"body_acc_rms": 1.0}, {}, budget=4)
    with pytest.raises(ValueError, match="no objective metric"):
        design_on_model({"kind": "lqr"}, PROOF_GAINS[:1], cases, {"lift_off_time": 1.0}, {}, budget=4)
    d = design_on_model({"kind": "lqr"}, PROOF_GAINS[:1], cases, {"body_acc_rms": 1.0, "lift_off_time": 1.0},
                        {"lift_off_time": 0.1}, budget=12)
    assert any("lift_off_time" in n for n in d.notes) and "lift_off_time" not in d.model_constraints


def test_design_on_model_is_deterministic_for_a_seed():
    lg = load_league(CI)
    cases = _cases(lg, lg.spec.train, _lqr_scheme())
    args = ({"kind": "lqr"}, PROOF_GAINS[:2], cases, dict(lg.spec.tuning.objective), dict(lg.spec.limits))
    a, b = design_on_model(*args, seed=3, budget=60), design_on_model(*args, seed=3, budget=60)
    assert a.u == b.u and a.model_objective == b.model_objective and a.evaluations == b.evaluations <= 60


# ---- the proof: the model design is as good on the rig as an independent optimum of the model --------
def _independent_optimum(lg, cases) -> dict:
    """The four scales optimised on the linear model by a separate path: the reference stepping
    above, a penalty (objective + 10 × total relative excess) and Nelder-Mead over the log scales,
    started at the defaults (acc 1 m/s^2, travel 0.03 m, tyre 0.008 m) and disp 0.03 m, away from
    the answer."""
    spec = lg.spec
    w, lim = dict(spec.tuning.objective), dict(spec.limits)
    passive = [_reference_run(sc, None) for sc in cases]
    keys = [g.key for g in PROOF_GAINS]
    lo = np.log([g.low for g in PROOF_GAINS])
    hi = np.log([g.high for g in PROOF_GAINS])

    def J(y):
        vals = dict(zip(keys, np.exp(np.clip(y, lo, hi)).tolist()))
        try:
            ms = [_reference_run(sc, _policy(sc, vals)) for sc in cases]
        except (ValueError, ArithmeticError):   # a refused design (the Riccati solver's own error)
            return 1e9
        if not all(math.isfinite(v) and abs(v) < 1e6 for m in ms for v in m.values()):
            return 1e9
        obj = float(np.mean([score(m, p, w) for m, p in zip(ms, passive)]))
        ex = sum(max(0.0, v) for v in violations(ms, lim).values())
        return obj + 10.0 * ex + 10.0 * float(np.sum(np.maximum(0, y - hi) + np.maximum(0, lo - y)))

    y0 = np.log([1.0, 0.03, 0.03, 0.008])
    with _one_blas_thread():
        res = _nelder_mead(J, y0)
    return dict(zip(keys, np.exp(np.clip(res.x, lo, hi)).tolist()))


def _nelder_mead(J, y0):
    return minimize(J, y0, method="Nelder-Mead", options={"maxfev": 500, "xatol": 1e-3, "fatol": 1e-5,
                                                         "initial_simplex": y0 + np.vstack([np.zeros(4),
                                                                                            np.eye(4)])})


def _test_road_score(lg, values: dict) -> tuple[float, float]:
    """(mean score, mean charged score) on the suite's test roads on the MuJoCo rig, against the
    passive rig, the league's way (per road score × (1 + Σ relative limit excess))."""
    from afc_mujoco.simulation import simulate_run
    spec = lg.spec
    plain, charged = [], []
    for r in spec.test:
        m = simulate_run(_cases(lg, [r], _lqr_scheme(values))[0], 0).metrics
        p = simulate_run(_cases(lg, [r], Scheme(name="passive", controller={"kind": "passive"}))[0], 0).metrics
        m = dict(m, f_cmd_peak=m.get("f_cmd_peak", m["f_act_peak"]))
        s = score(m, p, dict(spec.tuning.objective))
        plain.append(s)
        charged.append(s * (1.0 + sum(max(0.0, v) for v in violations([m], dict(spec.limits)).values())))
    return float(np.mean(plain)), float(np.mean(charged))


@pytest.mark.slow
def test_model_design_is_within_5_percent_of_an_independent_model_optimum_on_the_rig():
    lg = load_league(CI)
    cases = _cases(lg, lg.spec.train, _lqr_scheme())
    d = design_on_model({"kind": "lqr"}, PROOF_GAINS, cases, dict(lg.spec.tuning.objective),
                        dict(lg.spec.limits), seed=0, budget=300)
    assert d.feasible
    ind = _independent_optimum(lg, cases)
    # Neither starts at the other's answer: the independent start is far from the design.
    assert max(abs(math.log(d.gains[k] / v)) for k, v in
               {"acc_scale": 1.0, "disp_scale": 0.03, "travel_scale": 0.03, "tyre_scale": 0.008}.items()) > 1.0
    mine, theirs = _test_road_score(lg, d.gains), _test_road_score(lg, ind)
    assert mine[1] <= 1.05 * theirs[1], (d.gains, ind, mine, theirs)


def test_an_inaccurate_riccati_solution_is_a_refused_design_not_a_crash():
    """python-control raises slycot's result warning as an exception when a Riccati solution is
    inaccurate (a weight ratio of 1e8 can do it); the design helper names the kind in a ValueError,
    which a scenario refuses (exit 2) and a league counts as a failed case."""
    from afc_mujoco.controllers.discrete import designed
    from slycot.exceptions import SlycotResultWarning

    def inaccurate(*args):
        raise SlycotResultWarning("The computed solution may be inaccurate due to poor\nscaling", 1, 1)

    with pytest.raises(ValueError, match=r"^lqr: the design has no accurate solution for these weights "
                                         r"\(The computed solution may be inaccurate due to poor scaling\)"):
        designed("lqr", inaccurate, 1, 2)
    assert designed("lqr", lambda a, b: a + b, 1, 2) == 3
