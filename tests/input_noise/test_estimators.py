"""HessianCorrectedRegressor, SIMEXRegressor and NIGPRegressor against their oracles."""

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process import kernels as K
from sklearn.neural_network import MLPRegressor
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from npml.gaussian_process import SparseOnlineGPRegressor, predict_hessian
from npml.input_noise import (
    HessianCorrectedRegressor,
    NIGPRegressor,
    SIMEXRegressor,
    extrapolate,
)


def _noisy_sinc(seed, n=200, sd=0.7, out_sd=0.05):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-4, 4, n)
    X = (x + sd * rng.standard_normal(n))[:, None]
    y = np.sinc(x / np.pi) + out_sd * rng.standard_normal(n)
    return X, y


GRID = np.linspace(-3.5, 3.5, 200)[:, None]
TRUTH = np.sinc(GRID[:, 0] / np.pi)


def _rmse(model):
    return float(np.sqrt(np.mean((model.predict(GRID) - TRUTH) ** 2)))


def _gp():
    return GaussianProcessRegressor(
        K.ConstantKernel(1.0) * K.RBF(1.0) + K.WhiteKernel(0.1), normalize_y=True, random_state=0
    )


# ------------------------------------------------------------------- Hessian correction
def test_correction_is_half_trace_of_sigma_times_hessian(rng):
    X = rng.uniform(-2, 2, size=(60, 2))
    y = np.sin(X[:, 0]) * np.cos(X[:, 1]) + 0.05 * rng.standard_normal(60)
    S = np.array([[0.09, 0.02], [0.02, 0.04]])
    base = GaussianProcessRegressor(K.RBF([1.0, 1.2]), alpha=1e-2, optimizer=None)
    model = HessianCorrectedRegressor(base, input_noise=S).fit(X, y)
    Xt = rng.uniform(-2, 2, size=(9, 2))
    H = predict_hessian(model.estimator_, Xt)
    expected = model.estimator_.predict(Xt) - 0.5 * np.einsum("ab,nab->n", S, H)
    np.testing.assert_allclose(model.predict(Xt), expected, rtol=1e-12)
    # A per-feature vector is a diagonal covariance.
    diag = HessianCorrectedRegressor(base, input_noise=[0.3, 0.2]).fit(X, y)
    np.testing.assert_allclose(
        diag.correction(Xt), 0.5 * (0.09 * H[:, 0, 0] + 0.04 * H[:, 1, 1]), rtol=1e-12
    )


@pytest.mark.parametrize(
    "base",
    [
        GaussianProcessRegressor(K.RBF(1.0), alpha=1e-2, optimizer=None),
        SparseOnlineGPRegressor(K.RBF(1.0), capacity=30),
        MLPRegressor(
            hidden_layer_sizes=(10,),
            activation="tanh",
            solver="lbfgs",
            max_iter=200,
            random_state=0,
        ),
    ],
    ids=lambda b: type(b).__name__,
)
def test_zero_noise_reduces_to_the_base_model(base):
    X, y = _noisy_sinc(0, n=80)
    model = HessianCorrectedRegressor(base, input_noise=0.0).fit(X, y)
    np.testing.assert_array_equal(model.predict(GRID), model.estimator_.predict(GRID))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gp_plus_hessian_beats_gp_under_strong_input_noise(seed):
    X, y = _noisy_sinc(seed)
    plain = _gp().fit(X, y)
    corrected = HessianCorrectedRegressor(_gp(), input_noise=0.7).fit(X, y)
    assert _rmse(corrected) < _rmse(plain)


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
def test_nn_plus_hessian_beats_nn_under_strong_input_noise():
    wins = 0
    for seed in range(3):
        X, y = _noisy_sinc(seed)
        nn = make_pipeline(
            StandardScaler(),
            MLPRegressor(
                hidden_layer_sizes=(20, 20),
                activation="tanh",
                solver="lbfgs",
                alpha=1.0,
                max_iter=2000,
                random_state=seed,
            ),
        )
        plain = nn.fit(X, y)
        corrected = HessianCorrectedRegressor(nn, input_noise=0.7).fit(X, y)
        wins += _rmse(corrected) < _rmse(plain)
    assert wins >= 2


def test_return_std_and_errors(rng):
    X, y = _noisy_sinc(0, n=50)
    gp = HessianCorrectedRegressor(_gp(), input_noise=0.5).fit(X, y)
    mean, std = gp.predict(GRID[:5], return_std=True)
    np.testing.assert_allclose(mean, gp.predict(GRID[:5]))
    np.testing.assert_allclose(std, gp.estimator_.predict(GRID[:5], return_std=True)[1])
    nn = HessianCorrectedRegressor(
        MLPRegressor(hidden_layer_sizes=(5,), activation="tanh", max_iter=20), input_noise=0.5
    )
    with pytest.warns(Warning):
        nn.fit(X, y)
    with pytest.raises(ValueError, match="no standard deviation"):
        nn.predict(GRID[:2], return_std=True)
    with pytest.raises(ValueError, match="relu"):
        HessianCorrectedRegressor(MLPRegressor(), input_noise=0.5).fit(X, y)
    with pytest.raises(ValueError, match="2 standard deviations"):
        HessianCorrectedRegressor(input_noise=[0.1, 0.2]).fit(X, y)
    with pytest.raises(ValueError, match="positive semi-definite"):
        HessianCorrectedRegressor(input_noise=[[-1.0]]).fit(X, y)


# ------------------------------------------------------------------------------ SIMEX
def test_extrapolants_recover_their_own_families():
    lam = np.array([0.0, 0.5, 1.0, 2.0, 3.0])
    a, b, c = np.array([1.0, -2.0]), np.array([0.5, 0.1]), np.array([0.2, -0.3])
    quad = a + b * lam[:, None] + c * lam[:, None] ** 2
    np.testing.assert_allclose(extrapolate(lam, quad, "quadratic"), a - b + c)
    np.testing.assert_allclose(extrapolate(lam, a + b * lam[:, None], "linear"), a - b)
    cc = 4.0
    rational = a + b / (cc + lam[:, None])
    np.testing.assert_allclose(
        extrapolate(lam, rational, "rational"), a + b / (cc - 1.0), rtol=1e-3
    )


def test_simex_with_zero_noise_reduces_to_the_base_model():
    X, y = _noisy_sinc(0, n=60)
    base = GaussianProcessRegressor(K.RBF(1.0), alpha=1e-2, optimizer=None)
    model = SIMEXRegressor(base, input_noise=0.0, n_replicates=2, random_state=0).fit(X, y)
    np.testing.assert_allclose(model.predict(GRID), base.fit(X, y).predict(GRID), atol=1e-10)


def test_simex_curves_degrade_with_lambda_and_extrapolation_helps():
    X, y = _noisy_sinc(0, n=250, sd=np.sqrt(0.8))  # Figure 8: input-noise variance 0.8
    model = SIMEXRegressor(
        input_noise=np.sqrt(0.8), lambdas=[0.5, 1, 1.5, 2, 2.5], n_replicates=4, random_state=0
    ).fit(X, y)
    curves = model.predict_curves(GRID)
    assert curves.shape == (6, 200)
    np.testing.assert_array_equal(model.lambdas_, [0, 0.5, 1, 1.5, 2, 2.5])
    # More noise flattens the peak at 0: phi_lambda(0) decreases with lambda.
    peak = curves[:, 100]
    assert np.all(np.diff(peak) < 0)
    plain = _gp().fit(X, y)
    assert _rmse(model) < _rmse(plain)
    mean, std = model.predict(GRID[:10], return_std=True)
    assert np.all(std >= 0) and mean.shape == std.shape == (10,)


@pytest.mark.parametrize(
    ("lambdas", "message"),
    [([], "empty"), ([1.0, -1.0], "-1"), ([-0.5, 1.0], ">= 0"), ([1.0], "at least 3")],
)
def test_simex_refuses_bad_lambda_grids(lambdas, message):
    X, y = _noisy_sinc(0, n=20)
    with pytest.raises(ValueError, match=message):
        SIMEXRegressor(input_noise=0.5, lambdas=lambdas).fit(X, y)


# ------------------------------------------------------------------------------- NIGP
def test_nigp_gradient_of_the_marginal_likelihood_matches_finite_differences(rng):
    X = rng.uniform(-2, 2, size=(25, 2))
    y = np.sin(X[:, 0]) + 0.1 * rng.standard_normal(25)
    kernel = K.ConstantKernel(1.3) * K.RBF([0.9, 1.4])
    slopes2 = rng.uniform(0, 1, size=(25, 2))
    theta = np.concatenate([kernel.theta, [np.log(0.05)], np.log([0.1, 0.02])])
    _f, g = NIGPRegressor._nll(theta, kernel, X, y, slopes2)
    h = 1e-6
    fd = [
        (
            NIGPRegressor._nll(theta + h * e, kernel, X, y, slopes2)[0]
            - NIGPRegressor._nll(theta - h * e, kernel, X, y, slopes2)[0]
        )
        / (2 * h)
        for e in np.eye(len(theta))
    ]
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-7)


def test_nigp_learns_the_input_noise_and_reduces_to_a_gp_without_it(rng):
    X, y = _noisy_sinc(0, n=250, sd=0.6)
    nigp = NIGPRegressor(random_state=0).fit(X, y)
    assert 0.36 / 3 < nigp.input_noise_variance_[0] < 0.36 * 3
    # Clean inputs: the learned input noise is negligible and NIGP is the standard GP.
    rng2 = np.random.default_rng(5)
    x = rng2.uniform(-4, 4, 150)[:, None]
    yc = np.sinc(x[:, 0] / np.pi) + 0.05 * rng2.standard_normal(150)
    clean = NIGPRegressor(random_state=0).fit(x, yc)
    gp = GaussianProcessRegressor(
        K.ConstantKernel(1.0) * K.RBF(1.0) + K.WhiteKernel(0.1), random_state=0
    ).fit(x, (yc - yc.mean()) / yc.std())
    gp_pred = gp.predict(GRID) * yc.std() + yc.mean()
    assert clean.input_noise_variance_[0] < 0.01
    np.testing.assert_allclose(clean.predict(GRID), gp_pred, atol=0.02)


def test_simex_reuses_gp_hyperparameters_inside_a_pipeline():
    X, y = _noisy_sinc(1, n=60)
    model = SIMEXRegressor(
        make_pipeline(StandardScaler(), _gp()), input_noise=0.5, n_replicates=2, random_state=0
    ).fit(X, y)
    k0 = model.models_[0][0][-1].kernel_
    for row in model.models_[1:]:
        for m in row:
            assert m[-1].kernel_ == k0  # learned once at lambda = 0, then fixed
    mean, std = model.predict(GRID[:4], return_std=True)
    assert np.all(np.isfinite(mean)) and np.all(std >= 0)
