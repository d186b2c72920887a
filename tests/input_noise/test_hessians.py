"""Exact input Hessians of regressors against finite differences; noise validation."""

import numpy as np
import pytest
from sklearn.compose import TransformedTargetRegressor
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process import kernels as K
from sklearn.linear_model import Ridge
from sklearn.neural_network import MLPRegressor
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import MinMaxScaler, StandardScaler

from npml.gaussian_process import SparseOnlineGPRegressor
from npml.input_noise import NIGPRegressor, check_input_noise, model_hessian


def _fd_hessian(model, X, h=2e-4):
    d = X.shape[1]
    f = lambda Z: np.asarray(model.predict(Z)).reshape(len(Z), -1)  # noqa: E731
    H = np.zeros((X.shape[0], d, d, f(X[:1]).shape[1]))
    for a in range(d):
        for b in range(d):
            ea, eb = np.eye(d)[a] * h, np.eye(d)[b] * h
            H[:, a, b] = (f(X + ea + eb) - f(X + ea - eb) - f(X - ea + eb) + f(X - ea - eb)) / (
                4 * h * h
            )
    return H


def _data(rng, n=80, d=2, n_out=1):
    X = rng.uniform(-2, 2, size=(n, d))
    Y = np.stack([np.sin(X[:, 0] * (t + 1)) + X[:, -1] ** 2 for t in range(n_out)], axis=1)
    Y += 0.05 * rng.standard_normal(Y.shape)  # noise keeps the GP fits well conditioned
    return X, (Y[:, 0] if n_out == 1 else Y)


def _mlp(activation, layers=(12, 8)):
    return MLPRegressor(
        hidden_layer_sizes=layers,
        activation=activation,
        solver="lbfgs",
        max_iter=300,
        random_state=0,
    )


MODELS = {
    "gpr": lambda: GaussianProcessRegressor(K.RBF([1.0, 0.7]), normalize_y=True, optimizer=None),
    "sogp": lambda: SparseOnlineGPRegressor(K.Matern([1.0, 1.3], nu=2.5), capacity=30),
    # Fixed kernel: learned free, this smooth data drives the amplitude to ~1e3 and the
    # length scales past the data range, where finite differences lose all accuracy.
    "nigp": lambda: NIGPRegressor(
        K.ConstantKernel(1.0, "fixed") * K.RBF([1.5, 1.5], "fixed"), n_iter=1, random_state=0
    ),
    "mlp-tanh": lambda: _mlp("tanh"),
    "mlp-logistic-deep": lambda: _mlp("logistic", (6, 5, 4)),
    "mlp-identity": lambda: _mlp("identity"),
    "pipeline": lambda: make_pipeline(StandardScaler(), StandardScaler(), _mlp("tanh")),
    "ttr": lambda: TransformedTargetRegressor(
        make_pipeline(StandardScaler(), _mlp("tanh")), transformer=StandardScaler()
    ),
}


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@pytest.mark.parametrize("name", sorted(MODELS))
def test_model_hessian_matches_finite_differences(rng, name):
    X, y = _data(rng)
    model = MODELS[name]().fit(X * 1.5 + 0.5, y * 2 + 1)  # exercises the chain rule
    Xt = rng.uniform(-2, 2, size=(6, 2)) * 1.5 + 0.5
    H = model_hessian(model, Xt)
    assert H.shape == (6, 2, 2, 1)
    np.testing.assert_allclose(H, _fd_hessian(model, Xt), rtol=2e-4, atol=2e-5)


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
def test_multi_output_mlp_hessian(rng):
    X, Y = _data(rng, n_out=3)
    model = _mlp("tanh").fit(X, Y)
    Xt = rng.uniform(-2, 2, size=(4, 2))
    np.testing.assert_allclose(
        model_hessian(model, Xt), _fd_hessian(model, Xt), rtol=2e-4, atol=2e-5
    )


def test_unsupported_models_are_refused_with_the_reason(rng):
    X, y = _data(rng)
    with pytest.raises(ValueError, match="zero almost everywhere"):
        model_hessian(MLPRegressor(hidden_layer_sizes=(4,), max_iter=50).fit(X, y), X)
    with pytest.raises(ValueError, match="Ridge"):
        model_hessian(Ridge().fit(X, y), X)
    with pytest.raises(ValueError, match="StandardScaler"):
        model_hessian(make_pipeline(MinMaxScaler(), Ridge()).fit(X, y), X)


def test_check_input_noise_forms_and_errors():
    np.testing.assert_array_equal(check_input_noise(0.5, 3), 0.25 * np.eye(3))
    np.testing.assert_array_equal(check_input_noise([1.0, 2.0], 2), np.diag([1.0, 4.0]))
    S = np.array([[2.0, 0.5], [0.5, 1.0]])
    np.testing.assert_array_equal(check_input_noise(S, 2), S)
    for bad, msg in [
        (-0.1, ">= 0"),
        ([1.0, -1.0], ">= 0"),
        ([1.0, 2.0, 3.0], "3 standard deviations"),
        (np.array([[1.0, 0.2], [0.0, 1.0]]), "symmetric"),
        (np.array([[1.0, 2.0], [2.0, 1.0]]), "positive semi-definite"),
        (np.eye(3), "shape"),
        (np.nan, "NaN"),
    ]:
        with pytest.raises(ValueError, match=msg):
            check_input_noise(bad, 2)
