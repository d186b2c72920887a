"""Reusable kernel tests: every supported kernel gets the same checks (GPyTorch style).

A test class sets ``kernel`` (a scikit-learn kernel) and ``n_features``, and inherits:
symmetry, positive semi-definiteness, values equal to scikit-learn's, first and second input
derivatives against finite differences, symmetric Hessians, and the fast one-point closures.
"""

from __future__ import annotations

import numpy as np
import pytest

from npml.kernels import kernel_derivatives, make_kernel_diag, make_kernel_vector


def fd_gradient(kernel, X, Y, h=1e-6):
    G = np.zeros((X.shape[0], Y.shape[0], X.shape[1]))
    for a in range(X.shape[1]):
        e = np.zeros(X.shape[1])
        e[a] = h
        G[:, :, a] = (kernel(X + e, Y) - kernel(X - e, Y)) / (2 * h)
    return G


def fd_hessian(kernel, X, Y, h=1e-4):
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


class KernelTestMixin:
    """Checks every kernel npml supports must pass."""

    kernel = None
    n_features = 3
    #: False for kernels that are not positive semi-definite on every input (none so far).
    psd = True
    #: Tolerances of the finite-difference checks (loosened for less smooth kernels).
    grad_rtol, grad_atol = 1e-6, 1e-8
    hess_rtol, hess_atol = 1e-4, 1e-6

    def _points(self, rng, n):
        # Away from coincidence: Matern-1/2 is not differentiable at x = y.
        return rng.normal(size=(n, self.n_features))

    def test_symmetric(self, rng):
        X = self._points(rng, 6)
        Kx, _, _ = kernel_derivatives(self.kernel, X, X, order=0)
        np.testing.assert_allclose(Kx, Kx.T, rtol=1e-13, atol=1e-15)

    def test_positive_semi_definite(self, rng):
        X = self._points(rng, 30)
        Kx, _, _ = kernel_derivatives(self.kernel, X, X, order=0)
        if self.psd:
            assert np.linalg.eigvalsh(Kx).min() > -1e-10 * max(1.0, np.abs(Kx).max())

    def test_values_match_sklearn(self, rng):
        X = self._points(rng, 5)
        Y = self._points(rng, 4)
        Kx, _, _ = kernel_derivatives(self.kernel, X, Y, order=0)
        np.testing.assert_allclose(Kx, self.kernel(X, Y), rtol=1e-12, atol=1e-14)

    def test_derivatives_match_finite_differences(self, rng):
        X = self._points(rng, 4)
        Y = self._points(rng, 3)
        _, G, H = kernel_derivatives(self.kernel, X, Y, order=2)
        np.testing.assert_allclose(
            G, fd_gradient(self.kernel, X, Y), rtol=self.grad_rtol, atol=self.grad_atol
        )
        np.testing.assert_allclose(
            H, fd_hessian(self.kernel, X, Y), rtol=self.hess_rtol, atol=self.hess_atol
        )

    def test_hessian_is_symmetric(self, rng):
        X = self._points(rng, 4)
        Y = self._points(rng, 3)
        _, _, H = kernel_derivatives(self.kernel, X, Y, order=2)
        np.testing.assert_allclose(H, np.swapaxes(H, -1, -2), atol=1e-12)

    def test_lower_orders_are_consistent(self, rng):
        X = self._points(rng, 3)
        Y = self._points(rng, 2)
        K0, G0, H0 = kernel_derivatives(self.kernel, X, Y, order=0)
        _, G1, H1 = kernel_derivatives(self.kernel, X, Y, order=1)
        K2, G2, _ = kernel_derivatives(self.kernel, X, Y, order=2)
        assert G0 is None and H0 is None and H1 is None
        np.testing.assert_array_equal(K0, K2)
        np.testing.assert_array_equal(G1, G2)

    def test_fast_closures_match_sklearn(self, rng):
        x = self._points(rng, 1)[0]
        Y = self._points(rng, 6)
        f = make_kernel_vector(self.kernel)
        np.testing.assert_allclose(f(x, Y), self.kernel(x[None, :], Y)[0], rtol=1e-12, atol=1e-14)
        g = make_kernel_diag(self.kernel, self.n_features)
        assert g(x) == pytest.approx(self.kernel.diag(x[None, :])[0], rel=1e-12)
