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

from numbers import Integral, Real
from typing import ClassVar

import numpy as np
from scipy.linalg import cho_factor, cho_solve
from scipy.optimize import minimize
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.gaussian_process.kernels import RBF, Kernel
from sklearn.gaussian_process.kernels import ConstantKernel as C
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import Interval
from sklearn.utils.validation import check_is_fitted, validate_data

from ..kernels import KernelExpansion, check_supported_kernel
from ..utils import check_array_arg
from ._hessians import power_of_two_scale
from ._marginal_likelihood import (
    KernelGram,
    fit_gp_hyperparameters,
    negative_log_marginal_likelihood,
    posterior_mean_slopes,
)

__all__ = ["NIGPRegressor"]


def _check_length_scales(kernel: Kernel) -> None:
    for hp in kernel.hyperparameters:
        if hp.name.endswith("length_scale"):
            ls = np.asarray(kernel.get_params()[hp.name], dtype=float)
            if np.any(ls < 1e-150) or np.any(ls > 1e150):
                raise ValueError(
                    f"kernel length scales {kernel.get_params()[hp.name]} are far from the "
                    "scale of X (their squares overflow or underflow): give length scales in "
                    "the units of X, or rescale X (for example with StandardScaler)."
                )


def _posterior_weights(kernel: Kernel, X: np.ndarray, diag, y: np.ndarray):
    """``(cho_factor(K + diag(diag)), (K + diag(diag))^-1 y)``, refusing a non-finite K."""
    Ky = kernel(X)
    Ky[np.diag_indices_from(Ky)] += diag
    if not np.all(np.isfinite(Ky)):
        raise ValueError(
            f"the kernel matrix of X is not finite with kernel {kernel!r}: its length scales "
            "are far from the scale of X. Rescale X (for example with StandardScaler) or give "
            "length scales in the units of X."
        )
    L = cho_factor(Ky, lower=True, check_finite=False)
    return L, cho_solve(L, y, check_finite=False)


def _scale_length_scales(kernel: Kernel, factor: float) -> Kernel:
    """``kernel`` with every length scale (and its bounds) multiplied by ``factor``.

    ``k(x / c, y / c)`` with length scales ``l`` equals ``k(x, y)`` with ``l * c`` for every
    stationary kernel; a ``DotProduct`` has no such form and is refused.
    """
    if factor == 1.0:
        return kernel
    params = {}
    for hp in kernel.hyperparameters:
        if hp.name.endswith("sigma_0"):
            raise ValueError(
                "the inputs are of extreme scale (|X| beyond 1e100 or below 1e-100) and the "
                "kernel has a DotProduct, which cannot be rescaled exactly; rescale X (for "
                "example with StandardScaler) or use a stationary kernel."
            )
        if hp.name.endswith("length_scale"):
            params[hp.name] = np.asarray(kernel.get_params()[hp.name], dtype=float) * factor
            if not hp.fixed:
                params[f"{hp.name}_bounds"] = np.asarray(hp.bounds, dtype=float) * factor
    return kernel.clone_with_theta(kernel.theta).set_params(**params)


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
        return negative_log_marginal_likelihood(theta, KernelGram(kernel, X), y, slopes2=slopes2)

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
        y = check_array_arg(y, "y", ndim=1)  # scikit-learn passes string arrays through
        d = X.shape[1]
        rng = check_random_state(self.random_state)
        # Extreme scales (|values| near 1e300, whose squares overflow) are divided by a
        # power of two, which is exact: ordinary data are untouched.
        x_scale = power_of_two_scale(X)
        y_scale = power_of_two_scale(y)
        X_fit = X / x_scale
        ys = y / y_scale
        y_mean, y_std = float(ys.mean()), float(ys.std()) or 1.0
        out_mean, out_std = y_mean * y_scale, y_std * y_scale
        yn = (ys - y_mean) / y_std
        x_sd = X_fit.std(0)
        x_sd[x_sd == 0] = 1.0
        kernel = C(1.0) * RBF(np.ones(d)) if self.kernel is None else self.kernel
        check_supported_kernel(kernel)
        if self.kernel is not None:
            kernel = _scale_length_scales(kernel, 1.0 / x_scale)
            _check_length_scales(kernel)
        if self.input_noise is None:
            s0 = (0.05 * x_sd) ** 2
        else:
            sd = np.asarray(self.input_noise, dtype=float)
            if sd.ndim > 1 or (sd.ndim == 1 and sd.shape[0] != d):
                raise ValueError(
                    f"input_noise must be a scalar or one standard deviation per feature "
                    f"({d}); got shape {sd.shape}."
                )
            if np.any(~np.isfinite(sd)):
                raise ValueError("input_noise contains NaN or infinity.")
            if np.any(sd < 0):
                raise ValueError("input_noise standard deviations must be >= 0.")
            s0 = np.broadcast_to(sd / x_scale, (d,)) ** 2
        if self.fit_initial_gp:
            # Stage 0: a standard GP (kernel + white noise, marginal likelihood, the
            # objective and optimiser of scikit-learn's GaussianProcessRegressor) gives the
            # starting kernel, noise and slopes.
            start = fit_gp_hyperparameters(
                kernel,
                X_fit,
                yn,
                noise_level=0.1,
                noise_level_bounds=(1e-6, 10.0),
                n_restarts=self.n_restarts_optimizer,
                random_state=rng,
            )
            kern = start.kernel.k1
            noise = float(start.kernel.k2.noise_level)
            alpha = _posterior_weights(kern, X_fit, noise + 1e-10, yn)[1]
        else:
            kern, noise = kernel, float(self.initial_noise)
            alpha = _posterior_weights(kern, X_fit, noise, yn)[1]
        s = np.maximum(s0, 1e-12)
        s_bounds = np.log(np.stack([1e-10 * x_sd**2 + 1e-300, 4.0 * x_sd**2], axis=1))
        gram = KernelGram(kern, X_fit)
        for _ in range(self.n_iter):
            slopes = posterior_mean_slopes(kern, X_fit, alpha)
            slopes2 = slopes**2
            theta0 = np.concatenate([kern.theta, [np.log(noise)], np.log(s)])
            kb = np.reshape(kern.bounds, (-1, 2))
            bounds = np.vstack([kb, [[np.log(1e-6), np.log(10.0)]], s_bounds])
            theta0 = np.clip(theta0, bounds[:, 0], bounds[:, 1])
            res = minimize(
                lambda th, s2=slopes2: negative_log_marginal_likelihood(th, gram, yn, slopes2=s2),
                theta0,
                jac=True,
                method="L-BFGS-B",
                bounds=bounds,
                options={"maxiter": self.max_optimizer_iter},
            )
            p = kern.theta.shape[0]
            kern = kern.clone_with_theta(res.x[:p])
            noise = float(np.exp(res.x[p]))
            s = np.exp(res.x[p + 1 :])
            L, alpha = _posterior_weights(kern, X_fit, noise + slopes2 @ s, yn)
        # Back to the units of X and y (exact for a power-of-two scale); only a successful
        # fit changes the model.
        kernel_out = _scale_length_scales(kern, x_scale)
        self._y_mean, self._y_std = out_mean, out_std
        self.kernel_ = kernel_out
        with np.errstate(over="ignore"):  # a variance of data near 1e300 is inf, not NaN
            self.noise_variance_ = noise * np.float64(self._y_std) ** 2
            self.input_noise_variance_ = s * np.float64(x_scale) ** 2
        self.slopes_ = slopes * (self._y_std / x_scale)
        self._L = L
        self.alpha_ = alpha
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
