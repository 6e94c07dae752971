"""Intelligent components: MLP (Jacobian, back-propagation, files), on-line LM, PSO.

References are independent of the code under test: central finite differences for
the Jacobian and gradient, a dense numpy solve for the Sherman–Morrison LM step,
known minima for PSO.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from afc_mujoco.intelligent import (
    MLP, BackProp, Normaliser, OnlineLM, batch_loss, bipolar_sigmoid, dense_lm_step, minimise,
    sherman_morrison_step, train_bp, woodbury_step,
)

# --------------------------------------------------------------------------- networks under test

# (sizes, input range, output range): the seed's 1-3-1 (ch. 7 NN1: body acc [m/s²] →
# estimated mass [kg]), 2-3-1 (ch. 2 FN-AFC), 3-3-2 (ch. 4 identification), a wider one.
NETS = [
    ((1, 3, 1), ([-20.0], [20.0]), ([0.0], [400.0])),
    ((2, 3, 1), ([-0.1, -2.0], [0.1, 2.0]), ([0.0], [300.0])),
    ((3, 3, 2), ([-0.05, -10.0, -0.08], [0.05, 10.0, 0.08]), ([-10.0, -0.08], [10.0, 0.08])),
    ((2, 6, 3), ([-1.0, 0.0], [1.0, 5.0]), ([-1.0, -2.0, 0.0], [1.0, 2.0, 1.0])),
]


def make_net(sizes, in_rng, out_rng, seed=0):
    return MLP(sizes, np.random.default_rng(seed), in_norm=Normaliser(*in_rng), out_norm=Normaliser(*out_rng))


def sample_inputs(net, n, seed=1):
    rng = np.random.default_rng(seed)
    return net.in_norm.from_unit(rng.uniform(-1.2, 1.2, (n, net.n_in)))


def test_bipolar_sigmoid_is_tanh_half():
    a = np.linspace(-30.0, 30.0, 601)
    np.testing.assert_allclose(bipolar_sigmoid(a), 2.0 / (1.0 + np.exp(-a)) - 1.0, rtol=0, atol=1e-15)


def test_normaliser_maps_range_onto_unit_interval():
    n = Normaliser([0.0, -5.0], [100.0, 5.0])
    np.testing.assert_allclose(n.to_unit([[0.0, -5.0], [100.0, 5.0], [50.0, 0.0]]),
                               [[-1, -1], [1, 1], [0, 0]], atol=1e-15)
    x = np.array([[12.5, 3.1]])
    np.testing.assert_allclose(n.from_unit(n.to_unit(x)), x, rtol=1e-15)
    with pytest.raises(ValueError, match="hi > lo"):
        Normaliser([1.0], [1.0])


@pytest.mark.parametrize("sizes,in_rng,out_rng", NETS)
@pytest.mark.parametrize("unit", [False, True])
def test_jacobian_matches_central_differences(sizes, in_rng, out_rng, unit):
    net = make_net(sizes, in_rng, out_rng)
    w0 = net.w.copy()
    h = 1e-6
    for x in sample_inputs(net, 4):
        J = net.jacobian(x, unit=unit)
        assert J.shape == (net.n_out, net.n_weights)
        J_fd = np.empty_like(J)
        for k in range(net.n_weights):
            wp, wm = w0.copy(), w0.copy()
            wp[k] += h
            wm[k] -= h
            net.w = wp
            yp = net.forward(x, unit=unit)
            net.w = wm
            ym = net.forward(x, unit=unit)
            J_fd[:, k] = (yp - ym) / (2 * h)
        net.w = w0
        assert np.linalg.norm(J - J_fd) <= 1e-6 * np.linalg.norm(J)


@pytest.mark.parametrize("sizes,in_rng,out_rng", NETS)
def test_batch_jacobian_and_sample_forward_agree_with_single_sample(sizes, in_rng, out_rng):
    net = make_net(sizes, in_rng, out_rng)
    X = sample_inputs(net, 5)
    JB, YB = net.jacobian(X), net.forward(X)
    for i, x in enumerate(X):
        np.testing.assert_allclose(JB[i], net.jacobian(x), rtol=1e-13, atol=1e-13 * np.abs(JB).max())
        np.testing.assert_allclose(net.forward_sample(x), YB[i], rtol=1e-13, atol=1e-12 * np.abs(YB).max())


@pytest.mark.parametrize("sizes,in_rng,out_rng", NETS)
def test_backprop_gradient_matches_central_differences(sizes, in_rng, out_rng):
    net = make_net(sizes, in_rng, out_rng)
    X = sample_inputs(net, 20)
    Y = net.out_norm.from_unit(np.random.default_rng(5).uniform(-1, 1, (20, net.n_out)))
    E, g = net.loss_and_gradient(X, Y)
    assert E == pytest.approx(net.loss(X, Y), rel=1e-14)
    w0, h = net.w.copy(), 1e-6
    g_fd = np.empty_like(g)
    for k in range(net.n_weights):
        wp, wm = w0.copy(), w0.copy()
        wp[k] += h
        wm[k] -= h
        net.w = wp
        ep = net.loss(X, Y)
        net.w = wm
        g_fd[k] = (ep - net.loss(X, Y)) / (2 * h)
    net.w = w0
    assert np.linalg.norm(g - g_fd) <= 1e-6 * np.linalg.norm(g)


def _toy_regression(n=200, seed=3):
    """y = 0.6 sin(2 x1) + 0.4 x2² - 0.2 on [-1, 1]² (a smooth 2-input map)."""
    X = np.random.default_rng(seed).uniform(-1.0, 1.0, (n, 2))
    return X, 0.6 * np.sin(2.0 * X[:, 0:1]) + 0.4 * X[:, 1:2] ** 2 - 0.2


def test_backprop_with_momentum_reduces_loss_full_batch():
    X, Y = _toy_regression()
    net = MLP((2, 5, 1), np.random.default_rng(0))
    E0 = net.loss(X, Y)
    hist = train_bp(net, X, Y, epochs=400, lr=0.2, momentum=0.9)
    assert hist[-1] < 0.05 * E0
    assert hist[-1] <= hist[len(hist) // 2]


def test_backprop_per_sample_reduces_loss_and_is_deterministic():
    X, Y = _toy_regression()
    nets = [MLP((2, 5, 1), np.random.default_rng(0)) for _ in range(2)]
    hists = [train_bp(n, X, Y, epochs=30, lr=0.05, momentum=0.5, batch_size=1,
                      rng=np.random.default_rng(7)) for n in nets]
    E0 = MLP((2, 5, 1), np.random.default_rng(0)).loss(X, Y)
    assert hists[0][-1] < 0.1 * E0
    np.testing.assert_array_equal(hists[0], hists[1])
    np.testing.assert_array_equal(nets[0].w, nets[1].w)


def test_backprop_step_descends_with_corrected_sign():
    X, Y = _toy_regression(20)
    net = MLP((2, 3, 1), np.random.default_rng(2))
    opt = BackProp(net, lr=0.01, momentum=0.0)
    E0 = opt.step_batch(X, Y)
    assert net.loss(X, Y) < E0


def test_save_load_round_trip_is_bit_exact(tmp_path):
    net = make_net(*NETS[2], seed=11)
    train_bp(net, sample_inputs(net, 30), np.zeros((30, 2)), epochs=3, lr=0.1)   # non-round weights
    path = net.save(tmp_path / "nn.json", meta={"command": "test", "seed": 11})
    back = MLP.load(path)
    assert back.sizes == net.sizes
    np.testing.assert_array_equal(back.w, net.w)
    assert back.in_norm == net.in_norm and back.out_norm == net.out_norm
    X = sample_inputs(net, 7)
    np.testing.assert_array_equal(back.forward(X), net.forward(X))
    doc = json.loads(path.read_text())
    assert doc["meta"] == {"command": "test", "seed": 11}
    assert not (tmp_path / "nn.json.tmp").exists()


def test_load_rejects_a_foreign_file(tmp_path):
    p = tmp_path / "x.json"
    p.write_text(json.dumps({"format": "other"}))
    with pytest.raises(ValueError, match="x.json"):
        MLP.load(p)


def test_mlp_needs_a_generator_or_weights():
    with pytest.raises(ValueError, match="rng"):
        MLP((1, 3, 1))
    with pytest.raises(ValueError, match="sizes"):
        MLP((1, 3), np.random.default_rng(0))
    net = MLP((1, 3, 1), weights=np.arange(10.0))
    np.testing.assert_array_equal(net.W2, [[6.0, 7.0, 8.0]])


def test_batch_loss_matches_loss_per_particle():
    X, Y = _toy_regression(50)
    net = MLP((2, 3, 1), np.random.default_rng(0))
    W = np.random.default_rng(1).normal(size=(6, net.n_weights))
    W[5, 0] = 1e300                                   # overflow → +inf, not NaN
    L = batch_loss(net, W, X, Y)
    for p in range(5):
        assert L[p] == pytest.approx(MLP((2, 3, 1), weights=W[p]).loss(X, Y), rel=1e-12)
    assert np.all(np.isfinite(L[:5]))


# --------------------------------------------------------------------------- Levenberg–Marquardt

LM_CASES = [  # (n weights, mu, seed)
    (1, 1e-2, 0), (4, 1.0, 1), (10, 0.01, 2), (10, 100.0, 3), (20, 0.5, 4), (7, 1e3, 5),
]


@pytest.mark.parametrize("n,mu,seed", LM_CASES)
def test_sherman_morrison_equals_dense_solve_table(n, mu, seed):
    rng = np.random.default_rng(seed)
    J, e = rng.normal(size=n), float(rng.normal())
    dense = dense_lm_step(J[None, :], [e], mu)
    sm = sherman_morrison_step(J, e, mu)
    assert np.linalg.norm(sm - dense) <= 1e-10 * np.linalg.norm(dense)
    # the seed's eq. 17 bracket form, written out literally with Jᵀ and J Jᵀ
    literal = (np.eye(n) - np.outer(J, J) / (mu + J @ J)) @ J * e / mu
    assert np.linalg.norm(sm - literal) <= 1e-10 * np.linalg.norm(dense)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 12), mu_exp=st.floats(-2.0, 2.0), e=st.floats(-10.0, 10.0),
       seed=st.integers(0, 2**31 - 1))
def test_sherman_morrison_equals_dense_solve_property(n, mu_exp, e, seed):
    J = np.random.default_rng(seed).uniform(-3.0, 3.0, n)
    mu = 10.0 ** mu_exp
    dense = dense_lm_step(J[None, :], [e], mu)
    sm = sherman_morrison_step(J, e, mu)
    assert np.linalg.norm(sm - dense) <= 1e-10 * max(np.linalg.norm(dense), 1e-300)


def test_woodbury_equals_dense_for_several_outputs():
    rng = np.random.default_rng(9)
    J, e = rng.normal(size=(3, 10)), rng.normal(size=3)
    d = dense_lm_step(J, e, 0.3)
    assert np.linalg.norm(woodbury_step(J, e, 0.3) - d) <= 1e-10 * np.linalg.norm(d)


def target_map(x):
    return 0.5 * x + 0.3 * np.tanh(3.0 * x)


def test_online_lm_learns_a_static_map_from_a_stream():
    rng = np.random.default_rng(4)
    net = MLP((1, 3, 1), rng)
    lm = OnlineLM(net, mu0=1.0)
    grid = np.linspace(-1.0, 1.0, 201)

    def rms():
        return math.sqrt(np.mean((net.forward(grid[:, None])[:, 0] - target_map(grid)) ** 2))

    e0 = rms()
    for x in rng.uniform(-1.0, 1.0, 6000):
        lm.step(float(x), float(target_map(x)))
    assert rms() < 0.1 * e0
    assert lm.n_updates == 6000


def test_online_lm_step_descends_and_returns_output_before():
    net = MLP((1, 3, 1), np.random.default_rng(0), out_norm=Normaliser(0.0, 200.0))
    lm = OnlineLM(net, mu0=1.0)
    y0 = float(net.forward([0.3])[0])
    y_before = lm.step(0.3, y0 + 10.0)
    assert y_before == pytest.approx(y0, rel=1e-13)
    y1 = float(net.forward([0.3])[0])
    assert y0 < y1 < y0 + 10.0 + 1e-9          # moved towards the target, not past it
    assert lm.last_error == pytest.approx(10.0, rel=1e-12)


def test_online_lm_matches_sherman_morrison_of_the_analytic_jacobian():
    net = make_net(*NETS[1], seed=3)
    lm = OnlineLM(net, mu0=0.7, mu_min=1e-3, error_smoothing=0.0, max_step=1e9)
    x, yt = np.array([0.02, -1.1]), 123.0
    w0, J = net.w.copy(), net.jacobian(x, unit=True)[0]
    e_unit = (yt - net.forward(x)[0]) / net.out_norm.half[0]
    lm.step(x, yt)
    expected = w0 + sherman_morrison_step(J, e_unit, 0.7 * lm.mu_dec)   # first sample: error "fell"
    np.testing.assert_allclose(net.w, expected, rtol=1e-12, atol=1e-14)


def test_step_with_error_equals_step_with_implied_target():
    a = MLP((1, 3, 1), np.random.default_rng(1), out_norm=Normaliser(0.0, 400.0))
    b = a.copy()
    la, lb = OnlineLM(a), OnlineLM(b)
    for x, yt in [(0.1, 250.0), (-0.4, 30.0), (0.8, 310.0)]:
        y = float(b.forward([x])[0])
        la.step(x, yt)
        lb.step_with_error(x, yt - y)
    np.testing.assert_allclose(a.w, b.w, rtol=1e-12, atol=1e-14)


def test_mu_grows_with_the_error_and_falls_with_it():
    net = MLP((1, 3, 1), np.random.default_rng(0))
    lm = OnlineLM(net, mu0=1.0, mu_inc=3.0, mu_dec=0.5, error_smoothing=0.0)
    lm.step_with_error(0.0, 0.1)
    assert lm.mu == pytest.approx(0.5)     # first sample
    lm.step_with_error(0.0, 0.5)
    assert lm.mu == pytest.approx(1.5)     # error grew
    lm.step_with_error(0.0, 0.2)
    assert lm.mu == pytest.approx(0.75)    # error fell
    lm.reset()
    assert lm.mu == 1.0


def test_weight_step_is_limited():
    net = MLP((1, 3, 1), np.random.default_rng(0))
    lm = OnlineLM(net, mu0=0.01, mu_min=0.01, max_step=0.05)
    w0 = net.w.copy()
    lm.step_with_error(0.5, 1e6)
    assert np.linalg.norm(net.w - w0) == pytest.approx(0.05, rel=1e-12)
    with pytest.raises(ValueError, match="non-finite"):
        lm.step_with_error(0.5, float("nan"))


def test_online_lm_rejects_multi_output_networks():
    with pytest.raises(ValueError, match="single-output"):
        OnlineLM(MLP((1, 3, 2), np.random.default_rng(0)))


# --------------------------------------------------------------------------- PSO


def sphere(X):
    return np.sum(X * X, axis=1)


def rosenbrock(X):
    return np.sum(100.0 * (X[:, 1:] - X[:, :-1] ** 2) ** 2 + (1.0 - X[:, :-1]) ** 2, axis=1)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pso_sphere_5d_converges(seed):
    x, f, hist = minimise(sphere, 5, (-5.0, 5.0), 200, np.random.default_rng(seed))
    assert f < 1e-12 and np.abs(x).max() < 1e-6
    assert hist.shape == (201,) and np.all(np.diff(hist) <= 0.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pso_rosenbrock_2d_converges(seed):
    x, f, _ = minimise(rosenbrock, 2, [(-2.0, 2.0), (-1.0, 3.0)], 300, np.random.default_rng(seed))
    assert f < 1e-8
    np.testing.assert_allclose(x, [1.0, 1.0], atol=1e-4)


def test_pso_is_deterministic_and_seed_dependent():
    runs = [minimise(rosenbrock, 2, (-2.0, 2.0), 40, np.random.default_rng(s)) for s in (5, 5, 6)]
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][2], runs[1][2])
    assert not np.array_equal(runs[0][2], runs[2][2])


def test_pso_respects_bounds_handles_nan_and_stops_at_target():
    seen = []

    def f(X):
        seen.append(X.copy())
        out = np.sum((X - 3.0) ** 2, axis=1)        # optimum outside the box → on the bound
        out[0] = np.nan
        return out

    x, fx, hist = minimise(f, 3, (-1.0, 2.0), 50, np.random.default_rng(0))
    allx = np.concatenate(seen)
    assert allx.min() >= -1.0 and allx.max() <= 2.0
    np.testing.assert_allclose(x, [2.0, 2.0, 2.0], atol=1e-6)
    _, f2, h2 = minimise(sphere, 2, (-1.0, 1.0), 500, np.random.default_rng(0), target=1e-3)
    assert f2 <= 1e-3 and len(h2) < 501
    with pytest.raises(ValueError, match="bounds"):
        minimise(sphere, 2, (1.0, -1.0), 5, np.random.default_rng(0))


def test_pso_trains_an_mlp_through_batch_loss():
    X = np.linspace(-1.0, 1.0, 41)[:, None]
    Y = target_map(X)
    net = MLP((1, 3, 1), np.random.default_rng(0))
    E0 = net.loss(X, Y)
    w, f, _ = minimise(lambda W: batch_loss(net, W, X, Y), net.n_weights, (-4.0, 4.0), 150,
                       np.random.default_rng(1))
    net.w = w
    assert net.loss(X, Y) == pytest.approx(f, rel=1e-12)
    assert f < 0.1 * E0
