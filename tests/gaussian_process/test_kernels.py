"""Input derivatives of kernels against finite differences and scikit-learn's values."""

import numpy as np
import pytest
from sklearn.gaussian_process import kernels as K

from npml.gaussian_process import check_supported_kernel, kernel_derivatives
from npml.gaussian_process._kernels import make_kernel_diag, make_kernel_vector

D = 3
KERNELS = [
    K.RBF(0.9),
    K.RBF([0.7, 1.3, 2.0]),
    K.Matern(1.1, nu=0.5),
    K.Matern([0.8, 1.2, 1.5], nu=1.5),
    K.Matern(1.3, nu=2.5),
    K.Matern(0.9, nu=np.inf),
    K.RationalQuadratic(length_scale=1.2, alpha=0.7),
    K.DotProduct(sigma_0=0.5),
    K.ConstantKernel(2.0),
    K.WhiteKernel(0.3),
    K.ConstantKernel(1.7) * K.RBF([1.0, 0.5, 2.0]),
    K.RBF(1.0) + K.DotProduct(0.2),
    K.Matern(1.0, nu=2.5) * K.RationalQuadratic(1.5, alpha=2.0) + K.WhiteKernel(0.1),
    K.Exponentiation(K.RationalQuadratic(1.0, alpha=1.5), 2.0),
    K.DotProduct(0.1) ** 2,
]


def _fd_grad(kernel, X, Y, h=1e-6):
    G = np.zeros((X.shape[0], Y.shape[0], X.shape[1]))
    for a in range(X.shape[1]):
        e = np.zeros(X.shape[1])
        e[a] = h
        G[:, :, a] = (kernel(X + e, Y) - kernel(X - e, Y)) / (2 * h)
    return G


def _fd_hess(kernel, X, Y, h=1e-4):
    d = X.shape[1]
    H = np.zeros((X.shape[0], Y.shape[0], d, d))
    for a in range(d):
        for b in range(d):
            ea = np.zeros(d)
            eb = np.zeros(d)
            ea[a] = h
            eb[b] = h
            H[:, :, a, b] = (
                kernel(X + ea + eb, Y)
                - kernel(X + ea - eb, Y)
                - kernel(X - ea + eb, Y)
                + kernel(X - ea - eb, Y)
            ) / (4 * h * h)
    return H


@pytest.mark.parametrize("kernel", KERNELS, ids=repr)
def test_values_match_sklearn(kernel, rng):
    X = rng.normal(size=(5, D))
    Y = rng.normal(size=(4, D))
    Kx, _, _ = kernel_derivatives(kernel, X, Y, order=0)
    np.testing.assert_allclose(Kx, kernel(X, Y), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("kernel", KERNELS, ids=repr)
def test_first_and_second_derivatives_match_finite_differences(kernel, rng):
    X = rng.normal(size=(4, D))
    Y = rng.normal(size=(3, D))
    _, G, H = kernel_derivatives(kernel, X, Y, order=2)
    np.testing.assert_allclose(G, _fd_grad(kernel, X, Y), rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(H, _fd_hess(kernel, X, Y), rtol=1e-4, atol=1e-6)
    # Second derivatives are symmetric in (a, b).
    np.testing.assert_allclose(H, np.swapaxes(H, -1, -2), atol=1e-12)


@pytest.mark.parametrize("nu", [1.5, 2.5, np.inf])
def test_smooth_matern_derivatives_at_coincident_points(nu):
    # At x = y the gradient of a once-differentiable kernel is 0 and the Hessian is
    # -(second spectral moment) / l^2 on the diagonal: compare with finite differences.
    kernel = K.Matern(1.2, nu=nu)
    X = np.array([[0.3, -0.2, 0.5]])
    _, G, H = kernel_derivatives(kernel, X, X, order=2)
    np.testing.assert_allclose(G, 0.0, atol=1e-15)
    np.testing.assert_allclose(H, _fd_hess(kernel, X, X, h=1e-4), rtol=1e-3, atol=1e-6)


def test_matern_half_uses_zero_subgradient_at_coincident_points():
    kernel = K.Matern(1.0, nu=0.5)
    X = np.array([[0.1, 0.2, 0.3]])
    _, G, H = kernel_derivatives(kernel, X, X, order=2)
    assert np.all(G == 0.0) and np.all(np.isfinite(H))


@pytest.mark.parametrize(
    ("kernel", "message"),
    [
        (K.Matern(1.0, nu=3.5), "nu=3.5"),
        (K.ExpSineSquared(), "ExpSineSquared"),
        (K.RBF() * K.ExpSineSquared(), "ExpSineSquared"),
        (K.PairwiseKernel(), "PairwiseKernel"),
    ],
    ids=repr,
)
def test_unsupported_kernels_are_named_in_the_error(kernel, message):
    with pytest.raises(ValueError, match=message):
        check_supported_kernel(kernel)


@pytest.mark.parametrize(
    "kernel", [*KERNELS, K.ExpSineSquared(1.0, 2.0), K.Matern(1.0, nu=3.5)], ids=repr
)
def test_fast_kernel_vector_and_diag_match_sklearn(kernel, rng):
    x = rng.normal(size=D)
    Y = rng.normal(size=(6, D))
    f = make_kernel_vector(kernel)
    expected = kernel(x[None, :], Y)[0]
    np.testing.assert_allclose(f(x, Y), expected, rtol=1e-12, atol=1e-14)
    g = make_kernel_diag(kernel, D)
    assert g(x) == pytest.approx(kernel.diag(x[None, :])[0], rel=1e-12)
