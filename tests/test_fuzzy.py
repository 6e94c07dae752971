"""Fuzzy components: Mamdani FL controller (seed ch. 2) and adaptive TS fuzzy system (ch. 5).

References are independent of the code under test: a brute-force Mamdani COG (double
loop over the 49 rules on a 20001-point universe), a direct numpy transcription of
seed eq. 5, and central finite differences of the loss for every gradient.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from afc_mujoco.intelligent import adaptive_fuzzy as afz
from afc_mujoco.intelligent import fuzzy
from afc_mujoco.intelligent.adaptive_fuzzy import AdaptiveFuzzy
from afc_mujoco.intelligent.fuzzy import DEFAULT_WIDTH, LABELS, RULE_TABLE, MamdaniFuzzy

# ---------------------------------------------------------------------------------
# Mamdani FL
# ---------------------------------------------------------------------------------

CENTRES = np.linspace(-1.0, 1.0, 7)


def brute_force_cog(u1, u2, rules=RULE_TABLE, in_w=DEFAULT_WIDTH, out_w=DEFAULT_WIDTH, n=20001):
    """Normalised Mamdani output by the textbook route: each rule clips its own output set."""
    y = np.linspace(-1.0, 1.0, n)
    mu = np.zeros(n)
    for i in range(7):
        m1 = math.exp(-0.5 * ((u1 - CENTRES[i]) / in_w) ** 2)
        for j in range(7):
            m2 = math.exp(-0.5 * ((u2 - CENTRES[j]) / in_w) ** 2)
            k = LABELS.index(rules[i][j])
            out_set = np.exp(-0.5 * ((y - CENTRES[k]) / out_w) ** 2)
            mu = np.maximum(mu, np.minimum(min(m1, m2), out_set))
    return np.trapezoid(y * mu, y) / np.trapezoid(mu, y)


def random_inputs(n, seed, span=1.3):
    return np.random.default_rng(seed).uniform(-span, span, (n, 2))


def test_rule_table_is_pd_antidiagonal_odd_and_documented():
    for i in range(7):
        for j in range(7):
            assert LABELS.index(RULE_TABLE[i][j]) - 3 == -max(-3, min(3, (i - 3) + (j - 3)))
            assert LABELS.index(RULE_TABLE[6 - i][6 - j]) == 6 - LABELS.index(RULE_TABLE[i][j])
    for label, row in zip(LABELS, RULE_TABLE):
        assert f"{label}       " + "  ".join(row) in fuzzy.__doc__


@pytest.mark.parametrize("in_w, out_w", [(DEFAULT_WIDTH, DEFAULT_WIDTH), (0.25, 0.1), (0.08, 0.3)])
def test_cog_matches_brute_force(in_w, out_w):
    gain = 1500.0
    fl = MamdaniFuzzy(1.0, 1.0, gain, input_width=in_w, output_width=out_w)
    for u1, u2 in random_inputs(25, seed=1):
        ref = gain * brute_force_cog(np.clip(u1, -1, 1), np.clip(u2, -1, 1), in_w=in_w, out_w=out_w)
        assert abs(fl(u1, u2) - ref) <= 1e-3 * 2.0 * gain     # 1e-3 of the output range


def test_cog_converges_to_continuous_as_grid_refines():
    pts = random_inputs(20, seed=2, span=1.0)
    ref = np.array([brute_force_cog(u1, u2, n=200001) for u1, u2 in pts])
    errs = []
    for n_grid in (51, 101, 201, 401, 801):
        fl = MamdaniFuzzy(1.0, 1.0, 1.0, n_grid=n_grid)
        errs.append(max(abs(fl(u1, u2) - r) for (u1, u2), r in zip(pts, ref)))
    assert errs[1] < 1e-3 * 2.0                                # default grid
    assert all(b < a for a, b in zip(errs, errs[1:]))
    assert errs[-1] < errs[1] / 30.0                           # ~ n_grid^-2 (8x finer -> 64x)


def test_odd_symmetry_and_zero_at_rest():
    fl = MamdaniFuzzy(25.0, 4.0, 2000.0)
    for d, v in random_inputs(50, seed=3, span=0.06):
        assert fl(-d, -v) == pytest.approx(-fl(d, v), abs=1e-9)
    assert abs(fl(0.0, 0.0)) < 1e-9


def test_saturation_outside_universe():
    fl = MamdaniFuzzy(20.0, 2.0, 1000.0)
    assert fl(0.5, 0.1) == fl(0.05, 0.1) == fl(1 / 20.0, 0.1)
    assert fl(-3.0, -9.0) == fl(-0.05, -0.5)
    top = fl(1.0, 1.0)
    assert -1000.0 < top < -800.0                               # PB set cut by the universe
    for d, v in random_inputs(30, seed=4, span=10.0):
        assert abs(fl(d, v)) <= abs(top) + 1e-9


def test_sign_convention_force_opposes_motion():
    fl = MamdaniFuzzy(10.0, 2.0, 1000.0)
    assert fl(0.0, 0.2) < 0.0 < fl(0.0, -0.2)                 # damper-like on susp_vel
    assert fl(0.05, 0.0) < 0.0 < fl(-0.05, 0.0)               # spring-like on susp_defl
    mirrored = MamdaniFuzzy(-10.0, 2.0, 1000.0)
    assert mirrored(0.05, 0.1) == fl(-0.05, 0.1)


def test_surface_matches_scalar_path():
    fl = MamdaniFuzzy(20.0, 2.0, 1200.0)
    d = np.linspace(-0.07, 0.07, 13)
    v = np.linspace(-0.6, 0.6, 9)
    s = fl.surface(d, v)
    assert s.shape == (13, 9)
    ref = np.array([[fl(di, vj) for vj in v] for di in d])
    np.testing.assert_allclose(s, ref, rtol=0, atol=1e-9)


def test_custom_rule_table():
    zero = [["ZE"] * 7 for _ in range(7)]
    assert abs(MamdaniFuzzy(1, 1, 100.0, rules=zero)(0.3, -0.7)) < 1e-9
    diag = [[LABELS[max(0, min(6, i - j + 3))] for j in range(7)] for i in range(7)]
    fl = MamdaniFuzzy(1.0, 1.0, 1.0, rules=diag)
    for u1, u2 in random_inputs(5, seed=5, span=1.0):
        assert fl(u1, u2) == pytest.approx(brute_force_cog(u1, u2, rules=diag), abs=1e-3)


@pytest.mark.parametrize("kwargs", [
    dict(defl_gain=0.0), dict(vel_gain=math.nan), dict(force_gain=math.inf),
    dict(input_width=0.0), dict(output_width=-0.1), dict(n_grid=100), dict(n_grid=5),
    dict(rules=[["ZE"] * 7] * 6), dict(rules=[["ZZ"] * 7] * 7),
])
def test_fl_rejects_bad_parameters(kwargs):
    args = dict(defl_gain=1.0, vel_gain=1.0, force_gain=1.0) | kwargs
    with pytest.raises(ValueError):
        MamdaniFuzzy(**args)


# ---------------------------------------------------------------------------------
# Adaptive fuzzy (Wang)
# ---------------------------------------------------------------------------------

BACKENDS = ["python", "numpy"]


def reference_af(u, ybar, xbar, sigma):
    """Seed eq. 5 with a_i^l = 1, straight from the formula."""
    z = np.prod(np.exp(-(((u - xbar) / sigma) ** 2)), axis=1)
    return float(np.sum(ybar * z) / np.sum(z))


def randomised(backend, n_mf=3, seed=0, gains=(1.0, 1.0), out=(-2000.0, 2000.0), rate=0.1):
    """A system with random, well-conditioned parameters (all rules contribute)."""
    rng = np.random.default_rng(seed)
    af = AdaptiveFuzzy(list(gains), out, n_mf=n_mf, backend=backend, learning_rate=rate)
    p = af.parameters()
    m, n = p["xbar"].shape
    af.set_parameters(ybar=rng.uniform(-0.8, 0.8, m),
                      xbar=p["xbar"] + rng.uniform(-0.2, 0.2, (m, n)),
                      sigma=rng.uniform(0.3, 0.9, (m, n)))
    return af, rng


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("n_mf", [3, (2, 4), 5])
def test_af_forward_matches_eq5(backend, n_mf):
    af, rng = randomised(backend, n_mf=n_mf, seed=1, gains=(20.0, 2.0), out=(0.0, 100.0))
    p = af.parameters()
    for x in rng.uniform([-0.07, -0.7], [0.07, 0.7], (20, 2)):
        u = np.clip(x * [20.0, 2.0], -1, 1)
        assert af.evaluate(tuple(x)) == pytest.approx(50.0 + 50.0 * reference_af(u, **p), abs=1e-10)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_af_gradients_match_central_differences(backend, seed):
    af, rng = randomised(backend, n_mf=3 if backend == "python" else 5, seed=seed)
    x = tuple(rng.uniform(-0.9, 0.9, 2))
    d = 0.3                                                     # normalised target

    def loss(params):
        af.set_parameters(**params)
        return 0.5 * (af.evaluate(x) / af.output_gain - d) ** 2

    p0 = af.parameters()
    f = af.evaluate(x) / af.output_gain
    grads = af.gradients(x, dL_df=f - d)
    scale = max(np.abs(g).max() for g in grads.values())
    h = 1e-5
    for key in p0:
        for idx in np.ndindex(p0[key].shape):
            plus = {k: v.copy() for k, v in p0.items()}
            minus = {k: v.copy() for k, v in p0.items()}
            plus[key][idx] += h
            minus[key][idx] -= h
            fd = (loss(plus) - loss(minus)) / (2 * h)
            # Relative error; components 1000x below the largest are judged on that scale.
            rel = abs(fd - grads[key][idx]) / max(abs(grads[key][idx]), 1e-3 * scale)
            assert rel <= 1e-6, (key, idx, fd, grads[key][idx])


@pytest.mark.parametrize("backend", BACKENDS)
def test_af_update_is_one_gradient_step(backend):
    af, _ = randomised(backend, seed=4, rate=(0.3, 0.2, 0.1))
    x, g = (0.4, -0.25), 0.7
    p0, grads = af.parameters(), af.gradients(x, g)
    y_before = af.evaluate(x)
    assert af.update(x, g) == y_before
    p1 = af.parameters()
    for key, rate in (("ybar", 0.3), ("xbar", 0.2), ("sigma", 0.1)):
        np.testing.assert_allclose(p1[key], p0[key] - rate * grads[key], rtol=0, atol=1e-13)


@pytest.mark.parametrize("backend", BACKENDS)
def test_af_update_reuses_forward_identically(backend):
    a, _ = randomised(backend, seed=5)
    b, _ = randomised(backend, seed=5)
    x = (0.1, 0.6)
    a.evaluate(x)
    a.update(x, 0.4)
    b.evaluate((0.9, -0.9))                                     # cache at another point
    b.update(x, 0.4)
    for key, v in a.parameters().items():
        assert np.array_equal(v, b.parameters()[key])


def test_af_backends_agree_while_learning():
    rng = np.random.default_rng(6)
    systems = [AdaptiveFuzzy([1.0, 1.0], (-1.0, 1.0), n_mf=3, learning_rate=0.5, backend=b)
               for b in BACKENDS]
    for x in rng.uniform(-1, 1, (300, 2)):
        x = tuple(x)
        outs = [s.learn(x, math.sin(2 * x[0]) * x[1]) for s in systems]
        assert outs[0] == pytest.approx(outs[1], abs=1e-12)
    for key, v in systems[0].parameters().items():
        np.testing.assert_allclose(v, systems[1].parameters()[key], rtol=0, atol=1e-11)


def fit_demo(n_mf, n_samples=3000, seed=7):
    """Stream samples of a known smooth surface (AF1-like scaling); RMS on a fixed grid."""
    def target(e, de):
        u1, u2 = 20.0 * e, 2.0 * de
        return 2000.0 * (0.5 * np.sin(2.0 * u1) * np.cos(u2) + 0.3 * u2)

    af = AdaptiveFuzzy([20.0, 2.0], (-2000.0, 2000.0), n_mf=n_mf, learning_rate=0.3)
    g1, g2 = np.meshgrid(np.linspace(-0.05, 0.05, 15), np.linspace(-0.5, 0.5, 15))
    test_x = list(zip(g1.ravel().tolist(), g2.ravel().tolist()))
    test_y = target(g1.ravel(), g2.ravel())

    def rms():
        return float(np.sqrt(np.mean([(af.evaluate(x) - y) ** 2 for x, y in zip(test_x, test_y)])))

    rng = np.random.default_rng(seed)
    xs = np.column_stack([rng.uniform(-0.05, 0.05, n_samples), rng.uniform(-0.5, 0.5, n_samples)])
    ys = target(xs[:, 0], xs[:, 1])
    history = [rms()]
    for k, (x, y) in enumerate(zip(xs.tolist(), ys.tolist()), 1):
        af.learn(x, y)
        if k % (n_samples // 3) == 0:
            history.append(rms())
    return history, af.parameters()


@pytest.mark.parametrize("n_mf", [3, 5])                       # python and numpy kernels
def test_af_convergence_demo_reproducible(n_mf):
    history, params = fit_demo(n_mf)
    assert history[-1] < 0.1 * history[0]
    assert all(b < a for a, b in zip(history, history[1:]))
    history2, params2 = fit_demo(n_mf)
    assert history2 == history
    for key in params:
        assert np.array_equal(params[key], params2[key])


def test_af2_learns_mass_from_afc_residual():
    """The docstring's AF2 signal: r = dF - m' da over a step, dL/df = -K02 r da / F_ref^2."""
    m_true, dt, n = 80.0, 1e-3, 5000
    rng = np.random.default_rng(11)
    t = np.arange(n) * dt
    force = 600.0 * np.sin(2 * np.pi * 2.0 * t) + rng.uniform(-300.0, 300.0, n)   # f_act [N]
    disturbance = 1500.0 * np.sin(2 * np.pi * 0.7 * t)                             # Q [N]
    body_acc = (force + disturbance) / m_true
    susp_defl = 0.03 * np.sin(2 * np.pi * 0.7 * t + 1.0)
    af2 = AdaptiveFuzzy([1 / 40.0, 1 / 0.05], (0.0, 100.0), learning_rate=(10.0, 0.0, 0.0))
    f_ref, estimates = 2000.0, []
    for k in range(1, n):
        x = (body_acc[k], susp_defl[k])
        m_est = af2.evaluate(x)
        d_force, d_acc = force[k] - force[k - 1], body_acc[k] - body_acc[k - 1]
        residual = d_force - m_est * d_acc
        af2.update(x, -af2.output_gain * residual * d_acc / f_ref ** 2)
        estimates.append(m_est)
    assert estimates[0] == 50.0
    assert abs(np.mean(estimates[-1000:]) - m_true) < 0.05 * m_true


@pytest.mark.parametrize("backend", BACKENDS)
def test_af_projection_keeps_outputs_in_range_and_widths_floored(backend):
    af = AdaptiveFuzzy([1.0, 1.0], (0.0, 100.0), learning_rate=50.0, sigma_min=0.05,
                       backend=backend)
    rng = np.random.default_rng(8)
    for x in rng.uniform(-1.5, 1.5, (500, 2)):
        y = af.learn(tuple(x), 1e4 * rng.choice([-1.0, 1.0]))
        assert 0.0 <= y <= 100.0
    p = af.parameters()
    assert np.all(np.abs(p["ybar"]) <= 1.0) and np.all(p["sigma"] >= 0.05)
    assert all(np.all(np.isfinite(v)) for v in p.values())


@pytest.mark.parametrize("backend", BACKENDS)
def test_af_underflow_guard(backend):
    af = AdaptiveFuzzy([1.0, 1.0], (-1.0, 1.0), sigma0=0.05, sigma_min=0.05, backend=backend,
                       y_init=lambda c: np.clip(c[:, 0] + c[:, 1], -1, 1))
    p = af.parameters()
    af.set_parameters(xbar=p["xbar"] * 0.01)                  # all centres within 0.01 of 0
    y = af.evaluate((1.0, 1.0))                                 # every z^l < exp(-780) == 0.0
    assert y == pytest.approx(1.0, abs=1e-5)                    # rule (0.01, 0.01), ybar = 1
    af.update((1.0, 1.0), 0.5)
    assert all(np.all(np.isfinite(v)) for v in af.parameters().values())


@pytest.mark.parametrize("backend", BACKENDS)
def test_af_reset_restores_initial_state(backend):
    init = lambda c: 2000.0 * np.clip(c[:, 0] + c[:, 1], -1, 1)  # noqa: E731
    af = AdaptiveFuzzy([1.0, 1.0], (-2000.0, 2000.0), y_init=init, backend=backend)
    p0 = af.parameters()
    assert af.evaluate((1.0, 1.0)) > 1000.0 and af.evaluate((0.0, 0.0)) == pytest.approx(0.0, abs=1e-9)
    for k in range(50):
        af.update((0.1 * k % 1, -0.3), 0.2)
    af.reset()
    for key, v in af.parameters().items():
        assert np.array_equal(v, p0[key])


def test_af_auto_backend_and_shapes():
    small = AdaptiveFuzzy([1.0, 1.0], (0, 1), n_mf=3)
    big = AdaptiveFuzzy([1.0, 1.0, 1.0], (0, 1), n_mf=3)
    assert small.backend == "python" and small.n_rules == 9 <= afz.PYTHON_MAX_RULES
    assert big.backend == "numpy" and big.n_rules == 27 and big.n_inputs == 3
    assert big.parameters()["xbar"].shape == (27, 3)


@pytest.mark.parametrize("args, kwargs", [
    (([0.0, 1.0], (0, 1)), {}), (([1.0], (1, 1)), {}), (([1.0], (0, math.inf)), {}),
    (([1.0], (0, 1)), dict(n_mf=1)), (([1.0, 1.0], (0, 1)), dict(n_mf=(3,))),
    (([1.0], (0, 1)), dict(sigma_min=0.0)), (([1.0], (0, 1)), dict(sigma0=0.01)),
    (([1.0], (0, 1)), dict(learning_rate=-0.1)), (([1.0], (0, 1)), dict(learning_rate=(1, 2))),
    (([1.0], (0, 1)), dict(y_init=2.0)), (([1.0], (0, 1)), dict(y_init=[0.5, 0.5])),
    (([1.0], (0, 1)), dict(backend="cuda")),
])
def test_af_rejects_bad_parameters(args, kwargs):
    with pytest.raises(ValueError):
        AdaptiveFuzzy(*args, **kwargs)


def test_af_rejects_non_finite_signals():
    af = AdaptiveFuzzy([1.0, 1.0], (0, 1))
    with pytest.raises(ValueError):
        af.update((0.1, 0.2), math.nan)
    with pytest.raises(ValueError):
        af.evaluate((math.inf, 0.0))
    with pytest.raises(ValueError):
        af.evaluate((0.1,))
