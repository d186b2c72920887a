"""Noisy-input Gaussian process (NIGP; McHutchon & Rasmussen, NIPS 2011).

Input noise ``eps_x ~ N(0, diag(s))`` is turned into extra *output* noise by a local linear
expansion of the posterior mean: for training point i with slope ``g_i = d mean / dx (x_i)``
the effective noise variance is ``sigma_y^2 + g_i^T diag(s) g_i``.  The kernel
hyperparameters, ``sigma_y^2`` and the input-noise variances ``s`` are learned together by
the exact marginal likelihood of this heteroscedastic GP, alternating with recomputing the
slopes from the current posterior mean.  This is the peer a specialist would pick for the
comparisons of report §4.
"""

from __future__ import annotations

import warnings
from numbers import Integral, Real
from typing import ClassVar

import numpy as np
from scipy.linalg import cho_factor, cho_solve, lapack
from scipy.optimize import minimize
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, Kernel, WhiteKernel
from sklearn.gaussian_process.kernels import ConstantKernel as C
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import Interval
from sklearn.utils.validation import check_is_fitted, validate_data

from ..kernels import KernelExpansion, check_supported_kernel, kernel_derivatives

__all__ = ["NIGPRegressor"]


class NIGPRegressor(RegressorMixin, BaseEstimator):
    """Gaussian process regression with learned input-noise variances (NIGP).

    Parameters
    ----------
    kernel : Kernel, default=None
        Prior covariance; needs input derivatives (see
        :func:`npml.gaussian_process.check_supported_kernel`).  ``None`` means
        ``ConstantKernel(1.0) * RBF(ones(n_features))`` (ARD).
    input_noise : float, array-like of shape (n_features,) or None, default=None
        Initial input-noise standard deviation(s) for the optimiser (in units of ``X``);
        ``None`` starts from 5% of each feature's standard deviation.
    n_iter : int, default=2
        Alternations between computing slopes and optimising the marginal likelihood.
    n_restarts_optimizer : int, default=0
        Restarts of the initial (standard GP) hyperparameter fit.
    fit_initial_gp : bool, default=True
        Start from a standard GP fitted by marginal likelihood (``kernel`` + white noise).
        ``False`` starts directly from ``kernel`` and ``initial_noise`` (for example the
        hyperparameters of a GP already fitted to the same data), saving that fit.
    initial_noise : float, default=0.1
        Starting output-noise variance (of the standardised target) when
        ``fit_initial_gp=False``.
    max_optimizer_iter : int, default=200
        L-BFGS-B iterations per alternation.
    random_state : int, RandomState instance or None, default=None

    Attributes
    ----------
    kernel_ : Kernel
        Learned kernel.
    noise_variance_ : float
        Learned output-noise variance (in units of y^2).
    input_noise_variance_ : ndarray of shape (n_features,)
        Learned input-noise variances (in units of X^2).
    slopes_ : ndarray of shape (n_samples, n_features)
        Posterior-mean slopes at the training inputs used in the final fit.
    alpha_ : ndarray of shape (n_samples,)
    X_train_ : ndarray of shape (n_samples, n_features)
    log_marginal_likelihood_value_ : float
    n_features_in_ : int

    References
    ----------
    A. McHutchon and C. E. Rasmussen. Gaussian process training with input noise.
    NIPS 2011.

    Examples
    --------
    >>> import numpy as np
    >>> from npml.input_noise import NIGPRegressor
    >>> rng = np.random.default_rng(0)
    >>> x = rng.uniform(-3, 3, 120)
    >>> X = (x + 0.3 * rng.standard_normal(120))[:, None]
    >>> nigp = NIGPRegressor(random_state=0).fit(X, np.sin(2 * x))
    >>> bool(nigp.input_noise_variance_[0] > 0)
    True
    """

    _parameter_constraints: ClassVar[dict] = {
        "kernel": [None, Kernel],
        "input_noise": [None, "array-like", Interval(Real, 0, None, closed="left")],
        "n_iter": [Interval(Integral, 1, None, closed="left")],
        "n_restarts_optimizer": [Interval(Integral, 0, None, closed="left")],
        "fit_initial_gp": ["boolean"],
        "initial_noise": [Interval(Real, 0, None, closed="neither")],
        "max_optimizer_iter": [Interval(Integral, 1, None, closed="left")],
        "random_state": ["random_state"],
    }

    def __init__(
        self,
        kernel=None,
        *,
        input_noise=None,
        n_iter=2,
        n_restarts_optimizer=0,
        fit_initial_gp=True,
        initial_noise=0.1,
        max_optimizer_iter=200,
        random_state=None,
    ):
        self.kernel = kernel
        self.input_noise = input_noise
        self.n_iter = n_iter
        self.n_restarts_optimizer = n_restarts_optimizer
        self.fit_initial_gp = fit_initial_gp
        self.initial_noise = initial_noise
        self.max_optimizer_iter = max_optimizer_iter
        self.random_state = random_state

    # ------------------------------------------------------------------ marginal likelihood
    @staticmethod
    def _nll(theta, kernel, X, y, slopes2):
        """Negative log marginal likelihood and its gradient in log-parameters.

        ``theta = [log kernel params, log sigma_y^2, log s_1..s_d]``.
        """
        d = slopes2.shape[1]
        p = theta.shape[0] - 1 - d
        k = kernel.clone_with_theta(theta[:p])
        K, dK = k(X, eval_gradient=True)
        noise = np.exp(theta[p])
        s = np.exp(theta[p + 1 :])
        extra = slopes2 @ s
        Ky = K + np.diag(noise + extra)
        try:
            L = cho_factor(Ky, lower=True, check_finite=False)
        except np.linalg.LinAlgError:
            return 1e25, np.zeros_like(theta)
        alpha = cho_solve(L, y, check_finite=False)
        n = y.shape[0]
        nll = 0.5 * y @ alpha + np.log(np.diag(L[0])).sum() + 0.5 * n * np.log(2 * np.pi)
        inv, _ = lapack.dpotri(L[0], lower=True)  # K^-1 from the Cholesky factor
        Kinv = np.tril(inv) + np.tril(inv, -1).T
        W = np.outer(alpha, alpha) - Kinv  # d nll / d Ky = -W / 2
        grad = np.empty_like(theta)
        if p:
            grad[:p] = -0.5 * np.einsum("ij,jik->k", W, dK)
        wdiag = np.diag(W)
        grad[p] = -0.5 * noise * wdiag.sum()
        grad[p + 1 :] = -0.5 * s * (slopes2 * wdiag[:, None]).sum(0)
        return nll, grad

    def _slopes(self, kernel, X, alpha):
        _, G, _ = kernel_derivatives(kernel, X, X, order=1)
        return np.einsum("nmd,m->nd", G, alpha)

    def fit(self, X, y):
        """Learn kernel, output noise and input-noise variances; fit the posterior.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Training inputs as observed (noisy).
        y : array-like of shape (n_samples,)

        Returns
        -------
        self : NIGPRegressor
        """
        self._validate_params()
        X, y = validate_data(self, X, y, y_numeric=True)
        n, d = X.shape
        rng = check_random_state(self.random_state)
        self._y_mean = float(y.mean())
        self._y_std = float(y.std()) or 1.0
        yn = (y - self._y_mean) / self._y_std
        x_sd = X.std(0)
        x_sd[x_sd == 0] = 1.0
        kernel = C(1.0) * RBF(np.ones(d)) if self.kernel is None else self.kernel
        check_supported_kernel(kernel)
        if self.input_noise is None:
            s0 = (0.05 * x_sd) ** 2
        else:
            s0 = np.broadcast_to(np.asarray(self.input_noise, dtype=float), (d,)) ** 2
            if np.any(~np.isfinite(s0)):
                raise ValueError("input_noise contains NaN or infinity.")
        if self.fit_initial_gp:
            # Stage 0: a standard GP gives the starting kernel, noise and slopes.
            gpr = GaussianProcessRegressor(
                kernel + WhiteKernel(0.1, noise_level_bounds=(1e-6, 1e1)),
                n_restarts_optimizer=self.n_restarts_optimizer,
                random_state=rng,
            )
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                gpr.fit(X, yn)
            kern = gpr.kernel_.k1
            noise = float(gpr.kernel_.k2.noise_level)
            alpha = gpr.alpha_
        else:
            kern, noise = kernel, float(self.initial_noise)
            alpha = cho_solve(cho_factor(kern(X) + noise * np.eye(n), lower=True), yn)
        s = np.maximum(s0, 1e-12)
        s_bounds = np.log(np.stack([1e-10 * x_sd**2 + 1e-300, 4.0 * x_sd**2], axis=1))
        for _ in range(self.n_iter):
            slopes = self._slopes(kern, X, alpha)
            slopes2 = slopes**2
            theta0 = np.concatenate([kern.theta, [np.log(noise)], np.log(s)])
            kb = np.reshape(kern.bounds, (-1, 2))
            bounds = np.vstack([kb, [[np.log(1e-6), np.log(10.0)]], s_bounds])
            theta0 = np.clip(theta0, bounds[:, 0], bounds[:, 1])
            res = minimize(
                self._nll,
                theta0,
                args=(kern, X, yn, slopes2),
                jac=True,
                method="L-BFGS-B",
                bounds=bounds,
                options={"maxiter": self.max_optimizer_iter},
            )
            p = kern.theta.shape[0]
            kern = kern.clone_with_theta(res.x[:p])
            noise = float(np.exp(res.x[p]))
            s = np.exp(res.x[p + 1 :])
            Ky = kern(X) + np.diag(noise + slopes2 @ s)
            alpha = cho_solve(cho_factor(Ky, lower=True), yn)
        self.kernel_ = kern
        self.noise_variance_ = noise * self._y_std**2
        self.input_noise_variance_ = s
        self.slopes_ = slopes * self._y_std
        self._L = cho_factor(kern(X) + np.diag(noise + slopes2 @ s), lower=True)
        self.alpha_ = cho_solve(self._L, yn)
        self.X_train_ = X
        self.log_marginal_likelihood_value_ = -float(res.fun)
        return self

    def kernel_expansion(self) -> KernelExpansion:
        """The posterior mean as a kernel expansion (:class:`npml.kernels.KernelExpansion`)."""
        check_is_fitted(self)
        return KernelExpansion(
            self.kernel_,
            self.X_train_,
            self.alpha_[:, None],
            np.array([self._y_std]),
            np.array([self._y_mean]),
            True,
        )

    def predict(self, X, return_std=False):
        """Posterior mean (and std of the latent function) at clean inputs.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        return_std : bool, default=False

        Returns
        -------
        y : ndarray of shape (n_samples,)
        std : ndarray of shape (n_samples,), optional
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        Ks = self.kernel_(X, self.X_train_)
        mean = Ks @ self.alpha_ * self._y_std + self._y_mean
        if not return_std:
            return mean
        v = cho_solve(self._L, Ks.T)
        var = self.kernel_.diag(X) - np.einsum("ij,ji->i", Ks, v)
        return mean, np.sqrt(np.clip(var, 0.0, None)) * self._y_std
