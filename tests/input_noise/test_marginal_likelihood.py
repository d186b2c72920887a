"""The fast GP marginal likelihood against scikit-learn's, finite differences and its fit."""

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process import kernels as K

from npml.gaussian_process import predict_gradient
from npml.input_noise import fit_gp_hyperparameters
from npml.input_noise._marginal_likelihood import (
    KernelGram,
    negative_log_marginal_likelihood,
    posterior_mean_slopes,
)

KERNELS = {
    "const*rbf-ard": (K.ConstantKernel(2.0) * K.RBF([1.0, 0.5, 2.0]), True),
    "rbf-iso": (K.RBF(1.3), True),
    "matern0.5-ard*const": (K.Matern([1.0, 2.0, 0.7], nu=0.5) * K.ConstantKernel(0.3), True),
    "matern1.5-iso": (K.Matern(0.8, nu=1.5), True),
    "fixed-const*matern2.5": (K.ConstantKernel(1.0, "fixed") * K.Matern(1.0, nu=2.5), True),
    "const*fixed-rbf": (K.ConstantKernel(2.0) * K.RBF([1.0, 2.0, 3.0], "fixed"), True),
    "matern-inf": (K.ConstantKernel(1.5) * K.Matern([1.0, 1.5, 0.6], nu=np.inf), True),
    # Fallback (scikit-learn's eval_gradient):
    "rq+dot": (K.RationalQuadratic() + K.DotProduct(), False),
    "rbf*rbf": (K.RBF(1.0) * K.RBF([2.0, 1.0, 1.5]), False),
}


def _data(rng, n=50):
    X = rng.uniform(-2, 2, size=(n, 3)) + 5.0  # off-centre: the gradient identity must not cancel
    Y = np.c_[np.sin(X[:, 0]), np.cos(X[:, 1] * X[:, 2])] + 0.05 * rng.standard_normal((n, 2))
    return X, Y


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_objective_and_gradient_equal_scikit_learns(rng, name):
    kernel, fast = KERNELS[name]
    X, Y = _data(rng)
    gram = KernelGram(kernel, X)
    assert (gram.fast is not None) == fast
    for y in (Y[:, 0], Y):  # one target, and several sharing the kernel
        gp = GaussianProcessRegressor(kernel + K.WhiteKernel(0.3), optimizer=None).fit(X, y)
        theta = gp.kernel_.theta
        lml, grad = gp.log_marginal_likelihood(theta, eval_gradient=True)
        nll, ngrad = negative_log_marginal_likelihood(theta, gram, y, jitter=gp.alpha)
        assert nll == pytest.approx(-lml, rel=1e-12)
        np.testing.assert_allclose(ngrad, -grad, rtol=1e-9, atol=1e-10)


def test_input_noise_terms_match_finite_differences(rng):
    X, Y = _data(rng, n=30)
    kernel = K.ConstantKernel(1.3) * K.RBF([0.9, 1.4, 1.1])
    gram = KernelGram(kernel, X)
    slopes2 = rng.uniform(0, 1, size=(30, 3))
    theta = np.concatenate([kernel.theta, [np.log(0.05)], np.log([0.1, 0.02, 0.3])])

    def f(t):
        return negative_log_marginal_likelihood(t, gram, Y[:, 0], slopes2=slopes2)

    _, g = f(theta)
    h = 1e-6
    fd = [(f(theta + h * e)[0] - f(theta - h * e)[0]) / (2 * h) for e in np.eye(len(theta))]
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-7)


def test_a_matrix_that_is_not_positive_definite_gives_infinity(rng):
    X = np.repeat(rng.uniform(size=(5, 3)), 2, axis=0)  # duplicated rows
    gram = KernelGram(K.RBF(1.0), X)
    nll, grad = negative_log_marginal_likelihood(np.array([0.0, np.log(1e-300)]), gram, X[:, 0])
    assert nll == np.inf and np.all(grad == 0)


@pytest.mark.parametrize("name", ["const*rbf-ard", "matern1.5-iso", "rq+dot"])
def test_slopes_equal_the_posterior_gradient(rng, name):
    kernel, _ = KERNELS[name]
    X, Y = _data(rng)
    gp = GaussianProcessRegressor(kernel, alpha=0.1, optimizer=None).fit(X, Y[:, 0])
    np.testing.assert_allclose(
        posterior_mean_slopes(kernel, X, gp.alpha_),
        predict_gradient(gp, X),
        rtol=1e-9,
        atol=1e-10,
    )


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fit_reaches_scikit_learns_optimum(seed):
    rng = np.random.default_rng(seed)
    n, d = 120, 3
    X = rng.uniform(-2, 2, size=(n, d))
    y = np.sin(2 * X[:, 0]) * np.cos(X[:, 1]) + 0.3 * X[:, 2] + 0.1 * rng.standard_normal(n)
    y = 40 + 7 * y
    kernel = K.ConstantKernel(1.0) * K.RBF(np.ones(d))
    ref = GaussianProcessRegressor(
        kernel + K.WhiteKernel(0.1, noise_level_bounds=(1e-6, 10.0)), normalize_y=True
    ).fit(X, y)
    got = fit_gp_hyperparameters(kernel, X, y, noise_level_bounds=(1e-6, 10.0))
    assert got.log_marginal_likelihood == pytest.approx(
        ref.log_marginal_likelihood_value_, abs=1e-6
    )
    np.testing.assert_allclose(got.kernel.theta, ref.kernel_.theta, atol=1e-3)
    gp = GaussianProcessRegressor(got.kernel, normalize_y=True, optimizer=None).fit(X, y)
    Xt = rng.uniform(-2, 2, size=(50, d))
    np.testing.assert_allclose(gp.predict(Xt), ref.predict(Xt), rtol=1e-5)


def test_fit_with_restarts_is_no_worse_and_validates(rng):
    X, Y = _data(rng)
    kernel = K.ConstantKernel(1.0) * K.RBF([1.0, 1.0, 1.0])
    one = fit_gp_hyperparameters(kernel, X, Y)
    more = fit_gp_hyperparameters(kernel, X, Y, n_restarts=2, random_state=0)
    assert more.log_marginal_likelihood >= one.log_marginal_likelihood - 1e-9
    with pytest.raises(ValueError, match="rows"):
        fit_gp_hyperparameters(kernel, X, Y[:-1])
    with pytest.raises(ValueError, match="outside noise_level_bounds"):
        fit_gp_hyperparameters(kernel, X, Y, noise_level=100.0)
    with pytest.raises(ValueError, match="X contains NaN"):
        fit_gp_hyperparameters(kernel, np.full_like(X, np.nan), Y)
