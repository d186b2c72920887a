"""predict_gradient / predict_hessian against finite differences of predict."""

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process import kernels as K
from sklearn.linear_model import Ridge

from npml.gaussian_process import SparseOnlineGPRegressor, predict_gradient, predict_hessian


def _fd_grad(model, X, h=1e-5):
    cols = []
    for a in range(X.shape[1]):
        e = np.zeros(X.shape[1])
        e[a] = h
        cols.append((model.predict(X + e) - model.predict(X - e)) / (2 * h))
    return np.stack(cols, axis=1)


def _fd_hess(model, X, h=1e-3):
    d = X.shape[1]
    rows = []
    for a in range(d):
        e = np.zeros(d)
        e[a] = h
        rows.append((predict_gradient(model, X + e) - predict_gradient(model, X - e)) / (2 * h))
    return np.stack(rows, axis=1)


def _data(rng, n=40, d=2, n_targets=None):
    X = rng.uniform(-2, 2, size=(n, d))
    f = np.sin(X[:, 0]) + 0.5 * X[:, 1] ** 2
    if n_targets:
        y = np.stack([f * (t + 1) + 3 * t for t in range(n_targets)], axis=1)
    else:
        y = 10 * f + 5
    return X, y


@pytest.mark.parametrize("normalize_y", [False, True])
@pytest.mark.parametrize("n_targets", [None, 3])
def test_sklearn_gpr_gradient_and_hessian(rng, normalize_y, n_targets):
    X, y = _data(rng, n_targets=n_targets)
    kernel = K.ConstantKernel(2.0) * K.RBF([0.8, 1.3]) + K.WhiteKernel(0.01)
    gp = GaussianProcessRegressor(kernel, normalize_y=normalize_y, optimizer=None).fit(X, y)
    Xt = rng.uniform(-2, 2, size=(7, 2))
    G = predict_gradient(gp, Xt)
    H = predict_hessian(gp, Xt)
    if n_targets:
        assert G.shape == (7, 2, 3) and H.shape == (7, 2, 2, 3)
    else:
        assert G.shape == (7, 2) and H.shape == (7, 2, 2)
    np.testing.assert_allclose(G, _fd_grad(gp, Xt), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(H, _fd_hess(gp, Xt), rtol=1e-4, atol=1e-5)


def test_sparse_online_gp_gradient_and_hessian(rng):
    X, y = _data(rng, n=200, n_targets=2)
    gp = SparseOnlineGPRegressor(K.Matern([1.0, 1.5], nu=2.5), alpha=0.05, capacity=30).fit(X, y)
    Xt = rng.uniform(-2, 2, size=(5, 2))
    np.testing.assert_allclose(predict_gradient(gp, Xt), _fd_grad(gp, Xt), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(predict_hessian(gp, Xt), _fd_hess(gp, Xt), rtol=1e-4, atol=1e-5)


def test_large_inputs_are_chunked_identically(rng, monkeypatch):
    import npml.gaussian_process._derivatives as mod

    X, y = _data(rng)
    gp = GaussianProcessRegressor(K.RBF(1.0), optimizer=None).fit(X, y)
    Xt = rng.uniform(-2, 2, size=(50, 2))
    full = predict_hessian(gp, Xt)
    monkeypatch.setattr(mod, "_BLOCK_ENTRIES", 1)
    np.testing.assert_array_equal(predict_hessian(gp, Xt), full)


def test_errors(rng):
    X, y = _data(rng)
    with pytest.raises(TypeError, match="kernel-expansion"):
        predict_gradient(Ridge().fit(X, y), X)
    gp = GaussianProcessRegressor(K.ExpSineSquared(3.0, 7.0), alpha=1e-1, optimizer=None).fit(X, y)
    with pytest.raises(ValueError, match="ExpSineSquared"):
        predict_gradient(gp, X)
    gp = GaussianProcessRegressor(K.RBF(), optimizer=None).fit(X, y)
    with pytest.raises(ValueError, match="3 features"):
        predict_hessian(gp, np.zeros((2, 3)))
    from sklearn.exceptions import NotFittedError

    with pytest.raises(NotFittedError):
        predict_gradient(SparseOnlineGPRegressor(), X)


@pytest.mark.parametrize(
    ("X", "message"),
    [
        (np.array([[np.nan, 0.0]]), "X contains NaN or infinity"),
        (np.array([[np.inf, 0.0]]), "X contains NaN or infinity"),
        (np.zeros(2), "X must be 2-D"),
        ([["a", "b"]], "X must be an array of numbers"),
    ],
)
def test_bad_prediction_input_is_a_value_error_naming_x(rng, X, message):
    Xt, y = _data(rng)
    gp = GaussianProcessRegressor(K.RBF(), optimizer=None).fit(Xt[:, :2], y)
    for f in (predict_gradient, predict_hessian):
        with pytest.raises(ValueError, match=message):
            f(gp, X)
