"""The exact GP marginal likelihood with per-point noise, and a fast exact gradient.

``y ~ N(0, K_theta + diag(noise + extra))`` is the model of a standard GP (``extra = 0``)
and of NIGP (``extra_i = slope_i^T diag(s) slope_i``).  The gradient with respect to the
kernel hyperparameters is ``1/2 tr(W dK/dtheta)`` with ``W = alpha alpha^T - K_y^{-1}``.
scikit-learn forms ``dK/dtheta`` as an (n, n, p) tensor and ``K_y^{-1}`` by n triangular
solves; for the kernels npml's experiments use -- a radial kernel (``RBF``, ``Matern``) with
isotropic or ARD length scales, optionally times a ``ConstantKernel`` -- the contraction
has a closed form that needs no tensor:

    d k / d log l_a = -c g(r) (x_a - x'_a)^2 / l_a^2,
    sum_ij M_ij (x_ia - x_ja)^2 = 2 sum_i x_ia^2 (M 1)_i - 2 x_a^T M x_a,   M = W o g,

so one evaluation costs a Cholesky factorisation, its inverse (LAPACK ``potri``) and
O(n^2 d) elementwise work.  Other kernels use scikit-learn's ``eval_gradient`` (exact, only
slower).  :func:`fit_gp_hyperparameters` uses it to learn a GP's hyperparameters with the
objective, start and L-BFGS-B settings of scikit-learn's ``GaussianProcessRegressor``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.linalg import blas, lapack
from scipy.optimize import minimize
from scipy.spatial.distance import cdist
from sklearn.gaussian_process import kernels as K
from sklearn.utils import check_random_state

from ..kernels import check_supported_kernel, describe_kernel, kernel_derivatives, radial_profile
from ..utils import check_array_arg, check_int_arg, check_scalar_arg

__all__ = ["GPHyperparameters", "fit_gp_hyperparameters"]

_LOG_2PI = float(np.log(2.0 * np.pi))


class _Radial(NamedTuple):
    """A parsed ``[ConstantKernel *] radial`` kernel and where its parameters sit in theta."""

    radial: K.Kernel
    const: K.Kernel | None
    const_first: bool  # theta order: k1's parameters, then k2's


def _parse_radial(kernel: K.Kernel) -> _Radial | None:
    def radial(k):
        return type(k) is K.RBF or (type(k) is K.Matern and float(k.nu) in (0.5, 1.5, 2.5, np.inf))

    if radial(kernel):
        return _Radial(kernel, None, True)
    if type(kernel) is K.Product:
        if type(kernel.k1) is K.ConstantKernel and radial(kernel.k2):
            return _Radial(kernel.k2, kernel.k1, True)
        if type(kernel.k2) is K.ConstantKernel and radial(kernel.k1):
            return _Radial(kernel.k1, kernel.k2, False)
    return None


def _radial_profile(radial: K.Kernel, r2: np.ndarray, order: int):
    """``(k, g, h)`` of a parsed radial kernel (the profile table of :mod:`npml.kernels`)."""
    desc = describe_kernel(radial)
    return radial_profile(desc.code, r2, desc.extra, order)


class KernelGram:
    """``K(theta)`` of a kernel on fixed inputs, and ``1/2 tr(W dK/dtheta)``.

    Parameters
    ----------
    kernel : Kernel
        Its free hyperparameters, in scikit-learn's ``theta`` order, are the variables.
    X : ndarray of shape (n, d)
    """

    def __init__(self, kernel: K.Kernel, X: np.ndarray):
        self.kernel = kernel
        self.X = X
        self.fast = _parse_radial(kernel)
        if self.fast is not None:
            # A translation-invariant kernel: centring X keeps the sums of the gradient
            # identity free of cancellation.
            self._Xc = X - X.mean(axis=0)
            self._Xc2 = self._Xc**2

    @property
    def n_theta(self) -> int:
        return self.kernel.n_dims

    def __call__(self, theta: np.ndarray):
        """Return ``(K, contract)`` with ``contract(W) -> 1/2 tr(W dK/dtheta_p)`` per p."""
        if self.fast is None:
            Km, dK = self.kernel.clone_with_theta(theta)(self.X, eval_gradient=True)
            return Km, lambda W: 0.5 * np.einsum("ij,jik->k", W, dK)
        radial, const, const_first = self.fast
        c_free = const is not None and not const.hyperparameter_constant_value.fixed
        l_free = not radial.hyperparameter_length_scale.fixed
        n_c = int(c_free)
        n_l = radial.hyperparameter_length_scale.n_elements if l_free else 0
        if const_first:
            th_c, th_l = theta[:n_c], theta[n_c : n_c + n_l]
        else:
            th_l, th_c = theta[:n_l], theta[n_l : n_l + n_c]
        c = (
            float(np.exp(th_c[0]))
            if c_free
            else (1.0 if const is None else float(const.constant_value))
        )
        ls = np.exp(th_l) if l_free else np.asarray(radial.length_scale, dtype=float)
        d = self.X.shape[1]
        ls_d = np.broadcast_to(np.atleast_1d(ls), (d,))
        Z = self.X / ls_d
        r2 = cdist(Z, Z, "sqeuclidean")
        k, g, _ = _radial_profile(radial, r2, 1)
        Km = k * c
        ard = np.size(ls) > 1

        def contract(W: np.ndarray) -> np.ndarray:
            # (K itself is overwritten by the factorisation; k is the unscaled profile.)
            grads_c = [0.5 * c * float(np.vdot(W, k))] if c_free else []
            grads_l: list[float] = []
            if l_free:
                M = W * g
                M *= c
                if ard:
                    m = M.sum(axis=1)
                    t = 2.0 * (self._Xc2.T @ m - np.einsum("ia,ia->a", self._Xc, M @ self._Xc))
                    grads_l = list(-0.5 * t / ls_d**2)
                else:
                    grads_l = [-0.5 * float(np.vdot(M, r2))]
            return np.array(grads_c + grads_l if const_first else grads_l + grads_c)

        return Km, contract


def negative_log_marginal_likelihood(
    theta: np.ndarray,
    gram: KernelGram,
    y: np.ndarray,
    *,
    jitter: float = 0.0,
    slopes2: np.ndarray | None = None,
) -> tuple[float, np.ndarray]:
    """``-log p(y)`` and its gradient for ``y ~ N(0, K + diag(noise + jitter + extra))``.

    ``theta = [kernel theta, log noise, log s_1..s_d]`` (the last block only with
    ``slopes2``, where ``extra = slopes2 @ s``).  ``y`` may have several columns (summed, as
    scikit-learn does).  A matrix that is not positive definite gives ``(inf, 0)``.
    """
    p = gram.n_theta
    Km, contract = gram(theta[:p])
    noise = float(np.exp(theta[p]))
    diag = np.full(Km.shape[0], noise + jitter)
    if slopes2 is not None:
        s = np.exp(theta[p + 1 :])
        diag += slopes2 @ s
    Km[np.diag_indices_from(Km)] += diag
    if not np.isfinite(Km.sum()):  # one pass: a NaN or inf anywhere makes the sum non-finite
        return np.inf, np.zeros_like(theta)
    # K is symmetric, so its transpose is the same matrix in Fortran order: no copy.
    L, info = lapack.dpotrf(Km.T, lower=1, clean=1, overwrite_a=1)
    if info != 0:
        return np.inf, np.zeros_like(theta)
    Y = y[:, None] if y.ndim == 1 else y
    alpha, _ = lapack.dpotrs(L, Y, lower=1)
    n, t = Y.shape
    nll = 0.5 * float(np.vdot(Y, alpha)) + t * (np.log(np.diag(L)).sum() + 0.5 * n * _LOG_2PI)
    # K_y^-1 in the lower triangle; the upper one holds the zeros left by clean=1.
    inv, _ = lapack.dpotri(L, lower=1, overwrite_c=1)
    d_inv = np.diag(inv).copy()
    W = inv + inv.T
    W[np.diag_indices_from(W)] = d_inv
    # W = alpha alpha^T - t K_y^-1, the scaling and the rank-t update in one BLAS call.
    W = blas.dgemm(1.0, alpha, alpha, beta=-float(t), c=W.T, trans_b=1, overwrite_c=1).T
    grad = np.empty_like(theta)
    if p:
        grad[:p] = -contract(W)
    wdiag = np.diag(W)
    grad[p] = -0.5 * noise * wdiag.sum()
    if slopes2 is not None:
        grad[p + 1 :] = -0.5 * s * (slopes2 * wdiag[:, None]).sum(0)
    return nll, grad


def posterior_mean_slopes(kernel: K.Kernel, X: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """``d/dx_i sum_j w_j k(x_i, x_j)`` at every training input, shape (n, d).

    For ``[ConstantKernel *] radial`` kernels ``grad k = c g(r) (x - x') / l^2``, so the
    slopes are ``c ((G w) x_i - G (w x)) / l^2`` with ``G = g(r_ij)``: O(n^2 d) without the
    (n, n, d) tensor of :func:`npml.gaussian_process.kernel_derivatives` (the fallback).
    """
    parsed = _parse_radial(kernel)
    if parsed is None:
        _, G, _ = kernel_derivatives(kernel, X, X, order=1)
        return np.einsum("nmd,m->nd", G, weights)
    radial, const, _ = parsed
    c = 1.0 if const is None else float(const.constant_value)
    ls = np.broadcast_to(np.atleast_1d(np.asarray(radial.length_scale, float)), (X.shape[1],))
    Xc = X - X.mean(axis=0)
    Z = Xc / ls
    _, g, _ = _radial_profile(radial, cdist(Z, Z, "sqeuclidean"), 1)
    return c * ((g @ weights)[:, None] * Xc - g @ (weights[:, None] * Xc)) / ls**2


class GPHyperparameters(NamedTuple):
    """What :func:`fit_gp_hyperparameters` learned."""

    kernel: K.Kernel
    """The learned ``kernel + WhiteKernel(noise_level)``, as scikit-learn would hold it."""
    log_marginal_likelihood: float
    """Of the standardised target (``normalize_y=True``)."""
    n_evaluations: int


def fit_gp_hyperparameters(
    kernel: K.Kernel,
    X,
    y,
    *,
    noise_level: float = 0.1,
    noise_level_bounds: tuple[float, float] = (1e-6, 10.0),
    alpha: float = 1e-10,
    n_restarts: int = 0,
    random_state=None,
) -> GPHyperparameters:
    """Learn a GP's kernel and white-noise level by the exact marginal likelihood.

    Maximises the same objective as scikit-learn's
    ``GaussianProcessRegressor(kernel + WhiteKernel(noise_level, noise_level_bounds),
    alpha=alpha, normalize_y=True, n_restarts_optimizer=n_restarts)`` from the same start
    with the same L-BFGS-B settings, using the fast gradient of this module for
    ``[ConstantKernel *] RBF/Matern`` kernels (isotropic or ARD).  Feed the result to
    ``GaussianProcessRegressor(result.kernel, alpha=alpha, normalize_y=True,
    optimizer=None)``.

    Parameters
    ----------
    kernel : Kernel
        The kernel without its white-noise term.
    X : array-like of shape (n_samples, n_features)
    y : array-like of shape (n_samples,) or (n_samples, n_targets)
        Standardised internally per target, as ``normalize_y=True`` does.
    noise_level : float, default=0.1
        Starting white-noise variance (of the standardised target).
    noise_level_bounds : (float, float), default=(1e-6, 10.0)
    alpha : float, default=1e-10
        Jitter added to the diagonal (scikit-learn's ``alpha``).
    n_restarts : int, default=0
        Extra starts drawn log-uniformly within the bounds.
    random_state : int, RandomState instance or None, default=None
        Draws the restarts.

    Returns
    -------
    GPHyperparameters
        ``kernel`` (with the ``WhiteKernel``), ``log_marginal_likelihood``,
        ``n_evaluations``.
    """
    check_supported_kernel(kernel)
    X = check_array_arg(X, "X", ndim=2)
    y = check_array_arg(y, "y", ndim=(1, 2))
    if y.shape[0] != X.shape[0]:
        raise ValueError(f"X has {X.shape[0]} rows but y has {y.shape[0]}.")
    noise_level = check_scalar_arg(noise_level, "noise_level", low=0.0, include_low=False)
    alpha = check_scalar_arg(alpha, "alpha", low=0.0)
    n_restarts = check_int_arg(n_restarts, "n_restarts", low=0)
    lo, hi = (
        check_scalar_arg(b, "noise_level_bounds", low=0.0, include_low=False)
        for b in noise_level_bounds
    )
    if not lo <= noise_level <= hi:
        raise ValueError(f"noise_level={noise_level} is outside noise_level_bounds=({lo}, {hi}).")
    std = y.std(axis=0)
    std = np.where(std == 0, 1.0, std)
    yn = (y - y.mean(axis=0)) / std
    gram = KernelGram(kernel, X)
    theta0 = np.append(kernel.theta, np.log(noise_level))
    bounds = np.vstack([np.reshape(kernel.bounds, (-1, 2)), np.log([[lo, hi]])])
    evals = 0

    def objective(theta):
        nonlocal evals
        evals += 1
        return negative_log_marginal_likelihood(theta, gram, yn, jitter=alpha)

    starts = [theta0]
    rng = check_random_state(random_state)
    for _ in range(n_restarts):
        starts.append(rng.uniform(bounds[:, 0], bounds[:, 1]))
    best = None
    for start in starts:
        res = minimize(objective, start, method="L-BFGS-B", jac=True, bounds=bounds)
        if best is None or res.fun < best.fun:
            best = res
    p = kernel.n_dims
    learned = kernel.clone_with_theta(best.x[:p]) + K.WhiteKernel(
        float(np.exp(best.x[p])), noise_level_bounds=(lo, hi)
    )
    return GPHyperparameters(learned, -float(best.fun), evals)
